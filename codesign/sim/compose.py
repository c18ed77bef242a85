"""Assemble human + device + interface into one MuJoCo model with MjSpec, and reset it to a pose.

Why MjSpec and not dm_control.mjcf: dm_control cannot read myo_sim's ``<frame>`` elements and
compiled the composed model ~4x slower (docs/models-and-composition.md).  A device may
still be authored with dm_control.mjcf and handed over as XML text (see Device.build).
"""
from __future__ import annotations

import functools
import weakref
from typing import Mapping

import mujoco
import numpy as np

from ..humankit import subtree_bodies
from ..interfaces import (CodesignError, Device, Ground, Human, HumanGeometry, Interface, Pose, Reference,
                         SimContext, Task)
from ..modeltools import fit_weld

_FREE = mujoco.mjtJoint.mjJNT_FREE


#: the human compiled alone, per Human object (kept by the composition, not on the plugin's object)
_COMPILED_ALONE: "weakref.WeakKeyDictionary[Human, object]" = weakref.WeakKeyDictionary()


def compiled_human(human: Human):
    cached = _COMPILED_ALONE.get(human)
    if cached is None:
        cached = human.build_spec().compile()
        _COMPILED_ALONE[human] = cached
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
                 structure: Mapping[str, float] | None = None, reference: Reference | None = None,
                 task: Task | None = None, ground: Ground | None = None):
        if device is not None and interface is None:
            raise CodesignError("a device needs an interface (e.g. --interface straps)")
        self.human, self.device, self.interface, self.reference = human, device, interface, reference
        self.task = task
        #: the floor when a task lays its own (Task.ground: boxes, a slope or a step ahead); None:
        #: the human's floor plane
        self.ground = ground
        self.prefix = f"{device.name}_" if device is not None else ""
        self.geometry = measure_geometry(human)
        # task objects (a box with handles) and their hand couplings: none for a task without objects
        self.objects = list(task.objects(human, self.geometry)) if task is not None else []
        self.structure = dict(structure or self.default_structure())
        self._build()

    # -- building ----------------------------------------------------------------------------
    def default_structure(self) -> dict[str, float]:
        return {d.name: d.default for d in (self.device.structure_space() if self.device else ())}

    def _build(self) -> None:
        spec = self.human.build_spec()
        if self.ground is not None:
            _lay_ground(spec, self.ground, self.geometry.forward, self.geometry.up)
        if self.device is not None:
            built = self.device.build(self.geometry, self.structure)
            child = built if isinstance(built, mujoco.MjSpec) else mujoco.MjSpec.from_string(built)
            child.compiler.degree = False if isinstance(built, mujoco.MjSpec) else child.compiler.degree
            placement = self.device.placement(self.geometry, self.structure)
            if placement is None:   # a wearable: its free modules are placed on segments at reset
                frame = spec.worldbody.add_frame()
            else:                   # a world-placed device: its worldbody sits at the placement
                pos, quat = placement.world_pose(self.geometry)
                frame = spec.worldbody.add_frame(pos=pos, quat=quat)
            spec.attach(child, prefix=self.prefix, frame=frame)
            self.interface.add(spec, self.prefix, self.device.attachments(), self.human)
        self._couplings: list[dict] = []
        if self.objects:
            self._couplings = _add_objects(spec, self.objects, self.human, self.device, self.prefix)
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
        object_bodies = set()
        for o in self.objects:   # task objects' DoFs belong to neither human nor device
            object_bodies |= set(subtree_bodies(m, m.body(f"{o.name}_{o.body}").id))
        device_dofs = np.array([v for v in range(m.nv) if m.dof_bodyid[v] not in human_bodies
                                and m.dof_bodyid[v] != 0 and m.dof_bodyid[v] not in object_bodies], int)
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
                          body_weight=self.human.body_weight(m),
                          objects={o.name: (o, f"{o.name}_{o.body}") for o in self.objects},
                          ground_height=_height_under(self.ground, self.geometry.forward))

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

    @property
    def couplings(self) -> list[dict]:
        """The task objects' hand couplings of this model (name, coupling, ... per element)."""
        return list(self._couplings)

    def reset(self, data, pose: Pose | None = None) -> None:
        """Human to ``pose`` (default: standing), device modules onto their segments, device joints
        onto the paired human angles, then let the interface anchor itself where the cuffs are."""
        m = self.model
        mujoco.mj_resetData(m, data)
        self.human.set_pose(m, data, pose or self.human.default_pose())
        if self.device is not None:
            self._place_device(data)
            self.interface.fit(m, data, self.ctx)
        if self.objects:
            _place_objects(self, data)
        mujoco.mj_forward(m, data)

    def _place_device(self, data) -> None:
        m = self.model
        if self.device.placement(self.geometry, self.structure) is not None:
            for joint, value in self.device.reset_pose(self.structure).items():
                data.qpos[m.joint(self.prefix + joint).qposadr[0]] = value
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


