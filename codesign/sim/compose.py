"""Assemble human + device + interface into one MuJoCo model with MjSpec, and reset it to a pose.

Why MjSpec and not dm_control.mjcf: dm_control cannot read myo_sim's ``<frame>`` elements and
compiled the composed model ~4x slower (docs/models-and-composition.md).  A device may
still be authored with dm_control.mjcf and handed over as XML text (see Device.build).
"""
from __future__ import annotations

import functools
from typing import Mapping

import mujoco
import numpy as np

from ..humankit import subtree_bodies
from ..interfaces import (CodesignError, Device, Human, HumanGeometry, Interface, Pose, Reference,
                         SimContext)

_FREE = mujoco.mjtJoint.mjJNT_FREE


def compiled_human(human: Human):
    cached = getattr(human, "_codesign_compiled_alone", None)
    if cached is None:
        cached = human.build_spec().compile()
        human._codesign_compiled_alone = cached
    return cached


def measure_geometry(human: Human) -> HumanGeometry:
    """World poses of the human's segments and joint axes at its neutral standing pose."""
    m = compiled_human(human)
    d = mujoco.MjData(m)
    human.set_pose(m, d, human.default_pose())
    mujoco.mj_kinematics(m, d)
    seg_pos, seg_rot = {}, {}
    for seg, body in human.segment_map.items():
        b = m.body(body).id
        seg_pos[seg], seg_rot[seg] = d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy()
    anchors, axes = {}, {}
    for canonical, joint in human.joint_map.items():
        j = m.joint(joint).id
        anchors[canonical], axes[canonical] = d.xanchor[j].copy(), d.xaxis[j].copy()
    up = np.array([0.0, 0.0, 1.0])
    # right = from the left hip centre to the right one, horizontal (the pelvis origin is posterior
    # to the hips in myo_sim, so it is no reference for "sideways")
    hip = {side: anchors.get(f"hip_flexion_{side}", seg_pos.get(f"femur_{side}")) for side in "rl"}
    right = hip["r"] - hip["l"]
    right = right - (right @ up) * up
    right /= np.linalg.norm(right)
    outward = {"r": right, "l": -right}
    forward = np.cross(up, outward["r"])  # right-handed: forward = up x right
    return HumanGeometry(seg_pos, seg_rot, anchors, axes, outward, up, forward / np.linalg.norm(forward))


