"""The episode loop (its physics step is ``stepper.Stepper``'s, the one step path), and the recorder
of everything the paper measures.

Per recorded step (every ``record_every`` physics steps): human joint angles/velocities and the
reference, device joint angles/velocities/torques, muscle activations and forces, strap tensions,
world axes/anchors of paired human/device joints, ground reaction force per foot, the balance aid,
joint loads at hip/knee/ankle (intersegmental, and a joint contact estimate with the muscle forces
that cross each joint), root position and velocity.  Keys, shapes and units: codesign.sim.record.
"""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Callable, Mapping

import mujoco
import numpy as np

from .compose import Composition, coupling_forces
from .stepper import Stepper
from ..errors import CodesignError
from ..humankit import fallen, subtree_bodies
from ..interfaces import Controller, Pose

_LIMIT_JOINT = int(mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)
LOAD_JOINTS = {"hip": "hip_flexion", "knee": "knee_angle", "ankle": "ankle_angle"}
#: upper-body load joints (docs/joint-loads.md), recorded as ``upper_joint_load`` /
#: ``upper_joint_contact_load`` (rows named by meta ``upper_load_joints``), so that ``joint_load`` keeps
#: its rows: shoulder (the glenohumeral elevation joint: the arm below it), elbow (the forearm and
#: hand) per side, then ``lumbar`` (L5/S1: lumbar_extension's joint, the whole trunk above it)
UPPER_LOAD_JOINTS = {"shoulder": "shoulder_elevation", "elbow": "elbow_flexion"}
LUMBAR_LOAD_JOINT = "lumbar_extension"


@dataclasses.dataclass
class Push:
    """External force on a human segment: ``force`` (world N) from ``start`` for ``duration`` s."""
    segment: str
    force: tuple[float, float, float]
    start: float
    duration: float



def muscle_meta(m: mujoco.MjModel, muscles, masses: Mapping[str, float] | None = None) -> dict:
    """The episode meta's muscle entries for actuator ids ``muscles``: names and MuJoCo's muscle
    parameters (gainprm: range0, range1, force, scale, lmin, lmax, vmax, fpmax, fvmax; the
    muscle-tendon unit's lengthrange; acc0), what ``codesign.analysis.metabolics`` reads; with the
    human's anatomical ``masses`` (``Human.muscle_masses``) also ``muscle_mass_kg`` (NaN where it
    names none)."""
    muscles = np.asarray(muscles, int)
    names = [m.actuator(a).name for a in muscles]
    out = {"muscles": names,
           "muscle_gainprm": m.actuator_gainprm[muscles, :9].tolist(),
           "muscle_lengthrange": m.actuator_lengthrange[muscles].tolist(),
           "muscle_acc0": m.actuator_acc0[muscles].tolist()}
    if masses:
        out["muscle_mass_kg"] = [float(masses.get(n, float("nan"))) for n in names]
    return out


