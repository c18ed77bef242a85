"""Musculoskeletal walking as an MDP, and a vectorized rsl-rl environment over N MuJoCo copies.

MDP (one control step = ``frame_skip`` = 5 physics steps of 2 ms: 100 Hz):

* actions: one value per synergy group (or per muscle); excitation ``u = clip((a + 1) / 2, 0, 1)``,
  written to every muscle of the group and held over the control step.
* observations (:class:`Observer`, shared with the frozen ``policy`` controller so both build them
  from the same code): pelvis height, gravity / linear / angular velocity in the pelvis frame, every
  human hinge/slide qpos and qvel, per muscle activation, normalised length, velocity and force, key
  body positions (feet, shanks, torso, hands) in the pelvis frame, and the reference: tracked-joint
  errors ``q_ref(t + o) - q`` for each offset ``o`` in ``ref_offsets`` (0, 0.02, 0.1 s), joint
  velocity errors, key-body position errors, pelvis velocity / height targets and the phase.
* reward: ``w_joint exp(-k_joint mean e_q^2) + w_vel exp(-k_vel mean e_qd^2) + w_body exp(-k_body mean
  |e_body|^2) + w_root exp(-k_height e_z^2 - k_speed |e_v|^2) - w_energy mean(u^2) + w_alive``.
* episodes start at a random phase of a random reference with small joint angle / velocity noise and
  end early when the pelvis falls below ``min_pelvis_fraction`` of the reference height or a tracked
  joint deviates more than ``max_joint_error`` rad; time limit ``episode_s``.
* random transient pushes: at each control step, with probability ``push_prob``, a horizontal force
  of ``push_force`` N (random direction, magnitude uniform in [push_min_fraction, 1] of the max) on the
  pelvis or torso for a duration uniform in ``push_duration`` s.

Reference quantities that need the model (key-body positions at the reference pose, the reference
qpos of tracked joints in model coordinates) are tabulated once per reference on a grid over one
period (``human.set_pose`` on the human alone) and interpolated linearly in phase.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Sequence

import mujoco
import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from ..errors import CodesignError
from ..interfaces import MAJOR_JOINTS, Pose, SimContext
from ..sim.compose import Composition, compiled_human
from ..sim.stepper import Stepper
from .synergy import SynergyMap

_SCALAR = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
KEY_SEGMENTS = ("torso", "tibia_r", "tibia_l", "calcn_r", "calcn_l", "radius_r", "radius_l")


@dataclasses.dataclass
class EnvConfig:
    frame_skip: int = 5
    episode_s: float = 5.0
    ref_offsets: tuple[float, ...] = (0.0, 0.02, 0.1)
    table_points: int = 80
    # reward
    w_joint: float = 1.0
    k_joint: float = 5.0
    w_vel: float = 0.2
    k_vel: float = 0.05
    w_body: float = 1.0
    k_body: float = 40.0
    w_root: float = 0.5
    k_height: float = 50.0
    k_speed: float = 1.0
    w_energy: float = 1.0
    w_alive: float = 1.0
    # episodes
    joint_noise: float = 0.03
    velocity_noise: float = 0.1
    min_pelvis_fraction: float = 0.75
    max_joint_error: float = 1.0
    # pushes
    push_prob: float = 0.002
    push_force: float = 100.0
    push_min_fraction: float = 0.3
    push_duration: tuple[float, float] = (0.1, 0.2)

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, obj: dict | None) -> "EnvConfig":
        obj = dict(obj or {})
        known = {f.name for f in dataclasses.fields(cls)}
        out = cls(**{k: v for k, v in obj.items() if k in known})
        out.ref_offsets = tuple(out.ref_offsets)
        out.push_duration = tuple(out.push_duration)
        return out


def excitation(actions: np.ndarray) -> np.ndarray:
    """Policy output -> excitation in [0, 1]."""
    return np.clip(0.5 * (np.asarray(actions, float) + 1.0), 0.0, 1.0)


class RefTable:
    """One reference tabulated over a period for a particular set of joints and key bodies."""

    def __init__(self, human, reference, tracked: Sequence[str], key_segments: Sequence[str], n: int = 80):
        m = compiled_human(human)
        d = mujoco.MjData(m)
        self.period = float(reference.period)
        self.n = n
        jq = [m.jnt_qposadr[m.joint(human.joint_map[c]).id] for c in tracked]
        jd = [m.jnt_dofadr[m.joint(human.joint_map[c]).id] for c in tracked]
        pelvis = m.body(human.segment_map["pelvis"]).id
        keys = [m.body(human.segment_map[s]).id for s in key_segments]
        root_dof = m.jnt_dofadr[m.joint(human.root_joint).id]
        self.q = np.zeros((n, len(tracked)))
        self.qd = np.zeros((n, len(tracked)))
        self.body = np.zeros((n, len(keys), 3))
        self.height = np.zeros(n)
        self.vel = np.zeros((n, 3))       # pelvis linear velocity in the pelvis frame
        for k in range(n):
            t = k * self.period / n
            human.set_pose(m, d, reference.pose(t))
            self.q[k] = d.qpos[jq]
            self.qd[k] = d.qvel[jd]
            rp, xp = d.xmat[pelvis].reshape(3, 3), d.xpos[pelvis]
            self.body[k] = (d.xpos[keys] - xp) @ rp
            self.height[k] = xp[2]
            self.vel[k] = rp.T @ d.qvel[root_dof:root_dof + 3]

    def at(self, t: float):
        """(q, qd, body, height, vel, phase) at reference time t (linear interpolation)."""
        ph = (t / self.period) % 1.0
        f = ph * self.n
        i0 = int(f) % self.n
        i1 = (i0 + 1) % self.n
        w = f - int(f)
        lerp = lambda a: (1.0 - w) * a[i0] + w * a[i1]
        return lerp(self.q), lerp(self.qd), lerp(self.body), float(lerp(self.height)), lerp(self.vel), ph

    def q_at(self, t: float) -> np.ndarray:
        f = ((t / self.period) % 1.0) * self.n
        i0 = int(f) % self.n
        w = f - int(f)
        return (1.0 - w) * self.q[i0] + w * self.q[(i0 + 1) % self.n]


class Observer:
    """Observations, reward and termination from (ctx, data, reference table, t).

    Works on any composed model (a device attached or not): it only reads the human's joints, bodies
    and muscles through ``ctx``, by name."""

    def __init__(self, ctx: SimContext, cfg: EnvConfig):
        m, h = ctx.model, ctx.human
        self.ctx, self.cfg, self.model = ctx, cfg, m
        self.tracked = [c for c in MAJOR_JOINTS if c in ctx.human_joints]
        self.jq = np.array([m.jnt_qposadr[ctx.human_joints[c]] for c in self.tracked], int)
        self.jd = np.array([m.jnt_dofadr[ctx.human_joints[c]] for c in self.tracked], int)
        root = m.joint(h.root_joint).id
        self.root_qpos = m.jnt_qposadr[root]
        self.root_dof = m.jnt_dofadr[root]
        dofs = set(int(v) for v in ctx.human_dofs)
        scal = [j for j in range(m.njnt) if int(m.jnt_type[j]) in _SCALAR and int(m.jnt_dofadr[j]) in dofs]
        self.sq = np.array([m.jnt_qposadr[j] for j in scal], int)
        self.sd = np.array([m.jnt_dofadr[j] for j in scal], int)
        self.muscles = np.asarray(ctx.human_actuators, int)
        self.muscle_names = [m.actuator(a).name for a in self.muscles]
        self.act_adr = m.actuator_actadr[self.muscles]
        lr = m.actuator_lengthrange[self.muscles]
        self.l0 = lr[:, 0]
        self.lspan = np.maximum(lr[:, 1] - lr[:, 0], 1e-3)
        f0 = np.abs(m.actuator_gainprm[self.muscles, 2])
        self.f0 = np.where(f0 > 1e-6, f0, 1000.0)
        self.pelvis = m.body(h.segment_map["pelvis"]).id
        self.key_segments = [s for s in KEY_SEGMENTS if s in h.segment_map and s != "pelvis"
                             and self._in_human(m, m.body(h.segment_map[s]).id, ctx)]
        self.keys = np.array([m.body(h.segment_map[s]).id for s in self.key_segments], int)
        self.push_bodies = [m.body(h.segment_map[s]).id for s in ("pelvis", "torso") if s in h.segment_map]
        self._tables: dict[int, RefTable] = {}
        self.obs_dim = self.observation_size()

    @staticmethod
    def _in_human(m, b, ctx) -> bool:
        root_body = m.jnt_bodyid[m.joint(ctx.human.root_joint).id]
        while b > 0:
            if b == root_body:
                return True
            b = m.body_parentid[b]
        return False

    def table(self, reference) -> RefTable:
        key = id(reference)
        if key not in self._tables:
            missing = [c for c in self.tracked if c not in reference.pose(0.0).joints]
            if missing:
                raise CodesignError(f"reference does not drive joint(s) {', '.join(missing)}")
            self._tables[key] = RefTable(self.ctx.human, reference, self.tracked, self.key_segments,
                                         self.cfg.table_points)
            self._tables[key]._ref = reference      # keep alive so id() stays unique
        return self._tables[key]

    def observation_size(self) -> int:
        """Length of :meth:`observe`'s vector: pelvis height, gravity, linear and angular velocity;
        scalar joint positions and velocities; activation, length, velocity and force per muscle; key
        bodies; tracked-joint errors per offset, their velocity errors, key-body errors, pelvis velocity
        and height targets, the phase's sine and cosine."""
        nt, nk, nm = len(self.tracked), len(self.keys), len(self.muscles)
        return 1 + 3 + 3 + 3 + len(self.sq) + len(self.sd) + 4 * nm + 3 * nk \
            + nt * len(self.cfg.ref_offsets) + nt + 3 * nk + 3 + 1 + 2

    # -- observation --------------------------------------------------------------------------
    def observe(self, data, table: RefTable, t: float) -> np.ndarray:
        rp = data.xmat[self.pelvis].reshape(3, 3)
        xp = data.xpos[self.pelvis]
        rd = self.root_dof
        q, qd = data.qpos[self.jq], data.qvel[self.jd]
        rq, rqd, rbody, rh, rvel, ph = table.at(t)
        body = (data.xpos[self.keys] - xp) @ rp
        m_idx = self.muscles
        parts = [
            [xp[2]], -rp[2],                                   # height, gravity in pelvis frame
            rp.T @ data.qvel[rd:rd + 3], np.clip(0.2 * data.qvel[rd + 3:rd + 6], -10, 10),
            data.qpos[self.sq], np.clip(0.1 * data.qvel[self.sd], -10, 10),
            data.act[self.act_adr],
            (data.actuator_length[m_idx] - self.l0) / self.lspan,
            np.clip(data.actuator_velocity[m_idx] / self.lspan * 0.1, -10, 10),
            -data.actuator_force[m_idx] / self.f0,
            body.ravel(),
        ]
        for o in self.cfg.ref_offsets:
            parts.append(table.q_at(t + o) - q)
        parts += [np.clip(0.1 * (rqd - qd), -10, 10), (rbody - body).ravel(), rvel, [rh - xp[2]],
                  [math.sin(2 * math.pi * ph), math.cos(2 * math.pi * ph)]]
        out = np.concatenate([np.asarray(p, float).ravel() for p in parts])
        return np.nan_to_num(out, nan=0.0, posinf=10.0, neginf=-10.0)

    # -- reward / termination -----------------------------------------------------------------
    def reward(self, data, table: RefTable, t: float, u: np.ndarray) -> tuple[float, dict, bool]:
        """(reward, terms, terminated) at reference time t after the step."""
        c = self.cfg
        rp = data.xmat[self.pelvis].reshape(3, 3)
        xp = data.xpos[self.pelvis]
        rq, rqd, rbody, rh, rvel, _ = table.at(t)
        eq = rq - data.qpos[self.jq]
        eqd = rqd - data.qvel[self.jd]
        body = (data.xpos[self.keys] - xp) @ rp
        eb = ((rbody - body) ** 2).sum(axis=1).mean() if len(self.keys) else 0.0
        v = rp.T @ data.qvel[self.root_dof:self.root_dof + 3]
        terms = {
            "joint": c.w_joint * math.exp(-c.k_joint * float(np.mean(eq ** 2))),
            "vel": c.w_vel * math.exp(-c.k_vel * float(np.mean(eqd ** 2))),
            "body": c.w_body * math.exp(-c.k_body * float(eb)),
            "root": c.w_root * math.exp(-c.k_height * (rh - xp[2]) ** 2 - c.k_speed * float(np.sum((rvel - v) ** 2))),
            "energy": -c.w_energy * float(np.mean(u ** 2)),
            "alive": c.w_alive,
        }
        terminated = bool(xp[2] < c.min_pelvis_fraction * rh or np.max(np.abs(eq)) > c.max_joint_error)
        r = sum(terms.values())
        if not np.isfinite(r):
            return 0.0, {k: 0.0 for k in terms}, True
        return float(r), terms, terminated


