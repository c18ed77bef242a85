"""What a collaborative episode is judged by: the object's tilt, height and drop, each party's hand
forces and share of its weight, the human's shoulder and L5/S1 moments, the robot's joint torques
against their limits and its base's standoff, the human's tracking and balance aid.
Pure functions of a record and its meta (keys from codesign/sim/rollout.py; ``device_base_pos`` is
the ``humanoid_impedance`` controller's per-step base position)."""
from __future__ import annotations

from typing import Mapping

import numpy as np

from codesign.api import metrics

#: the box counts as dropped once its centre is this far below its start (m) or tilts this much (deg)
DROP_LIMIT_M = 0.15
TILT_LIMIT_DEG = 45.0


def _z_axis(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(quat, -1, 0)
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], -1)


def box_tilt_deg(record) -> np.ndarray:
    """(T,) angle between the first object's up axis and the world's, deg."""
    z = _z_axis(np.asarray(record["object_quat"], float)[:, 0])
    return np.degrees(np.arccos(np.clip(z[:, 2], -1, 1)))


def box_height(record) -> np.ndarray:
    """(T,) height of the first object's centre, m."""
    return np.asarray(record["object_pos"], float)[:, 0, 2]


def hand_forces(record, meta) -> dict[str, np.ndarray]:
    """"<party> <hand>" -> (T,) magnitude of that coupling's force on the object (N); party is
    "human" or "robot" (the robot's hand_r is the one its controller calls hand_r)."""
    cf = np.asarray(record["coupling_force"], float)
    out = {}
    for k, (who, hand) in enumerate(zip(meta["coupling_party"], meta["coupling_hand"])):
        out[f"{'human' if who == 'human' else 'robot'} {hand}"] = np.linalg.norm(cf[:, k], axis=1)
    return out


def load_shares(record, meta) -> dict[str, np.ndarray]:
    """party ("human", "robot") -> (T,) vertical force its couplings exert on the object, as a
    fraction of the object's weight (they add up to ~1 when the object is carried steadily)."""
    cf = np.asarray(record["coupling_force"], float)
    party = np.array(meta["coupling_party"])
    weight = float(meta["object_mass"][0]) * 9.81
    return {label: cf[:, party == who, 2].sum(axis=1) / weight
            for who, label in (("human", "human"), ("device", "robot")) if (party == who).any()}


def upper_moments(record, meta) -> dict[str, np.ndarray]:
    """upper load joint ("shoulder_r", "shoulder_l", "lumbar", ...) -> (T,) magnitude of the
    intersegmental moment about the joint (N m: what muscles and ligaments must hold)."""
    if "upper_joint_load" not in record:
        return {}
    jl = np.asarray(record["upper_joint_load"], float)
    return {n: np.linalg.norm(jl[:, i, 3:6], axis=1) for i, n in enumerate(meta.get("upper_load_joints", []))}


def standoff(record, meta) -> np.ndarray | None:
    """(T,) distance from the human's pelvis to the robot's base along the human's forward direction
    (m), or None without a recorded base position."""
    if "device_base_pos" not in record:
        return None
    fwd = np.asarray(meta["forward"], float)
    return (np.asarray(record["device_base_pos"], float) - np.asarray(record["root_pos"], float)) @ fwd


def drop_time(record, meta, drop_limit: float = DROP_LIMIT_M, tilt_limit: float = TILT_LIMIT_DEG):
    """Time (s from the start) when the box first fell ``drop_limit`` below its start height or
    tilted past ``tilt_limit``; None if it never did."""
    t = np.asarray(record["t"], float) - float(record["t"][0])
    h = box_height(record)
    bad = (h < h[0] - drop_limit) | (box_tilt_deg(record) > tilt_limit)
    return float(t[np.argmax(bad)]) if bad.any() else None


def _rms(x) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.nanmean(x ** 2))) if x.size else float("nan")


