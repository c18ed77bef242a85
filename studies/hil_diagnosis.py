"""Where the Zhang-Collins profile's metabolic saving goes: an ideal joint torque against the device.

The in-silico human-in-the-loop study (``studies/hil_replication.py``) finds no saving relative to
zero torque.  This study separates three things on the same reference trials (start phases
0, 1/n, ..., walked ``--cycles`` after ``--warmup``, net metabolic rate by Umberger 2010):

* ``ideal``: the generic profile applied straight to the human's ankle DoFs (``qfrc_applied``; no
  device, no straps, the reference clock's phase), against the same human with no torque: what the
  human model can turn into a saving (Uchida et al. 2016 and Dembia et al. 2017 estimate ideal
  devices this way); and the same torque with the exoskeleton worn, its motors off;
* ``exo, true phase``: the OpenExo with the controller on the reference clock's phase
  (``phase_source: "reference"``), against the same exoskeleton at zero torque;
* ``exo, firmware phase``: the same on the phase the firmware estimates from the simulated heel and
  toe FSRs (the default), and optionally with a shifted profile (``--shifted PEAK,RISE,FALL``).

Per condition: falls; the mean net metabolic rate and its change against the zero-torque condition
paired by trial (trials where either fell are left out of the pairs); each muscle's mean power over
all trials and its change against the zero-torque condition; the lag of the controller's phase
behind the reference clock (median over the measured part, % gait); the torque's mean power.

    python studies/hil_diagnosis.py --out runs/hil_diagnosis [--trials 5] [--human-controller-options '{"wa": 20}']
                                    [--device-options '{"fit": "ideal"}'] [--ideal-torques 0.5,0.75 [--ideal-only]]

One process, every episode recorded in memory (about 15 episodes of 2.8 s on myolegs)."""
from __future__ import annotations

import argparse
import sys

import numpy as np

from codesign import registry
from codesign.analysis import metrics
from codesign.analysis.metabolics import metabolic_rate
from codesign.analysis.statistics import paired_change
from codesign.runners.validate import start_time
from codesign.cli.options import json_object, run_study
from codesign.errors import CodesignError
from codesign.interfaces import MAJOR_JOINTS
from codesign.sim.rollout import rollout
from codesign.sim.setup import Setup, SetupSpec
from codesign_openexo_control.controllers import ZhangCollins, reference_percent_gait
from codesign_openexo_control.ideal import TORQUE_MAX, recorded_power

GENERIC = {d.name: d.default for d in ZhangCollins().parameter_space()}


def ideal_controller(opts):
    """The ideal ankle torque (the plugin's ``ideal_ankle``) on the reference clock's phase: no mass,
    no straps, no sensors.  Run as the device controller, so the human controller's plan sees it
    (the rollout calls the device first); with the exoskeleton worn its motors stay at zero."""
    return registry.create("controllers", "ideal_ankle", phase_source="reference", **opts)


def episode(setup: Setup, trial: int, trials: int, warmup: float, cycles: float, device_ctrl) -> dict:
    setup.use_reference(trial)
    ref = setup.references[trial]
    duration = warmup + cycles * float(ref.period)
    record, meta = rollout(setup.comp, setup.human_ctrl, device_ctrl, duration, t0=start_time(ref, trial / trials))
    cut = metrics.after_warmup(record, meta, warmup)
    joints = [j for j in meta["human_joints"] if j in MAJOR_JOINTS]
    met = metabolic_rate(record, meta, warmup=warmup)
    out = {"trial": trial, "fell": bool(meta["fell"] or meta["diverged"]),
           "net_w_kg": float(met["mean_w_per_kg"]["net"]), "per_muscle_w": dict(met["per_muscle_mean_w"]),
           "joint_rms_rad": float(metrics.tracking_error(cut, meta, joints=joints)["rms_rad"])}
    if getattr(device_ctrl, "name", None) == "ideal_ankle":       # its power over the whole episode
        out["torque_power_mean_w"] = float(np.mean(recorded_power(record)))
    elif "device_percent_gait_r" in record:        # an OpenExo controller: its phase and power
        t = np.asarray(record["t"], float)
        est = np.asarray(record["device_percent_gait_r"], float)
        # the median of (clock - estimate), wrapped to +-50 %: positive = the estimate lags; samples
        # where the estimate sits at its 100 % ceiling (a step longer than expected) say nothing
        keep = (t >= t[0] + warmup) & np.isfinite(est) & (est < 100.0)
        true = reference_percent_gait(ref, t[keep], "r")
        out["phase_lag_pct"] = float(np.median((true - est[keep] + 50.0) % 100.0 - 50.0)) if keep.any() else float("nan")
        dp = metrics.device_power(record, meta, warmup=warmup)
        out["torque_power_mean_w"] = (dp["positive_work_j"] + dp["negative_work_j"]) / max(float(meta["duration_s"]) - warmup, 1e-9)
    return out


