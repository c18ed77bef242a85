"""The active-set loop of ``qp.solve_box_lsq``, compiled with numba.

The same algorithm as ``qp._active_set`` on ``qp._LeastSquares`` (working set, ratio test or
projected full step, release of wrong-signed multipliers, the Woodbury matrix
``S = I + A_F D_F^-1 A_F'`` updated by the columns that enter or leave F), written as loops:
the controller solves tens of these small problems per physics step, and in numpy each iteration
was a dozen array calls whose overhead cost more than their arithmetic. The m x m Cholesky is
written out (m is the number of tracked DoFs, 20-40). ``tests/test_tracking.py`` checks it against
scipy's bounded least squares and against the numpy loop, iteration count included.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _cholesky(S, L) -> bool:
    """Lower Cholesky factor of S (lower triangle read) into L; False if S is not positive definite."""
    m = S.shape[0]
    for j in range(m):
        s = S[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, m):
            t = S[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
    return True


@njit(cache=True)
def _chol_solve(L, r, y):
    m = L.shape[0]
    for i in range(m):                     # L z = r
        t = r[i]
        for k in range(i):
            t -= L[i, k] * y[k]
        y[i] = t / L[i, i]
    for i in range(m - 1, -1, -1):         # L' y = z
        t = y[i]
        for k in range(i + 1, m):
            t -= L[k, i] * y[k]
        y[i] = t / L[i, i]


@njit(cache=True)
def _rank_update(S, At, dinv, j, sign):
    """S += sign * dinv_j a_j a_j' (lower triangle), a_j = column j of A = row j of At."""
    m = S.shape[0]
    w = sign * dinv[j]
    for i in range(m):
        ai = w * At[j, i]
        for k in range(i + 1):
            S[i, k] += ai * At[j, k]


@njit(cache=True)
def _rebuild(S, At, dinv, free):
    m = S.shape[0]
    S[:, :] = 0.0
    for i in range(m):
        S[i, i] = 1.0
    for j in range(At.shape[0]):
        if free[j]:
            _rank_update(S, At, dinv, j, 1.0)


@njit(cache=True)
def _residual(At, b, x):
    """A x - b."""
    r = -b.copy()
    for j in range(At.shape[0]):
        xj = x[j]
        if xj != 0.0:
            for i in range(r.shape[0]):
                r[i] += At[j, i] * xj
    return r


@njit(cache=True)
def _value(At, b, d, x):
    r = _residual(At, b, x)
    v = 0.0
    for i in range(r.shape[0]):
        v += r[i] * r[i]
    for j in range(x.shape[0]):
        v += d[j] * x[j] * x[j]
    return 0.5 * v


@njit(cache=True)
def active_set(At, b, d, lo, hi, x, at_lo, at_hi, fixed, max_iter, tol):
    """Minimise 0.5 |A x - b|^2 + 0.5 d'(x*x) on [lo, hi] from the working set (at_lo, at_hi) and
    the start x (both updated in place). ``At`` is A transposed (n x m, C order). Returns
    (iterations, converged)."""
    n, m = At.shape
    dinv = 1.0 / d
    S = np.empty((m, m))
    L = np.zeros((m, m))
    y = np.empty(m)
    prev = np.zeros(n, np.bool_)
    have_S = False
    single = False
    converged = False
    free = np.empty(n, np.bool_)
    target = np.empty(n)
    p = np.empty(n)
    ratio = np.empty(n)
    it = 0
    for it in range(1, max_iter + 1):
        nfree = 0
        for j in range(n):
            free[j] = not (at_lo[j] or at_hi[j])
            nfree += free[j]
        if nfree > 0:
            # the free subproblem's minimiser, through S updated by the columns that changed
            changed = 0
            if have_S:
                for j in range(n):
                    changed += free[j] != prev[j]
            if not have_S or changed > m // 2:
                _rebuild(S, At, dinv, free)
            else:
                for j in range(n):
                    if free[j] and not prev[j]:
                        _rank_update(S, At, dinv, j, 1.0)
                for j in range(n):
                    if prev[j] and not free[j]:
                        _rank_update(S, At, dinv, j, -1.0)
            have_S = True
            prev[:] = free
            if not _cholesky(S, L):     # not expected (S = I + PSD): rebuild once
                _rebuild(S, At, dinv, free)
                _cholesky(S, L)
            xb = np.where(free, 0.0, x)
            r = -_residual(At, b, xb)   # b - A xb
            _chol_solve(L, r, y)
            alpha = np.inf
            for j in range(n):
                if free[j]:
                    t = 0.0
                    for i in range(m):
                        t += At[j, i] * y[i]
                    target[j] = dinv[j] * t
                    p[j] = target[j] - x[j]
                    if p[j] < 0.0:
                        ratio[j] = (lo[j] - x[j]) / p[j]
                    elif p[j] > 0.0:
                        ratio[j] = (hi[j] - x[j]) / p[j]
                    else:
                        ratio[j] = np.inf
                    if ratio[j] < 0.0:
                        ratio[j] = 0.0
                    if ratio[j] < alpha:
                        alpha = ratio[j]
            if alpha < 1.0:
                x_ratio = x.copy()
                x_proj = x.copy()
                for j in range(n):
                    if free[j]:
                        x_ratio[j] = min(max(x[j] + alpha * p[j], lo[j]), hi[j])
                        x_proj[j] = min(max(target[j], lo[j]), hi[j])
                if alpha > 0.0 and _value(At, b, d, x_proj) < _value(At, b, d, x_ratio):
                    x[:] = x_proj                # projected full step: many bounds at once
                    for j in range(n):
                        if free[j]:
                            if target[j] <= lo[j]:
                                at_lo[j] = True
                                x[j] = lo[j]
                            if target[j] >= hi[j]:
                                at_hi[j] = True
                                x[j] = hi[j]
                else:
                    x[:] = x_ratio               # ratio test: the first bound(s) hit
                    cut = alpha * (1 + 1e-12) + 1e-15
                    for j in range(n):
                        if free[j] and ratio[j] <= cut:
                            if p[j] < 0:
                                at_lo[j] = True
                                x[j] = lo[j]
                            else:
                                at_hi[j] = True
                                x[j] = hi[j]
                    single = single or alpha == 0.0  # a released variable bounced straight back
                continue
            for j in range(n):
                if free[j]:
                    x[j] = target[j]
        # multipliers of the bounds: the gradient A'(A x - b) + d x
        r = _residual(At, b, x)
        g = np.empty(n)
        gmax = 0.0
        for j in range(n):
            t = 0.0
            for i in range(m):
                t += At[j, i] * r[i]
            g[j] = t + d[j] * x[j]
            gmax = max(gmax, abs(g[j]))
        scale = tol * (1.0 + gmax)
        worst, worst_v, nbad = -1, -np.inf, 0
        bad = np.zeros(n, np.bool_)
        for j in range(n):
            v = 0.0
            if at_lo[j] and not fixed[j]:
                v -= g[j]
            if at_hi[j]:
                v += g[j]
            if v > scale:
                bad[j] = True
                nbad += 1
                if v > worst_v:
                    worst, worst_v = j, v
        if nbad == 0:
            converged = True
            break
        if single:      # release only the worst multiplier: strictly monotone, cannot cycle
            bad[:] = False
            bad[worst] = True
            single = False
        for j in range(n):
            if bad[j]:
                at_lo[j] = False
                at_hi[j] = False
    return it, converged
