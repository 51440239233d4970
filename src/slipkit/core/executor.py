"""One executor abstraction for many episodes or trials.

``make_executor(config)`` returns a local process pool (default), an in-process serial
executor (debugging, tests), or Ray (``pip install slipkit[ray]``, for clusters). Callers
only ever use :meth:`Executor.imap_unordered`, which yields ``(index, result)`` as tasks
finish, so results can be written as they arrive and an interruption loses only the tasks
still running. Nothing else in slipkit knows which executor runs.

Worker processes run with ``OMP_NUM_THREADS=1`` (no oversubscription on small machines)
and end by themselves when their parent process dies (a watchdog thread), so killing the
main process, even with SIGKILL, leaves neither workers nor multiprocessing's resource
tracker behind. The local pool takes at most :func:`max_local_workers` workers.
Task functions must be importable module-level functions; arguments must pickle.
"""

from __future__ import annotations

import abc
import concurrent.futures as cf
import multiprocessing as mp
import os
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from slipkit.core.config import ConfigError, param, validate

__all__ = ["ExecutorConfig", "Executor", "make_executor", "worker_info", "max_local_workers"]

_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
#: the local pool takes at most this many worker processes per CPU core
_PER_CORE = 4


def max_local_workers() -> int:
    """The most worker processes the local pool accepts on this machine."""
    return _PER_CORE * (os.cpu_count() or 1)


@dataclass(frozen=True)
class ExecutorConfig:
    """Where episodes and trials run."""

    kind: str = param(
        "local", choices=("local", "serial", "ray"), doc="local process pool, serial, or Ray."
    )
    workers: int = param(0, ge=0, le=4096, doc="Worker processes (0 = one per CPU core).")
    ray_address: str = param("", doc="Ray cluster address ('' = start or join a local Ray).")

    def __post_init__(self) -> None:
        validate(self)
        cap = max_local_workers()
        if self.kind == "local" and self.workers > cap:
            raise ConfigError(
                f"workers = {self.workers} is out of range for the local pool: allowed [0, {cap}] "
                f"on this machine ({_PER_CORE} per CPU core; 0 = one per core)"
            )

    @property
    def n_workers(self) -> int:
        return self.workers or (os.cpu_count() or 1)


def _worker_init(parent_pid: int | None = None) -> None:
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    torch = sys.modules.get("torch")  # only if already loaded: importing it costs ~2 s
    if torch is not None:
        torch.set_num_threads(1)
    if parent_pid is not None:
        threading.Thread(target=_exit_with_parent, args=(parent_pid,), daemon=True).start()


def _exit_with_parent(parent_pid: int, period_s: float = 0.5) -> None:
    """A worker's watchdog: end the worker as soon as its parent is gone (a SIGKILL of the
    main process leaves no orphaned workers, and then the resource tracker ends too)."""
    while True:
        time.sleep(period_s)
        if os.getppid() != parent_pid:
            os._exit(1)


class Executor(abc.ABC):
    """Runs ``fn(item)`` for many items."""

    @abc.abstractmethod
    def imap_unordered(
        self, fn: Callable[[Any], Any], items: Iterable[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(index, fn(items[index]))`` in completion order."""

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        """Results in input order."""
        items = list(items)
        out: list[Any] = [None] * len(items)
        for i, r in self.imap_unordered(fn, items):
            out[i] = r
        return out

    def close(self) -> None:  # noqa: B027 - nothing to release by default
        pass

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SerialExecutor(Executor):
    def imap_unordered(self, fn, items):
        for i, item in enumerate(items):
            yield i, fn(item)


class LocalPoolExecutor(Executor):
    """A process pool on this machine (spawned workers, one thread each)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._interrupted = False
        saved = {v: os.environ.get(v) for v in _THREAD_VARS}
        for v in _THREAD_VARS:
            os.environ[v] = "1"  # inherited by the spawned workers before numpy loads
        try:
            self._pool = cf.ProcessPoolExecutor(
                max_workers=workers,
                mp_context=mp.get_context("spawn"),
                initializer=_worker_init,
                initargs=(os.getpid(),),
            )
        finally:
            for v, old in saved.items():
                if old is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = old

    def imap_unordered(self, fn, items):
        futures = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        pending = set(futures)
        try:
            while pending:
                # short waits: the main thread sees Ctrl-C (SIGINT) within a fraction of a
                # second, whichever thread the signal was delivered to
                done, pending = cf.wait(pending, timeout=0.25, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    yield futures[fut], fut.result()
        except BaseException:
            self._interrupted = True
            raise
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        # interrupted: do not wait for the running tasks (the workers end with this process)
        self._pool.shutdown(wait=not self._interrupted, cancel_futures=True)


class RayExecutor(Executor):
    """Ray tasks, one CPU each; the same task functions as the local pool."""

    def __init__(self, address: str, workers: int) -> None:
        try:
            import ray
        except ImportError:
            raise ConfigError(
                "executor.kind = 'ray' needs Ray: pip install 'slipkit[ray]'"
            ) from None
        self._ray = ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {
                "ignore_reinit_error": True,
                "log_to_driver": False,
                "include_dashboard": False,
                "runtime_env": {"env_vars": {v: "1" for v in _THREAD_VARS}},
            }
            if address:
                kwargs["address"] = address
            else:
                kwargs["num_cpus"] = workers
            ray.init(**kwargs)
        self._remote = ray.remote(num_cpus=1)(_call)

    def imap_unordered(self, fn, items):
        ray = self._ray
        refs = {self._remote.remote(fn, item): i for i, item in enumerate(items)}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    yield refs[ref], ray.get(ref)
        finally:
            for ref in pending:
                ray.cancel(ref)


def _call(fn, item):
    return fn(item)


def worker_info(x: int) -> tuple[int, str | None, int]:
    """A health check for an executor: ``(x * x, OMP_NUM_THREADS, worker pid)``."""
    return x * x, os.environ.get("OMP_NUM_THREADS"), os.getpid()


def make_executor(config: ExecutorConfig | None = None) -> Executor:
    config = config or ExecutorConfig()
    if config.kind == "serial":
        return SerialExecutor()
    if config.kind == "ray":
        return RayExecutor(config.ray_address, config.n_workers)
    return LocalPoolExecutor(config.n_workers)
