"""An OpenExo-style modular exoskeleton built in code from primitive geoms (no copied meshes).

Five free-floating modules, each built in the frame of the human segment it rides on and placed on
that segment at reset (the composer does that); only compliant straps (or welds) couple them:
* ``belt`` (pelvis) carrying per side a hip module: motorized flexion hinge, passive adduction hinge,
  thigh link and thigh cuff;
* ``ankle_r/l`` (tibia): shank strut and shank cuff, motorized footplate hinged at the ankle;
* ``arm_r/l`` (humerus): upper-arm cuff and motorized elbow with forearm link and forearm cuff.

Two fits (device option ``fit``), the same parts (masses, motors, shells: parts.py):
* ``"hardware"`` (default, hardware.py): nominal OpenExo dimensions for a 1.75 m reference body,
  put on by landmarks (belt on the pelvis, cuffs below the knee and shoulder, fixed struts to the
  hinges) with the device's own hinge axes; on a body unlike the reference the hinges miss the
  joints, and structure is the hardware's adjustments (bracket and strut slots, cuff placement).
* ``"ideal"`` (ideal.py): built from the wearer's own joint axes, aligned by construction.
"""
from __future__ import annotations

from typing import Mapping

import mujoco
import numpy as np

from codesign.interfaces import Attachment, CodesignError, Device, HumanGeometry, JointPair

from . import hardware, ideal
from .frames import SIDES, quat_z_to as _quat_z_to, unit as _unit
from .parts import (BELT_RADIUS, BELT_WIDTH, CUFF_HALF_LENGTH, CUFF_RING, LATERAL, MASS, RADIUS,  # noqa: F401
                    RING_HALF_SPACING, TORQUE_LIMIT)

#: the ideal fit's structure space, under the name callers import it by
STRUCTURE = ideal.STRUCTURE
FITS = {"hardware": (hardware.STRUCTURE, hardware.HardwareLayout),
        "ideal": (ideal.STRUCTURE, ideal.IdealLayout)}


class OpenExo(Device):
    name = "openexo"
    default_controller = "pd"

    def __init__(self, strap_sites: int = CUFF_RING, fit: str = "hardware", **_):
        if fit not in FITS:
            raise CodesignError(f"openexo: unknown fit '{fit}' (known fits: {', '.join(FITS)})")
        self.fit = fit
        self._space, self._layout_cls = FITS[fit]
        self.ring = int(strap_sites)
        self.arms = True   # arm modules only on humans that have arms (set by build)

    @staticmethod
    def _has_arms(g: HumanGeometry) -> bool:
        return all(f"humerus_{s}" in g.segment_pos and f"elbow_flexion_{s}" in g.joint_axis for s in SIDES)

    def structure_space(self):
        return self._space

    def layout(self, geometry: HumanGeometry, structure: Mapping[str, float]):
        """Positions, orientations and hinge lines of the device on ``geometry`` for a (partial)
        ``structure`` (missing dimensions at their defaults)."""
        return self._layout_cls(geometry, {**{d.name: d.default for d in self._space}, **structure}, self.arms)

    def neutral_alignment(self, geometry: HumanGeometry, structure: Mapping[str, float] | None = None) -> dict:
        """Canonical joint -> (axis distance m, axis angle rad) between each device hinge and its
        human joint at the neutral pose, as the report's alignment metric measures them."""
        from codesign.api import line_distance_angle
        self.arms = self._has_arms(geometry)
        hinges = self.layout(geometry, structure or {}).hinge
        out = {}
        for p in self.pairs():
            anchor, axis = hinges[p.device_joint]
            dist, ang = line_distance_angle(geometry.joint_anchor[p.canonical], geometry.joint_axis[p.canonical],
                                            anchor, axis)
            out[p.canonical] = (float(dist), float(ang))
        return out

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
        lay = self.layout(geometry, structure)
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
        # (centred on the band, whose lower edge is at the pelvis origin: the ASIS midpoint)
        ring = belt.add_body(name="belt_ring", quat=_quat_z_to(g.dir_in("pelvis", g.up)),
                             pos=g.point_in("pelvis", g.segment_pos["pelvis"] + BELT_WIDTH / 2 * g.up))
        self._ring(ring, "belt", centre=np.zeros(3), axis=np.array([0, 0, 1.0]), radius=BELT_RADIUS,
                   half=RING_HALF_SPACING)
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
        lay = self.layout(geometry, structure)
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
        cuff.add_geom(name=f"{name}_shell", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[radius, CUFF_HALF_LENGTH, 0],
                      mass=mass, contype=0, conaffinity=0, rgba=[0.9, 0.5, 0.1, 0.5])
        self._ring(cuff, name, centre=np.zeros(3), axis=np.array([0, 0, 1.0]), radius=radius, half=RING_HALF_SPACING)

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
