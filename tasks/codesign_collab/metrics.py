"""What a collaborative episode is judged by: the object's tilt and drop, each party's share of its
weight, hand forces, the robot's joint torques against their limits, the human's balance aid.
Pure functions of a record and its meta (keys from codesign/sim/rollout.py)."""
from __future__ import annotations

from typing import Mapping

import numpy as np


def _z_axis(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(quat, -1, 0)
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], -1)


def collab_summary(record: Mapping[str, np.ndarray], meta: Mapping, warmup: float = 0.5) -> dict[str, float]:
    """Numbers of the first task object (the box) after ``warmup`` s (peaks over the whole episode):

    * ``tilt_max_deg``: largest angle between the box's up axis and the world's;
    * ``drop_m``: how far the box's centre fell below its start (max over the episode);
    * ``human_share`` / ``robot_share``: mean vertical force each party's couplings exert on the box,
      as a fraction of its weight (they add up to ~1 when the box is held still);
    * ``hand_force_peak_n`` (per party): the largest coupling force magnitude of one hand;
    * ``torque_ratio_peak``: the robot's largest |motor torque| / its limit (<= 1 within limits);
    * ``aid_force_mean_n`` / ``aid_force_rms_bw``: the human's balance aid (force magnitude)."""
    t = record["t"] - record["t"][0]
    late = t >= min(warmup, t[-1])
    z = _z_axis(record["object_quat"][:, 0])
    tilt = np.degrees(np.arccos(np.clip(z[:, 2], -1, 1)))
    weight = float(meta["object_mass"][0]) * 9.81
    cf = record["coupling_force"]
    party = np.array(meta["coupling_party"])
    out = {"tilt_max_deg": float(tilt.max()),
           "drop_m": float(record["object_pos"][0, 0, 2] - record["object_pos"][:, 0, 2].min()),
           "box_weight_n": weight}
    for who, label in (("human", "human"), ("device", "robot")):
        sel = party == who
        out[f"{label}_share"] = float(cf[late][:, sel, 2].sum(axis=1).mean() / weight) if sel.any() else 0.0
        out[f"{label}_hand_force_peak_n"] = float(np.linalg.norm(cf[:, sel], axis=2).max()) if sel.any() else 0.0
    if "device_actuator_force" in record:
        # torque motors only: a mobile base's velocity servos (``base_*``) have velocity ctrlranges
        motors = np.array(["base_" not in n for n in meta["device_actuators"]])
        lim = np.abs(np.array(meta["device_ctrlrange"])).max(axis=1)[motors]
        force = record["device_actuator_force"][:, motors]
        ratio = np.abs(force) / np.maximum(lim, 1e-9)
        out["torque_ratio_peak"] = float(ratio.max())
        out["torque_peak_nm"] = float(np.abs(force).max())
    aid = np.linalg.norm(record["aid"][late, :3], axis=1)
    out["aid_force_mean_n"] = float(aid.mean())
    out["aid_force_rms_bw"] = float(np.sqrt(np.mean(aid ** 2)) / meta["body_weight_n"])
    out["aid_moment_mean_nm"] = float(np.linalg.norm(record["aid"][late, 3:], axis=1).mean())
    return out
