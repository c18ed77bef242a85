"""Model-generic kinematic helpers that Human plugins (and tasks) share: subtrees, foot geoms,
the lowest point of a set of geoms, and joint-coupling polynomials.  No plugin is named here."""
from __future__ import annotations

import mujoco
import numpy as np

from .interfaces import Pose
from .modeltools import foot_geoms, lowest_point, subtree_bodies, subtree_joints  # noqa: F401  (re-exported)

_JOINT_EQ = int(mujoco.mjtEq.mjEQ_JOINT)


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
    d = mujoco.MjData(model)
    human.set_pose(model, d, Pose(joints={}, pelvis={"pelvis_ty": 1.0}))
    mujoco.mj_kinematics(model, d)
    return 1.0 - lowest_point(model, d, human.foot_geoms(model)) - clearance


def fallen(ctx, data, pelvis_fraction: float = 0.65, upper_fraction: float = 0.7) -> bool:
    """The one fall definition (rollout, controllers, metrics).  True when the human has fallen:
    pelvis below ``pelvis_fraction`` of its standing height, or the head (the torso if there is no
    body named ``head``) below ``upper_fraction`` of its standing height.  Standing heights come
    from the human's ``default_pose`` (myo_sim: pelvis 0.94 m -> fall below 0.61 m; head 1.55 m ->
    below 1.08 m).  Heights are measured from the floor under each body (``ctx.ground_height``
    where a task lays a slope or a step)."""
    (pelvis, hp), upper = standing_heights(ctx)
    floor = getattr(ctx, "ground_height", None)
    p = data.xpos[pelvis]
    if p[2] - (floor(p[0], p[1]) if floor else 0.0) < pelvis_fraction * hp:
        return True
    if upper is None:
        return False
    u = data.xpos[upper[0]]
    return u[2] - (floor(u[0], u[1]) if floor else 0.0) < upper_fraction * upper[1]


_HEIGHTS: dict[int, tuple] = {}


def standing_heights(ctx):
    """((pelvis body, height), (head-or-torso body, height) or None) in the human's default pose,
    cached per model: what ``fallen`` measures against."""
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
