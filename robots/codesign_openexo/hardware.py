"""The hardware fit (``fit: "hardware"``, the default): a nominal OpenExo, fitted as a person fits it.

The device has fixed dimensions, chosen for a reference body, and is put on by landmarks; it never
reads the wearer's joint axes.  On the reference body its hinges fall on the joint centres; on any
other body they miss them by what that body's size and proportions differ from the reference's, and
structure (the adjustments the hardware has) can win some of that back.

Reference body (what the nominal dimensions are sized for):
* Stature 1.75 m (assumption: a mid-sized adult man).  Segment lengths and joint heights are
  Winter's fractions of stature H (Winter, Biomechanics and Motor Control of Human Movement, 4th ed.
  2009, Fig. 4.1, segments defined joint centre to joint centre, Table 4.1): thigh 0.245 H, shank
  0.246 H, upper arm 0.186 H, forearm 0.146 H; hip joint 0.530 H, knee 0.285 H, ankle 0.039 H and
  shoulder 0.818 H above the floor; shoulder breadth 0.259 H.
* Hip joint centre from the midpoint of the anterior superior iliac spines (ASIS): 30 % of the
  inter-ASIS distance (IAD) below, 19 % behind and 36 % lateral (Bell, Pedersen & Brand 1990,
  J. Biomech. 23:617, the regression gait labs use to place the hip centre from the ASIS).
  IAD 0.25 m (assumption: adult inter-ASIS breadth is about 0.22-0.27 m; myo_sim's ASIS markers
  are 0.257 m apart on its 1.70 m body).
:func:`reference_geometry` builds this body (any stature, Winter's proportions) as a HumanGeometry.

Nominal device dimensions (derived from the reference body; OpenExo publishes CAD files but no
table of these lengths, so each is an assumption stated with the reason it is plausible):
* Belt: worn level around the pelvis with its lower edge on the ASIS and the band (0.10 m wide,
  parts.BELT_WIDTH) across the iliac crests.  The ASIS midpoint stands in for the iliac-crest
  landmark: HumanGeometry has no pelvis surface, and OpenSim-derived pelvis frames (myo_sim's)
  have their origin there (Delp 1990; myo_sim's ASIS markers sit 1.8 cm above and 1.0 cm in front
  of it).
* Hip hinge bracket: 0.075 m below and 0.0475 m behind the ASIS midpoint (Bell's offsets with the
  reference IAD), 0.21 m from the belt's midline (the reference hip centre 0.09 m out plus the
  module's 0.12 m, parts.LATERAL).
* Thigh bar: the thigh cuff slides on it, default 0.20 m below the hinge (structure).
* Ankle: the shank cuff is strapped with its centre 0.20 m below the knee joint line (MyoAssist's
  OpenExo ankle model puts its shank cuff's mass centre ~0.205 m below the knee on myoLeg's
  tibia), the strut runs parallel to the shank on its lateral side, and the ankle hinge sits one
  strut length below the cuff: nominal 0.246 H - 0.20 = 0.2305 m, so on a shorter or longer shank it misses the
  malleolus.
* Elbow: the upper-arm cuff is strapped 0.15 m below the shoulder and the elbow hinge hangs a fixed
  0.186 H - 0.15 = 0.1755 m strut below it.
* Hinge axes are the device's own: perpendicular to the sagittal plane of the segment the module
  rides on (the pelvis for the hip: lateral; the shank; the upper arm), with the passive hip
  adduction hinge along the pelvis's forward direction.  The anatomical axes are oblique (myo_sim's
  talocrural axis is ~12 deg off lateral), so the axis angle is part of the misalignment.
* Cuffs sit on their segment's axis (a strapped shell centres itself on the limb); the bars reach
  them at the default structure and have that fixed length for every design (the cuffs slide).

Structure (:data:`STRUCTURE`) is the set of adjustments such hardware offers: the hip bracket's
slots on the belt (forward / up / out), the shank strut's length slot, where the upper-arm cuff is
strapped (its strut carries the elbow hinge along), the cuff slots on the thigh bar and forearm link,
and the ankle and arm modules' rotation about the segment's direction through the hinge.
"""
from __future__ import annotations

