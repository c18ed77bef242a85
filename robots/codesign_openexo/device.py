"""An OpenExo-style modular exoskeleton built in code from primitive geoms (no copied meshes).

Five free-floating modules, each built in the frame of the human segment it rides on and placed on
that segment at reset (the composer does that); only compliant straps (or welds) couple them:
* ``belt`` (pelvis) carrying per side a hip module: motorized flexion hinge, passive adduction hinge,
  thigh link and thigh cuff;
* ``ankle_r/l`` (tibia): shank strut and shank cuff, motorized footplate hinged at the ankle;
* ``arm_r/l`` (humerus): upper-arm cuff and motorized elbow with forearm link and forearm cuff.

The default design is "visually aligned": every device hinge axis lies on the human joint axis,
offset only along the axis (the module sits lateral to the joint, as on the real device), and every
cuff is centred on its segment's long axis.  Structure moves cuffs along their links, translates the
hip modules and rotates the ankle and arm modules about the segment's long axis, symmetrically.

Masses and torque limits (what each number rests on):
* Hip motor CubeMars AK80-9: 0.485 kg, peak torque 18 N m (CubeMars datasheet, the hip actuator of
  OpenExo's hip configuration, Williams et al. 2025, Sci. Robot.).  Housing/bracket 0.15 kg
  (assumption: machined aluminium bracket of that size).
* Belt with controller board and battery: 1.2 kg (assumption; OpenExo places electronics on the
  pelvis).
* Ankle: shank strut 1.66 kg, cuff 0.12 kg, footplate 0.17 kg per side: MyoAssist's OpenExo ankle
  model (assist_sim 1.0.0, measured in docs/models-and-composition.md).  Ankle torque
  limit 30 N m: AK80-9 18 N m peak through OpenExo's Bowden-cable pulley, ratio ~1.7 (assumption).
* Elbow motor CubeMars AK60-6: 0.315 kg, peak 9 N m (CubeMars datasheet); arm cuffs 0.12 kg and
  0.10 kg, links 0.10 kg (assumption, same construction as the ankle cuff).
* Thigh cuff 0.15 kg, thigh link 0.20 kg (6061 bar 25 x 6 mm x 0.35 m is 0.14 kg, plus fasteners).
  Cuffs need realistic shell mass: bare light links with strap damping diverged (notes).
"""
from __future__ import annotations

from typing import Mapping

import mujoco
import numpy as np

from codesign.interfaces import Attachment, Device, Dimension, HumanGeometry, JointPair

SIDES = ("r", "l")
CUFF_RING = 3          # sites per ring, two rings per cuff -> 6 straps, inclined to resist torsion
LATERAL = {"hip": 0.12, "ankle": 0.05, "elbow": 0.05}   # module offset along the joint axis, m
RADIUS = {"thigh": 0.075, "shank": 0.055, "upperarm": 0.050, "forearm": 0.042, "foot": 0.045}
MASS = {"belt": 1.2, "hip_motor": 0.485 + 0.15, "thigh_link": 0.20, "thigh_cuff": 0.15,
        "shank_strut": 1.66, "shank_cuff": 0.12, "footplate": 0.17,
        "elbow_motor": 0.315, "upperarm_cuff": 0.12, "forearm_link": 0.10, "forearm_cuff": 0.10}
TORQUE_LIMIT = {"hip": 18.0, "ankle": 30.0, "elbow": 9.0}

STRUCTURE = (
    Dimension("thigh_cuff_distance", "m", 0.10, 0.30, 0.20, "structure", "thigh cuff centre, from hip joint along the thigh"),
    Dimension("shank_cuff_distance", "m", 0.10, 0.30, 0.20, "structure", "shank cuff centre, above the ankle joint along the shank"),
    Dimension("upperarm_cuff_distance", "m", 0.08, 0.22, 0.15, "structure", "upper-arm cuff centre, below the shoulder along the humerus"),
    Dimension("forearm_cuff_distance", "m", 0.06, 0.20, 0.13, "structure", "forearm cuff centre, from the elbow along the forearm"),
    Dimension("hip_module_forward", "m", -0.04, 0.04, 0.0, "structure", "hip module translation, forward"),
    Dimension("hip_module_up", "m", -0.04, 0.04, 0.0, "structure", "hip module translation, up"),
    Dimension("hip_module_out", "m", -0.03, 0.03, 0.0, "structure", "hip module translation, away from the midline"),
    Dimension("ankle_module_rotation", "rad", -0.35, 0.35, 0.0, "structure", "ankle module rotation about the shank axis"),
    Dimension("arm_module_rotation", "rad", -0.35, 0.35, 0.0, "structure", "arm module rotation about the humerus axis"),
)

