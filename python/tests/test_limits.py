"""Issue 25, item 3: the package follows the command lines' rules and messages, and no
input aborts the interpreter.

Sizes past the package's limits raise ``InputError`` before anything is allocated (each
case in a subprocess of its own: an abort fails the test instead of killing pytest);
weights the command lines refuse are refused with their message, and no result file
gets weights that are not unit length; arrays of booleans, strings or complex numbers
are refused, naming the argument; ``python -m ocd_mpc search`` answers as ``tuner
search`` does (its exit status and, for the same refusal, its message)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import ocd_mpc as o
from conftest import run
from ocd_mpc.__main__ import main

# --- sizes ----------------------------------------------------------------------------

SETUP = """
import json, sys
import numpy as np
import ocd_mpc as o
sc = o.Scenario.load("finite-horizon")
"""


@pytest.mark.parametrize(
    "code, words",
    [
        ("o.Cmaes(np.ones(100000), 0.05)", "x0: 100000 coordinates; at most 1000"),
        ("o.Cmaes(np.ones(5), .05, popsize=10**12).ask()",
         "popsize: 1000000000000 candidates; at most 1000000"),
        ("o.Cmaes(np.ones(5), popsize=10**30)", "popsize: 10000000000000000000000000000"),
        ("o.Cmaes(np.ones(1000), popsize=200000).ask()",
         "popsize: 200000 candidates of 1000 coordinates; at most 100000"),
        ("o.RandomSearch(5).ask(10**12)", "count: 1000000000000 vectors; at most 1000000"),
        ("o.RandomSearch(10**12).ask()", "n_features: 1000000000000 dimensions; at most 1000"),
        ("o.Problem(sc).fitness(np.broadcast_to(np.ones(7), (10**11, 7)))",
         "weights: 100000000000 rows; at most 1000000"),
        ("o.Problem(sc).costs(np.broadcast_to(np.ones(7), (10**11, 7)))",
         "weights: 100000000000 rows; at most 1000000"),
        ("o.Tuning(sc, inits=1).fitness(np.broadcast_to(np.ones(7), (10**11, 7)))",
         "weights: 100000000000 rows; at most 1000000"),
        # Within the rows' bound, but 2e8 rollouts on 10000 starts (their costs kept).
        ("o.Problem(sc, inits=10000).fitness(np.broadcast_to(np.ones(7), (20000, 7)))",
         "weights: 20000 rows on 10000 starts are 200000000 rollouts; at most 100000000"),
        ("o.Problem(sc, starts=np.broadcast_to(np.ones(4), (10**11, 4)))",
         "starts: 100000000000 rows; at most 10000"),
        ("o.block_costs(sc.to_toml(), np.ones(7), np.broadcast_to(np.ones(4), (10**11, 4)), [None])",
         "starts: 100000000000 rows; at most 10000"),
        ("o.mean_costs(np.broadcast_to(np.ones(7), (10**11, 7)))", "costs: 700000000000 numbers"),
        ("o.normalize(np.broadcast_to(np.ones(1), (10**11,)))", "weights: 100000000000 numbers"),
        ("es = o.Cmaes(np.ones(5))\n"
         "es.tell(es.ask(), np.broadcast_to(np.ones(1), (10**11,)))", "fitness: 100000000000 numbers"),
        ("s = json.loads(o.Cmaes(np.ones(5)).to_json())\n"
         "s['popsize'] = 10**15\n"
         "o.Cmaes.from_json(json.dumps(s)).ask()",
         "popsize: 1000000000000000 candidates of 5 coordinates; at most 1000000"),
        ("o.Search(sc, budget=2, inits=1).step(lambda c: np.broadcast_to(np.ones(1), (10**11,)))",
         "the evaluator's fitness: 100000000000 numbers"),
    ],
)
def test_a_size_past_its_limit_raises_input_error_and_never_aborts(code, words):
    script = (SETUP + "try:\n" + textwrap.indent(code, "    ")
              + "\nexcept o.InputError as e:\n    print(f'InputError: {e}')\n"
              + "else:\n    print('no error')\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"exit {r.returncode}: {r.stderr[-2000:]}"
    assert r.stdout.startswith("InputError: ") and words in r.stdout, r.stdout


def test_the_limits_are_exported_and_sizes_within_them_work():
    assert (o.MAX_DIMENSION, o.MAX_BATCH, o.MAX_VALUES, o.MAX_STARTS) == (
        1000, 1_000_000, 100_000_000, 10_000)
    assert o.Cmaes(np.ones(3), popsize=np.int64(6)).ask().shape == (6, 3)
    assert o.RandomSearch(3).ask(np.uint8(4)).shape == (4, 3)
    assert o.RandomSearch(3).ask(0).shape == (0, 3)
    with pytest.raises(o.InputError, match="popsize: True is not an integer"):
        o.Cmaes(np.ones(3), popsize=True)
    with pytest.raises(o.InputError, match="count: -1; at least 0"):
        o.RandomSearch(3).ask(-1)
    with pytest.raises(o.OptimizerError, match="popsize must be at least 2"):
        o.Cmaes(np.ones(3), popsize=1)


# --- weights --------------------------------------------------------------------------

def cli_refusal(sim, scenario, w):
    """``<sim> run --weights w``'s error line (its exit status must be 1)."""
    r = run([sim, "run", "--scenario", scenario, "--weights", ",".join(map(repr, w)), "-q"])
    assert r.returncode == 1, r.stderr
    return r.stderr.strip()


