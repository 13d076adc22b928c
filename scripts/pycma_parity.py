"""The project's CMA-ES against pycma's, on the project's own fitness (issue 12, item 1).

For each scenario and each seed 1..N: the project's search at the paper's protocol
(`tuner search --budget 85`: CMA-ES from the normalized true weights, sigma0 0.05, the
seed's training starts), driven one generation at a time through `ocd_mpc.Search`; and
pycma (`cma`, its defaults, among them the active covariance update), started from the
same point with the same sigma0 and population size, seeded with the same seed, on the
same starts. pycma's last generation is evaluated only as far as the budget allows (the
project's search does the same: 85 = 9 x 9 + 4 with lambda = 9), so both get exactly 85
evaluations. Every candidate is normalized before evaluation, as the tuner does.

Prints, per scenario: the mean reduction (1 - best / true weights' fitness) of each, the
paired difference (project - pycma) with its standard error and a 95 % interval (t with
N-1 degrees of freedom), the Wilcoxon signed-rank p-value (scipy, if installed), and how
many seeds each wins. Writes the per-seed numbers as JSON with --json.

    python scripts/pycma_parity.py --seeds 30 --json target/pycma-parity.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

import cma
import ocd_mpc

SCENARIOS = ["finite-horizon", "local-opt", "replanning"]
BUDGET = 85
SIGMA0 = 0.05

# Two-sided 97.5 % quantiles of Student's t for small degrees of freedom (29 → 2.045).
T975 = {2: 4.303, 4: 2.776, 9: 2.262, 14: 2.145, 19: 2.093, 24: 2.064, 29: 2.045, 49: 2.010}


def ours(scenario: str, seed: int):
    """The project's search: (its result, its training starts, their wind seeds)."""
    search = ocd_mpc.Search(scenario, budget=BUDGET, seed=seed)
    while search.step():
        pass
    res = search.result(validate=0)
    return res, search.starts, search.wind_seeds


def pycma(
    scenario: str, seed: int, x0, true_fitness: float, popsize: int, starts, wind_seeds
) -> float:
    """pycma's best fitness at exactly BUDGET evaluations."""
    problem = ocd_mpc.Problem(
        ocd_mpc.Scenario.load(scenario), starts=starts, wind_seeds=wind_seeds
    )
    es = cma.CMAEvolutionStrategy(
        list(x0), SIGMA0, {"popsize": popsize, "seed": seed, "verbose": -9}
    )
    # The same fitness as the project's search, bit for bit: checked on the start point.
    if float(problem.fitness(x0)) != true_fitness:
        raise SystemExit(f"{scenario} seed {seed}: the fitness differs from the search's")
    best = math.inf
    left = BUDGET
    while left > 0:
        xs = es.ask()
        take = min(left, len(xs))
        w = np.array([ocd_mpc.normalize(np.asarray(x)) for x in xs[:take]])
        f = list(np.atleast_1d(problem.fitness(w)))
        best = min([best] + f)
        left -= take
        if take < len(xs):
            break
        es.tell(xs, f)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--json", help="write the per-seed numbers here")
    args = ap.parse_args()
    out = {"budget": BUDGET, "sigma0": SIGMA0, "pycma": cma.__version__, "scenarios": {}}
    for sc in SCENARIOS:
        rows = []
        for seed in range(1, args.seeds + 1):
            res, starts, winds = ours(sc, seed)
            true_f = res["baseline"]["fitness"]
            best_f = res["best"]["fitness"]
            x0 = np.asarray(res["baseline"]["weights"], dtype=float)  # normalized
            popsize = 4 + int(3 * math.log(len(x0)))  # both libraries' default
            p_best = pycma(sc, seed, x0, true_f, popsize, starts, winds)
            rows.append(
                {
                    "seed": seed,
                    "true": true_f,
                    "ours": best_f,
                    "pycma": p_best,
                    "red_ours": 1 - best_f / true_f,
                    "red_pycma": 1 - p_best / true_f,
                }
            )
        d = np.array([r["red_ours"] - r["red_pycma"] for r in rows])
        n = len(d)
        se = d.std(ddof=1) / math.sqrt(n) if n > 1 else float("nan")
        t = T975.get(n - 1, 2.0 if n > 30 else float("nan"))
        summary = {
            "mean_reduction_ours": float(np.mean([r["red_ours"] for r in rows])),
            "mean_reduction_pycma": float(np.mean([r["red_pycma"] for r in rows])),
            "paired_difference": float(d.mean()),
            "standard_error": float(se),
            "ci95": [float(d.mean() - t * se), float(d.mean() + t * se)],
            "ours_better": int((d > 0).sum()),
            "pycma_better": int((d < 0).sum()),
            "ties": int((d == 0).sum()),
        }
        try:
            from scipy.stats import wilcoxon

            summary["wilcoxon_p"] = float(wilcoxon(d).pvalue) if np.any(d != 0) else 1.0
        except ImportError:
            pass
        out["scenarios"][sc] = {"summary": summary, "seeds": rows}
        s = summary
        print(
            f"{sc:15} ours {100 * s['mean_reduction_ours']:5.1f} %  pycma "
            f"{100 * s['mean_reduction_pycma']:5.1f} %  difference "
            f"{100 * s['paired_difference']:+5.2f} ± {100 * s['standard_error']:.2f} pp "
            f"(95 % CI {100 * s['ci95'][0]:+.2f} .. {100 * s['ci95'][1]:+.2f})  "
            f"wins {s['ours_better']}/{s['pycma_better']}/{s['ties']}"
            + (f"  Wilcoxon p {s['wilcoxon_p']:.2f}" if "wilcoxon_p" in s else ""),
            flush=True,
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
