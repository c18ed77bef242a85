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
(default 0): a capped upright moment on the trunk for the first stages of a fit only, and
``fit_planar`` (default 0): springs that hold the pelvis in its sagittal plane, and ``fit_rails``
(default 0): springs that pull the pelvis along the reference's own pelvis path (``fit_rails_axes``:
which of its components; default all; ``fit_planar_axes`` the same for the planar aid, or a
mapping of its components to the share of each applied), for a fit's first stages only (docs/reflex-human.md); at 0
nothing but muscles act.
"""
from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from codesign.errors import CodesignError
from codesign.humankit import apply_couplings, lowest_point, standing_heights, subtree_bodies
from codesign.api import muscle_fibres
from codesign.interfaces import Controller

from . import law as LAW
from . import params as P
from .law import PRE_STIM
from .groups import GROUPS, assign

#: the fitted parameters shipped with the plugin (``codesign fit-human`` writes such files)
SHIPPED = Path(__file__).with_name("data") / "myolegs_walk.json"
#: the posture reflex of the muscles outside the legs (a full body's trunk and arms): a stretch
#: reflex on each muscle's length and lengthening speed, both in optimal fibre lengths (L0, L0/s),
#: from its length in the standing pose, on a tonic stimulation
POSTURE = {"tone": 0.02, "k_length": 4.0, "k_velocity": 0.3}
G = {g: i for i, g in enumerate(GROUPS)}
NG = len(GROUPS)


def _posture_gains(posture) -> dict[str, float]:
    """The posture reflex's gains: ``POSTURE`` updated by ``posture`` (None: as they are), checked."""
    out = dict(POSTURE)
    if posture is None:
        return out
    if not isinstance(posture, dict) or set(posture) - set(POSTURE):
        raise CodesignError(f"reflex controller: posture must map {', '.join(POSTURE)} to numbers")
    try:
        out.update({k: float(v) for k, v in posture.items()})
    except (TypeError, ValueError):
        raise CodesignError("reflex controller: posture values must be numbers") from None
    if min(out.values()) < 0:
        raise CodesignError("reflex controller: posture values must be >= 0")
    return out


def _body_hinge(m, body: str | None) -> int | None:
    """The first hinge joint of ``body`` (None without the body or a hinge)."""
    if body is None:
        return None
    try:
        b = m.body(body).id
    except KeyError:
        return None
    for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b] + m.body_jntnum[b])):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            return j
    return None


def _aid_option(name: str, value, upper: float, unit: str) -> float:
    """A fitting aid's strength: a number within 0-``upper`` (a one-line error otherwise)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise CodesignError(f"reflex controller: {name} must be a number") from None
    if not (0.0 <= x <= upper):
        raise CodesignError(f"reflex controller: {name} must be within 0-{upper:g}{unit}, got {x:g}")
    return x


#: the rails' components: forces along the stride (horizontal), sideways and up; moments about them
RAIL_AXES = ("fwd", "lat", "up", "roll", "pitch", "yaw")


#: the planar aid's components: the sideways force, the roll and heading moments
PLANAR_AXES = ("lat", "roll", "yaw")


def _axes(option: str, value, known=RAIL_AXES) -> tuple:
    """An aid's kept components (``known`` order); None: all."""
    if value is None:
        return known
    if not isinstance(value, (list, tuple)) or not all(isinstance(a, str) for a in value):
        raise CodesignError(f"reflex controller: {option} must be a list of {', '.join(known)}")
    bad = sorted(set(value) - set(known))
    if bad:
        raise CodesignError(f"reflex controller: {option}: unknown axis {bad[0]!r} "
                            f"(known: {', '.join(known)})")
    return tuple(a for a in known if a in value)


