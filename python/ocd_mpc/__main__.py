"""``python -m ocd_mpc search``: ``tuner search`` with the evaluations on Dask.

Same arguments, defaults, checkpoint journal, lock and result file as ``tuner search``
(a search started by one resumes with the other), plus ``--dask`` (a scheduler address
or ``local:N``) and ``--chunk`` (rollouts per task). ``--out -`` (standard output, for
``tuner search``) is refused: this search always writes a file and its checkpoint.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import List, Optional

from . import (
    Error,
    InputError,
    OutputLock,
    Search,
    SettingsError,
    check_out,
    checkpoint_path,
    read_result,
    write_result,
)
from .cluster import DaskEvaluator, connect


def parser() -> argparse.ArgumentParser:
    """The command line's parser."""
    p = argparse.ArgumentParser(prog="python -m ocd_mpc", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("search", help="tuner search, its evaluations on a Dask cluster")
    s.add_argument("--scenario", required=True, help="a built-in scenario or a TOML file")
    s.add_argument("--method", choices=["cmaes", "random"], default="cmaes")
    s.add_argument("--budget", type=int, default=85, help="candidate evaluations")
    s.add_argument("--inits", type=int, default=None, help="start states per fitness evaluation")
    s.add_argument("--nominal-start", action="store_true")
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--wind", action="store_true")
    s.add_argument("--math", choices=["libm", "mixed", "fast", "f64"], default="libm")
    s.add_argument("--sigma0", type=float, default=None)
    s.add_argument("--ipop", action="store_true")
    s.add_argument("-o", "--out", required=True,
                   help="the result file (JSON; not - : this search always has a checkpoint)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true", help="continue from <out>.checkpoint")
    g.add_argument("--force", action="store_true", help="discard <out>.checkpoint")
    s.add_argument("--validate", type=int, default=24, help="held-out starts (0: none)")
    s.add_argument("-q", "--quiet", action="store_true")
    s.add_argument(
        "--dask",
        required=True,
        help="a Dask scheduler address (tcp://host:8786) or local:N (a LocalCluster of N workers)",
    )
    s.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="rollouts per Dask task (default: two tasks per worker per generation, at least 6 rollouts each)",
    )
    return p


def search(args: argparse.Namespace) -> int:
    """Runs ``search`` (see the module docs); returns the exit code."""
    if args.budget < 0 or args.seed < 0 or (args.inits is not None and args.inits < 0):
        raise InputError("--budget, --seed and --inits are not negative")
    if args.chunk is not None and args.chunk < 1:
        raise InputError("--chunk: at least 1 rollout per task")
    if args.out == "-":
        # `tuner search --out -` is standard output; here it would be a file named `-`.
        raise InputError(
            "--out -: the Dask search writes a result file and its checkpoint, not "
            "standard output (for a file named -, give ./-)"
        )
    check_out(args.out)
    settings = dict(
        method=args.method,
        budget=args.budget,
        inits=args.inits,
        nominal_start=args.nominal_start,
        seed=args.seed,
        wind=args.wind,
        math=args.math,
        sigma0=args.sigma0,
        ipop=args.ipop,
    )
    lock = OutputLock(args.out)
    checkpoint = checkpoint_path(args.out)
    if args.resume:
        if not os.path.exists(checkpoint):
            raise Error(f"--resume: no checkpoint {checkpoint} (nothing to resume)")
        s = Search(args.scenario, resume=checkpoint, **settings)
        for w in s.warnings:
            print(f"warning: {w}", file=sys.stderr)
        print(f"resuming {checkpoint} after {s.evaluations} evaluations", file=sys.stderr)
    else:
        if not args.force and os.path.lexists(checkpoint):
            raise Error(
                f"checkpoint {checkpoint} exists (an interrupted search; not overwritten): "
                "pass --resume to continue it, or --force to discard it and start afresh"
            )
        s = Search(args.scenario, **settings)
    if args.validate > 0:
        # Before the search, as `tuner search` does: a check that cannot be held out.
        try:
            s.held_out(args.validate)
        except SettingsError as e:
            raise InputError(str(e)) from None
    client, cluster = connect(args.dask)
    try:
        ev = DaskEvaluator(client, s.scenario_toml, s.starts, s.wind_seeds, s.math, chunk=args.chunk)
        t0 = time.monotonic()
        done0 = s.evaluations
        while s.step(ev, checkpoint):
            if not args.quiet:
                print(
                    f"{s.evaluations}/{s.budget} evaluations, best fitness {s.best_fitness:.6f}",
                    file=sys.stderr,
                )
        elapsed = time.monotonic() - t0
        if args.validate > 0:
            starts, winds = s.held_out(args.validate)
            costs = ev.costs(s.validation_weights(), starts, winds)
            text = s.result_json(args.validate, costs)
        else:
            text = s.result_json(0)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    write_result(args.out, text)
    try:
        os.remove(checkpoint)
    except FileNotFoundError:
        pass
    lock.release()
    r = read_result(args.out)
    rate = (s.evaluations - done0) / elapsed if elapsed > 0 else float("inf")
    print(
        f"scenario {r['scenario']}: {r['method']} with {len(r['evaluations'])} evaluations "
        f"on {len(r['starts'])} start(s), seed {r['settings']['seed']}, on Dask ({ev.tasks} tasks, "
        f"{rate:.1f} evaluations/s)"
    )
    print(f"true weights' fitness: {r['baseline']['fitness']}")
    print(f"best fitness found:    {r['best']['fitness']}")
    if "validation" in r:
        v = r["validation"]
        print(
            f"held out ({len(v['starts'])} starts):  true weights {v['true_weights']}, best {v['best']}"
        )
    print(f"wrote {args.out}")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """The command line: prints an error as ``error: <message>``; exit 0, 1 for a
    failure, 2 for a usage error."""
    args = parser().parse_args(argv)
    try:
        return search(args)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Error as e:
        print(f"error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
