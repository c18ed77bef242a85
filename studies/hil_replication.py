"""Human-in-the-loop optimization in silico: OpenExo's Zhang-Collins ankle controller on the digital human.

Zhang et al. 2017 (Science 356:1280) tuned four parameters of an ankle plantarflexion torque
profile (peak torque, peak time, rise time, fall time) with CMA-ES on each participant's measured
metabolic rate and lowered the metabolic cost of walking by about a quarter relative to the same
exoskeleton at zero torque.  This study runs the same protocol on the simulated human:

1. optimize the four ``zhang_collins`` parameters (strategy ``control``: the device structure stays
   at its default) with CMA-ES on the net metabolic rate plus the external-support term (so a
   profile cannot "save" metabolic energy by letting the balance aid do the work);
2. evaluate three conditions on the same reference trials: zero torque (same device, ``zero``
   controller), the generic profile (the controller's default parameters) and the optimized one;
3. write ``results.json``, ``table.md`` (the README table) and ``profiles.png`` (the three torque
   profiles over the gait cycle, and the metabolic rate per condition).

    python studies/hil_replication.py --out runs/hil            # or: make hil
    python studies/hil_replication.py --out runs/hil --resume   # continue a killed run

The optimization is an ordinary ``codesign run`` directory (``OUT/optimization``), so it resumes
after a kill like any run and ``codesign report OUT/optimization`` works on it."""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from codesign import registry
from codesign.analysis import metrics
from codesign.analysis.statistics import paired_change
from codesign.cli.options import json_object
from codesign.errors import CodesignError
from codesign.optimize.engine import run_optimization
from codesign.optimize.store import design_of, read_evaluations, write_json_atomic
from codesign.sim.jobs import Job, run_jobs, setup_for
from codesign.sim.setup import SetupSpec

CONTROLLER = "zhang_collins"
PARAMS = ("torque_Nm_kg", "peak_time", "rise_time", "fall_time")
#: what the published study found, for the table (Zhang et al. 2017: optimized assistance lowered the
#: metabolic cost of walking by 24.2 +- 7.4 % relative to zero torque, n = 11)
PUBLISHED = {"metabolic_change_vs_zero_pct": -24.2, "source": "Zhang et al. 2017, Science 356:1280"}


