"""Measures a Dask search against the Rust command line on this machine (issue 14):
evaluations per second of ``tuner search`` and of ``python -m ocd_mpc search --dask
local:2`` at several chunk sizes, Dask's overhead per task, and one rollout's time.

    python python/scripts/measure_dask.py --tuner target/release/tuner

Prints one line per measurement (docs/results.md, "Python and Dask", quotes them).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import ocd_mpc as o
from ocd_mpc.cluster import DaskEvaluator, connect


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tuner", required=True)
    ap.add_argument("--scenario", default="replanning")
    ap.add_argument("--inits", type=int, default=6)
    ap.add_argument("--budget", type=int, default=45)
    ap.add_argument("--chunks", default="1,6,18,54")
    a = ap.parse_args()
    args = ["--scenario", a.scenario, "--inits", str(a.inits), "--budget", str(a.budget), "--validate", "0"]
    rollouts = a.budget * a.inits
    with tempfile.TemporaryDirectory() as d:
        t = time.monotonic()
        subprocess.run([a.tuner, "search", "--out", os.path.join(d, "r.json"), "-q", *args], check=True,
                       stdout=subprocess.DEVNULL)
        cli = time.monotonic() - t
    print(f"tuner search (2 rayon threads): {a.budget / cli:.1f} evaluations/s ({rollouts} rollouts in {cli:.2f} s, baseline and start-up included)")
    s = o.Search(a.scenario, inits=a.inits, budget=a.budget)
    t = time.monotonic()
    s.run()
    took = time.monotonic() - t
    print(f"ocd_mpc.Search.run in process (2 rayon threads): {a.budget / took:.1f} evaluations/s ({took:.2f} s)")
    sc = o.Scenario.load(a.scenario)
    p = o.Problem(sc, inits=1)
    w = o.normalize(sc.true_weights)
    t = time.monotonic()
    for _ in range(20):
        p.fitness(w)
    one = (time.monotonic() - t) / 20
    print(f"one rollout: {one * 1e3:.2f} ms")
    client, cluster = connect("local:2")
    try:
        client.gather([client.submit(int, i, pure=False) for i in range(50)])
        t = time.monotonic()
        client.gather([client.submit(int, i, pure=False) for i in range(400)])
        per = (time.monotonic() - t) / 400
        print(f"dask overhead per task (400 no-op tasks, 2 workers): {per * 1e3:.2f} ms")
        for chunk in [int(c) for c in a.chunks.split(",")]:
            s = o.Search(a.scenario, inits=a.inits, budget=a.budget)
            ev = DaskEvaluator(client, s.scenario_toml, s.starts, s.wind_seeds, s.math, chunk=chunk)
            t = time.monotonic()
            while s.step(ev):
                pass
            took = time.monotonic() - t
            print(f"dask local:2, chunk {chunk}: {a.budget / took:.1f} evaluations/s ({ev.tasks} tasks, {took:.2f} s)")
    finally:
        client.close()
        cluster.close()


if __name__ == "__main__":
    sys.exit(main())