def _rails_projection(stride: np.ndarray, axes) -> np.ndarray | None:
    """The 6 x 6 projection of a (force, moment) wrench in the world frame onto the rails' kept
    components (``axes``); None when all are kept."""
    if set(axes) >= set(RAIL_AXES):
        return None
    fwd = np.array([stride[0], stride[1], 0.0])
    fwd /= max(float(np.linalg.norm(fwd)), 1e-9)
    frame = {"fwd": fwd, "lat": np.cross((0.0, 0.0, 1.0), fwd), "up": np.array([0.0, 0.0, 1.0])}
    Pj = np.zeros((6, 6))
    for f, mom in zip(("fwd", "lat", "up"), ("roll", "pitch", "yaw")):
        e = frame[f]
        if f in axes:
            Pj[:3, :3] += np.outer(e, e)
        if mom in axes:
            Pj[3:, 3:] += np.outer(e, e)
    return Pj


def _planar_axes(value) -> dict:
    """The planar aid's components and the share of each applied: a list of ``PLANAR_AXES`` (each
    whole, the others free) or a mapping axis -> share in [0, 1] (a curriculum that lowers one
    component while another stays whole); None: all whole."""
    if not isinstance(value, dict):
        return {a: 1.0 for a in _axes("fit_planar_axes", value, PLANAR_AXES)}
    _axes("fit_planar_axes", list(value), PLANAR_AXES)        # the names checked
    out = {}
    for a in PLANAR_AXES:
        if a in value:
            w = value[a]
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0.0 <= w <= 1.0:
                raise CodesignError(f"reflex controller: fit_planar_axes: {a}'s share must be a "
                                    f"number in [0, 1], got {w!r}")
            out[a] = float(w)
    return out


def _planar_projection(lat: np.ndarray, axes: dict) -> np.ndarray | None:
    """The 6 x 6 projection of the planar aid's wrench (world frame) onto its kept components
    (``axes``: axis -> share): the force along ``lat`` (horizontal, sideways), the moments about
    the forward axis (roll) and the vertical (heading), each times its share; None when all are
    kept whole."""
    if all(axes.get(a) == 1.0 for a in PLANAR_AXES):
        return None
    up = np.array([0.0, 0.0, 1.0])
    frame = {"lat": (0, lat), "roll": (3, np.cross(lat, up)), "yaw": (3, up)}
    Pj = np.zeros((6, 6))
    for a, share in axes.items():
        o, e = frame[a]
        Pj[o:o + 3, o:o + 3] += share * np.outer(e, e)
    return Pj


#: the safety harness (``fit_harness``): it catches the pelvis below this fraction of its standing
#: height (0.80 m on myolegs; walking keeps it at 0.88-0.95 m) and the trunk leaning past this (rad)
HARNESS_DROP, HARNESS_LEAN = 0.85, 0.35
#: its gains: up (N/m, N s/m) and towards upright (N m/rad, N m s/rad)
HARNESS_K, HARNESS_D, HARNESS_KR, HARNESS_DR = 10000.0, 1000.0, 400.0, 40.0


class _PelvisPath:
    """One cycle of a reference's pelvis path (world position and rotation of the pelvis body on a
    grid at the physics step), repeated with the cycle's displacement: the rails' targets."""

    def __init__(self, ts, pos, mat, period: float):
        self.ts, self.pos, self.mat, self.period = ts, pos, mat, period
        self.stride = pos[-1] - pos[0]
        self.h = float(ts[1] - ts[0])
        self._err = np.zeros(3)

    def at(self, t: float):
        """(position, rotation, linear and angular velocity) of the path at reference time ``t``."""
        u = t / self.period
        c = math.floor(u)
        x = (u - c) * (len(self.ts) - 1)
        i = min(int(x), len(self.ts) - 2)
        f = x - i
        p = self.pos[i] * (1.0 - f) + self.pos[i + 1] * f + c * self.stride
        v = (self.pos[i + 1] - self.pos[i]) / self.h
        LAW.rotation_vector(self.mat[i + 1] @ self.mat[i].T, self._err)
        return p, (self.mat[i] if f < 0.5 else self.mat[i + 1]), v, self._err / self.h


_PATHS: dict = {}


