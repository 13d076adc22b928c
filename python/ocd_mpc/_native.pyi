"""Type stubs of ``ocd_mpc._native``, the Rust half of ``ocd_mpc`` (see its docs)."""

from os import PathLike
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike[str]]
_Floats = Union[Sequence[float], Sequence[Sequence[float]], npt.ArrayLike]
_F64 = npt.NDArray[np.float64]
_F32 = npt.NDArray[np.float32]

# The limits every size is checked against before anything is allocated for it (past
# one: ``InputError``). Arrays are of real numbers (floats or integers); booleans,
# strings, complex numbers and objects raise ``InputError`` naming the argument.

#: The most coordinates of an optimizer (``Cmaes``'s ``x0``, ``RandomSearch``'s
#: ``n_features``) and of a vector to ``normalize``: 1000.
MAX_DIMENSION: int
#: The most rows of one batch (weights of one ``fitness``/``costs``/``block_costs``
#: call, candidates told), ``Cmaes``'s popsize and ``RandomSearch.ask``'s count:
#: 1000000, the tuner's largest budget.
MAX_BATCH: int
#: The most numbers in one array handed in or out, popsize × dimension of a
#: generation, and rollouts (weight rows × starts) of one call: 100000000 (800 MB of
#: float64).
MAX_VALUES: int
#: The most start states of a ``Problem`` or ``block_costs`` (``--inits`` 1 to 10000,
#: ``--validate`` at most 10000): 10000.
MAX_STARTS: int

class Scenario:
    """A scenario of one plant: a built-in or a TOML file."""

    @staticmethod
    def load(name_or_path: str) -> Scenario:
        """A built-in scenario by name, or else a scenario file (TOML) by path."""
    @staticmethod
    def from_toml(text: str) -> Scenario:
        """A scenario from the text of a scenario file."""
    @staticmethod
    def builtin_names() -> List[str]:
        """The names of the built-in scenarios."""
    @property
    def name(self) -> str:
        """The scenario's name."""
    @property
    def given(self) -> str:
        """The scenario as it was given (a built-in name or a path)."""
    @property
    def description(self) -> str:
        """One line on what the scenario is."""
    @property
    def plant(self) -> str:
        """The plant's name (``car`` for the paper's scenarios)."""
    @property
    def feature_names(self) -> List[str]:
        """The feature names, in the order of every weight vector."""
    @property
    def state_names(self) -> List[str]:
        """The state entries' names."""
    @property
    def control_names(self) -> List[str]:
        """The control entries' names."""
    @property
    def true_weights(self) -> _F64:
        """The true cost's weights (not normalized)."""
    @property
    def nominal_start(self) -> _F32:
        """The nominal start state."""
    @property
    def has_wind(self) -> bool:
        """Whether the scenario has wind."""
    @property
    def search_defaults(self) -> Dict[str, Any]:
        """The scenario file's search defaults: ``{"inits": ..., "sigma0": ...}``."""
    def to_toml(self) -> str:
        """The scenario as canonical TOML text."""
    def sample_start(self, seed: int) -> _F32:
        """A start drawn from the scenario's distribution with ``seed``."""
    def named_weights(self, name: str) -> Optional[_F64]:
        """Weights the scenario names (``"true"``; the car: ``"paper"``), or ``None``."""
    def rollout_json(
        self,
        weights: Union[str, _Floats],
        *,
        start: Optional[_Floats] = None,
        seed: Optional[int] = None,
        wind: bool = False,
        math: str = "libm",
    ) -> str:
        """One recorded rollout as the JSON text of ``host-sim run --json``."""

class Problem:
    """The fitness of a scenario on a fixed set of starts (``tuner search``'s)."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        seed: int = 1,
        inits: Optional[int] = None,
        nominal_start: bool = False,
        wind: bool = False,
        math: str = "libm",
        starts: Optional[_Floats] = None,
        wind_seeds: Optional[Sequence[Optional[int]]] = None,
    ) -> None:
        """The training starts of ``tuner search --seed SEED --inits INITS``, or the
        given ``starts`` (at most ``MAX_STARTS``) with their ``wind_seeds``."""
    @staticmethod
    def for_search(
        scenario: Union[Scenario, str],
        *,
        method: str = "cmaes",
        budget: int = 85,
        inits: Optional[int] = None,
        nominal_start: bool = False,
        seed: int = 1,
        wind: bool = False,
        math: str = "libm",
        sigma0: Optional[float] = None,
        ipop: bool = False,
    ) -> Problem:
        """The problem of ``Search(scenario, ...)``, its settings checked as ``tuner
        search`` checks them before any rollout (``SettingsError``, ``ScenarioError``)."""
    def held_out_starts(self, n: int) -> _F32:
        """The ``n`` held-out starts of ``--validate n``; ``SettingsError`` (the tuner's
        message) for 0, above 10000, or one that is one of this problem's starts."""
    @property
    def starts(self) -> _F32:
        """The start states, an M×S array."""
    @property
    def wind_seeds(self) -> List[Optional[int]]:
        """Each start's wind seed (``None``: no wind)."""
    @property
    def math(self) -> str:
        """The controller's math."""
    @property
    def num_features(self) -> int:
        """The number of features."""
    def fitness(self, weights: _Floats) -> Any:
        """The fitness of each row of an N×F array (an N array; a float for one
        vector): the mean true cost over the starts, the same bits as ``tuner search``.
        N at most ``MAX_BATCH``, N × starts at most ``MAX_VALUES``; weights refused as
        ``host-sim run --weights`` refuses them (not ``f32`` weights: beyond 3.4e38,
        nonzero below 1.2e-38, not finite; all zero), with its message."""
    def costs(self, weights: _Floats) -> _F64:
        """The N×M true costs of each (row, start) (the limits and checks of
        ``fitness``)."""