@pytest.mark.parametrize(
    "w",
    [
        [1e39, 1, 1, 1, 1, 1, 1],
        [1, -1e39, 1, 1, 1, 1, 1],
        [1e-40, 1, 1, 1, 1, 1, 1],
        [1, 1, 1, 1, 1, 1, 5e-324],
        [0.0] * 7,
    ],
)
def test_weights_the_command_line_refuses_are_refused_with_its_message(host_sim, w):
    want = cli_refusal(host_sim, "finite-horizon", w)
    sc = o.Scenario.load("finite-horizon")
    p = o.Problem(sc)
    t = o.Tuning(sc)
    for call in (p.fitness, p.costs, t.fitness, o.normalize,
                 lambda x: o.block_costs(sc.to_toml(), x, sc.nominal_start, [None]),
                 lambda x: o.rollout(sc, x)):
        with pytest.raises(o.InputError) as e:
            call(np.array(w, dtype=float))
        assert f"error: {e.value}" == want
    # A row of a matrix: the same message, naming the row.
    with pytest.raises(o.InputError) as e:
        p.fitness(np.array([np.ones(7), w]))
    assert f"error: {e.value}" == want.replace("error: ", "error: weights[1]: ")
    assert t.evaluations == 0


def test_non_finite_weights_get_the_plants_command_lines_message(cartpole_sim):
    w = [math.nan, 1, 1, 1, 1, 1]
    want = cli_refusal(cartpole_sim, "cartpole-swingup", w)
    with pytest.raises(o.InputError) as e:
        o.Problem(o.Scenario.load("cartpole-swingup")).fitness(w)
    assert f"error: {e.value}" == want


def test_no_result_file_gets_weights_that_are_not_unit_length(tuner, tmp_path):
    t = o.Tuning("finite-horizon", inits=1)
    # |w| of these overflowed (1e200) or underflowed (1e-200): the tuner's w / |w| gave
    # them back as they were, and they were recorded so.
    for w in ([1e200] * 7, [1e-200] * 7):
        with pytest.raises(o.InputError, match="weight 0: 1e[-]?200"):
            t.fitness(w)
    # Accepted, but normalized the second weight is 0 in f32 (`tuner bake` refuses it).
    with pytest.raises(o.InputError, match=r"normalized \(w / \|w\|\): weight 1: .* becomes zero in f32"):
        t.fitness([3e38, 1e-30, 1, 1, 1, 1, 1])
    assert t.evaluations == 0
    f = t.fitness(np.array([[3e38, 2e38, 1e38, 1e38, 1e38, 1e38, 1e38], [2, 1, 1, 1, 1, 1, 1]]))
    assert len(f) == 2 and t.evaluations == 2
    path = tmp_path / "t.json"
    t.write(path, validate=0)
    r = o.read_result(path)
    for e in r["evaluations"] + [r["best"], r["baseline"]]:
        assert abs(np.linalg.norm(e["weights"]) - 1) < 1e-12
    assert run([tuner, "bake", path, "--rust", tmp_path / "w.rs", "--header", tmp_path / "w.h",
                "--allow-worse"]).returncode == 0
    # Content with weights that are not unit length is not written.
    r["baseline"]["weights"] = [2 * x for x in r["baseline"]["weights"]]
    with pytest.raises(o.FileError, match=r"field `baseline.weights`: not normalized: \|w\| = [12]"):
        o.write_result(tmp_path / "bad.json", r)
    assert not (tmp_path / "bad.json").exists()


