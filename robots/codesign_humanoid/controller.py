"""``humanoid_impedance``: a Cartesian impedance controller per hand with gravity compensation and a
feedforward share of the held object's weight, within the joint torque limits.

Per hand h (site ``hand_r`` / ``hand_l``, 3-D position x, Jacobian J over its arm's 7 joints):

    F_h   = K (x_d - x) - D xdot + alpha m g / 2 * up        K = diag(K_xy, K_xy, K_z)
    tau   = sum_h J_h' F_h + tau_g - K_q (q - q_0) - D_q qdot   (then clipped to each ctrlrange)

x_d is where the hand is at reset (on its handle); m is the mass of the task objects in the model
(``ctx.objects``; 0 without objects), so alpha = 1 makes the robot's feedforward carry the whole
weight and alpha = 0.5 half of it; tau_g is MuJoCo's bias force (gravity + Coriolis) on the robot's
DoFs.  A weak joint-space posture term (K_q, D_q, towards the reset pose) holds the arms' null space
and the waist.  The robot's actuators are torque motors (``ctrl`` = N m, see device.py).

x_d is held in the robot's base (pelvis) frame.  On a mobile base (``base="mobile"``) the base
follows by admittance: M_adm v' + D_adm v = F with F the horizontal force the object exerts on the
hands (quasi-static, -sum F_h), so in steady state base velocity = F / D_adm (yaw: I_adm, D_adm_yaw
and F's moment about the base axis); the base starts with the held object's velocity.  D_adm does
nothing on a pedestal.
"""
from __future__ import annotations

from typing import Mapping

import mujoco
import numpy as np

from codesign.interfaces import CodesignError, Controller, Dimension, SimContext

from .device import ARM_JOINTS

DEFAULTS = dict(K_xy=400.0, K_z=800.0, D=40.0, alpha=0.5, D_adm=60.0, D_adm_yaw=20.0, M_adm=20.0, I_adm=2.0,
                K_q=5.0, D_q=1.0, K_waist=300.0, D_waist=20.0)
BOUNDS = {"K_xy": (50.0, 2000.0, "N/m"), "K_z": (50.0, 3000.0, "N/m"), "D": (5.0, 200.0, "N s/m"),
          "alpha": (0.0, 1.0, "1"), "D_adm": (10.0, 300.0, "N s/m")}


