"""Metrics on an episode record: pure numpy, no simulation, no plugin imports.

A *record* is a mapping of arrays (written by :mod:`codesign.sim.rollout`; declared with shapes and units
in :mod:`codesign.sim.record`; T = recorded steps): ``t`` (T,) s,
``human_q/human_qd/ref_q/ref_qd`` (T, J), ``device_q/device_qd/device_torque`` (T, P),
``axis_*/anchor_*`` (T, P, 3), ``act``/``muscle_force`` (T, M), ``strap_tension`` (T, S),
``grf`` (T, 2, 3) [right, left], ``aid`` (T, 6), ``joint_load`` (T, K, 6: intersegmental force and
moment about the joint anchor), ``joint_contact_load`` (T, K, 6: the same with the muscle forces
crossing the joint, a joint contact estimate), ``root_pos`` (T, 3),
``root_vel`` (T, 6: the root body origin's linear velocity and the angular velocity, world).
*meta* names the columns: ``human_joints``, ``pairs``, ``muscles``, ``muscle_groups`` (optional),
``strap_groups``, ``load_joints``, plus ``body_weight_n`` and ``dt``.

Every function that averages over time takes ``warmup`` (s): samples with t < t[0] + warmup are
ignored, so the settling transient after reset does not dominate the numbers.
"""
from __future__ import annotations

import math
import re
import warnings
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import tree

_trapz = getattr(np, "trapezoid", None) or np.trapz  # numpy 2 renamed trapz

SIDE_RE = re.compile(r"_([rl])$", re.IGNORECASE)


# ---------------------------------------------------------------- helpers

def _time(record, meta) -> np.ndarray:
    """Recorded times (s); synthesised from meta["dt"] if ``t`` is missing."""
    if "t" in record:
        return np.asarray(record["t"], float)
    n = len(next(iter(record.values())))
    return np.arange(n) * float(meta.get("dt", 1.0))


def _mask(record, meta, warmup: float) -> np.ndarray:
    t = _time(record, meta)
    if t.size == 0:
        return np.zeros(0, bool)
    return t >= t[0] + warmup - 1e-12


def after_warmup(record, meta, warmup: float) -> dict:
    """The record without its first ``warmup`` s: every per-sample array cut the same way (an
    objective then sees only the measured part of an episode).  Unchanged if fewer than two samples
    would remain (an episode that failed during the warmup keeps all it has)."""
    t = _time(record, meta)
    keep = _mask(record, meta, warmup)
    if warmup <= 0 or keep.sum() < 2:
        return dict(record)
    return {k: (np.asarray(v)[keep] if np.ndim(v) and len(v) == len(t) else v) for k, v in record.items()}


def sample_dt(record, meta) -> float:
    if meta.get("dt"):
        return float(meta["dt"])
    t = _time(record, meta)
    return float(np.median(np.diff(t))) if t.size > 1 else 1.0