# -- the floor, when a task lays its own (a slope or a step) ---------------------------------------
# Boxes, not planes: a plane is infinite, so a step down cannot be one.  MuJoCo collides the feet's
# capsules and ellipsoids with a box by other routines than with a plane; the contacts agree (the
# same depths at a reset) but the solver's rounding differs from the first steps on, and a
# marginal walker's fall time moves with it: compare a terrain with the flat box floor
# (``{"ground": {}}``), not with the plane (docs/reflex-human.md, "Ground").
_GROUND_BACK, _GROUND_AHEAD, _GROUND_HALF_WIDTH, _GROUND_HALF_THICKNESS = 50.0, 100.0, 25.0, 1.0


def _lay_ground(spec, ground: Ground, forward: np.ndarray, up: np.ndarray) -> None:
    """Replace the human's floor plane(s) at z = 0 by two static boxes with the plane's contact
    properties: flat up to ``ground.at_m`` along ``forward``, then the step and the slope beyond."""
    planes = [g for g in spec.worldbody.geoms if g.type == mujoco.mjtGeom.mjGEOM_PLANE]
    if not planes:
        raise CodesignError("ground: the human's model has no floor plane to replace")
    floor = planes[0]
    props = {k: getattr(floor, k) for k in ("friction", "condim", "solref", "solimp", "priority", "margin",
                                             "gap", "contype", "conaffinity", "rgba")}
    for g in planes:
        spec.delete(g)
    f = np.asarray(forward, float) / np.linalg.norm(forward)
    th = np.radians(ground.slope_deg)
    left = np.cross(up, f)
    T, W = _GROUND_HALF_THICKNESS, _GROUND_HALF_WIDTH
    pieces = []
    back = ground.at_m + _GROUND_BACK
    pieces.append(("ground_flat", f * (ground.at_m - back / 2) - up * T, np.column_stack((f, left, up)), back / 2))
    ex = np.cos(th) * f + np.sin(th) * up
    ez = np.cross(ex, left)
    top = f * ground.at_m + up * ground.step_m
    pieces.append(("ground_ahead", top + ex * _GROUND_AHEAD / 2 - ez * T, np.column_stack((ex, left, ez)),
                   _GROUND_AHEAD / 2))
    for name, center, rot, half_length in pieces:
        g = spec.worldbody.add_geom()
        g.name, g.type = name, mujoco.mjtGeom.mjGEOM_BOX
        g.size = [half_length, W, T]
        g.pos = center
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot).ravel())
        g.quat = quat
        for k, v in props.items():
            setattr(g, k, v)


def _height_under(ground: Ground | None, forward: np.ndarray):
    """(x, y) -> floor height (m) for ``SimContext.ground_height``; None on the flat floor."""
    if ground is None:
        return None
    f = np.asarray(forward, float)[:2] / np.linalg.norm(np.asarray(forward, float)[:2])
    return lambda x, y: ground.height(float(x * f[0] + y * f[1]))


# -- task objects and their hand couplings (only used when a task has objects) ---------------------
#: strap directions of a human hand coupling, from the handle up to the hand-side anchors (world, at
#: reset): a sling of four tension-only straps inclined 45 deg (front, back, left, right)
_SLING = np.array([[1, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1]], float) / np.sqrt(2)
_SLING_LENGTH = 0.04


def _add_objects(spec, objects, human: Human, device: Device | None, prefix: str) -> list[dict]:
    """Attach each task object (prefix ``<name>_``) and add its couplings: straps as tension-only
    spring tendons from the handle site to sites on the hand segment (placed at reset), equalities
    (connect / weld) between the device's hand body and the object body (anchors fit at reset)."""
    out = []
    hands = dict(device.hand_sites()) if device is not None else {}
    for obj in objects:
        built = obj.build()
        child = built if isinstance(built, mujoco.MjSpec) else mujoco.MjSpec.from_string(built)
        child.compiler.degree = False if isinstance(built, mujoco.MjSpec) else child.compiler.degree
        op = f"{obj.name}_"
        spec.attach(child, prefix=op, frame=spec.worldbody.add_frame())
        for c in obj.couplings:
            if c.site not in obj.sites:
                raise CodesignError(f"object '{obj.name}': coupling '{c.name}' names unknown site '{c.site}'")
            entry = {"name": f"{obj.name}_{c.name}", "coupling": c, "object": op + obj.body,
                     "site": op + c.site}
            if c.party == "human":
                seg = human.segment_map.get(c.hand)
                if seg is None:
                    raise CodesignError(f"human '{human.name}' has no segment '{c.hand}' for coupling '{c.name}'")
                if c.kind != "straps":
                    raise CodesignError(f"coupling '{c.name}': human hands couple by straps only, got '{c.kind}'")
                body = spec.body(seg)
                tendons = []
                for i in range(len(_SLING)):
                    hs = f"{entry['name']}_anchor_{i}"
                    body.add_site(name=hs, size=[0.004, 0, 0], rgba=[0.2, 1, 0.2, 1])
                    t = spec.add_tendon(name=f"{entry['name']}_{i}", stiffness=[c.stiffness, 0, 0],
                                        damping=[c.damping, 0, 0], springlength=[0.0, 0.01],
                                        rgba=[0.1, 0.8, 0.1, 1], width=0.002)
                    t.wrap_site(op + c.site)
                    t.wrap_site(hs)
                    tendons.append((t.name, hs))
                entry.update(body=seg, tendons=tendons)
            elif c.party == "device":
                if c.hand not in hands:
                    raise CodesignError(f"device has no hand '{c.hand}' for coupling '{c.name}' "
                                        f"(hands: {', '.join(hands) or 'none'})")
                site = spec.site(prefix + hands[c.hand])
                if site is None:
                    raise CodesignError(f"device hand site '{hands[c.hand]}' not found")
                kind = {"connect": mujoco.mjtEq.mjEQ_CONNECT, "weld": mujoco.mjtEq.mjEQ_WELD}.get(c.kind)
                if kind is None:
                    raise CodesignError(f"coupling '{c.name}': device hands couple by connect or weld, got '{c.kind}'")
                hand_body = site.parent.name
                spec.add_equality(name=entry["name"], type=kind, objtype=mujoco.mjtObj.mjOBJ_BODY,
                                  name1=hand_body, name2=op + obj.body, active=c.active,
                                  data=[0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0], solref=list(c.solref))
                entry.update(body=hand_body, hand_site=prefix + hands[c.hand])
            else:
                raise CodesignError(f"coupling '{c.name}': party must be 'human' or 'device', got '{c.party}'")
            out.append(entry)
    return out


