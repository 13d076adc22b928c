"""How far the `--time 10` goals are from what much longer searches reach (issue 12, item 3).

Runs `tuner search --strategy bipop --validate 24 --seed K` far beyond what `--time 10`
affords on this machine (900–1400 / 1200–1600 / 450–550 evaluations on 8 starts for
finite-horizon / local-opt / replanning): on 24 training starts with 10–20 times the
rollouts (so the fitness is close to the held-out cost: what a search can carry to
starts it did not see), and on `--time`'s 8 starts with 4–9 times the evaluations (what
the 8 starts can be fitted to). Prints each search's
reductions against the true weights' cost on its own training starts and on the 24
held-out starts, beside the goals.

Last, the oracle: both portfolios (`bipop`, `explore`) trained on the 24 held-out starts
themselves (`--seed 32343`, the held-out stream's seed, with `--validate 0`; `tuner`
refuses that seed with a check), so the training reduction is the held-out cost the
search found when it could fit exactly those starts: no search of these weights that
trains on other starts is expected to beat it there.

The searches are fixed evaluation counts, so the numbers are the same on every machine;
only the wall time printed varies.

    cargo build --release -p tuner
    python3 scripts/held_out_ceiling.py            # 20–30 minutes on two cores
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from time_budget import GOALS, SCENARIOS, reductions, search  # noqa: E402

# The seed whose start stream is the held-out starts (`tuner::reproduce::TEST_SEED`).
HELD_OUT_SEED = 0x7E57

# (training starts, evaluations) per scenario.
RUNS = {
    "finite-horizon": [(24, 5000), (8, 6000)],
    "local-opt": [(24, 5000), (8, 6000)],
    "replanning": [(24, 3000), (8, 4000)],
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tuner", default="target/release/tuner")
    ap.add_argument("--scenario", action="append", choices=SCENARIOS)
    ap.add_argument("--part", choices=["both", "ceiling", "oracle"], default="both",
                    help="the longer searches' table, the oracle's, or both (the default)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        if a.part != "oracle":
            ceiling(a, d)
        if a.part != "ceiling":
            oracle(a, d)
    return 0


def ceiling(a: argparse.Namespace, d: str) -> None:
    """The longer searches' table."""
    print("| scenario | training starts | evaluations | rollouts | training | held out (24) "
          "| goal | seconds |")
    print("|---|---|---|---|---|---|---|---|")
    for s in a.scenario or SCENARIOS:
        for starts, budget in RUNS[s]:
            t0 = time.monotonic()
            r = search(a.tuner, f"{d}/c.json", [
                "--scenario", s, "--seed", str(a.seed), "--strategy", "bipop",
                "--inits", str(starts), "--budget", str(budget)])
            seconds = time.monotonic() - t0
            train, held = reductions(r)
            print(f"| {s} | {starts} | {len(r['evaluations'])} | "
                  f"{starts * len(r['evaluations'])} | {train:.1f} % | {held:.1f} % | "
                  f"≥ {GOALS[s]:g} % | {seconds:.0f} |", flush=True)
    print()


def oracle(a: argparse.Namespace, d: str) -> None:
    """The oracle's table: trained on the 24 held-out starts themselves."""
    print("The oracle: trained on the 24 held-out starts themselves.")
    print()
    print("| scenario | strategy | evaluations | held out (24) = training | goal | seconds |")
    print("|---|---|---|---|---|---|")
    for s in a.scenario or SCENARIOS:
        budget = RUNS[s][0][1]
        for strategy in ["bipop", "explore"]:
            t0 = time.monotonic()
            r = search(a.tuner, f"{d}/o.json", [
                "--scenario", s, "--seed", str(HELD_OUT_SEED), "--strategy", strategy,
                "--inits", "24", "--budget", str(budget)], validate=0)
            seconds = time.monotonic() - t0
            fit = 100.0 * (1.0 - r["best"]["fitness"] / r["baseline"]["fitness"])
            print(f"| {s} | {strategy} | {len(r['evaluations'])} | {fit:.1f} % | "
                  f"≥ {GOALS[s]:g} % | {seconds:.0f} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
