"""The decoupled PD law of the paper, per actuated device joint:

    tau = Kpr * q_ref - Kpy * q + Kdr * qd_ref - Kdy * qd

q_ref, qd_ref: the reference human joint angle/velocity at this instant (from the task); q, qd: the
device joint's own angle/velocity.  Kpr = Kpy and Kdr = Kdy is a plain PD tracker; unequal gains let
the optimizer find feed-forward-like assistance.  Four gains per joint type (hip, ankle, elbow),
shared by both sides: 12 control dimensions.  Torque saturates at the actuator's ctrlrange.
"""
from __future__ import annotations

import numpy as np

from codesign.interfaces import MAJOR_JOINTS, Controller, Dimension

JOINT_TYPES = {"hip": (30.0, 3.0), "ankle": (40.0, 3.0), "elbow": (10.0, 1.0)}  # gain bounds: Kp max, Kd max


def _type_of(canonical: str) -> str:
    return canonical.split("_")[0]


class DecoupledPD(Controller):
    role = "device"
    name = "pd"

    def __init__(self, **params):
        self.values = {d.name: d.default for d in self.parameter_space()}
        self.set_parameters(params)

    def parameter_space(self):
        dims = []
        for jt, (kp, kd) in JOINT_TYPES.items():
            # a joint type's gains act only where the device pairs such a joint (no elbow on myolegs)
            needs = tuple(j for j in MAJOR_JOINTS if _type_of(j) == jt)
            # default: a weak, transparent PD (assist gains equal to stiffness gains)
            dims += [Dimension(f"{jt}_Kpr", "N m/rad", 0.0, kp, 0.2 * kp, "control", "reference stiffness gain", needs),
                     Dimension(f"{jt}_Kpy", "N m/rad", 0.0, kp, 0.2 * kp, "control", "joint stiffness gain", needs),
                     Dimension(f"{jt}_Kdr", "N m s/rad", 0.0, kd, 0.2 * kd, "control", "reference damping gain", needs),
                     Dimension(f"{jt}_Kdy", "N m s/rad", 0.0, kd, 0.2 * kd, "control", "joint damping gain", needs)]
        return dims

    def set_parameters(self, values):
        for k, v in values.items():
            if k in self.values:
                self.values[k] = float(v)

    def reset(self, ctx, data, t0):
        m = ctx.model
        self._rows = []
        for p in ctx.pairs:
            if p.actuator is None:
                continue
            jt = _type_of(p.canonical)
            j = m.joint(p.device_joint).id
            a = m.actuator(p.actuator).id
            self._rows.append((p.canonical, m.jnt_qposadr[j], m.jnt_dofadr[j], a, jt))
        self._torque = np.zeros(m.nu)

    def __call__(self, ctx, data, t):
        if not self._rows:
            return
        ref = ctx.reference.pose(t) if ctx.reference is not None else None
        v = self.values
        for canonical, qa, da, a, jt in self._rows:
            sign = ctx.human.joint_sign(canonical)   # device angles follow the human model's sign
            q_ref = sign * ref.joints.get(canonical, 0.0) if ref else data.qpos[qa]
            qd_ref = sign * ref.joint_velocities.get(canonical, 0.0) if ref else 0.0
            tau = (v[f"{jt}_Kpr"] * q_ref - v[f"{jt}_Kpy"] * data.qpos[qa]
                   + v[f"{jt}_Kdr"] * qd_ref - v[f"{jt}_Kdy"] * data.qvel[da])
            data.ctrl[a] = tau


class ZeroTorque(Controller):
    """Device motors off (transparent-device baseline)."""
    role = "device"
    name = "zero"

    def __init__(self, **_):
        pass

    def reset(self, ctx, data, t0):
        pass

    def __call__(self, ctx, data, t):
        data.ctrl[ctx.device_actuators] = 0.0