class HumanoidImpedance(Controller):
    role = "device"
    name = "humanoid_impedance"

    def __init__(self, **options):
        unknown = set(options) - set(DEFAULTS)
        if unknown:
            raise CodesignError(f"humanoid_impedance: unknown option(s) {', '.join(sorted(unknown))}")
        self.p = {**DEFAULTS, **{k: float(v) for k, v in options.items()}}
        self._extras: dict[str, np.ndarray] = {}

    def parameter_space(self):
        return tuple(Dimension(k, u, lo, hi, self.p[k], "control") for k, (lo, hi, u) in BOUNDS.items())

    def set_parameters(self, values: Mapping[str, float]) -> None:
        self.p.update({k: float(v) for k, v in values.items() if k in BOUNDS})

    def reset(self, ctx: SimContext, data, t0: float) -> None:
        m, pre = ctx.model, ctx.device_prefix
        self.m = m
        self.hands = []
        for hand, side in (("hand_r", "right"), ("hand_l", "left")):
            site = m.site(pre + ctx.device.hand_sites()[hand]).id
            dofs = np.array([m.jnt_dofadr[m.joint(f"{pre}{side}_{j}_joint").id] for j in ARM_JOINTS])
            self.hands.append((hand, site, dofs, data.site_xpos[site].copy()))
        # mobile base (device.py, base="mobile"): velocity servos on base_x, base_y, base_yaw
        names = [m.actuator(a).name for a in ctx.device_actuators]
        self.base_acts = np.array([a for a, n in zip(ctx.device_actuators, names) if n.startswith(pre + "base_")], int)
        base_dofs = {m.jnt_dofadr[m.actuator_trnid[a, 0]] for a in self.base_acts}
        pelvis = m.body(pre + "pelvis").id
        self.pelvis = pelvis
        self.frame0 = data.xmat[pelvis].reshape(3, 3).copy()   # the base joints' axes (world)
        rp, pp = data.xmat[pelvis].reshape(3, 3), data.xpos[pelvis]
        self.hands = [(h, s_, d, rp.T @ (x - pp)) for h, s_, d, x in self.hands]   # x_d in the base frame
        self.dofs = np.array([d for d in ctx.device_dofs if d not in base_dofs], int)
        if base_dofs and ctx.objects:   # a mobile base starts moving with the object it holds
            j = m.body_jntadr[m.body(next(iter(ctx.objects.values()))[1]).id]
            v = self.frame0.T @ data.qvel[m.jnt_dofadr[j]:m.jnt_dofadr[j] + 3]
            for a, vel in zip(self.base_acts[:2], v[:2]):
                data.qvel[m.jnt_dofadr[m.actuator_trnid[a, 0]]] = vel
        self.v_base = np.array([data.qvel[m.jnt_dofadr[m.actuator_trnid[a, 0]]] for a in self.base_acts])
        self.dt = float(m.opt.timestep)
        self.qadr = m.jnt_qposadr[m.dof_jntid[self.dofs]]
        self.q0 = data.qpos[self.qadr].copy()
        waist = {m.jnt_dofadr[j] for j in range(m.njnt) if m.joint(j).name.startswith(pre + "waist_")}
        self.is_waist = np.array([d in waist for d in self.dofs])
        self.acts = np.array([a for a in ctx.device_actuators if a not in set(self.base_acts)], int)
        # actuator -> position of its joint's DoF in self.dofs (torque motors on hinges)
        col = {d: i for i, d in enumerate(self.dofs)}
        self.act_col = np.array([col[m.jnt_dofadr[m.actuator_trnid[a, 0]]] for a in self.acts])
        self.lo, self.hi = m.actuator_ctrlrange[self.acts, 0], m.actuator_ctrlrange[self.acts, 1]
        self.mass = float(sum(m.body_subtreemass[m.body(body).id] for _, body in ctx.objects.values()))
        self.g = float(-m.opt.gravity[2])
        self.jac = np.zeros((3, m.nv))
        self._extras = {}

    def __call__(self, ctx: SimContext, data, t: float) -> None:
        p, m = self.p, self.m
        K = np.array([p["K_xy"], p["K_xy"], p["K_z"]])
        tau = data.qfrc_bias[self.dofs].copy()                 # gravity + Coriolis of the robot
        qd = data.qvel[self.dofs]
        q = data.qpos[self.qadr]
        kq = np.where(self.is_waist, p["K_waist"], p["K_q"])
        dq = np.where(self.is_waist, p["D_waist"], p["D_q"])
        tau += -kq * (q - self.q0) - dq * qd
        ff = np.array([0.0, 0.0, p["alpha"] * self.mass * self.g / 2])
        col = {d: i for i, d in enumerate(self.dofs)}
        rp, pp = data.xmat[self.pelvis].reshape(3, 3), data.xpos[self.pelvis]
        f_ext, m_ext = np.zeros(3), 0.0
        for k, (hand, site, dofs, xd_local) in enumerate(self.hands):
            xd = pp + rp @ xd_local
            mujoco.mj_jacSite(m, data, self.jac, None, site)
            J = self.jac[:, dofs]
            xdot = J @ data.qvel[dofs]
            F = K * (xd - data.site_xpos[site]) - p["D"] * xdot + ff
            tau[[col[d] for d in dofs]] += J.T @ F
            f_ext -= F                      # quasi-static: the object pushes the hand with -F
            m_ext += np.cross(data.site_xpos[site] - pp, -F)[2]
            self._extras[f"{hand}_force_cmd"] = F
            self._extras[f"{hand}_error"] = xd - data.site_xpos[site]
        u = tau[self.act_col]
        self._extras["saturated"] = np.array(float(np.sum((u <= self.lo) | (u >= self.hi))))
        data.ctrl[self.acts] = np.clip(u, self.lo, self.hi)
        if len(self.base_acts):   # admittance: base velocity = horizontal hand force / D_adm
            # M v' + D_adm v = F (first order: steady state v = F / D_adm, and a base already
            # moving keeps its momentum instead of braking at once)
            f = self.frame0.T @ np.r_[f_ext[:2], 0.0]
            rhs = np.array([f[0], f[1], m_ext]) - np.array([p["D_adm"], p["D_adm"], p["D_adm_yaw"]]) * self.v_base
            self.v_base = self.v_base + self.dt * rhs / np.array([p["M_adm"], p["M_adm"], p["I_adm"]])
            lo, hi = m.actuator_ctrlrange[self.base_acts].T
            self.v_base = np.clip(self.v_base, lo, hi)
            data.ctrl[self.base_acts] = self.v_base
            self._extras["base_velocity_cmd"] = self.v_base.copy()

    def extras(self):
        return dict(self._extras)
