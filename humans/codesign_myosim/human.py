"""myo_sim humans: ``myofullbody`` (416 muscles) and ``myolegs`` (80 muscles, passive torso).

Measured facts this relies on (see docs/models-and-composition.md): the model faces -y;
the pelvis body frame equals OpenSim's pelvis frame mapped by C below; myo_sim already negates the
left-side axes, so canonical angles map with sign +1 (knee flexion and ankle dorsiflexion are
positive in both conventions); coupled joints follow joint-equality polynomials, which ``set_pose``
evaluates so a pose starts consistent with the constraints.
"""
from __future__ import annotations

import contextlib
import functools
import threading
import warnings
from typing import Mapping

import mujoco
import numpy as np

from codesign.errors import CodesignError
from codesign.humankit import apply_couplings, standing_height, subtree_joints, write_joint_angles
from codesign.interfaces import Human, Pose

from . import scale


@functools.lru_cache(maxsize=1)
def rajagopal_muscles() -> tuple[dict, float]:
    """(muscle stem -> {max_isometric_force_n, optimal_fiber_length_m}, specific tension Pa) of
    Rajagopal et al. 2016's model file (data/rajagopal2016_muscles.json, its provenance there)."""
    import json
    from pathlib import Path
    d = json.loads((Path(__file__).parent / "data" / "rajagopal2016_muscles.json").read_text())
    return d["muscles"], float(d["specific_tension_pa"])


# OpenSim axes (x forward, y up, z right) expressed in the MuJoCo world (model faces -y).
C = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

