"""``codesign simulate``: one episode, recorded (episode.npz, episode_meta.json, summary.json)."""
from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import CodesignError
from .options import add_setup_args, spec_from


def add_parser(sub) -> None:
    sp = sub.add_parser("simulate", help="run one episode and record it")
    add_setup_args(sp, "simulate")
    sp.add_argument("--params", default=None, help="design JSON {name: value} (or a best.json)")
    sp.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the task's)")
    sp.add_argument("--t0", type=float, default=None,
                    help="start: reference time, s (default: the reference's mid-stance, where the body "
                         "carries its weight on one flat foot, or the human controller's own start)")
    sp.add_argument("--trial", type=int, default=0, help="reference variant index")
    sp.add_argument("--record-every", type=int, default=5, help="record every k physics steps")
    sp.add_argument("--out", required=True, help="output directory")
    sp.set_defaults(func=run)


def run(args) -> int:
    # imported when the command runs: building the parser must not load MuJoCo
    from ..analysis import gait, metrics
    from ..design import load_params
    from ..progress import Progress
    from ..sim.jobs import start_of
    from ..sim.rollout import rollout, save_episode
    from ..sim.setup import Setup, describe

    setup = Setup(spec_from(args))
    params = load_params(args.params) if args.params else {}
    design = setup.design(params)
    duration = args.duration if args.duration is not None else setup.task.default_duration()
    if duration <= 0:
        raise CodesignError("--duration must be > 0")
    setup.use_reference(args.trial)
    if args.t0 is not None and not (math.isfinite(args.t0) and args.t0 >= 0):
        raise CodesignError(f"--t0 must be >= 0 s, got {args.t0}")
    t0 = args.t0 if args.t0 is not None else start_of(setup.comp.reference, setup.human_ctrl)
    bar = Progress(1.0, "simulate", unit="episode")
    record, meta = rollout(setup.comp, setup.human_ctrl, setup.device_ctrl, duration, t0=t0,
                           record_every=args.record_every, progress=bar.set)
    bar.close()
    meta["design"] = design
    # gait figures after the start (a second, or a quarter of a short episode): every controller
    gait_warmup = min(1.0, 0.25 * float(meta["duration_s"]))
    figures = {k: (v if not isinstance(v, float) or math.isfinite(v) else None)      # NaN -> null
               for k, v in gait.gait_summary(record, meta, gait_warmup).items()}
    summary = {**metrics.summarize(record, meta), **figures,
               "gait_warmup_s": gait_warmup, "fell": meta["fell"], "diverged": meta["diverged"],
               "reason": meta["reason"], "wall_s": meta["wall_s"], "realtime_factor": meta["realtime_factor"],
               "duration_s": meta["duration_s"], "setup": describe(setup), "design": design}
    out = Path(args.out)
    save_episode(out, record, meta, summary)
    keys = ("duration_s", "fell", "wall_s", "realtime_factor", "joint_rms_rad", "muscle_effort",
            "peak_strap_force_n", "aid_force_rms_bw", "speed_m_s", "net_metabolic_w_per_kg",
            "cost_of_transport_j_per_kg_m", "cadence_steps_per_min", "step_length_m", "grf_peak_bw",
            "start_landing_bw")
    print(json.dumps({k: summary.get(k) for k in keys}, default=float))
    print(f"wrote {out / 'episode.npz'} and {out / 'summary.json'}")
    return 3 if meta["diverged"] else 0
