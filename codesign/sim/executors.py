"""Where jobs run: in this process, on a local pool of spawned processes, or on a Dask cluster.

Every command that runs many episodes (``run``, ``compare``, ``validate``, ``report``, the walk
task's gait-adaptation search) submits picklable module-level functions through one of these, so
``--workers`` and ``--scheduler`` mean the same everywhere.  Results are returned in submission order
by :func:`map_ordered`, so a result never depends on the worker count."""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from typing import Any, Callable, Iterable, Sequence

from ..errors import CodesignError


def one_line(exc: BaseException) -> str:
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0] if msg else ''}".strip()


class InlineExecutor:
    """One worker: run each job in this process when it is submitted (deterministic order)."""
    n_workers = 1

    def submit(self, fn, *args):
        f = cf.Future()
        try:
            f.set_result(fn(*args))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future, as a pool would
            f.set_exception(exc)
        return f

    @staticmethod
    def as_completed(futures):
        return list(futures)

    def close(self):
        pass


class PoolExecutor:
    """Local processes.  Spawned, not forked: a parent that already loaded torch (policy controller)
    or BLAS threads deadlocks its forked children (seen: every worker asleep at 0 % CPU)."""

    def __init__(self, workers: int):
        self.n_workers = workers
        self.pool = cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    @staticmethod
    def as_completed(futures):
        return cf.as_completed(futures)

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """An existing Dask cluster (``dask scheduler`` + ``dask worker`` on each machine)."""

    def __init__(self, address: str, workers: int | None):
        try:
            from distributed import Client   # optional at run time: only --scheduler needs it
        except ImportError:  # pragma: no cover - a declared dependency
            raise CodesignError("--scheduler needs dask.distributed (pip install 'dask[distributed]')") from None
        try:
            self.client = Client(address, timeout="5s")
        except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError for a bad address
            raise CodesignError(f"cannot reach Dask scheduler at {address}: {one_line(exc)}") from None
        n = sum(self.client.nthreads().values())
        self.n_workers = int(workers) if workers else max(1, n)

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    @staticmethod
    def as_completed(futures):
        from distributed import as_completed
        return as_completed(futures)

    def close(self):
        self.client.close()


def make_executor(workers: int | None = None, scheduler: str | None = None, jobs: int | None = None):
    """``scheduler``: a Dask address; else ``workers`` local processes (default: all cores), never
    more than ``jobs`` when the number of jobs is known; one worker runs inline."""
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers <= 0):
        raise CodesignError(f"--workers must be a positive integer, got {workers!r}")
    if scheduler:
        return DaskExecutor(scheduler, workers)
    n = int(workers or os.cpu_count() or 1)
    if jobs is not None:
        n = max(1, min(n, jobs))
    return InlineExecutor() if n <= 1 else PoolExecutor(n)


def map_ordered(fn: Callable, arg_tuples: Iterable[Sequence[Any]], executor=None, *, workers=None,
                scheduler=None, on_done: Callable[[int, Any], None] | None = None) -> list:
    """[fn(*args) for args in arg_tuples] on ``executor`` (or one made from workers/scheduler and
    closed afterwards), in input order; ``on_done(index, result)`` as each finishes."""
    arg_tuples = [tuple(a) for a in arg_tuples]
    own = executor is None
    if own:
        executor = make_executor(workers, scheduler, jobs=len(arg_tuples))
    try:
        futures = {}
        results: list = [None] * len(arg_tuples)
        if isinstance(executor, InlineExecutor):      # run and report one at a time, in order
            for i, args in enumerate(arg_tuples):
                results[i] = fn(*args)
                if on_done:
                    on_done(i, results[i])
            return results
        for i, args in enumerate(arg_tuples):
            futures[executor.submit(fn, *args)] = i
        for fut in executor.as_completed(list(futures)):
            i = futures[fut]
            results[i] = fut.result()
            if on_done:
                on_done(i, results[i])
        return results
    finally:
        if own:
            executor.close()
