"""Measures `tuner search --time T` against the paper's 85-evaluation CMA-ES (issue 12, item 3).

For each scenario and each seed 1..N: `tuner search --scenario S --seed K --time T
--validate 24` (the default `bipop` portfolio on `--time`'s default 8 training starts,
the first of them the paper's) and `tuner search --scenario S --seed K --budget 85
--validate 24` (the paper's protocol, its single training start). Prints, per scenario,
the reductions of the best weights' cost against the true weights' (1 - best / true), on
each search's own training starts (so the two training columns are on different starts)
and on the same 24 held-out starts, as mean ± standard error over the seeds, the
evaluations the time bought, the trials on which the timed search is worse held out than
the 85-evaluation one, and the machine's load average (the time buys fewer evaluations
on a loaded machine). --json writes every trial.

    cargo build --release -p tuner
    python3 scripts/time_budget.py --time 10 --seeds 7 --json target/time-budget.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

SCENARIOS = ["finite-horizon", "local-opt", "replanning"]
GOALS = {"finite-horizon": 90.0, "local-opt": 24.0, "replanning": 55.0}


def search(tuner: str, out: str, args: list[str], validate: int = 24) -> dict:
    subprocess.run([tuner, "search", "--quiet", "--validate", str(validate), "--out", out, *args],
                   check=True, stdout=subprocess.DEVNULL)
    with open(out) as f:
        return json.load(f)


def reductions(r: dict) -> tuple[float, float]:
    train = 100.0 * (1.0 - r["best"]["fitness"] / r["baseline"]["fitness"])
    v = r["validation"]
    held = 100.0 * (1.0 - v["best"] / v["true_weights"])
    return train, held


def mean_se(xs: list[float]) -> tuple[float, float]:
    m = sum(xs) / len(xs)
    if len(xs) < 2:
        return m, float("nan")
    var = sum((x - m) ** 2 for x in xs) / (len(xs) - 1)
    return m, math.sqrt(var / len(xs))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time", type=float, default=10.0)
    ap.add_argument("--seeds", type=int, default=7)
    ap.add_argument("--tuner", default="target/release/tuner")
    ap.add_argument("--scenario", action="append", choices=SCENARIOS)
    ap.add_argument("--json")
    a = ap.parse_args()
    trials = []
    with tempfile.TemporaryDirectory() as d:
        for s in a.scenario or SCENARIOS:
            for seed in range(1, a.seeds + 1):
                load = os.getloadavg()[0]
                base = ["--scenario", s, "--seed", str(seed)]
                paper = search(a.tuner, f"{d}/p.json", [*base, "--budget", "85"])
                timed = search(a.tuner, f"{d}/t.json", [*base, "--time", str(a.time)])
                # The portfolio's first phase is the paper's search: the same best after 85.
                pt, ph = reductions(paper)
                tt, th = reductions(timed)
                trials.append({
                    "scenario": s, "seed": seed, "load_before": load,
                    "evaluations": len(timed["evaluations"]),
                    "timed_training_starts": len(timed["starts"]),
                    "paper_train": pt, "paper_held_out": ph,
                    "timed_train": tt, "timed_held_out": th,
                })
                print(f"{s} seed {seed}: {len(timed['evaluations'])} evaluations, training "
                      f"{pt:.1f} -> {tt:.1f} %, held out {ph:.1f} -> {th:.1f} % (load {load:.1f})",
                      file=sys.stderr)
    starts = sorted({t["timed_training_starts"] for t in trials})
    n = "/".join(map(str, starts))
    print(f"| scenario | evaluations reached | training: 85-eval CMA-ES (1 start) "
          f"| training: `--time {a.time:g}` ({n} starts) | goal | held out: 85-eval CMA-ES "
          f"| held out: `--time {a.time:g}` | goal met held out | held out worse |")
    print("|---|---|---|---|---|---|---|---|---|")
    for s in a.scenario or SCENARIOS:
        ts = [t for t in trials if t["scenario"] == s]
        ev = [t["evaluations"] for t in ts]
        cell = lambda k: "%.1f ± %.1f %%" % mean_se([t[k] for t in ts])
        goal = GOALS[s]
        met = mean_se([t["timed_train"] for t in ts])[0] >= goal
        met_held = mean_se([t["timed_held_out"] for t in ts])[0] >= goal
        worse = sum(t["timed_held_out"] < t["paper_held_out"] for t in ts)
        print(f"| {s} | {min(ev)}–{max(ev)} | {cell('paper_train')} | {cell('timed_train')} | "
              f"≥ {goal:g} % ({'met' if met else 'missed'}) | {cell('paper_held_out')} | "
              f"{cell('timed_held_out')} | {'met' if met_held else 'missed'} | {worse}/{len(ts)} |")
    print("\nper trial (training / held out, %, 85-eval -> --time):")
    for s in a.scenario or SCENARIOS:
        ts = [t for t in trials if t["scenario"] == s]
        print(f"{s}: " + ", ".join(
            f"{t['paper_train']:.1f}/{t['paper_held_out']:.1f} -> "
            f"{t['timed_train']:.1f}/{t['timed_held_out']:.1f}" for t in ts))
    loads = [t["load_before"] for t in trials]
    print(f"\nload average (1 min) before each trial: {min(loads):.1f}–{max(loads):.1f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(trials, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