# Bars reach the farthest cuff position; module offsets/rotations at zero.
LINK_STRUCTURE = {d.name: (d.upper if d.name.endswith("_distance") else 0.0) for d in STRUCTURE}


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _quat_z_to(direction) -> np.ndarray:
    """Quaternion rotating +z onto ``direction`` (cuff bodies use local z as the cuff axis)."""
    q = np.zeros(4)
    mujoco.mju_quatZ2Vec(q, _unit(direction))
    return q


def _axis_angle_quat(axis, angle) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, _unit(axis), angle)
    return q


class _Layout:
    """Every position/orientation of the device, in the frames it is built in, for one structure.
    Shared by ``build`` (spec) and ``apply_structure`` (compiled model) so both agree exactly."""

    def __init__(self, g: HumanGeometry, s: Mapping[str, float], arms: bool = True, _fixed: bool = False):
        self.body_pos: dict[str, np.ndarray] = {}
        self.body_quat: dict[str, np.ndarray] = {}
        self.joint_axis: dict[str, np.ndarray] = {}
        self.link: dict[str, tuple[np.ndarray, np.ndarray]] = {}   # capsule endpoints in body frame
        for side in SIDES:
            self._hip(g, s, side)
            self._ankle(g, s, side)
            if arms:
                self._arm(g, s, side)
        if not _fixed:
            # Links are fixed-length bars the cuffs slide along (as on the real device), so structure
            # never changes a body's inertia and in-place edits equal a recompile.
            self.link = _Layout(g, LINK_STRUCTURE, arms, _fixed=True).link

    def _cuff(self, name, parent_origin_world, parent_seg_rot, centre_world, axis_world, g, seg):
        """Cuff body: origin at the cuff centre, local z along the segment axis."""
        self.body_pos[name] = parent_seg_rot.T @ (centre_world - parent_origin_world)
        self.body_quat[name] = _quat_z_to(parent_seg_rot.T @ axis_world)

    def _hip(self, g, s, side):
        rp = g.segment_rot["pelvis"]
        out = g.outward[side]
        axis = g.joint_axis[f"hip_flexion_{side}"]
        lateral = axis if axis @ out > 0 else -axis
        shift = s["hip_module_forward"] * g.forward + s["hip_module_up"] * g.up + s["hip_module_out"] * out
        hinge = g.joint_anchor[f"hip_flexion_{side}"] + LATERAL["hip"] * lateral + shift
        hip = f"hip_{side}"
        self.body_pos[hip] = g.point_in("pelvis", hinge)
        self.body_quat[hip] = np.array([1.0, 0, 0, 0])
        self.joint_axis[f"hip_flex_{side}"] = g.dir_in("pelvis", axis)
        self.joint_axis[f"hip_add_{side}"] = g.dir_in("pelvis", g.joint_axis[f"hip_adduction_{side}"])
        knee = g.joint_anchor[f"knee_angle_{side}"]
        hip_centre = g.joint_anchor[f"hip_flexion_{side}"]
        down = _unit(knee - hip_centre)
        # the cuff centre sits on the femur axis for the default translation; the whole chain moves
        # with the module, so a translation misaligns it (that is the design trade-off)
        centre = hip_centre + s["thigh_cuff_distance"] * down + shift
        self._cuff(f"thigh_cuff_{side}", hinge, rp, centre, down, g, "pelvis")
        end = rp.T @ (centre + RADIUS["thigh"] * lateral - hinge)
        self.link[f"thigh_link_{side}"] = (np.zeros(3), end)

    def _ankle(self, g, s, side):
        tib = f"tibia_{side}"
        rt = g.segment_rot[tib]
        knee, ankle = g.joint_anchor[f"knee_angle_{side}"], g.joint_anchor[f"ankle_angle_{side}"]
        up_shank = _unit(knee - ankle)
        axis = g.joint_axis[f"ankle_angle_{side}"]
        lateral = axis if axis @ g.outward[side] > 0 else -axis
        hinge = ankle + LATERAL["ankle"] * lateral
        centre = ankle + s["shank_cuff_distance"] * up_shank
        self._cuff(f"shank_cuff_{side}", g.segment_pos[tib], rt, centre, up_shank, g, tib)
        self.link[f"shank_strut_{side}"] = (g.point_in(tib, hinge), g.point_in(tib, centre + RADIUS["shank"] * lateral))
        fp = f"footplate_{side}"
        self.body_pos[fp] = g.point_in(tib, hinge)
        # module rotation about the shank axis (sign mirrored so both sides rotate outward)
        sign = 1.0 if side == "r" else -1.0
        self.body_quat[fp] = _axis_angle_quat(g.dir_in(tib, up_shank), sign * s["ankle_module_rotation"])
        self.joint_axis[f"ankle_{side}"] = g.dir_in(tib, axis)
        calcn = g.segment_pos[f"calcn_{side}"]
        foot_centre = calcn + 0.06 * g.forward + 0.03 * g.up
        self._cuff(f"foot_cuff_{side}", hinge, rt, foot_centre, g.forward, g, tib)

    def _arm(self, g, s, side):
        hum = f"humerus_{side}"
        rh = g.segment_rot[hum]
        shoulder = g.segment_pos[hum]
        elbow = g.joint_anchor[f"elbow_flexion_{side}"]
        down = _unit(elbow - shoulder)
        self._cuff(f"upperarm_cuff_{side}", g.segment_pos[hum], rh,
                   shoulder + s["upperarm_cuff_distance"] * down, down, g, hum)
        axis = g.joint_axis[f"elbow_flexion_{side}"]
        lateral = axis if axis @ g.outward[side] > 0 else -axis
        hinge = elbow + LATERAL["elbow"] * lateral
        el = f"elbow_{side}"
        self.body_pos[el] = g.point_in(hum, hinge)
        sign = 1.0 if side == "r" else -1.0
        self.body_quat[el] = _axis_angle_quat(g.dir_in(hum, down), sign * s["arm_module_rotation"])
        self.joint_axis[f"elbow_{side}"] = g.dir_in(hum, axis)
        wrist = g.segment_pos.get(f"radius_{side}", elbow + 0.25 * down)
        fore = _unit(wrist - elbow) if np.linalg.norm(wrist - elbow) > 0.05 else down
        # the forearm's own direction at neutral: use the ulna-to-hand direction when available
        hand = g.joint_anchor.get(f"wrist_flexion_{side}")
        if hand is not None:
            fore = _unit(hand - elbow)
        centre = elbow + s["forearm_cuff_distance"] * fore
        self._cuff(f"forearm_cuff_{side}", hinge, rh, centre, fore, g, hum)
        self.link[f"forearm_link_{side}"] = (np.zeros(3), rh.T @ (centre + RADIUS["forearm"] * lateral - hinge))


