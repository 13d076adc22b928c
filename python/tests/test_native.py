"""Part 1 of issue 14: the package's scenarios, rollouts, batch fitness, optimizers
and result files against the command lines, bit for bit, and its errors."""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import ocd_mpc as o
from conftest import ROOT, cli_search, run, without_provenance


def bits(xs) -> list:
    """Each float's bit pattern (so that a comparison is bit for bit)."""
    return [np.float64(x).view(np.uint64).item() for x in np.ravel(xs)]


def test_scenarios_load_by_name_and_file_and_text():
    sc = o.Scenario.load("replanning")
    assert sc.plant == "car" and len(sc.feature_names) == len(sc.true_weights)
    cp = o.Scenario.load(str(ROOT / "examples/cartpole/scenarios/swingup.toml")) if (
        ROOT / "examples/cartpole/scenarios/swingup.toml"
    ).exists() else o.Scenario.load("cartpole-swingup")
    assert cp.plant == "cartpole"
    again = o.Scenario.from_toml(sc.to_toml())
    assert again.to_toml() == sc.to_toml() and again.name == sc.name
    assert set(["finite-horizon", "local-opt", "replanning", "cartpole-swingup"]) <= set(
        o.Scenario.builtin_names()
    )


def test_errors_carry_the_command_lines_messages(tuner, tmp_path):
    r = run([tuner, "search", "--scenario", "nope", "--out", tmp_path / "r.json"])
    with pytest.raises(o.ScenarioError) as e:
        o.Scenario.load("nope")
    # The package knows the cart-pole's built-ins too: the same message, a longer list.
    cli, mine = r.stderr.strip(), f"error: {e.value}"
    assert cli.split("(")[0] == mine.split("(")[0] and cli.endswith(") and no such file")
    assert mine.endswith("cartpole-swingup, cartpole-swingup-lr2) and no such file")
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[robot]\nfriction = "high"\n')
    r = run([tuner, "search", "--scenario", bad, "--out", tmp_path / "r.json"])
    with pytest.raises(o.ScenarioError) as e:
        o.Scenario.load(str(bad))
    assert r.stderr.strip() == f"error: {e.value}"
    r = run([tuner, "search", "--scenario", "finite-horizon", "--budget", "0", "--out", tmp_path / "r.json"])
    with pytest.raises(o.SettingsError) as e:
        o.Search("finite-horizon", budget=0)
    assert r.stderr.strip() == f"error: {e.value}"
    assert isinstance(e.value, o.Error)


@pytest.mark.parametrize(
    "bad, words",
    [
        (np.ones((2, 3)), "3 values for 7 features"),
        # The command lines' message (`host-sim run --weights`), naming the row.
        ([[math.nan] * 7], r"weights\[0\]: weight 0: NaN is not a finite f32"),
        ([[0.0] * 7], "all zero"),
        (np.ones((2, 2, 7)), "3-dimensional"),
        ("x", "not an array of numbers"),
        ([[1.0, 2.0], [1.0]], "not an array of numbers"),
        (None, "not an array of numbers: Python objects"),
    ],
)
def test_bad_weights_raise_never_crash(bad, words):
    p = o.Problem(o.Scenario.load("finite-horizon"))
    with pytest.raises(o.InputError, match=words):
        p.fitness(bad)
    with pytest.raises(ValueError):
        p.costs(bad)


def test_bad_arguments_raise():
    sc = o.Scenario.load("finite-horizon")
    with pytest.raises(o.InputError, match="math"):
        o.Problem(sc, math="quad")
    with pytest.raises(o.SettingsError, match="--inits must be 1 to 10000"):
        o.Problem(sc, inits=0)
    with pytest.raises(o.InputError, match="starts"):
        o.Problem(sc, starts=[[0.0, 0.0]])
    with pytest.raises(o.InputError, match="finite"):
        o.Problem(sc, starts=[[0.0, 0.0, math.inf, 0.0]])
    with pytest.raises(o.SettingsError, match="has no wind"):
        o.Problem(o.Scenario.load("cartpole-swingup"), wind=True)
    with pytest.raises(o.OptimizerError, match="not finite"):
        o.Cmaes([math.nan] * 3)
    with pytest.raises(o.OptimizerError):
        o.Cmaes([1.0, 2.0], sigma0=-1.0)
    with pytest.raises(o.FileError):
        o.read_result("/nonexistent/r.json")
    with pytest.raises(OverflowError):
        o.Problem(sc, seed=-1)