def _unique_names(names: Sequence[str]) -> list[str]:
    """Keep names usable as dict keys when two columns share one (second gets "#1", ...)."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen.get(n, 0)
        out.append(n if k == 0 else f"{n}#{k}")
        seen[n] = k + 1
    return out


def _fmax(x) -> float:
    x = np.asarray(x, float)
    return float(np.nanmax(x)) if x.size and np.isfinite(x).any() else float("nan")


def _fmean(x) -> float:
    x = np.asarray(x, float)
    return float(np.nanmean(x)) if x.size and np.isfinite(x).any() else float("nan")


def _rms(x, axis=0):
    x = np.asarray(x, float)
    if x.shape[axis] == 0:
        return np.full(np.delete(x.shape, axis), np.nan) if x.ndim > 1 else float("nan")
    with warnings.catch_warnings():   # all-NaN columns (a joint the reference lacks) are NaN, quietly
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.sqrt(np.nanmean(x * x, axis=axis))


def joint_type(canonical: str) -> str:
    """"hip_flexion_r" -> "hip", "ankle_angle_l" -> "ankle", "elbow_flexion_r" -> "elbow"."""
    return canonical.split("_", 1)[0]


# ---------------------------------------------------------------- 1-2. axis alignment

def line_distance_angle(p1, d1, p2, d2, parallel_tol: float = 1e-9):
    """Shortest distance (units of p) and angle (rad, in [0, pi/2]) between infinite lines.

    Lines are ``p + s d`` with directions not necessarily unit; shapes (..., 3) broadcast.
    Axes are undirected, so d and -d give angle 0.  Returns ``(distance, angle)`` of shape (...).
    For (near-)parallel lines (sin(angle) < parallel_tol) the distance is that of p2 from line 1;
    otherwise it is |(p2 - p1) . n| with n the unit common normal.  A zero direction gives NaN.
    """
    p1, d1, p2, d2 = (np.asarray(a, float) for a in (p1, d1, p2, d2))
    with np.errstate(invalid="ignore", divide="ignore"):
        u1 = d1 / np.linalg.norm(d1, axis=-1, keepdims=True)
        u2 = d2 / np.linalg.norm(d2, axis=-1, keepdims=True)
        n = np.cross(u1, u2)
        s = np.linalg.norm(n, axis=-1)                     # sin(angle)
        c = np.abs(np.sum(u1 * u2, axis=-1))               # |cos(angle)|
        # atan2 stays accurate near 0 and pi/2 where arccos/arcsin lose digits
        angle = np.arctan2(s, c)
        w = p2 - p1
        skew = np.abs(np.sum(w * n, axis=-1)) / s
        perp = w - np.sum(w * u1, axis=-1, keepdims=True) * u1
        par = np.linalg.norm(perp, axis=-1)
        # The skew formula divides by sin; its error ~ eps/sin, so switch below parallel_tol.
        # It can never exceed the parallel distance (that is one candidate pair of points).
        dist = np.where(s > parallel_tol, np.minimum(skew, par), par)
    bad = ~(np.isfinite(u1).all(-1) & np.isfinite(u2).all(-1))
    dist = np.where(bad, np.nan, dist)
    angle = np.where(bad, np.nan, angle)
    return dist, angle


def axis_alignment(record, meta) -> dict[str, dict[str, np.ndarray]]:
    """Per device/human joint pair: {pair: {"distance_m": (T,), "angle_rad": (T,)}}.

    Pair names come from meta["pairs"] (canonical human joint; duplicates get "#k").
    Empty dict when the record has no device axes."""
    pairs = list(meta.get("pairs", []))
    if not pairs or "axis_human" not in record:
        return {}
    dist, ang = line_distance_angle(record["anchor_human"], record["axis_human"],
                                    record["anchor_device"], record["axis_device"])
    return {name: {"distance_m": dist[:, i], "angle_rad": ang[:, i]}
            for i, name in enumerate(_unique_names(pairs))}


def alignment_summary(alignment: Mapping[str, Mapping[str, np.ndarray]],
                      mask: np.ndarray | None = None) -> dict[str, dict[str, dict[str, float]]]:
    """Mean/max misalignment per pair and per joint type (averaged over sides and pairs).

    Returns {"pairs": {pair: stats}, "types": {"hip"|"knee"|"ankle"|"elbow"...: stats}} with
    stats = {"distance_mean_m", "distance_max_m", "angle_mean_rad", "angle_max_rad"}.
    A type's mean is the mean of its pairs' means, its max the max over its pairs.
    ``mask`` (T,) bool selects samples (e.g. after warm-up)."""
    pairs: dict[str, dict[str, float]] = {}
    for name, a in alignment.items():
        d, g = np.asarray(a["distance_m"]), np.asarray(a["angle_rad"])
        if mask is not None:
            d, g = d[mask], g[mask]
        pairs[name] = {"distance_mean_m": _fmean(d), "distance_max_m": _fmax(d),
                       "angle_mean_rad": _fmean(g), "angle_max_rad": _fmax(g)}
    by_type: dict[str, list[dict[str, float]]] = {}
    for name, st in pairs.items():
        by_type.setdefault(joint_type(name.split("#")[0]), []).append(st)
    types = {}
    for jt, sts in by_type.items():
        types[jt] = {k: (_fmax if "_max_" in k else _fmean)([s[k] for s in sts]) for k in sts[0]}
    return {"pairs": pairs, "types": types}


# ---------------------------------------------------------------- 3. gait events

def _hysteresis(x: np.ndarray, hi: float, lo: float, initial: bool) -> np.ndarray:
    """Boolean state: on when x >= hi, off when x < lo, else the last decided state (vectorized
    by forward-filling the index of the last decisive sample)."""
    decided = (x >= hi) | (x < lo)
    idx = np.where(decided, np.arange(x.size), -1)
    idx = np.maximum.accumulate(idx)
    on = x >= hi
    return np.where(idx >= 0, on[np.maximum(idx, 0)], initial)


def _runs(state: np.ndarray) -> np.ndarray:
    """(n, 2) start/end (exclusive) indices of True runs."""
    e = np.diff(np.concatenate([[0], state.astype(np.int8), [0]]))
    return np.stack([np.flatnonzero(e == 1), np.flatnonzero(e == -1)], axis=1)


def heel_strikes(fz, dt: float, threshold: float | None = None, *, rel_threshold: float = 0.05,
                 hysteresis: float = 0.5, min_contact: float = 0.08, min_gap: float = 0.04,
                 min_stride: float = 0.3) -> np.ndarray:
    """Indices of heel strikes (rising edges of contact) in a vertical contact force fz (N).

    ``threshold`` (N), default ``rel_threshold`` * max(fz).  Contact turns on when fz >= threshold
    and off only below ``hysteresis`` * threshold, so noise near the threshold does not toggle it.
    Chatter is then rejected: contacts separated by less than ``min_gap`` s are merged (bounces at
    touch-down), contacts shorter than ``min_contact`` s are dropped (blips in swing), and strikes
    closer than ``min_stride`` s to the previous accepted one are dropped.  A contact already on at
    sample 0 is not a strike (its touch-down was not seen).  dt is the sample interval (s).
    """
    fz = np.nan_to_num(np.asarray(fz, float).ravel(), nan=0.0)
    if fz.size < 2:
        return np.zeros(0, int)
    if threshold is None:
        threshold = rel_threshold * float(np.max(fz))
    if not threshold > 0:
        return np.zeros(0, int)
    state = _hysteresis(fz, threshold, hysteresis * threshold, initial=bool(fz[0] >= threshold))
    runs = _runs(state)
    if len(runs) == 0:
        return np.zeros(0, int)
    # merge runs separated by short gaps
    keep = np.concatenate([[True], (runs[1:, 0] - runs[:-1, 1]) * dt >= min_gap])
    starts = runs[keep, 0]
    ends = np.append(runs[np.flatnonzero(keep)[1:] - 1, 1], runs[-1, 1])
    long_enough = (ends - starts) * dt >= min_contact
    starts = starts[long_enough & (starts > 0)]
    out: list[int] = []
    for s in starts:  # few strikes: a loop is clearer than a vectorized scan
        if not out or (s - out[-1]) * dt >= min_stride:
            out.append(int(s))
    return np.asarray(out, int)


def phase_cycles(t, period: float, t0: float = 0.0) -> list[tuple[int, int]]:
    """Cycles from a reference phase: boundaries at the first samples with t >= t0 + k*period.
    Fallback when there is no contact signal."""
    t = np.asarray(t, float)
    if t.size < 2 or not period > 0:
        return []
    x = (t - t0) / period
    k = np.floor(x + 1e-9)
    b = np.flatnonzero(np.diff(k) != 0) + 1
    if abs(x[0] - np.round(x[0])) < 1e-9:   # the record starts exactly on a boundary
        b = np.concatenate([[0], b])
    return [(int(a), int(c)) for a, c in zip(b[:-1], b[1:])]


def gait_cycles(record, meta, side: str = "r", *, threshold: float | None = None,
                period: float | None = None, t0: float = 0.0, **kw) -> list[tuple[int, int]]:
    """(start, end) index pairs between consecutive heel strikes of ``side`` ("r" or "l").

    Uses grf[:, 0 (right) / 1 (left), 2].  If there is no grf or fewer than two strikes, and a
    reference ``period`` (s; default meta["period"]) is known, cycles follow the reference phase
    (boundaries at t0 + k*period).  ``kw`` goes to :func:`heel_strikes`."""
    i = {"r": 0, "l": 1}[side[0].lower()]
    if "grf" in record and np.size(record["grf"]):
        hs = heel_strikes(np.asarray(record["grf"])[:, i, 2], sample_dt(record, meta), threshold, **kw)
        if len(hs) >= 2:
            return [(int(a), int(b)) for a, b in zip(hs[:-1], hs[1:])]
    period = period if period is not None else meta.get("period")
    if period:
        return phase_cycles(_time(record, meta), float(period), t0)
    return []


def normalize_to_cycle(signal, cycles: Sequence[tuple[int, int]], n: int = 101) -> np.ndarray:
    """Resample ``signal`` (T, ...) to % gait cycle: (n_cycles, n, ...) by linear interpolation in
    sample index, 0 % at a cycle's start index and 100 % at its end index (inclusive)."""
    x = np.asarray(signal, float)
    if not cycles:
        return np.zeros((0, n) + x.shape[1:])
    c = np.asarray(cycles, float)
    pos = c[:, :1] + (c[:, 1:] - c[:, :1]) * np.linspace(0.0, 1.0, n)[None, :]   # (C, n)
    i0 = np.clip(np.floor(pos).astype(int), 0, len(x) - 1)
    i1 = np.clip(i0 + 1, 0, len(x) - 1)
    f = (pos - i0).reshape(pos.shape + (1,) * (x.ndim - 1))
    return x[i0] * (1 - f) + x[i1] * f


