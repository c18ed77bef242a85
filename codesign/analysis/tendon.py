"""What a series-elastic tendon would change in a rigid-tendon episode: pure numpy, no simulation.

MuJoCo's muscles have rigid tendons (``mju_muscleGain``): every change of a muscle-tendon unit's
length is a change of its fibre, so the stretch and recoil people store in the Achilles and patellar
tendons is fibre work in the simulation. :func:`series_elastic_record` re-decomposes a recorded
episode at its recorded tensions: the tendon (MuJoCo's own tendon length ``LT``) stretches linearly
with the tension, by ``strain_at_f0`` at the peak isometric force, and the fibre takes the rest of
the unit's length. The record it returns feeds :func:`codesign.analysis.metabolics.metabolic_rate`
unchanged. It is an estimate at fixed forces: a compliant muscle would also develop other forces
(its fibre at another point of the force-length and force-velocity curves), which only a simulation
with compliant tendons gives.

Common strains at the peak isometric force: 0.033 (Zajac 1989; OpenSim's Thelen 2003 muscle before
4.0) and 0.049 (OpenSim's Millard 2012 muscle, the default of Rajagopal et al. 2016's model).
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from codesign.errors import CodesignError
from codesign.analysis.metabolics import muscle_parameters


def tendon_stretch(force, F0, LT, strain_at_f0: float):
    """Tendon stretch (m, T x M) of a linear tendon of rest length ``LT`` that stretches by
    ``strain_at_f0`` at ``F0``, under tension ``force`` (N; compression reads as slack)."""
    return np.clip(np.asarray(force, float), 0.0, None) * (strain_at_f0 * np.asarray(LT) / np.asarray(F0))


def _tensions(record, meta):
    """(muscle parameters, t, recorded tensions T x M) of an episode."""
    if "muscle_force" not in record or "t" not in record:
        raise CodesignError("tendon: the episode record lacks muscle_force or t (record it with the "
                            "current codesign.sim.rollout)")
    p = muscle_parameters(meta)
    t = np.asarray(record["t"], float)
    if t.size < 2:
        raise CodesignError("tendon: the episode record has fewer than two samples")
    return p, t, np.asarray(record["muscle_force"], float).reshape(-1, len(p["names"]))


def series_elastic_record(record: Mapping[str, Any], meta: Mapping[str, Any],
                          strain_at_f0: float = 0.049) -> dict[str, Any]:
    """A copy of ``record`` whose ``muscle_length`` and ``muscle_velocity`` are the fibre's (plus
    MuJoCo's rest tendon length ``LT``, so the energy model's normalised length is the fibre's) with a
    linear series-elastic tendon, at the recorded tensions ``muscle_force``. The unit's length is kept:
    fibre velocity = unit velocity - d(stretch)/dt."""
    if not 0.0 <= float(strain_at_f0) < 0.2:
        raise CodesignError(f"tendon strain at F0 must lie in [0, 0.2), got {strain_at_f0}")
    p, t, force = _tensions(record, meta)
    M = len(p["names"])
    length = np.asarray(record["muscle_length"], float).reshape(-1, M)
    vel = np.asarray(record["muscle_velocity"], float).reshape(-1, M)
    stretch = tendon_stretch(force, p["F0"], p["LT"], strain_at_f0)
    out = dict(record)
    out["muscle_length"] = (length - stretch).ravel().tolist()
    out["muscle_velocity"] = (vel - np.gradient(stretch, t, axis=0)).ravel().tolist()
    return out


def tendon_work(record: Mapping[str, Any], meta: Mapping[str, Any], strain_at_f0: float = 0.049,
                warmup: float = 0.0) -> dict[str, float]:
    """Mean power (W) the tendons would take up and give back: ``stored`` (stretching) and
    ``returned`` (recoiling), over t >= t0 + warmup; a periodic gait returns what it stores."""
    p, t, force = _tensions(record, meta)
    power = force * np.gradient(tendon_stretch(force, p["F0"], p["LT"], strain_at_f0), t, axis=0)
    keep = t >= t[0] + warmup - 1e-12
    return {"stored_w": float(np.clip(power[keep], 0, None).sum(axis=1).mean()),
            "returned_w": float(np.clip(-power[keep], 0, None).sum(axis=1).mean())}
