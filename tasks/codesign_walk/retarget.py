"""The gait adaptation of ``normative.IDENTITY`` keys applied to any periodic reference (a loaded
OpenSim trial included), on its Fourier coefficients.

``normative.adapted_curves`` applies the same changes to the built-in tables before they are fitted;
here they act on a fitted reference, where each is exact: an offset adds to ``a0``, an amplitude scale
about the mean multiplies every harmonic, a delay of ``phi`` cycles rotates harmonic k by ``2 pi k phi``,
and ``period_scale`` stretches the cycle at the same stride length.  So an adaptation found for a
model (``normative.ADAPTATION``, or one searched with ``python -m codesign_walk.adapt --reference
FILE``) can be carried to measured motion.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from .normative import AMPLITUDE_GROUPS, SAGITTAL, coordinates_of, full_adaptation
from .reference import PeriodicReference


def _delay(c: np.ndarray, phi: float) -> np.ndarray:
    """Coefficients of x(tau - phi T) from those of x(tau)."""
    c = c.copy()
    for k in range(1, (len(c) - 1) // 2 + 1):
        a, b = c[2 * k - 1], c[2 * k]
        th = 2.0 * np.pi * k * phi
        c[2 * k - 1], c[2 * k] = a * np.cos(th) - b * np.sin(th), a * np.sin(th) + b * np.cos(th)
    return c


def adapt_reference(reference: PeriodicReference, adaptation: Mapping[str, float]) -> PeriodicReference:
    """``reference`` changed by ``adaptation`` (missing keys: no change; unknown keys: ValueError)."""
    a = full_adaptation(adaptation)
    names = tuple(reference.coeffs)
    coeffs = {n: np.asarray(c, float).copy() for n, c in reference.coeffs.items()}

    def change(base, gain=1.0, offset_deg=0.0, delay=0.0):
        for n in coordinates_of(names, base):
            c = _delay(coeffs[n], delay) if delay else coeffs[n]
            c[1:] *= gain
            c[0] += np.radians(offset_deg)
            coeffs[n] = c

    for key, joint in SAGITTAL.items():
        change(joint, a[f"{key}_amp"], a[f"{key}_off"], a[f"{key}_shift"])
    for key, bases in AMPLITUDE_GROUPS.items():
        for base in bases:
            change(base, a[key])
    change("pelvis_tilt", offset_deg=a["tilt_off"])
    change("lumbar_extension", offset_deg=a["lumbar_off"])
    s = float(a["period_scale"])
    return reference.replace(coeffs=coeffs, period=reference.period * s, speed=reference.speed / s)
