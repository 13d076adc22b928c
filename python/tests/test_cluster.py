"""Part 3 of issue 14: ``python -m ocd_mpc search --dask`` on a LocalCluster of 2
workers writes ``tuner search``'s result (all but the provenance); a worker killed
mid-search changes nothing; a client killed mid-search resumes from its checkpoint,
with Python or with the command line, to the same result."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import ocd_mpc as o
from conftest import cli_search, run, without_provenance

distributed = pytest.importorskip("distributed")

from ocd_mpc.cluster import MIN_CHUNK, DaskEvaluator, auto_chunk, blocks, connect  # noqa: E402

ARGS = ["--scenario", "replanning", "--seed", "2", "--budget", "40", "--inits", "6", "--validate", "4"]


@pytest.fixture(scope="module")
def expected(tuner, tmp_path_factory):
    """``tuner search`` with ARGS."""
    return cli_search(tuner, tmp_path_factory.mktemp("cli") / "r.json", *ARGS)


def py_search(*args, env=None, **kw):
    """``python -m ocd_mpc search ...`` in a new session (its workers with it)."""
    return subprocess.Popen(
        [sys.executable, "-m", "ocd_mpc", "search", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
        start_new_session=True,
        **kw,
    )


def finish(p, timeout=300):
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def test_blocks_cover_every_rollout_once():
    for n, m, c in [(9, 6, 24), (9, 6, 1), (5, 50, 24), (1, 1, 3), (10, 7, 7)]:
        seen = np.zeros((n, m), dtype=int)
        for rs, cs in blocks(n, m, c):
            seen[rs, cs] += 1
            assert (rs.stop - rs.start) * (cs.stop - cs.start) <= max(c, m)
        assert (seen == 1).all(), (n, m, c)


def test_the_automatic_chunk_gives_each_worker_two_tasks_of_enough_rollouts():
    assert auto_chunk(54, 2) == 14 and len(blocks(9, 6, auto_chunk(54, 2))) == 5
    assert auto_chunk(9, 2) == MIN_CHUNK and auto_chunk(9000, 10) == 450
    assert auto_chunk(4, 0) == MIN_CHUNK


def test_the_dask_search_is_tuner_search(expected, tmp_path):
    out = tmp_path / "r.json"
    code, stdout, err = finish(py_search("--dask", "local:2", "--out", out, "-q", "--chunk", "10", *ARGS))
    assert code == 0, err
    assert without_provenance(json.loads(out.read_text())) == without_provenance(expected)
    assert not os.path.exists(str(out) + ".checkpoint") and not os.path.exists(str(out) + ".lock")
    assert "wrote" in stdout


def test_a_worker_killed_mid_search_changes_nothing(expected):
    client, cluster = connect("local:2")
    try:
        s = o.Search("replanning", seed=2, budget=40, inits=6)
        pids = client.run(os.getpid)
        killed = []

        def kill_one(futures):
            # In the second generation, kill a worker that is running its tasks.
            if killed or ev.tasks < 2 * len(futures):
                return
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                busy = [w for w, keys in client.processing().items() if keys]
                if busy:
                    break
                time.sleep(0.002)
            assert busy, "no worker had tasks"
            killed.append(busy[0])
            os.kill(pids[busy[0]], signal.SIGKILL)

        ev = DaskEvaluator(client, s.scenario_toml, s.starts, s.wind_seeds, s.math, chunk=2,
                           on_submit=kill_one)
        while s.step(ev):
            pass
        starts, winds = s.held_out(4)
        r = s.result(4, ev.costs(s.validation_weights(), starts, winds))
        assert killed
        assert killed[0] not in client.scheduler_info()["workers"]
        assert without_provenance(r) == without_provenance(expected)
    finally:
        client.close()
        cluster.close()


@pytest.mark.parametrize("resume_with", ["python", "tuner"])
def test_a_killed_client_resumes_from_its_checkpoint(expected, tuner, tmp_path, resume_with):
    out = tmp_path / "r.json"
    # Killed (SIGKILL, by the tuner's own kill points) halfway through writing the
    # journal's third record: the header and two generations are on disk, the third torn.
    p = py_search("--dask", "local:2", "--out", out, "-q", *ARGS, env={"OCD_TUNER_KILL_AT": "4"})
    try:
        code, _, err = finish(p)
    finally:
        try:
            os.killpg(p.pid, signal.SIGKILL)  # its orphaned workers
        except ProcessLookupError:
            pass
    assert code == -signal.SIGKILL, err
    assert "killed at point 4: halfway through writing generation 3" in err
    journal = (tmp_path / "r.json.checkpoint").read_text()
    assert journal.count("\n") == 3 and not journal.endswith("\n")
    if resume_with == "python":
        code, _, err = finish(py_search("--dask", "local:2", "--out", out, "-q", "--resume", *ARGS))
    else:
        r = run([tuner, "search", "--out", out, "-q", "--resume", *ARGS])
        code, err = r.returncode, r.stderr
    assert code == 0, err
    assert "incomplete" in err and "resuming" in err
    assert without_provenance(json.loads(out.read_text())) == without_provenance(expected)


def test_bad_arguments_are_refused_before_the_cluster(tmp_path):
    code, _, err = finish(py_search("--dask", "local:2", "--out", tmp_path, "--scenario", "replanning"))
    # An --out refused is a failure (exit 1), as `tuner search` has it.
    assert code == 1 and "is a directory" in err
    code, _, err = finish(py_search("--dask", "local:2", "--out", tmp_path / "r.json", "--scenario", "nope"))
    assert code == 1 and err.startswith("error: scenario: no scenario `nope`")
    (tmp_path / "r.json.checkpoint").write_text("x")
    code, _, err = finish(py_search("--dask", "local:2", "--out", tmp_path / "r.json", "--scenario", "replanning"))
    assert code == 1 and "pass --resume to continue it" in err
    code, _, err = finish(py_search("--dask", "local:0", "--out", tmp_path / "q.json", "--scenario", "replanning"))
    assert code == 2 and "local:N needs N" in err
    # `-` is `tuner search`'s standard output; here it was a file named `-` in the cwd.
    code, _, err = finish(py_search("--dask", "local:2", "--out", "-", "--scenario", "replanning", cwd=tmp_path))
    assert code == 2 and "--out -: the Dask search writes a result file" in err, err
    assert not (tmp_path / "-").exists() and not (tmp_path / "-.checkpoint").exists()
    # The held-out stream's own seed trains on the held-out starts: refused before the
    # cluster starts (as `tuner search` does), nothing written.
    code, _, err = finish(py_search("--dask", "local:2", "--out", tmp_path / "h.json", "--scenario",
                                    "replanning", "--seed", 32343))
    assert code == 2 and "is held-out start" in err and "--validate 0" in err, err
    assert not (tmp_path / "h.json").exists() and not (tmp_path / "h.json.checkpoint").exists()
