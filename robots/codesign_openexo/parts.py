"""The OpenExo parts both fits share: masses, torque limits, cuff shells, module offsets.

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

Shells and offsets (assumptions; no published OpenExo drawing gives them, see
docs/openexo-hardware.md):
* Cuff shell radii (strap-site circle): thigh 0.075 m, shank 0.055 m, upper arm 0.050 m, forearm
  0.042 m, foot 0.045 m: one shell size that closes, with padding and strap slack, around an adult
  mid-thigh, upper calf, mid upper arm and forearm.  Shell length 0.08 m (half 0.04 m), strap rings
  0.03 m either side of the cuff centre.
* Module offsets along the joint axis (the module sits outside the limb): hip 0.12 m from the hip
  centre (half the hip breadth of a 1.75 m body, 0.191 H / 2 = 0.167 m from the midline, is ~0.08 m
  outside the hip centre, plus the motor's depth), ankle and elbow 0.05 m (strut outside the
  malleolus / epicondyle).
* Belt: strap ring of radius 0.16 m, band width 0.10 m; the electronics box 0.24 x 0.08 x 0.10 m
  behind the sacrum.
"""
from __future__ import annotations

CUFF_RING = 3          # sites per ring, two rings per cuff -> 6 straps, inclined to resist torsion
LATERAL = {"hip": 0.12, "ankle": 0.05, "elbow": 0.05}   # module offset along the joint axis, m
RADIUS = {"thigh": 0.075, "shank": 0.055, "upperarm": 0.050, "forearm": 0.042, "foot": 0.045}
CUFF_HALF_LENGTH = 0.04     # cuff shell half-length, m
RING_HALF_SPACING = 0.03    # strap rings this far either side of the cuff centre, m
BELT_RADIUS = 0.16
BELT_WIDTH = 0.10
MASS = {"belt": 1.2, "hip_motor": 0.485 + 0.15, "thigh_link": 0.20, "thigh_cuff": 0.15,
        "shank_strut": 1.66, "shank_cuff": 0.12, "footplate": 0.17,
        "elbow_motor": 0.315, "upperarm_cuff": 0.12, "forearm_link": 0.10, "forearm_cuff": 0.10}
TORQUE_LIMIT = {"hip": 18.0, "ankle": 30.0, "elbow": 9.0}
#: the arm modules' design dimensions act only through the elbows (left out on a human without arms)
ARM_JOINTS = ("elbow_flexion_r", "elbow_flexion_l")
