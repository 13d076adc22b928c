"""pycma's evaluation counts on the test functions the CMA-ES unit tests hold ours to.

For each benchmark (sphere, ellipsoid with condition 1e6, Rosenbrock; the dimension, start
and sigma0 of `tuner/src/cmaes/tests.rs`) and each of seeds 1..N: pycma with its defaults
(`CMA_active` on, as our `Settings::new`) and with `CMA_active` off, run to f < 1e-10;
prints the median evaluation count of the runs that got there and how many did. The
medians are the tests' reference figures.

    python scripts/pycma_benchmarks.py --seeds 51
"""

from __future__ import annotations

import argparse
import statistics
import warnings

import numpy as np

import cma

warnings.filterwarnings("ignore")


def sphere(x):
    return float(np.sum(np.asarray(x) ** 2))


def ellipsoid(x):
    x = np.asarray(x)
    n = len(x)
    return float(sum(10 ** (6 * i / (n - 1)) * x[i] ** 2 for i in range(n)))


def rosenbrock(x):
    x = np.asarray(x)
    return float(sum(100 * (x[i + 1] - x[i] ** 2) ** 2 + (1 - x[i]) ** 2 for i in range(len(x) - 1)))


BENCHMARKS = [
    ("sphere", sphere, 5, 0.5, 0.3),
    ("sphere", sphere, 10, 0.5, 0.3),
    ("ellipsoid", ellipsoid, 5, 0.5, 0.3),
    ("ellipsoid", ellipsoid, 10, 0.5, 0.3),
    ("rosenbrock", rosenbrock, 5, 0.1, 0.5),
    ("rosenbrock", rosenbrock, 8, 0.0, 0.5),
    ("rosenbrock", rosenbrock, 10, 0.1, 0.5),
]


def evaluations(f, n, x0, sigma0, seed, active):
    es = cma.CMAEvolutionStrategy(
        n * [x0], sigma0, {"seed": seed, "verbose": -9, "CMA_active": active, "maxfevals": 100000}
    )
    while not es.stop():
        xs = es.ask()
        fs = [f(x) for x in xs]
        es.tell(xs, fs)
        if min(fs) < 1e-10:
            return es.countevals
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=51)
    args = ap.parse_args()
    print(f"pycma {cma.__version__}, seeds 1..{args.seeds}, target 1e-10")
    for name, f, n, x0, sigma0 in BENCHMARKS:
        row = []
        for active in (True, False):
            runs = [evaluations(f, n, x0, sigma0, s, active) for s in range(1, args.seeds + 1)]
            ok = [r for r in runs if r is not None]
            row.append(f"{'active' if active else 'passive'} {statistics.median(ok):7.0f} ({len(ok)}/{len(runs)})")
        print(f"{name:10} {n:2}-D from {x0}·1, sigma0 {sigma0}: " + "   ".join(row), flush=True)


if __name__ == "__main__":
    main()