def conditions(shifted, ideal_torques=(), ideal_only=False):
    """(label, device, device controller, its options, baseline label); None for the ideal torque.
    ``ideal_torques``: more peak torques (N m/kg) of the ideal condition, the generic timing;
    ``ideal_only``: only the conditions without the exoskeleton."""
    rows = [("no device, no torque", None, None, {}, None),
            ("ideal ankle torque (generic profile, true phase)", None, "ideal", GENERIC, "no device, no torque")]
    rows += [(f"ideal ankle torque {x:g} N m/kg (generic timing, true phase)", None, "ideal",
              {**GENERIC, "torque_Nm_kg": x}, "no device, no torque") for x in ideal_torques]
    if ideal_only:
        return rows
    rows += [("exo, zero torque", "openexo", "zero", {}, None),
            # the device worn, its motors off, the same ideal torque on the joints: what the device's
            # presence (mass, straps) does to the saving, apart from how it transmits torque
            ("exo worn at zero torque + ideal ankle torque", "openexo", "ideal", GENERIC, "exo, zero torque"),
            ("exo, generic profile, true phase", "openexo", "zhang_collins", {"phase_source": "reference"}, "exo, zero torque"),
            ("exo, generic profile, firmware phase", "openexo", "zhang_collins", {}, "exo, zero torque")]
    if shifted:
        pk, rise, fall = shifted
        rows.append((f"exo, profile {pk:g}/{rise:g}/{fall:g}, firmware phase", "openexo", "zhang_collins",
                     {"peak_time": pk, "rise_time": rise, "fall_time": fall}, "exo, zero torque"))
    return rows


def paired(trials: list[dict], base: list[dict]) -> dict | None:
    """Net metabolic rate against the base condition on the trials both walked."""
    both = [(a["net_w_kg"], b["net_w_kg"]) for a, b in zip(trials, base) if not (a["fell"] or b["fell"])]
    return paired_change(*np.array(both).T) if len(both) >= 2 else None


def run(args) -> dict:
    hc = json_object(args.human_controller_options, "--human-controller-options")
    do = json_object(args.device_options, "--device-options")
    results: dict[str, dict] = {}
    for label, device, dc, opts, base in conditions(args.shifted, args.ideal_torques, args.ideal_only):
        spec = SetupSpec(human=args.human, device=device, device_options=dict(do) if device else {},
                         device_controller=(("zero" if device else None) if dc == "ideal" else dc),
                         device_controller_options={} if dc == "ideal" else dict(opts),
                         task_options={"trials": args.trials}, human_controller_options=dict(hc))
        setup = Setup(registry.apply_spec_defaults(spec))     # what `codesign simulate` would walk
        per = []
        for i in range(args.trials):
            ctrl = ideal_controller(opts) if dc == "ideal" else setup.device_ctrl
            per.append(episode(setup, i, args.trials, args.warmup, args.cycles, ctrl))
            print(f"[{label}] trial {i + 1}/{args.trials}: net {per[-1]['net_w_kg']:.2f} W/kg"
                  f"{' (fell)' if per[-1]['fell'] else ''}", file=sys.stderr, flush=True)
        walked = [r for r in per if not r["fell"]]
        res = {"device": device, "controller": dc, "options": opts, "trials": per,
               "falls": len(per) - len(walked),
               "net_w_kg_mean": float(np.mean([r["net_w_kg"] for r in walked])) if walked else float("nan")}
        for k in ("phase_lag_pct", "torque_power_mean_w"):     # over the walked trials
            vals = [r[k] for r in walked if k in r]
            if vals:
                res[k + "_mean"] = float(np.mean(vals))
        res["per_muscle_w_mean"] = {k: float(np.mean([r["per_muscle_w"][k] for r in per])) for k in per[0]["per_muscle_w"]}
        if base:
            res["vs"] = base
            res["paired_change"] = paired(per, results[base]["trials"])
            b0 = results[base]["per_muscle_w_mean"]      # all trials, falls included: where the energy goes
            res["per_muscle_change_w"] = {k: v - b0[k] for k, v in res["per_muscle_w_mean"].items()}
        results[label] = res
    return {"protocol": {"human": args.human, "trials": args.trials, "warmup_s": args.warmup, "cycles": args.cycles,
                         "ideal_torques_Nm_kg": list(args.ideal_torques), "ideal_only": args.ideal_only,
                         "human_controller_options": hc, "device_options": do, "generic": GENERIC},
            "conditions": results}


