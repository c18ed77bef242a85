"""How much strap force a misaligned OpenExo hinge costs in walking.

The co-design acceptance asks a strap-force objective to pull the hardware fit's hinges onto the
wearer's joints (docs/openexo-hardware.md).  That can only work if the strap forces depend on the
alignment by more than they vary for other reasons.  This study moves one hinge at a time from the
position that puts it on its joint (computed from the wearer's geometry, not fixed numbers) and walks
each design on the same reference trials:

* ``hip +D mm``: the hip bracket ``D`` mm forward of the slot that puts the flexion hinge on the hip
  centre (hip_module_forward / hip_module_up);
* ``ankle +D mm``: the ankle strut ``D`` mm longer than the length that puts the hinge on the ankle
  axis (shank_cuff_distance; the rotation stays at the default).

Per design: the neutral-pose alignment (distance, angle) of the right hip and ankle, per cuff the
peak and mean strap tension after the warmup, averaged over the trials, and the net metabolic rate
(Umberger 2010) over the trials that walked.  The summary gives each hinge's slope (N per mm of axis
distance, least squares over its designs) of the cuffs it drives against the spread of the same
cuff over the trials of one design, and the metabolic price per mm (W/kg and % of the aligned
design's rate).  Any human controller walks it (``--human-controller reflex`` with a parameter
file re-fitted wearing the device; ``--cycles`` then gives it a longer walk).

    python studies/alignment_sensitivity.py --out runs/alignment [--human myolegs]
        [--human-options '{"height_m": 1.75, "mass_kg": 75}'] [--device-controller pd] [--trials 2]
        [--offsets-mm 0,10,20] [--interface-options '{"stiffness": 20000}'] [--cycles 1]
        [--human-controller reflex --human-controller-options '{"params": FILE}' --same-start
         --start-noise 0.01]
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from codesign import registry
from codesign.analysis import metrics
from codesign.analysis.metabolics import metabolic_rate
from codesign.runners.heldout import run_trials
from codesign.cli.options import json_object, run_study
from codesign.errors import CodesignError
from codesign.sim.jobs import setup_for
from codesign.sim.setup import Setup, SetupSpec

#: the cuffs a hinge's misalignment loads (right side: the sweep moves both sides alike)
DRIVEN = {"hip": ("belt", "thigh_r"), "ankle": ("shank_r", "foot_r")}
WARMUP = 0.3


def aligned_structure(setup: Setup) -> dict[str, float]:
    """Hip bracket and ankle strut slots that put the right flexion hinges on their joints."""
    dev, g = setup.device, setup.comp.geometry
    base = {d.name: d.default for d in dev.structure_space()}
    lay = dev.layout(g, base)
    off = g.joint_anchor["hip_flexion_r"] - lay.hinge["hip_flex_r"][0]
    knee, ankle = g.joint_anchor["knee_angle_r"], g.joint_anchor["ankle_angle_r"]
    up = (knee - ankle) / np.linalg.norm(knee - ankle)
    hinge = lay.hinge["ankle_r"][0]
    return {"hip_module_forward": base["hip_module_forward"] + float(off @ g.forward),
            "hip_module_up": base["hip_module_up"] + float(off @ g.up),
            # the hinge moves down the shank by what the strut gains
            "shank_cuff_distance": base["shank_cuff_distance"] + float((hinge - ankle) @ up)}


def designs(aligned: dict[str, float], offsets_mm) -> list[tuple[str, str, dict]]:
    """(label, hinge, structure) per design: each hinge moved alone from its aligned slot."""
    out = []
    for d in offsets_mm:
        out.append((f"hip +{d:g} mm", "hip", {"hip_module_forward": aligned["hip_module_forward"] + d / 1000.0,
                                               "hip_module_up": aligned["hip_module_up"]}))
    for d in offsets_mm:
        out.append((f"ankle +{d:g} mm", "ankle", {"shank_cuff_distance": aligned["shank_cuff_distance"] + d / 1000.0}))
    return out


def walk(spec: SetupSpec, setup: Setup, label: str, structure: dict, trials: int, workers,
         cycles: float = 1.0, same_start: bool = False, start_noise: float = 0.0) -> dict:
    """The design walked on the report's held-out trials (trial i from phase i / trials; with
    ``same_start`` each from its variant's own start, perturbed by ``start_noise``), ``cycles`` gait
    cycles each after the warmup (cut)."""
    al = setup.device.neutral_alignment(setup.comp.geometry, structure)
    per = []
    for record, meta in run_trials(spec, structure, trials, cycles, workers, warmup=WARMUP, label=label,
                                   same_start=same_start, start_noise=start_noise):
        p = metrics.peak_strap_force(record, meta)
        fell = bool(meta["fell"] or meta["diverged"])
        net = float(metabolic_rate(record, meta)["mean_w_per_kg"]["net"]) if len(record["t"]) > 1 else float("nan")
        per.append({"fell": fell, "peak_n": float(p["peak_n"]), "net_w_kg": net,
                    "per_cuff": {k: {"peak_n": float(v["peak_n"]), "mean_n": float(v["mean_n"])}
                                 for k, v in p["per_cuff"].items()}})
    cuffs = per[0]["per_cuff"]
    walked = [r["net_w_kg"] for r in per if not r["fell"]]
    return {"structure": structure, "falls": sum(r["fell"] for r in per),
            "net_w_kg": float(np.mean(walked)) if walked else float("nan"),
            "alignment": {j: {"distance_mm": 1e3 * al[j][0], "angle_deg": float(np.degrees(al[j][1]))}
                          for j in ("hip_flexion_r", "ankle_angle_r")},
            "trials": per,
            "per_cuff": {c: {k: float(np.mean([r["per_cuff"][c][k] for r in per])) for k in ("peak_n", "mean_n")}
                         for c in cuffs},
            "per_cuff_trial_spread_n": {c: float(np.ptp([r["per_cuff"][c]["peak_n"] for r in per])) for c in cuffs}}


def summarize(rows: list[dict]) -> dict:
    """Per hinge and driven cuff: slope of the cuff's peak and mean tension against the hinge's
    axis distance, and the cuff's peak spread over trials (mean over the designs)."""
    out = {}
    for hinge, cuffs in DRIVEN.items():
        mine = [r for r in rows if r["hinge"] == hinge]
        joint = "hip_flexion_r" if hinge == "hip" else "ankle_angle_r"
        x = np.array([r["alignment"][joint]["distance_mm"] for r in mine])
        for c in cuffs:
            if len(mine) < 2 or np.ptp(x) == 0:
                continue
            peak = np.array([r["per_cuff"][c]["peak_n"] for r in mine])
            mean = np.array([r["per_cuff"][c]["mean_n"] for r in mine])
            out[f"{hinge}/{c}"] = {"distance_mm": x.tolist(), "peak_n": peak.tolist(), "mean_n": mean.tolist(),
                                   "peak_slope_n_per_mm": float(np.polyfit(x, peak, 1)[0]),
                                   "mean_slope_n_per_mm": float(np.polyfit(x, mean, 1)[0]),
                                   "trial_spread_n": float(np.mean([r["per_cuff_trial_spread_n"][c] for r in mine]))}
        # paired: the metabolic rate over the trials every design of this hinge walked
        both = [i for i in range(len(mine[0]["trials"])) if not any(r["trials"][i]["fell"] for r in mine)] \
            if mine and "trials" in mine[0] else []
        if len(mine) >= 2 and np.ptp(x) > 0 and both:
            met = np.array([np.mean([r["trials"][i]["net_w_kg"] for i in both]) for r in mine])
            slope = float(np.polyfit(x, met, 1)[0])
            ref = met[int(np.argmin(x))]                             # the best-aligned design
            out[f"{hinge}/metabolic"] = {"distance_mm": x.tolist(), "net_w_kg": met.tolist(),
                                         "slope_w_kg_per_mm": slope, "slope_pct_per_mm": 100.0 * slope / ref,
                                         "paired_trials": both, "falls": [r["falls"] for r in mine]}
    return out


