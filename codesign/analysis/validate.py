"""How realistic is the digital human?  Tracking validation over trials with different initial
phases, and push recovery.  Both write summary.json and a figure."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..errors import CodesignError
from ..interfaces import MAJOR_JOINTS
from ..progress import Progress
from ..sim.jobs import Job, run_jobs, setup_for
from ..sim.rollout import Push
from ..sim.setup import SetupSpec
from . import metrics

FIGURE_JOINTS = ("hip_flexion", "knee_angle", "ankle_angle", "shoulder_elevation", "elbow_flexion")
RECOVERY_THRESHOLD = 0.05   # rad, RMS over the major joints


def _major(meta) -> list[str]:
    return [j for j in meta["human_joints"] if j in MAJOR_JOINTS]


def _phase_profiles(record, meta, n_bins=50):
    """Per-joint simulated and reference angle averaged into gait-phase bins (phase of the reference,
    0 = its start), so trials with different start phases line up."""
    phase = metrics.reference_phase(record, meta)
    bins = np.minimum((phase * n_bins).astype(int), n_bins - 1)
    sim = np.full((n_bins, record["human_q"].shape[1]), np.nan)
    ref = np.full_like(sim, np.nan)
    for b in range(n_bins):
        sel = bins == b
        if sel.any():
            sim[b], ref[b] = record["human_q"][sel].mean(0), record["ref_q"][sel].mean(0)
    return sim, ref


def start_time(ref, fraction: float) -> float:
    """Reference time at which trial ``fraction`` starts: the cycle phase ``fraction`` exactly, whatever
    phase offset the task already gave the reference (file trials carry ``phase = i / trials``; adding
    ``i / trials`` of a period on top made trials i and i + trials/2 start at the same phase)."""
    period = float(getattr(ref, "period", 0.0) or 0.0)
    return ((fraction - float(getattr(ref, "phase", 0.0))) % 1.0) * period


def _trial_summary(record, meta, joints):
    te = metrics.tracking_error(record, meta, joints=joints)
    aid = metrics.aid_summary(record, meta)
    return {"fell": bool(meta["fell"] or meta["diverged"]), "reason": meta["reason"],
            "duration_s": meta["duration_s"], "wall_s": meta["wall_s"], "joint_rms_rad": te["rms_rad"],
            "per_joint_rms_rad": te["per_joint_rms_rad"], **{f"aid_{k}": v for k, v in aid.items()}}


def validate_tracking(spec: SetupSpec, trials: int, cycles: float, out: Path, workers=None,
                      scheduler=None) -> dict:
    setup = setup_for(spec)
    refs = setup.references
    jobs = []
    for i in range(trials):
        ref = refs[i % len(refs)]
        jobs.append(Job(trial=i, t0=start_time(ref, i / trials), duration=cycles * ref.period))
    bar = Progress(trials, "validate tracking", unit="trial")
    done = []
    t_wall = time.perf_counter()
    results = run_jobs(spec, jobs, workers, scheduler, on_done=lambda i, m: (done.append(i), bar.set(len(done))))
    bar.close()
    wall = time.perf_counter() - t_wall
    joints = _major(results[0][1])
    per = [_trial_summary(r, m, joints) for r, m in results]
    sim_s = sum(p["duration_s"] for p in per)
    summary = {
        "human": spec.human, "device": spec.device, "human_controller": spec.human_controller,
        "reference": spec.task_options.get("reference") or "built-in normative gait",
        "reference_variants": sorted({getattr(r, "name", "") for r in refs}),
        "trials": trials, "cycles": cycles, "fell_trials": int(sum(p["fell"] for p in per)),
        "joint_rms_rad": float(np.mean([p["joint_rms_rad"] for p in per])),
        "per_joint_rms_rad": {j: float(np.mean([p["per_joint_rms_rad"][j] for p in per])) for j in joints},
        "balance_aid_force_rms_bw": float(np.mean([p["aid_force_rms_bw"] for p in per])),
        "balance_aid_force_peak_bw": float(np.max([p["aid_force_peak_bw"] for p in per])),
        "balance_aid_force_rms_n": float(np.mean([p["aid_force_rms_n"] for p in per])),
        "balance_aid_moment_rms_nm": float(np.mean([p["aid_moment_rms_nm"] for p in per])),
        "balance_aid_moment_peak_nm": float(np.max([p["aid_moment_peak_nm"] for p in per])),
        "wall_s_per_sim_s": float(sum(p["wall_s"] for p in per) / max(sim_s, 1e-9)),
        "elapsed_wall_s": wall, "per_trial": per,
        "mean_sd_over_trials": metrics.over_trials(per),
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    profiles = [_phase_profiles(r, m) for r, m in results]
    _plot_tracking(profiles, results[0][1]["human_joints"], out / "tracking.png", summary)
    np.savez_compressed(out / "profiles.npz", sim=np.stack([p[0] for p in profiles]),
                        ref=np.stack([p[1] for p in profiles]), joints=np.array(results[0][1]["human_joints"]))
    return summary


def _plot_tracking(profiles, joints, path, summary):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sim = np.rad2deg(np.stack([p[0] for p in profiles]))
    ref = np.rad2deg(np.stack([p[1] for p in profiles]))
    x = np.linspace(0, 100, sim.shape[1], endpoint=False)
    names = [j for j in FIGURE_JOINTS if f"{j}_r" in joints]
    fig, axes = plt.subplots(len(names), 2, figsize=(9, 2.2 * len(names)), squeeze=False, sharex=True)
    for r, name in enumerate(names):
        for c, side in enumerate("rl"):
            ax = axes[r, c]
            k = joints.index(f"{name}_{side}")
            m, s = np.nanmean(sim[:, :, k], 0), np.nanstd(sim[:, :, k], 0)
            ax.fill_between(x, m - s, m + s, color="C0", alpha=0.3, lw=0)
            ax.plot(x, m, color="C0", label="simulated (mean ± sd)")
            ax.plot(x, np.nanmean(ref[:, :, k], 0), "k--", label="reference")
            ax.set_title(f"{name.replace('_', ' ')} ({'right' if side == 'r' else 'left'})", fontsize=9)
            ax.set_ylabel("angle (deg)")
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("gait cycle (% of reference period)")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{summary['human']}: tracking over {summary['trials']} trials, joint RMS "
                 f"{np.rad2deg(summary['joint_rms_rad']):.2f} deg, falls {summary['fell_trials']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def recovery_time(record, meta, push_end: float, threshold=RECOVERY_THRESHOLD) -> float:
    """Seconds after the push ends until the major-joint RMS error stays below ``threshold`` to the
    end of the episode; NaN if it never does (or the human fell)."""
    joints = [meta["human_joints"].index(j) for j in _major(meta)]
    err = np.sqrt(np.nanmean((record["human_q"][:, joints] - record["ref_q"][:, joints]) ** 2, axis=1))
    t = record["t"] - meta["t0"]
    after = t >= push_end
    bad = np.where(after & (err >= threshold))[0]
    if meta["fell"] or meta["diverged"]:
        return float("nan")
    if len(bad) == 0:
        return 0.0
    last = bad[-1]
    if last == len(t) - 1:
        return float("nan")
    return float(t[last + 1] - push_end)


def validate_push(spec: SetupSpec, forces, duration: float, trials: int, out: Path, settle=0.5,
                  after=1.5, workers=None, scheduler=None) -> dict:
    if duration <= 0:
        raise CodesignError("--duration must be > 0")
    setup = setup_for(spec)
    fwd = setup.comp.geometry.forward
    refs = setup.references
    jobs, keys = [], []
    for f in forces:
        for i in range(trials):
            ref = refs[i % len(refs)]
            push = Push("pelvis", tuple(float(f) * fwd), settle, duration)
            jobs.append(Job(trial=i, t0=start_time(ref, i / trials), duration=settle + duration + after,
                            pushes=(push,)))
            keys.append(f)
    bar = Progress(len(jobs), "validate push", unit="episode")
    done = []
    results = run_jobs(spec, jobs, workers, scheduler, on_done=lambda i, m: (done.append(i), bar.set(len(done))))
    bar.close()
    per_force = {}
    for f in forces:
        rows = [(r, m) for (r, m), k in zip(results, keys) if k == f]
        rec = [recovery_time(r, m, settle + duration) for r, m in rows]
        falls = sum(bool(m["fell"] or m["diverged"]) for _, m in rows)
        aids = []
        for r, m in rows:
            t = r["t"] - m["t0"]
            w = (t >= settle) & (t <= settle + duration + 0.5)
            a = np.linalg.norm(r["aid"][w, :3], axis=1) if w.any() else np.zeros(1)
            aids.append((np.sqrt(np.mean(a ** 2)), a.max()))
        ok = [x for x in rec if np.isfinite(x)]
        per_force[str(f)] = {"force_n": float(f), "recovery_mean_s": float(np.mean(ok)) if ok else None,
                             "recovery_sd_s": float(np.std(ok)) if ok else None,
                             "recovered_trials": len(ok), "falls": int(falls), "trials": trials,
                             "aid_force_rms_during_push_n": float(np.mean([a[0] for a in aids])),
                             "aid_force_peak_during_push_n": float(np.max([a[1] for a in aids])),
                             "recovery_s": rec}
    bw = setup.comp.ctx.body_weight
    summary = {"human": spec.human, "human_controller": spec.human_controller, "duration_s": duration,
               "settle_s": settle, "threshold_rad": RECOVERY_THRESHOLD, "body_weight_n": bw,
               "direction": "positive = forward", "per_force": per_force,
               "definition": "recovery time = time from the end of the push until the RMS error over the "
                             "major joints stays below threshold to the end of the episode"}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    _plot_push(summary, out / "push_recovery.png")
    return summary


def _plot_push(summary, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = sorted(summary["per_force"].values(), key=lambda r: r["force_n"])
    f = np.array([r["force_n"] for r in rows])
    m = np.array([np.nan if r["recovery_mean_s"] is None else r["recovery_mean_s"] for r in rows])
    s = np.array([np.nan if r["recovery_sd_s"] is None else r["recovery_sd_s"] for r in rows])
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.fill_between(f, m - s, m + s, color="C1", alpha=0.3, lw=0, label="± sd over trials")
    ax.plot(f, m, "o-", color="C1", label="mean recovery time")
    for r in rows:
        if r["falls"] or r["recovered_trials"] < r["trials"]:
            ax.annotate(f"{r['trials'] - r['recovered_trials']} not recovered", (r["force_n"], 0),
                        fontsize=7, rotation=90, va="bottom", ha="center", color="red")
    ax.axhline(0.5, color="k", ls=":", lw=1, label="0.5 s target")
    ax.set_xlabel("pelvis push force (N, + forward), %.2f s" % summary["duration_s"])
    ax.set_ylabel("recovery time (s)")
    ax.set_title(f"{summary['human']}: push recovery (error < {summary['threshold_rad']} rad)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