def test_batch_fitness_is_the_cli_fitness_bit_for_bit(tuner, tmp_path):
    r = cli_search(tuner, tmp_path / "r.json", "--scenario", "local-opt", "--inits", "3",
                   "--seed", "2", "--budget", "20", "--math", "mixed")
    p = o.Problem(o.Scenario.load("local-opt"), seed=2, inits=3, math="mixed")
    assert np.array_equal(p.starts, np.array(r["starts"], dtype=np.float32))
    W = np.array([e["weights"] for e in r["evaluations"]])
    assert bits(p.fitness(W)) == bits([e["fitness"] for e in r["evaluations"]])
    assert bits([p.fitness(np.array(r["best"]["weights"]))]) == bits([r["best"]["fitness"]])
    assert bits([p.fitness(r["baseline"]["weights"])]) == bits([r["baseline"]["fitness"]])
    assert bits(o.mean_costs(p.costs(W))) == bits(p.fitness(W))
    # The committed result of the paper's scenario (written by `tuner reproduce`).
    c = json.loads((ROOT / "results/finite-horizon.json").read_text())
    s = c["settings"]
    p = o.Problem(o.Scenario.load(s["scenario"]), seed=s["seed"], inits=s["inits"], math=s["math"])
    assert bits([p.fitness(c["best"]["weights"])]) == bits([c["best"]["fitness"]])


def test_the_batch_fitness_releases_the_gil():
    p = o.Problem(o.Scenario.load("replanning"), inits=8)
    W = np.tile(o.normalize(o.Scenario.load("replanning").true_weights), (8, 1))
    ticks = 0
    stop = threading.Event()

    def count():
        nonlocal ticks
        while not stop.is_set():
            ticks += 1
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    start = time.monotonic()
    p.fitness(W)
    took = time.monotonic() - start
    stop.set()
    t.join()
    # With the GIL held for the whole call, the counter would not move.
    assert took > 0.02 and ticks >= 5, (took, ticks)


def test_rollout_is_host_sim_run_json(host_sim, cartpole_sim, tmp_path):
    for sim, scenario, seed in [(host_sim, "replanning", 3), (cartpole_sim, "cartpole-swingup", 2)]:
        out = tmp_path / f"{scenario}.json"
        r = run([sim, "run", "--scenario", scenario, "--weights", "true", "--seed", seed,
                 "--json", out, "--quiet"])
        assert r.returncode == 0, r.stderr
        cli = json.loads(out.read_text())
        mine = o.rollout(scenario, "true", seed=seed)
        assert bits([mine["true_cost"]]) == bits([cli["true_cost"]])
        for a, b in zip(mine["outcomes"], cli["outcomes"]):
            steps = a.pop("steps")
            want = b.pop("steps")
            assert a == b
            assert len(steps["t"]) == len(want)
            for k in want[0]:
                if k == "fault":
                    continue
                assert np.array_equal(steps[k], np.array([s[k] for s in want], dtype=steps[k].dtype)), k
        mine.pop("outcomes")
        cli.pop("outcomes")
        assert mine == cli