class HeldExcitation:
    """Before-step hook: the policy's excitation, held over the control step."""

    def __init__(self, muscles: np.ndarray):
        self.muscles = muscles
        self.u = np.zeros(len(muscles))

    def __call__(self, ctx, data, t: float) -> None:
        data.ctrl[self.muscles] = self.u


class RandomPushes:
    """Before-step hook: random transient pushes (``EnvConfig.push_*``).  ``draw`` at each control
    step may start one on the pelvis or torso; it lasts a whole number of physics steps."""

    def __init__(self, cfg: "EnvConfig", bodies: Sequence[int], timestep: float, rng: np.random.Generator):
        self.cfg, self.bodies, self.timestep, self.rng = cfg, list(bodies), timestep, rng
        self.left, self.body, self.vec = 0, 0, np.zeros(3)

    def clear(self) -> None:
        self.left = 0

    def draw(self) -> None:
        c = self.cfg
        if self.left <= 0 and c.push_prob > 0 and bool(self.rng.random() < c.push_prob):
            ang = self.rng.uniform(0, 2 * np.pi)
            mag = c.push_force * self.rng.uniform(c.push_min_fraction, 1.0)
            self.vec = mag * np.array([np.cos(ang), np.sin(ang), 0.0])
            self.body = self.bodies[int(self.rng.integers(len(self.bodies)))]
            self.left = int(round(self.rng.uniform(*c.push_duration) / self.timestep))

    def __call__(self, ctx, data, t: float) -> None:
        if self.left > 0:
            data.xfrc_applied[self.body, :3] = self.vec
            self.left -= 1


