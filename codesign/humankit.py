"""Model-generic kinematic helpers that Human plugins (and tasks) share: subtrees, foot geoms,
the lowest point of a set of geoms, and joint-coupling polynomials.  No plugin is named here."""
from __future__ import annotations

from typing import Iterable, Mapping

import mujoco
import numpy as np

from .interfaces import CodesignError

_JOINT_EQ = int(mujoco.mjtEq.mjEQ_JOINT)


def subtree_bodies(model, root_body: int) -> set[int]:
    """``root_body`` and every body below it (MuJoCo orders bodies parents first)."""
    out = {int(root_body)}
    for b in range(int(root_body) + 1, model.nbody):
        if model.body_parentid[b] in out:
            out.add(b)
    return out


def subtree_joints(model, root_joint: str) -> list[int]:
    """Joints of the tree below the body that carries ``root_joint`` (the human's own joints)."""
    bodies = subtree_bodies(model, model.jnt_bodyid[model.joint(root_joint).id])
    return [j for j in range(model.njnt) if model.jnt_bodyid[j] in bodies]


def foot_geoms(model, segment_map: Mapping[str, str], name: str = "human") -> list[int]:
    """Collision geoms on the calcaneus bodies and their descendants (toes), both feet."""
    feet: set[int] = set()
    for seg in ("calcn_r", "calcn_l"):
        body = segment_map.get(seg)
        bid = -1 if body is None else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            raise CodesignError(f"human '{name}' has no '{seg}' segment in its model; cannot find its feet")
        feet |= subtree_bodies(model, bid)
    on_feet = np.isin(model.geom_bodyid, list(feet)) & (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE)
    colliding = on_feet & ((model.geom_contype != 0) | (model.geom_conaffinity != 0))
    ids = np.flatnonzero(colliding if colliding.any() else on_feet)
    if ids.size == 0:
        raise CodesignError(f"human '{name}': no geoms on the feet")
    return ids.tolist()


def lowest_point(model, data, geoms: Iterable[int]) -> float:
    """Lowest world z over ``geoms``: exact support functions for primitives, the bounding box for
    meshes and anything else."""
    G = mujoco.mjtGeom
    low = np.inf
    for g in geoms:
        t, size = int(model.geom_type[g]), model.geom_size[g]
        pos, az = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)[2]   # z parts of the local axes
        if t == G.mjGEOM_SPHERE:
            d = size[0]
        elif t == G.mjGEOM_CAPSULE:
            d = abs(az[2]) * size[1] + size[0]
        elif t == G.mjGEOM_ELLIPSOID:
            d = np.sqrt(np.sum((az * size) ** 2))
        elif t == G.mjGEOM_CYLINDER:
            d = abs(az[2]) * size[1] + size[0] * np.sqrt(max(0.0, 1 - az[2] ** 2))
        elif t == G.mjGEOM_BOX:
            d = np.abs(az) @ size
        else:
            aabb = model.geom_aabb[g]
            d = np.abs(az) @ aabb[3:] - az @ aabb[:3]
        low = min(low, pos[2] - d)
    if not np.isfinite(low):
        raise CodesignError("no foot geoms to place the human on the floor")
    return float(low)


def apply_couplings(model, data, joints: set[int] | None = None) -> None:
    """Put coupled joints on their joint-equality polynomials y - y0 = sum c_i (x - x0)^i (and set
    their velocities by the chain rule), for active joint equalities whose dependent joint is in
    ``joints`` (default: all), iterated so chains resolve."""
    eqs = [e for e in range(model.neq) if int(model.eq_type[e]) == _JOINT_EQ and model.eq_active0[e]
           and (joints is None or model.eq_obj1id[e] in joints)]
    for _ in range(3):  # chains are at most a few links deep
        for e in eqs:
            j1, j2 = model.eq_obj1id[e], model.eq_obj2id[e]
            c = model.eq_data[e, :5]
            a1, v1 = model.jnt_qposadr[j1], model.jnt_dofadr[j1]
            if j2 < 0:
                data.qpos[a1], data.qvel[v1] = model.qpos0[a1] + c[0], 0.0
                continue
            a2 = model.jnt_qposadr[j2]
            x = data.qpos[a2] - model.qpos0[a2]
            data.qpos[a1] = model.qpos0[a1] + c[0] + c[1] * x + c[2] * x**2 + c[3] * x**3 + c[4] * x**4
            data.qvel[v1] = (c[1] + 2 * c[2] * x + 3 * c[3] * x**2 + 4 * c[4] * x**3) * data.qvel[model.jnt_dofadr[j2]]