# --- array types ----------------------------------------------------------------------

@pytest.mark.parametrize(
    "bad, kind",
    [
        (np.ones(7, dtype=bool), "booleans (dtype bool)"),
        ([True] * 7, "booleans"),
        (["1.5"] * 7, "strings (dtype <U3)"),
        (np.ones(7).astype("S3"), "strings (dtype |S3)"),
        (np.ones(7, dtype=complex), "complex numbers (dtype complex128)"),
        ([1j] * 7, "complex numbers"),
        (np.array([1.0] * 7, dtype=object), "Python objects (dtype object)"),
    ],
)
def test_arrays_that_are_not_real_numbers_are_refused_naming_the_argument(bad, kind):
    sc = o.Scenario.load("finite-horizon")
    p = o.Problem(sc)
    es = o.Cmaes(np.ones(7))
    X = es.ask()
    calls = {
        "weights": [p.fitness, p.costs, o.normalize, o.Tuning(sc).fitness,
                    lambda x: o.rollout(sc, x)],
        "x0": [o.Cmaes],
        "candidates": [lambda x: es.tell(np.array([x] * len(X), dtype=np.asarray(x).dtype),
                                         np.ones(len(X)))],
        "fitness": [lambda x: es.tell(X, x)],
        "costs": [o.mean_costs],
    }
    for what, fs in calls.items():
        for f in fs:
            with pytest.raises(o.InputError) as e:
                f(bad)
            assert str(e.value).startswith(f"{what}: not an array of numbers: {kind}"), str(e.value)
    with pytest.raises(o.InputError, match="starts: not an array of numbers"):
        o.Problem(sc, starts=np.array(bad)[:4])


def test_real_arrays_of_any_width_are_accepted_as_before():
    p = o.Problem(o.Scenario.load("finite-horizon"))
    w = [1, 2, 1, 1, 1, 1, 1]
    f = p.fitness(np.array(w, dtype=np.float64))
    for a in (w, np.array(w, dtype=np.int8), np.array(w, dtype=np.uint64), np.array(w, dtype=np.float32),
              tuple(w)):
        assert p.fitness(a) == f


# --- python -m ocd_mpc search -----------------------------------------------------------

def head(stderr: str) -> str:
    """An error's text up to its first blank line (clap follows it with a usage line)."""
    return stderr.split("\n\n")[0].strip()


def both(tuner, capsys, args, tmp_path, dask="local:1"):
    """``tuner search ARGS`` and ``python -m ocd_mpc search ARGS --dask DASK`` (in this
    process: every case here is refused before a cluster starts): their exit statuses
    and error lines."""
    cli = run([tuner, "search", *args])
    code = main(["search", *map(str, args), "--dask", dask])
    err = capsys.readouterr().err
    return (cli.returncode, head(cli.stderr)), (code, head(err))