import numpy as np

from codesign.interfaces import Dimension, HumanGeometry

from .frames import axis_angle_quat, rotate, signed_like, unit
from .ideal import IdealLayout, forearm_direction
from .parts import ARM_JOINTS, LATERAL, RADIUS

REFERENCE_HEIGHT = 1.75
#: Winter (2009) Fig. 4.1: segment lengths and joint heights as fractions of stature
WINTER = {"thigh": 0.245, "shank": 0.246, "upperarm": 0.186, "forearm": 0.146,
          "hip_height": 0.530, "knee_height": 0.285, "ankle_height": 0.039, "shoulder_height": 0.818,
          "shoulder_breadth": 0.259}
#: Bell et al. (1990): hip joint centre from the ASIS midpoint, fractions of the inter-ASIS distance
BELL = {"below": 0.30, "behind": 0.19, "lateral": 0.36}
REFERENCE_IAD = 0.25

#: nominal device dimensions (m), sized for the reference body (see the module docstring)
NOMINAL = {
    "hip_hinge_below_asis": BELL["below"] * REFERENCE_IAD,
    "hip_hinge_behind_asis": BELL["behind"] * REFERENCE_IAD,
    "hip_hinge_from_midline": BELL["lateral"] * REFERENCE_IAD + LATERAL["hip"],
    "shank_cuff_below_knee": 0.20,
    "shank_strut": WINTER["shank"] * REFERENCE_HEIGHT - 0.20,
    "upperarm_cuff_below_shoulder": 0.15,
    "upperarm_strut": WINTER["upperarm"] * REFERENCE_HEIGHT - 0.15,
}

STRUCTURE = (
    Dimension("thigh_cuff_distance", "m", 0.10, 0.30, 0.20, "structure",
              "thigh cuff centre, below the hip hinge along the thigh (slot on the thigh bar)"),
    Dimension("shank_cuff_distance", "m", 0.10, 0.30, round(NOMINAL["shank_strut"], 4), "structure",
              "ankle strut length: shank cuff centre above the ankle hinge (the cuff is strapped below the knee)"),
    Dimension("upperarm_cuff_distance", "m", 0.08, 0.22, NOMINAL["upperarm_cuff_below_shoulder"], "structure",
              "upper-arm cuff centre below the shoulder; the elbow hinge hangs a fixed strut below it",
              needs=ARM_JOINTS),
    Dimension("forearm_cuff_distance", "m", 0.06, 0.20, 0.13, "structure",
              "forearm cuff centre, beyond the elbow hinge along the forearm",
              needs=ARM_JOINTS),
    Dimension("hip_module_forward", "m", -0.04, 0.04, 0.0, "structure", "hip hinge bracket on the belt, forward of nominal"),
    Dimension("hip_module_up", "m", -0.04, 0.04, 0.0, "structure", "hip hinge bracket on the belt, above nominal"),
    Dimension("hip_module_out", "m", -0.03, 0.03, 0.0, "structure", "hip hinge bracket, away from the midline"),
    Dimension("ankle_module_rotation", "rad", -0.35, 0.35, 0.0, "structure", "ankle module rotation about the shank axis"),
    Dimension("arm_module_rotation", "rad", -0.35, 0.35, 0.0, "structure",
              "arm module rotation about the humerus axis", needs=ARM_JOINTS),
)

# Bars are the nominal hardware: their length is that of the default design, for every design.
LINK_STRUCTURE = {d.name: d.default for d in STRUCTURE}


def sagittal_normal(g: HumanGeometry, along) -> np.ndarray:
    """Unit normal of the sagittal plane of a segment whose long axis is ``along`` (the plane holds
    the long axis and the body's forward direction); points to the body's right."""
    return unit(np.cross(g.forward, unit(along)))


