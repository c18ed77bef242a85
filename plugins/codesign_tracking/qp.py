"""Box-constrained convex QP:  min 0.5 x'Hx + f'x  s.t.  lo <= x <= hi  (numpy only).

A primal active-set method, warm-started with the previous control step's active set:

* the working set holds the variables fixed at a bound, the others are free;
* the free subproblem is solved exactly; if the minimiser leaves the box, the step is cut at the
  first bound (ratio test) -- or, when it lowers the objective further, the full step is projected
  onto the box and every clipped variable joins the working set at once (this "projected step"
  halves the iterations on the 416-muscle body, where ~35 bounds change per control step);
* at a feasible subproblem minimiser, variables whose multiplier has the wrong sign are released
  (all of them; after a degenerate zero-length step only the worst, so the objective decreases
  strictly and the method cannot cycle).

Two front ends:

* :func:`solve_box_qp`  dense H (n x n).
* :func:`solve_box_lsq` ``min 0.5 |A x - b|^2 + 0.5 sum d_i x_i^2`` with A short and wide (m tracked
  DoFs x n muscles, m << n).  The free subproblem is solved through the m x m matrix
  ``S = I + A_F D_F^-1 A_F'`` (Woodbury), which is *updated* by the columns that enter or leave F
  rather than rebuilt, so an iteration costs O(m^2 k + m^3/3) instead of O(m^2 n); the loop is
  compiled with numba (``qp_lsq.py``).
* :func:`solve_box_lsq_dual` the same problem in its m-dimensional dual (the controller's
  ``qp="dual"``), exact every time.

Why two least-squares solvers (measured 2026-12-14, docs/tracking-controller-notes.md).  The active-set loop changes its working set
a few bounds at a time: on the 416-muscle body, where a hundred bounds change between control steps,
at least 15 of the first 201 plans of a built-in-gait episode stopped at its 100-iteration cap short
of the optimum (objective up to 2x the optimum's, aid forces off by up to 80 N; they needed 110-500
iterations).  The dual solver below is exact every time, but the capped loop is what the walking
validations passed with (with the exoskeleton attached the dual plans fell in 1 of 10 trials, the
capped ones in none), so it stays the controller's default (``qp="active_set"``).  With ``r = A x -
b`` and multiplier ``y`` the dual function is

    psi(y) = -0.5 |y|^2 - b'y + sum_i min_{lo_i <= x_i <= hi_i} (0.5 d_i x_i^2 + (A'y)_i x_i),

solved in closed form by ``x_i(y) = clip(-(A'y)_i / d_i, lo_i, hi_i)``. psi is concave, piecewise
quadratic and differentiable in only m variables: ``grad = A x(y) - b - y`` and its generalized
Hessian is ``-(I + A_F D_F^-1 A_F')`` (F = the unclipped x_i), so a semismooth Newton method with an
exact line search on psi (its derivative along a direction is piecewise linear: walk the
breakpoints; a plain Armijo search needed 100+ steps) converges in a few steps (7-20 warm-started,
33-63 cold), exactly once the right pieces are found (strong duality: x(y*) is the primal
minimiser). Warm-started with the previous plan's y.

Why no library solver (measured 2026-12-21, docs/tracking-qp-solvers.md, bench/bench_qp_replay.py):
on the full body's recorded QPs (37 x 422) DAQP, proxsuite and quadprog took 5-87x the median time of
the loop below, which works in the m = 37 tracked DoFs instead of on an n x n matrix; on myolegs
(20 x 86) DAQP is on par at the median.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.linalg.lapack import dpotrf, dpotrs

from .qp_lsq import active_set


def clip(x, lo, hi):
    """np.clip without its Python wrapper (the same numbers; the QP loop calls it thousands of times
    per simulated second; the controller's activation bounds use it too)."""
    return np.minimum(np.maximum(x, lo), hi)


def _nonzero(mask) -> np.ndarray:
    """np.flatnonzero of a 1-D array, without its wrapper."""
    return mask.nonzero()[0]


@dataclasses.dataclass
class QPResult:
    x: np.ndarray
    iterations: int          # free-subproblem solves (active set) or Newton steps (dual)
    converged: bool
    at_lower: np.ndarray     # boolean masks of the final bounds
    at_upper: np.ndarray
    dual: np.ndarray | None = None   # solve_box_lsq_dual: the multiplier y (= the residual A x - b)

    @property
    def warm(self):
        """What to pass back as ``warm`` for a nearby problem: the dual vector, or the bound masks."""
        return self.dual if self.dual is not None else (self.at_lower, self.at_upper)


def _initial_sets(x0, warm, lo, hi):
    n = len(lo)
    if warm is not None and len(warm[0]) == n:
        at_lo, at_hi = (np.asarray(w, bool).copy() for w in warm)
        at_hi &= ~at_lo
    elif x0 is not None:
        x0 = np.asarray(x0, float)
        at_lo = x0 <= lo
        at_hi = (x0 >= hi) & ~at_lo
    else:
        at_lo, at_hi = np.zeros(n, bool), np.zeros(n, bool)
    fixed = lo >= hi                      # degenerate intervals: always "at lower"
    at_lo |= fixed
    at_hi &= ~fixed
    return at_lo, at_hi, fixed


def _start(x0, warm, lo, hi):
    """The loop's start: (x, at_lower, at_upper, fixed), x clipped to the box and on its working
    set's bounds."""
    at_lo, at_hi, fixed = _initial_sets(x0, warm, lo, hi)
    x = clip(np.zeros(len(lo)) if x0 is None else np.asarray(x0, float), lo, hi)
    x[at_lo] = lo[at_lo]
    x[at_hi] = hi[at_hi]
    return x, at_lo, at_hi, fixed


class _Dense:
    def __init__(self, H, f):
        self.H, self.f = H, f

    def grad(self, x):
        return self.H @ x + self.f

    def value(self, x):
        return 0.5 * x @ (self.H @ x) + self.f @ x

    def solve(self, free, x):
        """Minimiser over the free variables, the others held at x."""
        bound = ~free
        rhs = -(self.f[free] + self.H[np.ix_(free, bound)] @ x[bound])
        c = cho_factor(self.H[np.ix_(free, free)], lower=True, check_finite=False)
        return cho_solve(c, rhs, check_finite=False)


def _active_set(prob, lo, hi, x0, warm, max_iter, tol) -> QPResult:
    n = len(lo)
    x, at_lo, at_hi, fixed = _start(x0, warm, lo, hi)
    single = False
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        free = ~(at_lo | at_hi)
        if free.any():
            target = prob.solve(free, x)
            xf = x[free]
            p = target - xf
            lof, hif = lo[free], hi[free]
            # step to each variable's bound along p (inf where p = 0), clamped at 0
            moving = (p < 0) | (p > 0)
            ratio = np.divide(np.where(p < 0, lof, hif) - xf, p, out=np.full(len(p), np.inf), where=moving)
            np.maximum(ratio, 0.0, out=ratio)
            alpha = float(ratio.min(initial=np.inf))
            if alpha < 1.0:
                idx = _nonzero(free)
                x_ratio = x.copy()
                x_ratio[free] = clip(xf + alpha * p, lof, hif)
                if alpha > 0.0:
                    x_proj = x.copy()
                    x_proj[free] = clip(target, lof, hif)
                if alpha > 0.0 and prob.value(x_proj) < prob.value(x_ratio):
                    x = x_proj                       # projected full step: many bounds at once
                    hit_lo = idx[target <= lof]
                    hit_hi = idx[target >= hif]
                else:
                    x = x_ratio                      # ratio test: the first bound(s) hit
                    pos = _nonzero(ratio <= alpha * (1 + 1e-12) + 1e-15)
                    neg = p[pos] < 0
                    hit_lo, hit_hi = idx[pos[neg]], idx[pos[~neg]]
                    single = single or alpha == 0.0  # a released variable bounced straight back
                at_lo[hit_lo] = True
                at_hi[hit_hi] = True
                x[hit_lo] = lo[hit_lo]
                x[hit_hi] = hi[hit_hi]
                continue
            x[free] = target
        g = prob.grad(x)
        scale = tol * (1.0 + np.abs(g).max())
        viol = np.where(at_lo & ~fixed, -g, 0.0) + np.where(at_hi, g, 0.0)
        bad = viol > scale
        if not bad.any():
            converged = True
            break
        if single:  # release only the worst multiplier: strictly monotone, cannot cycle
            keep = np.zeros(n, bool)
            keep[np.argmax(np.where(bad, viol, -np.inf))] = True
            bad &= keep
            single = False
        at_lo &= ~bad
        at_hi &= ~bad
    return QPResult(x=x, iterations=it, converged=converged, at_lower=at_lo, at_upper=at_hi)


def solve_box_qp(H, f, lo, hi, x0=None, warm=None, max_iter: int = 200, tol: float = 1e-9) -> QPResult:
    """Dense H (symmetric positive definite).  ``warm``: (at_lower, at_upper) masks from a previous
    result, or a start point ``x0`` (its bounds at a bound form the initial working set)."""
    H = np.asarray(H, float)
    f = np.asarray(f, float)
    return _active_set(_Dense(H, f), np.asarray(lo, float), np.asarray(hi, float), x0, warm, max_iter, tol)


def solve_box_lsq(A, b, d, lo, hi, x0=None, warm=None, max_iter: int = 200, tol: float = 1e-9) -> QPResult:
    """min 0.5 |A x - b|^2 + 0.5 sum d_i x_i^2 on the box (d > 0, A is m x n).

    Same as ``solve_box_qp(A'A + diag(d), -A'b, ...)``, without forming anything n x n: the
    active-set loop works in the m x m Woodbury matrix, compiled (``qp_lsq.py``)."""
    A = np.asarray(A, float)
    b = np.ascontiguousarray(b, float)
    d = np.ascontiguousarray(d, float)
    lo, hi = np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float)
    if np.any(d <= 0):
        raise ValueError("solve_box_lsq: every d_i must be > 0")
    x, at_lo, at_hi, fixed = _start(x0, warm, lo, hi)
    it, converged = active_set(np.ascontiguousarray(A.T), b, d, lo, hi, x, at_lo, at_hi, fixed,
                               int(max_iter), float(tol))
    return QPResult(x=x, iterations=int(it), converged=bool(converged), at_lower=at_lo, at_upper=at_hi)