# ---------------------------------------------------------------- 4. tracking

def tracking_error(record, meta, joints: Iterable[str] | None = None,
                   warmup: float = 0.0) -> dict[str, Any]:
    """RMS over time of human_q - ref_q (rad) per canonical joint, and their mean over joints.

    Returns {"per_joint_rms_rad": {joint: float}, "rms_rad": float}.  ``joints`` restricts the set
    (unknown names are ignored); NaN samples (joint absent) are skipped."""
    names = list(meta.get("human_joints", []))
    m = _mask(record, meta, warmup)
    err = np.asarray(record["human_q"], float)[m] - np.asarray(record["ref_q"], float)[m]
    sel = [j for j in (names if joints is None else joints) if j in names]
    per = {j: float(_rms(err[:, names.index(j)])) for j in sel}
    return {"per_joint_rms_rad": per, "rms_rad": _fmean(list(per.values()))}


# ---------------------------------------------------------------- 5. muscles and straps

def muscle_effort(record, meta, warmup: float = 0.0) -> float:
    """Time integral (trapezoid over t) of the sum over muscles of squared force (N^2 s)."""
    m = _mask(record, meta, warmup)
    f = np.asarray(record["muscle_force"], float)[m]
    if f.shape[0] < 2:
        return 0.0
    return float(_trapz(np.sum(f * f, axis=1), _time(record, meta)[m]))