def block_costs(
    scenario_toml: str,
    weights: _Floats,
    starts: _Floats,
    wind_seeds: Sequence[Optional[int]],
    math: str = "libm",
) -> _F64:
    """A Dask worker's task: the N×M true costs of weights × starts of a scenario given
    as canonical TOML (the limits and checks of ``Problem.fitness``)."""

def mean_costs(costs: _Floats) -> _F64:
    """Each row's mean, summed in start order (``tuner search``'s fitness); at most
    ``MAX_VALUES`` costs."""

def normalize(weights: _Floats) -> _F64:
    """``w / |w|``, as the tuner normalizes its candidates, of at most ``MAX_DIMENSION``
    weights; weights the command lines refuse raise ``InputError`` with their message,
    and so does a result with a weight that is 0 or subnormal in ``f32``: the result is
    always unit length."""

def test_seeds(n: int) -> List[int]:
    """The seeds of the first ``n`` held-out test starts."""

def start_seed(seed: int, j: int) -> int:
    """The seed of training start ``j`` of search seed ``seed``."""

class Cmaes:
    """The project's CMA-ES as an ask/tell object (picklable)."""

    def __init__(
        self,
        x0: _Floats,
        sigma0: float = 0.05,
        *,
        seed: int = 1,
        popsize: Optional[int] = None,
        ipop: bool = False,
    ) -> None:
        """CMA-ES from mean ``x0`` (at most ``MAX_DIMENSION`` coordinates) with step size
        ``sigma0``, seeded by ``seed``; ``popsize`` 2 to ``MAX_BATCH`` with popsize × n
        at most ``MAX_VALUES`` (``InputError`` past them)."""
    def ask(self) -> _F64:
        """The next generation's candidates, a λ×n array (``InputError`` if IPOP's
        restarts grew λ past ``MAX_BATCH`` or λ × n past ``MAX_VALUES``)."""
    def tell(self, candidates: _Floats, fitness: _Floats) -> None:
        """Tells the fitness of the asked candidates (lower is better)."""
    @property
    def popsize(self) -> int:
        """The population size of the next generation."""
    @property
    def dimension(self) -> int:
        """The dimension n."""
    @property
    def generation(self) -> int:
        """Generations told so far."""
    @property
    def evaluations(self) -> int:
        """Candidates told so far."""
    @property
    def sigma(self) -> float:
        """The step size."""
    @property
    def mean(self) -> _F64:
        """The distribution's mean."""
    @property
    def best(self) -> Optional[Tuple[_F64, float]]:
        """The best candidate told so far and its fitness."""
    def should_stop(self) -> Optional[str]:
        """Why the optimizer would stop now, or ``None``."""
    def state_digest(self) -> str:
        """The checksum of the optimizer's state."""
    def to_json(self) -> str:
        """The whole state as JSON."""
    @staticmethod
    def from_json(text: str) -> Cmaes:
        """An optimizer from ``to_json``'s text (``InputError`` for a dimension or
        popsize past the limits of ``Cmaes(...)``)."""

class RandomSearch:
    """The project's random search as an ask/tell object."""

    def __init__(self, n_features: int, *, seed: int = 1) -> None:
        """Random unit vectors in ``n_features`` dimensions (1 to ``MAX_DIMENSION``) from
        seed ``seed``."""
    @property
    def popsize(self) -> int:
        """The tuner's population size."""
    def ask(self, count: Optional[int] = None) -> _F64:
        """``count`` new unit vectors (at most ``MAX_BATCH``, count × n at most
        ``MAX_VALUES``), a count×n array."""
    def tell(self, candidates: _Floats, fitness: _Floats) -> None:
        """Tells the fitness of candidates (the best is kept)."""
    @property
    def best(self) -> Optional[Tuple[_F64, float]]:
        """The best candidate told so far and its fitness."""