class Composition:
    """A compiled human (+ device + interface) with named index maps and a fast design update.

    ``apply_structure`` edits compiled-model fields when the device supports it (a few ms) and
    recompiles otherwise; both give the same model (tested)."""

    def __init__(self, human: Human, device: Device | None = None, interface: Interface | None = None,
                 structure: Mapping[str, float] | None = None, reference: Reference | None = None):
        if device is not None and interface is None:
            raise CodesignError("a device needs an interface (e.g. --interface straps)")
        self.human, self.device, self.interface, self.reference = human, device, interface, reference
        self.prefix = f"{device.name}_" if device is not None else ""
        self.geometry = measure_geometry(human)
        self.structure = dict(structure or self.default_structure())
        self._build()

    # -- building ----------------------------------------------------------------------------
    def default_structure(self) -> dict[str, float]:
        return {d.name: d.default for d in (self.device.structure_space() if self.device else ())}

    def _build(self) -> None:
        spec = self.human.build_spec()
        if self.device is not None:
            built = self.device.build(self.geometry, self.structure)
            child = built if isinstance(built, mujoco.MjSpec) else mujoco.MjSpec.from_string(built)
            child.compiler.degree = False if isinstance(built, mujoco.MjSpec) else child.compiler.degree
            spec.attach(child, prefix=self.prefix, frame=spec.worldbody.add_frame())
            self.interface.add(spec, self.prefix, self.device.attachments(), self.human)
        try:
            self.model = spec.compile()
        except ValueError as exc:
            raise CodesignError(f"model does not compile: {str(exc).splitlines()[0]}") from None
        self.spec = spec
        self.ctx = self._context()

    def _context(self) -> SimContext:
        m = self.model
        root_body = m.jnt_bodyid[m.joint(self.human.root_joint).id]
        human_bodies = subtree_bodies(m, root_body)
        human_dofs = np.array([v for v in range(m.nv) if m.dof_bodyid[v] in human_bodies], int)
        device_dofs = np.array([v for v in range(m.nv) if m.dof_bodyid[v] not in human_bodies
                                and m.dof_bodyid[v] != 0], int)
        is_dev = [m.actuator(a).name.startswith(self.prefix) and bool(self.prefix) for a in range(m.nu)]
        human_act = np.array([a for a in range(m.nu) if not is_dev[a]], int)
        device_act = np.array([a for a in range(m.nu) if is_dev[a]], int)
        pairs = []
        if self.device is not None:
            for p in self.device.pairs():
                pairs.append(type(p)(p.canonical, self.prefix + p.device_joint,
                                     None if p.actuator is None else self.prefix + p.actuator))
        return SimContext(model=m, human=self.human, device=self.device, device_prefix=self.prefix,
                          reference=self.reference,
                          human_joints={c: m.joint(n).id for c, n in self.human.joint_map.items()},
                          human_actuators=human_act, device_actuators=device_act,
                          human_dofs=human_dofs, device_dofs=device_dofs, pairs=pairs,
                          body_weight=self.human.body_weight(m))

    def apply_structure(self, structure: Mapping[str, float]) -> str:
        """Set structural values; returns "in-place" or "recompiled"."""
        new = {**self.structure, **structure}
        self.structure = new
        if self.device is None:
            return "in-place"
        if self.device.apply_structure(self.model, self.prefix, new, self.geometry):
            d = mujoco.MjData(self.model)
            mujoco.mj_setConst(self.model, d)
            return "in-place"
        self._build()
        return "recompiled"

    # -- reset -------------------------------------------------------------------------------
    @functools.cached_property
    def _mount_joints(self) -> list[tuple[int, int]]:
        """(free joint id of a device module root, human segment body id) pairs."""
        out = []
        if self.device is None:
            return out
        m = self.model
        for root, segment in self.device.mounts().items():
            b = m.body(self.prefix + root).id
            j = m.body_jntadr[b]
            if j < 0 or m.jnt_type[j] != _FREE:
                raise CodesignError(f"device module root '{root}' must have a free joint")
            out.append((j, m.body(self.human.segment_map[segment]).id))
        return out

    def reset(self, data, pose: Pose | None = None) -> None:
        """Human to ``pose`` (default: standing), device modules onto their segments, device joints
        onto the paired human angles, then let the interface anchor itself where the cuffs are."""
        m = self.model
        mujoco.mj_resetData(m, data)
        self.human.set_pose(m, data, pose or self.human.default_pose())
        if self.device is not None:
            self._place_device(data)
            self.interface.fit(m, data, self.ctx)
        mujoco.mj_forward(m, data)

    def _place_device(self, data) -> None:
        m = self.model
        mujoco.mj_kinematics(m, data)
        for j, seg_body in self._mount_joints:
            qa, da = m.jnt_qposadr[j], m.jnt_dofadr[j]
            data.qpos[qa:qa + 3] = data.xpos[seg_body]
            data.qpos[qa + 3:qa + 7] = data.xquat[seg_body]
            # Move with the segment: linear velocity of the body origin, angular in body frame.
            vel = np.zeros(6)
            mujoco.mj_comPos(m, data)
            mujoco.mj_comVel(m, data)
            mujoco.mj_objectVelocity(m, data, mujoco.mjtObj.mjOBJ_BODY, seg_body, vel, 1)
            data.qvel[da:da + 3] = data.xmat[seg_body].reshape(3, 3) @ vel[3:]
            data.qvel[da + 3:da + 6] = vel[:3]
        for p in self.ctx.pairs:
            hj, dj = self.ctx.human_joints.get(p.canonical), m.joint(p.device_joint).id
            if hj is None:
                continue
            data.qpos[m.jnt_qposadr[dj]] = data.qpos[m.jnt_qposadr[hj]]
            data.qvel[m.jnt_dofadr[dj]] = data.qvel[m.jnt_dofadr[hj]]
        mujoco.mj_kinematics(m, data)