class MuscleWalkEnv(VecEnv):
    """N MuJoCo copies of one human stepped in-process, as an rsl-rl ``VecEnv``.

    Observations are a TensorDict ``{"policy": (N, obs_dim)}`` on ``device``; ``step`` returns
    ``obs, rewards, dones, extras`` with ``extras["time_outs"]`` and per-step reward terms under
    ``extras["log"]``.  Finished episodes' returns/lengths are kept in ``episode_stats`` as
    ``(global_step, return, length)``."""

    def __init__(self, human, references: Sequence, num_envs: int, synergy=None, cfg: EnvConfig | None = None,
                 torch_device: str = "cpu", seed: int = 0, robot=None, interface=None,
                 robot_controller: Callable[[], Any] | None = None, structure: dict | None = None):
        """``robot`` / ``interface``: a device plugin worn through an interface plugin (as ``Setup``
        composes them); ``robot_controller``: a factory of the device's controller, one instance per
        copy (controllers keep state), called every physics step before the muscles' excitation."""
        if not references:
            raise CodesignError("the environment needs at least one reference motion")
        if robot_controller is not None and robot is None:
            raise CodesignError("a device controller needs a device (robot=...)")
        self.torch = torch
        self.cfg = cfg or EnvConfig()
        self.human, self.references = human, list(references)
        self.comp = Composition(human, robot, interface, structure=structure, reference=self.references[0])
        self.model = self.comp.model
        self.ctx = self.comp.ctx
        self.observer = Observer(self.ctx, self.cfg)
        self.tables = [self.observer.table(r) for r in self.references]
        muscles = self.observer.muscle_names
        self.synergy = synergy if synergy is not None else SynergyMap.identity(muscles)
        self.labels = self.synergy.reorder(muscles)
        self.num_envs = int(num_envs)
        self.num_actions = int(self.synergy.groups)
        self.dt = self.model.opt.timestep * self.cfg.frame_skip
        self.max_episode_length = int(round(self.cfg.episode_s / self.dt))
        self.device = torch_device
        self.seed = int(seed)
        self.rng = np.random.default_rng(seed)
        self.datas = [mujoco.MjData(self.model) for _ in range(self.num_envs)]
        # one step path per copy (codesign.sim.stepper): pushes, the device's controller, the muscles
        muscles = self.observer.muscles
        self.held = [HeldExcitation(muscles) for _ in range(self.num_envs)]
        self.pushes = [RandomPushes(self.cfg, self.observer.push_bodies, self.model.opt.timestep, self.rng)
                       for _ in range(self.num_envs)]
        self.robot_ctrls = [robot_controller() if robot_controller is not None else None
                            for _ in range(self.num_envs)]
        self.steppers = [Stepper(self.comp, [self.pushes[i], self.robot_ctrls[i], self.held[i]])
                         for i in range(self.num_envs)]
        self.ref_idx = np.zeros(self.num_envs, int)
        self.t = np.zeros(self.num_envs)
        self._ep_len = np.zeros(self.num_envs, int)
        self.ep_return = np.zeros(self.num_envs)
        self.global_step = 0
        self.episode_stats: list[tuple[int, float, int]] = []
        self._obs = np.zeros((self.num_envs, self.observer.obs_dim), np.float32)
        for i in range(self.num_envs):
            self._reset_env(i)

    # -- VecEnv attributes ----------------------------------------------------------------------
    @property
    def episode_length_buf(self):
        return self.torch.as_tensor(self._ep_len, device=self.device)

    @episode_length_buf.setter
    def episode_length_buf(self, value):
        self._ep_len = self.torch.as_tensor(value).cpu().numpy().astype(int).copy()

    @property
    def num_obs(self) -> int:
        return self.observer.obs_dim

    # -- episodes -------------------------------------------------------------------------------
    def _reset_env(self, i: int) -> None:
        c, d = self.cfg, self.datas[i]
        k = int(self.rng.integers(len(self.references)))
        ref = self.references[k]
        t0 = float(self.rng.uniform(0.0, ref.period))
        pose = ref.pose(t0)
        joints = {n: v + self.rng.normal(0.0, c.joint_noise) for n, v in pose.joints.items()}
        vels = {n: v + self.rng.normal(0.0, c.velocity_noise) for n, v in pose.joint_velocities.items()}
        self.comp.reset(d, Pose(joints=joints, pelvis=pose.pelvis, joint_velocities=vels,
                                pelvis_velocities=pose.pelvis_velocities))
        if self.robot_ctrls[i] is not None:
            self.robot_ctrls[i].reset(self.ctx, d, t0)
        self.ref_idx[i], self.t[i] = k, t0
        self._ep_len[i] = 0
        self.ep_return[i] = 0.0
        self.pushes[i].clear()
        self._obs[i] = self.observer.observe(d, self.tables[k], t0)

    def reset(self):
        for i in range(self.num_envs):
            self._reset_env(i)
        return self.get_observations()

    def get_observations(self):
        obs = self.torch.from_numpy(self._obs.copy()).to(self.device)
        return TensorDict({"policy": obs}, batch_size=[self.num_envs], device=self.device)

    # -- stepping -------------------------------------------------------------------------------
    def step_numpy(self, actions: np.ndarray):
        """Step every env with (N, num_actions) actions; numpy (obs, rewards, dones, timeouts, terms)."""
        m, c = self.model, self.cfg
        u_all = excitation(actions)[:, self.labels]
        rewards = np.zeros(self.num_envs, np.float32)
        dones = np.zeros(self.num_envs, bool)
        timeouts = np.zeros(self.num_envs, bool)
        term_sums: dict[str, float] = {}
        dt = m.opt.timestep
        for i, d in enumerate(self.datas):
            u = u_all[i]
            self.held[i].u = u
            self.pushes[i].draw()
            bad = False
            for k in range(c.frame_skip):
                if self.steppers[i].step(d, self.t[i] + k * dt):
                    bad = True
                    break
            self.t[i] += self.dt
            self._ep_len[i] += 1
            table = self.tables[self.ref_idx[i]]
            if bad:
                r, terms, term = 0.0, {}, True
            else:
                r, terms, term = self.observer.reward(d, table, self.t[i], u)
            for k, v in terms.items():
                term_sums[k] = term_sums.get(k, 0.0) + v
            rewards[i] = r
            self.ep_return[i] += r
            timeout = self._ep_len[i] >= self.max_episode_length
            if term or timeout:
                dones[i] = True
                timeouts[i] = timeout and not term
                self.episode_stats.append((self.global_step, float(self.ep_return[i]), int(self._ep_len[i])))
                self._reset_env(i)
            else:
                self._obs[i] = self.observer.observe(d, table, self.t[i])
        self.global_step += 1
        terms = {k: v / self.num_envs for k, v in term_sums.items()}
        return self._obs, rewards, dones, timeouts, terms

    def step(self, actions):
        torch = self.torch
        a = actions.detach().to("cpu", torch.float64).numpy()
        obs, rewards, dones, timeouts, terms = self.step_numpy(a)
        dev = self.device
        extras: dict[str, Any] = {"time_outs": torch.from_numpy(timeouts).to(dev),
                                  "log": {f"Reward/{k}": v for k, v in terms.items()}}
        return (self.get_observations(), torch.from_numpy(rewards).to(dev),
                torch.from_numpy(dones.astype(np.int64)).to(dev), extras)

    def close(self) -> None:
        pass
