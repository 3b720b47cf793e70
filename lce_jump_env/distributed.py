"""Where the chunks of a sweep run: here, one after another (the default), or as Ray tasks on a
cluster.

A sweep cuts its rows (one run each) into chunks and hands them to an *executor*; every chunk
runs the same function on both paths (for the sweeps, the numba batch kernel of
:func:`lce_jump_env.analysis.runs.run_many`), so a row's result does not depend on where it ran, nor
with which other rows: the results on a cluster are those of the local run, bit for bit.

* :class:`LocalExecutor` runs the chunks in order in this process (the numba threads share the
  rows of each chunk dynamically, see :func:`lce_jump_env.analysis.runs.run_many`).
* :class:`RayExecutor` sends them to a Ray cluster as tasks, a bounded number in flight, and
  yields each as it finishes: the sweep caches it and advances its progress bar at once, so a
  Ctrl-C on the driver keeps every finished chunk. A task whose worker or node dies is retried
  (``max_retries``); only its chunk is lost and recomputed.

:func:`ray_session` connects (``"local"``: starts an in-process Ray for the run and stops it at
the end; else the address of a running cluster) and makes its executor the current one
(:func:`current_executor`) for the sweeps run inside it. Ray is optional: nothing here imports
it until a session is asked for (``pip install -e '.[ray]'``).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import os
import socket
from typing import Any, Callable, Iterable, Iterator

__all__ = [
    "ENV_VAR",
    "INSTALL_HINT",
    "DistributedError",
    "LocalExecutor",
    "RayExecutor",
    "current_executor",
    "maybe_ray",
    "ray_address",
    "ray_session",
    "require_ray",
]

#: the environment variable that does what ``--ray ADDRESS`` does
ENV_VAR = "LCE_RAY_ADDRESS"
INSTALL_HINT = "install the extra: pip install -e '.[ray]'"


class DistributedError(RuntimeError):
    """Ray missing, a cluster that cannot be reached, or a task that failed for good."""


class LocalExecutor:
    """Runs every chunk here, in order (what the sweeps always did)."""

    name = "local"
    cpus = 1

    def chunk_rows(self, n: int, block: int) -> int:
        """Rows per chunk for ``n`` rows: the sweep's own block (one kernel call each)."""
        return max(1, block)

    def imap(self, fn: Callable[..., Any], chunks: Iterable[tuple], *common: Any
             ) -> Iterator[tuple[int, Any]]:
        """``(k, fn(*chunks[k], *common))`` for every chunk, in order."""
        for k, args in enumerate(chunks):
            yield k, fn(*args, *common)


def _run_task(fn: Callable[..., Any], threads: int, *args: Any) -> Any:
    """One chunk on a Ray worker, its numba threads limited to the task's CPUs."""
    import numba

    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    return fn(*args)


class RayExecutor:
    """Runs chunks as Ray tasks on the connected cluster (``ray.init`` done by the caller, e.g.
    :func:`ray_session`).

    ``cpus_per_task`` CPUs each (numba uses as many threads), at most ``window`` tasks in
    flight (default four per CPU of the cluster), each retried ``max_retries`` times if its
    worker dies. Chunks are small (:meth:`chunk_rows`: about eight per CPU) so that uneven
    rows, runs that settle early against runs that stay chaotic, do not leave CPUs idle: an
    idle worker takes the next chunk. Tasks are placed with Ray's ``SPREAD`` strategy: with
    the default (``DEFAULT``, which packs tasks on the driver's node first) a sweep on two
    one-CPU nodes ran most of its tasks on the head (measured: 14 of 16 tasks, 4.3 s where
    SPREAD takes 2.5 s).
    """

    name = "ray"

    def __init__(self, *, cpus_per_task: int = 1, max_retries: int = 3,
                 window: int | None = None, chunks_per_cpu: int = 8,
                 scheduling_strategy: str = "SPREAD"):
        ray = require_ray()
        if not ray.is_initialized():
            raise DistributedError("RayExecutor needs a connected Ray (ray.init, or "
                                   "lce_jump_env.distributed.ray_session)")
        self._ray = ray
        self.cpus_per_task = int(cpus_per_task)
        self.max_retries = int(max_retries)
        self.cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.window = window or 4 * max(1, self.cpus // self.cpus_per_task)
        self.chunks_per_cpu = chunks_per_cpu
        self._remote = ray.remote(_run_task).options(
            num_cpus=self.cpus_per_task, max_retries=self.max_retries, retry_exceptions=False,
            scheduling_strategy=scheduling_strategy)

    def chunk_rows(self, n: int, block: int) -> int:
        """Rows per chunk: at most ``block``, and small enough for about ``chunks_per_cpu``
        chunks per CPU of the cluster."""
        return max(1, min(block, math.ceil(n / (self.chunks_per_cpu * self.cpus))))

    def imap(self, fn: Callable[..., Any], chunks: Iterable[tuple], *common: Any
             ) -> Iterator[tuple[int, Any]]:
        """``(k, fn(*chunks[k], *common))`` as the tasks finish (any order). Leaving the loop
        early (an exception, Ctrl-C) cancels the tasks still in flight."""
        ray = self._ray
        from ray.exceptions import RayTaskError

        common_refs = [ray.put(c) for c in common]
        todo = enumerate(chunks)
        pending: dict[Any, int] = {}

        def submit() -> bool:
            try:
                k, args = next(todo)
            except StopIteration:
                return False
            ref = self._remote.remote(fn, self.cpus_per_task, *args, *common_refs)
            pending[ref] = k
            return True

        try:
            while len(pending) < self.window and submit():
                pass
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    k = pending.pop(ref)
                    try:
                        res = ray.get(ref)
                    except RayTaskError:
                        raise  # the chunk's own exception (an instance of its cause's type)
                    except ray.exceptions.RayError as e:
                        raise DistributedError(
                            f"chunk {k} failed on the cluster after {self.max_retries} "
                            f"retries: {type(e).__name__}: {e}") from None
                    submit()
                    yield k, res
        finally:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)


