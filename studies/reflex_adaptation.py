"""The reflex walker under an ideal ankle torque: the dose-response of the net metabolic rate, with
the walker's parameters frozen and after a warm-started re-fit (issue "A human that walks by
reflexes", adaptation).

Each condition is a parameter file walked at a peak torque (N m/kg) of the Zhang-Collins generic
profile (53 / 25 / 10 % gait) applied straight on the ankles (device controller ``ideal_ankle``,
timed by the walker's own heel strikes; dose 0 is the walker with no device controller at all):

* ``frozen D``: ``--params`` at each dose of ``--doses``: the reflexes respond to the torque through
  their feedback, the gait is not re-planned;
* ``re-fit D``: a file from ``codesign fit-human --device none --device-controller ideal_ankle
  --device-controller-options '{"torque_Nm_kg": D}' --init PARAMS ...`` (``--refit D=FILE``),
  walked at its dose.  A re-fit at dose 0 with the same budget (``--refit 0=FILE``) is the control:
  the unassisted walker is not at a minimum of its cost, so a re-fit lowers its energy with no
  torque at all, and only the difference between the two re-fits is the adaptation.

* ``joint``: a file from ``codesign fit-human --joint ... --device-controller ideal_ankle`` (``--joint
  FILE``): the profile searched with the gait (protocol 2), walked with the profile it found (the
  file's ``device_design``), against the control re-fit;
* ``worn frozen 0`` / ``worn re-fit 0``: the walker wearing a device (``--wear openexo``) at zero
  torque (device controller ``zero``), frozen and re-fitted wearing it (``--wear-refit FILE``):
  the cost of wearing it, each against its unworn counterpart (the device's mass is reported);
* ``worn generic`` / ``worn joint``: human-in-the-loop through the device's own firmware profile
  (``zhang_collins``): a file re-fitted wearing it under the generic profile (``--wear-generic``),
  and a joint fit's file with the profile it found (``--wear-joint``, from ``fit-human --joint
  control``), each against the worn zero-torque re-fit.

Every condition walks the same ``--trials`` held-out starts (the walk task's variant starts, speeds
perturbed by ``--start-noise`` with validate's seeds for ``--seed``), so conditions are paired by
trial.  Per condition: falls, the mean net metabolic rate (Umberger 2010, after ``--warmup`` s),
cost of transport, speed, the torque's mean positive and net power, each muscle's mean power; per
comparison the paired change (mean, sd, bootstrap interval of the median, sign test) and the
muscles whose power changed most.  Writes ``summary.json``, ``table.md`` and
``dose_response.png``.

    python studies/reflex_adaptation.py --params plugins/codesign_reflex/data/myolegs_walk.json \\
        --doses 0,0.1,0.25,0.4 --trials 10 --seconds 30 --out runs/adaptation [--refit 0.25=FILE ...]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from codesign import registry
from codesign.analysis.metabolics import metabolic_rate
from codesign.analysis.metrics import device_power
from codesign.analysis.statistics import paired_change
from codesign.errors import CodesignError
from codesign.sim.jobs import setup_for
from codesign.sim.setup import SetupSpec
from codesign_openexo_control.ideal import recorded_power

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reflexkit import run_main, shipped_file, walk_arguments, walk_trials, write_study  # noqa: E402

TOP_MUSCLES = 8
#: the Zhang-Collins generic profile (Zhang et al. 2017): peak N m/kg, peak / rise / fall % gait
GENERIC = {"torque_Nm_kg": 0.25, "peak_time": 53.0, "rise_time": 25.0, "fall_time": 10.0}


def spec_for(human: str, params: str, dose: float, device: str | None = None,
             profile: dict | None = None) -> SetupSpec:
    """The walker under the ideal torque at ``dose`` (generic timing) or at a fitted ``profile``; or
    wearing ``device``: at zero torque (``profile`` None), or driven by its Zhang-Collins firmware
    profile (``profile`` a dict: {} the generic profile, else a joint fit's parameters)."""
    if device:          # the worn profile's values are the episodes' design (walk), not options
        dc = {"device_controller": "zero" if profile is None else "zhang_collins"}
    elif profile is not None:
        dc = {"device_controller": "ideal_ankle", "device_controller_options": dict(profile)}
    elif dose:
        dc = {"device_controller": "ideal_ankle", "device_controller_options": {"torque_Nm_kg": float(dose)}}
    else:
        dc = {}
    return registry.apply_spec_defaults(SetupSpec(human=human, device=device or None, human_controller="reflex",
                                                  human_controller_options={"params": params}, **dc))


def added_mass_kg(human: str, params: str, device: str) -> float:
    """The mass a worn device adds to the model (its bodies, cuffs and straps' sites), kg."""
    worn = float(setup_for(spec_for(human, params, 0.0, device=device)).comp.model.body_mass.sum())
    bare = float(setup_for(spec_for(human, params, 0.0)).comp.model.body_mass.sum())
    return worn - bare


def trial_figures(record, meta, warmup: float) -> dict:
    met = metabolic_rate(record, meta, warmup=warmup)
    t = np.asarray(record["t"], float)
    keep = t >= t[0] + warmup
    if meta.get("pairs") and "device_torque" in record:        # a worn device: its motors' power
        pairs = device_power(record, meta)["pairs"].values()
        total = (np.sum([v["power_w"] for v in pairs], axis=0) if pairs else np.zeros(len(t)))[keep]
    else:                                                       # the ideal torque's
        total = recorded_power(record)[keep]
    return {"fell": bool(meta["fell"] or meta["diverged"]), "walked_s": float(meta["duration_s"]),
            "net_w_kg": float(met["mean_w_per_kg"]["net"]), "cot_j_kg_m": float(met["net_cost_of_transport"]),
            "speed_m_s": float(met["speed_m_s"]), "per_muscle_w": {k: float(v) for k, v in met["per_muscle_mean_w"].items()},
            "torque_power_net_w": float(np.mean(total)) if total.size else 0.0,
            "torque_power_positive_w": float(np.mean(np.clip(total, 0.0, None))) if total.size else 0.0}


def walk(human: str, params: str, dose: float, args, label: str, device: str | None = None,
         profile: dict | None = None) -> dict:
    spec = spec_for(human, params, dose, device, profile)
    design = dict(profile) if device and profile else {}
    results = walk_trials(spec, design, args.trials, args.seconds, args.warmup, args.start_noise, args.seed,
                          args.workers, label)
    per = [trial_figures(r, m, args.warmup) for r, m in results]
    walked = [p for p in per if not p["fell"]]

    def mean(key):
        return float(np.mean([p[key] for p in walked])) if walked else float("nan")
    return {"params": params, "dose_Nm_kg": float(dose), "device": device, "profile": profile,
            "trials": per, "falls": len(per) - len(walked),
            **{f"{k}_mean": mean(k) for k in ("net_w_kg", "cot_j_kg_m", "speed_m_s", "torque_power_net_w",
                                               "torque_power_positive_w")},
            "per_muscle_w_mean": {k: float(np.mean([p["per_muscle_w"][k] for p in walked or per]))
                                  for k in per[0]["per_muscle_w"]}}


def compare(a: dict, b: dict) -> dict | None:
    """``a`` against ``b``, paired by trial over the trials both walked: the net metabolic rate, and
    the muscles whose mean power changed most over those same trials."""
    both = [(x, y) for x, y in zip(a["trials"], b["trials"]) if not (x["fell"] or y["fell"])]
    if len(both) < 2:
        return None
    pc = paired_change([x["net_w_kg"] for x, _ in both], [y["net_w_kg"] for _, y in both])
    names = both[0][0]["per_muscle_w"]
    dm = {k: float(np.mean([x["per_muscle_w"][k] - y["per_muscle_w"][k] for x, y in both])) for k in names}
    top = sorted(dm, key=lambda k: -abs(dm[k]))[:TOP_MUSCLES]
    # the walker picks its own speed (an assisted one walks faster), so the cost per metre as well
    cot = paired_change([x["cot_j_kg_m"] for x, _ in both], [y["cot_j_kg_m"] for _, y in both])
    return {"paired_net_metabolic": pc, "paired_cost_of_transport": cot, "muscles_changed_w": {k: dm[k] for k in top},
            "muscles_total_change_w": float(sum(dm.values()))}


def parse_doses(text: str) -> list[float]:
    try:
        doses = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise CodesignError(f"--doses must be comma-separated N m/kg, got {text!r}") from None
    if not doses or any(not 0.0 <= d <= 1.0 for d in doses):
        raise CodesignError(f"--doses must lie in [0, 1] N m/kg, got {text!r}")
    return sorted(set([0.0] + doses))


def parse_refit(items) -> dict[float, str]:
    out = {}
    for item in items or ():
        dose, sep, path = item.partition("=")
        try:
            d = float(dose)
        except ValueError:
            d = None
        if not sep or d is None or not path:
            raise CodesignError(f"--refit must be DOSE=FILE, got {item!r}")
        if not Path(path).is_file():
            raise CodesignError(f"--refit {item}: no such file")
        out[d] = path
    return out


def joint_profile(path: str, flag: str = "--joint") -> dict:
    """The Zhang-Collins profile a joint fit found (its parameter file's ``device_design``; the
    device's structure, held at its default by ``--joint control``, is left out)."""
    try:
        design = json.loads(Path(path).read_text()).get("device_design")
    except (OSError, ValueError, AttributeError):
        design = None
    if not isinstance(design, dict) or "torque_Nm_kg" not in design:
        raise CodesignError(f"{flag} {path}: no device_design with a torque_Nm_kg (not a file from "
                            "codesign fit-human --joint with a Zhang-Collins controller)")
    return {k: float(design[k]) for k in GENERIC}


def baseline(label: str, conds: dict) -> str | None:
    """What a condition is compared with: the frozen file's zero for the frozen doses and the worn
    frozen walker; the control re-fit (if walked) for the re-fits, the joint fit and the worn re-fit."""
    if label == "frozen 0":
        return None
    if label.startswith("frozen ") or label == "worn frozen 0" or label == "re-fit 0":
        return "frozen 0"
    if label in ("worn generic", "worn joint"):        # the HIL through the device: against its zero torque
        return "worn re-fit 0" if "worn re-fit 0" in conds else "worn frozen 0"
    if "re-fit 0" in conds:
        return "re-fit 0"
    return "worn frozen 0" if label == "worn re-fit 0" else "frozen 0"


def table(out: dict) -> str:
    lines = ["| condition | falls | net metabolic (W/kg) | CoT (J/kg/m) | speed (m/s) | torque power +/net (W) | "
             "vs | net metabolic, paired change (%, mean ± sd; median [95 % CI]; lower in) | sign p | CoT, paired change (%) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    n = out["protocol"]["trials"]
    for label, c in out["conditions"].items():
        cells = [label, f"{c['falls']}/{n}", f"{c['net_w_kg_mean']:.2f}", f"{c['cot_j_kg_m_mean']:.2f}",
                 f"{c['speed_m_s_mean']:.2f}", f"{c['torque_power_positive_w_mean']:.1f} / {c['torque_power_net_w_mean']:.1f}"]
        cmp = out["comparisons"].get(label)
        if cmp and cmp["result"]:
            p = cmp["result"]["paired_net_metabolic"]
            ci = p["ci_pct"] or [float("nan")] * 2
            c = cmp["result"]["paired_cost_of_transport"]
            cells += [cmp["vs"], f"{p['mean_pct']:+.1f} ± {p['sd_pct']:.1f}; {p['median_pct']:+.1f} [{ci[0]:+.1f}, "
                      f"{ci[1]:+.1f}]; {p['n_lower']} of {p['n']}", f"{p['sign_test_p']:.3g}",
                      f"{c['mean_pct']:+.1f} ± {c['sd_pct']:.1f} (lower in {c['n_lower']})"]
        else:
            cells += [cmp["vs"] if cmp else "-", "-", "-", "-"]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if out["protocol"].get("wear"):
        w = out["protocol"]["wear"]
        lines.append(f"* worn: {w['device']} at zero torque (device controller zero), {w['added_mass_kg']:.2f} kg "
                     "added to the body; worn generic / joint: its zhang_collins firmware profile")
    for key, label in (("joint_profile", "joint"), ("wear_joint_profile", "worn joint")):
        j = out["protocol"].get(key)
        if j:
            lines.append(f"* {label}: the profile found, peak {j['torque_Nm_kg']:.3f} N m/kg at {j['peak_time']:.1f} % "
                         f"gait, rise {j['rise_time']:.1f} %, fall {j['fall_time']:.1f} % (generic: 0.25 N m/kg, "
                         "53 / 25 / 10 %)")
    for label, cmp in out["comparisons"].items():
        if cmp["result"]:
            mus = ", ".join(f"{k} {v:+.1f}" for k, v in cmp["result"]["muscles_changed_w"].items())
            lines.append(f"* {label} vs {cmp['vs']}: muscles changed most (W): {mus}; all muscles "
                         f"{cmp['result']['muscles_total_change_w']:+.1f} W")
        both = cmp.get("vs_frozen_0")
        if both:
            p, c = both["paired_net_metabolic"], both["paired_cost_of_transport"]
            lines.append(f"* {label} vs frozen 0 (the re-fit and the torque together): net metabolic "
                         f"{p['mean_pct']:+.1f} ± {p['sd_pct']:.1f} % (lower in {p['n_lower']} of {p['n']}), "
                         f"CoT {c['mean_pct']:+.1f} ± {c['sd_pct']:.1f} %")
    return "\n".join(lines) + "\n"


def plot(out: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for kind, marker in (("frozen", "o"), ("re-fit", "s")):
        xs, ys, es, notes = [0.0], [0.0], [0.0], [""]          # each curve's own zero torque
        for label, cmp in out["comparisons"].items():
            # the control re-fit is the re-fit curve's zero (its change against the frozen file is in the table)
            if label.startswith(kind + " ") and cmp["result"] and label != "re-fit 0":
                p = cmp["result"]["paired_net_metabolic"]
                xs.append(out["conditions"][label]["dose_Nm_kg"])
                ys.append(p["mean_pct"])
                es.append(p["sd_pct"] or 0.0)
                notes.append(f"{out['conditions'][label]['falls']}/{out['protocol']['trials']} fell")
        if len(xs) > 1:
            ax.errorbar(xs, ys, yerr=es, marker=marker, capsize=3, label=f"{kind} (paired, vs its zero torque)")
            for x, y, note in zip(xs, ys, notes):
                ax.annotate(note, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=6)
    for label, marker, note in (("joint", "*", "joint fit (profile searched)"),
                                ("worn re-fit 0", "v", "worn at zero torque, re-fit"),
                                ("worn frozen 0", "^", "worn at zero torque, frozen"),
                                ("worn generic", "D", "worn, generic profile"),
                                ("worn joint", "P", "worn, joint fit")):
        cmp = out["comparisons"].get(label)
        if cmp and cmp["result"]:
            p = cmp["result"]["paired_net_metabolic"]
            x = out["conditions"][label]["dose_Nm_kg"]
            ax.errorbar([x], [p["mean_pct"]], yerr=[p["sd_pct"] or 0.0],
                        marker=marker, ms=9, ls="none", capsize=3, label=f"{note}, vs {cmp['vs']}")
            ax.annotate(f"{out['conditions'][label]['falls']}/{out['protocol']['trials']} fell", (x, p["mean_pct"]),
                        textcoords="offset points", xytext=(6, -10), fontsize=6)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axhline(-10.0, color="grey", ls=":", lw=0.8, label="-10 % (acceptance)")
    ax.set_xlabel("peak ankle torque (N m/kg); timing generic (53 / 25 / 10 %) but for the joint fits")
    ax.set_ylabel("net metabolic change (%)")
    worn = any(k.startswith("worn") for k in out["conditions"])
    ax.set_title("reflex walker: ideal ankle torque and a worn device" if worn else
                 "reflex walker under an ideal ankle torque", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--doses", default="0,0.1,0.25,0.4", help="peak torques walked frozen, N m/kg")
    p.add_argument("--refit", action="append", metavar="DOSE=FILE", help="a re-fitted parameter file and its dose")
    p.add_argument("--joint", default=None, metavar="FILE",
                   help="a joint fit's parameter file (fit-human --joint): walked with the profile it found")
    p.add_argument("--wear", default=None, metavar="DEVICE",
                   help="also walk the unassisted file wearing DEVICE (e.g. openexo) at zero torque")
    p.add_argument("--wear-refit", default=None, metavar="FILE",
                   help="with --wear: a file re-fitted wearing the device at zero torque")
    p.add_argument("--wear-generic", default=None, metavar="FILE",
                   help="with --wear: a file re-fitted wearing it under its generic Zhang-Collins profile")
    p.add_argument("--wear-joint", default=None, metavar="FILE",
                   help="with --wear: a joint fit's file wearing it (--joint control): its profile found")
    walk_arguments(p, trials=10, seconds=30.0)
    args = p.parse_args(argv)

    def body():
        if args.trials < 2 or args.seconds <= args.warmup:
            raise CodesignError("need --trials >= 2 and --seconds > --warmup")
        doses, refits = parse_doses(args.doses), parse_refit(args.refit)
        for flag, f in (("--wear-refit", args.wear_refit), ("--wear-generic", args.wear_generic),
                        ("--wear-joint", args.wear_joint)):
            if f and not args.wear:
                raise CodesignError(f"{flag} needs --wear DEVICE")
            if f and not Path(f).is_file():
                raise CodesignError(f"{flag} {f}: no such file")
        profile = joint_profile(args.joint) if args.joint else None
        wear_profile = joint_profile(args.wear_joint, "--wear-joint") if args.wear_joint else None
        known = registry.names("devices")
        if args.wear and args.wear not in known:
            raise CodesignError(f"--wear: unknown device '{args.wear}' (known: {', '.join(known)})")
        params = args.params
        if params == "shipped":
            params = shipped_file(args.human)
        conds: dict[str, dict] = {}
        for d in doses:
            conds[f"frozen {d:g}"] = walk(args.human, params, d, args, f"frozen {d:g} N m/kg")
        for d, f in sorted(refits.items()):
            conds[f"re-fit {d:g}"] = walk(args.human, f, d, args, f"re-fit {d:g} N m/kg")
        if profile is not None:
            conds["joint"] = walk(args.human, args.joint, profile["torque_Nm_kg"], args, "joint fit", profile=profile)
        if args.wear:
            conds["worn frozen 0"] = walk(args.human, params, 0.0, args, f"worn {args.wear}", device=args.wear)
            if args.wear_refit:
                conds["worn re-fit 0"] = walk(args.human, args.wear_refit, 0.0, args, f"worn {args.wear} re-fit",
                                              device=args.wear)
            if args.wear_generic:
                conds["worn generic"] = walk(args.human, args.wear_generic, GENERIC["torque_Nm_kg"], args,
                                             f"worn {args.wear}, generic profile", device=args.wear, profile={})
            if wear_profile is not None:
                conds["worn joint"] = walk(args.human, args.wear_joint, wear_profile["torque_Nm_kg"], args,
                                           f"worn {args.wear}, joint fit", device=args.wear, profile=wear_profile)
        comparisons = {}
        for label, c in conds.items():
            base = baseline(label, conds)
            if base is None:
                continue
            comparisons[label] = {"vs": base, "result": compare(c, conds[base])}
            if base != "frozen 0":        # a re-fit against the unassisted file too: fit and torque together
                comparisons[label]["vs_frozen_0"] = compare(c, conds["frozen 0"])
        out = {"protocol": {"human": args.human, "params": params, "doses_Nm_kg": doses,
                            "refits": {str(k): v for k, v in refits.items()}, "trials": args.trials,
                            "seconds": args.seconds, "warmup_s": args.warmup, "start_noise": args.start_noise,
                            "seed": args.seed, "joint": args.joint, "joint_profile": profile,
                            "wear_generic": args.wear_generic, "wear_joint": args.wear_joint,
                            "wear_joint_profile": wear_profile,
                            "wear": ({"device": args.wear, "refit": args.wear_refit,
                                      "added_mass_kg": added_mass_kg(args.human, params, args.wear)}
                                     if args.wear else None),
                            "profile": "Zhang-Collins generic: peak 53 %, rise 25 %, fall 10 % gait, "
                            "timed by the walker's own heel strikes", "metabolic_model": "Umberger 2010"},
               "conditions": conds, "comparisons": comparisons}
        write_study(args.out, out, table, plot, "dose_response.png")
    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
