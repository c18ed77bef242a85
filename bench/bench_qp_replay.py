"""Replay the tracking controller's box QPs with other solvers, side by side in one run.

1. Record: a short walking episode of ``myolegs`` and of ``myofullbody`` (task walk, no device, the
   controller's defaults) with the controller's QP entry point wrapped, so every QP it solves is
   kept as it was posed: ``min 0.5 |A x - b|^2 + 0.5 sum d_i x_i^2, lo <= x <= hi``, the start point
   ``x0``, the warm-start bound masks and the iteration cap.
2. Replay each episode's QPs in order with

   * ``hand-written``: ``codesign_tracking.qp.solve_box_lsq`` with the recorded warm start and the
     controller's 100-iteration cap (its result is what the controller used, bit for bit);
   * ``daqp``: DAQP (dual active set) on the dense ``H = A'A + diag(d)``, ``f = -A'b``, simple
     bounds, warm-started with the bounds active in its own previous solution;
   * ``daqp lifted``: DAQP on ``z = [x, r]``, ``r = A x - b`` as m equality rows, so H is diagonal
     (the m << n structure the hand-written solver exploits), warm-started the same way;
   * ``proxsuite``: proxsuite's dense ProxQP (box constraints), ``eps_abs`` 1e-9, warm-started with
     its own previous result;
   * ``quadprog``: Goldfarb-Idnani on the dense H with the box as 2 n inequalities (no warm start).

   Every external solver's time includes forming H and f from (A, b, d): the controller holds
   (A, b, d), so that is what adopting it would cost.  Variables with ``lo >= hi`` (the muscles that
   cross no tracked DoF) are fixed and eliminated for the external solvers, as the hand-written one
   fixes them.  QPs interleave solvers, so all see the same machine drift; each episode is replayed
   ``--passes`` times and each QP's best time kept (the shared machine's noise only adds time).

Agreement: the max abs difference of the solution vector (activations in [0, 1], aid in N and N m)
from the hand-written solution, and from an exact reference (the hand-written active set from the
same warm start with a 20000-iteration cap, converged to its 1e-9 tolerance): the capped
hand-written loop itself stops short of the optimum in some plans (plugins/codesign_tracking/README.md).
``unconverged``: QPs the hand-written loop left at its cap, or an external solver's exit status was
not "solved".  Results and the decision: docs/tracking-qp-solvers.md.

    pip install daqp proxsuite quadprog       # not project dependencies; a missing one is skipped
    python bench/bench_qp_replay.py [--legs 0.5] [--fullbody 0.4] [--passes 3] [--save FILE.npz]
"""
import argparse
import os
import platform
import time
import warnings

os.environ.setdefault("OMP_NUM_THREADS", "1")   # one thread for every library, as the controller runs BLAS
import numpy as np  # noqa: E402

warnings.filterwarnings("ignore")
import codesign_tracking.controller as tc  # noqa: E402
from codesign.sim.rollout import rollout  # noqa: E402
from codesign.sim.setup import Setup, SetupSpec  # noqa: E402
from codesign_tracking.qp import solve_box_lsq  # noqa: E402

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover
    threadpool_limits = None


# ------------------------------------------------------------------ record
def record(human: str, seconds: float) -> tuple[list[dict], dict]:
    """The QPs of one episode, in order, as the controller posed them, and the episode meta."""
    qps = []
    orig = tc.solve_box_lsq

    def wrapped(A, b, d, lo, hi, x0=None, warm=None, max_iter=200, **kw):
        res = orig(A, b, d, lo, hi, x0=x0, warm=warm, max_iter=max_iter, **kw)
        qps.append(dict(A=np.array(A), b=np.array(b), d=np.array(d), lo=np.array(lo), hi=np.array(hi),
                        x0=None if x0 is None else np.array(x0),
                        warm=None if warm is None else tuple(np.array(w) for w in warm),
                        max_iter=max_iter, x=res.x.copy(), iterations=res.iterations, converged=res.converged))
        return res

    s = Setup(SetupSpec(human=human, device=None, task="walk", human_controller="tracking"))
    tc.solve_box_lsq = wrapped
    try:
        _, meta = rollout(s.comp, s.human_ctrl, s.device_ctrl, seconds)
    finally:
        tc.solve_box_lsq = orig
    return qps, meta


# ------------------------------------------------------------------ solvers
def _reduced(q):
    """Fixed variables eliminated: (free mask, A_F, b - A_X lo_X, d_F, lo_F, hi_F)."""
    lo, hi = q["lo"], q["hi"]
    free = lo < hi
    A = q["A"]
    b = q["b"] - A[:, ~free] @ lo[~free]
    return free, np.ascontiguousarray(A[:, free]), b, q["d"][free], lo[free], hi[free]


