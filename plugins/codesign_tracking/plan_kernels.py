"""The tracking plan's small per-step array chores, compiled with numba.

On myolegs a plan is a few dozen numpy calls on arrays of 20-90 numbers, and each call's overhead
(microseconds) costs more than its arithmetic: the constraint rows' zone, the QP's start, the
activation bounds and excitations, the reference's Hermite interpolation. These loops do the same
operations in the same order on each element (numba compiles IEEE arithmetic, no fast-math), so a
rollout is bit for bit the one the numpy code gave (``tests/test_tracking.py``); the linear algebra
(BLAS, LAPACK) stays where it was.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def quadratic_rows(typ, jar, force, frictionloss, state, equality, fric0, fric1, elliptic, quadratic):
    """Indices of the constraint rows in their quadratic zone (``controller._quadratic_rows``):
    equality rows always; friction-loss rows while their force is strictly inside +-frictionloss;
    elliptic cones by ``efc_state``; the other inequality rows where ``jar < 0``."""
    n = typ.shape[0]
    out = np.empty(n, np.int64)
    k = 0
    for i in range(n):
        t = typ[i]
        if t == equality:
            on = True
        elif t == fric0 or t == fric1:
            on = abs(force[i]) < frictionloss[i] * (1 - 1e-9)
        elif t == elliptic:
            on = state[i] == quadratic
        else:
            on = jar[i] < 0
        if on:
            out[k] = i
            k += 1
    return out[:k]


@njit(cache=True)
def _clip1(x, lo, hi):
    """``np.minimum(np.maximum(x, lo), hi)`` of one number (NaN passes through as numpy's does)."""
    y = lo if x < lo else x          # np.maximum: NaN wins
    if x != x:
        y = x
    z = hi if y > hi else y
    if y != y:
        z = y
    return z


@njit(cache=True)
def reachable(act, dt, tau_a, tau_d, lo, hi):
    """The activation interval reachable in one Euler step of MuJoCo's muscle dynamics from ``act``
    (``controller._reachable``), into ``lo`` and ``hi``."""
    for i in range(act.shape[0]):
        a = _clip1(act[i], 0.0, 1.0)
        lo[i] = _clip1(a - dt * a * (0.5 + 1.5 * a) / tau_d[i], 0.0, 1.0)
        hi[i] = _clip1(a + dt * (1.0 - a) / (tau_a[i] * (0.5 + 1.5 * a)), 0.0, 1.0)


@njit(cache=True)
def excitation(act, target, dt, tau_a, tau_d, out):
    """The excitation that lands each activation on its target next step (``controller._excitation``)."""
    for i in range(act.shape[0]):
        a = _clip1(act[i], 0.0, 1.0)
        tau = tau_a[i] * (0.5 + 1.5 * a) if target[i] > a else tau_d[i] / (0.5 + 1.5 * a)
        out[i] = _clip1(a + (target[i] - a) * tau / dt, 0.0, 1.0)


@njit(cache=True)
def qp_start(x0, warm_lo, warm_hi, lo, hi):
    """The active-set loop's start (``qp._start`` with warm masks of the right size): the masks
    (upper cleared where lower), degenerate intervals fixed at their lower bound, x0 clipped and
    set on its working set's bounds.  Returns (x, at_lower, at_upper, fixed), new arrays."""
    n = lo.shape[0]
    x = np.empty(n)
    at_lo = np.empty(n, np.bool_)
    at_hi = np.empty(n, np.bool_)
    fixed = np.empty(n, np.bool_)
    for i in range(n):
        f = lo[i] >= hi[i]
        fixed[i] = f
        a_lo = warm_lo[i] or f
        a_hi = warm_hi[i] and not warm_lo[i] and not f
        at_lo[i] = a_lo
        at_hi[i] = a_hi
        v = _clip1(x0[i], lo[i], hi[i])
        if a_lo:
            v = lo[i]
        elif a_hi:
            v = hi[i]
        x[i] = v
    return x, at_lo, at_hi, fixed


@njit(cache=True)
def hermite(s, h00, w10, h01, w11, q1, qd1, q2, qd2, v1, v2, a0, a1, x1, x2, tail, q, v, a, x):
    """The reference cache's cubic Hermite interpolation at ``s`` in [0, 1) of a cell, with the basis
    weights ``h00``, ``h01`` and the derivative weights ``w10 = h10 h``, ``w11 = h11 h`` computed by
    the caller (Python's ``**``, whose last bit numba's may not share) (``ReferenceCache.at``):
    positions with their derivatives into ``q``, velocities with the accelerations into ``v``,
    accelerations and the balance quantities linearly into ``a`` and ``x`` (``tail`` appended)."""
    for i in range(q.shape[0]):
        q[i] = h00 * q1[i] + w10 * qd1[i] + h01 * q2[i] + w11 * qd2[i]
    for i in range(v.shape[0]):
        v[i] = h00 * v1[i] + w10 * a0[i] + h01 * v2[i] + w11 * a1[i]
        a[i] = (1 - s) * a0[i] + s * a1[i]
    n = x1.shape[0]
    for i in range(n):
        x[i] = (1 - s) * x1[i] + s * x2[i]
    for i in range(tail.shape[0]):
        x[n + i] = tail[i]
