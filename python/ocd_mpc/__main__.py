"""``python -m ocd_mpc search``: ``tuner search`` with the evaluations on Dask.

Same arguments, defaults, checkpoint journal, lock and result file as ``tuner search``
(a search started by one resumes with the other), plus ``--dask`` (a scheduler address
or ``local:N``) and ``--chunk`` (rollouts per task). ``--out -`` (standard output, for
``tuner search``) is refused: this search always writes a file and its checkpoint.

The command line follows ``tuner``'s conventions (the README's "Command-line
conventions"): an error is one line ``error: <message>`` on standard error, with the
tuner's message where it refuses the same thing; exit status 0 for success, 1 for a
failure (a value, file or path refused: the scenario, the settings, an existing
checkpoint, an ``--out`` that cannot be written, a scheduler that cannot be reached),
2 for a usage error (an unknown flag, a missing or invalid value, a ``--validate`` that
cannot be held out, ``--out -``, a ``--dask`` that is not an address), every argument
checked before the first rollout, in ``tuner search``'s order.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from typing import Any, Callable, List, Optional, Sequence

from . import (
    Error,
    OutputLock,
    Problem,
    Search,
    SettingsError,
    check_out,
    checkpoint_path,
    read_result,
    write_result,
)
from .cluster import DaskEvaluator, check_dask, connect

#: The largest value of a Rust ``u64`` (``--seed``) and ``usize`` (the counts) on a
#: 64-bit build: what ``tuner search`` accepts.
U64_MAX = 2**64 - 1

METHODS = ["cmaes", "random"]
MATHS = ["libm", "mixed", "fast", "f64"]

# Rust's `f64::from_str`: an optional sign, then inf/infinity/nan (any case) or digits
# with an optional point and exponent.
_FLOAT = re.compile(
    r"[+-]?(?:(?i:inf|infinity|nan)|(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
)


class UsageError(Error):
    """What the command line rules out before any work: exit status 2."""


def _metavar(flag: str) -> str:
    """clap's name of a flag with its value: ``--seed <SEED>``."""
    return f"{flag} <{flag.lstrip('-').upper().replace('-', '_')}>"


def _long(flags: str) -> str:
    """The long form of argparse's ``-o/--out``."""
    return next((f for f in flags.split("/") if f.startswith("--")), flags)


def _invalid(flag: str, text: str, why: str) -> argparse.ArgumentTypeError:
    if len(text) > 1 and text.startswith("-"):
        # clap takes `--seed -1` for the flag `-1`, not a value.
        return argparse.ArgumentTypeError(f"unexpected argument '{text}' found")
    return argparse.ArgumentTypeError(f"invalid value '{text}' for '{_metavar(flag)}': {why}")


def unsigned(flag: str, most: int = U64_MAX) -> Callable[[str], int]:
    """A parser of ``flag``'s value as clap parses a Rust ``u64``/``usize``: ASCII
    digits with an optional ``+``, at most ``most``, with clap's messages."""

    def parse(text: str) -> int:
        if text == "":
            raise _invalid(flag, text, "cannot parse integer from empty string")
        if not re.fullmatch(r"\+?[0-9]+", text):
            raise _invalid(flag, text, "invalid digit found in string")
        v = int(text)
        if v > most:
            raise _invalid(flag, text, "number too large to fit in target type")
        return v

    return parse


def real(flag: str) -> Callable[[str], float]:
    """A parser of ``flag``'s value as clap parses a Rust ``f64`` (``1e400`` is
    infinity, ``1_0`` is refused), with clap's messages."""

    def parse(text: str) -> float:
        if text == "":
            raise _invalid(flag, text, "cannot parse float from empty string")
        if not _FLOAT.fullmatch(text):
            raise _invalid(flag, text, "invalid float literal")
        return float(text)

    return parse


def choice(flag: str, names: Sequence[str]) -> Callable[[str], str]:
    """A parser of one of ``names``, with clap's message for another."""

    def parse(text: str) -> str:
        if text not in names:
            if len(text) > 1 and text.startswith("-"):
                raise argparse.ArgumentTypeError(f"unexpected argument '{text}' found")
            raise argparse.ArgumentTypeError(
                f"invalid value '{text}' for '{_metavar(flag)}'\n"
                f"  [possible values: {', '.join(names)}]"
            )
        return text

    return parse


class _Once(argparse.Action):
    """A value flag given at most once (clap refuses a second one)."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option_string: Any = None) -> None:
        if getattr(namespace, f"_seen_{self.dest}", False):
            raise argparse.ArgumentError(self, "cannot be used multiple times")
        setattr(namespace, f"_seen_{self.dest}", True)
        setattr(namespace, self.dest, values)


class _OnceFlag(argparse.Action):
    """A switch given at most once (clap refuses a second one)."""

    def __init__(self, option_strings: Any, dest: str, **kw: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=False, **kw)

    def __call__(self, parser: Any, namespace: Any, values: Any, option_string: Any = None) -> None:
        if getattr(namespace, self.dest, False):
            raise argparse.ArgumentError(self, "cannot be used multiple times")
        setattr(namespace, self.dest, True)


def _clap_message(message: str) -> str:
    """argparse's error message as clap words the same refusal."""
    m = re.fullmatch(r"argument (\S+): ((?:invalid value|unexpected argument) .*)", message, re.S)
    if m:
        return m.group(2)
    m = re.fullmatch(r"argument (\S+): expected one argument", message)
    if m:
        return f"a value is required for '{_metavar(_long(m.group(1)))}' but none was supplied"
    m = re.fullmatch(r"argument (\S+): cannot be used multiple times", message)
    if m:
        flag = _long(m.group(1))
        return f"the argument '{flag if flag in _SWITCHES else _metavar(flag)}' cannot be used multiple times"
    m = re.fullmatch(r"argument (\S+): not allowed with argument (\S+)", message)
    if m:
        return f"the argument '{_long(m.group(2))}' cannot be used with '{_long(m.group(1))}'"
    m = re.fullmatch(r"unrecognized arguments: (\S+).*", message, re.S)
    if m:
        return f"unexpected argument '{m.group(1)}' found"
    m = re.fullmatch(r"the following arguments are required: (.*)", message)
    if m:
        flags = [_long(f.strip()) for f in m.group(1).split(",")]
        if all(f.startswith("--") for f in flags):
            return "the following required arguments were not provided:\n" + "\n".join(
                f"  {_metavar(f)}" for f in flags
            )
    return message