_LEG_JOINTS = {f"{j}_{s}": f"{j}_{s}" for s in "rl"
               for j in ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle")}
_LEG_SEGMENTS = {"pelvis": "pelvis", **{f"{b}_{s}": f"{b}_{s}" for s in "rl" for b in ("femur", "tibia", "calcn")}}
# Upper body names of myofullbody (read off the compiled model; the right arm keeps the _r suffix
# on these joints even though some of its muscles lack it).
_UPPER_JOINTS = {
    "lumbar_extension": "flex_extension", "lumbar_bending": "lat_bending", "lumbar_rotation": "axial_rotation",
    **{f"shoulder_elevation_{s}": f"shoulder_elv_{s}" for s in "rl"},
    **{f"elbow_flexion_{s}": f"elbow_flexion_{s}" for s in "rl"},
    **{f"wrist_flexion_{s}": f"flexion_{s}" for s in "rl"},
}
_UPPER_SEGMENTS = {"torso": "torso", **{f"{b}_{s}": f"{b}_{s}" for s in "rl" for b in ("humerus", "ulna", "radius")}}
# canonical hands: the capitate (the carpal bone at the centre of the wrist-hand unit; 0.915 m high
# at rest), which the hand's muscles and the wrist joints move
_UPPER_SEGMENTS.update({f"hand_{s}": f"capitate_{s}" for s in "rl"})
# Arm swing is sagittal: hold the plane of elevation forward (1.4 rad measured to move the elbow
# forward when shoulder_elv grows).  Backward swing below 0 is clipped by the joint range.
_SCALAR_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
# A reference without arm angles holds the arm 5 deg forward, clear of the shoulder_elv = 0 limit (a
# joint tracked at its limit fights the limit constraint).
_HELD_UPPER = {"elv_angle_r": 1.4, "elv_angle_l": 1.4, "shoulder_elv_r": 0.087, "shoulder_elv_l": 0.087}


@contextlib.contextmanager
def _quiet_mujoco(fragment: str):
    """Drop MuJoCo C-level warnings containing ``fragment`` (printed straight to the terminal
    otherwise); every other warning still reaches Python's warnings."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: None if fragment in msg else warnings.warn(f"MuJoCo: {msg}"))
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _rotation(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def pelvis_rotation(tilt: float, list_: float, rotation: float) -> np.ndarray:
    """OpenSim pelvis body-fixed Z(tilt)-X(list)-Y(rotation) sequence, as a world rotation."""
    return C @ _rotation(2, tilt) @ _rotation(0, list_) @ _rotation(1, rotation) @ C.T


#: the default foot-floor contact: the stiffness of MuJoCo's solref 0.05/1 (the stance foot sinks
#: ~1 cm, the depth the walk task's no-slip reference fit assumes; heel-pad compression in people is
#: of that order) at a fifth of myo_sim's damping.  myo_sim's own contact (solref 0.02/1) stops the
#: foot in one physics step: heel strikes of 1.48 BW at 151 BW/s on the built-in gait; this one
#: 1.25 BW at 6.1 BW/s, as force plates measure (1.07-1.21 BW, 6.6-9.2 BW/s); docs/ground-contact.md.
SOFT_FEET = {"solref": [0.1, 0.5]}


def _foot_contact(fc):
    """Check the ``foot_contact`` option: "soft" (SOFT_FEET, the default), "myosim" (myo_sim's own
    contact), or {"solref": 2 numbers, "solimp": 5, "margin": 1}."""
    if fc == "soft":
        return dict(SOFT_FEET)
    if fc in (None, "myosim"):
        return None
    n = {"solref": 2, "solimp": 5, "margin": 1}
    if not isinstance(fc, Mapping) or set(fc) - set(n):
        raise CodesignError(f"myo_sim human: foot_contact must be 'soft', 'myosim' or map {', '.join(n)} "
                            f"to numbers, got {fc!r}")
    out = {}
    for k, v in fc.items():
        a = np.atleast_1d(np.asarray(v, float))
        if a.shape != (n[k],) or not np.all(np.isfinite(a)):
            raise CodesignError(f"myo_sim human: foot_contact {k} needs {n[k]} finite number(s), got {v!r}")
        out[k] = a.tolist() if n[k] > 1 else float(a[0])
    return out


_SPEC_LOCK = threading.Lock()   # Dask may build humans on several threads of one process


@functools.lru_cache(maxsize=None)
def _myosim_spec(variant: str):
    """myo_sim's composed spec of ``variant``, built once per process (myolegs takes 3-4 s, most of it
    in MjSpec deletions; a composition builds the human 3 times); callers copy it."""
    from myo_sim.build.compose import build_spec
    with warnings.catch_warnings(), _quiet_mujoco("empty prefix"):
        warnings.simplefilter("ignore")  # myo_sim warns about its own empty attach prefix
        # myo_sim attaches its fragments with an empty prefix, and MuJoCo warns about that again
        # at every compile; a copy holds the same, already merged tree without the attachment
        # record (compiled models identical, array for array), so it compiles silently
        return build_spec(variant).copy()


#: the factories' options
OPTIONS = ("name", "foot_contact", "height_m", "mass_kg")

#: variant -> (unscaled human, its stature m, its mass kg), measured once per process
_BASE: dict[str, tuple[MyoSimHuman, float, float]] = {}


def base_human(variant: str) -> MyoSimHuman:
    """The unscaled ``variant`` (compiled once per process): what scaling is relative to."""
    if variant not in _BASE:
        h = MyoSimHuman(variant)
        _BASE[variant] = (h, scale.stature(h, h._compiled), float(h._compiled.body_subtreemass[0]))
    return _BASE[variant][0]


def base_size(variant: str) -> tuple[float, float]:
    """Stature (floor to vertex, standing) and total mass of the unscaled ``variant`` (myofullbody:
    1.70 m, 84.3 kg; myolegs: 1.70 m, 75.0 kg)."""
    base_human(variant)
    return _BASE[variant][1:]


class MyoSimHuman(Human):
    """A myo_sim model built with its MjSpec composer; ``variant`` is the myo_sim registry name.
    ``height_m`` / ``mass_kg`` scale it to a person (scale.py, docs/scaled-humans.md); an absent one
    keeps the model's own stature / mass, and with neither the model is myo_sim's as it is."""

    def __init__(self, variant: str = "myofullbody", name: str | None = None, foot_contact="soft",
                 height_m=None, mass_kg=None):
        self.variant = variant
        self.name = name or variant
        self.foot_contact = _foot_contact(foot_contact)
        self.height_m, self.mass_kg = scale.check_size(height_m, mass_kg)
        self.factors = None
        if self.height_m is not None and self.mass_kg is not None:
            scale.check_bmi(self.height_m, self.mass_kg)      # before measuring the model
        if self.height_m is not None or self.mass_kg is not None:
            h0, m0 = base_size(variant)
            height, mass = self.height_m or h0, self.mass_kg or m0
            own = {(True, False): f" (mass_kg not given: the model's own {m0:.1f} kg)",
                   (False, True): f" (height_m not given: the model's own {h0:.2f} m)"}
            scale.check_bmi(height, mass, own.get((self.height_m is not None, self.mass_kg is not None), ""))
            self.factors = scale.Factors(length=height / h0, mass=mass / m0)

    # -- model -------------------------------------------------------------------------------
    def build_spec(self):
        with _SPEC_LOCK:
            spec = _myosim_spec(self.variant).copy()
        spec.compiler.degree = False
        if self.factors is not None:
            scale.scale_spec(spec, self.factors)     # the body only: the floor is added below
        self._flat_floor(spec)
        self._free_upper_arms(spec)
        self._soft_feet(spec, self.foot_contact)
        return spec

    @staticmethod
    def _soft_feet(spec, fc) -> None:
        """Foot-floor contact parameters (``foot_contact`` option): the foot collision geoms (calcaneus
        and toes) get ``solref`` / ``solimp`` / ``margin`` and priority 1, so every foot-floor contact
        uses exactly them (the floor keeps MuJoCo's defaults for anything else).  None: myo_sim's own."""
        if not fc:
            return
        feet = set()
        for body in spec.bodies:
            if body.name in ("calcn_r", "calcn_l"):
                stack = [body]
                while stack:
                    b = stack.pop()
                    feet.add(b.name)
                    stack += list(b.bodies)
        for geom in spec.geoms:
            if geom.parent.name in feet and (geom.contype or geom.conaffinity):
                geom.priority = 1
                if "solref" in fc:
                    geom.solref = fc["solref"]
                if "solimp" in fc:
                    geom.solimp = fc["solimp"]
                if "margin" in fc:
                    geom.margin = fc["margin"]

    @staticmethod
    def _free_upper_arms(spec) -> None:
        """Drop myo_sim's explicit thorax-humerus contact pairs.  Their capsules overlap by 8-11 mm at
        every shoulder elevation an arm swing uses (0-8 deg measured), so the pair pushed a hanging
        arm out to 4-5 deg and the arm could not follow a swing that returns to the side (shoulder
        tracking RMS 0.072 rad on the built-in gait).  The forearm-thorax and arm-arm pairs stay."""
        for pair in list(spec.pairs):
            names = {pair.geomname1, pair.geomname2}
            if any(n.startswith("thorax_coll") for n in names) and any(n.startswith("humerus_coll") for n in names):
                spec.delete(pair)

    @staticmethod
    def _flat_floor(spec) -> None:
        """Replace whatever static world geometry the scene has (myolegs: floor at -0.4 m and a
        pedestal) by one plane at z = 0."""
        for geom in list(spec.worldbody.geoms):
            spec.delete(geom)
        floor = spec.worldbody.add_geom()
        floor.name = "floor"
        floor.type = mujoco.mjtGeom.mjGEOM_PLANE
        floor.size = [0, 0, 0.125]
        floor.pos = [0, 0, 0]
        floor.contype, floor.conaffinity, floor.condim = 1, 1, 3
        floor.friction = [1.0, 0.005, 0.0001]
        floor.rgba = [0.8, 0.8, 0.8, 1]

    @functools.cached_property
    def _compiled(self):
        return self.build_spec().compile()

    def muscle_masses(self, model) -> Mapping[str, float]:
        """The leg muscles' masses from their anatomy: Rajagopal et al. (2016) computed each leg
        muscle's peak force from its MRI volume at a specific tension of 0.6 MPa, and myo_sim's legs
        are that model's 80 muscles, so ``F0 x L_opt / 0.6 MPa x 1059.7 kg/m^3`` with Rajagopal's
        optimal fibre length L_opt (scaled with the body) is the muscle's mass (14.4 kg for myolegs'
        legs).  MuJoCo's own L0 (its length range over the muscle's ``range``) is up to 2.4 times
        L_opt (vasti, rectus femoris, semimembranosus, gluteus maximus), and at OpenSim's default
        0.25 MPa the legs weighed 44.7 kg (docs/metabolics.md).  Other muscles (the full body's trunk
        and arms): none, the energy model's formula."""
        from codesign.api import metabolics      # the energy model's density, 1059.7 kg/m^3 (OpenSim's)
        table, tension = rajagopal_muscles()
        length = self.factors.length if self.factors is not None else 1.0
        out = {}
        for i in range(model.nu):
            name = model.actuator(i).name
            row = table.get(name[:-2]) if name[-2:] in ("_r", "_l") else None
            if row is None or model.actuator_gaintype[i] != mujoco.mjtGain.mjGAIN_MUSCLE:
                continue
            f0 = float(model.actuator_gainprm[i, 2])
            if f0 > 0:
                out[name] = f0 * row["optimal_fiber_length_m"] * length / tension * metabolics.DENSITY
        return out

    @property
    def joint_map(self) -> Mapping[str, str]:
        names = {self._compiled.joint(i).name for i in range(self._compiled.njnt)}
        table = {**_LEG_JOINTS, **_UPPER_JOINTS}
        return {k: v for k, v in table.items() if v in names}

    @property
    def segment_map(self) -> Mapping[str, str]:
        names = {self._compiled.body(i).name for i in range(self._compiled.nbody)}
        table = {**_LEG_SEGMENTS, **_UPPER_SEGMENTS}
        return {k: v for k, v in table.items() if v in names}

    # -- poses -------------------------------------------------------------------------------
    @functools.cached_property
    def _pelvis_in_root(self):
        """Pelvis body pose in the root body's frame (constant: no joint between them)."""
        m = self._compiled
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        root_body = m.jnt_bodyid[m.joint(self.root_joint).id]
        rr, pr = d.xmat[root_body].reshape(3, 3), d.xpos[root_body]
        pelvis = m.body(self.segment_map["pelvis"]).id
        rp, pp = d.xmat[pelvis].reshape(3, 3), d.xpos[pelvis]
        return rr.T @ (pp - pr), rr.T @ rp, C.T @ rp  # pos, rot in root, rot relative to OpenSim frame

    def set_pose(self, model, data, pose: Pose) -> None:
        root = model.joint(self.root_joint)
        qa, da = root.qposadr[0], root.dofadr[0]
        # Every human hinge/slide back to its neutral value first (device DoFs untouched).
        human_joints = subtree_joints(model, self.root_joint)
        for j in human_joints:
            if int(model.jnt_type[j]) in _SCALAR_JOINTS:   # plain ints: enum `in` numpy int is False
                data.qpos[model.jnt_qposadr[j]] = model.qpos0[model.jnt_qposadr[j]]
                data.qvel[model.jnt_dofadr[j]] = 0.0
        names = {model.joint(j).name for j in human_joints}
        for name, value in _HELD_UPPER.items():
            if name in names:
                data.qpos[model.joint(name).qposadr[0]] = value
        write_joint_angles(self, model, data, pose)
        apply_couplings(model, data, set(human_joints))
        # Root: place the root body so that the pelvis frame has the requested OpenSim pose.
        p = pose.pelvis
        r_pelvis = pelvis_rotation(p.get("pelvis_tilt", 0.0), p.get("pelvis_list", 0.0),
                                   p.get("pelvis_rotation", 0.0)) @ C @ self._pelvis_in_root[2]
        pos_in_root, rot_in_root, _ = self._pelvis_in_root
        r_root = r_pelvis @ rot_in_root.T
        p_pelvis = C @ np.array([p.get("pelvis_tx", 0.0), p.get("pelvis_ty", 0.93), p.get("pelvis_tz", 0.0)])
        data.qpos[qa:qa + 3] = p_pelvis - r_root @ pos_in_root
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, r_root.reshape(-1))
        data.qpos[qa + 3:qa + 7] = quat
        v = pose.pelvis_velocities
        data.qvel[da:da + 3] = C @ np.array([v.get("pelvis_tx", 0.0), v.get("pelvis_ty", 0.0), v.get("pelvis_tz", 0.0)])
        # Angular velocity of the root (body frame for a free joint), from the OpenSim rates.
        w_world = self._pelvis_angular_velocity(p, v)
        data.qvel[da + 3:da + 6] = r_root.T @ w_world
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)

    @staticmethod
    def _pelvis_angular_velocity(p, v) -> np.ndarray:
        if not any(v.get(k, 0.0) for k in ("pelvis_tilt", "pelvis_list", "pelvis_rotation")):
            return np.zeros(3)
        h = 1e-5
        angles = np.array([p.get(k, 0.0) for k in ("pelvis_tilt", "pelvis_list", "pelvis_rotation")])
        rates = np.array([v.get(k, 0.0) for k in ("pelvis_tilt", "pelvis_list", "pelvis_rotation")])
        r0, r1 = pelvis_rotation(*angles), pelvis_rotation(*(angles + h * rates))
        w = (r1 @ r0.T - np.eye(3)) / h
        return np.array([w[2, 1], w[0, 2], w[1, 0]])

    def joint_sign(self, canonical: str) -> float:
        """Model angle per canonical angle: 1, except the spine.  Canonical lumbar angles are the torso
        relative to the pelvis (OpenSim's one lumbar joint); myofullbody spreads them over L5/S1 and
        four coupled vertebrae, so one radian of its joint turns the torso 1.88 (flexion), 1.86
        (bending) and 1.14 rad (rotation) relative to the pelvis."""
        return 1.0 / self._spine_gain.get(canonical, 1.0)

    @functools.cached_property
    def _spine_gain(self) -> dict[str, float]:
        """Torso-relative-to-pelvis rotation per unit of each lumbar joint (couplings applied)."""
        m, jmap, seg = self._compiled, self.joint_map, self.segment_map
        if "torso" not in seg:
            return {}
        d = mujoco.MjData(m)
        pelvis, torso = m.body(seg["pelvis"]).id, m.body(seg["torso"]).id

        def relative(qpos):
            d.qpos[:] = qpos
            apply_couplings(m, d)
            mujoco.mj_kinematics(m, d)
            return d.xmat[pelvis].reshape(3, 3).T @ d.xmat[torso].reshape(3, 3)

        r0, out, h = relative(m.qpos0), {}, 0.05
        for canonical in ("lumbar_extension", "lumbar_bending", "lumbar_rotation"):
            if canonical in jmap:
                q = m.qpos0.copy()
                q[m.joint(jmap[canonical]).qposadr[0]] += h
                r = r0.T @ relative(q)
                out[canonical] = float(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1)) / h)
        return out

    @functools.cached_property
    def _standing_height(self) -> float:
        return standing_height(self, self._compiled)

    def default_pose(self) -> Pose:
        return Pose(joints={}, pelvis={"pelvis_ty": self._standing_height})

    def info(self):
        m = self._compiled
        extra = {"foot_contact": repr(self.foot_contact)} if self.foot_contact else {}
        if self.factors is not None:
            extra.update(height_m=self.height_m, requested_mass_kg=self.mass_kg,
                         length_factor=self.factors.length, mass_factor=self.factors.mass)
        return {**extra, "name": self.name, "variant": self.variant, "muscles": int(m.nu), "bodies": int(m.nbody),
                "joints": int(m.njnt), "mass_kg": float(m.body_subtreemass[0])}


def _create(variant: str, options) -> MyoSimHuman:
    unknown = set(options) - set(OPTIONS)
    if unknown:
        raise CodesignError(f"myo_sim human: unknown option(s) {', '.join(sorted(unknown))} "
                            f"(known: {', '.join(OPTIONS)})")
    return MyoSimHuman(variant, **options)


def myofullbody(**options) -> MyoSimHuman:
    """Factory of the registered ``myofullbody`` human (416 muscles); options: OPTIONS."""
    return _create("myofullbody", options)


def myolegs(**options) -> MyoSimHuman:
    """Factory of the registered ``myolegs`` human (80 muscles, passive torso); options: OPTIONS."""
    return _create("myolegs", options)
