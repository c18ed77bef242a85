"""The tracking controller's reference cache: the human's reference qpos/qvel/qacc and balance
quantities (COM, COM velocity, feet) on a time grid, from ``human.set_pose``."""
from __future__ import annotations

import mujoco
import numpy as np

from codesign.humankit import lowest_point, subtree_bodies
from codesign.interfaces import Pose, SimContext

# layout of the reference's balance quantities: COM, COM velocity, calcaneus positions (r, l) and the
# lowest point of each foot (r, l)
_XCOM, _XCOMV, _XFOOT, _XLOW, _XLEN = 0, 3, 6, 12, 14
_XPOS = (_XCOM, _XFOOT, _XFOOT + 3)


class ReferenceCache:
    """Reference qpos/qvel/qacc of the human on a time grid, from ``human.set_pose``.

    set_pose is Python-heavy (2.7 ms for myofullbody), so it is evaluated once per grid point
    (``ref_dt`` apart) and Hermite-interpolated in between (positions with velocities, velocities
    with accelerations).  A reference whose joints repeat after ``period`` is cached over one period
    only; the root's translation then advances by its per-period displacement."""

    def __init__(self, ctx: SimContext, t0: float, h: float, qidx, qpos_dof, quats, foot_depth=None):
        self.ctx, self.m = ctx, ctx.model
        self.scratch = mujoco.MjData(ctx.model)
        self.t0 = t0
        m = ctx.model
        self.root_body = int(m.jnt_bodyid[m.joint(ctx.human.root_joint).id])
        self.feet = []
        for side in "rl":
            seg = ctx.human.segment_map.get(f"calcn_{side}")
            if seg is None:
                self.feet = []
                break
            bid = m.body(seg).id
            bodies = subtree_bodies(m, bid)
            geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies
                     and (m.geom_contype[g] or m.geom_conaffinity[g])]
            self.feet.append((bid, geoms))
        self.qidx = qidx            # human qpos indices (into nq)
        self.qpos_dof = qpos_dof    # for scalar qpos entries: their dof (or -1 for quaternion entries)
        self.quats = quats          # list of (qpos address of w, dof address of omega)
        self.dofs = np.asarray(ctx.human_dofs, int)
        ref = self.reference = ctx.reference      # held: the grid is this reference's, whatever ctx gets later
        self.static = ref is None
        self.samples: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._qdots: dict[int, np.ndarray] = {}   # qpos time derivative per sample (see _qdot_at)
        self._last = None                         # (cell, its interpolation data): see _cell
        self.periodic = False
        self.h = h
        root = self.m.joint(ctx.human.root_joint)
        self.root_lin = np.searchsorted(qidx, np.arange(root.qposadr[0], root.qposadr[0] + 3))
        if self.static:
            self.h = 1.0
            return
        period = float(getattr(ref, "period", 0.0) or 0.0)
        if period > 0:
            n = max(2, int(round(period / h)))
            q0, v0, x0 = self._eval(t0)
            q1, v1, x1 = self._eval(t0 + period)
            dq = q1 - q0
            dq[self.root_lin] = 0.0
            if np.abs(dq).max() < 1e-6 and np.abs(v1 - v0).max() < 1e-5:
                self.periodic, self.n, self.h = True, n, period / n
                self.shift = np.zeros_like(q0)
                self.shift[self.root_lin] = (q1 - q0)[self.root_lin]
                move = (q1 - q0)[self.root_lin]
                self.xshift = np.zeros_like(x0)
                for a in _XPOS:
                    self.xshift[a:a + 3] = move
                self.samples[0] = (q0, v0, x0)
                if foot_depth is not None and self.feet:
                    self._refit_height(float(foot_depth))

    def _refit_height(self, depth: float) -> None:
        """Shift the whole reference vertically so that the lower foot sits ``depth`` (m, < 0: into the
        floor) on average over the cycle.  Tasks may sink the feet ~1 cm to make sure they carry
        weight, but MuJoCo's contact only yields ~1-2 mm under body weight: with the deeper feet the
        joint angles cannot all be met on the real floor and the aid ended up carrying ~4 % BW."""
        for k in range(self.n):
            self._sample(k)
        low = np.mean([min(x[_XLOW], x[_XLOW + 1]) for _, _, x in self.samples.values()])
        dz = depth - low
        zq = self.root_lin[2]
        for k, (q, v, x) in self.samples.items():
            q, x = q.copy(), x.copy()
            q[zq] += dz
            for a in _XPOS:
                x[a + 2] += dz
            x[_XLOW:_XLOW + 2] += dz
            self.samples[k] = (q, v, x)
        self.height_shift = dz
        self._last = None

    def _pose(self, t: float) -> Pose:
        if self.static:
            return self.ctx.human.default_pose()
        return self.reference.pose(t)

    def _eval(self, t: float):
        """qpos (human entries), qvel (human dofs) and the balance quantities ``_X*``."""
        d, m = self.scratch, self.m
        self.ctx.human.set_pose(m, d, self._pose(t))
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_subtreeVel(m, d)
        x = np.zeros(_XLEN)
        x[_XCOM:_XCOM + 3] = d.subtree_com[self.root_body]
        x[_XCOMV:_XCOMV + 3] = d.subtree_linvel[self.root_body]
        for k, (bid, geoms) in enumerate(self.feet):
            x[_XFOOT + 3 * k:_XFOOT + 3 * k + 3] = d.xpos[bid]
            x[_XLOW + k] = lowest_point(m, d, geoms) if geoms else d.xpos[bid, 2]
        return d.qpos[self.qidx].copy(), d.qvel[self.dofs].copy(), x

    def _sample(self, j: int):
        """(q, v, x) at grid index j (absolute, from t0)."""
        if self.periodic:
            k, c = j % self.n, j // self.n
            if k not in self.samples:
                self.samples[k] = self._eval(self.t0 + k * self.h)
            q, v, x = self.samples[k]
            return ((q + c * self.shift, v, x + c * self.xshift) if c else (q, v, x))
        if j not in self.samples:
            self.samples[j] = self._eval(self.t0 + j * self.h)
        return self.samples[j]

    def _qdot_at(self, j: int, q, v):
        """``_qdot(q, v)`` of grid sample j, computed once per sample: a period shift moves only the
        root translation, whose derivative is its velocity, so every cycle shares the same values."""
        k = j % self.n if self.periodic else j
        qd = self._qdots.get(k)
        if qd is None:
            qd = self._qdots[k] = self._qdot(q, v)
        return qd

    def _qdot(self, q, v):
        """Time derivative of the human qpos entries (quaternions: 0.5 q (x) [0, omega])."""
        qd = np.zeros_like(q)
        scalar = self.qpos_dof >= 0
        vfull = np.zeros(self.m.nv)
        vfull[self.dofs] = v
        qd[scalar] = vfull[self.qpos_dof[scalar]]
        for qa, da in self.quats:
            w = q[qa:qa + 4]
            om = vfull[da:da + 3]
            out = np.zeros(4)
            mujoco.mju_mulQuat(out, w, np.r_[0.0, om])
            qd[qa:qa + 4] = 0.5 * out
        return qd

    def at(self, t: float):
        """Reference (q over human qpos entries, v and a over human dofs) at time t."""
        if self.static:
            q, v, x = self._sample(0)
            return q, v, np.zeros_like(v), np.r_[x, np.zeros(6)]
        u = (t - self.t0) / self.h
        j = int(np.floor(u))
        s = u - j
        cell = self._cell(j)
        q1, qd1, q2, qd2, v1, v2, a0, a1, x1, x2, tail = cell
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        hh = self.h
        q = h00 * q1 + h10 * hh * qd1 + h01 * q2 + h11 * hh * qd2
        for qa, _ in self.quats:
            q[qa:qa + 4] /= np.linalg.norm(q[qa:qa + 4])
        v = h00 * v1 + h10 * hh * a0 + h01 * v2 + h11 * hh * a1
        a = (1 - s) * a0 + s * a1
        return q, v, a, np.concatenate(((1 - s) * x1 + s * x2, tail))

    def _cell(self, j: int):
        """What the Hermite interpolation of grid cell ``j`` (between samples j and j + 1) needs, kept
        for the last cell asked for: the controller asks for the same cell at every physics step
        within it (five at 2 ms on a 10 ms grid)."""
        if self._last is not None and self._last[0] == j:
            return self._last[1]
        qs, vs, xs = zip(*(self._sample(k) for k in (j - 1, j, j + 1, j + 2)))
        cell = (qs[1], self._qdot_at(j, qs[1], vs[1]), qs[2], self._qdot_at(j + 1, qs[2], vs[2]), vs[1], vs[2],
                (vs[2] - vs[0]) / (2 * self.h), (vs[3] - vs[1]) / (2 * self.h), xs[1], xs[2],
                # the feet's reference velocities (finite difference over the grid cell), appended
                (xs[2] - xs[1])[_XFOOT:_XFOOT + 6] / self.h)
        self._last = (j, cell)
        return cell