def _rails_path(m, human, pelvis: int, reference) -> _PelvisPath:
    """The reference's pelvis path for this model, cached (a fit walks the same references again
    and again)."""
    key = (id(m), id(reference))
    hit = _PATHS.get(key)
    if hit is not None and hit[0] is m and hit[1] is reference:
        return hit[2]
    period = float(reference.period)
    n = max(2, int(math.ceil(period / float(m.opt.timestep)))) + 1
    ts = np.linspace(0.0, period, n)
    scratch = mujoco.MjData(m)
    pos, mat = np.zeros((n, 3)), np.zeros((n, 3, 3))
    for k, t in enumerate(ts):
        human.set_pose(m, scratch, reference.pose(float(t)))
        mujoco.mj_kinematics(m, scratch)
        pos[k] = scratch.xpos[pelvis]
        mat[k] = scratch.xmat[pelvis].reshape(3, 3)
    path = _PelvisPath(ts, pos, mat, period)
    _PATHS[key] = (m, reference, path)
    return path


class ReflexController(Controller):
    role = "human"
    name = "reflex"

    def __init__(self, params=None, speed: float = 1.25, period_ms: float = 4.0,
                 delays_ms=(5.0, 10.0, 20.0), fit_aid_nm: float = 0.0, posture=None, free=None,
                 start_at_speed: bool = False, fit_planar: float = 0.0, fit_rails: float = 0.0,
                 fit_rails_axes=None, fit_harness: float = 0.0, fit_planar_axes=None, **unknown):
        if unknown:
            raise CodesignError(f"reflex controller: unknown option(s) {', '.join(sorted(unknown))} "
                                "(known: params, speed, period_ms, delays_ms, fit_aid_nm, fit_planar, fit_rails, "
                                "fit_rails_axes, fit_planar_axes, fit_harness, posture, free, start_at_speed)")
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
        #: no file given: the shipped one, or once bound to its human that human's own (``bind``)
        self._default_file = params is None
        self._given_posture = posture is not None
        if params is None and SHIPPED.exists():
            params = SHIPPED
        if params is None or params == "start":
            values, self.provenance = dict(P.START), {"source": "starting values (unfitted)"}
        elif isinstance(params, dict):
            values, self.provenance = P.check(params), {"source": "given values"}
        else:
            values, self.provenance = P.load(params)
            self.provenance = {"file": str(params), **self.provenance}
        self.posture = _posture_gains(posture if posture is not None else self._fitted_posture())
        self.fit_aid_nm = _aid_option("fit_aid_nm", fit_aid_nm, 100.0, " N m")
        self.fit_planar = _aid_option("fit_planar", fit_planar, 1.0, "")
        self.fit_rails = _aid_option("fit_rails", fit_rails, 1.0, "")
        #: the rails' components applied (``RAIL_AXES``; the others left free): forward, sideways
        #: and up along the reference's stride, roll, pitch and heading about those axes
        self.fit_rails_axes = _axes("fit_rails_axes", fit_rails_axes)
        #: the planar aid's components applied (``PLANAR_AXES``) -> the share of each, the others free
        self.fit_planar_axes = _planar_axes(fit_planar_axes)
        self.fit_harness = _aid_option("fit_harness", fit_harness, 1.0, "")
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
        #: the parameters by name; ``self.p.vec`` is what the compiled circuit reads
        self.p = P.Values(values)

    # -- the Controller contract --------------------------------------------------------------
    def parameter_space(self):
        dims = P.dimensions(self.p)
        return dims if self.free is None else [d for d in dims if d.name in self.free]

    def _fitted_posture(self):
        """The posture gains the loaded file was fitted with (None: the defaults)."""
        fitted = self.provenance.get("controller_options") or {}
        return fitted.get("posture") if isinstance(fitted, dict) else None

    @staticmethod
    def own_file(human_name: str) -> Path | None:
        """The file fitted for this human, if the plugin ships one other than myolegs' (e.g.
        ``data/myofullbody_walk.json``): a walker given no file walks a body with its own legs' fit."""
        own = SHIPPED.with_name(f"{human_name}_walk.json")
        return own if own != SHIPPED and own.exists() else None

    def bind(self, human) -> None:
        """A controller given no file drives a body with the file shipped for it, if there is one
        (read before the setup reads the design space, so a fit's defaults are that file's)."""
        if not self._default_file:
            return
        self._default_file = False
        own = self.own_file(getattr(human, "name", ""))
        if own is None:
            return
        values, prov = P.load(own)
        self.p, self.provenance = P.Values(values), {"file": str(own), **prov}
        if not self._given_posture:
            self.posture = _posture_gains(self._fitted_posture())

    def set_parameters(self, values):
        # only the given ones change (a fit over some parameters keeps the others)
        self.p.update(P.check({k: v for k, v in values.items() if k in P.NAMES}, fill=False))

    def parameter_values(self) -> dict[str, float]:
        return dict(self.p)

    def aid(self) -> np.ndarray:
        return self._aid.copy()

    def extras(self) -> dict[str, float]:
        if self._n == 0:
            return {k: float("nan") for k in ("stance_r", "stance_l", "load_r", "load_l")}
        st_r, st_l, load_r, load_l = self._info.tolist()
        return {"stance_r": st_r, "stance_l": st_l, "load_r": load_r, "load_l": load_l}

    def start_time(self, reference) -> float:
        """0: each reference variant's own start (t = 0), where ``fit-human`` starts every fit; the
        shipped parameters fall within 1.4 s from the built-in gait's mid-stance, a start they were
        never fitted from (docs/reflex-human.md)."""
        return 0.0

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
        # the same weights, one per grouped muscle, for the compiled tick (``law.groups``)
        g = self._group_idx
        self._w_force = self._W[g, self._grouped].copy()
        self._w_len = self._Wl[g, self._grouped].copy()
        jmap = ctx.human_joints

        def jid(name):
            if name not in jmap:
                raise CodesignError(f"reflex controller: human '{h.name}' has no joint '{name}'")
            return jmap[name]
        self._hip_j = np.array([jid(f"hip_flexion_{s}") for s in "rl"])
        self._ank_j = np.array([jid(f"ankle_angle_{s}") for s in "rl"])
        knee_j = [jid(f"knee_angle_{s}") for s in "rl"]
        # hip rotation, where the body has it (else the reflex has nothing to do: no weights)
        has_rot = all(f"hip_rotation_{s}" in jmap for s in "rl")
        rot_j = [jid(f"hip_rotation_{s}") for s in "rl"] if has_rot else list(self._hip_j)
        # the foot's roll: the calcaneus' own hinge (OpenSim's subtalar joint, inversion > 0; not a
        # canonical joint, so found by the body it moves), where the body has one on each foot
        sub_j = [_body_hinge(m, h.segment_map.get(f"calcn_{s}")) for s in "rl"]
        has_sub = all(j is not None for j in sub_j)
        sub_j = sub_j if has_sub else list(self._ank_j)
        self._start_j = [*self._hip_j, *knee_j, *self._ank_j]
        self._qadr = np.array([m.jnt_qposadr[j] for j in
                               (*self._hip_j, *knee_j, *self._ank_j, *rot_j, *sub_j)], int)
        self._qsign = np.array([h.joint_sign(f"{n}_{s}") for n in
                                ("hip_flexion", "knee_angle", "ankle_angle",
                                 "hip_rotation" if has_rot else "hip_flexion") for s in "rl"]
                               + [1.0 if has_sub else h.joint_sign(f"ankle_angle_{s}") for s in "rl"], float)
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
        # the moment arms in the standing pose, once for both arm-weighted reflexes
        R = np.zeros((m.nu, m.nv))
        mujoco.mju_sparse2dense(R, scratch.actuator_moment, scratch.moment_rownnz, scratch.moment_rowadr,
                                scratch.moment_colind)
        self._w_rot = self._arm_weights(m, R, rot_j, 6) if has_rot else np.zeros(self._grouped.size)
        self._w_sub = self._arm_weights(m, R, sub_j, 8) if has_sub else np.zeros(self._grouped.size)
        has_add = all(f"hip_adduction_{s}" in jmap for s in "rl")
        self._hab_rotators = self._rotators(m, R, rot_j, [jid(f"hip_adduction_{s}") for s in "rl"]) \
            if has_rot and has_add else np.zeros(self._grouped.size, np.bool_)
        self._others_L0 = fibre["L0"][self._others]
        hips = scratch.xanchor[self._hip_j]
        self._half_width = 0.5 * float(np.linalg.norm((hips[0] - hips[1])[:2]))
        #: the target heading (a horizontal unit vector): the pelvis' heading at each reset
        self._heading = np.array([1.0, 0.0])
        root = m.joint(h.root_joint)
        self._root_dof = int(root.dofadr[0])
        self._root_body = int(root.bodyid[0])
        if int(root.type[0]) != int(mujoco.mjtJoint.mjJNT_FREE):
            raise CodesignError(f"reflex controller: human '{h.name}' root joint is not a free joint")
        self._root_qadr = int(root.qposadr[0])
        self._foot_geoms = h.foot_geoms(m)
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
        #: the sensory delays in ticks (short, medium, long)
        self._lags = np.array([int(round(d * 1e-3 / self._tick_dt)) for d in self.delays_ms], np.int64)
        self._nbuf = int(self._lags.max()) + 3
        self._buf = np.zeros((self._nbuf, LAW.ROW))
        self._n = 0          # ticks so far
        self._k = 0          # physics steps so far
        self._phase = None   # set at the first tick from the state itself (LAW.PHASE flags)
        self._stim = np.full(2 * NG, PRE_STIM)
        self._info = np.zeros(4)           # stance and load (right, left) at the last tick
        self._rates = np.zeros((7, 2))
        if self.start_at_speed:
            v = data.qvel[self._root_dof:self._root_dof + 2]
            n = float(np.hypot(v[0], v[1]))
            if n > 1e-6:
                v *= self.speed / n             # the heading kept, the speed set (a view: in place)
            mujoco.mj_forward(m, data)
        if any(self.p[n] != 0.0 for n in P.INIT):
            self._offset_start(m, data)
        mujoco.mj_kinematics(m, data)          # for the heading here and the aids' start below
        r = data.xanchor[self._hip_j[0]] - data.xanchor[self._hip_j[1]]   # rightward
        n = max(float(np.hypot(r[0], r[1])), 1e-9)
        self._heading = np.array([-r[1] / n, r[0] / n])                  # forward: up x right
        if self.fit_planar > 0:
            v = data.qvel[self._root_dof:self._root_dof + 2]
            fwd = np.array([v[0], v[1], 0.0]) / max(float(np.hypot(v[0], v[1])), 1e-9)
            self._lat = np.cross((0.0, 0.0, 1.0), fwd)       # the sideways direction
            self._lat0 = float(data.xpos[self._pelvis] @ self._lat)
            self._R0 = data.xmat[self._pelvis].reshape(3, 3).copy()
            self._err3 = np.zeros(3)
            self._planar_P = _planar_projection(self._lat, self.fit_planar_axes)
            self._planar_x, self._planar_w = np.zeros(6), np.zeros(6)
        if self.fit_harness > 0:
            (_, hp), _ = standing_heights(ctx)
            self._harness_h = HARNESS_DROP * hp
            self._floor = getattr(ctx, "ground_height", None)
        if self.fit_rails > 0:
            if ctx.reference is None or not getattr(ctx.reference, "period", None):
                raise CodesignError("reflex controller: fit_rails needs a task reference with a period")
            self._path = _rails_path(m, h, self._pelvis, ctx.reference)
            p0, _, _, _ = self._path.at(t0)
            self._path_offset = data.xpos[self._pelvis] - p0      # the start is on the rails
            self._err3r = np.zeros(3)
            self._rails_P = _rails_projection(self._path.stride, self.fit_rails_axes)
            self._rails_w, self._rails_x = np.zeros(6), np.zeros(6)
        # the initial state's muscle activations: what the reflexes ask for in it (an episode that
        # starts mid-stride with every activation at zero drops the stance leg for ~40 ms)
        self(ctx, data, t0)
        self._k = 0
        adr = m.actuator_actadr[muscles]
        ok = adr >= 0
        data.act[adr[ok]] = data.ctrl[muscles[ok]]
        mujoco.mj_forward(m, data)

    def _offset_start(self, m, data) -> None:
        """The fitted initial state (``params.INIT``): offsets to the sagittal hip, knee and ankle
        angles and hip speeds, and to the pelvis' horizontal speed along its motion; the body then
        moved vertically so that its lowest foot point stays where it was (as the walk task places
        a body)."""
        mujoco.mj_kinematics(m, data)
        low0 = lowest_point(m, data, self._foot_geoms)
        p = self.p
        for k, n in enumerate(("init_hip_r", "init_hip_l", "init_knee_r", "init_knee_l",
                               "init_ankle_r", "init_ankle_l")):
            j = self._start_j[k]
            q = data.qpos[self._qadr[k]] + self._qsign[k] * p[n]
            data.qpos[self._qadr[k]] = np.clip(q, *m.jnt_range[j]) if m.jnt_limited[j] else q
        for k, n in enumerate(("init_dhip_r", "init_dhip_l")):
            data.qvel[m.jnt_dofadr[self._hip_j[k]]] += self._qsign[k] * p[n]
        v = data.qvel[self._root_dof:self._root_dof + 2]
        sp = float(np.hypot(v[0], v[1]))
        if sp > 1e-6:
            v *= (sp + p["init_dv"]) / sp       # a view: in place
        apply_couplings(m, data)                 # e.g. myolegs' knee translations follow its angle
        mujoco.mj_kinematics(m, data)
        data.qpos[self._root_qadr + 2] += low0 - lowest_point(m, data, self._foot_geoms)
        mujoco.mj_forward(m, data)

    # -- sensors --------------------------------------------------------------------------------
    def _arm_weights(self, m, R, joints, sign_col: int) -> np.ndarray:
        """Per grouped muscle, its leverage on ``joints`` (right, left; hip rotation or subtalar) in
        the standing pose (``R``: its dense moment matrix): the canonical torque direction of its
        pull (> 0: internal rotation, inversion) times its moment arm over the largest of its leg's;
        0 below a fifth of that (the reflex leaves such a muscle to its group). ``sign_col``: the
        joints' first ``_qsign`` entry."""
        acts = self._muscles[self._grouped]
        leg = (self._group_idx >= NG).astype(int)
        w = np.zeros(acts.size)
        for s, j in enumerate(joints):
            on = leg == s
            # MuJoCo: generalized force = moment arm x actuator force, and a muscle's force is < 0
            arm = R[acts[on], m.jnt_dofadr[j]]
            big = np.abs(arm).max(initial=0.0)
            if big > 0:
                ws = -arm / big / self._qsign[sign_col + s]
                ws[np.abs(arm) < 0.2 * big] = 0.0
                w[on] = ws
        return w

    def _rotators(self, m, R, rot_j, add_j) -> np.ndarray:
        """Per grouped muscle, whether it is one of HAB's rotators: a HAB muscle whose hip-rotation
        moment arm exceeds its abduction arm in the standing pose (myolegs: piriformis and the
        posterior gluteus medius), which the group's drive reaches only by ``HAB_ext``."""
        acts = self._muscles[self._grouped]
        leg = (self._group_idx >= NG).astype(int)
        hab = self._group_idx % NG == GROUPS.index("HAB")
        rot = np.abs(R[acts, m.jnt_dofadr[np.asarray(rot_j)[leg]]])
        add = np.abs(R[acts, m.jnt_dofadr[np.asarray(add_j)[leg]]])
        return hab & (rot > add)

    def _loads(self, data) -> np.ndarray:
        """Foot loads (right, left) in body weights, from the contacts' normal forces."""
        out = np.zeros(2)
        con = data.contact
        LAW.loads(out, con.geom, con.efc_address, con.dim, data.efc_force, self._geom_side,
                  self._elliptic, self._bw)
        return out

    def _sense(self, data) -> np.ndarray:
        """Sense into the ring buffer's current row (what a tick does first); returns the row."""
        row = self._buf[self._n % self._nbuf]
        LAW.sense(row, data.xanchor, self._hip_j, self._ank_j, data.qpos, self._qadr, self._qsign,
                  data.xmat[self._trunk], self._trunk_up, data.qvel, self._root_dof,
                  data.xpos[self._pelvis], self._half_width, self._heading)
        row[0:2] = self._loads(data)
        LAW.groups(row, data.actuator_force, data.actuator_length, self._muscles, self._grouped,
                   self._group_idx, self._w_force, self._w_len, self._LT, self._L0)
        return row

    # -- the control step -----------------------------------------------------------------------
    def _trunk_tilt(self, data):
        """(the trunk's standing-up direction now, axis x sin(lean) towards upright, the root's
        angular velocity), world frame: what the upright aid and the harness act on."""
        u = data.xmat[self._trunk].reshape(3, 3) @ self._trunk_up
        w = data.xmat[self._root_body].reshape(3, 3) @ data.qvel[self._root_dof + 3:self._root_dof + 6]
        return u, np.cross(u, (0.0, 0.0, 1.0)), w

    def _upright_aid(self, data) -> None:
        """The fitting curriculum's aid (``fit_aid_nm`` > 0 only): a moment on the trunk towards
        upright (pitch and roll; 300 N m/rad, 30 N m s/rad), capped at ``fit_aid_nm`` and reported by
        ``aid()``.  Early fit stages lean on it; the last stage, and every study, runs at 0."""
        _, err, w = self._trunk_tilt(data)
        w[2] = 0.0                                           # heading is left free
        tau = 300.0 * err - 30.0 * w
        tau[2] = 0.0
        n = float(np.linalg.norm(tau))
        if n > self.fit_aid_nm:
            tau *= self.fit_aid_nm / n
        data.xfrc_applied[self._trunk, 3:] += tau
        self._aid[3:] = tau

    def _planar_aid(self, data) -> None:
        """The planar fitting aid (``fit_planar`` > 0 only): springs and dampers that hold the
        pelvis in the sagittal plane it started in (sideways position 2,000 N/m and 300 N s/m; roll
        and heading 400 N m/rad and 40 N m s/rad), scaled by ``fit_planar`` and reported by
        ``aid()``. It takes the frontal balance off the fit, so that a fit can find the sagittal
        gait first; a study never runs with it. Only its components in ``fit_planar_axes``."""
        d0 = self._root_dof
        x, w = self._planar_x, self._planar_w        # the whole wrench, then only its kept part applied
        x[:] = 0.0
        w[:] = 0.0
        LAW.planar_aid(x, w, self.fit_planar, data.xpos[self._pelvis],
                       data.qvel[d0:d0 + 3], self._lat, self._lat0, data.xmat[self._pelvis].reshape(3, 3),
                       self._R0, data.xmat[self._root_body].reshape(3, 3), data.qvel[d0 + 3:d0 + 6],
                       self._err3)
        kept = w if self._planar_P is None else self._planar_P @ w
        data.xfrc_applied[self._pelvis] += kept
        self._aid += kept

    def _harness_aid(self, data) -> None:
        """The safety harness (``fit_harness`` > 0 only): one-sided springs and dampers that act
        only on a body already falling: up on the pelvis once it is below ``HARNESS_DROP`` of its
        standing height (above the floor under it), and towards upright on the trunk once it leans
        past ``HARNESS_LEAN``; scaled by ``fit_harness``, reported by ``aid()``. In a walk that
        stays up it applies nothing, so it follows the walker's own progression (unlike the rails)
        and its use measures how often and how far the walker falls; a study never runs with it."""
        g = self.fit_harness
        p = data.xpos[self._pelvis]
        floor = self._floor(p[0], p[1]) if self._floor else 0.0
        drop = self._harness_h - (p[2] - floor)
        if drop > 0.0:
            f = g * (HARNESS_K * drop - HARNESS_D * data.qvel[self._root_dof + 2])
            if f > 0.0:
                data.xfrc_applied[self._pelvis, 2] += f
                self._aid[2] += f
        u, axis, w = self._trunk_tilt(data)                 # |axis| = sin(lean)
        n = float(np.linalg.norm(axis))
        lean = math.atan2(n, float(u[2]))
        if lean > HARNESS_LEAN and n > 1e-9:
            axis /= n
            tau = g * (HARNESS_KR * (lean - HARNESS_LEAN) + HARNESS_DR * max(-float(w @ axis), 0.0)) * axis
            data.xfrc_applied[self._trunk, 3:] += tau
            self._aid[3:] += tau

    def _rails_aid(self, data, t: float) -> None:
        """The rails fitting aid (``fit_rails`` > 0 only): springs and dampers pulling the pelvis
        along the task reference's own pelvis path from where the episode started (position 20,000
        N/m and 2,000 N s/m, orientation 2,000 N m/rad and 200 N m s/rad), scaled by ``fit_rails``
        and reported by ``aid()``; only its components in ``fit_rails_axes``. It takes the balance
        and the pelvis' path off the fit, so that the legs' circuits can be fitted to walk under a
        moving body first; a study never runs with it."""
        p_t, R_t, v_t, w_t = self._path.at(t)
        d0 = self._root_dof
        x, w = self._rails_x, self._rails_w          # the whole wrench, then only its kept part applied
        x[:] = 0.0
        w[:] = 0.0
        LAW.rails_aid(x, w, self.fit_rails, p_t + self._path_offset, R_t,
                      v_t, w_t, data.xpos[self._pelvis], data.xmat[self._pelvis].reshape(3, 3),
                      data.qvel[d0:d0 + 3], data.xmat[self._root_body].reshape(3, 3) @ data.qvel[d0 + 3:d0 + 6],
                      self._err3r)
        kept = w if self._rails_P is None else self._rails_P @ w
        data.xfrc_applied[self._pelvis] += kept
        self._aid += kept

    def fitting_aid(self, data, t: float) -> None:
        """Apply the fitting aids this controller was configured with (``fit_aid_nm``,
        ``fit_planar``, ``fit_rails``, ``fit_harness``; none by default, when it writes nothing) to
        ``xfrc_applied`` and report them by ``aid()``. Part of every control step; on its own, the
        aids without the reflexes (``studies/reflex_rails.py`` hangs a limp body from the rails
        this way)."""
        if self.fit_aid_nm > 0 or self.fit_planar > 0 or self.fit_rails > 0 or self.fit_harness > 0:
            self._aid[:] = 0.0
        if self.fit_aid_nm > 0:
            self._upright_aid(data)
        if self.fit_planar > 0:
            self._planar_aid(data)
        if self.fit_rails > 0:
            self._rails_aid(data, t)
        if self.fit_harness > 0:
            self._harness_aid(data)

    def rails_target(self, t: float) -> np.ndarray:
        """Where the rails pull the pelvis at episode time ``t`` (world position; ``fit_rails`` > 0,
        after ``reset``)."""
        return self._path.at(t)[0] + self._path_offset

    def __call__(self, ctx, data, t: float) -> None:
        self.fitting_aid(data, t)
        k = self._k
        self._k += 1
        if k % self._every:
            return
        init = self._start_phase()
        con = data.contact
        LAW.tick(self._buf, self._n, self._lags, self._tick_dt, self.p.vec, self.speed, self._phase,
                 init, self._stim, self._info, self._rates,
                 data.xanchor, self._hip_j, self._ank_j, data.qpos, self._qadr, self._qsign,
                 data.xmat[self._trunk], self._trunk_up, data.qvel, self._root_dof,
                 data.xpos[self._pelvis], self._half_width, self._heading,
                 con.geom, con.efc_address, con.dim, data.efc_force, self._geom_side, self._elliptic,
                 self._bw, data.actuator_force, data.actuator_length, self._muscles, self._grouped,
                 self._group_idx, self._w_force, self._w_len, self._LT, self._L0,
                 data.ctrl, self._ctrl_grouped, self._w_rot, self._w_sub, self._hab_rotators)
        self._n += 1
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
        init = self._start_phase()
        LAW.circuits(self._buf, self._n, self._lags, self._tick_dt, self.p.vec, self.speed, self._phase, init,
                     self._stim, self._info, self._rates)
        self._n += 1
        return self._stim

    def _start_phase(self) -> bool:
        """True at the first tick, whose circuits set each leg's phase from the state itself."""
        init = self._phase is None
        if init:
            self._phase = np.zeros((2, len(LAW.PHASE)), np.int8)
        return init
