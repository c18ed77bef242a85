"""Gait figures of an episode record, for every human controller: speed, cadence, step length, the
net metabolic rate and cost of transport, the vertical GRF's two humps per stance, and sagittal
hip / knee / ankle angles over the gait cycle against the reference (the built-in normative gait
when the task walks it), and the muscles' positive and negative mechanical work rates (W/kg) with
their cancellation index (``metrics.muscle_power``: how much of the positive work antagonists
absorb).  Pure functions of (record, meta): no simulation.

Normal ranges quoted with the numbers (docs/reflex-human.md): adults at a self-selected speed walk
1.2-1.4 m/s with a cadence of 100-120 steps/min and steps of 0.6-0.8 m (Perry & Burnfield 2010);
vertical GRF per foot peaks at 1.0-1.3 BW twice per stance (Winter 2009)."""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from . import metabolics, metrics

SAGITTAL = ("hip_flexion", "knee_angle", "ankle_angle")
NORMAL = {"speed_m_s": (1.2, 1.4), "cadence_steps_per_min": (100.0, 120.0), "step_length_m": (0.6, 0.8),
          "grf_peak_bw": (1.0, 1.3)}


def _strikes(record, meta, k: int) -> np.ndarray:
    if "grf" not in record or not np.size(record["grf"]):
        return np.zeros(0, int)
    return metrics.heel_strikes(np.asarray(record["grf"])[:, k, 2], metrics.sample_dt(record, meta))