def table(out: dict) -> str:
    lines = ["| design | hip distance (mm) | ankle distance (mm) / angle (deg) | peak strap, per trial (N) | "
             "belt | thigh_r | shank_r | foot_r (peak / mean N) | net metabolic (W/kg; falls) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in out["designs"]:
        a = r["alignment"]
        cells = " | ".join(f"{r['per_cuff'][c]['peak_n']:.1f} / {r['per_cuff'][c]['mean_n']:.1f}"
                           for c in ("belt", "thigh_r", "shank_r", "foot_r"))
        lines.append(f"| {r['label']} | {a['hip_flexion_r']['distance_mm']:.1f} | "
                     f"{a['ankle_angle_r']['distance_mm']:.1f} / {a['ankle_angle_r']['angle_deg']:.1f} | "
                     f"{', '.join(format(t['peak_n'], '.1f') for t in r['trials'])} | {cells} | "
                     f"{r.get('net_w_kg', float('nan')):.2f}; {r['falls']} |")
    lines += ["", "| hinge / cuff | peak slope (N/mm) | mean slope (N/mm) | peak spread over trials (N) |",
              "|---|---|---|---|"]
    for k, s in out["summary"].items():
        if k.endswith("/metabolic"):
            continue
        lines.append(f"| {k} | {s['peak_slope_n_per_mm']:+.3f} | {s['mean_slope_n_per_mm']:+.3f} | {s['trial_spread_n']:.1f} |")
    for k, s in out["summary"].items():
        if k.endswith("/metabolic"):
            lines.append(f"* {k}: {s['slope_w_kg_per_mm']:+.4f} W/kg per mm ({s['slope_pct_per_mm']:+.3f} % per mm) "
                         f"over {', '.join(format(d, '.1f') for d in s['distance_mm'])} mm, paired over the "
                         f"{len(s['paired_trials'])} trials every design walked")
    return "\n".join(lines) + "\n"


def run(args) -> dict:
    spec = registry.apply_spec_defaults(SetupSpec(
        human=args.human, human_options=json_object(args.human_options, "--human-options"), device="openexo",
        device_controller=args.device_controller, task_options={"trials": args.trials},
        human_controller=args.human_controller,
        human_controller_options=json_object(args.human_controller_options, "--human-controller-options"),
        interface_options=json_object(args.interface_options, "--interface-options")))
    setup = setup_for(spec)
    if not hasattr(setup.device, "neutral_alignment") or "hip_module_forward" not in setup.space.names:
        raise CodesignError("this study needs the OpenExo hardware fit (hip_module_forward, shank_cuff_distance)")
    aligned = aligned_structure(setup)
    rows = []
    todo = designs(aligned, args.offsets_mm)
    for k, (label, hinge, structure) in enumerate(todo):
        r = walk(spec, setup, label, structure, args.trials, args.workers, args.cycles, args.same_start,
                 args.start_noise)
        rows.append({"label": label, "hinge": hinge, **r})
        print(f"[{k + 1}/{len(todo)}] {label}: peak {[round(t['peak_n'], 1) for t in r['trials']]} N"
              f"{' (fell)' if r['falls'] else ''}", file=sys.stderr, flush=True)
    return {"protocol": {"human": args.human, "human_options": spec.human_options, "trials": args.trials,
                         "device_controller": args.device_controller, "interface_options": spec.interface_options,
                         "human_controller": spec.human_controller,
                         "human_controller_options": spec.human_controller_options,
                         "warmup_s": WARMUP, "cycles": args.cycles, "aligned_structure": aligned,
                         "same_start": args.same_start, "start_noise": args.start_noise,
                         "metabolic_model": "Umberger 2010"},
            "designs": rows, "summary": summarize(rows)}


def parse_offsets(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CodesignError(f"--offsets-mm must be comma-separated numbers, got {text!r}") from None
    if len(vals) < 2 or any(v < 0 or v > 60 for v in vals):
        raise CodesignError("--offsets-mm needs at least two offsets between 0 and 60 mm")
    return vals


def check(args) -> None:
    if args.trials < 1:
        raise CodesignError("--trials must be >= 1")
    if not args.cycles > 0:
        raise CodesignError(f"--cycles must be > 0, got {args.cycles}")
    args.offsets_mm = parse_offsets(args.offsets_mm)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--human", default="myolegs")
    ap.add_argument("--human-options", default=None, metavar="JSON")
    ap.add_argument("--device-controller", default="pd")
    ap.add_argument("--interface-options", default=None, metavar="JSON")
    ap.add_argument("--human-controller", default=None, help="default: the task's (tracking)")
    ap.add_argument("--human-controller-options", default=None, metavar="JSON")
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--cycles", type=float, default=1.0, help="gait cycles walked per trial after the warmup")
    ap.add_argument("--same-start", action="store_true",
                    help="each trial from its variant's own start (a walker that walks by itself, e.g. reflex)")
    ap.add_argument("--start-noise", type=float, default=0.0, help="SD of the start joint speeds' noise (rad/s)")
    ap.add_argument("--offsets-mm", default="0,10,20")
    ap.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")
    return run_study(ap, argv, run, table, check)


if __name__ == "__main__":
    sys.exit(main())
