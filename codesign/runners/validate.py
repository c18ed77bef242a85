"""How realistic is the digital human?  Tracking validation over trials with different initial
phases, and push recovery.  Both write summary.json and a figure."""
from __future__ import annotations

import json
import time
from pathlib import Path

import matplotlib
import numpy as np

from ..errors import CodesignError
from ..interfaces import MAJOR_JOINTS
from ..progress import Progress
from ..sim.jobs import Job, run_jobs, setup_for
from ..sim.rollout import Push
from ..sim.setup import SetupSpec
from ..analysis import forceplates, gait, metrics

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
    return ((fraction - float(ref.phase)) % 1.0) * period


#: noise seeds of validation trials: trial i of seed s draws 1_000_000 (s + 1) + i, apart from a fit's
#: repeats (``jobs.repeat_seed``: 1000 i + r, ``--repeats``), so perturbed validation starts are held out from a fit's
NOISE_SEED_BASE = 1_000_000


def trial_jobs(refs, design: dict, trials: int, cycles: float, warmup: float = 0.0,
               same_start: bool = False, start_noise: float = 0.0, seed: int = 0) -> list[Job]:
    """Trial i starts at cycle phase i / trials of reference variant i (:func:`start_time`: file
    references already carry a phase offset) and runs ``warmup`` s (cut before measuring) plus
    ``cycles`` periods.  ``same_start``: every trial starts at its variant's own start (t0 = 0), so
    trials differ by the variant's initial state only (a walker that walks by itself, e.g.
    ``reflex``, is fitted from such starts; starting it mid-stride in a reference's pose is gait
    initiation from a foreign state).  ``start_noise``: SD (rad/s, m/s) of normal noise on each
    trial's start joint speeds, its own draw per trial and ``seed`` (trials from one variant's start
    then differ by the perturbation)."""
    return [Job(trial=i, t0=0.0 if same_start else start_time(refs[i % len(refs)], i / trials),
                duration=warmup + cycles * refs[i % len(refs)].period, design=design,
                start_noise=float(start_noise), noise_seed=NOISE_SEED_BASE * (int(seed) + 1) + i if start_noise else 0)
            for i in range(trials)]


def _trial_summary(record, meta, joints):
    te = metrics.tracking_error(record, meta, joints=joints)
    aid = {**metrics.aid_summary(record, meta), **metrics.aid_work(record, meta)}
    grf = metrics.grf_peaks(record, meta)
    # gait figures after the first second (the start), for every human controller
    figures = gait.gait_summary(record, meta, min(1.0, 0.25 * float(meta["duration_s"])))
    return {"gait": figures, "fell": bool(meta["fell"] or meta["diverged"]), "reason": meta["reason"],
            "duration_s": meta["duration_s"], "wall_s": meta["wall_s"], "joint_rms_rad": te["rms_rad"],
            "per_joint_rms_rad": te["per_joint_rms_rad"], **{f"aid_{k}": v for k, v in aid.items()},
            **{f"grf_{k}": v for k, v in grf.items()}}