def muscle_groups(meta) -> dict[str, list[str]]:
    """meta["muscle_groups"] if given, else a name-prefix heuristic: strip the side suffix and
    trailing digits/capitalised sub-parts ("glmax2_r" -> "glmax_r", "addmagDist_l" -> "addmag_l")."""
    if meta.get("muscle_groups"):
        return {g: list(v) for g, v in meta["muscle_groups"].items()}
    groups: dict[str, list[str]] = {}
    for name in meta.get("muscles", []):
        mo = SIDE_RE.search(name)
        base = name[:mo.start()] if mo else name
        base = re.sub(r"(?<=[a-z])[A-Z]\w*$", "", base)     # addmagDist -> addmag
        base = re.sub(r"[_\d]+$", "", base) or base          # glmax2 -> glmax
        key = f"{base.lower()}_{mo.group(1).lower()}" if mo else base.lower()
        groups.setdefault(key, []).append(name)
    return groups


def group_forces(record, meta, groups: Mapping[str, Sequence[str]] | None = None) -> dict[str, np.ndarray]:
    """Summed muscle force (N) of each group over time: {group: (T,)}.  Unknown names ignored."""
    names = list(meta.get("muscles", []))
    idx = {n: i for i, n in enumerate(names)}
    f = np.asarray(record["muscle_force"], float)
    groups = muscle_groups(meta) if groups is None else groups
    return {g: f[:, [idx[n] for n in ms if n in idx]].sum(axis=1) for g, ms in groups.items()}


def group_force_summary(record, meta, groups=None, warmup: float = 0.0) -> dict[str, float]:
    """Time-mean of each group's summed muscle force (N): {group: float}."""
    m = _mask(record, meta, warmup)
    return {g: _fmean(v[m]) for g, v in group_forces(record, meta, groups).items()}