_SWITCHES = {"--nominal-start", "--wind", "--ipop", "--resume", "--force", "--quiet"}


class _Parser(argparse.ArgumentParser):
    """argparse with clap's errors: a :class:`UsageError` (``error: <message>``, exit
    status 2), no abbreviated flags."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        kw.setdefault("allow_abbrev", False)
        super().__init__(*args, **kw)

    def error(self, message: str) -> Any:  # type: ignore[override]
        raise UsageError(_clap_message(message))


def parser() -> argparse.ArgumentParser:
    """The command line's parser."""
    p = _Parser(
        prog="python -m ocd_mpc",
        description=__doc__.splitlines()[0],
        epilog="Exit status: 0 success, 1 failure, 2 usage error.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser(
        "search",
        help="tuner search, its evaluations on a Dask cluster",
        epilog="Exit status: 0 success, 1 failure, 2 usage error.",
    )
    once = dict(action=_Once)
    s.add_argument("--scenario", required=True, help="a built-in scenario or a TOML file", **once)
    s.add_argument("--method", type=choice("--method", METHODS), default="cmaes",
                   help="cmaes or random", **once)
    s.add_argument("--budget", type=unsigned("--budget"), default=85, help="candidate evaluations", **once)
    s.add_argument("--inits", type=unsigned("--inits"), default=None,
                   help="start states per fitness evaluation", **once)
    s.add_argument("--nominal-start", action=_OnceFlag)
    s.add_argument("--seed", type=unsigned("--seed"), default=1, **once)
    s.add_argument("--wind", action=_OnceFlag)
    s.add_argument("--math", type=choice("--math", MATHS), default="libm",
                   help="libm, mixed, fast or f64", **once)
    s.add_argument("--sigma0", type=real("--sigma0"), default=None, **once)
    s.add_argument("--ipop", action=_OnceFlag)
    s.add_argument("-o", "--out", required=True,
                   help="the result file (JSON; not - : this search always has a checkpoint)", **once)
    g = s.add_mutually_exclusive_group()
    g.add_argument("--resume", action=_OnceFlag, help="continue from <out>.checkpoint")
    g.add_argument("--force", action=_OnceFlag, help="discard <out>.checkpoint")
    s.add_argument("--validate", type=unsigned("--validate"), default=24,
                   help="held-out starts (0: none)", **once)
    s.add_argument("-q", "--quiet", action=_OnceFlag)
    s.add_argument(
        "--dask",
        required=True,
        help="a Dask scheduler address (tcp://host:8786) or local:N (a LocalCluster of N "
        "workers); connecting waits up to Dask's distributed.comm.timeouts.connect (30 s)",
        **once,
    )
    s.add_argument(
        "--chunk",
        type=unsigned("--chunk"),
        default=None,
        help="rollouts per Dask task (default: two tasks per worker per generation, at least 6 rollouts each)",
        **once,
    )
    return p


def search(args: argparse.Namespace) -> int:
    """Runs ``search`` (see the module docs); returns the exit code. Raises
    :class:`UsageError` for a usage error and :class:`ocd_mpc.Error` for a failure."""
    # What the command line itself rules out, before any work (exit 2).
    if args.chunk is not None and args.chunk < 1:
        raise UsageError("--chunk: at least 1 rollout per task")
    if args.out == "-":
        # `tuner search --out -` is standard output; here it would be a file named `-`.
        raise UsageError(
            "--out -: the Dask search writes a result file and its checkpoint, not "
            "standard output (for a file named -, give ./-)"
        )
    try:
        check_dask(args.dask)
    except Error as e:
        raise UsageError(str(e)) from None
    # Then `tuner search`'s order: the output, the settings (exit 1), the held-out
    # check (exit 2), the lock, the checkpoint (exit 1), and only then any rollout.
    try:
        check_out(args.out)
    except Error as e:
        raise Error(str(e)) from None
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
    problem = Problem.for_search(args.scenario, **settings)
    if args.validate > 0:
        try:
            problem.held_out_starts(args.validate)
        except SettingsError as e:
            raise UsageError(str(e)) from None
    lock = OutputLock(args.out)
    try:
        return _run(args, settings, lock)
    finally:
        lock.release()


def _run(args: argparse.Namespace, settings: dict, lock: OutputLock) -> int:
    """The search once its arguments are checked and its output locked."""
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
    """The command line: prints an error as ``error: <message>`` on standard error and
    returns ``tuner``'s exit status: 0, 1 for a failure, 2 for a usage error (argparse's
    included, worded as clap words them; ``--help`` prints and exits 0)."""
    try:
        args = parser().parse_args(argv)
        return search(args)
    except UsageError as e:
        print(f"error: {e}\n\nFor more information, try '--help'.", file=sys.stderr)
        return 2
    except Error as e:
        print(f"error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