def write_joint_angles(human, model, data, pose) -> None:
    """Write ``pose``'s canonical joint angles and rates into ``data`` through ``human.joint_map`` and
    ``joint_sign``, each angle clipped to its joint range.  A clipped coordinate is held at the limit
    with zero rate: a reference rate there drove the tracking controller into the limit (the built-in
    arm swing goes below shoulder_elv = 0 for half of every cycle)."""
    jmap = human.joint_map
    clipped = set()
    for canonical, value in pose.joints.items():
        if canonical in jmap:
            j = model.joint(jmap[canonical])
            lo, hi = model.jnt_range[j.id] if model.jnt_limited[j.id] else (-np.inf, np.inf)
            q = human.joint_sign(canonical) * value
            if not lo <= q <= hi:
                clipped.add(canonical)
            data.qpos[j.qposadr[0]] = np.clip(q, lo, hi)
    for canonical, value in pose.joint_velocities.items():
        if canonical in jmap and canonical not in clipped:
            data.qvel[model.joint(jmap[canonical]).dofadr[0]] = human.joint_sign(canonical) * value


def standing_height(human, model, clearance: float = 0.002) -> float:
    """pelvis_ty that puts the lowest foot point ``clearance`` into the floor at zero angles."""
    from .interfaces import Pose
    d = mujoco.MjData(model)
    human.set_pose(model, d, Pose(joints={}, pelvis={"pelvis_ty": 1.0}))
    mujoco.mj_kinematics(model, d)
    return 1.0 - lowest_point(model, d, human.foot_geoms(model)) - clearance


def fallen(ctx, data, pelvis_fraction: float = 0.65, upper_fraction: float = 0.7) -> bool:
    """The one fall definition (rollout, controllers, metrics).  True when the human has fallen:
    pelvis below ``pelvis_fraction`` of its standing height, or the head (the torso if there is no
    body named ``head``) below ``upper_fraction`` of its standing height.  Standing heights come
    from the human's ``default_pose`` (myo_sim: pelvis 0.94 m -> fall below 0.61 m; head 1.55 m ->
    below 1.08 m)."""
    (pelvis, hp), upper = _standing_heights(ctx)
    if data.xpos[pelvis, 2] < pelvis_fraction * hp:
        return True
    return upper is not None and data.xpos[upper[0], 2] < upper_fraction * upper[1]


_HEIGHTS: dict[int, tuple] = {}


def _standing_heights(ctx):
    """((pelvis body, height), (head-or-torso body, height) or None), cached per model."""
    m = ctx.model
    hit = _HEIGHTS.get(id(m))
    if hit is not None and hit[0] is m:
        return hit[1]
    d = mujoco.MjData(m)
    ctx.human.set_pose(m, d, ctx.human.default_pose())
    mujoco.mj_kinematics(m, d)
    seg = ctx.human.segment_map
    pelvis = m.body(seg["pelvis"]).id
    upper = None
    head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head")
    if head < 0 and "torso" in seg:
        head = m.body(seg["torso"]).id
    if head >= 0 and head != pelvis:
        upper = (head, float(d.xpos[head, 2]))
    out = ((pelvis, float(d.xpos[pelvis, 2])), upper)
    _HEIGHTS[id(m)] = (m, out)
    return out