def parse(argv):
    p = argparse.ArgumentParser(prog="hil_replication", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--resume", action="store_true", help="continue the optimization already in --out")
    p.add_argument("--human", default="myofullbody", help="human plugin (default myofullbody)")
    p.add_argument("--budget", type=int, default=100, help="CMA-ES evaluations (default 100)")
    p.add_argument("--cycles", type=float, default=2.0, help="gait cycles per episode (default 2)")
    p.add_argument("--warmup", type=float, default=0.5, help="s left out of every term at the start (default 0.5)")
    p.add_argument("--trials", type=int, default=1, help="reference variants per optimization evaluation (default 1)")
    p.add_argument("--eval-trials", type=int, default=5, help="reference variants per condition in the final "
                   "evaluation (default 5)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--human-controller-options", default=None, metavar="JSON",
                   help="options of the tracking controller as a JSON object, e.g. '{\"wa\": 20}' "
                        "(a resumed run keeps the ones it started with)")
    return p.parse_args(argv)


def spec_for(args, controller: str) -> SetupSpec:
    spec = SetupSpec(human=args.human, device="openexo", interface="straps", task="walk",
                     human_controller="tracking", device_controller=controller,
                     task_options={"trials": max(args.trials, args.eval_trials)},
                     human_controller_options=dict(args.hc_options))
    return registry.apply_spec_defaults(spec)        # the options `codesign run` would give this body


def objective_options(args) -> dict:
    # metabolic rate (+ external support), not squared forces: what human-in-the-loop optimization measures
    return {"weights": [0.0, 0.0, 0.0, 1.0], "metabolic_weight": 1.0, "warmup": args.warmup}


def optimize(args, out: Path) -> dict:
    run_dir = out / "optimization"
    if args.resume and (run_dir / "run.json").exists():
        return run_optimization(run_dir, resume=True, overrides={"budget": args.budget, "workers": args.workers})
    if (run_dir / "run.json").exists():
        raise CodesignError(f"{run_dir} already holds a run; add --resume to continue it")
    cfg = {"spec": dataclasses.asdict(spec_for(args, CONTROLLER)), "strategy": "control", "budget": args.budget,
           "workers": args.workers, "scheduler": None, "seed": args.seed,
           # the warmup is the objective's own (it also applies to the three conditions below)
           "episode": {"duration": None, "cycles": args.cycles, "warmup": 0.0, "t0": 0.0, "trials": args.trials},
           "objective": "human_centric", "objective_options": objective_options(args)}
    return run_optimization(run_dir, cfg)


def ankle_moment(record, meta) -> np.ndarray:
    """Peak (over time) of the intersegmental ankle moment magnitude per side, N m: what the human's
    ankle muscles must supply after gravity, inertia, ground and device (through the straps)."""
    names = meta.get("load_joints", [])
    loads = np.asarray(record["joint_load"])
    idx = [i for i, n in enumerate(names) if n.startswith("ankle")]
    return np.array([np.linalg.norm(loads[:, i, 3:], axis=1).max() for i in idx])


def condition(args, controller: str, design: dict, label: str, objective, duration: float) -> dict:
    spec = spec_for(args, controller)
    jobs = [Job(trial=i, duration=duration, design=design) for i in range(args.eval_trials)]
    print(f"[hil] evaluating {label}: {args.eval_trials} trials x {duration:.2f} s", flush=True)
    results = run_jobs(spec, jobs, workers=args.workers)
    per, fell, kept = [], 0, []
    for i, (record, meta) in enumerate(results):
        if meta.get("fell") or meta.get("diverged"):
            fell += 1
            continue
        kept.append(i)
        terms = objective.terms(record, meta)
        mass = meta["body_weight_n"] / 9.81
        cut = metrics.after_warmup(record, meta, args.warmup)
        torque = np.abs(np.asarray(cut["device_torque"])) if "device_torque" in cut else np.zeros(1)
        per.append({"metabolic_w_kg": terms["C_metabolic"], "effort_n2s": terms["C_effort"],
                    "tracking_rad": terms["C_kinematic"], "support_n": terms["C_support"],
                    "aid_force_rms_bw": terms.get("aid_force_rms_bw", math.nan),
                    "peak_ankle_moment_nm_kg": float(ankle_moment(cut, meta).mean() / mass),
                    "peak_device_torque_nm_kg": float(torque.max() / mass)})
    out = {"label": label, "controller": controller, "design": design, "trials": args.eval_trials, "fell": fell}
    for k in (per[0] if per else {}):
        v = np.array([p[k] for p in per], float)
        out[k] = {"mean": float(v.mean()), "sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
                  "per_trial": dict(zip(map(str, kept), v.tolist()))}
    return out


def change_vs_zero(cond: dict, zero: dict, key: str = "metabolic_w_kg") -> dict | None:
    """Per-trial change of ``key`` against zero torque on the trials both walked (the same start
    phase and reference in both): :func:`codesign.analysis.statistics.paired_change`."""
    a, b = cond.get(key, {}).get("per_trial", {}), zero.get(key, {}).get("per_trial", {})
    trials = sorted(set(a) & set(b), key=int)
    if len(trials) < 2:
        return None
    return paired_change([a[t] for t in trials], [b[t] for t in trials])


def profile_plot(conditions, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from codesign_openexo_control.controllers import zhang_collins_torque
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    pg = np.linspace(0, 100, 501)
    for c in conditions:
        d = c["design"]
        if c["controller"] == CONTROLLER:
            y = [zhang_collins_torque(x, d[PARAMS[0]], d["peak_time"], d["rise_time"], d["fall_time"]) for x in pg]
        else:
            y = np.zeros_like(pg)
        a.plot(pg, y, label=c["label"])
    a.set_xlabel("gait cycle (%)")
    a.set_ylabel("ankle plantarflexion torque (N m/kg)")
    a.legend()
    a.set_title("assistance profile")
    labels = [c["label"] for c in conditions]
    m = [c.get("metabolic_w_kg", {}).get("mean", np.nan) for c in conditions]
    s = [c.get("metabolic_w_kg", {}).get("sd", 0.0) for c in conditions]
    b.bar(labels, m, yerr=s, color=["0.6", "tab:blue", "tab:orange"])
    b.set_ylabel("net metabolic rate (W/kg)")
    b.set_title("digital human, mean +- sd over trials")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def fmt(c, k, digits=3):
    v = c.get(k)
    return "fell" if v is None else f"{v['mean']:.{digits}g} ± {v['sd']:.2g}"


def table(conditions, change, paired=None) -> str:
    rows = ["| condition | peak torque (N m/kg) | peak / rise / fall time (% gait) | net metabolic (W/kg) | "
            "muscle effort (N² s) | peak ankle moment (N m/kg) | tracking (rad) | aid RMS (BW) | falls |",
            "|---|---|---|---|---|---|---|---|---|"]
    for c in conditions:
        d = c["design"]
        timing = (f"{d['peak_time']:.1f} / {d['rise_time']:.1f} / {d['fall_time']:.1f}"
                  if c["controller"] == CONTROLLER else "-")
        torque = f"{d[PARAMS[0]]:.3f}" if c["controller"] == CONTROLLER else "0"
        rows.append(f"| {c['label']} | {torque} | {timing} | {fmt(c, 'metabolic_w_kg')} | {fmt(c, 'effort_n2s')} | "
                    f"{fmt(c, 'peak_ankle_moment_nm_kg')} | {fmt(c, 'tracking_rad', 2)} | "
                    f"{fmt(c, 'aid_force_rms_bw', 2)} | {c['fell']}/{c['trials']} |")
    rows += ["", f"Net metabolic rate vs zero torque: generic {change['generic']:+.1f} %, optimized "
             f"{change['optimized']:+.1f} % (published: {PUBLISHED['metabolic_change_vs_zero_pct']:+.1f} %, "
             f"{PUBLISHED['source']})."]
    for name, p in (paired or {}).items():
        if p:
            rows.append(f"Paired over the {p['n']} trials both walked, {name}: {p['mean_pct']:+.1f} ± "
                        f"{p['sd_pct']:.1f} % (lower on {p['n_lower']} of {p['n']}; sign test p = "
                        f"{p['sign_test_p']:.3g}, Wilcoxon p = {p['wilcoxon_p']:.3g}, smallest attainable "
                        f"{p['min_attainable_p']:.3g}).")
    return "\n".join(rows)


def main(argv=None) -> int:
    args = parse(argv)
    out = Path(args.out)
    try:
        if args.budget <= 0 or args.eval_trials <= 0 or args.cycles <= 0:
            raise CodesignError("--budget, --eval-trials and --cycles must be > 0")
        args.hc_options = json_object(args.human_controller_options, "--human-controller-options")
        stored = out / "optimization" / "run.json"
        if args.resume and stored.exists():
            args.hc_options = json.loads(stored.read_text())["spec"].get("human_controller_options", {})
        out.mkdir(parents=True, exist_ok=True)
        summary = optimize(args, out)
        rows = read_evaluations(out / "optimization")
        best = min(rows, key=lambda r: r["total"])
        setup = setup_for(spec_for(args, CONTROLLER))
        generic = {d.name: d.default for d in setup.space.dims}
        optimized = {**generic, **design_of(best)}
        duration = float(args.cycles * setup.references[0].period)
        objective = registry.create("objectives", "human_centric", **objective_options(args))
        conds = [condition(args, "zero", {}, "zero torque", objective, duration),
                 condition(args, CONTROLLER, generic, "generic profile", objective, duration),
                 condition(args, CONTROLLER, optimized, "optimized profile", objective, duration)]
        zero = conds[0].get("metabolic_w_kg", {}).get("mean", math.nan)
        change = {c["label"].split()[0]: 100.0 * (c.get("metabolic_w_kg", {}).get("mean", math.nan) / zero - 1.0)
                  for c in conds[1:]}
        paired = {c["label"].split()[0]: change_vs_zero(c, conds[0]) for c in conds[1:]}
        result = {"optimization": summary, "best_evaluation": best["id"], "conditions": conds,
                  "metabolic_change_vs_zero_pct": change, "paired_vs_zero": paired, "published": PUBLISHED,
                  "protocol": {**{k: getattr(args, k) for k in ("human", "budget", "cycles", "warmup", "trials",
                                                                "eval_trials", "seed")},
                               "human_controller_options": dict(args.hc_options)}}
        write_json_atomic(out / "results.json", result)
        (out / "table.md").write_text(table(conds, change, paired) + "\n")
        profile_plot(conds, out / "profiles.png")
    except CodesignError as e:
        print(f"hil_replication: error: {e}", file=sys.stderr)
        return 2
    print((out / "table.md").read_text())
    print(f"wrote {out / 'results.json'}, {out / 'table.md'}, {out / 'profiles.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
