"""Searches on a Dask cluster: the fitness of each generation farmed out in chunks.

The fitness of ocd-mpc is a pure function (scenario, weights, start) → true cost, so a
generation's N candidates × M starts rollouts split into independent tasks: blocks of
candidates × starts, each computed on a worker by :func:`ocd_mpc.block_costs` from the
scenario's canonical TOML (no file is needed on the workers), the block's weights, its
start states and their wind seeds. The client assembles the N×M costs and takes each
row's mean in start order with :func:`ocd_mpc.mean_costs`, the tuner's own expression,
so the fitness — and the whole search — is the same bits as ``tuner search``.

A worker that dies mid-generation loses only its tasks: Dask's scheduler runs them again
on another worker (``retries`` counts failures of the task itself; a worker's death is
counted by the scheduler's ``allowed-failures``), and since every task is a pure
function, the result does not change.
"""

from __future__ import annotations

import re
from typing import Any, Callable, List, Optional, Sequence, Tuple

import numpy as np

from . import _native

#: The fewest rollouts per task of the automatic chunk size: Dask's overhead per task
#: measured 2–5 ms on a LocalCluster, a car rollout 3–9 ms (the README's "Python and
#: Dask"), so 6 rollouts keep the overhead near 10 % of a task's time or below.
MIN_CHUNK = 6


def auto_chunk(rollouts: int, workers: int) -> int:
    """The automatic chunk size of a generation of ``rollouts`` on ``workers``: two
    tasks per worker (so that a slow or lost worker's share is taken by the others),
    but no fewer than :data:`MIN_CHUNK` rollouts per task."""
    per = -(-rollouts // max(1, 2 * workers))
    return max(MIN_CHUNK, per)


#: The most workers of ``--dask local:N`` (each a process).
MAX_LOCAL_WORKERS = 1024

#: The schemes of a scheduler address that :func:`check_dask` accepts (Dask's
#: communication backends; an address without one is ``tcp``).
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def check_dask(spec: str) -> None:
    """Refuses a ``--dask`` value that is neither ``local:N`` (1 ≤ N ≤
    :data:`MAX_LOCAL_WORKERS`) nor a scheduler address ``[scheme://]host:port`` (the
    scheme one of :data:`SCHEMES`, ``tcp`` by default; the port 1 to 65535), with an
    :class:`ocd_mpc.InputError`, before anything is started or connected to."""
    if spec.startswith("local:"):
        n = spec[len("local:"):]
        if not re.fullmatch(r"[0-9]+", n) or not 1 <= int(n) <= MAX_LOCAL_WORKERS:
            raise _native_input(
                f"--dask {spec}: local:N needs N ≥ 1 workers (at most {MAX_LOCAL_WORKERS})"
            )
        return
    scheme, sep, location = spec.partition("://")
    if not sep:
        scheme, location = "tcp", spec
    bad = _native_input(
        f"--dask {spec}: not a Dask scheduler address (tcp://host:port, e.g. "
        "tcp://127.0.0.1:8786) nor local:N (a LocalCluster of N workers)"
    )
    if scheme not in SCHEMES:
        raise bad
    if scheme in ("inproc", "ucx"):
        if not location:
            raise bad
        return
    m = re.fullmatch(r"(\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+):([0-9]{1,5})", location)
    if m is None or not 1 <= int(m.group(2)) <= 65535:
        raise bad


def connect(spec: str, *, rayon_threads: int = 1) -> Tuple[Any, Optional[Any]]:
    """A Dask client for ``spec`` (checked by :func:`check_dask`): ``local:N`` starts a
    :class:`distributed.LocalCluster` of N worker processes (one thread each,
    nanny-managed; each worker's rollouts on ``rayon_threads`` Rust threads), anything
    else is a scheduler address (``tcp://host:8786``), connected to within Dask's
    ``distributed.comm.timeouts.connect`` (30 s by default; the environment variable
    ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT`` sets it). Returns ``(client,
    cluster)``; the cluster is ``None`` for an address. A scheduler that cannot be
    reached or a cluster that cannot start raises :class:`ocd_mpc.ClusterError`."""
    from distributed import Client, LocalCluster

    from ._errors import ClusterError

    check_dask(spec)
    if spec.startswith("local:"):
        n = int(spec[len("local:"):])
        try:
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                env={"RAYON_NUM_THREADS": str(rayon_threads)},
            )
        except (OSError, RuntimeError, TimeoutError) as e:
            raise ClusterError(f"--dask {spec}: the LocalCluster did not start: {e}") from None
        try:
            return Client(cluster), cluster
        except (OSError, RuntimeError, TimeoutError) as e:
            cluster.close()
            raise ClusterError(f"--dask {spec}: cannot connect to the LocalCluster: {e}") from None
    try:
        return Client(spec), None
    except (OSError, TimeoutError, ValueError, TypeError) as e:
        raise ClusterError(f"--dask {spec}: cannot connect to the Dask scheduler: {e}") from None


