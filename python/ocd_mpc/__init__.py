"""ocd_mpc: optimal cost design for MPC, from Python.

The project's scenarios, rollouts, batch fitness, CMA-ES and random search, and the
tuner's result files, computed by the project's own Rust code (the same bits as the
``host-sim`` and ``tuner`` command lines), with the GIL released during rollouts.

- :class:`Scenario` loads a built-in scenario or a TOML file; :func:`rollout` runs one
  recorded rollout (what ``host-sim run --json`` writes, steps as numpy arrays).
- :class:`Problem` is the fitness on a set of starts: ``Problem(sc).fitness(W)``, an
  N×F array of weights in, N fitness values out.
- :class:`Cmaes` and :class:`RandomSearch` are the project's optimizers as ask/tell.
- :class:`Tuning` lets any optimizer (pycma, Optuna, nevergrad) drive the fitness and
  writes the evaluations as a tuner result file (``tuner bake`` reads it).
- :class:`Search` is ``tuner search`` one generation at a time; ``python -m ocd_mpc
  search --dask ...`` runs it with the evaluations on a Dask cluster
  (:mod:`ocd_mpc.cluster`).

The package follows the command lines' rules: weights are refused as ``host-sim run
--weights`` refuses them, with its message (each an ``f32`` weight: finite, at most
3.4e38 in magnitude, 0 or at least 1.2e-38; not all zero); arrays of booleans, strings,
complex numbers or objects are refused (:class:`InputError` naming the argument), not
converted; and no result file gets weights that are not unit length. Every size is
bounded before anything is allocated for it (:class:`InputError` past a bound):

- :data:`MAX_DIMENSION` (1000): coordinates of an optimizer (``Cmaes``'s ``x0``,
  ``RandomSearch``'s ``n_features``) and of a vector to ``normalize``;
- :data:`MAX_BATCH` (1000000, the tuner's largest budget): rows of one batch (weights of
  one ``fitness``/``costs`` call, candidates told), ``Cmaes``'s popsize,
  ``RandomSearch.ask``'s count;
- :data:`MAX_VALUES` (100000000, 800 MB of float64): numbers in one array handed in or
  out, popsize × dimension of a generation, rollouts (rows × starts) of one call;
- :data:`MAX_STARTS` (10000, ``--inits`` and ``--validate``'s bound): start states.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Optional, Sequence, Union

import numpy as np

from ._errors import (
    CheckpointError,
    ClusterError,
    Error,
    FileError,
    InputError,
    LockedError,
    OptimizerError,
    RolloutError,
    ScenarioError,
    SettingsError,
)
from ._native import (
    MAX_BATCH,
    MAX_DIMENSION,
    MAX_STARTS,
    MAX_VALUES,
    Cmaes,
    OutputLock,
    Problem,
    RandomSearch,
    Scenario,
    Search,
    Tuning,
    block_costs,
    check_out,
    checkpoint_path,
    mean_costs,
    normalize,
    read_result_json,
    start_seed,
    test_seeds,
    version,
    write_result,
)

__version__ = "0.1.0"

PathLike = Union[str, "os.PathLike[str]"]


def _columns(steps: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """A list of step dicts as one dict of columns: numbers as numpy arrays (one row
    per step), the optional ``fault`` as a list of strings or ``None``."""
    keys = []
    for s in steps:
        for k in s:
            if k not in keys:
                keys.append(k)
    out: Dict[str, Any] = {}
    for k in keys:
        values = [s.get(k) for s in steps]
        if k == "fault":
            out[k] = values
        elif k == "t":
            out[k] = np.asarray(values, dtype=np.int64)
        else:
            out[k] = np.asarray(values, dtype=np.float32)
    if steps and "fault" not in out:
        out["fault"] = [None] * len(steps)
    return out


def rollout(
    scenario: Union[Scenario, str],
    weights: Union[str, Sequence[float], np.ndarray] = "true",
    *,
    start: Optional[Union[Sequence[float], np.ndarray]] = None,
    seed: Optional[int] = None,
    wind: bool = False,
    math: str = "libm",
) -> Dict[str, Any]:
    """One recorded closed-loop rollout: the dict ``host-sim run --json`` writes, with
    each outcome's ``steps`` as a dict of numpy arrays (one row per step: ``t``, the
    state (``robot`` for the car, ``state`` otherwise), ``control``, ``cost``,
    ``features``, ``predicted``; ``fault`` a list).

    ``weights``: ``"true"``, a name the scenario knows (the car: ``"paper"``) or one
    weight per feature. The start: ``start``, else the start of ``seed`` (as
    ``host-sim run --seed``), else the scenario's nominal start.
    """
    sc = scenario if isinstance(scenario, Scenario) else Scenario.load(scenario)
    r = json.loads(sc.rollout_json(weights, start=start, seed=seed, wind=wind, math=math))
    for o in r.get("outcomes", []):
        o["steps"] = _columns(o["steps"])
    return r


def read_result(path: PathLike) -> Dict[str, Any]:
    """Reads and checks a tuner result file (as ``tuner bake`` does): its content as a
    dict. Raises :class:`FileError` naming the file and the field at fault."""
    return json.loads(read_result_json(os.fspath(path)))


__all__ = [
    "MAX_BATCH",
    "MAX_DIMENSION",
    "MAX_STARTS",
    "MAX_VALUES",
    "CheckpointError",
    "ClusterError",
    "Cmaes",
    "Error",
    "FileError",
    "InputError",
    "LockedError",
    "OptimizerError",
    "OutputLock",
    "Problem",
    "RandomSearch",
    "RolloutError",
    "Scenario",
    "ScenarioError",
    "Search",
    "SettingsError",
    "Tuning",
    "block_costs",
    "check_out",
    "checkpoint_path",
    "mean_costs",
    "normalize",
    "read_result",
    "rollout",
    "start_seed",
    "test_seeds",
    "version",
    "write_result",
]
