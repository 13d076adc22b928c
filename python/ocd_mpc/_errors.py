"""The exceptions of ``ocd_mpc``: one hierarchy under :class:`Error`.

Each carries the text the command line prints after ``error:`` for the same mistake.
"""


class Error(Exception):
    """Any error of ocd_mpc."""


class InputError(Error, ValueError):
    """Bad input from Python: a shape, a NaN, a feature count, an unknown name."""


class ScenarioError(Error):
    """A scenario that cannot be loaded: an unknown name, a malformed TOML file."""


class SettingsError(Error):
    """Search settings out of range (budget, starts, sigma0, ...)."""


class RolloutError(Error):
    """A rollout that could not run."""


class FileError(Error, OSError):
    """A result file (or another file) that cannot be read, checked or written."""


class CheckpointError(Error):
    """A checkpoint journal that is not this search's, or is damaged."""


class OptimizerError(Error):
    """The optimizer refused (wrong candidates told, bad settings)."""


class LockedError(Error):
    """Another search is writing the same output."""


class ClusterError(Error):
    """The Dask cluster could not be reached (``--dask tcp://...``) or started
    (``--dask local:N``)."""


__all__ = [
    "Error",
    "InputError",
    "ScenarioError",
    "SettingsError",
    "RolloutError",
    "FileError",
    "CheckpointError",
    "OptimizerError",
    "LockedError",
    "ClusterError",
]
