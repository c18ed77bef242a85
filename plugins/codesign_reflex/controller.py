"""Human controller ``reflex``: a muscle-reflex walker after Song & Geyer (2015), written for MuJoCo.

Nothing but muscles act: the controller only writes the excitations of the human's muscles (every
leg muscle through its functional group, ``groups.py``) and applies no aid (``aid()`` is zero and
``qfrc_applied`` / ``xfrc_applied`` are never touched).

Layers, evaluated every ``period_ms`` (4 ms by default; physics keeps its own step):

* sensors: per leg the foot load (normal contact force / body weight), the leg angle ``alpha``
  (hip->ankle line from the vertical, sagittal, foot ahead > 0) and ``alpha_f`` (frontal, foot
  outward > 0), hip/knee/ankle angles, group forces (force / summed peak isometric force); the
  trunk's pitch and roll; the pelvis velocity.  Each signal is read through a sensory delay: hip
  and trunk ``delays_ms[0]``, knee ``delays_ms[1]``, ankle and the supraspinal layer
  ``delays_ms[2]`` (Song & Geyer: 5 / 10 / 20 ms), rates by a two-tick difference of delayed
  samples.
* supraspinal: the swing leg's placement targets (sagittal from a target speed, frontal from the
  sideways pelvis speed and offset over the stance foot) and which leg starts its swing in double
  support (the trailing one).
* spinal, per leg: stance (switched on by foot load) with positive force feedback of the
  extensors, knee-extension protection, tibialis length feedback and a load-scaled hip PD on the
  trunk; swing (switched on by foot unloading) with knee flexion, hip PD towards the placement
  angle, hamstring braking and the leg held for landing.

Parameters: ``params.py`` (names, bounds, conventions).  Options: ``speed`` (target m/s),
``params`` (a parameter file; default the fitted file shipped with the plugin, else the starting
values; "start" for the starting values), ``start_at_speed`` (start with the pelvis at ``speed``;
default off), ``free`` (the parameters a fit searches, the others kept
at their values; default all), ``period_ms``, ``delays_ms``, ``posture`` (the gains of
the stretch reflexes that hold a full body's trunk and arms: ``POSTURE``), and ``fit_aid_nm``
(default 0): a capped upright moment on the trunk for the first stages of a fit only
(docs/reflex-human.md); at 0 nothing but muscles act.
"""
from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from codesign.errors import CodesignError
from codesign.humankit import subtree_bodies
from codesign.api import muscle_fibres
from codesign.interfaces import Controller, Pose

from . import params as P
from .groups import GROUPS, assign

#: the fitted parameters shipped with the plugin (``codesign fit-human`` writes such files)
SHIPPED = Path(__file__).with_name("data") / "myolegs_walk.json"
#: foot load (body weights) above which a foot counts as loaded (stance), below which as unloaded
LOAD_ON, LOAD_OFF = 0.05, 0.02
PRE_STIM = 0.01
#: the posture reflex of the muscles outside the legs (a full body's trunk and arms): a stretch
#: reflex on each muscle's length and lengthening speed, both in optimal fibre lengths (L0, L0/s),
#: from its length in the standing pose, on a tonic stimulation
POSTURE = {"tone": 0.02, "k_length": 4.0, "k_velocity": 0.3}
G = {g: i for i, g in enumerate(GROUPS)}
NG = len(GROUPS)
_EDGES4 = np.arange(4)[None, :]


def _stim(x: float) -> float:
    return PRE_STIM if x < PRE_STIM else (1.0 if x > 1.0 else x)


