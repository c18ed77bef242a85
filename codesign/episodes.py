"""Run many episodes of one setup (trials, phases, pushes) on a local process pool.

Each worker process builds its Setup once (model compilation is the slow part) and reuses it for
every job it receives.  Results come back in job order, so a run is reproducible whatever the
worker count."""
from __future__ import annotations

import dataclasses
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterable

from .rollout import Push, rollout
from .session import Setup, SetupSpec

_SETUPS: dict[str, Setup] = {}


@dataclasses.dataclass
class Job:
    trial: int = 0
    t0: float = 0.0
    duration: float = 2.0
    pushes: tuple[Push, ...] = ()
    design: dict = dataclasses.field(default_factory=dict)
    record_every: int = 5
    stop_on_fall: bool = True


def setup_for(spec: SetupSpec) -> Setup:
    key = repr(dataclasses.asdict(spec))
    if key not in _SETUPS:
        _SETUPS.clear()          # one setup per process at a time: they are large
        _SETUPS[key] = Setup(spec)
    return _SETUPS[key]


def run_job(spec: SetupSpec, job: Job):
    setup = setup_for(spec)
    design = setup.design(job.design)
    setup.use_reference(job.trial)
    record, meta = rollout(setup.comp, setup.human_ctrl, setup.device_ctrl, job.duration, t0=job.t0,
                           record_every=job.record_every, pushes=job.pushes, stop_on_fall=job.stop_on_fall)
    meta.update(trial=job.trial, design=design)
    return record, meta


def run_jobs(spec: SetupSpec, jobs: Iterable[Job], workers: int | None = None,
             on_done: Callable[[int, dict], None] | None = None):
    """[(record, meta)] in job order; ``on_done(index, meta)`` is called as each finishes."""
    jobs = list(jobs)
    workers = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    if workers == 1:
        out = []
        for i, job in enumerate(jobs):
            out.append(run_job(spec, job))
            if on_done:
                on_done(i, out[-1][1])
        return out
    results: list = [None] * len(jobs)
    # spawn, not fork: a parent that already loaded torch (policy controller) or BLAS threads
    # deadlocks its forked children (seen: every worker asleep at 0 % CPU)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(run_job, spec, job): i for i, job in enumerate(jobs)}
        from concurrent.futures import as_completed
        for fut in as_completed(futures):
            i = futures[fut]
            results[i] = fut.result()
            if on_done:
                on_done(i, results[i][1])
    return results
