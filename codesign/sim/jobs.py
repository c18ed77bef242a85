"""An episode job: one rollout of a setup (trial, start phase, duration, pushes, design), and the
per-process cache of built setups that makes a worker compile its model once for many jobs."""
from __future__ import annotations

import dataclasses
import os
from typing import Any, Callable, Iterable

import numpy as np

from .executors import map_ordered
from .rollout import Push, rollout
from .setup import Setup, SetupSpec

_SETUPS: dict[str, Setup] = {}      # most recently used last
_KEEP = [1]


@dataclasses.dataclass
class Job:
    trial: int = 0
    #: start: reference time (s); None: the trial's reference at mid-stance (Reference.mid_stance_time)
    t0: float | None = 0.0
    duration: float = 2.0
    pushes: tuple[Push, ...] = ()
    design: dict = dataclasses.field(default_factory=dict)
    record_every: int = 5
    stop_on_fall: bool = True
    #: SD of normal noise on the human's joint speeds at the start (rollout's start_noise), its seed
    start_noise: float = 0.0
    noise_seed: int = 0


#: fit-human ``--fresh-starts``: generation ``g``'s seeds start at FRESH_SEED_BASE x (g + 1), far from
#: the fixed repeats' (1000 x trial + repeat) and from validate's (runners.validate.NOISE_SEED_BASE)
FRESH_SEED_BASE = 2 ** 40


def repeat_seed(trial: int, repeat: int, generation: int | None = None) -> int:
    """The noise seed of repeat ``repeat`` of trial ``trial`` (fit-human ``--repeats``): the same for
    every candidate (common random numbers), and what the sensitivity diagnostic perturbs with; with
    ``generation`` (``--fresh-starts``) the same within that generation of the optimizer and new for
    each."""
    base = 0 if generation is None else FRESH_SEED_BASE * (int(generation) + 1)
    return base + 1000 * int(trial) + int(repeat)


def push_train(force_n: float, duration_s: float, every_s: float, start_s: float, end_s: float,
               forward, seed: int, segment: str = "pelvis") -> tuple[Push, ...]:
    """Pushes of +-``force_n`` N along the horizontal ``forward`` for ``duration_s`` s on ``segment``:
    one in each ``every_s`` s window from ``start_s`` while the window ends by ``end_s``, at a
    uniform time within it and of a random sign (SCONE's perturbed gait: +-100 N, 0.2 s every 4 s),
    the same for a given ``seed`` (a fit's common random numbers)."""
    rng = np.random.default_rng(int(seed))
    f = np.asarray(forward, float).copy()
    f[2] = 0.0
    f /= np.linalg.norm(f)
    out, t = [], float(start_s)
    while t + every_s <= end_s + 1e-9:
        at = t + float(rng.uniform(0.0, every_s - duration_s))
        sign = 1.0 if rng.random() < 0.5 else -1.0
        out.append(Push(segment, tuple(float(x) for x in sign * force_n * f), at, float(duration_s)))
        t += every_s
    return tuple(out)


def start_of(reference, human_ctrl=None) -> float:
    """The default start: where the human controller says it starts (``Controller.start_time``),
    else the reference's mid-stance (0 without a reference)."""
    if reference is None:
        return 0.0
    own = human_ctrl.start_time(reference) if human_ctrl is not None and hasattr(human_ctrl, "start_time") else None
    return float(own) if own is not None else reference.mid_stance_time()


def keep_setups(n: int) -> None:
    """How many built Setups a process keeps (default 1: they are large).  A population run keeps
    one per body, so a worker that alternates bodies does not rebuild each one per episode."""
    _KEEP[0] = max(1, int(n))
    while len(_SETUPS) > _KEEP[0]:
        _SETUPS.pop(next(iter(_SETUPS)))


def _file_stamps(value: Any) -> list:
    """(path, mtime, size) of every string in ``value`` (nested options) that names a file: a spec
    whose parameter file was rewritten is a new spec, not the cached one."""
    if isinstance(value, dict):
        return [x for v in value.values() for x in _file_stamps(v)]
    if isinstance(value, (list, tuple)):
        return [x for v in value for x in _file_stamps(v)]
    if isinstance(value, str) and len(value) < 4096 and os.path.isfile(value):
        st = os.stat(value)
        return [(value, st.st_mtime_ns, st.st_size)]
    return []


def setup_for(spec: SetupSpec) -> Setup:
    """The Setup of ``spec``, built once per process (the ``keep_setups`` most recent are kept)."""
    fields = dataclasses.asdict(spec)
    key = repr(fields) + repr(_file_stamps(fields))
    if key in _SETUPS:
        _SETUPS[key] = _SETUPS.pop(key)
    else:
        while len(_SETUPS) >= _KEEP[0]:
            _SETUPS.pop(next(iter(_SETUPS)))      # freed before the next one is built
        _SETUPS[key] = Setup(spec)
    return _SETUPS[key]


def run_job(spec: SetupSpec, job: Job):
    """(record, meta) of one episode; never raises for a fall or a divergence (see rollout)."""
    setup = setup_for(spec)
    design = setup.design(job.design)
    setup.use_reference(job.trial)
    t0 = job.t0 if job.t0 is not None else start_of(setup.comp.reference, setup.human_ctrl)
    record, meta = rollout(setup.comp, setup.human_ctrl, setup.device_ctrl, job.duration, t0=t0,
                           record_every=job.record_every, pushes=job.pushes, stop_on_fall=job.stop_on_fall,
                           start_noise=job.start_noise, noise_seed=job.noise_seed)
    meta.update(trial=job.trial, design=design)
    return record, meta


def run_jobs(spec: SetupSpec, jobs: Iterable[Job], workers: int | None = None, scheduler: str | None = None,
             on_done: Callable[[int, dict], None] | None = None):
    """[(record, meta)] in job order on local processes or Dask; ``on_done(index, meta)`` as each
    finishes."""
    cb = (lambda i, res: on_done(i, res[1])) if on_done else None
    return map_ordered(run_job, [(spec, job) for job in jobs], workers=workers, scheduler=scheduler, on_done=cb)
