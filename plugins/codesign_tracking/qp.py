"""Box-constrained convex QP:  min 0.5 x'Hx + f'x  s.t.  lo <= x <= hi  (numpy only).

A projected-Newton method (Bertsekas 1982; the variant of Tassa et al.'s ``boxQP``): at each iterate
the variables at a bound whose gradient pushes outward are clamped, a Newton step is taken on the
free ones and projected back onto the box with an Armijo back-tracking search.  Many bounds enter or
leave the active set per iteration, and with a warm start from the previous control step it converges
in a few iterations.  Each iteration factors the free block of H; :func:`solve_box_lsq` instead works
on the least-squares form ``H = A'A + diag(d)`` with ``A`` short and wide (tracked DoFs x muscles) and
factors only an ``m x m`` matrix per iteration (Woodbury identity), which is what a 416-muscle body needs.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import cho_factor, cho_solve, LinAlgError


@dataclasses.dataclass
class QPResult:
    x: np.ndarray
    iterations: int
    converged: bool
    value: float


def _clamped(x, g, lo, hi):
    return ((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0))


def solve_box_qp(H, f, lo, hi, x0=None, max_iter: int = 50, tol: float = 1e-9,
                 armijo: float = 0.1, backtrack: float = 0.5, min_step: float = 1e-12) -> QPResult:
    """Dense projected Newton.  ``H`` symmetric positive definite (n x n)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    x = np.clip(np.zeros(len(f)) if x0 is None else np.asarray(x0, float), lo, hi)

    def newton(free, g):
        c = cho_factor(H[np.ix_(free, free)], lower=True, check_finite=False)
        return -cho_solve(c, g[free], check_finite=False)

    def value(v):
        return 0.5 * v @ (H @ v) + f @ v

    return _projected_newton(x, lambda v: H @ v + f, value, newton, lo, hi, max_iter, tol, armijo,
                             backtrack, min_step)


def solve_box_lsq(A, b, d, lo, hi, x0=None, max_iter: int = 50, tol: float = 1e-9,
                  armijo: float = 0.1, backtrack: float = 0.5, min_step: float = 1e-12) -> QPResult:
    """min 0.5 |A x - b|^2 + 0.5 sum d_i x_i^2 on the box, d > 0, A (m x n).

    Equivalent to ``solve_box_qp(A'A + diag(d), -A'b, ...)``; the Newton system on the free set F,
    ``(A_F' A_F + D_F) dx = -g_F``, is solved as ``dx = -D^-1 (g - A_F' S^-1 A_F D^-1 g)`` with
    ``S = I + A_F D_F^-1 A_F'`` (m x m), so nothing n x n is ever formed."""
    A = np.asarray(A, float)
    b = np.asarray(b, float)
    d = np.asarray(d, float)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    m, n = A.shape
    x = np.clip(np.zeros(n) if x0 is None else np.asarray(x0, float), lo, hi)
    eye = np.eye(m)

    def grad(v):
        return A.T @ (A @ v - b) + d * v

    def value(v):
        r = A @ v - b
        return 0.5 * (r @ r + d @ (v * v))

    def newton(free, g):
        Af = A[:, free]
        dinv = 1.0 / d[free]
        gf = g[free]
        if free.sum() <= m:  # small free set: the direct system is cheaper
            c = cho_factor(Af.T @ Af + np.diag(d[free]), lower=True, check_finite=False)
            return -cho_solve(c, gf, check_finite=False)
        Ad = Af * dinv
        S = eye + Ad @ Af.T
        c = cho_factor(S, lower=True, check_finite=False)
        y = dinv * gf
        return -(y - Ad.T @ cho_solve(c, Af @ y, check_finite=False))

    return _projected_newton(x, grad, value, newton, lo, hi, max_iter, tol, armijo, backtrack, min_step)


def _projected_newton(x, grad, value, newton, lo, hi, max_iter, tol, armijo, backtrack, min_step):
    fx = value(x)
    it = 0
    converged = False
    for it in range(1, max_iter + 1):
        g = grad(x)
        clamped = _clamped(x, g, lo, hi)
        free = ~clamped
        gf = g[free]
        scale = 1.0 + np.abs(gf).max(initial=0.0)
        if not free.any() or np.abs(gf).max() <= tol * scale:
            converged = True
            it -= 1
            break
        try:
            step_f = newton(free, g)
        except LinAlgError:
            step_f = -gf  # not expected for PD problems; fall back to a gradient step
        search = np.zeros_like(x)
        search[free] = step_f
        slope = gf @ step_f
        if slope >= 0:  # numerical trouble: nothing to gain along this direction
            converged = True
            break
        t = 1.0
        while True:
            x_new = np.clip(x + t * search, lo, hi)
            f_new = value(x_new)
            if f_new - fx <= armijo * t * slope or t < min_step:
                break
            t *= backtrack
        if t < min_step:
            converged = True
            break
        improvement = fx - f_new
        x, fx = x_new, f_new
        if t == 1.0 and np.all((x_new[free] > lo[free]) & (x_new[free] < hi[free])):
            # A full, unprojected Newton step lands on the exact minimiser of this face; one more
            # gradient evaluation (next loop) confirms the multipliers of the clamped set.
            continue
        if improvement <= 1e-14 * (1.0 + abs(fx)):
            converged = True
            break
    else:
        g = grad(x)
        free = ~_clamped(x, g, lo, hi)
        converged = not free.any() or np.abs(g[free]).max() <= tol * (1.0 + np.abs(g[free]).max())
    return QPResult(x=x, iterations=it, converged=bool(converged), value=float(fx))
