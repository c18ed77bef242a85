"""Model-level MuJoCo helpers with no dependence on the contracts: subtrees, foot geoms, the lowest
point of a set of geoms.  :mod:`codesign.interfaces` uses them (so they may not import it);
:mod:`codesign.humankit` re-exports them for human plugins."""
from __future__ import annotations

from typing import Iterable, Mapping

import mujoco
import numpy as np

from .errors import CodesignError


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


def fit_weld(model, data, eq: int, body1: int, body2: int) -> None:
    """Set weld equality ``eq`` to hold ``body2`` at its current pose in ``body1``'s frame.  MuJoCo's
    relpose is body2's pose in body1's frame; the anchor is body2's origin (constraint violation 0)."""
    r1 = data.xmat[body1].reshape(3, 3)
    q1inv, rel = np.zeros(4), np.zeros(4)
    mujoco.mju_negQuat(q1inv, data.xquat[body1])
    mujoco.mju_mulQuat(rel, q1inv, data.xquat[body2])
    model.eq_data[eq, 0:3] = 0.0
    model.eq_data[eq, 3:6] = r1.T @ (data.xpos[body2] - data.xpos[body1])
    model.eq_data[eq, 6:10] = rel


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
