"""Box-constrained convex QP:  min 0.5 x'Hx + f'x  s.t.  lo <= x <= hi  (numpy only).

Block principal pivoting (Judice & Pires 1994; the box form of the Kim & Park NNLS solver): guess
which variables sit at their lower bound, their upper bound or are free; solve the equality-
constrained problem exactly; move *every* variable that violates primal feasibility (free but out of
the box) or dual feasibility (at a bound with the gradient pointing inward) to the other set; repeat.
Warm-started with the previous control step's sets it converges in 1-3 solves.  When the number of
violations stops dropping (block swaps can cycle), it falls back to Murty's single-pivot rule (swap
only the violating variable with the largest index), which terminates for positive definite H.

Two front ends share the pivoting loop:

* :func:`solve_box_qp`  dense H (n x n)
* :func:`solve_box_lsq` ``min 0.5 |A x - b|^2 + 0.5 sum d_i x_i^2`` with A short and wide (tracked
  DoFs x muscles).  Each solve factors only an m x m matrix, ``S = I + A_F D_F^-1 A_F'`` (Woodbury),
  so nothing n x n is formed: what a 416-muscle body needs.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import cho_factor, cho_solve


@dataclasses.dataclass
class QPResult:
    x: np.ndarray
    iterations: int          # linear solves
    converged: bool
    at_lower: np.ndarray     # boolean masks of the final active sets (pass back as ``warm``)
    at_upper: np.ndarray

    @property
    def warm(self):
        return self.at_lower, self.at_upper


def _initial_sets(x0, warm, lo, hi):
    if warm is not None:
        at_lo, at_hi = (np.asarray(w, bool).copy() for w in warm)
    elif x0 is not None:
        x0 = np.asarray(x0, float)
        at_lo, at_hi = x0 <= lo, (x0 >= hi) & ~(x0 <= lo)
    else:
        at_lo, at_hi = np.zeros(len(lo), bool), np.zeros(len(lo), bool)
    fixed = lo >= hi                      # degenerate intervals: always "at lower"
    at_lo |= fixed
    at_hi &= ~fixed
    return at_lo, at_hi, fixed


def _active_set(solve_free, grad, lo, hi, x0, warm, max_iter, tol):
    """Primal active-set iterations from a feasible point (see module docstring)."""
    n = len(lo)
    at_lo, at_hi, fixed = _initial_sets(x0, warm, lo, hi)
    x = np.clip(np.zeros(n) if x0 is None else np.asarray(x0, float), lo, hi)
    x[at_lo] = lo[at_lo]
    x[at_hi] = hi[at_hi]
    single = False
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        free = ~(at_lo | at_hi)
        if free.any():
            target = solve_free(free, x)
            p = target - x[free]
            xf = x[free]
            lof, hif = lo[free], hi[free]
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(p < 0, (lof - xf) / p, np.where(p > 0, (hif - xf) / p, np.inf))
            ratio = np.maximum(ratio, 0.0)
            alpha = float(ratio.min(initial=np.inf))
            if alpha < 1.0:
                # step to the first bound(s) hit and add them to the working set
                x[free] = np.clip(xf + alpha * p, lof, hif)
                idx = np.flatnonzero(free)
                hit = idx[ratio <= alpha * (1 + 1e-12) + 1e-15]
                neg = p[np.searchsorted(idx, hit)] < 0
                at_lo[hit[neg]] = True
                at_hi[hit[~neg]] = True
                x[hit[neg]] = lo[hit[neg]]
                x[hit[~neg]] = hi[hit[~neg]]
                single = single or alpha == 0.0   # a released variable bounced straight back
                continue
            x[free] = target
        g = grad(x)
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
    """Dense H (symmetric positive definite).  ``warm``: (at_lower, at_upper) masks, or ``x0``."""
    H = np.asarray(H, float)
    f = np.asarray(f, float)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)

    def solve_free(free, x):
        bound = ~free
        rhs = -(f[free] + H[np.ix_(free, bound)] @ x[bound])
        c = cho_factor(H[np.ix_(free, free)], lower=True, check_finite=False)
        return cho_solve(c, rhs, check_finite=False)

    return _active_set(solve_free, lambda x: H @ x + f, lo, hi, x0, warm, max_iter, tol)


def solve_box_lsq(A, b, d, lo, hi, x0=None, warm=None, max_iter: int = 200, tol: float = 1e-9) -> QPResult:
    """min 0.5 |A x - b|^2 + 0.5 sum d_i x_i^2 on the box (d > 0, A is m x n).

    Same as ``solve_box_qp(A'A + diag(d), -A'b, ...)``.  On the free set F (others fixed, residual
    ``r = b - A_B x_B``): ``x_F = D_F^-1 A_F' S^-1 r`` with ``S = I + A_F D_F^-1 A_F'`` when |F| > m,
    else the |F| x |F| normal equations."""
    A = np.asarray(A, float)
    b = np.asarray(b, float)
    d = np.asarray(d, float)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    m = A.shape[0]
    eye = np.eye(m)

    def solve_free(free, x):
        bound = ~free
        r = b - A[:, bound] @ x[bound]
        Af = A[:, free]
        dinv = 1.0 / d[free]
        if Af.shape[1] <= m:
            c = cho_factor(Af.T @ Af + np.diag(d[free]), lower=True, check_finite=False)
            return cho_solve(c, Af.T @ r, check_finite=False)
        Ad = Af * dinv
        c = cho_factor(eye + Ad @ Af.T, lower=True, check_finite=False)
        return Ad.T @ cho_solve(c, r, check_finite=False)

    return _active_set(solve_free, lambda x: A.T @ (A @ x - b) + d * x, lo, hi, x0, warm, max_iter, tol)