class Tuning:
    """A fitness for any optimizer, recorded and written as a tuner result file."""

    def __init__(
        self,
        scenario: Union[Scenario, str],
        *,
        seed: int = 1,
        inits: Optional[int] = None,
        nominal_start: bool = False,
        wind: bool = False,
        math: str = "libm",
        budget: Optional[int] = None,
        method: str = "cmaes",
        sigma0: Optional[float] = None,
    ) -> None:
        """A tuning of ``scenario`` on the starts of ``tuner search --seed --inits``."""
    def fitness(self, weights: _Floats) -> Any:
        """The fitness of each row (normalized first, as ``normalize``: the weights it
        refuses are refused), recorded."""
    @property
    def baseline(self) -> float:
        """The true weights' fitness."""
    @property
    def x0(self) -> _F64:
        """The true weights, normalized."""
    @property
    def num_features(self) -> int:
        """The number of features."""
    @property
    def feature_names(self) -> List[str]:
        """The feature names."""
    @property
    def evaluations(self) -> int:
        """Evaluations recorded so far."""
    @property
    def best(self) -> Optional[Tuple[_F64, float]]:
        """The best evaluation so far."""
    def result(self, validate: int = 24) -> Dict[str, Any]:
        """The result file's content, with the held-out check on ``validate`` starts."""
    def result_json(self, validate: int = 24) -> str:
        """The result file's JSON text."""
    def write(self, path: _Path, validate: int = 24) -> None:
        """Writes the result file atomically."""

class Search:
    """``tuner search`` one generation at a time, its fitness here or elsewhere."""

    def __init__(
        self,
        scenario: Union[Scenario, str],
        *,
        method: str = "cmaes",
        budget: int = 85,
        inits: Optional[int] = None,
        nominal_start: bool = False,
        seed: int = 1,
        wind: bool = False,
        math: str = "libm",
        sigma0: Optional[float] = None,
        ipop: bool = False,
        resume: Optional[_Path] = None,
    ) -> None:
        """A search with ``tuner search``'s arguments; ``resume``: a checkpoint."""
    def step(
        self,
        evaluate: Optional[Callable[[_F64], _Floats]] = None,
        checkpoint: Optional[_Path] = None,
    ) -> bool:
        """Runs one generation; ``False`` once the budget is spent."""
    def run(self, checkpoint: Optional[_Path] = None) -> None:
        """Runs the generations left here."""
    @property
    def done(self) -> bool:
        """Whether the budget is spent."""
    @property
    def evaluations(self) -> int:
        """Evaluations done so far."""
    @property
    def budget(self) -> int:
        """The budget."""
    @property
    def best_fitness(self) -> float:
        """The best fitness so far."""
    @property
    def warnings(self) -> List[str]:
        """The warnings of a resume."""
    @property
    def scenario_toml(self) -> str:
        """The scenario's canonical TOML."""
    @property
    def starts(self) -> _F32:
        """The training starts."""
    @property
    def wind_seeds(self) -> List[Optional[int]]:
        """Each training start's wind seed."""
    @property
    def math(self) -> str:
        """The controller's math."""
    def held_out(self, n: int) -> Tuple[_F32, List[Optional[int]]]:
        """The held-out starts of ``--validate n`` and their wind seeds."""
    def validation_weights(self) -> _F64:
        """The true weights and the best, a 2×F array."""
    def result(self, validate: int = 24, costs: Optional[_Floats] = None) -> Dict[str, Any]:
        """The result file's content, with the held-out check."""
    def result_json(self, validate: int = 24, costs: Optional[_Floats] = None) -> str:
        """The result file's JSON text."""

def read_result_json(path: _Path) -> str:
    """Reads and checks a tuner result file; its JSON text."""

def write_result(path: _Path, result: Union[str, Dict[str, Any]]) -> None:
    """Checks result-file content (as the tuner reads it, and every weight vector unit
    length: ``FileError`` naming the field) and writes it atomically."""

def checkpoint_path(out: _Path) -> Path:
    """``<out>.checkpoint``."""

def check_out(out: _Path) -> None:
    """Refuses an ``--out`` the result cannot be written to."""

class OutputLock:
    """The lock of a search's output (``<out>.lock``)."""

    def __init__(self, out: _Path) -> None:
        """Takes the lock, or raises ``LockedError``."""
    def release(self) -> None:
        """Releases the lock."""
    def __enter__(self) -> OutputLock: ...
    def __exit__(self, *args: Any) -> None: ...

def version() -> str:
    """The tuner's version line."""