class HardwareLayout(IdealLayout):
    """The nominal device put on by landmarks (same outputs as :class:`IdealLayout`)."""
    link_structure = LINK_STRUCTURE

    def _hip(self, g, s, side):
        rp = g.segment_rot["pelvis"]
        out = g.outward[side]
        asis = g.segment_pos["pelvis"]
        shift = s["hip_module_forward"] * g.forward + s["hip_module_up"] * g.up + s["hip_module_out"] * out
        hinge = (asis - NOMINAL["hip_hinge_below_asis"] * g.up - NOMINAL["hip_hinge_behind_asis"] * g.forward
                 + NOMINAL["hip_hinge_from_midline"] * out + shift)
        flex = signed_like(out, g.joint_axis[f"hip_flexion_{side}"])
        add = signed_like(g.forward, g.joint_axis[f"hip_adduction_{side}"])
        hip = f"hip_{side}"
        self.body_pos[hip] = g.point_in("pelvis", hinge)
        self.body_quat[hip] = np.array([1.0, 0, 0, 0])
        self.joint_axis[f"hip_flex_{side}"] = g.dir_in("pelvis", flex)
        self.joint_axis[f"hip_add_{side}"] = g.dir_in("pelvis", add)
        self.hinge[f"hip_flex_{side}"] = (hinge, flex)
        self.hinge[f"hip_add_{side}"] = (hinge, add)
        hip_centre, knee = g.joint_anchor[f"hip_flexion_{side}"], g.joint_anchor[f"knee_angle_{side}"]
        down = unit(knee - hip_centre)
        # the cuff is strapped on the thigh at the bar's slot: on the femur axis, that far below the
        # hinge's level
        centre = hip_centre + ((hinge - hip_centre) @ down + s["thigh_cuff_distance"]) * down
        self._cuff(f"thigh_cuff_{side}", hinge, rp, centre, down)
        lateral = signed_like(flex, out)
        self.link[f"thigh_link_{side}"] = (np.zeros(3), rp.T @ (centre + RADIUS["thigh"] * lateral - hinge))

    def _ankle(self, g, s, side):
        tib = f"tibia_{side}"
        rt = g.segment_rot[tib]
        knee, ankle = g.joint_anchor[f"knee_angle_{side}"], g.joint_anchor[f"ankle_angle_{side}"]
        up_shank = unit(knee - ankle)
        axis = signed_like(sagittal_normal(g, up_shank), g.joint_axis[f"ankle_angle_{side}"])
        lateral = signed_like(axis, g.outward[side])
        centre = knee - NOMINAL["shank_cuff_below_knee"] * up_shank
        hinge = centre - s["shank_cuff_distance"] * up_shank + LATERAL["ankle"] * lateral
        self._cuff(f"shank_cuff_{side}", g.segment_pos[tib], rt, centre, up_shank)
        self.link[f"shank_strut_{side}"] = (g.point_in(tib, hinge), g.point_in(tib, centre + RADIUS["shank"] * lateral))
        self._footplate(g, s, side, hinge, axis, up_shank)

    def _arm(self, g, s, side):
        hum = f"humerus_{side}"
        rh = g.segment_rot[hum]
        shoulder = g.segment_pos[hum]
        elbow = g.joint_anchor[f"elbow_flexion_{side}"]
        down = unit(elbow - shoulder)
        cuff = shoulder + s["upperarm_cuff_distance"] * down
        self._cuff(f"upperarm_cuff_{side}", shoulder, rh, cuff, down)
        axis = signed_like(sagittal_normal(g, -down), g.joint_axis[f"elbow_flexion_{side}"])
        lateral = signed_like(axis, g.outward[side])
        hinge = cuff + NOMINAL["upperarm_strut"] * down + LATERAL["elbow"] * lateral
        el = f"elbow_{side}"
        self.body_pos[el] = g.point_in(hum, hinge)
        sign = 1.0 if side == "r" else -1.0
        angle = sign * s["arm_module_rotation"]
        self.body_quat[el] = axis_angle_quat(g.dir_in(hum, down), angle)
        self.joint_axis[el] = g.dir_in(hum, axis)
        self.hinge[el] = (hinge, rotate(axis_angle_quat(down, angle), axis))
        fore = forearm_direction(g, side, elbow, down)
        centre = elbow + ((hinge - elbow) @ fore + s["forearm_cuff_distance"]) * fore
        self._cuff(f"forearm_cuff_{side}", hinge, rh, centre, fore)
        self.link[f"forearm_link_{side}"] = (np.zeros(3), rh.T @ (centre + RADIUS["forearm"] * lateral - hinge))


