"""``tracking``: a computed-muscle-control style, muscle-driven tracking controller (no training).

Every control step (see docs/human-control.md for where the formulation comes from):

1. Predict the next state exactly: copy MjData, ``mj_step`` once (whole model, device included;
   the position/velocity stages are reused from the last plan when the physics reached the same
   state, see ``_predict``).  With ``actearly = 0`` the excitation written now only changes the
   activation at t + dt, so the plan is made for the predicted state s(t + dt).
2. Desired acceleration on the human DoFs: ``qacc_des = qacc_ref + kp e + kd de`` with ``e`` from
   ``mj_differentiatePos(q, q_ref)``; the reference qpos/qvel come from ``human.set_pose`` on a scratch
   MjData (cached on a grid over one period and Hermite-interpolated; qacc_ref by central differences).
3. At s(t + dt) MuJoCo's forward dynamics is affine in the muscle activations ``a`` and the 6 root
   residuals ``r`` (within one contact active set):  ``qacc = qacc0 + K^-1 (R' diag(g) (a - a0) + S' r)``
   with ``K = M + J' diag(efc_D) J`` over the QUADRATIC constraint rows, ``R`` the moment matrix and
   ``g`` the force per unit activation (``mj_fwdActuation`` at act = 1 and 0).
4. Box QP (qp.py): ``min |W^1/2 (qacc(a, r) - qacc_des)|^2 + wa |a|^2 + wr |r / cap|^2`` with ``a`` in
   its one-step reachable interval and ``|r_i| <= cap_i``.
5. Excitation that makes the activation land on ``a*`` next step:  ``u = act + (a* - act) tau / dt``
   (tau by direction, MuJoCo's muscle time constants), written to ``ctrl[human_actuators]``; the
   residual planned for t + dt is applied through ``qfrc_applied`` on the root DoFs at the next call.

The residual ``r`` is the *balance aid*: an explicit, bounded world-frame wrench at the root body
origin, ``[fx, fy, fz]`` capped by ``force_cap`` (N) per world axis and ``[mx, my, mz]`` by
``moment_cap`` (N m) per world axis, reported by :meth:`TrackingController.aid`.
"""
from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np
# LAPACK directly: scipy 1.17's cho_factor / cho_solve call the same dpotrf / dpotrs with the same
# arguments behind ~0.1 ms of batching and checking wrappers per plan (bit-identical results)
from scipy.linalg.lapack import dpotrf, dpotrs

from codesign.humankit import subtree_bodies
from codesign.interfaces import MAJOR_JOINTS, CodesignError, Controller, SimContext

from .qp import clip, solve_box_lsq, solve_box_lsq_dual
from .reference_cache import _XCOM, _XCOMV, _XFOOT, _XLEN, _XLOW, ReferenceCache

try:  # BLAS threads fight over the two cores of a laptop-class machine; one is much faster here
    from threadpoolctl import ThreadpoolController
    _POOL = ThreadpoolController()
except Exception:  # pragma: no cover - threadpoolctl ships with scipy's usual installs
    _POOL = None

#: Default options.  Weights are per joint group: ``major`` = the canonical MAJOR_JOINTS the human
#: has; ``coupled`` = joints driven by a joint-equality polynomial (knee translations, patella, spine
#: segments, shoulder girdle); ``hand`` = DoFs distal to the wrist; ``other`` = every other human DoF
#: (subtalar, mtp, wrist, forearm, shoulder rotation, ...); ``root_rot`` / ``root_z`` / ``root_xy``.
DEFAULTS: dict[str, Any] = dict(
    kp=100.0, kd=20.0,
    # horizontal root position is tracked weakly (its absolute value drifts; see the README)
    root_xy_kp=0.0, root_xy_kd=10.0,
    # root orientation and height (None: kp / kd); softer than the joints (see the README)
    root_kp=25.0, root_kd=10.0,
    # spine: the canonical lumbar joints (also major); weighted above the legs so the QP does not trade
    # the trunk's posture for leg tracking (see the README: the trunk then sagged ~7 deg forward)
    weights=dict(major=1.0, spine=5.0, other=0.01, coupled=0.0, hand=0.0, root_rot=4.0, root_z=1.0, root_xy=0.5),
    wa=1.0, wr=1.0,
    # "uniform": wa per muscle; "volume": wa x (the muscle's F0 * L0 / the mean over muscles), an
    # effort closer to the metabolic rate (activation and maintenance heat scale with muscle mass)
    wa_weighting="uniform",
    force_cap=40.0, moment_cap=20.0,
    # "on": the capped balance aid above; "off": no external wrench at all (caps 0; a non-zero
    # force_cap / moment_cap is refused)
    aid="on",
    control_every=1,
    qp_iterations=100,
    # "active_set" (capped at qp_iterations; the validated default) or "dual" (exact; see qp.py)
    qp="active_set",
    ref_dt=0.01,
    # mean depth of the lower foot in the reference the controller tracks (m; None: as given)
    foot_depth=None,
    init_activation=True,
    set_initial_pose=True,
    blas_threads=1,
    # foot-placement balance feedback (rad per m/s and rad per m; 0 disables), its swing gating
    # (reference foot height, m) and offset cap (rad)
    fp_sag_v=0.5, fp_sag_d=0.5, fp_lat_v=0.5, fp_lat_d=0.5, fp_h0=0.005, fp_h1=0.02, fp_max=0.35,
    # compare COM velocities relative to the stance foot (True) or absolute (False)
    fp_relative=False,
)