def _dense(Af, b, d):
    H = Af.T @ Af
    H[np.diag_indices_from(H)] += d
    return H, -(Af.T @ b)


def _full(q, free, xf):
    x = q["lo"].copy()
    x[free] = xf
    return x


class HandWritten:
    name = "hand-written"

    def __init__(self, max_iter=None):
        self.max_iter = max_iter

    def reset(self):
        pass

    def __call__(self, q):
        r = solve_box_lsq(q["A"], q["b"], q["d"], q["lo"], q["hi"], x0=q["x0"], warm=q["warm"],
                          max_iter=self.max_iter or q["max_iter"])
        return r.x, r.converged


class Daqp:
    name = "daqp"

    def __init__(self):
        import daqp
        self.daqp = daqp
        self.reset()

    def reset(self):
        self.prev = None          # (free mask, at_lo, at_hi) of the last solution

    def __call__(self, q):
        free, Af, b, d, lo, hi = _reduced(q)
        H, f = _dense(Af, b, d)
        n = len(d)
        sense = np.zeros(n, dtype=np.int32)
        if self.prev is not None and np.array_equal(self.prev[0], free):
            sense[self.prev[2]] = 1                   # ACTIVE (upper)
            sense[self.prev[1]] = 1 | 2               # ACTIVE | LOWER
        xf, _, flag, _ = self.daqp.solve(H, f, np.zeros((0, n)), hi, lo, sense)
        xf = np.clip(xf, lo, hi)
        self.prev = (free, xf <= lo, (xf >= hi) & (xf > lo))
        return _full(q, free, xf), flag == 1


class DaqpLifted(Daqp):
    """DAQP on the structure the hand-written solver exploits: variables z = [x, r] with r = A x - b
    as m equality rows, so H = diag(d, 1) is diagonal (no n x n factorisation)."""
    name = "daqp lifted"

    def __call__(self, q):
        free, Af, b, d, lo, hi = _reduced(q)
        m, n = Af.shape
        H = np.diag(np.r_[d, np.ones(m)])
        E = np.hstack([-Af, np.eye(m)])                # r - A x = -b
        inf = np.full(m, np.inf)
        sense = np.zeros(n + 2 * m, dtype=np.int32)
        sense[n + m:] = 5                              # EQUALITY (the m rows of E)
        if self.prev is not None and np.array_equal(self.prev[0], free):
            sense[:n][self.prev[2]] = 1
            sense[:n][self.prev[1]] = 1 | 2
        z, _, flag, _ = self.daqp.solve(H, np.zeros(n + m), E, np.r_[hi, inf, -b], np.r_[lo, -inf, -b], sense)
        xf = np.clip(z[:n], lo, hi)
        self.prev = (free, xf <= lo, (xf >= hi) & (xf > lo))
        return _full(q, free, xf), flag == 1


class Proxsuite:
    name = "proxsuite"

    def __init__(self):
        from proxsuite import proxqp
        self.proxqp = proxqp
        self.reset()

    def reset(self):
        self.qp, self.free = None, None

    def __call__(self, q):
        proxqp = self.proxqp
        free, Af, b, d, lo, hi = _reduced(q)
        H, f = _dense(Af, b, d)
        if self.qp is None or not np.array_equal(self.free, free):
            qp = proxqp.dense.QP(len(d), 0, 0, True)
            qp.settings.eps_abs, qp.settings.eps_rel, qp.settings.verbose = 1e-9, 0.0, False
            qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
            qp.init(H, f, None, None, None, None, None, lo, hi)
            self.qp, self.free = qp, free
        else:
            qp = self.qp
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            qp.update(H=H, g=f, l_box=lo, u_box=hi)
        qp.solve()
        ok = qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        return _full(q, free, np.clip(qp.results.x, lo, hi)), ok


class Quadprog:
    name = "quadprog"

    def __init__(self):
        import quadprog
        self.quadprog = quadprog
        self.C = {}

    def reset(self):
        pass

    def __call__(self, q):
        free, Af, b, d, lo, hi = _reduced(q)
        H, f = _dense(Af, b, d)
        n = len(d)
        C = self.C.get(n)
        if C is None:                                  # C' x >= [lo, -hi]
            C = self.C[n] = np.hstack([np.eye(n), -np.eye(n)])
        try:
            xf = self.quadprog.solve_qp(H, -f, C, np.r_[lo, -hi], 0)[0]
        except ValueError:
            return _full(q, free, np.clip(np.zeros(n), lo, hi)), False
        return _full(q, free, np.clip(xf, lo, hi)), True