class Recorder:
    def __init__(self, comp: Composition, human_ctrl: Controller, device_ctrl: Controller | None = None):
        m, ctx, h = comp.model, comp.ctx, comp.human
        self.comp, self.human_ctrl = comp, human_ctrl
        self.controllers = [("human", human_ctrl)] + ([("device", device_ctrl)] if device_ctrl is not None else [])
        self.extras: dict[str, dict[int, np.ndarray]] = {}   # key -> {capture index: value}
        self.n = 0
        self.joints = [j for j in ctx.human_joints]
        self.jq = np.array([m.jnt_qposadr[ctx.human_joints[j]] for j in self.joints], int)
        self.jd = np.array([m.jnt_dofadr[ctx.human_joints[j]] for j in self.joints], int)
        self.sign = np.array([h.joint_sign(j) for j in self.joints])
        # The reference is recorded as the model can reach it: clipped to each joint's range (the
        # human's set_pose clips the same way), so tracking error never counts unreachable angles.
        lim = [m.jnt_range[ctx.human_joints[j]] if m.jnt_limited[ctx.human_joints[j]] else (-np.inf, np.inf)
               for j in self.joints]
        lo, hi = np.array([a for a, _ in lim]), np.array([b for _, b in lim])
        self.ref_lo = np.where(self.sign > 0, lo, -hi) / np.abs(self.sign)
        self.ref_hi = np.where(self.sign > 0, hi, -lo) / np.abs(self.sign)
        self.pairs = [p for p in ctx.pairs if p.canonical in ctx.human_joints]
        self.ph = np.array([ctx.human_joints[p.canonical] for p in self.pairs], int)
        self.pd = np.array([m.joint(p.device_joint).id for p in self.pairs], int)
        self.pact = [m.actuator(p.actuator).id if p.actuator else -1 for p in self.pairs]
        self.muscles = ctx.human_actuators
        self.act_adr = m.actuator_actadr[self.muscles]
        self.feet = {}
        self.heels = np.full(2, -1, int)       # each foot's calcaneus body (-1: none)
        for k, side in enumerate("rl"):
            seg = h.segment_map.get(f"calcn_{side}")
            if seg is None:
                continue
            self.heels[k] = m.body(seg).id
            self.feet[k] = subtree_bodies(m, m.body(seg).id)
        def sided(joints):   # (label, joint id, child body) of each joint the human has, r then l
            return [(f"{name}_{side}", j, m.jnt_bodyid[j]) for side in "rl" for name, canonical in joints.items()
                    if (j := ctx.human_joints.get(f"{canonical}_{side}")) is not None]
        self.loads = sided(LOAD_JOINTS)
        self.upper_loads = sided(UPPER_LOAD_JOINTS)
        if ctx.human_joints.get(LUMBAR_LOAD_JOINT) is not None:
            j = ctx.human_joints[LUMBAR_LOAD_JOINT]
            self.upper_loads.append(("lumbar", j, m.jnt_bodyid[j]))
        every = self.loads + self.upper_loads
        self._load_j = np.array([j for _, j, _ in every], int)
        self._load_b = np.array([b for _, _, b in every], int)
        self._load_root = m.body_rootid[self._load_b] if every else np.zeros(0, int)
        # world-placed devices and task objects: their own keys, only when present
        self.objects = [(name, m.body(body).id) for name, (_, body) in ctx.objects.items()]
        self.world_device = comp.device is not None and (
            bool(self.objects) or comp.device.placement(comp.geometry, comp.structure) is not None)
        self.rows: dict[str, list] = {}
        self.root_body = m.jnt_bodyid[m.joint(h.root_joint).id]
        self.root_dof = int(m.jnt_dofadr[m.joint(h.root_joint).id])
        self.pelvis = m.body(h.segment_map["pelvis"]).id
        # the head (the torso without one, else the pelvis): its acceleration is a gait-cost term
        head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head")
        self.head = head if head >= 0 else m.body(h.segment_map.get("torso", h.segment_map["pelvis"])).id
        # joint-limit constraint rows -> recorded joint (-1: not recorded)
        self.limit_row = np.full(m.njnt, -1, int)
        for k, j in enumerate(self.joints):
            self.limit_row[ctx.human_joints[j]] = k

    def capture(self, data, t: float, ref: Pose | None) -> None:
        m, comp = self.comp.model, self.comp
        r = self.rows

        def put(k, v):
            r.setdefault(k, []).append(np.array(v, float, copy=True))
        put("t", t)
        put("human_q", data.qpos[self.jq] / self.sign)      # model angle = sign * canonical angle
        put("human_qd", data.qvel[self.jd] / self.sign)
        if ref is not None:
            put("ref_q", np.clip([ref.joints.get(j, np.nan) for j in self.joints], self.ref_lo, self.ref_hi))
            put("ref_qd", [ref.joint_velocities.get(j, np.nan) for j in self.joints])
        put("act", data.act[self.act_adr])
        put("muscle_force", -data.actuator_force[self.muscles])
        # muscle-tendon length and velocity and the excitation: inputs of metabolic energy models
        put("muscle_length", data.actuator_length[self.muscles])
        put("muscle_velocity", data.actuator_velocity[self.muscles])
        put("excitation", data.ctrl[self.muscles])
        put("aid", self.human_ctrl.aid())
        put("root_pos", data.xpos[self.pelvis])
        put("head_pos", data.xpos[self.head])
        put("limit_torque", self._limit_torques(data))
        # the aid acts at the root body origin: its power is aid . root_vel (= qfrc_applied . qvel there)
        d0, rot = self.root_dof, data.xmat[self.root_body].reshape(3, 3)
        put("root_vel", np.r_[data.qvel[d0:d0 + 3], rot @ data.qvel[d0 + 3:d0 + 6]])
        if self.pairs:
            put("device_q", data.qpos[m.jnt_qposadr[self.pd]])
            put("device_qd", data.qvel[m.jnt_dofadr[self.pd]])
            put("device_torque", [data.actuator_force[a] if a >= 0 else 0.0 for a in self.pact])
            put("axis_human", data.xaxis[self.ph])
            put("anchor_human", data.xanchor[self.ph])
            put("axis_device", data.xaxis[self.pd])
            put("anchor_device", data.xanchor[self.pd])
        if comp.interface is not None:
            put("strap_tension", comp.interface.tensions(m, data))
        put("grf", self._grf(m, data))
        put("foot_pos", np.where(self.heels[:, None] >= 0, data.xpos[np.maximum(self.heels, 0)], np.nan))
        interseg, contact = self._joint_loads(m, data)
        n_low = len(self.loads)
        put("joint_load", interseg[:n_low])
        put("joint_contact_load", contact[:n_low])
        if self.upper_loads:
            put("upper_joint_load", interseg[n_low:])
            put("upper_joint_contact_load", contact[n_low:])
        if self.objects:
            put("object_pos", data.xpos[[b for _, b in self.objects]])
            put("object_quat", data.xquat[[b for _, b in self.objects]])
            put("coupling_force", coupling_forces(comp, data))
        if self.world_device:
            put("device_actuator_force", data.actuator_force[comp.ctx.device_actuators])
            put("device_dof_q", data.qpos[m.jnt_qposadr[m.dof_jntid[comp.ctx.device_dofs]]])
        for role, ctrl in self.controllers:
            for name, value in ctrl.extras().items():
                self.extras.setdefault(f"{role}_{name}", {})[self.n] = np.array(value, float, copy=True)
        self.n += 1

    def _limit_torques(self, data) -> np.ndarray:
        """Per recorded joint, the torque (N m; N on a slide) its range limit applies now (>= 0)."""
        out = np.zeros(len(self.joints))
        ne = data.nefc
        if ne:
            sel = data.efc_type[:ne] == _LIMIT_JOINT
            if sel.any():
                rows = self.limit_row[data.efc_id[:ne][sel]]
                ok = rows >= 0
                np.add.at(out, rows[ok], np.abs(data.efc_force[:ne][sel][ok]))
        return out

    def _grf(self, m, data) -> np.ndarray:
        out = np.zeros((2, 3))
        f6 = np.zeros(6)
        for i in range(data.ncon):
            c = data.contact[i]
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            for k, bodies in self.feet.items():
                if (b1 == 0 and b2 in bodies) or (b2 == 0 and b1 in bodies):
                    mujoco.mj_contactForce(m, data, i, f6)
                    world = c.frame.reshape(3, 3).T @ f6[:3]   # contact frame -> world
                    # force on the foot: contact normal points from geom1 to geom2
                    out[k] += world if b2 in bodies else -world
        return out

    def _joint_loads(self, m, data) -> tuple[np.ndarray, np.ndarray]:
        """Wrenches (force, moment about the joint anchor; world frame) that the parent side exerts
        on the child's subtree across each load joint, from MuJoCo's cfrc_int (RNE with constraint
        forces, mj_rnePostConstraint), twice:

        * intersegmental (inverse dynamics' joint force and moment): the muscles' forces are taken
          out first, so the wrench is what the subtree's motion and its external loads (ground,
          straps, pushes) ask of the joint -- a hanging leg's hip carries the leg's weight;
        * joint contact estimate: as MuJoCo computes it, with every muscle-tendon force applied to
          the bodies it pulls on (MuJoCo puts actuator forces of tendon transmissions into
          cfrc_ext), so the joint carries what the muscles crossing it press together, as
          OpenSim's JointReaction reports (measured: docs/joint-loads.md)."""
        if not self.loads and not self.upper_loads:
            return np.zeros((0, 6)), np.zeros((0, 6))
        saved = data.actuator_force[self.muscles].copy()
        data.actuator_force[self.muscles] = 0.0      # outputs only: restored before anything reads it
        mujoco.mj_rnePostConstraint(m, data)
        interseg = self._wrenches(m, data)
        data.actuator_force[self.muscles] = saved
        mujoco.mj_rnePostConstraint(m, data)
        return interseg, self._wrenches(m, data)

    def _wrenches(self, m, data) -> np.ndarray:
        cf = data.cfrc_int[self._load_b]
        force = cf[:, 3:]
        r = data.subtree_com[self._load_root] - data.xanchor[self._load_j]
        out = np.empty((len(self._load_b), 6))
        out[:, :3] = force
        # torque + r x force (np.cross's own formula, written out: ~10x cheaper on 3-vectors)
        out[:, 3] = r[:, 1] * force[:, 2] - r[:, 2] * force[:, 1]
        out[:, 4] = r[:, 2] * force[:, 0] - r[:, 0] * force[:, 2]
        out[:, 5] = r[:, 0] * force[:, 1] - r[:, 1] * force[:, 0]
        out[:, 3:] += cf[:, :3]
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.stack(v) for k, v in self.rows.items()}
        for key, by_step in self.extras.items():   # NaN where a controller had no value yet
            shape = next(iter(by_step.values())).shape
            if any(v.shape != shape for v in by_step.values()):
                continue                            # a diagnostic of varying size: not an array
            a = np.full((self.n, *shape), np.nan)
            for i, v in by_step.items():
                a[i] = v
            out[key] = a
        return out

    def meta(self) -> dict:
        comp, m = self.comp, self.comp.model
        return {"human_joints": self.joints, "pairs": [p.canonical for p in self.pairs],
                **muscle_meta(m, self.muscles, comp.human.muscle_masses(m)),
                "strap_groups": comp.interface.groups() if comp.interface else [],
                "load_joints": [n for n, *_ in self.loads],
                "upper_load_joints": [n for n, *_ in self.upper_loads],
                "body_weight_n": comp.ctx.body_weight, "human": comp.human.name,
                "forward": [float(x) for x in comp.geometry.forward],
                "device": comp.device.name if comp.device else None,
                "interface": comp.interface.name if comp.interface else None,
                "timestep": float(m.opt.timestep),
                **({"objects": [n for n, _ in self.objects],
                    "couplings": [e["name"] for e in comp.couplings],
                    "coupling_party": [e["coupling"].party for e in comp.couplings],
                    "coupling_hand": [e["coupling"].hand for e in comp.couplings],
                    "object_mass": [float(m.body_subtreemass[b]) for _, b in self.objects]}
                   if self.objects else {}),
                **({"device_actuators": [m.actuator(a).name for a in comp.ctx.device_actuators],
                    "device_ctrlrange": m.actuator_ctrlrange[comp.ctx.device_actuators].tolist()}
                   if self.world_device else {})}