def alternating(strikes_r: np.ndarray, strikes_l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The strikes that are steps: a foot's strike counts only once the other foot has struck since
    its last counted one.  A foot that lands again without the other foot landing in between
    (a bounce off the stance foot, a stumble's re-contact) is still in the same step; counted, it
    doubled the cadence and halved the step length of walkers whose feet bounce."""
    events = sorted([(int(i), 0) for i in strikes_r] + [(int(i), 1) for i in strikes_l])
    kept: tuple[list[int], list[int]] = ([], [])
    last = None
    for i, foot in events:
        if foot != last:
            kept[foot].append(i)
            last = foot
    return np.asarray(kept[0], int), np.asarray(kept[1], int)


def landing_ahead(record, meta, strikes: np.ndarray, k: int) -> np.ndarray:
    """Of foot ``k``'s strikes, those where its heel lands ahead of the other foot's along
    meta["forward"]: a swinging foot that scuffs the ground behind the stance foot is not a step.
    All of them where the record has no heel positions."""
    if "foot_pos" not in record or not len(strikes):
        return strikes
    x = np.asarray(record["foot_pos"], float)
    fwd = np.asarray(meta.get("forward", (1.0, 0.0, 0.0)), float)
    fwd = fwd / max(1e-12, float(np.linalg.norm(fwd)))
    ahead = (x[strikes, k] - x[strikes, 1 - k]) @ fwd
    return strikes[~(ahead <= 0.0)]            # NaN (no heel) keeps the strike


def _steps(record, meta, strikes=None) -> tuple[np.ndarray, np.ndarray]:
    """Each foot's strikes (``strikes``: both feet's :func:`_strikes`, computed here if not given)
    that are steps: landing ahead of the other foot (:func:`landing_ahead`), and alternating
    (:func:`alternating`)."""
    if strikes is None:
        strikes = [_strikes(record, meta, k) for k in (0, 1)]
    return alternating(*(landing_ahead(record, meta, strikes[k], k) for k in (0, 1)))


def _cycles(record, meta, side: str, steps=None) -> list[tuple[int, int]]:
    """Heel strike to heel strike of ``side``, the other foot striking in between (:func:`alternating`;
    ``steps``: :func:`_steps`, computed here if not given); none without two strikes (no fallback
    to the reference's period: a human that walks by itself keeps its own cadence)."""
    hs = (steps if steps is not None else _steps(record, meta))[{"r": 0, "l": 1}[side[0].lower()]]
    return [(int(a), int(b)) for a, b in zip(hs[:-1], hs[1:])]


def _reference_cycle(record, meta, i: int) -> np.ndarray:
    """The reference's angle ``i`` (record ``ref_q`` column) binned by the reference's phase into
    101 points (0 = its start; NaN in an empty bin, or without a reference)."""
    ref = np.full(101, np.nan)
    if "ref_q" in record and meta.get("period"):
        b = np.minimum((metrics.reference_phase(record, meta) * 101).astype(int), 100)
        r = np.asarray(record["ref_q"])[:, i]
        for n in range(101):
            sel = b == n
            if sel.any():
                ref[n] = float(np.nanmean(r[sel]))
    return ref


def stances(fz_bw: np.ndarray, strikes: np.ndarray, threshold: float = 0.05) -> list[np.ndarray]:
    """The vertical force (BW) of each complete stance: from a strike until it falls below
    ``threshold``, at least six samples."""
    out = []
    for s in strikes:
        off = np.flatnonzero(fz_bw[s:] < threshold)
        if off.size and off[0] >= 6:
            out.append(fz_bw[s:s + off[0]])
    return out


def stance_humps(fz_bw: np.ndarray, strikes: np.ndarray, threshold: float = 0.05) -> list[tuple[float, float, bool]]:
    """Per complete stance (:func:`stances`): the first and second half's peaks and whether it has
    two humps (a dip between them at least 5 % below the smaller peak)."""
    out = []
    for seg in stances(fz_bw, strikes, threshold):
        h = len(seg) // 2
        p1, p2 = float(seg[:h].max()), float(seg[h:].max())
        i1, i2 = int(seg[:h].argmax()), h + int(seg[h:].argmax())
        dip = float(seg[i1:i2 + 1].min()) if i2 > i1 else min(p1, p2)
        out.append((p1, p2, dip < 0.95 * min(p1, p2)))
    return out


def cycle_profiles(record, meta, side: str = "r") -> dict[str, dict[str, np.ndarray]]:
    """Sagittal angles over the gait cycle (101 points, 0 = heel strike of ``side``), simulated
    (mean over the complete cycles) and reference (the reference's angles binned by its phase,
    0 = its start: the normative gait starts at right heel strike).  Empty without heel strikes."""
    cycles = _cycles(record, meta, side)
    if not cycles or "human_q" not in record:
        return {}
    joints = list(meta["human_joints"])
    out = {}
    for j in SAGITTAL:
        name = f"{j}_{side}"
        if name not in joints:
            continue
        i = joints.index(name)
        sim = metrics.normalize_to_cycle(record["human_q"][:, i], cycles).mean(axis=0)
        out[j] = {"sim": sim, "ref": _reference_cycle(record, meta, i)}
    return out


def cycle_rms(record: Mapping[str, Any], meta: Mapping[str, Any]) -> float:
    """RMS (rad) of the sagittal hip, knee and ankle angles of each leg over each of its complete
    gait cycles (from its own heel strike) against the reference's right-leg angles binned by the
    reference's phase (0 = right heel strike): the gait's shape, whatever its cadence and phase.
    NaN without a reference or a complete cycle."""
    if "ref_q" not in record or "human_q" not in record or not meta.get("period") or not len(record["t"]):
        return float("nan")
    joints = list(meta["human_joints"])
    steps = _steps(record, meta)
    cycles = {side: _cycles(record, meta, side, steps) for side in "rl"}
    sq = []
    for j in SAGITTAL:
        if f"{j}_r" not in joints:
            continue
        ref = _reference_cycle(record, meta, joints.index(f"{j}_r"))
        for side in "rl":
            if f"{j}_{side}" in joints and cycles[side]:
                sim = metrics.normalize_to_cycle(np.asarray(record["human_q"])[:, joints.index(f"{j}_{side}")],
                                                 cycles[side])
                sq.append(((sim - ref[None, :]) ** 2).ravel())
    if not sq:
        return float("nan")
    e = np.concatenate(sq)
    return float(np.sqrt(np.nanmean(e))) if np.isfinite(e).any() else float("nan")


def gait_summary(record: Mapping[str, Any], meta: Mapping[str, Any], warmup: float = 0.0) -> dict[str, Any]:
    """Headline gait numbers after ``warmup`` s (keys in the module docstring; NaN where a figure
    cannot be measured, e.g. fewer than two heel strikes)."""
    rec = metrics.after_warmup(record, meta, warmup) if warmup else record
    out: dict[str, Any] = {}
    try:
        met = metabolics.metabolic_rate(rec, meta)
        out["net_metabolic_w_per_kg"] = met["mean_w_per_kg"]["net"]
        out["cost_of_transport_j_per_kg_m"] = met["net_cost_of_transport"]
        out["speed_m_s"] = met["speed_m_s"]
        # the muscles' mechanical work rate, and how much of it antagonists undo (metrics.muscle_power)
        mp = metrics.muscle_power(rec, meta)
        out["muscle_positive_w_per_kg"] = mp["positive_w"] / met["body_mass_kg"]
        out["muscle_negative_w_per_kg"] = mp["negative_w"] / met["body_mass_kg"]
        out["muscle_cancellation"] = mp["cancellation"]
    except Exception:  # noqa: BLE001 - a record without muscle states (no muscles): no energy figures
        out["speed_m_s"] = metabolics.forward_speed(rec, meta)
    t = np.asarray(rec["t"], float)
    strikes = [_strikes(rec, meta, k) for k in (0, 1)]
    steps = _steps(rec, meta, strikes)
    times = np.sort(np.concatenate([t[s] for s in steps])) if len(t) else np.zeros(0)
    if len(times) >= 2:
        step_time = float(np.median(np.diff(times)))
        out["cadence_steps_per_min"] = 60.0 / step_time
        out["step_length_m"] = out["speed_m_s"] * step_time if math.isfinite(out["speed_m_s"]) else float("nan")
    else:
        out["cadence_steps_per_min"] = out["step_length_m"] = float("nan")
    if "grf" in rec and meta.get("body_weight_n"):
        fz = np.asarray(rec["grf"], float)[:, :, 2] / float(meta["body_weight_n"])
        humps = [h for k in (0, 1) for h in stance_humps(fz[:, k], strikes[k])]
        out["stances"] = len(humps)
        out["grf_peak1_bw"] = float(np.mean([h[0] for h in humps])) if humps else float("nan")
        out["grf_peak2_bw"] = float(np.mean([h[1] for h in humps])) if humps else float("nan")
        out["grf_peak_bw"] = float(np.mean([max(h[0], h[1]) for h in humps])) if humps else float("nan")
        out["grf_two_humps_fraction"] = float(np.mean([h[2] for h in humps])) if humps else float("nan")
    prof = cycle_profiles(rec, meta)
    for j, c in prof.items():
        ok = np.isfinite(c["sim"]) & np.isfinite(c["ref"])
        if ok.sum() > 10 and np.std(c["ref"][ok]) > 0 and np.std(c["sim"][ok]) > 0:
            out[f"normative_r/{j}"] = float(np.corrcoef(c["sim"][ok], c["ref"][ok])[0, 1])
            out[f"normative_rms_deg/{j}"] = float(np.degrees(np.sqrt(np.mean((c["sim"][ok] - c["ref"][ok]) ** 2))))
    return out


def excitation_cycles(record, meta, side: str = "r") -> dict[str, np.ndarray]:
    """Mean excitation over the gait cycle (101 points from heel strike of ``side``) per muscle of
    that side, averaged over the complete cycles: the on/off timing an EMG would show."""
    cycles = _cycles(record, meta, side)
    if not cycles or "excitation" not in record:
        return {}
    ex = metrics.normalize_to_cycle(record["excitation"], cycles).mean(axis=0)
    return {n: ex[:, i] for i, n in enumerate(meta["muscles"]) if n.endswith(f"_{side}")}


#: muscles shown in the figure's excitation panel (those with published EMG timing in walking)
EMG_MUSCLES = ("glmax1", "glmed1", "iliacus", "recfem", "vaslat", "bflh", "bfsh", "gasmed", "soleus", "tibant")
#: when each is on in people's level walking (% of the gait cycle from heel strike), approximately as
#: Perry & Burnfield (2010, Gait Analysis, 2nd ed.) chart the surface and wire EMG of normal walking;
#: drawn over the simulated excitation for the timing, not fitted to
EMG_ON = {"glmax1": ((0, 12), (95, 100)), "glmed1": ((0, 30), (95, 100)), "iliacus": ((50, 75),),
          "recfem": ((55, 65),), "vaslat": ((0, 15), (95, 100)), "bflh": ((0, 5), (80, 100)),
          "bfsh": ((65, 82),), "gasmed": ((10, 50),), "soleus": ((8, 52),), "tibant": ((0, 12), (55, 100))}


def plot_gait(episodes, path, title: str) -> bool:
    """Sagittal angles over the gait cycle against the reference, the vertical GRF per stance, and the
    excitation of the main leg muscles over the cycle, from ``episodes`` [(record, meta)] (complete
    cycles only); False when no episode had two heel strikes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    prof = [cycle_profiles(r, m) for r, m in episodes]
    prof = [p for p in prof if p]
    if not prof:
        return False
    x = np.linspace(0, 100, 101)
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.4))
    for c, j in enumerate(SAGITTAL):
        ax = axes[0, c]
        sims = np.degrees(np.stack([p[j]["sim"] for p in prof if j in p]))
        refs = np.degrees(np.stack([p[j]["ref"] for p in prof if j in p]))
        ax.fill_between(x, sims.mean(0) - sims.std(0), sims.mean(0) + sims.std(0), color="C0", alpha=0.3, lw=0)
        ax.plot(x, sims.mean(0), color="C0", label="simulated (mean ± sd over trials)")
        ax.plot(x, np.nanmean(refs, 0), "k--", label="reference")
        ax.set_title(f"{j.replace('_', ' ')} (right)", fontsize=9)
        ax.set_xlabel("gait cycle (%)")
        ax.set_ylabel("deg")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    ax = axes[1, 0]
    for rec, meta in episodes:
        if "grf" not in rec:
            continue
        fz = np.asarray(rec["grf"])[:, 0, 2] / float(meta["body_weight_n"])
        for seg in stances(fz, _strikes(rec, meta, 0)):
            ax.plot(np.linspace(0, 100, len(seg)), seg, color="C1", alpha=0.3, lw=1)
    ax.axhspan(1.0, 1.3, color="0.85", zorder=0, label="people's peaks, 1.0-1.3 BW")
    ax.set_title("vertical GRF, right foot, each stance", fontsize=9)
    ax.set_xlabel("stance (%)")
    ax.set_ylabel("BW")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ex = [excitation_cycles(r, m) for r, m in episodes]
    ex = [e for e in ex if e]
    ax = axes[1, 1]
    if ex:
        names = [n for n in EMG_MUSCLES if f"{n}_r" in ex[0]]
        img = np.stack([np.mean([e[f"{n}_r"] for e in ex], axis=0) for n in names])
        im = ax.imshow(img, aspect="auto", extent=(0, 100, len(names) - 0.5, -0.5), vmin=0, vmax=1, cmap="viridis")
        ax.set_yticks(range(len(names)), names, fontsize=7)
        for row, n in enumerate(names):
            for a, b in EMG_ON.get(n, ()):
                ax.plot((a, b), (row + 0.32, row + 0.32), color="red", lw=2.2, solid_capstyle="butt")
        fig.colorbar(im, ax=ax, fraction=0.05, label="excitation")
    ax.set_title("excitation over the gait cycle (right)\nred: people's EMG on (Perry & Burnfield 2010)", fontsize=9)
    ax.set_xlabel("gait cycle (%)")
    ax = axes[1, 2]
    summaries = [gait_summary(r, m, min(1.0, 0.25 * float(m.get("duration_s", 4.0)))) for r, m in episodes]
    lines = []
    for key, label in (("speed_m_s", "speed m/s"), ("cadence_steps_per_min", "cadence steps/min"),
                       ("step_length_m", "step length m"), ("net_metabolic_w_per_kg", "net metabolic W/kg"),
                       ("cost_of_transport_j_per_kg_m", "CoT J/(kg m)"), ("grf_peak1_bw", "GRF hump 1 BW"),
                       ("grf_peak2_bw", "GRF hump 2 BW")):
        v = np.array([s.get(key, np.nan) for s in summaries], float)
        v = v[np.isfinite(v)]
        lo_hi = NORMAL.get(key) or (NORMAL["grf_peak_bw"] if key.startswith("grf") else None)
        ref = f"  (people {lo_hi[0]:g}-{lo_hi[1]:g})" if lo_hi else ""
        lines.append(f"{label}: {v.mean():.3g} ± {v.std():.2g}{ref}" if v.size else f"{label}: n/a")
    ax.text(0.02, 0.98, "\n".join(lines), va="top", fontsize=8, family="monospace", transform=ax.transAxes)
    ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
