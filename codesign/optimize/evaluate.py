"""One design -> objective terms: the picklable function the optimizer submits to its executor.

``evaluate`` runs the design through the same episode path as every other command
(:func:`codesign.sim.jobs.run_job`), on the Setup its worker process built once."""
from __future__ import annotations

import json
import os
import socket
import time
import traceback
from typing import Any

import numpy as np

from .. import registry
from ..analysis import metrics
from ..sim import jobs
from ..sim.executors import one_line
from ..sim.jobs import Job, push_train, repeat_seed, run_job, setup_for
from ..sim.setup import SetupSpec

_OBJECTIVES: dict[str, Any] = {}


def _key(d) -> str:
    return json.dumps(d, sort_keys=True, default=str)


def get_setup(spec: dict):
    """The Setup for ``spec`` (a SetupSpec as dict), built once per process."""
    return setup_for(SetupSpec(**spec))


def get_objective(name: str, options: dict | None = None):
    k = _key([name, options or {}])
    if k not in _OBJECTIVES:
        _OBJECTIVES[k] = registry.create("objectives", name, **(options or {}))
    return _OBJECTIVES[k]


def evaluate(spec: dict, design: dict, episode: dict) -> dict:
    """Simulate ``design`` on the setup ``spec`` and return its objective terms.  Never raises.

    ``episode``: duration (s, the measured part), warmup (s simulated before it and left out of the
    objective; default 0), t0 (s, default 0; None: each trial's reference at mid-stance), trials
    (how many of the task's references to average over; default all), all_trials (walk every trial
    even after one fails; default: stop at the first failure), repeats and start_noise (each trial
    walked ``repeats`` times, the repeats after the first with noise of SD ``start_noise`` on the
    start's joint speeds, the same draws for every candidate (seed 1000 x trial + repeat: common
    random numbers, so candidates are ranked on the same starts); with fresh_starts every walk is
    perturbed, with draws new for each ``generation`` (the engine's, in the episode) and the same
    within it (``jobs.repeat_seed``); every walk is one of the
    averaged trials), pushes (``jobs.push_train`` from 1 s after the warmup, seeded as the walk's
    start noise), objective, objective_options, bodies (a population run's number of bodies:
    how many setups a worker keeps).  Returns terms, status ("ok", "fell",
    "diverged", "error"), reason, survived (fraction of the simulated time survived), wall_s, worker."""
    wall0 = time.perf_counter()
    out = {"terms": {}, "status": "ok", "reason": "", "survived": 1.0,
           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        jobs.keep_setups(int(episode.get("bodies") or 1))
        setup = get_setup(spec)
        objective = get_objective(episode.get("objective") or registry.default("objective"), episode.get("objective_options"))
        warmup = float(episode.get("warmup") or 0.0)
        duration = float(episode["duration"]) + warmup
        n = len(setup.references)
        if episode.get("trials"):
            n = max(1, min(n, int(episode["trials"])))
        per, sim = [], 0.0
        t0 = episode.get("t0", 0.0)
        repeats, noise = int(episode.get("repeats") or 1), float(episode.get("start_noise") or 0.0)
        fresh = bool(episode.get("fresh_starts"))
        generation = int(episode.get("generation") or 0) if fresh else None
        walks = [(i, r) for i in range(n) for r in range(repeats)]
        pushes = episode.get("pushes")
        for i, r in walks:
            seed = repeat_seed(i, r, generation)
            train = push_train(pushes["force_n"], pushes["duration_s"], pushes["every_s"], warmup + 1.0,
                               duration, setup.comp.geometry.forward, seed) if pushes else ()
            record, meta = run_job(SetupSpec(**spec), Job(trial=i, t0=None if t0 is None else float(t0),
                                                         duration=duration, design=design,
                                                         record_every=int(episode.get("record_every") or 5),
                                                         start_noise=noise if (r or fresh) else 0.0,
                                                         noise_seed=seed, pushes=train))
            sim += float(meta["duration_s"])
            per.append(objective.terms(metrics.after_warmup(record, meta, warmup), meta))
            if (meta["fell"] or meta["diverged"]) and out["status"] == "ok":
                out["status"] = "diverged" if meta["diverged"] else "fell"
                out["reason"] = f"trial {i}: {meta['reason']}"
                if not episode.get("all_trials"):
                    break
        out["survived"] = sim / (len(walks) * duration) if duration > 0 else 0.0
        out["terms"] = _mean_terms(per, getattr(objective, "summed_terms", ()))
    except Exception as exc:  # noqa: BLE001 - an evaluation must never take the optimizer down
        out.update(status="error", reason=one_line(exc), survived=0.0)
        if os.environ.get("CODESIGN_DEBUG"):
            out["traceback"] = traceback.format_exc()
    out["wall_s"] = time.perf_counter() - wall0
    return out


def _mean_terms(per: list[dict], summed=()) -> dict:
    """Mean of each term over the trials that have a finite value (NaN where none has); the
    ``summed`` terms (the objective's ``summed_terms``) are added up instead."""
    if not per:
        return {}
    out = {}
    for k in per[0]:
        vals = [p.get(k, np.nan) for p in per]
        if not any(np.isfinite(v) for v in vals):
            out[k] = float("nan")
        else:
            out[k] = float(np.nansum(vals) if k in summed else np.nanmean(vals))
    return out