def collab_summary(record: Mapping[str, np.ndarray], meta: Mapping, warmup: float = 0.5) -> dict[str, float]:
    """Numbers of the first task object (the box); means after ``warmup`` s, peaks over the whole
    episode after its reset sample (the state before any controller acted):

    * ``tilt_max_deg`` / ``tilt_rms_deg``: angle between the box's up axis and the world's;
    * ``drop_m``: how far the box's centre fell below its start (max); ``dropped`` (0 / 1) and
      ``held_fraction`` (of the episode before a drop, :func:`drop_time`);
    * ``human_share`` / ``robot_share``: mean vertical force of each party's couplings / the weight;
    * ``human_hand_force_peak_n`` / ``_mean_n`` (and the robot's): one hand's coupling force;
    * ``shoulder_moment_rms_nm`` (both sides' mean) / ``_peak_nm``, ``lumbar_moment_rms_nm`` /
      ``_peak_nm``: the human's intersegmental moments (L5/S1 = ``lumbar``);
    * ``torque_ratio_peak``: the robot's largest |motor torque| / its limit (<= 1 within limits);
    * ``standoff_start_m``, ``standoff_error_max_m``: the base's distance ahead of the human's pelvis
      at the start and its largest change (mobile base);
    * ``tracking_rms_rad``: the human's joint tracking error (mean over joints of the RMS);
    * ``aid_force_mean_n`` / ``aid_force_rms_bw`` / ``aid_moment_mean_nm``: the human's balance aid."""
    t = np.asarray(record["t"], float) - float(record["t"][0])
    late = t >= min(warmup, t[-1])
    after = np.arange(len(t)) >= min(1, len(t) - 1)          # every sample but the reset one
    tilt = box_tilt_deg(record)
    h = box_height(record)
    weight = float(meta["object_mass"][0]) * 9.81
    dropped = drop_time(record, meta)
    span = float(t[-1]) if t[-1] > 0 else 1.0
    out = {"tilt_max_deg": float(tilt[after].max()), "tilt_rms_deg": _rms(tilt[late]),
           "drop_m": float(h[0] - h.min()), "box_weight_n": weight,
           "dropped": float(dropped is not None),
           "held_fraction": 1.0 if dropped is None else dropped / span}
    shares = load_shares(record, meta)
    forces = hand_forces(record, meta)
    for label in ("human", "robot"):
        out[f"{label}_share"] = float(shares[label][late].mean()) if label in shares else 0.0
        mine = [v for k, v in forces.items() if k.startswith(label)]
        out[f"{label}_hand_force_peak_n"] = float(max(v[after].max() for v in mine)) if mine else 0.0
        out[f"{label}_hand_force_mean_n"] = float(np.mean([v[late].mean() for v in mine])) if mine else 0.0
    mom = upper_moments(record, meta)
    sh = [v for k, v in mom.items() if k.startswith("shoulder")]
    if sh:
        out["shoulder_moment_rms_nm"] = float(np.mean([_rms(v[late]) for v in sh]))
        out["shoulder_moment_peak_nm"] = float(max(v[after].max() for v in sh))
    if "lumbar" in mom:
        out["lumbar_moment_rms_nm"] = _rms(mom["lumbar"][late])
        out["lumbar_moment_peak_nm"] = float(mom["lumbar"][after].max())
    if "device_actuator_force" in record:
        # torque motors only: a mobile base's velocity servos (``base_*``) have velocity ctrlranges
        motors = np.array(["base_" not in n for n in meta["device_actuators"]])
        lim = np.abs(np.array(meta["device_ctrlrange"])).max(axis=1)[motors]
        force = np.asarray(record["device_actuator_force"], float)[after][:, motors]
        ratio = np.abs(force) / np.maximum(lim, 1e-9)
        out["torque_ratio_peak"] = float(ratio.max())
        out["torque_peak_nm"] = float(np.abs(force).max())
    d = standoff(record, meta)
    if d is not None:
        ok = np.isfinite(d)
        d0 = float(d[ok][0])
        out["standoff_start_m"] = d0
        out["standoff_error_max_m"] = float(np.abs(d[ok] - d0).max())
    if "ref_q" in record:
        out["tracking_rms_rad"] = metrics.tracking_error(record, meta)["rms_rad"]
    aid = np.linalg.norm(np.asarray(record["aid"], float)[late, :3], axis=1)
    out["aid_force_mean_n"] = float(aid.mean())
    out["aid_force_rms_bw"] = float(np.sqrt(np.mean(aid ** 2)) / meta["body_weight_n"])
    out["aid_moment_mean_nm"] = float(np.linalg.norm(np.asarray(record["aid"], float)[late, 3:], axis=1).mean())
    return out