class ReflexController(Controller):
    role = "human"
    name = "reflex"

    def __init__(self, params=None, speed: float = 1.25, period_ms: float = 4.0,
                 delays_ms=(5.0, 10.0, 20.0), fit_aid_nm: float = 0.0, posture=None, free=None,
                 start_at_speed: bool = False, **unknown):
        if unknown:
            raise CodesignError(f"reflex controller: unknown option(s) {', '.join(sorted(unknown))} "
                                "(known: params, speed, period_ms, delays_ms, fit_aid_nm, posture, free, "
                                "start_at_speed)")
        if not isinstance(start_at_speed, bool):
            raise CodesignError("reflex controller: start_at_speed must be true or false")
        #: start every episode with the pelvis moving at ``speed`` (the reference's own speed
        #: varies over its cycle, 0.52-1.42 m/s for the built-in gait): trials then differ in phase
        #: and posture, not in how fast they start
        self.start_at_speed = start_at_speed
        if free is not None:
            if not isinstance(free, (list, tuple)) or not free or not all(isinstance(n, str) for n in free):
                raise CodesignError("reflex controller: free must be a non-empty list of parameter names")
            bad = sorted(set(free) - set(P.NAMES))
            if bad:
                raise CodesignError(f"reflex controller: free names unknown parameter(s) {', '.join(bad[:5])}")
        #: the parameters a fit searches (``parameter_space``); None: all
        self.free = list(free) if free is not None else None
        self.posture = dict(POSTURE)
        if posture is not None:
            if not isinstance(posture, dict) or set(posture) - set(POSTURE):
                raise CodesignError(f"reflex controller: posture must map {', '.join(POSTURE)} to numbers")
            try:
                self.posture.update({k: float(v) for k, v in posture.items()})
            except (TypeError, ValueError):
                raise CodesignError("reflex controller: posture values must be numbers") from None
            if min(self.posture.values()) < 0:
                raise CodesignError("reflex controller: posture values must be >= 0")
        try:
            self.fit_aid_nm = float(fit_aid_nm)
        except (TypeError, ValueError):
            raise CodesignError("reflex controller: fit_aid_nm must be a number") from None
        if not (0.0 <= self.fit_aid_nm <= 100.0):
            raise CodesignError(f"reflex controller: fit_aid_nm must be within 0-100 N m, got {self.fit_aid_nm:g}")
        self._aid = np.zeros(6)
        try:
            self.speed = float(speed)
            self.period_ms = float(period_ms)
            self.delays_ms = tuple(float(d) for d in delays_ms)
        except (TypeError, ValueError):
            raise CodesignError("reflex controller: speed, period_ms and delays_ms must be numbers") from None
        if not (0.2 <= self.speed <= 2.5):
            raise CodesignError(f"reflex controller: speed must be within 0.2-2.5 m/s, got {self.speed:g}")
        if not (0.5 <= self.period_ms <= 20.0) or len(self.delays_ms) != 3 or min(self.delays_ms) < 0:
            raise CodesignError("reflex controller: period_ms in 0.5-20 and three delays_ms >= 0 needed")
        if params is None and SHIPPED.exists():
            params = SHIPPED
        if params is None or params == "start":
            self.p, self.provenance = dict(P.START), {"source": "starting values (unfitted)"}
        elif isinstance(params, dict):
            self.p, self.provenance = P.check(params), {"source": "given values"}
        else:
            self.p, self.provenance = P.load(params)
            self.provenance = {"file": str(params), **self.provenance}
        self._extras: dict[str, float] = {}

    # -- the Controller contract --------------------------------------------------------------
    def parameter_space(self):
        dims = P.dimensions(self.p)
        return dims if self.free is None else [d for d in dims if d.name in self.free]

    def set_parameters(self, values):
        # only the given ones change (a fit over some parameters keeps the others)
        self.p.update(P.check({k: v for k, v in values.items() if k in P.NAMES}, fill=False))

    def aid(self) -> np.ndarray:
        return self._aid.copy()

    def extras(self) -> dict[str, float]:
        return dict(self._extras)

    def reset(self, ctx, data, t0: float) -> None:
        m, h = ctx.model, ctx.human
        muscles = np.asarray(ctx.human_actuators, int)
        self._muscles = muscles
        idx, _left_out = assign([m.actuator(a).name for a in muscles])
        if (idx >= 0).sum() == 0:
            raise CodesignError(f"reflex controller: human '{h.name}' has no leg muscle it can group")
        self._grouped = np.flatnonzero(idx >= 0)
        self._group_idx = idx[self._grouped]
        self._others = np.flatnonzero(idx < 0)     # e.g. a full body's trunk and arms: see posture
        self._ctrl_grouped = muscles[self._grouped]
        # F0 and L0 as the energy model reads them (one formula for the project)
        fibre = muscle_fibres(m, muscles)
        f0 = fibre["F0"]
        # normalized group force: summed muscle force over the group's summed peak isometric force
        W = np.zeros((2 * NG, muscles.size))
        for k, gi in zip(self._grouped, self._group_idx):
            W[gi, k] = 1.0
        fsum = W @ f0
        self._W = W / np.where(fsum > 0, fsum, 1.0)[:, None]
        # normalized group fibre length: the F0-weighted mean of (length - tendon) / L0
        self._Wl = (W * f0[None, :]) / np.where(fsum > 0, fsum, 1.0)[:, None]
        self._LT, self._L0 = fibre["LT"], fibre["L0"]
        jmap = ctx.human_joints

        def jid(name):
            if name not in jmap:
                raise CodesignError(f"reflex controller: human '{h.name}' has no joint '{name}'")
            return jmap[name]
        self._hip_j = np.array([jid(f"hip_flexion_{s}") for s in "rl"])
        self._ank_j = np.array([jid(f"ankle_angle_{s}") for s in "rl"])
        knee_j = [jid(f"knee_angle_{s}") for s in "rl"]
        self._qadr = np.array([m.jnt_qposadr[j] for j in
                               (*self._hip_j, *knee_j, *self._ank_j)], int)
        self._qsign = np.array([h.joint_sign(f"{n}_{s}") for n in ("hip_flexion", "knee_angle", "ankle_angle")
                                for s in "rl"], float)
        seg = h.segment_map
        self._trunk = m.body(seg.get("torso", seg["pelvis"])).id
        self._pelvis = m.body(seg["pelvis"]).id
        scratch = mujoco.MjData(m)
        h.set_pose(m, scratch, h.default_pose())
        mujoco.mj_kinematics(m, scratch)
        self._trunk_up = scratch.xmat[self._trunk].reshape(3, 3).T @ np.array([0.0, 0.0, 1.0])
        # the posture reflex's reference: each non-leg muscle's length standing
        self._others_act = muscles[self._others]
        mujoco.mj_forward(m, scratch)
        self._others_len0 = scratch.actuator_length[self._others_act].copy()
        self._others_L0 = fibre["L0"][self._others]
        hips = scratch.xanchor[self._hip_j]
        self._half_width = 0.5 * float(np.linalg.norm((hips[0] - hips[1])[:2]))
        root = m.joint(h.root_joint)
        self._root_dof = int(root.dofadr[0])
        self._root_body = int(root.bodyid[0])
        self._aid = np.zeros(6)
        # foot side of every geom (-1: not a foot): the contact sensor
        side = np.full(m.ngeom, -1, int)
        for k, s in enumerate("rl"):
            bodies = list(subtree_bodies(m, m.body(seg[f"calcn_{s}"]).id))
            side[np.isin(m.geom_bodyid, bodies)] = k
        self._geom_side = side
        self._elliptic = int(m.opt.cone) == int(mujoco.mjtCone.mjCONE_ELLIPTIC)
        self._bw = float(ctx.body_weight)
        dt = float(m.opt.timestep)
        self._every = max(1, int(round(self.period_ms * 1e-3 / dt)))
        self._tick_dt = self._every * dt
        self._lag = [int(round(d * 1e-3 / self._tick_dt)) for d in self.delays_ms]
        self._nbuf = max(self._lag) + 3
        self._buf = np.zeros((self._nbuf, 20 + 4 * NG))
        self._n = 0          # ticks so far
        self._k = 0          # physics steps so far
        self._phase = None   # set at the first tick from the state itself
        self._stim = np.full(2 * NG, PRE_STIM)
        self._extras = {"stance_r": float("nan"), "stance_l": float("nan"),
                        "load_r": float("nan"), "load_l": float("nan")}
        if self.start_at_speed:
            v = data.qvel[self._root_dof:self._root_dof + 2]
            n = float(np.hypot(v[0], v[1]))
            if n > 1e-6:
                v *= self.speed / n             # the heading kept, the speed set (a view: in place)
            mujoco.mj_forward(m, data)
        # the initial state's muscle activations: what the reflexes ask for in it (an episode that
        # starts mid-stride with every activation at zero drops the stance leg for ~40 ms)
        self(ctx, data, t0)
        self._k = 0
        adr = m.actuator_actadr[muscles]
        ok = adr >= 0
        data.act[adr[ok]] = data.ctrl[muscles[ok]]
        mujoco.mj_forward(m, data)

    # -- sensors --------------------------------------------------------------------------------
    def _loads(self, data) -> np.ndarray:
        if data.ncon == 0:
            return np.zeros(2)
        con = data.contact
        g = con.geom
        side = np.maximum(self._geom_side[g[:, 0]], self._geom_side[g[:, 1]])
        adr = con.efc_address
        ok = (side >= 0) & (adr >= 0)
        if not ok.any():
            return np.zeros(2)
        side, adr, dim = side[ok], adr[ok], con.dim[ok]
        f = data.efc_force
        if self._elliptic:
            normal = f[adr]
        elif (dim == 3).all():      # pyramidal cone: the normal force is the sum of the 4 edge forces
            normal = f[adr[:, None] + _EDGES4].sum(axis=1)
        else:                       # any other contact dimension: 2 (dim - 1) edges
            rows = adr[:, None] + np.arange(6)[None, :]
            mask = np.arange(6)[None, :] < np.maximum(2 * (dim[:, None] - 1), 1)
            normal = (f[np.where(mask, rows, adr[:, None])] * mask).sum(axis=1)
        return np.bincount(side, normal, minlength=2) / self._bw

    def _sense(self, data) -> np.ndarray:
        row = self._buf[self._n % self._nbuf]
        hips = data.xanchor[self._hip_j]
        ank = data.xanchor[self._ank_j]
        right = hips[0] - hips[1]
        right[2] = 0.0
        right /= max(1e-9, math.hypot(right[0], right[1]))
        fwd = np.array([-right[1], right[0], 0.0])      # up x right
        leg = ank - hips
        down = -leg[:, 2]
        row[0:2] = self._loads(data)
        row[2:4] = np.arctan2(leg @ fwd, down)
        lat = leg @ right
        row[4] = math.atan2(lat[0], down[0])
        row[5] = math.atan2(-lat[1], down[1])
        row[6:12] = data.qpos[self._qadr] / self._qsign        # hip r l, knee r l, ankle r l
        u = data.xmat[self._trunk].reshape(3, 3) @ self._trunk_up
        row[12] = math.atan2(u @ fwd, u[2])
        row[13] = math.atan2(u @ right, u[2])
        v = data.qvel[self._root_dof:self._root_dof + 3]
        row[14] = v @ fwd
        row[15] = v @ right
        pel = data.xpos[self._pelvis]
        # pelvis offset towards each side over the other (stance) foot, minus half the hip width
        row[16] = (pel - ank[1]) @ right - self._half_width
        row[17] = (ank[0] - pel) @ right - self._half_width
        row[20:20 + 2 * NG] = self._W @ (-data.actuator_force[self._muscles])
        row[20 + 2 * NG:] = self._Wl @ ((data.actuator_length[self._muscles] - self._LT) / self._L0)
        return row

    def _delayed(self, lag: int) -> np.ndarray:
        return self._buf[max(self._n - lag, 0) % self._nbuf]

    def _rate(self, lag: int, sl) -> np.ndarray:
        i = self._n - lag
        if i < 2:
            return np.zeros(sl.stop - sl.start)
        a, b = self._buf[i % self._nbuf, sl], self._buf[(i - 2) % self._nbuf, sl]
        return (a - b) / (2 * self._tick_dt)

    # -- the control step -----------------------------------------------------------------------
    def _upright_aid(self, data) -> None:
        """The fitting curriculum's aid (``fit_aid_nm`` > 0 only): a moment on the trunk towards
        upright (pitch and roll; 300 N m/rad, 30 N m s/rad), capped at ``fit_aid_nm`` and reported by
        ``aid()``.  Early fit stages lean on it; the last stage, and every study, runs at 0."""
        u = data.xmat[self._trunk].reshape(3, 3) @ self._trunk_up
        err = np.cross(u, (0.0, 0.0, 1.0))                  # axis x sin(angle) towards upright
        w = data.xmat[self._root_body].reshape(3, 3) @ data.qvel[self._root_dof + 3:self._root_dof + 6]
        w[2] = 0.0                                           # heading is left free
        tau = 300.0 * err - 30.0 * w
        tau[2] = 0.0
        n = float(np.linalg.norm(tau))
        if n > self.fit_aid_nm:
            tau *= self.fit_aid_nm / n
        data.xfrc_applied[self._trunk, 3:] += tau
        self._aid[3:] = tau

    def __call__(self, ctx, data, t: float) -> None:
        if self.fit_aid_nm > 0:
            self._upright_aid(data)
        k = self._k
        self._k += 1
        if k % self._every:
            return
        self._sense(data)
        self._law()
        data.ctrl[self._ctrl_grouped] = self._stim[self._group_idx]
        if self._others.size:
            self._posture(data)

    def _posture(self, data) -> None:
        """Stretch reflexes hold the trunk and arms near the standing pose: a muscle lengthened past
        its standing length, or lengthening, is excited in proportion (short-delay spinal loop)."""
        a = self._others_act
        stretch = (data.actuator_length[a] - self._others_len0) / self._others_L0
        speed = data.actuator_velocity[a] / self._others_L0
        p = self.posture
        u = p["tone"] + p["k_length"] * np.maximum(stretch, 0.0) + p["k_velocity"] * np.maximum(speed, 0.0)
        data.ctrl[a] = np.clip(u, PRE_STIM, 1.0)

    def replay(self, row) -> np.ndarray:
        """The stimulations (22: right groups, then left) for a recorded sensor row, as one tick
        would compute them after ``reset``: how ``fit.py`` fits the reflexes to a recorded gait."""
        self._buf[self._n % self._nbuf] = row
        self._law()
        return self._stim

    def _law(self) -> None:
        """The reflex circuits on the delayed sensor rows: updates the phases and ``self._stim``."""
        ls, lm, ll = self._lag
        # plain floats from here on: scalar arithmetic on numpy scalars is several times slower
        S, M, L = self._delayed(ls).tolist(), self._delayed(lm).tolist(), self._delayed(ll).tolist()
        dS = self._rate(ls, slice(2, 4)).tolist()   # leg angle rates
        dK = self._rate(lm, slice(8, 10)).tolist()  # knee rates
        dT = self._rate(ls, slice(12, 14)).tolist() # trunk pitch, roll rates
        self._n += 1
        p = self.p
        load = S[0:2]
        if self._phase is None:
            self._phase = [self._initial_phase(load[s], S[2 + s]) for s in (0, 1)]
        # supraspinal layer (long delay): placement targets
        v_err = L[14] - self.speed
        a_tgt = p["alpha0"] + p["c_v"] * v_err
        v_out = (L[15], -L[15])
        af_tgt = [p["alpha_f0"] + p["c_fv"] * v_out[s] + p["c_fd"] * L[16 + s] for s in (0, 1)]
        contact = [self._contact(s, load[s]) for s in (0, 1)]
        sw_init = [False, False]
        if contact[0] and contact[1]:
            trail = 0 if (S[2] - a_tgt) < (S[3] - a_tgt) else 1
            sw_init[trail] = True
        stim = [PRE_STIM] * (2 * NG)
        for s in (0, 1):
            ph = self._update_phase(s, contact[s], S[2 + s], dS[s], M[8 + s], a_tgt, p)
            c = 1 - s
            st, sw = ph["st"], ph["sw"]
            sw0 = st and sw_init[s]
            st_st = st and not sw0
            load_c = min(load[c], 1.0)
            ld = min(load[s], 1.0)
            alpha, dalpha = S[2 + s], dS[s]
            theta = S[12] - p["theta_tgt"]
            dtheta = dT[0]
            roll = S[13] if s == 0 else -S[13]      # trunk leaning towards this leg's side > 0
            droll = dT[1] if s == 0 else -dT[1]
            knee, dknee, ankle = M[8 + s], dK[s], L[10 + s]
            F = M[20 + s * NG:20 + (s + 1) * NG]
            FL = L[20 + s * NG:20 + (s + 1) * NG]
            LL = L[20 + (2 + s) * NG:20 + (3 + s) * NG]     # group fibre lengths (L0), long delay
            LM = M[20 + (2 + s) * NG:20 + (3 + s) * NG]     # the same, knee delay
            e_a = a_tgt - alpha                      # > 0: the leg is behind its placement target
            e_f = af_tgt[s] - S[4 + s]
            swing_w = (load_c if sw0 else 0.0) + (1.0 if sw else 0.0)
            keep = (1.0 if st_st else 0.0) + ((1.0 - load_c) if sw0 else 0.0)
            hold_l = 1.0 if ph["hold_l"] else 0.0
            # hip, sagittal: trunk PD in stance, placement PD in swing, hold before landing
            glu3 = ld * max(p["Kp_trunk_ext"] * theta + p["Kd_trunk_ext"] * dtheta, 0.0) if st else 0.0
            hfl3 = ld * max(-p["Kp_trunk_flx"] * theta - p["Kd_trunk_flx"] * dtheta, 0.0) if st else 0.0
            hfl6 = swing_w * max(p["Kp_swing_hfl"] * e_a - p["Kd_swing_hfl"] * dalpha, 0.0)
            glu6 = swing_w * max(-p["Kp_swing_glu"] * e_a + p["Kd_swing_glu"] * dalpha, 0.0)
            hfl10 = hold_l * max(p["K_hold_hip"] * e_a, 0.0)
            glu10 = hold_l * max(-p["K_hold_hip"] * e_a, 0.0)
            # hip, frontal: pelvis roll in stance, frontal placement in swing
            hab3 = ld * (p["tone_HAB"] + max(p["Kp_roll_hab"] * -roll + p["Kd_roll_hab"] * -droll, 0.0)) if st else 0.0
            had3 = ld * max(p["Kp_roll_had"] * roll + p["Kd_roll_had"] * droll, 0.0) if st else 0.0
            hab6 = swing_w * max(p["Kp_swing_hab"] * e_f, 0.0)
            had6 = swing_w * max(-p["Kp_swing_had"] * e_f, 0.0)
            # hamstrings: trunk share in stance, braking near the target in swing
            ham9 = (1.0 if ph["stop_l"] else 0.0) * max(p["K_HAM_stop"] * (alpha - (a_tgt - p["alpha_delta"])), 0.0)
            ham = p["r_HAM_GLU"] * glu3 + ham9
            # knee
            off = max(p["knee_off_st"] - knee, 0.0)  # > 0: the stance knee close to extension
            vas = keep * (p["G_VAS"] * F[G["VAS"]] - p["K_VAS_knee"] * off
                          + p["K_VAS_L"] * max(LM[G["VAS"]] - p["L_VAS0"], 0.0)) \
                + hold_l * max(p["K_hold_vas"] * (knee - p["knee_tgt"]), 0.0)
            rf = keep * p["G_RF"] * F[G["RF"]] \
                + (1.0 if ph["hold_k"] else 0.0) * max(p["Kd_RF_hold"] * dknee, 0.0)
            flex_w = (load_c if sw0 else 0.0) + (1.0 if ph["flex_k"] else 0.0)
            bfsh = keep * p["K_BFSH_knee"] * off \
                + flex_w * max(p["K_BFSH_flex"] * (p["knee_sw_tgt"] - knee) + p["Kd_BFSH_alpha"] * dalpha, 0.0) \
                + max(p["G_BFSH_HAM"] * (ham9 - p["HAM0"]), 0.0) \
                + hold_l * max(p["K_hold_bfsh"] * (p["knee_tgt"] - knee), 0.0)
            # ankle
            # stance plantarflexors: positive force feedback plus a stretch (length) reflex, which
            # gives the ankle a stable stance equilibrium where force feedback alone runs away
            # and push-off driven by the leg angle: excited once the stance leg is behind ``alpha_push``
            push = max(p["alpha_push"] - alpha, 0.0)
            sol = p["G_SOL"] * FL[G["SOL"]] + p["K_SOL_L"] * max(LL[G["SOL"]] - p["L_SOL0"], 0.0) \
                + p["K_SOL_push"] * push if st else 0.0
            gas = p["G_GAS"] * FL[G["GAS"]] + p["K_GAS_L"] * max(LL[G["GAS"]] - p["L_GAS0"], 0.0) \
                + p["K_GAS_push"] * push if st else 0.0
            ta = max(p["K_TA"] * (p["ankle_tgt"] - ankle), 0.0) - (p["G_TA_SOL"] * sol if st else 0.0)
            o = s * NG
            stim[o + G["HAB"]] = _stim(PRE_STIM + hab3 + hab6)
            stim[o + G["HAD"]] = _stim(PRE_STIM + had3 + had6)
            hip0, ank0 = p["tone_hip"], p["tone_SOL"]
            stim[o + G["HFL"]] = _stim(hip0 + hfl3 + hfl6 + hfl10)
            stim[o + G["GLU"]] = _stim(hip0 + glu3 + glu6 + glu10)
            stim[o + G["HAM"]] = _stim(hip0 + ham)
            stim[o + G["RF"]] = _stim(PRE_STIM + rf)
            stim[o + G["VAS"]] = _stim(p["tone_VAS"] + vas)
            stim[o + G["BFSH"]] = _stim(PRE_STIM + bfsh)
            stim[o + G["GAS"]] = _stim(ank0 + gas)
            stim[o + G["SOL"]] = _stim(ank0 + sol)
            stim[o + G["TA"]] = _stim(PRE_STIM + ta)
        self._stim = np.array(stim)
        self._extras = {"stance_r": float(self._phase[0]["st"]), "stance_l": float(self._phase[1]["st"]),
                        "load_r": float(load[0]), "load_l": float(load[1])}

    # -- phase logic ----------------------------------------------------------------------------
    def _contact(self, s: int, load: float) -> bool:
        was = self._phase[s]["contact"]
        now = load > (LOAD_OFF if was else LOAD_ON)
        self._phase[s]["contact"] = now
        return now

    def _initial_phase(self, load, alpha) -> dict:
        st = load > LOAD_ON
        ph = {"contact": st, "st": st, "sw": not st, "flex_k": False, "hold_k": False,
              "stop_l": False, "hold_l": False}
        if not st:          # a leg in the air at reset: swinging forward
            ph["flex_k"] = alpha < self.p["alpha0"] - 0.3
            ph["hold_k"] = not ph["flex_k"]
        return ph

    def _update_phase(self, s, contact, alpha, dalpha, knee, a_tgt, p) -> dict:
        ph = self._phase[s]
        if contact and not ph["st"]:                 # touch-down: stance
            ph.update(st=True, sw=False, flex_k=False, hold_k=False, stop_l=False, hold_l=False)
        elif not contact and ph["st"]:               # lift-off: swing, flex the knee first
            ph.update(st=False, sw=True, flex_k=True, hold_k=False, stop_l=False, hold_l=False)
        if ph["sw"]:
            if ph["flex_k"]:
                if knee > p["knee_sw_tgt"]:
                    ph.update(flex_k=False, hold_k=True)
            else:
                if ph["hold_k"] and alpha > a_tgt:
                    ph["hold_k"] = False
                if alpha > a_tgt - p["alpha_delta"]:
                    ph["stop_l"] = True
                if ph["stop_l"] and dalpha < 0:      # the leg started to retract
                    ph["hold_l"] = True
        return ph