def test_cmaes_and_random_search_ask_tell_are_tuner_search(tuner, tmp_path):
    sc = o.Scenario.load("finite-horizon")
    p = o.Problem(sc, seed=4, inits=2)
    r = cli_search(tuner, tmp_path / "c.json", "--scenario", "finite-horizon", "--inits", "2",
                   "--seed", "4", "--budget", "27")
    es = o.Cmaes(o.normalize(sc.true_weights), 0.05, seed=4)
    mine = []
    while len(mine) < 27:
        X = es.ask()
        N = np.array([o.normalize(x) for x in X])
        f = p.fitness(N)
        es.tell(X, f)
        mine += [(list(n), v) for n, v in zip(N, f)]
    assert [(e["weights"], e["fitness"]) for e in r["evaluations"]] == mine
    # Pickled mid-search, it goes on the same.
    import pickle
    twin = pickle.loads(pickle.dumps(es))
    assert np.array_equal(twin.ask(), es.ask()) and twin.state_digest() == es.state_digest()
    with pytest.raises(o.OptimizerError):
        es.tell(es.ask()[:2], [1.0, 2.0])
    r = cli_search(tuner, tmp_path / "r.json", "--scenario", "finite-horizon", "--inits", "2",
                   "--seed", "4", "--budget", "18", "--method", "random")
    rs = o.RandomSearch(len(sc.feature_names), seed=4)
    X = np.vstack([rs.ask(), rs.ask()])
    N = np.array([o.normalize(x) for x in X])
    assert [e["weights"] for e in r["evaluations"]] == [list(n) for n in N]
    assert bits(p.fitness(N)) == bits([e["fitness"] for e in r["evaluations"]])


def test_search_in_python_is_tuner_search(cartpole_tuner, tmp_path):
    r = cli_search(cartpole_tuner, tmp_path / "r.json", "--scenario", "cartpole-swingup", "--seed", "3",
                   "--budget", "12", "--inits", "2", "--validate", "3")
    s = o.Search("cartpole-swingup", seed=3, budget=12, inits=2)
    s.run()
    assert without_provenance(s.result(validate=3)) == without_provenance(r)


def test_a_held_out_check_on_the_training_starts_is_refused():
    # Seed 32343 draws the held-out stream: its training starts are the held-out ones.
    s = o.Search("replanning", seed=32343, budget=3, inits=2)
    with pytest.raises(o.SettingsError, match="training start 0 is held-out start 0"):
        s.held_out(4)
    s.run()
    with pytest.raises(o.SettingsError, match="--validate 0"):
        s.result(validate=4)
    assert "validation" not in s.result(validate=0)
    t = o.Search("replanning", seed=32344, budget=3, inits=2)
    assert t.held_out(4)[0].shape[0] == 4
    # 2^64-1 held-out starts was a capacity-overflow panic (PanicException).
    with pytest.raises(o.SettingsError, match="at most 10000 held-out starts"):
        t.held_out(2**64 - 1)
    with pytest.raises(o.InputError, match="at most 10000"):
        o.test_seeds(2**64 - 1)
    assert len(o.test_seeds(10000)) == 10000


def test_result_files_read_and_write_through_the_tuners_types(tuner, tmp_path):
    path = tmp_path / "r.json"
    cli_search(tuner, path, "--scenario", "finite-horizon", "--budget", "9", "--validate", "2")
    r = o.read_result(path)
    o.write_result(tmp_path / "again.json", r)
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()
    r["evaluations"][0]["fitness"] = -1.0
    with pytest.raises(o.FileError, match=r"field `evaluations\[0\].fitness`"):
        o.write_result(tmp_path / "bad.json", r)
    assert not (tmp_path / "bad.json").exists()
    (tmp_path / "junk.json").write_text("{")
    with pytest.raises(o.FileError, match="not JSON"):
        o.read_result(tmp_path / "junk.json")


def test_a_rollout_of_bad_input_raises():
    sc = o.Scenario.load("replanning")
    n = len(sc.feature_names)
    for bad, words in [
        (np.ones((0, n)), "one vector expected, got 0 rows"),
        (np.ones((2, n)), "one vector expected, got 2 rows"),
        ("nonsense", "expected `true`"),
        ([1.0] * (n - 1), f"{n - 1} values for {n} features"),
    ]:
        with pytest.raises(o.InputError, match=words):
            o.rollout(sc, bad)
    with pytest.raises(o.InputError, match="one vector expected"):
        o.rollout(sc, "true", start=np.zeros((0, 4)))
    with pytest.raises(o.InputError, match="start or a seed"):
        o.rollout(sc, "true", start=[0.0, 0.0, 1.0, 0.0], seed=1)
    with pytest.raises(o.InputError, match="no wind"):
        o.rollout("cartpole-swingup", "true", wind=True)
