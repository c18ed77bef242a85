"""The ideal fit (``fit: "ideal"``): the exoskeleton built from the wearer's own joint axes.

Every device hinge axis lies on the human joint axis, offset only along the axis (the module sits
lateral to the joint, as on the real device), and every cuff is centred on its segment's long axis.
The default design is therefore perfectly aligned by construction; structure moves cuffs along
their links, translates the hip modules and rotates the ankle and arm modules about the segment's
long axis, symmetrically.  Useful as the upper bound of what alignment can be, not as hardware.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from codesign.interfaces import Dimension, HumanGeometry

from .frames import SIDES, axis_angle_quat, quat_z_to, rotate, unit
from .parts import ARM_JOINTS, LATERAL, RADIUS

STRUCTURE = (
    Dimension("thigh_cuff_distance", "m", 0.10, 0.30, 0.20, "structure", "thigh cuff centre, from hip joint along the thigh"),
    Dimension("shank_cuff_distance", "m", 0.10, 0.30, 0.20, "structure", "shank cuff centre, above the ankle joint along the shank"),
    Dimension("upperarm_cuff_distance", "m", 0.08, 0.22, 0.15, "structure",
              "upper-arm cuff centre, below the shoulder along the humerus", needs=ARM_JOINTS),
    Dimension("forearm_cuff_distance", "m", 0.06, 0.20, 0.13, "structure",
              "forearm cuff centre, from the elbow along the forearm", needs=ARM_JOINTS),
    Dimension("hip_module_forward", "m", -0.04, 0.04, 0.0, "structure", "hip module translation, forward"),
    Dimension("hip_module_up", "m", -0.04, 0.04, 0.0, "structure", "hip module translation, up"),
    Dimension("hip_module_out", "m", -0.03, 0.03, 0.0, "structure", "hip module translation, away from the midline"),
    Dimension("ankle_module_rotation", "rad", -0.35, 0.35, 0.0, "structure", "ankle module rotation about the shank axis"),
    Dimension("arm_module_rotation", "rad", -0.35, 0.35, 0.0, "structure",
              "arm module rotation about the humerus axis", needs=ARM_JOINTS),
)

# Bars reach the farthest cuff position; module offsets/rotations at zero.
LINK_STRUCTURE = {d.name: (d.upper if d.name.endswith("_distance") else 0.0) for d in STRUCTURE}


class IdealLayout:
    """Every position/orientation of the device, in the frames it is built in, for one structure.
    Shared by ``build`` (spec) and ``apply_structure`` (compiled model) so both agree exactly.
    ``hinge`` holds each device hinge's world anchor and axis at the neutral pose."""
    link_structure: Mapping[str, float] = LINK_STRUCTURE

    def __init__(self, g: HumanGeometry, s: Mapping[str, float], arms: bool = True, _fixed: bool = False):
        self.body_pos: dict[str, np.ndarray] = {}
        self.body_quat: dict[str, np.ndarray] = {}
        self.joint_axis: dict[str, np.ndarray] = {}
        self.hinge: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.link: dict[str, tuple[np.ndarray, np.ndarray]] = {}   # capsule endpoints in body frame
        for side in SIDES:
            self._hip(g, s, side)
            self._ankle(g, s, side)
            if arms:
                self._arm(g, s, side)
        if not _fixed:
            # Links are fixed-length bars the cuffs slide along (as on the real device), so structure
            # never changes a body's inertia and in-place edits equal a recompile.
            self.link = type(self)(g, self.link_structure, arms, _fixed=True).link

    def _cuff(self, name, parent_origin_world, parent_seg_rot, centre_world, axis_world):
        """Cuff body: origin at the cuff centre, local z along the segment axis."""
        self.body_pos[name] = parent_seg_rot.T @ (centre_world - parent_origin_world)
        self.body_quat[name] = quat_z_to(parent_seg_rot.T @ axis_world)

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
        add_axis = g.joint_axis[f"hip_adduction_{side}"]
        self.joint_axis[f"hip_add_{side}"] = g.dir_in("pelvis", add_axis)
        self.hinge[f"hip_flex_{side}"] = (hinge, unit(axis))
        self.hinge[f"hip_add_{side}"] = (hinge, unit(add_axis))
        knee = g.joint_anchor[f"knee_angle_{side}"]
        hip_centre = g.joint_anchor[f"hip_flexion_{side}"]
        down = unit(knee - hip_centre)
        # the cuff centre sits on the femur axis for the default translation; the whole chain moves
        # with the module, so a translation misaligns it (that is the design trade-off)
        centre = hip_centre + s["thigh_cuff_distance"] * down + shift
        self._cuff(f"thigh_cuff_{side}", hinge, rp, centre, down)
        end = rp.T @ (centre + RADIUS["thigh"] * lateral - hinge)
        self.link[f"thigh_link_{side}"] = (np.zeros(3), end)

    def _ankle(self, g, s, side):
        tib = f"tibia_{side}"
        rt = g.segment_rot[tib]
        knee, ankle = g.joint_anchor[f"knee_angle_{side}"], g.joint_anchor[f"ankle_angle_{side}"]
        up_shank = unit(knee - ankle)
        axis = g.joint_axis[f"ankle_angle_{side}"]
        lateral = axis if axis @ g.outward[side] > 0 else -axis
        hinge = ankle + LATERAL["ankle"] * lateral
        centre = ankle + s["shank_cuff_distance"] * up_shank
        self._cuff(f"shank_cuff_{side}", g.segment_pos[tib], rt, centre, up_shank)
        self.link[f"shank_strut_{side}"] = (g.point_in(tib, hinge), g.point_in(tib, centre + RADIUS["shank"] * lateral))
        self._footplate(g, s, side, hinge, axis, up_shank)

    def _footplate(self, g, s, side, hinge, axis, up_shank):
        """The motorized footplate hinged at ``hinge`` about ``axis`` (world), turned by the module
        rotation about the shank axis, and its foot cuff over the forefoot: the same in both fits."""
        tib = f"tibia_{side}"
        fp = f"footplate_{side}"
        self.body_pos[fp] = g.point_in(tib, hinge)
        # module rotation about the shank axis (sign mirrored so both sides rotate outward)
        angle = (1.0 if side == "r" else -1.0) * s["ankle_module_rotation"]
        self.body_quat[fp] = axis_angle_quat(g.dir_in(tib, up_shank), angle)
        self.joint_axis[f"ankle_{side}"] = g.dir_in(tib, axis)
        self.hinge[f"ankle_{side}"] = (hinge, rotate(axis_angle_quat(up_shank, angle), unit(axis)))
        foot_centre = g.segment_pos[f"calcn_{side}"] + 0.06 * g.forward + 0.03 * g.up
        self._cuff(f"foot_cuff_{side}", hinge, g.segment_rot[tib], foot_centre, g.forward)

    def _arm(self, g, s, side):
        hum = f"humerus_{side}"
        rh = g.segment_rot[hum]
        shoulder = g.segment_pos[hum]
        elbow = g.joint_anchor[f"elbow_flexion_{side}"]
        down = unit(elbow - shoulder)
        self._cuff(f"upperarm_cuff_{side}", g.segment_pos[hum], rh,
                   shoulder + s["upperarm_cuff_distance"] * down, down)
        axis = g.joint_axis[f"elbow_flexion_{side}"]
        lateral = axis if axis @ g.outward[side] > 0 else -axis
        hinge = elbow + LATERAL["elbow"] * lateral
        el = f"elbow_{side}"
        self.body_pos[el] = g.point_in(hum, hinge)
        sign = 1.0 if side == "r" else -1.0
        self.body_quat[el] = axis_angle_quat(g.dir_in(hum, down), sign * s["arm_module_rotation"])
        self.joint_axis[f"elbow_{side}"] = g.dir_in(hum, axis)
        self.hinge[f"elbow_{side}"] = (hinge, rotate(axis_angle_quat(down, sign * s["arm_module_rotation"]),
                                                      unit(axis)))
        fore = forearm_direction(g, side, elbow, down)
        centre = elbow + s["forearm_cuff_distance"] * fore
        self._cuff(f"forearm_cuff_{side}", hinge, rh, centre, fore)
        self.link[f"forearm_link_{side}"] = (np.zeros(3), rh.T @ (centre + RADIUS["forearm"] * lateral - hinge))


def forearm_direction(g: HumanGeometry, side: str, elbow, down) -> np.ndarray:
    """The forearm's own direction at neutral: elbow to wrist joint when the human has one, else
    elbow to the radius origin, else the humerus direction."""
    hand = g.joint_anchor.get(f"wrist_flexion_{side}")
    if hand is not None:
        return unit(hand - elbow)
    wrist = g.segment_pos.get(f"radius_{side}", elbow + 0.25 * down)
    return unit(wrist - elbow) if np.linalg.norm(wrist - elbow) > 0.05 else down
