"""A periodic reference motion as truncated Fourier series (canonical coordinates).

Every coordinate is ``x(tau) = a0 + sum_k a_k cos(k w tau) + b_k sin(k w tau)`` with ``w = 2 pi / T``
and ``tau = t + phase * T``.  A Fourier series is periodic by construction, smooth, and gives exact
velocities and accelerations (a tracking controller needs qacc_ref), so a ~1 s trial can be played
for as many cycles as an episode needs.  ``pelvis_tx`` adds ``speed * t`` (the treadmill belt or the
mean walking speed); ``pelvis_height_offset`` shifts ``pelvis_ty`` so the feet of a particular human
reach the floor.
"""
from __future__ import annotations

import dataclasses
from typing import Mapping

import numpy as np

from codesign.interfaces import PELVIS_COORDS, Pose, Reference

#: Harmonics unless a caller says otherwise.  On the gait10dof18musc OpenSim trial, per-stride fits reach a
#: pooled 0.25 deg with 8 (0.40 with 6, 0.17 with 10); past 8 the series starts fitting one stride's
#: noise (74 samples per cycle at 60 Hz) rather than the gait.
DEFAULT_HARMONICS = 8


def _trig(tau: np.ndarray, period: float, harmonics: int) -> tuple[np.ndarray, np.ndarray]:
    """cos(k w tau) and sin(k w tau), (len(tau), harmonics), the k-th column for harmonic k + 1."""
    w = 2.0 * np.pi / period
    c = np.empty((tau.size, harmonics))
    s = np.empty((tau.size, harmonics))
    for k in range(1, harmonics + 1):
        kw = k * w
        c[:, k - 1], s[:, k - 1] = np.cos(kw * tau), np.sin(kw * tau)
    return c, s


def _design(c: np.ndarray, s: np.ndarray, period: float, deriv: int) -> np.ndarray:
    """The design matrix of :func:`design_matrix` from precomputed cosines and sines."""
    w = 2.0 * np.pi / period
    harmonics = c.shape[1]
    out = np.empty((c.shape[0], 2 * harmonics + 1))
    out[:, 0] = 1.0 if deriv == 0 else 0.0
    # d/dt cos = -kw sin, d/dt sin = kw cos; the pattern repeats every 4 derivatives.  All harmonics
    # at once; the scale (k w)^deriv as Python floats, as it always was, so the numbers are the same
    scale = np.array([(k * w) ** deriv for k in range(1, harmonics + 1)])
    first, second = [(c, s), (-s, c), (-c, -s), (s, -c)][deriv % 4]
    out[:, 1::2] = first * scale
    out[:, 2::2] = second * scale
    return out


def design_matrix(tau: np.ndarray, period: float, harmonics: int, deriv: int = 0) -> np.ndarray:
    """Rows ``[1, cos(w t), sin(w t), cos(2w t), sin(2w t), ...]`` (or their ``deriv``-th derivative)."""
    tau = np.atleast_1d(np.asarray(tau, float))
    return _design(*_trig(tau, period, harmonics), period, deriv)