def muscle_power(record, meta, warmup: float = 0.0) -> dict[str, Any]:
    """Mechanical power of each muscle-tendon actuator, force x shortening speed (W; MuJoCo's muscles
    have rigid tendons, so this is the fibres' power), split into its positive and negative parts.

    Returns ``per_muscle`` {name: {"positive_w", "negative_w"}} (time means after warm-up, negative
    <= 0), ``positive_w``, ``negative_w`` and ``net_w`` (their sums over muscles), ``absolute_w``
    (mean over time of sum_i |P_i|) and ``cancellation``: absolute_w over the mean of |sum_i P_i|,
    1 when every muscle works the same way at each instant, large when some muscles do the
    positive work others absorb (co-contraction of antagonists)."""
    m = _mask(record, meta, warmup)
    p = -np.asarray(record["muscle_force"], float)[m] * np.asarray(record["muscle_velocity"], float)[m]
    names = list(meta.get("muscles", []))[:p.shape[1]] if p.ndim == 2 else []
    if p.ndim != 2 or p.shape[0] == 0:
        return {"per_muscle": {}, "positive_w": 0.0, "negative_w": 0.0, "net_w": 0.0, "absolute_w": 0.0,
                "cancellation": float("nan")}
    pos, neg = np.clip(p, 0.0, None).mean(axis=0), np.clip(p, None, 0.0).mean(axis=0)
    total = float(np.abs(p.sum(axis=1)).mean())
    absolute = float(np.abs(p).sum(axis=1).mean())
    return {"per_muscle": {n: {"positive_w": float(pos[i]), "negative_w": float(neg[i])} for i, n in enumerate(names)},
            "positive_w": float(pos.sum()), "negative_w": float(neg.sum()), "net_w": float(p.sum(axis=1).mean()),
            "absolute_w": absolute, "cancellation": absolute / total if total > 0 else float("nan")}


def _cuff_columns(meta, s: int) -> dict[str, list[int]]:
    groups = list(meta.get("strap_groups", [])) or ["strap"] * s
    out: dict[str, list[int]] = {}
    for i, g in enumerate(groups[:s]):
        out.setdefault(g, []).append(i)
    return out


def peak_strap_force(record, meta, warmup: float = 0.0) -> dict[str, Any]:
    """Strap tension statistics (N).

    Returns {"peak_n", "mean_n", "per_cuff": {cuff: {"peak_n", "mean_n"}}}: peak = max over time
    and straps, mean = mean over time and straps (of a cuff, or of all).  NaN without straps."""
    m = _mask(record, meta, warmup)
    s = np.asarray(record.get("strap_tension", np.zeros((len(m), 0))), float)[m]
    per = {c: {"peak_n": _fmax(s[:, cols]), "mean_n": _fmean(s[:, cols])}
           for c, cols in _cuff_columns(meta, s.shape[1]).items()}
    return {"peak_n": _fmax(s), "mean_n": _fmean(s), "per_cuff": per}


def cuff_force(record, meta) -> dict[str, np.ndarray]:
    """Per cuff, the largest strap tension at each step (N): {cuff: (T,)}."""
    s = np.asarray(record["strap_tension"], float)
    return {c: s[:, cols].max(axis=1) for c, cols in _cuff_columns(meta, s.shape[1]).items()}


def strap_force_curve(record, meta, cycles=None, n: int = 101, side: str = "r") -> dict[str, np.ndarray]:
    """Per cuff, its largest strap tension per % gait cycle: {cuff: (n_cycles, n)} (N).
    ``cycles`` defaults to :func:`gait_cycles` of ``side``."""
    cycles = gait_cycles(record, meta, side) if cycles is None else cycles
    return {c: normalize_to_cycle(v, cycles, n) for c, v in cuff_force(record, meta).items()}


# ---------------------------------------------------------------- 6. device power

def device_power(record, meta, warmup: float = 0.0) -> dict[str, Any]:
    """Mechanical power torque * qd per device joint (W) and its work (J).

    Returns {"pairs": {pair: {"power_w": (T,), "positive_work_j", "negative_work_j"}},
    "positive_work_j", "negative_work_j"} (totals over pairs; negative work <= 0).  Work integrates
    the clipped power by trapezoid over t (after warm-up)."""
    names = _unique_names(list(meta.get("pairs", [])))
    m = _mask(record, meta, warmup)
    t = _time(record, meta)[m]
    if not names or "device_torque" not in record:
        return {"pairs": {}, "positive_work_j": 0.0, "negative_work_j": 0.0}
    p = np.asarray(record["device_torque"], float) * np.asarray(record["device_qd"], float)
    pm = p[m]
    if len(t) >= 2:
        pos = _trapz(np.clip(pm, 0, None), t, axis=0)
        neg = _trapz(np.clip(pm, None, 0), t, axis=0)
    else:
        pos = neg = np.zeros(p.shape[1])
    pairs = {nm: {"power_w": p[:, i], "positive_work_j": float(pos[i]), "negative_work_j": float(neg[i])}
             for i, nm in enumerate(names)}
    return {"pairs": pairs, "positive_work_j": float(np.sum(pos)), "negative_work_j": float(np.sum(neg))}


# ---------------------------------------------------------------- 7-8. loads and balance aid