def table(out: dict) -> str:
    lines = ["| condition | falls | net metabolic (W/kg, walked trials) | change vs its zero torque, paired (%) | "
             "controller phase lag behind the clock (% gait, median) | torque mean power (W) |", "|---|---|---|---|---|---|"]
    n = out["protocol"]["trials"]
    for label, r in out["conditions"].items():
        pc = r.get("paired_change")
        change = "-" if not pc else f"{pc['mean_pct']:+.1f} ± {pc['sd_pct']:.1f} (lower in {pc['n_lower']} of {pc['n']})"
        lag = r.get("phase_lag_pct_mean")
        pw = r.get("torque_power_mean_w_mean")
        lines.append(f"| {label} | {r['falls']}/{n} | {r['net_w_kg_mean']:.2f} | {change} | "
                     f"{'-' if lag is None else format(lag, '+.1f')} | {'-' if pw is None else format(pw, '.1f')} |")
    return "\n".join(lines) + "\n"


def parse_shifted(text):
    if not text:
        return None
    try:
        pk, rise, fall = (float(x) for x in text.split(","))
    except ValueError:
        raise CodesignError(f"--shifted must be PEAK,RISE,FALL in % gait, got {text!r}") from None
    ZhangCollins(peak_time=pk, rise_time=rise, fall_time=fall)      # the controller's own checks
    return pk, rise, fall


def parse_torques(text) -> tuple[float, ...]:
    if not text:
        return ()
    try:
        out = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise CodesignError(f"--ideal-torques must be comma-separated N m/kg, got {text!r}") from None
    if any(not 0 < x <= TORQUE_MAX for x in out):
        raise CodesignError(f"--ideal-torques must each lie in (0, {TORQUE_MAX:g}] N m/kg, got {text!r}")
    return out


def check(args) -> None:
    if args.trials < 1 or args.cycles <= 0 or args.warmup < 0:
        raise CodesignError("--trials must be >= 1, --cycles > 0 and --warmup >= 0")
    args.shifted = parse_shifted(args.shifted)
    args.ideal_torques = parse_torques(args.ideal_torques)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--human", default="myolegs")
    ap.add_argument("--human-controller-options", default='{"wa": 20}', metavar="JSON")
    ap.add_argument("--device-options", default=None, metavar="JSON",
                    help="options of the exoskeleton in its conditions, e.g. '{\"fit\": \"ideal\"}'")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--warmup", type=float, default=0.5)
    ap.add_argument("--cycles", type=float, default=2.0)
    ap.add_argument("--shifted", default="48,25,8", metavar="PEAK,RISE,FALL",
                    help="one more exo condition with this profile timing on the firmware phase ('' for none)")
    ap.add_argument("--ideal-torques", default="", metavar="X,Y,...",
                    help="more ideal-torque conditions at these peak torques (N m/kg), the generic timing")
    ap.add_argument("--ideal-only", action="store_true", help="only the conditions without the exoskeleton")
    return run_study(ap, argv, run, table, check)


if __name__ == "__main__":
    sys.exit(main())