def perturb_start(comp: Composition, data, sd: float, seed: int) -> None:
    """Add normal noise of SD ``sd`` (rad/s or m/s), drawn with ``seed``, to the human's joint speeds
    of a reset state, and recompute what depends on them: the one perturbation every perturbed start
    (fit repeats, validation trials, diagnostics) shares."""
    dofs = np.asarray(comp.ctx.human_dofs, int)
    data.qvel[dofs] += float(sd) * np.random.default_rng(int(seed)).standard_normal(dofs.size)
    mujoco.mj_forward(comp.model, data)


def rollout(comp: Composition, human_ctrl: Controller, device_ctrl: Controller | None, duration: float,
            t0: float = 0.0, record_every: int = 5, pushes: tuple[Push, ...] = (),
            stop_on_fall: bool = True, progress: Callable[[float], None] | None = None,
            start_noise: float = 0.0, noise_seed: int = 0):
    """Run one episode from the reference pose at reference time ``t0``; return (record, meta).
    ``start_noise``: SD (rad/s or m/s) of normal noise added to the human's joint speeds at the
    start (seeded by ``noise_seed``), for robustness graded over perturbed repeats of a start.

    Never raises on divergence or a fall: they end the episode and are stated in ``meta``
    ("fell", "diverged", "reason") so callers keep what was computed."""
    m = comp.model
    data = mujoco.MjData(m)
    ref = comp.reference
    comp.reset(data, ref.pose(t0) if ref is not None else None)
    ctx = comp.ctx
    if start_noise:
        perturb_start(comp, data, start_noise, noise_seed)
    human_ctrl.reset(ctx, data, t0)
    if device_ctrl is not None:
        device_ctrl.reset(ctx, data, t0)
    rec = Recorder(comp, human_ctrl, device_ctrl)
    stepper = Stepper.for_episode(comp, human_ctrl, device_ctrl, pushes, t0)
    dt = m.opt.timestep
    n = int(round(duration / dt))
    status = {"fell": False, "diverged": False, "reason": ""}
    wall0 = time.perf_counter()
    rec.capture(data, t0, ref.pose(t0) if ref is not None else None)
    step = 0
    for step in range(1, n + 1):
        t = t0 + (step - 1) * dt
        if stepper.step(data, t):
            status.update(diverged=True, reason=f"simulation diverged at t={t - t0:.3f} s (bad qacc)")
            break
        if step % record_every == 0:
            rec.capture(data, t + dt, ref.pose(t + dt) if ref is not None else None)
        if fallen(ctx, data):   # the one fall definition (humankit)
            status.update(fell=True, reason=f"fell at t={t - t0:.3f} s")
            if stop_on_fall:
                break
        if progress is not None and step % 250 == 0:
            progress(step / n)
    wall = time.perf_counter() - wall0
    meta = rec.meta()
    sim = step * dt
    meta.update(status, duration_s=sim, requested_duration_s=duration, wall_s=wall,
                realtime_factor=sim / wall if wall > 0 else None, t0=t0, record_dt=record_every * dt,
                period=getattr(ref, "period", None), ref_phase=float(ref.phase) if ref is not None else 0.0,
                pushes=[dataclasses.asdict(p) for p in pushes], start_noise=float(start_noise),
                noise_seed=int(noise_seed))
    return rec.arrays(), meta


def save_episode(out_dir: Path, record: dict, meta: dict, summary: dict) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out_dir / "episode.npz", **record)
    (out_dir / "episode_meta.json").write_text(json.dumps(meta, indent=1, default=float))
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