def joint_loads_summary(record, meta, warmup: float = 0.0, key: str = "joint_load") -> dict[str, dict[str, float]]:
    """Per load joint ("hip_r", ...): peak and mean of the resultant force |F| (N and body weights)
    and moment |M| (N m) of ``key``: "joint_load" (intersegmental) or "joint_contact_load" (with the
    muscles crossing the joint).  Keys: force_peak_n, force_mean_n, force_median_bw, force_peak_bw,
    force_mean_bw, moment_peak_nm, moment_mean_nm."""
    if key not in record:
        return {}
    m = _mask(record, meta, warmup)
    jl = np.asarray(record[key], float)[m]
    bw = float(meta.get("body_weight_n", float("nan")))
    f = np.linalg.norm(jl[..., :3], axis=-1)
    mo = np.linalg.norm(jl[..., 3:6], axis=-1)
    out = {}
    for i, name in enumerate(_unique_names(list(meta.get("load_joints", [])))[:jl.shape[1]]):
        fp, fm = _fmax(f[:, i]), _fmean(f[:, i])
        out[name] = {"force_peak_n": fp, "force_mean_n": fm, "force_peak_bw": fp / bw,
                     "force_median_bw": float(np.nanmedian(f[:, i])) / bw if len(f) else float("nan"),
                     "force_mean_bw": fm / bw, "moment_peak_nm": _fmax(mo[:, i]),
                     "moment_mean_nm": _fmean(mo[:, i])}
    return out


def aid_summary(record, meta, warmup: float = 0.0) -> dict[str, float]:
    """RMS (over samples) and peak of the balance-aid force magnitude (N, and / body weight) and
    moment magnitude (N m).  Keys: force_rms_n, force_peak_n, force_rms_bw, force_peak_bw,
    moment_rms_nm, moment_peak_nm."""
    m = _mask(record, meta, warmup)
    a = np.asarray(record.get("aid", np.zeros((len(m), 6))), float)[m]
    bw = float(meta.get("body_weight_n", float("nan")))
    f = np.linalg.norm(a[:, :3], axis=1)
    mo = np.linalg.norm(a[:, 3:6], axis=1)
    fr, fp = float(_rms(f)), _fmax(f)
    return {"force_rms_n": fr, "force_peak_n": fp, "force_rms_bw": fr / bw, "force_peak_bw": fp / bw,
            "moment_rms_nm": float(_rms(mo)), "moment_peak_nm": _fmax(mo)}


def aid_work(record, meta, warmup: float = 0.0) -> dict[str, Any]:
    """What the balance aid does to the body: mean force per world axis (N and / body weight), its
    mean forward component (``meta["forward"]``), and its mechanical power on the body
    P = f . v_root + m . omega (the aid is a wrench at the root body origin, so P is the generalized
    power qfrc_applied . qvel of the root DoFs): mean, mean of the positive part, work and positive
    work over the episode (J, trapezoid rule) and per gait cycle (J per ``meta["period"]``).
    Keys: force_mean_n [x, y, z], force_mean_bw [x, y, z], forward_mean_n, forward_mean_bw,
    power_mean_w, power_positive_mean_w, work_j, positive_work_j, work_per_cycle_j,
    positive_work_per_cycle_j.  Power and work are NaN for records without ``root_vel``."""
    m = _mask(record, meta, warmup)
    t = _time(record, meta)[m]
    a = np.asarray(record.get("aid", np.zeros((len(m), 6))), float)[m]
    bw = float(meta.get("body_weight_n", float("nan")))
    fmean = a[:, :3].mean(0) if len(a) else np.full(3, np.nan)
    fwd = np.asarray(meta.get("forward", [np.nan] * 3), float)
    out: dict[str, Any] = {"force_mean_n": fmean.tolist(), "force_mean_bw": (fmean / bw).tolist(),
                           "forward_mean_n": float(fmean @ fwd), "forward_mean_bw": float(fmean @ fwd) / bw}
    nan = float("nan")
    if "root_vel" not in record or len(t) < 2:
        return {**out, **dict.fromkeys(("power_mean_w", "power_positive_mean_w", "work_j", "positive_work_j",
                                        "work_per_cycle_j", "positive_work_per_cycle_j"), nan)}
    p = np.einsum("ij,ij->i", a, np.asarray(record["root_vel"], float)[m])
    pos = np.maximum(p, 0.0)
    work, pwork = float(_trapz(p, t)), float(_trapz(pos, t))
    span = float(t[-1] - t[0])
    period = float(meta.get("period") or nan)
    per_cycle = period / span if span > 0 else nan
    return {**out, "power_mean_w": work / span if span > 0 else nan,
            "power_positive_mean_w": pwork / span if span > 0 else nan,
            "work_j": work, "positive_work_j": pwork,
            "work_per_cycle_j": work * per_cycle, "positive_work_per_cycle_j": pwork * per_cycle}