def reference_geometry(height: float = REFERENCE_HEIGHT, arms: bool = True) -> HumanGeometry:
    """A stick-figure HumanGeometry with Winter's proportions and Bell's hip centres, scaled to
    ``height`` (m), standing at its neutral pose: forward +x, up +z, right -y, every segment frame
    aligned with the world, anatomical axes lateral (flexion) and forward (hip adduction).  At the
    reference height the hardware fit puts every hinge on its joint."""
    H = float(height)
    k = H / REFERENCE_HEIGHT
    fwd, up, right = np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0, -1.0, 0])
    iad = REFERENCE_IAD * k
    hip_z = WINTER["hip_height"] * H
    asis = BELL["behind"] * iad * fwd + (hip_z + BELL["below"] * iad) * up
    seg, anchor, axis = {"pelvis": asis}, {}, {}
    for side, sgn in (("r", 1.0), ("l", -1.0)):
        out = sgn * right
        hip = BELL["lateral"] * iad * out + hip_z * up
        knee = BELL["lateral"] * iad * out + WINTER["knee_height"] * H * up
        ankle = BELL["lateral"] * iad * out + WINTER["ankle_height"] * H * up
        seg.update({f"femur_{side}": hip, f"tibia_{side}": knee,
                    f"calcn_{side}": ankle - 0.05 * k * fwd - 0.04 * k * up})
        anchor.update({f"hip_flexion_{side}": hip, f"hip_adduction_{side}": hip, f"hip_rotation_{side}": hip,
                       f"knee_angle_{side}": knee, f"ankle_angle_{side}": ankle})
        axis.update({f"hip_flexion_{side}": right, f"hip_adduction_{side}": sgn * fwd, f"hip_rotation_{side}": sgn * up,
                     f"knee_angle_{side}": -right, f"ankle_angle_{side}": right})
        if arms:
            shoulder = WINTER["shoulder_breadth"] / 2 * H * out + WINTER["shoulder_height"] * H * up
            elbow = shoulder - WINTER["upperarm"] * H * up
            wrist = elbow - WINTER["forearm"] * H * up
            seg.update({f"humerus_{side}": shoulder, f"ulna_{side}": elbow, f"radius_{side}": elbow})
            anchor.update({f"shoulder_elevation_{side}": shoulder, f"elbow_flexion_{side}": elbow,
                           f"wrist_flexion_{side}": wrist})
            axis.update({f"shoulder_elevation_{side}": right, f"elbow_flexion_{side}": right,
                         f"wrist_flexion_{side}": sgn * fwd})
    return HumanGeometry(segment_pos={k_: np.array(v, float) for k_, v in seg.items()},
                         segment_rot={k_: np.eye(3) for k_ in seg},
                         joint_anchor={k_: np.array(v, float) for k_, v in anchor.items()},
                         joint_axis={k_: unit(v) for k_, v in axis.items()},
                         outward={"r": right.copy(), "l": -right}, up=up, forward=fwd)


def scaled_geometry(g: HumanGeometry, factor: float) -> HumanGeometry:
    """``g`` scaled uniformly by ``factor`` about the floor point below its pelvis (a body of the
    same proportions, ``factor`` times the size); directions are unchanged."""
    origin = g.segment_pos["pelvis"] - (g.segment_pos["pelvis"] @ g.up) * g.up

    def scale(p):
        return origin + factor * (np.asarray(p, float) - origin)

    return HumanGeometry(segment_pos={k: scale(v) for k, v in g.segment_pos.items()},
                         segment_rot={k: v.copy() for k, v in g.segment_rot.items()},
                         joint_anchor={k: scale(v) for k, v in g.joint_anchor.items()},
                         joint_axis={k: v.copy() for k, v in g.joint_axis.items()},
                         outward={k: v.copy() for k, v in g.outward.items()}, up=g.up.copy(), forward=g.forward.copy())