@pytest.mark.parametrize(
    "args",
    [
        ["--seed", "99999999999999999999999"],
        ["--seed", "-1"],
        ["--seed", "x"],
        ["--seed="],
        ["--seed"],
        ["--validate", "-1"],
        ["--validate", "99999999999999999999"],
        ["--budget", "-5"],
        ["--inits", "10000000000000000000000"],
        ["--sigma0", "abc"],
        ["--sigma0", "1_0"],
        ["--method", "grid"],
        ["--math", "quad"],
        ["--budget", "3", "--budget", "4"],
        ["--wind", "--wind"],
        ["--resume", "--force"],
        ["--bogus"],
        ["extra"],
    ],
)
def test_the_command_line_refuses_values_as_tuner_search_does(tuner, capsys, tmp_path, args):
    # An unknown scenario: a value that got through (as `--validate -1` did) fails at once.
    cli, mine = both(tuner, capsys, ["--scenario", "nope", "--out", tmp_path / "r.json", *args], tmp_path)
    assert cli[0] == 2 and cli == mine


def test_missing_arguments_are_named_as_tuner_search_names_them(tuner, capsys, tmp_path):
    cli = run([tuner, "search"])
    assert main(["search", "--dask", "local:1"]) == 2
    assert head(capsys.readouterr().err) == head(cli.stderr)


@pytest.mark.parametrize(
    "args",
    [
        ["--scenario", "finite-horizon", "--out", "{tmp}"],
        ["--scenario", "finite-horizon", "--budget", "0"],
        ["--scenario", "finite-horizon", "--budget", "18446744073709551615"],
        ["--scenario", "finite-horizon", "--inits", "0"],
        ["--scenario", "finite-horizon", "--sigma0", "nan"],
        ["--scenario", "finite-horizon", "--sigma0", "1e400"],
        ["--scenario", "finite-horizon", "--nominal-start", "--inits", "2"],
        ["--scenario", "finite-horizon", "--seed", "32343"],
        ["--scenario", "finite-horizon", "--seed", "18446744073709551615", "--validate", "10001"],
        ["--scenario", "finite-horizon", "--resume"],
        ["--scenario", "finite-horizon", "checkpoint"],
        ["--scenario", "finite-horizon", "lock"],
        # The order of `tuner search`'s checks: the held-out check before the checkpoint,
        # the settings before the lock.
        ["--scenario", "finite-horizon", "--seed", "32343", "checkpoint"],
        ["--scenario", "finite-horizon", "--budget", "0", "lock"],
    ],
)
def test_exit_statuses_and_messages_are_tuner_searchs(tuner, capsys, tmp_path, args):
    out = tmp_path / "r.json"
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    lock = None
    if "checkpoint" in args:
        args.remove("checkpoint")
        (tmp_path / "r.json.checkpoint").write_text("x")
    if "lock" in args:
        args.remove("lock")
        lock = o.OutputLock(out)
    if "--out" not in args:
        args += ["--out", out]
    try:
        cli, mine = both(tuner, capsys, args, tmp_path)
    finally:
        if lock is not None:
            lock.release()
    assert cli[0] in (1, 2) and cli == mine
    assert not out.exists() and not (tmp_path / "r.json.lock").exists()


@pytest.mark.parametrize("spec", ["garbage", "tcp://", "tcp://host", "tcp://host:port", "tcp://h:99999",
                                  "foo://h:1", "local:x", "local:0", "local:-1", "local:100000"])
def test_a_dask_value_that_is_no_address_is_a_usage_error(capsys, tmp_path, spec):
    code = main(["search", "--scenario", "finite-horizon", "--out", str(tmp_path / "r.json"),
                 "--dask", spec])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"error: --dask {spec}: "), err
    assert "Traceback" not in err and not list(tmp_path.iterdir())


def test_an_unreachable_scheduler_is_a_failure_reported_in_one_line(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "r.json"
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "1s"}
    r = subprocess.run(
        [sys.executable, "-m", "ocd_mpc", "search", "--scenario", "finite-horizon", "--budget", "2",
         "--validate", "0", "--out", str(out), "--dask", "tcp://127.0.0.1:1"],
        capture_output=True, text=True, env=env, timeout=60,
    )
    assert r.returncode == 1, r.stderr
    assert r.stderr.startswith(
        "error: --dask tcp://127.0.0.1:1: cannot connect to the Dask scheduler: "), r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not list(tmp_path.iterdir())