def _solvers():
    out, missing = [HandWritten()], []
    for cls, pkg in ((Daqp, "daqp"), (DaqpLifted, "daqp"), (Proxsuite, "proxsuite"), (Quadprog, "quadprog")):
        try:
            out.append(cls())
        except ImportError:
            if pkg not in missing:
                missing.append(pkg)
    return out, missing


def _version(pkg):
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(pkg)
    except PackageNotFoundError:
        return "not installed"


# ------------------------------------------------------------------ replay
def replay(qps, solvers, passes):
    """Best-of-passes time (s) and solution of every QP for every solver, QPs in episode order."""
    times = np.full((len(solvers), len(qps)), np.inf)
    xs = [[None] * len(qps) for _ in solvers]
    ok = np.ones((len(solvers), len(qps)), bool)
    for _ in range(passes):
        for s in solvers:
            s.reset()
        for k, q in enumerate(qps):
            for i, s in enumerate(solvers):
                t0 = time.perf_counter()
                x, conv = s(q)
                dt = time.perf_counter() - t0
                times[i, k] = min(times[i, k], dt)
                xs[i][k], ok[i, k] = x, conv
    return times, xs, ok


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--legs", type=float, default=0.5, help="simulated s of the myolegs episode")
    ap.add_argument("--fullbody", type=float, default=0.4, help="simulated s of the myofullbody episode")
    ap.add_argument("--passes", type=int, default=3, help="replays of each episode (best time per QP kept)")
    ap.add_argument("--save", default=None, help="save the recorded QPs (npz)")
    a = ap.parse_args()
    if threadpool_limits is not None:
        threadpool_limits(1, "blas")   # stays in force for the process
    solvers, missing = _solvers()
    print(f"python {platform.python_version()}, numpy {np.__version__}; "
          + ", ".join(f"{p} {_version(p)}" for p in ("daqp", "proxsuite", "quadprog")))
    if missing:
        print("not installed (skipped):", ", ".join(missing))
    exact = HandWritten(max_iter=20000)
    saved = {}
    for human, seconds in (("myolegs", a.legs), ("myofullbody", a.fullbody)):
        if seconds <= 0:
            continue
        t0 = time.perf_counter()
        qps, meta = record(human, seconds)
        rec_s = time.perf_counter() - t0
        m, n = qps[0]["A"].shape
        nfix = int(np.sum(qps[0]["lo"] >= qps[0]["hi"]))
        its = np.array([q["iterations"] for q in qps])
        capped = int(sum(not q["converged"] for q in qps))
        print(f"\n{human}: {meta['duration_s']:.2f} s simulated{' (' + meta['reason'] + ')' if meta['reason'] else ''}, "
              f"{len(qps)} QPs of {m} rows x {n} variables ({nfix} fixed), recorded in {rec_s:.0f} s; "
              f"hand-written iterations per QP mean {its.mean():.1f}, median {np.median(its):.0f}, "
              f"max {its.max()}, {capped} stopped at the cap")
        ref = [exact(q) for q in qps]
        ref_ok = sum(c for _, c in ref)
        ref = [x for x, _ in ref]
        times, xs, ok = replay(qps, solvers, max(1, a.passes))
        same = all(np.array_equal(xs[0][k], q["x"]) for k, q in enumerate(qps))
        print(f"  replayed hand-written == controller's solution bit for bit: {same}; "
              f"exact reference converged in {ref_ok}/{len(qps)}")
        print(f"  {'solver':<14} {'median ms':>10} {'p90 ms':>8} {'mean ms':>8}  {'max|x - hand|':>14}"
              f"  {'max|x - exact|':>14}  {'unconverged':>11}")
        for i, s in enumerate(solvers):
            t = times[i] * 1e3
            dh = max(np.abs(xs[i][k] - xs[0][k]).max() for k in range(len(qps)))
            de = max(np.abs(xs[i][k] - ref[k]).max() for k in range(len(qps)))
            print(f"  {s.name:<14} {np.median(t):10.3f} {np.percentile(t, 90):8.3f} {t.mean():8.3f}  {dh:14.2e}"
                  f"  {de:14.2e}  {int((~ok[i]).sum()):>11}")
        conv = np.array([q["converged"] for q in qps])
        if conv.any() and (~conv).any():
            for i, s in enumerate(solvers[1:], 1):
                dh = max(np.abs(xs[i][k] - xs[0][k]).max() for k in np.flatnonzero(conv))
                print(f"  {s.name:<14} max|x - hand| over the {conv.sum()} QPs the hand-written loop converged on: {dh:.2e}")
        if a.save:
            for key in ("A", "b", "d", "lo", "hi", "x"):
                saved[f"{human}_{key}"] = np.array([q[key] for q in qps])
    if a.save:
        np.savez_compressed(a.save, **saved)


if __name__ == "__main__":
    main()