def grf_peaks(record, meta, warmup: float | None = None) -> dict[str, list[float]]:
    """Per foot [right, left]: peak vertical ground reaction force (body weights) and the largest
    loading rate (BW/s, steepest rise of the vertical force over one recorded interval), after
    ``warmup`` (default: a tenth of the reference period, or 0.1 s: the landing after reset)."""
    if "grf" not in record:
        return {}
    if warmup is None:
        warmup = 0.1 * float(meta.get("period") or 1.0)
    m = _mask(record, meta, warmup)
    fz = np.asarray(record["grf"], float)[m][:, :, 2] / float(meta.get("body_weight_n", float("nan")))
    t = _time(record, meta)[m]
    rate = np.diff(fz, axis=0) / np.diff(t)[:, None] if len(t) > 1 else np.full((1, 2), np.nan)
    return {"peak_vertical_bw": [_fmax(fz[:, k]) for k in range(2)],
            "loading_rate_bw_per_s": [_fmax(rate[:, k]) for k in range(2)]}


def start_landing_bw(record, meta, window: float = 0.3) -> float:
    """The larger foot's peak vertical GRF (body weights) over the episode's first ``window`` s:
    the landing after reset, to compare with the steady peaks of :func:`grf_peaks` (people walking
    at 1.25 m/s: 1.1-1.3 BW); NaN without a GRF record."""
    if "grf" not in record:
        return float("nan")
    t = _time(record, meta)
    sel = t - (t[0] if t.size else 0.0) <= window
    fz = np.asarray(record["grf"], float)[sel][:, :, 2] / float(meta.get("body_weight_n", float("nan")))
    return _fmax(fz.ravel())


def support_cost(record, meta, warmup: float = 0.0, lever_m: float = 1.0) -> float:
    """How much external support the human needed: RMS of the aid force magnitude (N) plus RMS of
    its moment magnitude over a ``lever_m`` lever (N m / m): 0 exactly when no aid acts."""
    s = aid_summary(record, meta, warmup)
    return s["force_rms_n"] + s["moment_rms_nm"] / lever_m


# ---------------------------------------------------------------- 9. across trials

def flatten(d: Mapping[str, Any], prefix: str = "", sep: str = "/") -> dict[str, Any]:
    """{"a": {"b": 1}, "c": [2, 3]} -> {"a/b": 1, "c/0": 2, "c/1": 3} (dm-tree's paths; numpy
    arrays are leaves)."""
    return {sep.join([prefix] * bool(prefix) + [str(k) for k in path]): leaf
            for path, leaf in tree.flatten_with_path(d)}