_CURRENT: contextvars.ContextVar[Any] = contextvars.ContextVar("lce_jump_executor", default=None)


def current_executor():
    """The executor of the enclosing :func:`ray_session`, else a :class:`LocalExecutor`."""
    return _CURRENT.get() or LocalExecutor()


def ray_address(flag: str | None) -> str | None:
    """The Ray address asked for: ``--ray`` if given, else ``$LCE_RAY_ADDRESS``, else None (run
    here)."""
    for v in (flag, os.environ.get(ENV_VAR)):
        if v is not None and v.strip():
            return v.strip()
    return None


def require_ray():
    """The ``ray`` module, or :class:`DistributedError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise DistributedError(f"Ray is not installed; {INSTALL_HINT}") from None
    return ray


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """:class:`DistributedError` unless ``host:port`` (or ``ray://host:port``) accepts a TCP
    connection: ``ray.init`` would otherwise wait a long time for an address that is wrong."""
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto" and other forms: left to ray.init
    try:
        with socket.create_connection((host.strip("[]") or "127.0.0.1", int(port)), timeout):
            pass
    except OSError as e:
        raise DistributedError(f"cannot reach a Ray cluster at {address!r} ({e.strerror or e}); "
                               f"give the head node's address (ray start --head prints it), or "
                               f"'local' for a Ray started for this run") from None


@contextlib.contextmanager
def ray_session(address: str, *, num_cpus: int | None = None, max_retries: int = 3,
                cpus_per_task: int = 1):
    """Connect to Ray for the block and make a :class:`RayExecutor` the current executor.

    ``address="local"`` starts an in-process Ray (``num_cpus``, default every CPU) and shuts
    it down at the end; any other address is a running cluster (``host:port`` of its head,
    ``ray://host:port`` through the Ray client, or ``auto``), disconnected at the end. A Ray
    already initialised by the caller is used as it is and left running.
    """
    ray = require_ray()
    own = not ray.is_initialized()
    if own:
        kw: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False,
                                  configure_logging=True, logging_level="warning")
        if address == "local":
            ray.init(address="local", num_cpus=num_cpus, **kw)  # a new one, never another's
        else:
            _check_reachable(address)
            try:
                ray.init(address=address, **kw)
            except (ConnectionError, RuntimeError, ValueError) as e:
                raise DistributedError(f"cannot connect to the Ray cluster at {address!r}: "
                                       f"{e}") from None
    try:
        ex = RayExecutor(cpus_per_task=cpus_per_task, max_retries=max_retries)
        token = _CURRENT.set(ex)
        try:
            yield ex
        finally:
            _CURRENT.reset(token)
    finally:
        if own:
            ray.shutdown()


@contextlib.contextmanager
def maybe_ray(address: str | None, **kw):
    """:func:`ray_session` if ``address`` (see :func:`ray_address`), else the local executor."""
    if address is None:
        yield current_executor()
        return
    with ray_session(address, **kw) as ex:
        yield ex