def _native_input(msg: str) -> Exception:
    from ._errors import InputError

    return InputError(msg)


def blocks(n: int, m: int, chunk: int) -> List[Tuple[slice, slice]]:
    """The (candidates, starts) blocks of an n×m generation with about ``chunk``
    rollouts each: whole rows of starts (several candidates per block) when a row is
    shorter than ``chunk``, else one candidate and ``chunk`` starts per block."""
    if chunk < 1:
        raise _native_input("chunk: at least 1 rollout per task")
    out: List[Tuple[slice, slice]] = []
    if m <= chunk:
        rows = max(1, chunk // m)
        for i in range(0, n, rows):
            out.append((slice(i, min(n, i + rows)), slice(0, m)))
    else:
        for i in range(n):
            for j in range(0, m, chunk):
                out.append((slice(i, i + 1), slice(j, min(m, j + chunk))))
    return out


class DaskEvaluator:
    """The fitness of a search's candidates on a Dask cluster.

    ``chunk``: rollouts per task (``None``: :func:`auto_chunk` of each batch on the
    workers connected then).

    ``evaluator(candidates)`` (an N×F array) returns the N fitness values on the
    search's starts; :meth:`costs` gives the N×M costs on any starts. ``on_submit`` (for
    tests) is called with the list of futures of each batch once it is submitted.
    """

    def __init__(
        self,
        client: Any,
        scenario_toml: str,
        starts: np.ndarray,
        wind_seeds: Sequence[Optional[int]],
        math: str,
        *,
        chunk: Optional[int] = None,
        retries: int = 2,
        on_submit: Optional[Callable[[List[Any]], None]] = None,
    ) -> None:
        self.client = client
        self.scenario_toml = scenario_toml
        self.starts = np.asarray(starts, dtype=np.float32)
        self.wind_seeds = list(wind_seeds)
        self.math = math
        self.chunk = chunk
        self.retries = retries
        self.on_submit = on_submit
        #: Tasks submitted so far.
        self.tasks = 0

    def costs(
        self,
        weights: np.ndarray,
        starts: Optional[np.ndarray] = None,
        wind_seeds: Optional[Sequence[Optional[int]]] = None,
    ) -> np.ndarray:
        """The N×M true costs of each (row of ``weights``, start) on the cluster (the
        search's starts unless given)."""
        w = np.asarray(weights, dtype=np.float64)
        s = self.starts if starts is None else np.asarray(starts, dtype=np.float32)
        winds = self.wind_seeds if wind_seeds is None else list(wind_seeds)
        n, m = w.shape[0], s.shape[0]
        chunk = self.chunk
        if chunk is None:
            workers = len(self.client.scheduler_info().get("workers", {}))
            chunk = auto_chunk(n * m, workers)
        parts = blocks(n, m, chunk)
        futures = [
            self.client.submit(
                _native.block_costs,
                self.scenario_toml,
                w[rs],
                s[cs],
                winds[cs],
                self.math,
                pure=False,
                retries=self.retries,
            )
            for rs, cs in parts
        ]
        self.tasks += len(futures)
        if self.on_submit is not None:
            self.on_submit(futures)
        results = self.client.gather(futures)
        out = np.empty((n, m), dtype=np.float64)
        for (rs, cs), r in zip(parts, results):
            out[rs, cs] = r
        return out

    def __call__(self, candidates: np.ndarray) -> np.ndarray:
        """The fitness of each candidate: each row's mean cost, the tuner's
        expression (:func:`ocd_mpc.mean_costs`)."""
        return _native.mean_costs(self.costs(candidates))