def solve_box_lsq_dual(A, b, d, lo, hi, x0=None, warm=None, max_iter: int = 200, tol: float = 1e-9) -> QPResult:
    """min 0.5 |A x - b|^2 + 0.5 sum d_i x_i^2 on the box (d > 0, A is m x n), by semismooth Newton on
    the dual (module docstring).  ``warm``: the ``dual`` of a previous result (or ``x0``: its residual
    is the start).  Converged when the dual gradient ``A x(y) - b - y`` (the primal residual's
    mismatch) is below ``tol * (1 + |b|)`` in max norm.  Same minimiser as
    ``solve_box_qp(A'A + diag(d), -A'b, ...)``, with no n x n (or n-sized working-set) algebra."""
    A = np.ascontiguousarray(A, float)
    b = np.asarray(b, float)
    d = np.asarray(d, float)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if np.any(d <= 0):
        raise ValueError("solve_box_lsq_dual: every d_i must be > 0")
    m = A.shape[0]
    dinv = 1.0 / d
    if warm is not None and not isinstance(warm, tuple) and np.shape(warm) == (m,):
        y = np.asarray(warm, float).copy()
    elif x0 is not None:
        y = A @ clip(np.asarray(x0, float), lo, hi) - b
    else:
        y = np.zeros(m)
    scale = tol * (1.0 + np.abs(b).max(initial=0.0))

    def primal(y):
        u = -(A.T @ y) * dinv
        x = clip(u, lo, hi)
        return x, u

    x, u = primal(y)
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        g = A @ x - b - y
        if np.abs(g).max() <= scale:
            converged = True
            break
        free = (u > lo) & (u < hi)
        Af = A[:, free]
        S = np.eye(m) + (Af * dinv[free]) @ Af.T
        c, _ = dpotrf(S, lower=1, clean=0)                # S = I + PSD: always positive definite
        step, _ = dpotrs(c, g, lower=1)
        t = _exact_step(A, b, d, lo, hi, y, u, step)
        y = y + t * step
        x, u = primal(y)
    return QPResult(x=x, iterations=it, converged=converged, at_lower=x <= lo, at_upper=(x >= hi) & (x > lo), dual=y)


