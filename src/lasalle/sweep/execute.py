"""Where a sweep's chunks run: in this process, or on a Dask distributed cluster.

* :class:`InProcess` (default): the chunks run one after another in this process; each one is
  a batched :func:`lasalle.simulate` call, which already spreads its runs over every core with
  threads (the compiled kernel releases the GIL), so nothing runs on top of it.
* :class:`DaskCluster`: the chunks are Dask tasks on an existing ``distributed`` cluster
  (``tcp://HOST:PORT``).  Workers compute, this process writes: only the metrics of a chunk
  travel back, and the store is written by the one process that owns it, so the workers need
  no shared file system.  A worker that dies takes its running chunks with it; the scheduler
  runs them again elsewhere (``distributed.scheduler.allowed-failures``, default 3).
* :class:`LocalDaskCluster`: the same on a ``distributed.LocalCluster`` of ``n_workers``
  single-threaded worker processes started for the sweep.

Numba compiles on a worker's first chunk; the on-disk cache (``__pycache__``) is shared by
workers on one machine, so only the first of them compiles.
"""

from __future__ import annotations

import contextlib
import itertools
import socket
import urllib.parse
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import ParameterError
from .chunk import ChunkTask, RunSettings, run_chunk
from .metrics import Metric


@dataclass(frozen=True)
class InProcess:
    """Run the chunks in this process, one after another, each on all local cores."""


@dataclass(frozen=True)
class DaskCluster:
    """Send the chunks to an existing Dask distributed scheduler.

    Parameters
    ----------
    address : str
        The scheduler, ``tcp://HOST:PORT``.
    in_flight : int
        Most chunks submitted and not yet stored (bounds the memory of this process), >= 1.
    timeout : float
        Seconds to wait for the scheduler to answer.

    Raises
    ------
    ParameterError
        If the address is not ``SCHEME://HOST:PORT`` or ``in_flight < 1``.
    """

    address: str
    in_flight: int = 32
    timeout: float = 30.0

    def __post_init__(self) -> None:
        if not isinstance(self.address, str) or "://" not in self.address or ":" not in self.address.split("://", 1)[1]:
            raise ParameterError(f"a Dask scheduler address is written tcp://HOST:PORT; got {self.address!r}")
        _check_in_flight(self.in_flight)


@dataclass(frozen=True)
class LocalDaskCluster:
    """Start a local Dask cluster of ``n_workers`` single-threaded processes for the sweep.

    Raises
    ------
    ParameterError
        If ``n_workers < 1`` or ``in_flight < 1``.
    """

    n_workers: int
    in_flight: int = 32

    def __post_init__(self) -> None:
        if isinstance(self.n_workers, bool) or not isinstance(self.n_workers, int) or self.n_workers < 1:
            raise ParameterError(f"n_workers must be an integer >= 1; got {self.n_workers!r}")
        _check_in_flight(self.in_flight)


Execution = InProcess | DaskCluster | LocalDaskCluster


def _check_in_flight(n: Any) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"in_flight must be an integer >= 1; got {n!r}")


class _Local:
    """In-process executor."""

    def run_chunks(self, tasks: Iterable[ChunkTask], settings: RunSettings, metrics: tuple[Metric, ...],
                   key: str) -> Iterator[tuple[int, dict[str, Any]]]:
        for t in tasks:
            yield t.chunk, run_chunk(t, settings, metrics)

    def map(self, fn: Callable[..., Any], args: Sequence[tuple[Any, ...]],
            done: Callable[[int], None] | None = None) -> list[Any]:
        """``[fn(*a) for a in args]``; ``done(k)`` after each of the ``k`` results."""
        out = []
        for a in args:
            out.append(fn(*a))
            if done is not None:
                done(len(out))
        return out


class _Dask:
    """Executor on a ``distributed.Client``."""

    def __init__(self, client: Any, in_flight: int) -> None:
        self.client = client
        self.in_flight = in_flight

    def run_chunks(self, tasks: Iterable[ChunkTask], settings: RunSettings, metrics: tuple[Metric, ...],
                   key: str) -> Iterator[tuple[int, dict[str, Any]]]:
        from distributed import as_completed

        it = iter(tasks)
        chunk_of: dict[Any, int] = {}

        def submit(t: ChunkTask) -> Any:
            f = self.client.submit(run_chunk, t, settings, metrics, key=f"lasalle-sweep-{key}-{t.chunk}", pure=False)
            chunk_of[f.key] = t.chunk
            return f

        pending = as_completed([submit(t) for t in itertools.islice(it, self.in_flight)])
        try:
            for fut in pending:
                values = fut.result()  # a task's own error (e.g. ParameterError) is raised here
                chunk = chunk_of.pop(fut.key)
                fut.release()
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(submit(nxt))
                yield chunk, values
        finally:
            for f in list(pending.futures):
                f.cancel()

    def map(self, fn: Callable[..., Any], args: Sequence[tuple[Any, ...]],
            done: Callable[[int], None] | None = None) -> list[Any]:
        """``fn`` over ``args`` on the cluster, results in order; ``done(k)`` as they arrive."""
        from distributed import as_completed

        if not args:
            return []
        futures = self.client.map(fn, *zip(*args), pure=False)
        try:
            for k, _ in enumerate(as_completed(futures), start=1):
                if done is not None:
                    done(k)
            return self.client.gather(futures)
        finally:
            for f in futures:
                f.cancel()


def _probe(address: str, timeout: float) -> None:
    """Open and close one TCP connection to a ``tcp://`` or ``tls://`` scheduler address, so that
    a refused connection (nothing listens there) is reported at once instead of being retried
    until the timeout; other schemes are left to ``distributed``.

    Raises
    ------
    OSError
        If the connection is refused, or cannot be made within ``timeout`` seconds.
    """
    parts = urllib.parse.urlsplit(address)
    if parts.scheme not in ("tcp", "tls") or parts.hostname is None:
        return
    try:
        port = parts.port
    except ValueError:
        return  # not a number: distributed says so
    if port is None:
        return
    with socket.create_connection((parts.hostname, port), timeout=timeout):
        pass


@contextlib.contextmanager
def open_executor(execution: Execution) -> Iterator[_Local | _Dask]:
    """The executor of ``execution``, connected (and, for a local cluster, started) for the sweep.

    Raises
    ------
    ParameterError
        If ``execution`` is not one of the three, or the Dask scheduler cannot be reached.
    """
    if isinstance(execution, InProcess):
        yield _Local()
        return
    if isinstance(execution, DaskCluster):
        import dask
        from distributed import Client

        try:
            _probe(execution.address, execution.timeout)
            # distributed retries a refused connection until its connect timeout (30 s by default)
            with dask.config.set({"distributed.comm.timeouts.connect": f"{execution.timeout}s"}):
                client = Client(execution.address, timeout=execution.timeout)
        except (OSError, TimeoutError) as e:
            raise ParameterError(
                f"cannot reach the Dask scheduler at {execution.address} ({type(e).__name__}: {e}); "
                "start one with 'dask scheduler' or run in-process"
            ) from None
        with client:
            yield _Dask(client, execution.in_flight)
        return
    if isinstance(execution, LocalDaskCluster):
        from distributed import Client, LocalCluster

        with LocalCluster(n_workers=execution.n_workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            yield _Dask(client, execution.in_flight)
        return
    raise ParameterError(
        f"execution must be InProcess(), DaskCluster(address) or LocalDaskCluster(n_workers); got {execution!r}"
    )