def over_trials(values: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Mean and SD across trials: {key: {"mean", "sd", "n"}} for flattened ("/") keys.

    Scalars (bools count as 0/1, so "fell" gives a fall rate): NaN/None trials are skipped and n
    counts the rest.  Arrays of equal shape: elementwise nanmean/nansd.  SD is the sample SD
    (ddof=1), 0 for a single trial.  Strings are ignored; arrays of unequal shape raise ValueError."""
    flat = [flatten(v) for v in values]
    keys = list(dict.fromkeys(k for f in flat for k in f))
    out: dict[str, dict[str, Any]] = {}
    for k in keys:
        vals = [f[k] for f in flat if k in f and f[k] is not None and not isinstance(f[k], str)]
        if not vals:
            continue
        arrs = [np.asarray(v, float) for v in vals]
        if arrs[0].ndim == 0:
            x = np.array([float(a) for a in arrs])
            x = x[np.isfinite(x)]
            nv = x.size
            mean = float(x.mean()) if nv else float("nan")
            sd = float(x.std(ddof=1)) if nv > 1 else (0.0 if nv else float("nan"))
            out[k] = {"mean": mean, "sd": sd, "n": int(nv)}
        else:
            if any(a.shape != arrs[0].shape for a in arrs):
                raise ValueError(f"over_trials: {k!r} has arrays of different shapes")
            x = np.stack(arrs)
            with warnings.catch_warnings():  # all-NaN columns are fine: they give NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                nv = np.sum(np.isfinite(x), axis=0)
                mean = np.nanmean(x, axis=0)
                sd = np.nanstd(x, axis=0, ddof=1) if len(x) > 1 else np.zeros_like(mean)
            out[k] = {"mean": mean, "sd": np.where(nv > 1, sd, np.where(nv == 1, 0.0, np.nan)),
                      "n": len(x)}
    return out


# ---------------------------------------------------------------- 10. headline numbers

def _json_float(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None   # strict JSON has no NaN


def summarize(record, meta, warmup: float = 0.0) -> dict[str, Any]:
    """Flat, JSON-serializable headline numbers (NaN -> None).

    Keys: duration_s, fell, joint_rms_rad, per_joint_rms_rad/<joint> (rad), muscle_effort (N^2 s),
    peak_strap_force_n, mean_strap_force_n, peak_strap_force_n/<cuff> (N), aid_force_rms_bw,
    aid_force_peak_bw, aid_moment_rms_nm, alignment_distance_mean_m / alignment_angle_mean_rad
    (over all pairs) and .../<type> and .../<pair>, device_positive_work_j, device_negative_work_j
    (J), joint_load_peak_bw/<joint>, and start_landing_bw (the peak foot load in the first 0.3 s,
    the landing after reset).  Sections whose inputs are missing are left out."""
    out: dict[str, Any] = {}
    t = _time(record, meta)
    out["duration_s"] = float(t[-1] - t[0]) if t.size else 0.0
    if "fell" in meta:
        out["fell"] = bool(meta["fell"])
    if "human_q" in record and "ref_q" in record:
        te = tracking_error(record, meta, warmup=warmup)
        out["joint_rms_rad"] = te["rms_rad"]
        out.update({f"per_joint_rms_rad/{j}": v for j, v in te["per_joint_rms_rad"].items()})
    if "muscle_force" in record:
        out["muscle_effort"] = muscle_effort(record, meta, warmup)
    if "strap_tension" in record:
        ps = peak_strap_force(record, meta, warmup)
        out["peak_strap_force_n"], out["mean_strap_force_n"] = ps["peak_n"], ps["mean_n"]
        out.update({f"peak_strap_force_n/{c}": v["peak_n"] for c, v in ps["per_cuff"].items()})
    if "aid" in record:
        a = aid_summary(record, meta, warmup)
        out["aid_force_rms_bw"], out["aid_force_peak_bw"] = a["force_rms_bw"], a["force_peak_bw"]
        out["aid_moment_rms_nm"] = a["moment_rms_nm"]
        for k, v in aid_work(record, meta, warmup).items():
            if isinstance(v, list):
                out.update({f"aid_{k}/{axis}": x for axis, x in zip("xyz", v)})
            else:
                out[f"aid_{k}"] = v
    al = axis_alignment(record, meta)
    if al:
        s = alignment_summary(al, _mask(record, meta, warmup))
        out["alignment_distance_mean_m"] = _fmean([v["distance_mean_m"] for v in s["pairs"].values()])
        out["alignment_angle_mean_rad"] = _fmean([v["angle_mean_rad"] for v in s["pairs"].values()])
        for group in ("types", "pairs"):
            for name, v in s[group].items():
                out[f"alignment_distance_mean_m/{name}"] = v["distance_mean_m"]
                out[f"alignment_angle_mean_rad/{name}"] = v["angle_mean_rad"]
    if meta.get("pairs") and "device_torque" in record:
        dp = device_power(record, meta, warmup)
        out["device_positive_work_j"] = dp["positive_work_j"]
        out["device_negative_work_j"] = dp["negative_work_j"]
    if "joint_load" in record and meta.get("load_joints"):
        for j, v in joint_loads_summary(record, meta, warmup).items():
            out[f"joint_load_peak_bw/{j}"] = v["force_peak_bw"]
        for j, v in joint_loads_summary(record, meta, warmup, "joint_contact_load").items():
            out[f"joint_contact_peak_bw/{j}"] = v["force_peak_bw"]
    if "grf" in record:
        out["start_landing_bw"] = start_landing_bw(record, meta)
    return {k: (_json_float(v) if isinstance(v, (float, np.floating, int, np.integer))
                and not isinstance(v, bool) else v) for k, v in out.items()}


def reference_phase(record: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> np.ndarray:
    """Gait phase in [0, 1) of the reference at each recorded sample: time over the reference period
    plus the reference's own phase offset (meta "ref_phase", a cycle fraction), so trials that start
    at different phases line up."""
    period = float(meta["period"])
    return np.mod(np.asarray(record["t"], float) / period + float(meta.get("ref_phase", 0.0)), 1.0)