def validate_tracking(spec: SetupSpec, trials: int, cycles: float, out: Path, workers=None,
                      scheduler=None, grf_files=(), same_start: bool = False, start_noise: float = 0.0,
                      seed: int = 0) -> dict:
    """``trials`` episodes of ``cycles`` gait cycles from evenly spread start phases; summary.json,
    tracking.png, and with ``grf_files`` (force-plate .mot files) grf.png: the simulated vertical
    GRF per foot over the gait cycle beside the measured one."""
    measured = [forceplates.measured_cycles(f) for f in grf_files]   # bad files fail before simulating
    setup = setup_for(spec)
    refs = setup.references
    jobs = trial_jobs(refs, {}, trials, cycles, same_start=same_start, start_noise=start_noise, seed=seed)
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
        "reference_variants": sorted({r.name for r in refs}),
        "trials": trials, "cycles": cycles, "starts": "variant starts" if same_start else "spread phases",
        "start_noise": float(start_noise), "seed": int(seed),
        "fell_trials": int(sum(p["fell"] for p in per)),
        "joint_rms_rad": float(np.mean([p["joint_rms_rad"] for p in per])),
        "per_joint_rms_rad": {j: float(np.mean([p["per_joint_rms_rad"][j] for p in per])) for j in joints},
        "balance_aid_force_rms_bw": float(np.mean([p["aid_force_rms_bw"] for p in per])),
        "balance_aid_force_peak_bw": float(np.max([p["aid_force_peak_bw"] for p in per])),
        "balance_aid_force_rms_n": float(np.mean([p["aid_force_rms_n"] for p in per])),
        "balance_aid_moment_rms_nm": float(np.mean([p["aid_moment_rms_nm"] for p in per])),
        "balance_aid_moment_peak_nm": float(np.max([p["aid_moment_peak_nm"] for p in per])),
        "balance_aid_force_mean_n": np.mean([p["aid_force_mean_n"] for p in per], axis=0).tolist(),
        "balance_aid_force_mean_bw": np.mean([p["aid_force_mean_bw"] for p in per], axis=0).tolist(),
        "balance_aid_forward_mean_bw": float(np.mean([p["aid_forward_mean_bw"] for p in per])),
        "balance_aid_power_mean_w": float(np.mean([p["aid_power_mean_w"] for p in per])),
        "balance_aid_power_positive_mean_w": float(np.mean([p["aid_power_positive_mean_w"] for p in per])),
        "balance_aid_work_per_cycle_j": float(np.mean([p["aid_work_per_cycle_j"] for p in per])),
        "balance_aid_positive_work_per_cycle_j": float(np.mean([p["aid_positive_work_per_cycle_j"] for p in per])),
        "grf_peak_vertical_bw": np.mean([p["grf_peak_vertical_bw"] for p in per], axis=0).tolist(),
        "grf_loading_rate_bw_per_s": np.mean([p["grf_loading_rate_bw_per_s"] for p in per], axis=0).tolist(),
        "gait": {k: v["mean"] for k, v in metrics.over_trials([p["gait"] for p in per]).items()},
        "wall_s_per_sim_s": float(sum(p["wall_s"] for p in per) / max(sim_s, 1e-9)),
        "elapsed_wall_s": wall, "per_trial": per,
        "mean_sd_over_trials": metrics.over_trials(per),
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    if measured:
        sim = forceplates.simulated_cycles(results)
        forceplates.plot_grf(sim, measured, out / "grf.png",
                             f"{spec.human}: vertical GRF per foot, simulated vs force plates")
        summary["grf_comparison"] = {
            "simulated_cycles": int(len(sim)),
            "simulated_peak_bw_mean": float(sim.max(1).mean()) if len(sim) else None,
            "measured": [{"file": m["file"], "weight_n": m["weight_n"], "peaks_bw": m["peaks_bw"]} for m in measured]}
        (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    profiles = [_phase_profiles(r, m) for r, m in results]
    _plot_tracking(profiles, results[0][1]["human_joints"], out / "tracking.png", summary)
    gait.plot_gait(results, out / "gait.png", f"{spec.human} + {spec.human_controller}: {trials} trials x "
                   f"{cycles:g} cycles, {summary['fell_trials']} fell (gait cycles from heel strikes)")
    np.savez_compressed(out / "profiles.npz", sim=np.stack([p[0] for p in profiles]),
                        ref=np.stack([p[1] for p in profiles]), joints=np.array(results[0][1]["human_joints"]))
    return summary


def _plot_tracking(profiles, joints, path, summary):
    matplotlib.use("Agg")     # before pyplot: no display needed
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


#: the pelvis forward speed has recovered when its deviation from the pre-push cycle (same phase,
#: smoothed over SPEED_SMOOTH_S) stays within this fraction of that cycle's mean speed
SPEED_TOLERANCE = 0.10
SPEED_SMOOTH_S = 0.1


def push_response(record, meta, push_start: float, push_end: float) -> dict:
    """What a push did, beyond the joint criterion: the peak joint deviation after the push starts
    (RMS over the major joints, and the largest single joint, rad), the pelvis forward speed against
    the same phase of the cycle before the push (peak deviation, m/s; the pre-push cycle mean), and
    the time after the push ends until that deviation stays within SPEED_TOLERANCE of the pre-push
    mean (NaN if it never does, or the human fell).  Needs a full reference period before the push."""
    t = np.asarray(record["t"], float) - meta["t0"]
    joints = [meta["human_joints"].index(j) for j in _major(meta)]
    dq = record["human_q"][:, joints] - record["ref_q"][:, joints]
    after_start = t >= push_start
    out = {"peak_joint_rms_dev_rad": float(np.nanmax(np.sqrt(np.nanmean(dq[after_start] ** 2, axis=1)))),
           "peak_joint_dev_rad": float(np.nanmax(np.abs(dq[after_start])))}
    period = float(meta["period"])
    fwd = np.asarray(meta["forward"], float)
    v = np.asarray(record["root_vel"], float)[:, :3] @ fwd
    k = max(1, int(round(SPEED_SMOOTH_S / float(meta["record_dt"]))))
    v = np.convolve(np.pad(v, (k // 2, k - 1 - k // 2), mode="edge"), np.ones(k) / k, mode="valid")
    pre = (t >= push_start - period) & (t < push_start)
    if push_start < period or pre.sum() < 3:
        raise CodesignError(f"push_response needs a full cycle ({period:.2f} s) before the push at {push_start} s")
    phase = np.mod(t / period, 1.0)
    order = np.argsort(phase[pre])
    v_pre = np.interp(phase, phase[pre][order], v[pre][order], period=1.0)
    dev = v - v_pre
    mean_pre = float(v[pre].mean())
    out.update(pre_push_speed_mps=mean_pre, peak_speed_dev_mps=float(np.max(np.abs(dev[after_start]))))
    if meta["fell"] or meta["diverged"]:
        out["speed_recovery_s"] = float("nan")
        return out
    bad = np.where((t >= push_end) & (np.abs(dev) > SPEED_TOLERANCE * abs(mean_pre)))[0]
    if len(bad) == 0:
        out["speed_recovery_s"] = 0.0
    elif bad[-1] == len(t) - 1:
        out["speed_recovery_s"] = float("nan")
    else:
        out["speed_recovery_s"] = float(t[bad[-1] + 1] - push_end)
    return out


def validate_push(spec: SetupSpec, forces, duration: float, trials: int, out: Path, settle=None,
                  after=None, workers=None, scheduler=None, phases: int | None = None) -> dict:
    """Pelvis pushes of ``forces`` N (+ forward) for ``duration`` s, ``trials`` start phases each.
    The push comes after ``settle`` s (default 1.25 reference periods, so a whole cycle after the
    reset transient is there to compare the pelvis speed with); the episode goes on ``after`` s
    (default 2 periods) after it ends.

    ``phases`` (a human that walks by itself, e.g. ``reflex``): every trial starts at the reference's
    start instead, and trial i is pushed at gait phase (i mod phases) / phases, i.e. ``settle`` plus
    that fraction of a period, on reference variant i // phases: ``phases`` x (trials / phases)."""
    if duration <= 0:
        raise CodesignError("--duration must be > 0")
    setup = setup_for(spec)
    fwd = setup.comp.geometry.forward
    refs = setup.references
    period = float(refs[0].period)
    settle = 1.25 * period if settle is None else float(settle)
    after = 2.0 * period if after is None else float(after)
    jobs, keys = [], []
    for f in forces:
        for i in range(trials):
            ref = refs[i % len(refs)]
            if phases:
                at, t0, variant = settle + (i % phases) / phases * period, 0.0, i // phases
            else:
                at, t0, variant = settle, start_time(ref, i / trials), i
            push = Push("pelvis", tuple(float(f) * fwd), at, duration)
            jobs.append(Job(trial=variant, t0=t0, duration=at + duration + after, pushes=(push,)))
            keys.append(f)
    bar = Progress(len(jobs), "validate push", unit="episode")
    done = []
    results = run_jobs(spec, jobs, workers, scheduler, on_done=lambda i, m: (done.append(i), bar.set(len(done))))
    bar.close()
    per_force = {}
    for f in forces:
        rows = [(r, m) for (r, m), k in zip(results, keys) if k == f]
        starts = [float(m["pushes"][0]["start"]) for _, m in rows]     # when each trial was pushed
        rec = [recovery_time(r, m, at + duration) for (r, m), at in zip(rows, starts)]
        resp = [push_response(r, m, at, at + duration) for (r, m), at in zip(rows, starts)]
        falls = sum(bool(m["fell"] or m["diverged"]) for _, m in rows)
        aids = []
        for (r, m), at in zip(rows, starts):
            t = r["t"] - m["t0"]
            w = (t >= at) & (t <= at + duration + 0.5)
            a = np.linalg.norm(r["aid"][w, :3], axis=1) if w.any() else np.zeros(1)
            aids.append((np.sqrt(np.mean(a ** 2)), a.max()))
        ok = [x for x in rec if np.isfinite(x)]
        per_force[str(f)] = {"force_n": float(f), "recovery_mean_s": float(np.mean(ok)) if ok else None,
                             "recovery_sd_s": float(np.std(ok)) if ok else None,
                             "recovered_trials": len(ok), "falls": int(falls), "trials": trials,
                             "aid_force_rms_during_push_n": float(np.mean([a[0] for a in aids])),
                             "aid_force_peak_during_push_n": float(np.max([a[1] for a in aids])),
                             "recovery_s": rec,
                             "peak_joint_rms_dev_rad": float(np.mean([x["peak_joint_rms_dev_rad"] for x in resp])),
                             "peak_joint_dev_rad": float(np.max([x["peak_joint_dev_rad"] for x in resp])),
                             "peak_speed_dev_mps": float(np.mean([x["peak_speed_dev_mps"] for x in resp])),
                             "pre_push_speed_mps": float(np.mean([x["pre_push_speed_mps"] for x in resp])),
                             "speed_recovered_trials": int(sum(np.isfinite(x["speed_recovery_s"]) for x in resp)),
                             "speed_recovery_mean_s": _nanmean([x["speed_recovery_s"] for x in resp]),
                             "speed_recovery_s": [x["speed_recovery_s"] for x in resp],
                             "push_start_s": starts,
                             "start_t0_s": [float(m["t0"]) for _, m in rows]}
    bw = setup.comp.ctx.body_weight
    summary = {"human": spec.human, "human_controller": spec.human_controller, "duration_s": duration,
               "phases": phases, "period_s": period,
               "settle_s": settle, "threshold_rad": RECOVERY_THRESHOLD, "body_weight_n": bw,
               "direction": "positive = forward", "per_force": per_force,
               "after_s": after, "speed_tolerance": SPEED_TOLERANCE,
               "definition": "recovery time = time from the end of the push until the RMS error over the "
                             "major joints stays below threshold to the end of the episode; speed recovery "
                             "time = time from the end of the push until the pelvis forward speed "
                             f"(smoothed over {SPEED_SMOOTH_S} s) stays within {SPEED_TOLERANCE:.0%} of the "
                             "pre-push cycle mean of the same-phase pre-push speed"}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    _plot_push(summary, out / "push_recovery.png")
    return summary


def _nanmean(values) -> float | None:
    ok = [v for v in values if np.isfinite(v)]
    return float(np.mean(ok)) if ok else None


def _plot_push(summary, path):
    matplotlib.use("Agg")     # before pyplot: no display needed
    import matplotlib.pyplot as plt
    rows = sorted(summary["per_force"].values(), key=lambda r: r["force_n"])
    f = np.array([r["force_n"] for r in rows])

    def col(key):
        return np.array([np.nan if r.get(key) is None else r[key] for r in rows], float)

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    ax = axes[0]
    m, s = col("recovery_mean_s"), col("recovery_sd_s")
    ax.fill_between(f, m - s, m + s, color="C1", alpha=0.3, lw=0, label="± sd over trials")
    ax.plot(f, m, "o-", color="C1", label="joints: mean recovery time")
    ax.plot(f, col("speed_recovery_mean_s"), "s-", color="C0", label="pelvis speed: mean recovery time")
    for r in rows:
        if r["falls"] or r["recovered_trials"] < r["trials"]:
            ax.annotate(f"{r['trials'] - r['recovered_trials']} not recovered", (r["force_n"], 0),
                        fontsize=7, rotation=90, va="bottom", ha="center", color="red")
    ax.axhline(0.5, color="k", ls=":", lw=1, label="0.5 s target (joints)")
    ax.set_ylabel("recovery time (s)")
    ax.set_title(f"recovery (joints < {summary['threshold_rad']} rad; speed within "
                 f"{summary.get('speed_tolerance', 0.1):.0%})", fontsize=9)
    axes[1].plot(f, np.rad2deg(col("peak_joint_rms_dev_rad")), "o-", color="C2", label="RMS over major joints")
    axes[1].plot(f, np.rad2deg(col("peak_joint_dev_rad")), "^--", color="C2", label="largest single joint")
    axes[1].set_ylabel("peak deviation from reference (deg)")
    axes[1].set_title("joint deviation after the push", fontsize=9)
    axes[2].plot(f, col("peak_speed_dev_mps"), "o-", color="C0", label="peak |speed - pre-push same phase|")
    axes[2].plot(f, col("pre_push_speed_mps"), "k:", label="pre-push mean speed")
    axes[2].set_ylabel("pelvis forward speed (m/s)")
    axes[2].set_title("pelvis forward speed", fontsize=9)
    for ax in axes:
        ax.set_xlabel("pelvis push force (N, + forward), %.2f s" % summary["duration_s"])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{summary['human']}: push response", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