def fit_fourier(t: np.ndarray, y: np.ndarray, period: float, harmonics: int = DEFAULT_HARMONICS,
                trend: bool = False) -> tuple[np.ndarray, float, float]:
    """Least-squares Fourier coefficients of samples ``y(t)``, the fit RMS (units of y) and, with
    ``trend``, the slope of a linear drift fitted alongside (and left out of the coefficients; a0
    is then the value at the middle of the data)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    a = design_matrix(t, period, harmonics)
    if trend:
        a = np.column_stack([a, t - 0.5 * (t[0] + t[-1])])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    rms = float(np.sqrt(np.mean((a @ coef - y) ** 2)))
    return (coef[:-1], rms, float(coef[-1])) if trend else (coef, rms, 0.0)


@dataclasses.dataclass(frozen=True, eq=False)
class PeriodicReference(Reference):
    """Periodic canonical motion.  ``coeffs[name]`` is ``[a0, a1, b1, a2, b2, ...]`` (rad or m).

    ``phase`` is a fraction of the cycle (0 = the cycle's start, right heel strike for the built-in
    gait); ``speed`` (m/s) is the constant forward term of ``pelvis_tx``; ``lower`` clips coordinates
    from below (the knee stays >= 0.5 deg flexed); ``fit_rms`` records each coordinate's fit error.
    """
    period: float
    coeffs: Mapping[str, np.ndarray]
    speed: float = 0.0
    name: str = "reference"
    phase: float = 0.0
    pelvis_height_offset: float = 0.0
    lower: Mapping[str, float] = dataclasses.field(default_factory=dict)
    fit_rms: Mapping[str, float] = dataclasses.field(default_factory=dict)
    source: str = ""

    def __post_init__(self):
        if not (self.period > 0 and np.isfinite(self.period)):
            raise ValueError(f"period must be positive, got {self.period}")
        names = tuple(self.coeffs)
        width = max(len(c) for c in self.coeffs.values())
        mat = np.zeros((len(names), width))
        for i, n in enumerate(names):
            mat[i, :len(self.coeffs[n])] = self.coeffs[n]
        # one coefficient matrix so pose(t) costs one small mat-vec per derivative
        object.__setattr__(self, "_names", names)
        object.__setattr__(self, "_mat", mat)
        object.__setattr__(self, "_harmonics", (width - 1) // 2)
        object.__setattr__(self, "_lo", np.array([self.lower.get(n, -np.inf) for n in names]))
        object.__setattr__(self, "_trig_cache", (None, None))

    # ------------------------------------------------------------------ construction
    @classmethod
    def fit(cls, t, samples: Mapping[str, np.ndarray], period: float, harmonics: int = DEFAULT_HARMONICS,
            speed: float = 0.0, **kwargs) -> "PeriodicReference":
        """Fit every series in ``samples`` (``pelvis_tx`` after removing ``speed * t``)."""
        t = np.asarray(t, float)
        coeffs, rms = {}, {}
        for n, y in samples.items():
            y = np.asarray(y, float) - (speed * t if n == "pelvis_tx" else 0.0)
            coeffs[n], rms[n], _ = fit_fourier(t, y, period, harmonics)
        return cls(period=period, coeffs=coeffs, speed=speed, fit_rms=rms, **kwargs)

    def replace(self, **changes) -> "PeriodicReference":
        """A copy with some fields changed (e.g. ``phase``, ``pelvis_height_offset``, ``name``)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ properties
    @property
    def harmonics(self) -> int:
        return self._harmonics

    @property
    def coordinates(self) -> tuple[str, ...]:
        return self._names

    @property
    def joints(self) -> tuple[str, ...]:
        """Canonical joint names this reference drives (pelvis coordinates excluded)."""
        return tuple(n for n in self._names if n not in PELVIS_COORDS)

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, t, deriv: int = 0) -> np.ndarray:
        """Array (len(t), n_coordinates) of values or derivatives, offsets/speed/clips applied."""
        t = np.atleast_1d(np.asarray(t, float))
        tau = t + self.phase * self.period
        # the cosines and sines of the last times asked for are kept: a controller step asks for the
        # values, velocities and accelerations at one time (the same numbers, computed once).  One
        # (key, value) tuple read and replaced whole, so threads sharing a reference cannot mix them.
        key = tau.tobytes()
        cached = self._trig_cache
        if cached[0] != key:
            cached = (key, _trig(tau, self.period, self._harmonics))
            object.__setattr__(self, "_trig_cache", cached)
        c, s = cached[1]
        raw = _design(c, s, self.period, 0) @ self._mat.T
        out = raw if deriv == 0 else _design(c, s, self.period, deriv) @ self._mat.T
        names = self._names
        if "pelvis_tx" in names:
            i = names.index("pelvis_tx")
            out[:, i] += self.speed * t if deriv == 0 else (self.speed if deriv == 1 else 0.0)
        if deriv == 0 and "pelvis_ty" in names:
            out[:, names.index("pelvis_ty")] += self.pelvis_height_offset
        clipped = raw < self._lo
        if clipped.any():
            # a clipped coordinate holds at its bound: value = bound, derivatives = 0
            out = np.where(clipped, self._lo if deriv == 0 else 0.0, out)
        return out

    def pose(self, t: float) -> Pose:
        q, v = self.evaluate(t, 0)[0], self.evaluate(t, 1)[0]
        joints, pelvis, dj, dp = {}, {}, {}, {}
        for i, n in enumerate(self._names):
            if n in PELVIS_COORDS:
                pelvis[n], dp[n] = float(q[i]), float(v[i])
            else:
                joints[n], dj[n] = float(q[i]), float(v[i])
        return Pose(joints=joints, pelvis=pelvis, joint_velocities=dj, pelvis_velocities=dp)

    def accelerations(self, t: float) -> dict[str, float]:
        """Analytic canonical joint accelerations (rad/s^2); pelvis ones: ``pelvis_accelerations``."""
        a = self.evaluate(t, 2)[0]
        return {n: float(a[i]) for i, n in enumerate(self._names) if n not in PELVIS_COORDS}

    def pelvis_accelerations(self, t: float) -> dict[str, float]:
        a = self.evaluate(t, 2)[0]
        return {n: float(a[i]) for i, n in enumerate(self._names) if n in PELVIS_COORDS}

    def sample(self, n: int = 101, deriv: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``(t, {coordinate: values})`` at ``n`` points over one cycle [0, T] (for plots)."""
        t = np.linspace(0.0, self.period, n)
        vals = self.evaluate(t, deriv)
        return t, {name: vals[:, i] for i, name in enumerate(self._names)}

    def __repr__(self):
        return (f"PeriodicReference(name={self.name!r}, period={self.period:.4f}, speed={self.speed:.3f}, "
                f"phase={self.phase:.3f}, dz={self.pelvis_height_offset:+.4f}, "
                f"coords={len(self._names)}, harmonics={self._harmonics})")
