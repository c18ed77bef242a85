"""Human controller ``support``: the human on an explicit torso support, muscles at a low tone.

Not a walking controller: a bounded spring-damper on the root (the "balance aid", always reported)
holds the pelvis on the reference pelvis trajectory while every muscle gets a constant excitation.
It exists so the device pipeline (straps, PD, records) can be exercised quickly and honestly;
the walking human controller is ``tracking``.
"""
from __future__ import annotations

import mujoco
import numpy as np

from codesign.interfaces import Controller


class TorsoSupport(Controller):
    role = "human"
    name = "support"

    def __init__(self, tone: float = 0.05, kp: float = 4000.0, kd: float = 400.0, kr: float = 400.0,
                 kw: float = 40.0, force_cap: float = 2000.0, moment_cap: float = 400.0, **_):
        self.tone, self.kp, self.kd, self.kr, self.kw = tone, kp, kd, kr, kw
        self.force_cap, self.moment_cap = force_cap, moment_cap
        self._aid = np.zeros(6)

    def reset(self, ctx, data, t0):
        m = ctx.model
        root = m.joint(ctx.human.root_joint)
        self._qa, self._da = root.qposadr[0], root.dofadr[0]
        self._body = root.bodyid[0]
        self._scratch = mujoco.MjData(m)

    def __call__(self, ctx, data, t):
        m = ctx.model
        data.ctrl[ctx.human_actuators] = self.tone
        pose = ctx.reference.pose(t) if ctx.reference is not None else ctx.human.default_pose()
        ctx.human.set_pose(m, self._scratch, pose)
        qa, da = self._qa, self._da
        err = np.zeros(6)
        # position error (world) and orientation error (body frame) of the root, velocity errors
        err[:3] = self._scratch.qpos[qa:qa + 3] - data.qpos[qa:qa + 3]
        mujoco.mju_subQuat(err[3:], self._scratch.qpos[qa + 3:qa + 7], data.qpos[qa + 3:qa + 7])
        derr = self._scratch.qvel[da:da + 6] - data.qvel[da:da + 6]
        f = np.clip(self.kp * err[:3] + self.kd * derr[:3], -self.force_cap, self.force_cap)
        tb = np.clip(self.kr * err[3:] + self.kw * derr[3:], -self.moment_cap, self.moment_cap)
        data.qfrc_applied[da:da + 3] += f
        data.qfrc_applied[da + 3:da + 6] += tb
        rot = data.xmat[self._body].reshape(3, 3)
        self._aid = np.concatenate([f, rot @ tb])

    def aid(self):
        return self._aid.copy()