def _place_objects(comp: "Composition", data) -> None:
    """Objects to their task poses (at rest), device hands reached onto their handles, then every
    coupling anchored where things are now (straps taut at their prestrain, equalities satisfied)."""
    m = comp.model
    for obj in comp.objects:
        b = m.body(f"{obj.name}_{obj.body}").id
        j = m.body_jntadr[b]
        if j < 0 or m.jnt_type[j] != _FREE:
            raise CodesignError(f"object '{obj.name}': body '{obj.body}' needs a free joint")
        qa, da = m.jnt_qposadr[j], m.jnt_dofadr[j]
        data.qpos[qa:qa + 3], data.qpos[qa + 3:qa + 7] = obj.pos, obj.quat
        data.qvel[da:da + 6] = 0.0
        data.qvel[da:da + 3] = obj.vel
    mujoco.mj_kinematics(m, data)
    targets = {e["coupling"].hand: data.site_xpos[m.site(e["site"]).id].copy()
               for e in comp.couplings if e["coupling"].party == "device"}
    if targets and comp.device is not None:
        comp.device.reach(m, data, comp.prefix, targets)
        mujoco.mj_kinematics(m, data)
    for e in comp.couplings:
        c, p = e["coupling"], data.site_xpos[m.site(e["site"]).id]
        if c.party == "human":
            hb = m.body(e["body"]).id
            rot = data.xmat[hb].reshape(3, 3)
            for (tendon, hs), direction in zip(e["tendons"], _SLING):
                s = m.site(hs).id
                m.site_pos[s] = rot.T @ (p + _SLING_LENGTH * direction - data.xpos[hb])
                m.site_sameframe[s] = 0
                m.tendon_lengthspring[m.tendon(tendon).id] = [0.0, _SLING_LENGTH * (1 - c.prestrain)]
        else:
            eq = m.equality(e["name"]).id
            b1, b2 = m.body(e["body"]).id, m.body(e["object"]).id
            r1, r2 = data.xmat[b1].reshape(3, 3), data.xmat[b2].reshape(3, 3)
            point = data.site_xpos[m.site(e["hand_site"]).id]
            if c.kind == "connect":   # anchor: the hand site, in both bodies' frames
                m.eq_data[eq, 0:3] = r1.T @ (point - data.xpos[b1])
                m.eq_data[eq, 3:6] = r2.T @ (point - data.xpos[b2])
            else:                     # weld at the current relative pose (as the weld interface)
                fit_weld(m, data, eq, b1, b2)
            data.eq_active[eq] = c.active
    mujoco.mj_kinematics(m, data)


def coupling_forces(comp: "Composition", data) -> np.ndarray:
    """Force (world, N) each coupling exerts on its object, one row per coupling: straps as the sum
    of their tensions along each strap (towards the hand), equalities from their constraint force."""
    m = comp.model
    out = np.zeros((len(comp.couplings), 3))
    for k, e in enumerate(comp.couplings):
        if e["coupling"].party == "human":
            p = data.site_xpos[m.site(e["site"]).id]
            for tendon, hs in e["tendons"]:
                t = m.tendon(tendon).id
                # as MuJoCo applies it (and as the straps interface reports): spring past the rest
                # length plus damping
                stretch = max(data.ten_length[t] - m.tendon_lengthspring[t, 1], 0.0)
                tension = m.tendon_stiffness[t] * stretch + m.tendon_damping[t] * data.ten_velocity[t]
                d = data.site_xpos[m.site(hs).id] - p
                out[k] += tension * d / max(np.linalg.norm(d), 1e-9)
        else:
            eq = m.equality(e["name"]).id
            rows = np.where((data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (data.efc_id == eq))[0]
            if len(rows) >= 3:
                # residual = anchor1 (hand) - anchor2 (object): the object feels -f
                out[k] = -data.efc_force[rows[:3]]
    return out