def _caps(value, name: str) -> np.ndarray:
    """Per-world-axis aid caps from one number (all axes) or three (x, y, z)."""
    try:
        caps = np.broadcast_to(np.asarray(value, float), 3).copy()
    except (ValueError, TypeError):
        raise CodesignError(f"tracking: {name} must be one number or three (x, y, z), got {value!r}") from None
    if not np.all(np.isfinite(caps)) or np.any(caps < 0):
        raise CodesignError(f"tracking: {name} must be finite and >= 0, got {value!r}")
    return caps


_T = mujoco.mjtConstraint
_EQUALITY = int(_T.mjCNSTR_EQUALITY)
_FRICTION = (int(_T.mjCNSTR_FRICTION_DOF), int(_T.mjCNSTR_FRICTION_TENDON))
_ELLIPTIC = int(_T.mjCNSTR_CONTACT_ELLIPTIC)


def _clamp(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one float (the same value; a numpy call per scalar costs microseconds)."""
    return lo if x < lo else (hi if x > hi else x)


def _quadratic_rows(p, J, qacc):
    """Constraint rows in their quadratic (soft, linear-force) zone at ``qacc``.

    ``efc_state`` is not reliable for this: after MuJoCo 4.0.1's Newton solve some separating
    contact rows (zero force, positive jar) were still flagged QUADRATIC, and the K built from it
    mispredicted qacc by ~25 %.  So the zone is recomputed from the solution: equality rows always;
    inequality rows (limits, frictionless and pyramidal contacts) when ``jar = J qacc - aref < 0``;
    friction-loss rows while their force is strictly inside +-frictionloss; elliptic cones fall back
    to ``efc_state``."""
    nefc = p.nefc
    typ = p.efc_type[:nefc]
    jar = J @ qacc - p.efc_aref[:nefc]
    active = jar < 0
    active[typ == _EQUALITY] = True
    fric = (typ == _FRICTION[0]) | (typ == _FRICTION[1])     # np.isin costs 25 us here, this 2 us
    if fric.any():
        active[fric] = np.abs(p.efc_force[:nefc][fric]) < p.efc_frictionloss[:nefc][fric] * (1 - 1e-9)
    ell = typ == _ELLIPTIC
    if ell.any():
        active[ell] = p.efc_state[:nefc][ell] == mujoco.mjtConstraintState.mjCNSTRSTATE_QUADRATIC
    return np.flatnonzero(active)


#: everything mj_step reads from mjData besides the computed quantities
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION

#: Reference caches a controller keeps for reuse across resets (each holds one scratch MjData).
_CACHE_SLOTS = 4
GROUPS = ("major", "spine", "other", "coupled", "hand", "root_rot", "root_z", "root_xy")


class TrackingController(Controller):
    """Muscle-driven tracking of ``ctx.reference`` with a bounded root residual ("balance aid").

    Options (keyword arguments; defaults in ``DEFAULTS``):
      kp, kd              PD gains of the desired acceleration (1/s^2, 1/s) on the tracked joints
      root_kp, root_kd    gains on root orientation and height (None: kp, kd)
      root_xy_kp/kd       gains on the root's horizontal translation (default: velocity only; the
                          absolute position drifts and is not a tracking goal)
      weights             per-group tracking weights {major, spine, other, coupled, hand, root_rot,
                          root_z, root_xy}; any other key is a canonical or model joint name (its DoFs)
      wa                  activation regularisation weight (sum a^2)
      wa_weighting        "uniform" (default) or "volume": each muscle's a^2 weighted by its volume
                          F0 * L0 relative to the mean (large muscles cost more, as their heat does)
      wr                  balance-aid regularisation weight (sum (r_i / cap_i)^2)
      force_cap           balance-aid force cap per world axis (N): one number, or three (x, y, z)
      moment_cap          balance-aid moment cap per world axis (N m): one number, or three
      aid                 "on" (default) or "off": no external wrench (caps 0; non-zero caps refused)
      control_every       solve the QP every k physics steps, holding the target activations and the
                          aid in between (the excitation is recomputed each step to keep a*)
      qp_iterations       iteration cap of the QP solver
      qp                  "active_set" (default: what the validations passed with; stops at the cap,
                          sometimes short of the optimum) or "dual" (exact every plan; qp.py)
      ref_dt              reference cache grid (s)
      foot_depth          refit the reference height so the lower foot sits this deep (m), or None
      init_activation     at reset, set the muscles' activations to a static plan (no start transient)
      set_initial_pose    at reset, put the human on the reference pose at t0 (with velocities)
      blas_threads        BLAS threads used inside the controller (None: leave as is)
      fp_sag_v, fp_sag_d  foot placement: swing-hip flexion offset per m/s of COM velocity error and
                          per m of COM-over-stance-foot error (rad per m/s, rad per m)
      fp_lat_v, fp_lat_d  the same on hip adduction, lateral direction
      fp_h0, fp_h1        swing gating: offsets ramp in as the reference foot rises from h0 to h0+h1 (m)
      fp_max              offset cap (rad)
      fp_relative         velocity error relative to the stance foot instead of absolute
    """
    role = "human"
    name = "tracking"

    def __init__(self, **options):
        unknown = set(options) - set(DEFAULTS)
        if unknown:
            raise CodesignError(f"tracking: unknown option(s) {', '.join(sorted(unknown))} "
                                f"(known: {', '.join(sorted(DEFAULTS))})")
        opts = {**DEFAULTS, **options}
        if opts["aid"] not in ("on", "off"):
            raise CodesignError(f"tracking: aid must be 'on' or 'off', got {opts['aid']!r}")
        if opts["aid"] == "off":
            for k in ("force_cap", "moment_cap"):
                if k in options and np.any(np.asarray(options[k], float) != 0):
                    raise CodesignError(f"tracking: aid='off' takes no {k} (got {options[k]!r}): the aid-free "
                                        "controller applies no external wrench")
            opts["force_cap"] = opts["moment_cap"] = 0.0
        if opts["wa_weighting"] not in ("uniform", "volume"):
            raise CodesignError(f"tracking: wa_weighting must be 'uniform' or 'volume', got {opts['wa_weighting']!r}")
        if opts["qp"] not in ("active_set", "dual"):
            raise CodesignError(f"tracking: qp must be 'active_set' or 'dual', got {opts['qp']!r}")
        opts["weights"] = {**DEFAULTS["weights"], **(options.get("weights") or {})}
        self.options = opts
        self._aid = np.zeros(6)
        self._extras: dict[str, np.ndarray] = {}
        self.timing = {"plan": 0.0, "calls": 0, "plans": 0, "qp_iters": 0, "staged_predictions": 0}
        self._caches: dict[tuple, ReferenceCache] = {}    # see _reference_cache

    # ------------------------------------------------------------------ setup
    def reset(self, ctx: SimContext, data, t0: float) -> None:
        o = self.options
        m = ctx.model
        self.ctx, self.m = ctx, m
        self.dt = float(m.opt.timestep)
        self.hum_act = np.asarray(ctx.human_actuators, int)
        self.actadr = m.actuator_actadr[self.hum_act]
        if np.any(self.actadr < 0):
            raise ValueError("tracking: every human actuator needs an activation state (muscles)")
        dyn = m.actuator_dynprm[self.hum_act]
        self.tau_a, self.tau_d = dyn[:, 0], dyn[:, 1]
        self.hdofs = np.asarray(ctx.human_dofs, int)
        root = m.joint(ctx.human.root_joint)
        self.root_qa, self.root_da = int(root.qposadr[0]), int(root.dofadr[0])
        self.root_body = int(m.jnt_bodyid[root.id])
        self.root_dofs = np.arange(self.root_da, self.root_da + 6)

        # human qpos entries and how to differentiate them
        joints = np.unique(m.dof_jntid[self.hdofs])
        qidx, qdof, quats = [], [], []
        for j in joints:
            qa, da, typ = m.jnt_qposadr[j], m.jnt_dofadr[j], m.jnt_type[j]
            if typ == mujoco.mjtJoint.mjJNT_FREE:
                qidx += list(range(qa, qa + 7))
                qdof += [da, da + 1, da + 2, -1, -1, -1, -1]
                quats.append((qa + 3, da + 3))
            elif typ == mujoco.mjtJoint.mjJNT_BALL:
                qidx += list(range(qa, qa + 4))
                qdof += [-1] * 4
                quats.append((qa, da))
            else:
                qidx.append(qa)
                qdof.append(da)
        order = np.argsort(qidx)
        self.qidx = np.asarray(qidx)[order]
        qdof = np.asarray(qdof)[order]
        pos = {q: i for i, q in enumerate(self.qidx)}
        quats = [(pos[qa], da) for qa, da in quats]   # positions within the qidx vector

        # per-DoF weights and gains
        w, kp, kd = self._dof_weights(ctx)
        self.track = np.flatnonzero(w > 0)
        self._eye_T = np.ascontiguousarray(np.eye(m.nv)[:, self.track])
        self.sqrt_w = np.sqrt(w[self.track])
        self.kp, self.kd = kp, kd
        self.major_dofs = self._major_dofs(ctx)

        n_a = len(self.hum_act)
        caps = np.r_[_caps(o["force_cap"], "force_cap"), _caps(o["moment_cap"], "moment_cap")]
        self.caps = caps
        # a zero cap pins that aid component at 0 (the QP fixes degenerate intervals); its weight is moot
        self.reg = np.r_[float(o["wa"]) * self._activation_weights(m),
                         np.where(caps > 0, float(o["wr"]) / np.maximum(caps, 1e-9) ** 2, 1.0)]
        self.u_lo = np.r_[np.zeros(n_a), -caps]
        self.u_hi = np.r_[np.ones(n_a), caps]

        self.pred = mujoco.MjData(m)
        self._pred_staged = False       # pred's position/velocity stages are those of its qpos/qvel
        self._euler = (m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
                       and not m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_FWDINV)
        self._state = np.zeros(mujoco.mj_stateSize(m, _STATE))
        self.Mfull = np.zeros((m.nv, m.nv))
        self.Rfull = np.zeros((m.nu, m.nv))
        # the QP's input matrix B = [R' diag(g), S'], reused: only the muscle columns and the root's
        # moment block change per plan (the rest is fixed: zeros and the world-force identity block)
        self._B = np.zeros((m.nv, n_a + 6))
        self._B[self.root_da:self.root_da + 3, n_a:n_a + 3] = np.eye(3)
        ha = self.hum_act
        contiguous = ha.size and np.array_equal(ha, np.arange(ha[0], ha[0] + ha.size))
        self._act_rows = slice(int(ha[0]), int(ha[0]) + ha.size) if contiguous else ha   # a view, not a copy
        # muscles that cross no tracked DoF (finger intrinsics when the hand is untracked) stay out of
        # the QP: their target is the fastest decay, so they relax
        mujoco.mj_forward(m, data)
        mujoco.mju_sparse2dense(self.Rfull, data.actuator_moment, data.moment_rownnz, data.moment_rowadr,
                                data.moment_colind)
        self.idle = np.abs(self.Rfull[self.hum_act][:, self.track]).max(axis=1, initial=0.0) < 1e-9
        self._ref = self._reference_cache(ctx, t0, qdof, quats)
        self._qref_full = np.zeros(m.nq)
        self._err = np.zeros(m.nv)
        self._heading = np.array([1.0, 0.0])
        self._setup_foot_placement(ctx)

        if o["set_initial_pose"]:
            ctx.human.set_pose(m, data, self._ref._pose(t0))
            dz = getattr(self._ref, "height_shift", 0.0)
            if dz:   # start on the refitted height; free device modules move with the human
                data.qpos[self.root_qa + 2] += dz
                for j in np.unique(m.dof_jntid[np.asarray(ctx.device_dofs, int)]):
                    if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                        data.qpos[m.jnt_qposadr[j] + 2] += dz
        mujoco.mj_forward(m, data)
        self._step = 0
        self._warm = None
        self._r_pending = np.zeros(6)
        self._u = np.r_[data.act[self.actadr], np.zeros(6)]
        self._aid = np.zeros(6)
        self._extras = {"qp_iterations": np.array(0), "qp_converged": np.array(True)}
        if o["init_activation"]:
            with self._threads():
                mujoco.mj_copyData(self.pred, m, data)
                u = self._plan(self.pred, t0, data.act[self.actadr], np.zeros(n_a), np.where(self.idle, 0.0, 1.0),
                               forward=True)
                self._pred_staged = True
            data.act[self.actadr] = u[:n_a]
            self._u = u
            self._r_pending = u[n_a:].copy()
        self._a_target = self._u[:n_a].copy()

    def _reference_cache(self, ctx, t0, qdof, quats) -> "ReferenceCache":
        """The reference cache for (ctx, reference, t0), reused across resets: an optimizer resets the
        controller for every design on the same model, reference and start, and the cache's set_pose
        grid (~0.3 s per gait cycle of myofullbody) is the same each time.  The cache holds the objects
        its key names, so no id can be recycled while it lives; the last ``_CACHE_SLOTS`` are kept."""
        o = self.options
        key = (id(ctx), id(ctx.model), id(ctx.reference), float(t0), float(o["ref_dt"]), o["foot_depth"],
               self.qidx.tobytes())
        caches = self._caches
        hit = caches.pop(key, None)
        if hit is None:
            hit = ReferenceCache(ctx, t0, float(o["ref_dt"]), self.qidx, qdof, quats, o["foot_depth"])
        caches[key] = hit                                   # most recent last
        while len(caches) > _CACHE_SLOTS:
            caches.pop(next(iter(caches)))
        return hit

    def _threads(self):
        n = self.options["blas_threads"]
        if _POOL is None or n is None:
            import contextlib
            return contextlib.nullcontext()
        return _POOL.limit(limits=int(n), user_api="blas")

    def _dof_weights(self, ctx):
        """Tracking weight, kp and kd of every DoF (zeros outside the human)."""
        o, m = self.options, ctx.model
        W = o["weights"]
        nv = m.nv
        w, kp, kd = np.zeros(nv), np.full(nv, float(o["kp"])), np.full(nv, float(o["kd"]))
        w[self.hdofs] = W["other"]
        w[self._coupled_dofs(ctx)] = W["coupled"]
        w[self._hand_dofs(ctx)] = W["hand"]
        major = self._major_dofs(ctx)
        w[major] = W["major"]
        w[self._spine_dofs(ctx)] = W["spine"]
        r = self.root_da
        w[r:r + 2], w[r + 2], w[r + 3:r + 6] = W["root_xy"], W["root_z"], W["root_rot"]
        if o["root_kp"] is not None:
            kp[r + 2:r + 6] = float(o["root_kp"])
        if o["root_kd"] is not None:
            kd[r + 2:r + 6] = float(o["root_kd"])
        kp[r:r + 2], kd[r:r + 2] = float(o["root_xy_kp"]), float(o["root_xy_kd"])
        names = {**{k: m.joint(v).name for k, v in ctx.human_joints.items()}}
        for key, val in W.items():
            if key in GROUPS:
                continue
            jname = names.get(key, key)
            try:
                j = m.joint(jname)
            except KeyError:
                raise CodesignError(f"tracking: weights key {key!r} is neither a group ({', '.join(GROUPS)}) "
                                    f"nor a joint") from None
            nd = {0: 6, 1: 3}.get(int(m.jnt_type[j.id]), 1)
            w[j.dofadr[0]:j.dofadr[0] + nd] = float(val)
        return w, kp, kd

    @staticmethod
    def _coupled_dofs(ctx):
        """DoFs of joints driven by an active joint-equality polynomial (knee translations, patella,
        spine segments, shoulder girdle): their motion follows the independent joint, so tracking
        them would only duplicate (and, the equalities being soft, fight) the independent one."""
        m = ctx.model
        out = [m.jnt_dofadr[m.eq_obj1id[e]] for e in range(m.neq)
               if m.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT and m.eq_active0[e]]
        return np.intersect1d(np.asarray(out, int), np.asarray(ctx.human_dofs, int))

    @staticmethod
    def _hand_dofs(ctx):
        """DoFs distal to the wrist (fingers and thumb): bodies below the body of the canonical
        ``wrist_flexion_*`` joint.  Untracked by default: 40 DoFs of a 416-muscle body that walking
        does not need, and with them the muscles that only cross them leave the QP."""
        m = ctx.model
        out = []
        for side in "rl":
            j = ctx.human_joints.get(f"wrist_flexion_{side}")
            if j is None:
                continue
            wb = m.jnt_bodyid[j]
            below = subtree_bodies(m, wb) - {wb}
            out += [v for v in range(m.nv) if m.dof_bodyid[v] in below]
        return np.intersect1d(np.asarray(out, int), np.asarray(ctx.human_dofs, int))

    @staticmethod
    def _spine_dofs(ctx):
        m = ctx.model
        return np.array(sorted(m.jnt_dofadr[j] for c, j in ctx.human_joints.items() if c.startswith("lumbar_")), int)

    def _major_dofs(self, ctx):
        m = ctx.model
        return np.array(sorted(m.jnt_dofadr[ctx.human_joints[c]] for c in MAJOR_JOINTS
                               if c in ctx.human_joints), int)

    # ------------------------------------------------------------------ control
    def _activation_weights(self, m) -> np.ndarray:
        """Per-muscle factor of ``wa`` (``wa_weighting``)."""
        if self.options["wa_weighting"] == "uniform":
            return np.ones(len(self.hum_act))
        from codesign.api import muscle_fibres   # F0 and L0 as the energy model reads them
        mass = muscle_fibres(m, self.hum_act)["mass"]       # proportional to F0 L0
        return mass / mass.mean()

    def __call__(self, ctx: SimContext, data, t: float) -> None:
        tic = time.perf_counter()
        n_a = len(self.hum_act)
        # 1. the aid planned (last time) for this step, applied through qfrc_applied on the root
        self._apply_aid(data, self._r_pending)
        if self._step % int(self.options["control_every"]) == 0:
            act = data.act[self.actadr]
            lo, hi = self._reachable(act)
            hi = np.where(self.idle, lo, hi)
            with self._threads():
                self._predict(data)              # s(t + dt); ctrl cannot change it (actearly = 0)
                u = self._plan(self.pred, t + self.dt, act, lo, hi, forward=True)
                self._pred_staged = True
            self._u = u
            self._a_target = u[:n_a].copy()
            self._r_pending = u[n_a:].copy()
            self.timing["plans"] += 1
        # 2. excitation that lands the activation on the target next step
        data.ctrl[self.hum_act] = self._excitation(data.act[self.actadr], self._a_target)
        self._step += 1
        self.timing["calls"] += 1
        self.timing["plan"] += time.perf_counter() - tic

    def _predict(self, data) -> None:
        """``self.pred`` <- ``data`` advanced one step (what ``mj_copyData`` + ``mj_step`` give).

        The last plan ran ``mj_forward`` on pred at the state the physics has reached since (same
        qpos, qvel and time, bit for bit, whenever nothing but the human's excitation changed in
        between), so its position and velocity stages (kinematics, collisions, constraint rows, mass
        matrix: half of a step) are already those of ``data``: copy the integration state (ctrl,
        act, applied forces, warm start, ...) and run only the acceleration stage and the Euler
        update, as ``mj_step`` would.  Anything else (a device torque that changed, a reset, another
        integrator) takes the full copy and step; the results are identical either way."""
        m, p = self.m, self.pred
        if (self._euler and self._pred_staged and p.time == data.time
                and np.array_equal(p.qpos, data.qpos) and np.array_equal(p.qvel, data.qvel)):
            mujoco.mj_getState(m, data, self._state, _STATE)
            mujoco.mj_setState(m, p, self._state, _STATE)
            mujoco.mj_checkPos(m, p)
            mujoco.mj_checkVel(m, p)
            mujoco.mj_forwardSkip(m, p, mujoco.mjtStage.mjSTAGE_VEL, 0)
            mujoco.mj_checkAcc(m, p)
            mujoco.mj_Euler(m, p)
            self.timing["staged_predictions"] += 1
        else:
            mujoco.mj_copyData(p, m, data)
            mujoco.mj_step(m, p)
        self._pred_staged = False

    def _apply_aid(self, data, r):
        """Apply world wrench r = [f, m] at the root body origin via the root's 6 DoFs."""
        R = data.xmat[self.root_body].reshape(3, 3)
        da = self.root_da
        data.qfrc_applied[da:da + 3] = r[:3]
        data.qfrc_applied[da + 3:da + 6] = R.T @ r[3:]
        self._aid = np.asarray(r, float).copy()

    def _reachable(self, act):
        """Activation interval reachable in one step from ``act`` (MuJoCo muscle dynamics, Euler)."""
        act = clip(act, 0.0, 1.0)
        dt = self.dt
        lo = act - dt * act * (0.5 + 1.5 * act) / self.tau_d
        hi = act + dt * (1.0 - act) / (self.tau_a * (0.5 + 1.5 * act))
        return clip(lo, 0.0, 1.0), clip(hi, 0.0, 1.0)

    def _excitation(self, act, target):
        act = clip(act, 0.0, 1.0)
        tau = np.where(target > act, self.tau_a * (0.5 + 1.5 * act), self.tau_d / (0.5 + 1.5 * act))
        return clip(act + (target - act) * tau / self.dt, 0.0, 1.0)

    def _plan(self, p, t, a0, a_lo, a_hi, forward: bool):
        """Solve the QP at the state held in MjData ``p`` for time ``t``; returns u = [a, r]."""
        m = self.m
        n_a = len(self.hum_act)
        p.act[self.actadr] = a0
        p.qfrc_applied[self.root_dofs] = 0.0
        if forward:
            mujoco.mj_forward(m, p)
        qacc0 = p.qacc.copy()
        # K = M + J' D J over the quadratic (active, soft) constraint rows
        mujoco.mj_fullM(m, p, self.Mfull)
        K = self.Mfull.copy()
        nefc = p.nefc
        if nefc:
            if mujoco.mj_isSparse(m):
                J = np.zeros((nefc, m.nv))
                mujoco.mju_sparse2dense(J, p.efc_J, p.efc_J_rownnz[:nefc], p.efc_J_rowadr[:nefc],
                                        p.efc_J_colind)
            else:
                J = p.efc_J[:nefc * m.nv].reshape(nefc, m.nv)
            quad = _quadratic_rows(p, J, qacc0)
            if quad.size:
                Jq = J[quad]
                K += Jq.T @ (p.efc_D[quad, None] * Jq)
        # force per unit activation
        p.act[self.actadr] = 1.0
        mujoco.mj_fwdActuation(m, p)
        f1 = p.actuator_force[self.hum_act].copy()
        p.act[self.actadr] = 0.0
        mujoco.mj_fwdActuation(m, p)
        g = f1 - p.actuator_force[self.hum_act]
        p.act[self.actadr] = a0
        mujoco.mju_sparse2dense(self.Rfull, p.actuator_moment, p.moment_rownnz, p.moment_rowadr,
                                p.moment_colind)
        B = self._B
        np.multiply(self.Rfull[self._act_rows].T, g, out=B[:, :n_a])
        Rroot = p.xmat[self.root_body].reshape(3, 3)
        da = self.root_da
        B[da + 3:da + 6, n_a + 3:] = Rroot.T      # world moment -> body-frame generalized force
        Kc, info = dpotrf(K, lower=1, clean=0)
        if info != 0:
            raise np.linalg.LinAlgError(f"tracking: K = M + J'DJ is not positive definite (dpotrf info {info})")
        T = self.track
        # only the tracked rows of K^-1 B are needed: (K^-1)[T] = solve(K, I[:, T])' (K symmetric)
        A_T = dpotrs(Kc, self._eye_T, lower=1)[0].T @ B
        # desired acceleration
        qr, vr, ar, xr = self._ref.at(t)
        qfull = self._qref_full
        qfull[:] = p.qpos
        qfull[self.qidx] = qr
        if self._fp_joints:
            self._foot_placement(p, qfull, xr)
        err = self._err
        mujoco.mj_differentiatePos(m, err, 1.0, p.qpos, qfull)
        vfull = p.qvel.copy()
        vfull[self.hdofs] = vr
        afull = np.zeros(m.nv)
        afull[self.hdofs] = ar
        qdes = afull + self.kp * err + self.kd * (vfull - p.qvel)
        u0 = np.concatenate((a0, np.zeros(6)))          # per plan: concatenate, not the 4x slower np.r_
        c_T = qacc0[T] - A_T @ u0
        At = A_T * self.sqrt_w[:, None]
        bt = (qdes[T] - c_T) * self.sqrt_w
        lo = np.concatenate((a_lo, self.u_lo[n_a:]))
        hi = np.concatenate((a_hi, self.u_hi[n_a:]))
        solve = solve_box_lsq_dual if self.options["qp"] == "dual" else solve_box_lsq
        res = solve(At, bt, self.reg, lo, hi, x0=clip(self._u, lo, hi), warm=self._warm,
                    max_iter=int(self.options["qp_iterations"]))
        self.timing["qp_iters"] += res.iterations
        self._warm = res.warm
        if getattr(self, "_keep_debug", False):   # development: the full affine model
            A = dpotrs(Kc, B, lower=1)[0]
            self._debug = (qacc0 - A @ u0, A, res.x, qdes)
        md = self.major_dofs
        self._extras = {"qp_iterations": np.array(res.iterations),
                        "qp_converged": np.array(res.converged),
                        "major_error": np.array(float(np.sqrt(np.mean(err[md] ** 2))) if md.size else 0.0)}
        return res.x

    def _setup_foot_placement(self, ctx):
        """Hip joints the foot-placement feedback moves: {side: (flexion qpos, sign, adduction qpos, sign)}."""
        m = ctx.model
        self._fp_joints = {}
        gains = [self.options[k] for k in ("fp_sag_v", "fp_sag_d", "fp_lat_v", "fp_lat_d")]
        if not any(gains) or not self._ref.feet or self._ref.static:
            return
        for side in "rl":
            names = (f"hip_flexion_{side}", f"hip_adduction_{side}")
            if all(n in ctx.human_joints for n in names):
                self._fp_joints[side] = tuple(
                    v for n in names for v in (m.jnt_qposadr[ctx.human_joints[n]], ctx.human.joint_sign(n),
                                               m.jnt_range[ctx.human_joints[n]] if m.jnt_limited[ctx.human_joints[n]]
                                               else np.array([-np.inf, np.inf])))
        self._fp_offsets = np.zeros(4)

    def _foot_placement(self, p, qref, xr):
        """SIMBICON-style balance feedback on the reference: the swing hip's flexion and adduction targets
        move with the deviation of the COM velocity (and of the COM-to-stance-foot offset) from the
        reference's, so a body that runs ahead or drifts sideways steps to catch itself.  The swing
        weight of a foot ramps from 0 to 1 as its reference height goes from ``fp_h0`` to ``fp_h0 + fp_h1``."""
        o, m = self.options, self.m
        mujoco.mj_subtreeVel(m, p)
        rb = self.root_body
        com, comv = p.subtree_com[rb], p.subtree_linvel[rb]
        vref = xr[_XCOMV:_XCOMV + 3]
        f = vref[:2].copy()
        speed = float(np.hypot(*f))
        if speed > 0.1:
            self._heading = f / speed
        f = self._heading
        r = np.array([f[1], -f[0]])                       # heading x up: the walker's right
        lows = xr[_XLOW:_XLOW + 2]
        k = int(np.argmin(lows))                          # stance foot in the reference
        bid = self._ref.feet[k][0]
        foot_ref = xr[_XFOOT + 3 * k:_XFOOT + 3 * k + 3]
        foot_vref = xr[_XLEN + 3 * k:_XLEN + 3 * k + 3]
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, p, mujoco.mjtObj.mjOBJ_BODY, bid, vel, 0)
        # relative to the stance foot: a reference whose stance foot slides (legs shorter than the
        # subject's) then asks for the speed the legs actually produce, not the reference's
        dd = (com - p.xpos[bid])[:2] - (xr[_XCOM:_XCOM + 3] - foot_ref)[:2]
        if o["fp_relative"]:
            dv = (comv - vel[3:])[:2] - (vref - foot_vref)[:2]
        else:
            dv = (comv - vref)[:2]
        sag = float(o["fp_sag_v"]) * (dv @ f) + float(o["fp_sag_d"]) * (dd @ f)
        lat = float(o["fp_lat_v"]) * (dv @ r) + float(o["fp_lat_d"]) * (dd @ r)
        cap = float(o["fp_max"])
        offsets = np.zeros(4)
        for i, side in enumerate("rl"):
            if side not in self._fp_joints:
                continue
            w = _clamp(float((lows[i] - o["fp_h0"]) / o["fp_h1"]), 0.0, 1.0)
            if w <= 0.0:
                continue
            qf, sf, rf, qa, sa, ra = self._fp_joints[side]
            dflex = _clamp(w * sag, -cap, cap)
            # COM drifting to the walker's right: the right swing leg abducts, the left one adducts
            dadd = _clamp(w * lat * (-1.0 if side == "r" else 1.0), -cap, cap)
            qref[qf] = _clamp(float(qref[qf] + sf * dflex), float(rf[0]), float(rf[1]))
            qref[qa] = _clamp(float(qref[qa] + sa * dadd), float(ra[0]), float(ra[1]))
            offsets[2 * i:2 * i + 2] = dflex, dadd
        self._fp_offsets = offsets

    # ------------------------------------------------------------------ reports
    def aid(self) -> np.ndarray:
        return self._aid.copy()

    def extras(self) -> dict[str, np.ndarray]:
        return dict(self._extras)