def _exact_step(A, b, d, lo, hi, y, u, s) -> float:
    """Maximiser t >= 0 of the concave, piecewise-quadratic dual along y + t s.

    With w = -(A's) / d, x_i(t) = clip(u_i + t w_i, lo_i, hi_i) and the derivative
    phi'(t) = s'(A x(t) - b - y - t s) = -sum d_i w_i x_i(t) - s'(b + y) - t |s|^2 is piecewise linear and
    decreasing; its slope drops by d_i w_i^2 while x_i is unclipped.  Walk the sorted breakpoints to its
    root."""
    dw = -(A.T @ s)                      # = d * w
    w = dw / d
    dphi0 = -dw @ clip(u, lo, hi) - s @ (b + y)
    if dphi0 <= 0.0:
        return 0.0
    ss = s @ s
    nz = _nonzero(w)
    wz, uz = w[nz], u[nz]
    pos = wz > 0
    t_in = (np.where(pos, lo[nz], hi[nz]) - uz) / wz      # unclipped for t in (t_in, t_out)
    t_out = (np.where(pos, hi[nz], lo[nz]) - uz) / wz
    q = dw[nz] * wz                                        # d_i w_i^2
    inside = (t_in < 0) & (t_out > 0)
    enter, leave = t_in >= 0, t_out > 0
    times = np.concatenate([t_in[enter], t_out[leave]])
    delta = np.concatenate([-q[enter], q[leave]])
    order = np.argsort(times)
    times, delta = times[order], delta[order]
    slopes = (-ss - q[inside].sum()) + np.concatenate([[0.0], np.cumsum(delta)])   # on [T_{k-1}, T_k]
    dphi = dphi0 + np.concatenate([[0.0], np.cumsum(slopes[:-1] * np.diff(times, prepend=0.0))])
    below = dphi <= 0.0
    k = int(np.argmax(below)) if below.any() else len(dphi)
    t0 = times[k - 2] if k >= 2 else 0.0
    v0, sl = dphi[k - 1], slopes[k - 1]
    return float(t0 - v0 / sl) if sl < 0 else float(t0)
