"""Part 2 of issue 14: any optimizer. pycma's ask/tell and Optuna drive the batch
fitness of a scenario through ``ocd_mpc.Tuning``, and the evaluations, written as a
tuner result file, are baked by ``tuner bake``."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ocd_mpc as o
from conftest import run


def bake(tuner, tmp_path, result):
    """``tuner bake`` of one result file into a Rust module and a C header."""
    rs, h = tmp_path / "w.rs", tmp_path / "w.h"
    r = run([tuner, "bake", result, "--rust", rs, "--header", h, "--allow-worse"])
    assert r.returncode == 0, r.stderr
    return rs.read_text(), h.read_text()


def test_pycma_drives_the_batch_fitness_and_tuner_bakes_the_result(tuner, tmp_path):
    cma = pytest.importorskip("cma")
    t = o.Tuning("finite-horizon", seed=2, inits=2, budget=40, sigma0=0.05)
    es = cma.CMAEvolutionStrategy(t.x0, 0.05, {"seed": 2, "verbose": -9, "popsize": 8})
    while t.evaluations + es.popsize <= 40:
        X = es.ask()
        es.tell(X, list(t.fitness(np.array(X))))
    assert t.evaluations == 40
    # Every evaluation is recorded normalized, as the tuner's are, with its fitness.
    path = tmp_path / "pycma.json"
    t.write(path, validate=4)
    r = o.read_result(path)
    assert len(r["evaluations"]) == 40 and r["settings"]["budget"] == 40
    assert r["best"]["fitness"] == min(e["fitness"] for e in r["evaluations"])
    assert r["best"]["fitness"] <= es.result.fbest
    assert len(r["validation"]["starts"]) == 4
    p = o.Problem(o.Scenario.load("finite-horizon"), seed=2, inits=2)
    assert p.fitness(r["best"]["weights"]) == r["best"]["fitness"]
    rust, header = bake(tuner, tmp_path, path)
    assert "FINITE_HORIZON" in rust and "FINITE_HORIZON" in header
    with pytest.raises(o.SettingsError, match="budget of 40 evaluations is spent"):
        t.fitness(t.x0)


def test_optuna_drives_the_fitness_and_tuner_bakes_the_result(tuner, tmp_path):
    optuna = pytest.importorskip("optuna")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    t = o.Tuning("finite-horizon", seed=1, inits=1)
    names = t.feature_names
    x0 = t.x0

    def objective(trial):
        w = [x0[i] * np.exp(trial.suggest_float(n, -1.0, 1.0)) for i, n in enumerate(names)]
        return t.fitness(w)

    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=3))
    study.optimize(objective, n_trials=25)
    assert t.evaluations == 25
    assert t.best[1] == study.best_value
    path = tmp_path / "optuna.json"
    t.write(path, validate=3)
    r = json.loads(path.read_text())
    assert r["settings"]["budget"] == 25 and r["best"]["fitness"] == study.best_value
    rust, _ = bake(tuner, tmp_path, path)
    assert "FINITE_HORIZON" in rust


def test_a_tuning_without_evaluations_writes_nothing(tmp_path):
    t = o.Tuning("local-opt")
    with pytest.raises(o.SettingsError, match="no evaluation"):
        t.write(tmp_path / "r.json")
    assert not (tmp_path / "r.json").exists()
    with pytest.raises(o.InputError, match="7 features"):
        t.fitness([1.0, 2.0])