class OpenExo(Device):
    name = "openexo"
    default_controller = "pd"

    def __init__(self, strap_sites: int = CUFF_RING, **_):
        self.ring = int(strap_sites)
        self.arms = True   # arm modules only on humans that have arms (set by build)

    @staticmethod
    def _has_arms(g: HumanGeometry) -> bool:
        return all(f"humerus_{s}" in g.segment_pos and f"elbow_flexion_{s}" in g.joint_axis for s in SIDES)

    def structure_space(self):
        return STRUCTURE

    def mounts(self):
        arms = {f"arm_{s}": f"humerus_{s}" for s in SIDES} if self.arms else {}
        return {"belt": "pelvis", **{f"ankle_{s}": f"tibia_{s}" for s in SIDES}, **arms}

    def pairs(self):
        out = []
        for s in SIDES:
            out += [JointPair(f"hip_flexion_{s}", f"hip_flex_{s}", f"hip_motor_{s}"),
                    JointPair(f"hip_adduction_{s}", f"hip_add_{s}", None),
                    JointPair(f"ankle_angle_{s}", f"ankle_{s}", f"ankle_motor_{s}")]
            if self.arms:
                out.append(JointPair(f"elbow_flexion_{s}", f"elbow_{s}", f"elbow_motor_{s}"))
        return out

    def attachments(self):
        cuffs = [("thigh", "femur"), ("shank", "tibia"), ("foot", "calcn")]
        if self.arms:
            cuffs += [("upperarm", "humerus"), ("forearm", "ulna")]
        out = [Attachment("belt", "belt_ring", "pelvis", tuple(f"belt_site_{i}" for i in range(2 * self.ring)))]
        for s in SIDES:
            for cuff, seg in cuffs:
                body = f"{cuff}_cuff_{s}"
                out.append(Attachment(f"{cuff}_{s}", body, f"{seg}_{s}",
                                      tuple(f"{body}_site_{i}" for i in range(2 * self.ring))))
        return out

    # -- model -------------------------------------------------------------------------------
    def build(self, geometry: HumanGeometry, structure: Mapping[str, float]):
        self.arms = self._has_arms(geometry)
        lay = _Layout(geometry, {**{d.name: d.default for d in STRUCTURE}, **structure}, self.arms)
        spec = mujoco.MjSpec()
        spec.compiler.degree = False
        spec.modelname = "openexo"
        w = spec.worldbody
        # belt: a box behind the sacrum, strapped around the pelvis
        belt = self._free_body(w, "belt")
        g = geometry
        back = g.point_in("pelvis", g.segment_pos["pelvis"] - 0.12 * g.forward + 0.02 * g.up)
        self._geom(belt, "belt_box", mujoco.mjtGeom.mjGEOM_BOX, [0.12, 0.04, 0.05], back, MASS["belt"],
                   frame_rot=g.segment_rot["pelvis"])
        # ring body with local z up, so the interface finds the belt's axis like any cuff's
        ring = belt.add_body(name="belt_ring", pos=g.point_in("pelvis", g.segment_pos["pelvis"] + 0.05 * g.up),
                             quat=_quat_z_to(g.dir_in("pelvis", g.up)))
        self._ring(ring, "belt", centre=np.zeros(3), axis=np.array([0, 0, 1.0]), radius=0.16, half=0.03)
        for s in SIDES:
            hip = belt.add_body(name=f"hip_{s}", pos=lay.body_pos[f"hip_{s}"], quat=lay.body_quat[f"hip_{s}"])
            self._hinge(hip, f"hip_flex_{s}", lay.joint_axis[f"hip_flex_{s}"], (-0.6, 2.0), damping=0.05)
            self._hinge(hip, f"hip_add_{s}", lay.joint_axis[f"hip_add_{s}"], (-0.5, 0.5), damping=0.5)
            self._geom(hip, f"hip_motor_{s}", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.045, 0.02], np.zeros(3),
                       MASS["hip_motor"], zaxis=lay.joint_axis[f"hip_flex_{s}"])
            a, b = lay.link[f"thigh_link_{s}"]
            self._capsule(hip, f"thigh_link_{s}", a, b, 0.012, MASS["thigh_link"])
            self._cuff_body(hip, f"thigh_cuff_{s}", lay, RADIUS["thigh"], MASS["thigh_cuff"])
            self._motor(spec, f"hip_motor_{s}", f"hip_flex_{s}", TORQUE_LIMIT["hip"])

            ank = self._free_body(w, f"ankle_{s}")
            a, b = lay.link[f"shank_strut_{s}"]
            self._capsule(ank, f"shank_strut_{s}", a, b, 0.015, MASS["shank_strut"])
            self._cuff_body(ank, f"shank_cuff_{s}", lay, RADIUS["shank"], MASS["shank_cuff"])
            fp = ank.add_body(name=f"footplate_{s}", pos=lay.body_pos[f"footplate_{s}"],
                              quat=lay.body_quat[f"footplate_{s}"])
            self._hinge(fp, f"ankle_{s}", lay.joint_axis[f"ankle_{s}"], (-0.8, 0.6), damping=0.05)
            self._cuff_body(fp, f"foot_cuff_{s}", lay, RADIUS["foot"], MASS["footplate"])
            self._motor(spec, f"ankle_motor_{s}", f"ankle_{s}", TORQUE_LIMIT["ankle"])
            if not self.arms:
                continue
            arm = self._free_body(w, f"arm_{s}")
            self._cuff_body(arm, f"upperarm_cuff_{s}", lay, RADIUS["upperarm"], MASS["upperarm_cuff"])
            el = arm.add_body(name=f"elbow_{s}", pos=lay.body_pos[f"elbow_{s}"], quat=lay.body_quat[f"elbow_{s}"])
            self._hinge(el, f"elbow_{s}", lay.joint_axis[f"elbow_{s}"], (-0.2, 2.4), damping=0.02)
            self._geom(el, f"elbow_motor_{s}", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.04, 0.02], np.zeros(3),
                       MASS["elbow_motor"], zaxis=lay.joint_axis[f"elbow_{s}"])
            a, b = lay.link[f"forearm_link_{s}"]
            self._capsule(el, f"forearm_link_{s}", a, b, 0.01, MASS["forearm_link"])
            self._cuff_body(el, f"forearm_cuff_{s}", lay, RADIUS["forearm"], MASS["forearm_cuff"])
            self._motor(spec, f"elbow_motor_{s}", f"elbow_{s}", TORQUE_LIMIT["elbow"])
        return spec

    def apply_structure(self, model, prefix, structure, geometry) -> bool:
        lay = _Layout(geometry, {**{d.name: d.default for d in STRUCTURE}, **structure}, self.arms)
        for name in list(lay.body_pos):
            b = model.body(prefix + name).id
            model.body_pos[b] = lay.body_pos[name]
            model.body_quat[b] = lay.body_quat[name]
        return True

    # -- small builders ----------------------------------------------------------------------
    @staticmethod
    def _free_body(parent, name):
        body = parent.add_body(name=name)
        body.add_freejoint(name=f"{name}_free")
        return body

    @staticmethod
    def _hinge(body, name, axis, rng, damping):
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=_unit(axis), range=rng,
                       limited=mujoco.mjtLimited.mjLIMITED_TRUE, damping=damping, armature=0.01)

    @staticmethod
    def _geom(body, name, gtype, size, pos, mass, zaxis=None, frame_rot=None):
        size = list(size) + [0.0] * (3 - len(size))
        kw = dict(name=name, type=gtype, size=size, pos=pos, mass=mass, contype=0, conaffinity=0,
                  rgba=[0.2, 0.3, 0.8, 1])
        if zaxis is not None:
            kw["quat"] = _quat_z_to(zaxis)
        body.add_geom(**kw)

    @staticmethod
    def _capsule_pose(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        length = max(np.linalg.norm(b - a), 1e-3)
        return (a + b) / 2, _quat_z_to(b - a if length > 1e-3 else [0, 0, 1]), length / 2

    def _capsule(self, body, name, a, b, radius, mass):
        pos, quat, half = self._capsule_pose(a, b)
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, half, 0], pos=pos,
                      quat=quat, mass=mass, contype=0, conaffinity=0, rgba=[0.6, 0.6, 0.65, 1])

    def _cuff_body(self, parent, name, lay, radius, mass):
        cuff = parent.add_body(name=name, pos=lay.body_pos[name], quat=lay.body_quat[name])
        cuff.add_geom(name=f"{name}_shell", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[radius, 0.04, 0],
                      mass=mass, contype=0, conaffinity=0, rgba=[0.9, 0.5, 0.1, 0.5])
        self._ring(cuff, name, centre=np.zeros(3), axis=np.array([0, 0, 1.0]), radius=radius, half=0.03)

    def _ring(self, body, name, centre, axis, radius, half):
        """Two rings of strap sites around ``axis``, staggered by half a spacing."""
        axis = _unit(axis)
        e1 = _unit(np.cross(axis, [1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.cross(axis, [0, 1.0, 0]))
        e2 = np.cross(axis, e1)
        for level, z in enumerate((-half, half)):
            for k in range(self.ring):
                th = 2 * np.pi * (k + 0.5 * level) / self.ring
                p = centre + z * axis + radius * (np.cos(th) * e1 + np.sin(th) * e2)
                body.add_site(name=f"{name}_site_{level * self.ring + k}", pos=p, size=[0.005, 0, 0],
                              rgba=[1, 0.2, 0.2, 1])

    @staticmethod
    def _motor(spec, name, joint, limit):
        spec.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[1.0] + [0] * 9,
                          biastype=mujoco.mjtBias.mjBIAS_NONE, ctrlrange=[-limit, limit],
                          ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                          forcerange=[-limit, limit], forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE)
