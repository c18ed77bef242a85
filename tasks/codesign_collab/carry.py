"""``co_carry``: the human walks a gait carrying the box with the robot, whose mobile base follows.

The gait comes from another registered task (``gait_task``, default ``walk``: the built-in gait),
asked through the registry for its public ``references(human, options)``: this plugin composes the
walk task's contract instead of importing its package, so any gait task (or an OpenSim file given
to ``walk`` as ``reference``) works the same way.  On top of each gait reference the arms hold a
carrying posture (:class:`CarryReference`: shoulder elevation and elbow flexion fixed, velocities and
accelerations 0; every other coordinate is the gait's).

The box and its couplings are co_hold's (:func:`codesign_collab.task.box_object`), placed under the
hands of the reference pose at t = 0 and started at the hands' velocity.  Episodes therefore start
at reference time 0 (``codesign run``'s evaluations and the report's episodes do); a start at
another time finds the human away from the box.  The robot needs ``base: "mobile"``
(``--device-options '{"base": "mobile"}'``, refused otherwise): its base follows by admittance.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import mujoco
import numpy as np

from codesign import registry
from codesign.interfaces import CodesignError, Human, Pose, Reference, Task, TaskObject

from .task import DEFAULTS as HOLD_DEFAULTS
from .task import CollabTask, box_object, check_options, check_trials

#: options of co_carry (defaults); sizes in m, mass in kg, angles in rad
DEFAULTS = dict({k: HOLD_DEFAULTS[k] for k in ("mass", "length", "width", "height", "shoulder_elevation",
                                               "elbow_flexion", "handle_drop", "handles", "strap_stiffness",
                                               "strap_damping", "grasp", "grasp_solref")},
                cycles=3.0, trials=1, reference=None, gait_task="walk", gait_options={})
ARM_JOINTS = ("shoulder_elevation", "elbow_flexion")


@dataclasses.dataclass(frozen=True, eq=False)
class CarryReference(Reference):
    """``gait`` with the arm joints in ``arms`` held (angle fixed, velocity and acceleration 0)."""
    gait: Reference
    arms: Mapping[str, float]
    period: float
    phase: float = 0.0
    name: str = "carry"

    @classmethod
    def over(cls, gait: Reference, arms: Mapping[str, float]) -> "CarryReference":
        return cls(gait=gait, arms=dict(arms), period=float(gait.period), phase=float(gait.phase),
                   name=f"carry {getattr(gait, 'name', 'gait')}")

    def pose(self, t: float) -> Pose:
        p = self.gait.pose(t)
        return Pose(joints={**p.joints, **self.arms}, pelvis=p.pelvis,
                    joint_velocities={**p.joint_velocities, **dict.fromkeys(self.arms, 0.0)},
                    pelvis_velocities=p.pelvis_velocities)

    def accelerations(self, t: float) -> dict[str, float]:
        return {**self.gait.accelerations(t), **dict.fromkeys(self.arms, 0.0)}


def _options(options: Mapping[str, Any]) -> dict:
    o = check_options("co_carry", DEFAULTS, options)
    check_trials("co_carry", o["trials"])
    c = o["cycles"]
    if isinstance(c, bool) or not isinstance(c, (int, float)) or not (np.isfinite(c) and c > 0):
        raise CodesignError(f"co_carry: cycles must be a positive number, got {c!r}")
    if not isinstance(o["gait_options"], Mapping):
        raise CodesignError(f"co_carry: gait_options must be an object of the gait task's options, "
                            f"got {o['gait_options']!r}")
    for k in ARM_JOINTS:
        if isinstance(o[k], bool) or not isinstance(o[k], (int, float)) or not np.isfinite(o[k]):
            raise CodesignError(f"co_carry: {k} must be a number (rad), got {o[k]!r}")
    return o


class CoCarry(CollabTask):
    name = "co_carry"

    def __init__(self, **options):
        self.o = _options(options)
        self._refs: list[CarryReference] | None = None

    def _gait_task(self) -> Task:
        o = self.o
        if o["gait_task"] == self.name:
            raise CodesignError("co_carry: gait_task cannot be co_carry itself")
        opts = {**o["gait_options"], "trials": o["trials"]}
        if o["reference"] is not None:
            opts["reference"] = o["reference"]
        return registry.create("tasks", o["gait_task"], **opts)

    def arms(self, human: Human) -> dict[str, float]:
        out = {f"{j}_{s}": float(self.o[j]) for j in ARM_JOINTS for s in "rl"}
        return {k: v for k, v in out.items() if k in human.joint_map}

    def references(self, human: Human, options: Mapping[str, Any] | None = None) -> list[Reference]:
        if options:
            self.o = _options({**self.o, **options})
        for hand in ("hand_r", "hand_l"):
            if hand not in human.segment_map:
                raise CodesignError(f"co_carry: human '{human.name}' has no canonical segment '{hand}'")
        gait = self._gait_task().references(human, {})
        if not gait:
            raise CodesignError(f"co_carry: gait task '{self.o['gait_task']}' produced no reference")
        arms = self.arms(human)
        self._refs = [CarryReference.over(g, arms) for g in gait]
        return list(self._refs)

    def default_duration(self) -> float:
        period = self._refs[0].period if self._refs else None
        if period is None:   # before references(): the gait task's own default is 2 cycles
            return float(self.o["cycles"]) * self._gait_task().default_duration() / 2.0
        return float(self.o["cycles"]) * period

    def hands_at_start(self, human: Human) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """World positions of the hands at reference time 0 (the first variant) and their mean
        velocity (finite difference over 1 ms), on the human compiled alone."""
        from codesign.api import compiled_human
        ref = (self._refs or self.references(human))[0]
        m = compiled_human(human)
        d = mujoco.MjData(m)
        pos = []
        for t in (0.0, 1e-3):
            human.set_pose(m, d, ref.pose(t))
            mujoco.mj_kinematics(m, d)
            pos.append({h: d.xpos[m.body(human.segment_map[h]).id].copy() for h in ("hand_r", "hand_l")})
        vel = np.mean([(pos[1][h] - pos[0][h]) / 1e-3 for h in pos[0]], axis=0)
        return pos[0], vel

    def objects(self, human: Human, geometry) -> list[TaskObject]:
        hands, vel = self.hands_at_start(human)
        return [box_object(self.o, hands, geometry, vel=vel)]
