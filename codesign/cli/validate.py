"""``codesign validate tracking|push``: how realistic the digital human is."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import CodesignError
from ..optimize.config import check_start_noise
from .options import add_execution_args, add_setup_args, spec_from


def _forces(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--forces must be comma-separated newtons, got {text!r}") from None
    if not vals:
        raise argparse.ArgumentTypeError("--forces is empty")
    return vals


def add_parser(sub) -> None:
    sp = sub.add_parser("validate", help="measure how realistic the human is: tracking or push recovery")
    vsub = sp.add_subparsers(dest="kind", required=True)
    for kind, helptext in (("tracking", "joint tracking over trials with different initial phases"),
                           ("push", "recovery from impulsive forward/backward pelvis pushes")):
        vp = vsub.add_parser(kind, help=helptext)
        add_setup_args(vp, "validate")
        vp.add_argument("--trials", type=int, default=10, help="trials (different start phases/references)")
        add_execution_args(vp)
        vp.add_argument("--out", required=True, help="output directory")
        if kind == "tracking":
            vp.add_argument("--cycles", type=float, default=5, help="gait cycles per trial")
            vp.add_argument("--grf", action="append", default=[], metavar="FILE.mot",
                            help="a force-plate file (OpenSim .mot) to compare the vertical GRF with "
                                 "(grf.png; repeatable)")
            vp.add_argument("--same-start", action="store_true",
                            help="every trial starts at its reference variant's start instead of at phase i / TRIALS: "
                                 "trials differ by the variant's initial state (cadence, stride, amplitudes), as a "
                                 "walker that walks by itself (reflex) is fitted")
            vp.add_argument("--start-noise", type=float, default=0.0, metavar="SD",
                            help="SD (rad/s, m/s) of normal noise on each trial's start joint speeds, a draw per "
                                 "trial: trials from one start differ by a perturbation (default 0)")
            vp.add_argument("--seed", type=int, default=0,
                            help="seed of the --start-noise draws (another seed: other held-out perturbations)")
        else:
            vp.add_argument("--forces", type=_forces, default=_forces("-200,-150,-100,-50,50,100,150,200"),
                            help="comma-separated push forces, N (+ forward)")
            vp.add_argument("--duration", type=float, default=0.2, help="push duration, s")
            vp.add_argument("--phases", type=int, default=None,
                            help="for a human that walks by itself (reflex): all trials start at the reference's "
                                 "start and trial i is pushed at gait phase (i mod PHASES) / PHASES")
        vp.set_defaults(func=run)


def _s(x) -> str:
    return "n/a" if x is None else f"{x:.2f} s"


def run(args) -> int:
    from ..runners.validate import validate_push, validate_tracking   # loads MuJoCo: only when run
    if args.trials < 1:
        raise CodesignError("--trials must be >= 1")
    spec = spec_from(args)
    out = Path(args.out)
    if args.kind == "tracking":
        if args.cycles <= 0:
            raise CodesignError("--cycles must be > 0")
        check_start_noise(args.start_noise)
        if args.seed < 0:
            raise CodesignError("--seed must be >= 0")
        s = validate_tracking(spec, args.trials, args.cycles, out, workers=args.workers, scheduler=args.scheduler,
                              grf_files=args.grf, same_start=args.same_start, start_noise=args.start_noise,
                              seed=args.seed)
        keys = ("trials", "fell_trials", "joint_rms_rad", "balance_aid_force_rms_bw", "balance_aid_force_peak_bw",
                "balance_aid_forward_mean_bw", "balance_aid_power_mean_w", "grf_peak_vertical_bw", "wall_s_per_sim_s")
        print(json.dumps({k: s[k] for k in keys}, default=float))
        g = s["gait"]
        print("gait (mean over trials): " + ", ".join(
            f"{k} {g[k]:.3g}" for k in ("speed_m_s", "net_metabolic_w_per_kg", "cost_of_transport_j_per_kg_m",
                                        "cadence_steps_per_min", "step_length_m", "grf_peak1_bw", "grf_peak2_bw")
            if isinstance(g.get(k), float)))
        print(f"wrote {out / 'summary.json'} and {out / 'tracking.png'}")
    else:
        if args.phases is not None and not 1 <= args.phases <= args.trials:
            raise CodesignError("--phases must be within 1 and --trials")
        s = validate_push(spec, args.forces, args.duration, args.trials, out, phases=args.phases, workers=args.workers,
                          scheduler=args.scheduler)
        for f, r in s["per_force"].items():
            print(f"{float(f):+7.0f} N: joints recovered in {_s(r['recovery_mean_s'])} "
                  f"(peak deviation {r['peak_joint_rms_dev_rad']:.3f} rad RMS), pelvis speed recovered in "
                  f"{_s(r['speed_recovery_mean_s'])} ({r['speed_recovered_trials']}/{r['trials']}; peak "
                  f"deviation {r['peak_speed_dev_mps']:.2f} m/s), falls {r['falls']}/{r['trials']}, "
                  f"aid {r['aid_force_rms_during_push_n']:.0f} N RMS during the push")
        print(f"wrote {out / 'summary.json'} and {out / 'push_recovery.png'}")
    return 0
