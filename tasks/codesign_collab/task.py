"""Collaborative tasks: ``co_hold`` -- the human and a robot hold a box together, standing (the
box and its couplings, :func:`box_object`, are shared with ``co_carry`` in carry.py).

The human stands still in a holding posture (a static reference the ``tracking`` controller
tracks: shoulder elevation and elbow flexion set, the rest neutral); the box lies between the
human's hands and the robot's.  The human end has two handles held by the hands through slings of
four compliant tension-only straps each (like the exo cuffs: their tensions are the hand forces);
the robot end has two handles held by the robot's hands through soft ball (connect) equalities,
switchable with ``data.eq_active``.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import mujoco
import numpy as np

from codesign.interfaces import CodesignError, Coupling, Human, Pose, Reference, Task, TaskObject

#: options of co_hold (defaults); sizes in m, mass in kg, angles in rad
DEFAULTS = dict(mass=10.0, length=0.6, width=0.40, height=0.12, shoulder_elevation=0.25, elbow_flexion=1.2,
                hip_flexion=0.0, knee_angle=0.0, ankle_angle=0.06, lumbar_extension=0.0,
                handle_drop=0.04, handles="top", strap_stiffness=4000.0, strap_damping=5.0, grasp="connect",
                grasp_solref=(0.02, 1.0), duration=3.0, trials=1)


@dataclasses.dataclass(frozen=True)
class StaticReference(Reference):
    """A constant pose (all velocities zero), periodic with any period."""
    posture: Pose
    period: float = 1.0
    name: str = "stand_hold"

    def pose(self, t: float) -> Pose:
        return self.posture

    def accelerations(self, t: float) -> dict[str, float]:
        return {k: 0.0 for k in self.posture.joints}


def check_options(task: str, defaults: Mapping[str, Any], options: Mapping[str, Any]) -> dict:
    """``defaults`` updated with ``options``; unknown names and bad box / handle / grasp values are
    one-line errors naming the task."""
    unknown = set(options) - set(defaults)
    if unknown:
        raise CodesignError(f"{task}: unknown option(s) {', '.join(sorted(unknown))} (known: {', '.join(defaults)})")
    o = {**defaults, **options}
    for k in ("mass", "length", "width", "height"):
        if not (isinstance(o[k], (int, float)) and not isinstance(o[k], bool) and np.isfinite(o[k]) and o[k] > 0):
            raise CodesignError(f"{task}: {k} must be a positive number, got {o[k]!r}")
    for k in ("handle_drop", "strap_stiffness", "strap_damping"):
        if not (isinstance(o[k], (int, float)) and not isinstance(o[k], bool) and np.isfinite(o[k])):
            raise CodesignError(f"{task}: {k} must be a number, got {o[k]!r}")
    if o["handles"] not in HANDLES:
        raise CodesignError(f"{task}: handles must be one of {', '.join(HANDLES)}, got {o['handles']!r}")
    if o["grasp"] not in ("connect", "weld", "none"):
        raise CodesignError(f"{task}: grasp must be 'connect', 'weld' or 'none' (the human holds the box "
                            f"alone), got {o['grasp']!r}")
    return o


def _options(options: Mapping[str, Any]) -> dict:
    o = check_options("co_hold", DEFAULTS, options)
    check_trials("co_hold", o["trials"])   # one static reference: accepted for `codesign run --trials`
    return o


def check_trials(task: str, trials) -> int:
    if isinstance(trials, bool) or not isinstance(trials, (int, np.integer)) or trials < 1:
        raise CodesignError(f"{task}: trials must be an integer >= 1, got {trials!r}")
    return int(trials)


#: handle layouts: "top" (bars on the top face at both ends: the human's at the hands' spacing, the
#: robot's 3 cm inside the box's width) or "side" (bars on the side faces, 6 cm from each end, at
#: mid-height: both parties hold the box's width apart)
HANDLES = ("top", "side")


def box_object(o: Mapping[str, Any], hands: Mapping[str, np.ndarray], geometry,
               vel=(0.0, 0.0, 0.0)) -> TaskObject:
    """The box: long axis along the human's forward direction, its human end under the hands
    (``hands``: world positions of hand_r / hand_l), handles ``handle_drop`` below the hands, the
    robot's end ``length`` further on; human hands in strap slings, robot hands by ``grasp``
    equalities.  ``vel``: its velocity at reset (world, m/s)."""
    f, r, up = geometry.forward, geometry.outward["r"], geometry.up
    mid = (hands["hand_r"] + hands["hand_l"]) / 2
    half_span = float(abs((hands["hand_r"] - hands["hand_l"]) @ r)) / 2
    L, W, H = o["length"], o["width"], o["height"]
    yaw = float(np.arctan2(f[1], f[0]))
    quat = (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))   # box x along forward
    # handle sites in the box frame (x forward from the human, y = up x forward = the human's left);
    # the robot faces the human: its right hand is on the human's left
    if o["handles"] == "top":
        hy = min(half_span, W / 2)               # human handles at the hands' spacing
        centre = mid + (L / 2) * f - (o["handle_drop"] + H / 2) * up
        sites = {"human_r": (-L / 2, -hy, H / 2), "human_l": (-L / 2, hy, H / 2),
                 "robot_r": (L / 2, W / 2 - 0.03, H / 2), "robot_l": (L / 2, -(W / 2 - 0.03), H / 2)}
    else:
        x = L / 2 - 0.06
        centre = mid + x * f - o["handle_drop"] * up
        sites = {"human_r": (-x, -W / 2, 0.0), "human_l": (-x, W / 2, 0.0),
                 "robot_r": (x, W / 2, 0.0), "robot_l": (x, -W / 2, 0.0)}
    mass = float(o["mass"])

    def build():
        spec = mujoco.MjSpec()
        b = spec.worldbody.add_body(name="box")
        b.add_freejoint(name="box_free")
        b.add_geom(name="shell", type=mujoco.mjtGeom.mjGEOM_BOX, size=[L / 2, W / 2, H / 2], mass=mass,
                   rgba=[0.75, 0.55, 0.3, 1], contype=0, conaffinity=0)
        for name, pos in sites.items():
            b.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0.04, 0], pos=pos,
                       quat=[np.sqrt(0.5), 0, np.sqrt(0.5), 0], mass=0.0, density=0.0,
                       rgba=[0.2, 0.2, 0.2, 1], contype=0, conaffinity=0)
            b.add_site(name=name, pos=pos, size=[0.008, 0, 0])
        return spec

    k, c = float(o["strap_stiffness"]), float(o["strap_damping"])
    couplings = (
        Coupling("human_r", "human", "hand_r", "human_r", "straps", stiffness=k, damping=c),
        Coupling("human_l", "human", "hand_l", "human_l", "straps", stiffness=k, damping=c),
    )
    if o["grasp"] != "none":
        couplings += (
            Coupling("robot_r", "device", "hand_r", "robot_r", o["grasp"], solref=tuple(o["grasp_solref"])),
            Coupling("robot_l", "device", "hand_l", "robot_l", o["grasp"], solref=tuple(o["grasp_solref"])),
        )
    return TaskObject("box", build, "box", tuple(float(x) for x in centre), quat, tuple(sites), couplings,
                      vel=tuple(float(x) for x in vel))


class CollabTask(Task):
    """What the human-robot box tasks share: their objective and their report figures."""

    def default_objective(self) -> str:
        return "collab_human"          # hand forces, shoulder / L5-S1 moments and box tilt: what human_centric cannot see

    def report_figures(self, episodes, out_dir) -> list[tuple[str, str]]:
        from .figures import collab_figures      # matplotlib: only when a report is drawn
        return collab_figures(episodes, out_dir)


class CoHold(CollabTask):
    name = "co_hold"

    def __init__(self, **options):
        self.o = _options(options)

    def default_duration(self) -> float:
        return float(self.o["duration"])

    def posture(self, human: Human) -> Pose:
        o = self.o
        joints = {f"shoulder_elevation_{s}": o["shoulder_elevation"] for s in "rl"}
        joints.update({f"elbow_flexion_{s}": o["elbow_flexion"] for s in "rl"})
        for j in ("hip_flexion", "knee_angle", "ankle_angle"):
            joints.update({f"{j}_{s}": o[j] for s in "rl"})
        joints["lumbar_extension"] = o["lumbar_extension"]
        joints = {k: v for k, v in joints.items() if k in human.joint_map}
        return Pose(joints=joints, pelvis=dict(human.default_pose().pelvis))

    def references(self, human: Human, options: Mapping[str, Any]) -> list[Reference]:
        if options:
            self.o = _options({**self.o, **options})
        for hand in ("hand_r", "hand_l"):
            if hand not in human.segment_map:
                raise CodesignError(f"co_hold: human '{human.name}' has no canonical segment '{hand}'")
        return [StaticReference(self.posture(human))]

    def hand_positions(self, human: Human) -> dict[str, np.ndarray]:
        """World positions of the human's hands in the holding posture (the human compiled alone)."""
        from codesign.api import compiled_human
        m = compiled_human(human)
        d = mujoco.MjData(m)
        human.set_pose(m, d, self.posture(human))
        mujoco.mj_kinematics(m, d)
        return {h: d.xpos[m.body(human.segment_map[h]).id].copy() for h in ("hand_r", "hand_l")}

    def objects(self, human: Human, geometry) -> list[TaskObject]:
        return [box_object(self.o, self.hand_positions(human), geometry)]
