"""Human controller ``support``: the human on an explicit torso support, muscles at a low tone.

Not a walking controller: a bounded spring-damper on the root (the "balance aid", always reported)
holds the pelvis on the reference pelvis trajectory while every muscle gets a constant excitation,
and joint springs (``spine_kp``/``spine_kd``) hold the chain from the pelvis to the head on the
reference: at muscle tone alone the upper body folded over the lumbar spine within 1 s (head at
0.54 m, a fall by ``codesign.humankit.fallen``).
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
                 kw: float = 40.0, force_cap: float = 2000.0, moment_cap: float = 400.0,
                 spine_kp: float = 300.0, spine_kd: float = 30.0, **_):
        self.tone, self.kp, self.kd, self.kr, self.kw = tone, kp, kd, kr, kw
        self.spine_kp, self.spine_kd = spine_kp, spine_kd
        self.force_cap, self.moment_cap = force_cap, moment_cap
        self._aid = np.zeros(6)

    def reset(self, ctx, data, t0):
        m = ctx.model
        self._aid = np.zeros(6)          # nothing applied yet: the first recorded sample says so
        root = m.joint(ctx.human.root_joint)
        self._qa, self._da = root.qposadr[0], root.dofadr[0]
        self._body = root.bodyid[0]
        self._scratch = mujoco.MjData(m)
        # hinge/slide DoFs on the chain from the root body to the head (spine and neck)
        head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head")
        chain, b = [], head
        while b > 0 and b != self._body:
            chain.append(b)
            b = m.body_parentid[b]
        human = set(int(v) for v in ctx.human_dofs)
        self._spine = np.array([v for v in range(m.nv) if m.dof_bodyid[v] in chain and v in human
                                and int(m.jnt_type[m.dof_jntid[v]]) in (int(mujoco.mjtJoint.mjJNT_HINGE),
                                                                  int(mujoco.mjtJoint.mjJNT_SLIDE))], int)
        self._spine_q = m.jnt_qposadr[m.dof_jntid[self._spine]]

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
        if self._spine.size:
            sp, sq = self._spine, self._spine_q
            data.qfrc_applied[sp] += (self.spine_kp * (self._scratch.qpos[sq] - data.qpos[sq])
                                      - self.spine_kd * data.qvel[sp])
        rot = data.xmat[self._body].reshape(3, 3)
        self._aid = np.concatenate([f, rot @ tb])

    def aid(self):
        return self._aid.copy()
