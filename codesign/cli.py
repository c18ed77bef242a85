"""The ``codesign`` command line.  Every error reaches the user as one line and a non-zero exit:
2 for bad input (unknown plugin, malformed file, out-of-bounds design), 1 for anything unexpected
(run with CODESIGN_DEBUG=1 to see the traceback)."""
from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from pathlib import Path

from .interfaces import CodesignError


def _setup_args(p: argparse.ArgumentParser, human_controller="tracking") -> None:
    p.add_argument("--human", default="myofullbody", help="human plugin (default: myofullbody)")
    p.add_argument("--human-path", default=None, help="model folder for humans loaded from disk (e.g. ms_human_700)")
    p.add_argument("--device", default="openexo", help="device plugin, or 'none' (default: openexo)")
    p.add_argument("--interface", default="straps", help="human-device interface plugin (default: straps)")
    p.add_argument("--task", default="walk", help="task plugin (default: walk)")
    p.add_argument("--reference", default=None, help="reference motion file (OpenSim .mot/.sto) for the task, "
                   "or 'textbook' for the built-in gait's unadapted tables")
    p.add_argument("--task-options", default=None, metavar="JSON",
                   help="options of the task as a JSON object, e.g. '{\"adaptation\": {}}' (walk: a file as "
                        "recorded, without the body's posture offsets; see tasks/codesign_walk/README.md)")
    p.add_argument("--human-controller", default=human_controller,
                   help=f"human motor controller plugin (default: {human_controller})")
    p.add_argument("--policy", default=None, help="policy checkpoint for --human-controller policy")
    p.add_argument("--human-controller-options", default=None, metavar="JSON",
                   help="options of the human controller as a JSON object, e.g. "
                        "'{\"force_cap\": 60, \"weights\": {\"root_xy\": 0}}' (tracking: see its README)")
    p.add_argument("--device-controller", default=None, help="device controller (default: the device's own)")
    p.add_argument("--strap-stiffness", type=float, default=None, help="strap stiffness, N/m per strap")
    p.add_argument("--strap-damping", type=float, default=None, help="strap damping, N s/m per strap")


def _spec_from(args):
    from .session import SetupSpec
    iface = {}
    if getattr(args, "strap_stiffness", None) is not None:
        iface["stiffness"] = args.strap_stiffness
    if getattr(args, "strap_damping", None) is not None:
        iface["damping"] = args.strap_damping
    hc = _json_object(getattr(args, "human_controller_options", None), "--human-controller-options")
    task = _json_object(getattr(args, "task_options", None), "--task-options")
    if args.reference:
        task["reference"] = args.reference
    if getattr(args, "policy", None):
        hc["checkpoint"] = args.policy
    return SetupSpec(human=args.human, device=None if args.device in (None, "none") else args.device,
                     interface=args.interface, task=args.task, human_controller=args.human_controller,
                     device_controller=args.device_controller,
                     human_options={"path": args.human_path} if args.human_path else {},
                     task_options=task,
                     interface_options=iface, human_controller_options=hc)


def _json_object(text, flag: str) -> dict:
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise CodesignError(f"{flag}: not valid JSON ({e.msg} at character {e.pos})") from None
    if not isinstance(value, dict):
        raise CodesignError(f"{flag}: expected a JSON object like '{{\"key\": value}}', got {type(value).__name__}")
    return value


def cmd_plugins(args) -> int:
    from . import registry
    cat = registry.catalogue()
    if args.json:
        out = {k: {n: {"distribution": v["distribution"], "entry_point": v["plugin"]} for n, v in t.items()}
               for k, t in cat.items()}
        print(json.dumps(out, indent=1))
        return 0
    for kind, table in cat.items():
        print(f"{kind}:")
        for name, v in sorted(table.items()):
            print(f"  {name:<16} {v['distribution']}  ({v['plugin']})")
    return 0


def cmd_simulate(args) -> int:
    from . import metrics
    from .design import load_params
    from .progress import Progress
    from .rollout import rollout, save_episode
    from .session import Setup, describe

    setup = Setup(_spec_from(args))
    params = load_params(args.params) if args.params else {}
    design = setup.design(params)
    duration = args.duration if args.duration is not None else setup.task.default_duration()
    if duration <= 0:
        raise CodesignError("--duration must be > 0")
    setup.use_reference(args.trial)
    bar = Progress(1.0, "simulate", unit="episode")
    record, meta = rollout(setup.comp, setup.human_ctrl, setup.device_ctrl, duration, t0=args.t0,
                           record_every=args.record_every, progress=bar.set)
    bar.close()
    meta["design"] = design
    summary = {**metrics.summarize(record, meta), "fell": meta["fell"], "diverged": meta["diverged"],
               "reason": meta["reason"], "wall_s": meta["wall_s"], "realtime_factor": meta["realtime_factor"],
               "duration_s": meta["duration_s"], "setup": describe(setup), "design": design}
    out = Path(args.out)
    save_episode(out, record, meta, summary)
    keys = ("duration_s", "fell", "wall_s", "realtime_factor", "joint_rms_rad", "muscle_effort",
            "peak_strap_force_n", "aid_force_rms_bw")
    print(json.dumps({k: summary.get(k) for k in keys}, default=float))
    print(f"wrote {out / 'episode.npz'} and {out / 'summary.json'}")
    return 3 if meta["diverged"] else 0


def _forces(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--forces must be comma-separated newtons, got {text!r}") from None
    if not vals:
        raise argparse.ArgumentTypeError("--forces is empty")
    return vals


def cmd_validate(args) -> int:
    from .validate import validate_push, validate_tracking
    if args.trials < 1:
        raise CodesignError("--trials must be >= 1")
    spec = _spec_from(args)
    out = Path(args.out)
    if args.kind == "tracking":
        if args.cycles <= 0:
            raise CodesignError("--cycles must be > 0")
        s = validate_tracking(spec, args.trials, args.cycles, out, workers=args.workers)
        keys = ("trials", "fell_trials", "joint_rms_rad", "balance_aid_force_rms_bw", "balance_aid_force_peak_bw",
                "wall_s_per_sim_s")
        print(json.dumps({k: s[k] for k in keys}, default=float))
        print(f"wrote {out / 'summary.json'} and {out / 'tracking.png'}")
    else:
        s = validate_push(spec, args.forces, args.duration, args.trials, out, workers=args.workers)
        for f, r in s["per_force"].items():
            print(f"{float(f):+7.0f} N: recovery {r['recovery_mean_s']} s (sd {r['recovery_sd_s']}), "
                  f"falls {r['falls']}/{r['trials']}, aid peak {r['aid_force_peak_during_push_n']:.0f} N")
        print(f"wrote {out / 'summary.json'} and {out / 'push_recovery.png'}")
    return 0


def cmd_report(args) -> int:
    from .report import make_report
    numbers = make_report(args.run_dir, args.out, compare_dir=args.compare, tracking_dir=args.tracking,
                          push_dir=args.push, trials=args.trials, cycles=args.cycles, workers=args.workers,
                          render=not args.no_render)
    out = Path(args.out or Path(args.run_dir) / "report")
    print(json.dumps({k: numbers[k] for k in ("n_evaluations", "default_cost", "best_cost")}))
    print(f"wrote {out / 'report.md'} and its figures")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="codesign", description=__doc__.splitlines()[0] if __doc__ else None)
    sub = p.add_subparsers(dest="command", required=True)

    sp = sub.add_parser("plugins", help="list every registered plugin and the distribution providing it")
    sp.add_argument("--json", action="store_true", help="machine-readable output")
    sp.set_defaults(func=cmd_plugins)

    sp = sub.add_parser("simulate", help="run one episode and record it")
    _setup_args(sp)
    sp.add_argument("--params", default=None, help="design JSON {name: value} (or a best.json)")
    sp.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the task's)")
    sp.add_argument("--t0", type=float, default=0.0, help="start phase: reference time, s")
    sp.add_argument("--trial", type=int, default=0, help="reference variant index")
    sp.add_argument("--record-every", type=int, default=5, help="record every k physics steps")
    sp.add_argument("--out", required=True, help="output directory")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("validate", help="measure how realistic the human is: tracking or push recovery")
    vsub = sp.add_subparsers(dest="kind", required=True)
    for kind, helptext in (("tracking", "joint tracking over trials with different initial phases"),
                           ("push", "recovery from impulsive forward/backward pelvis pushes")):
        vp = vsub.add_parser(kind, help=helptext)
        _setup_args(vp)
        vp.set_defaults(device="none")
        vp.add_argument("--trials", type=int, default=10, help="trials (different start phases/references)")
        vp.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")
        vp.add_argument("--out", required=True, help="output directory")
        if kind == "tracking":
            vp.add_argument("--cycles", type=float, default=5, help="gait cycles per trial")
        else:
            vp.add_argument("--forces", type=_forces, default=_forces("-200,-150,-100,-50,50,100,150,200"),
                            help="comma-separated push forces, N (+ forward)")
            vp.add_argument("--duration", type=float, default=0.2, help="push duration, s")
        vp.set_defaults(func=cmd_validate)

    sp = sub.add_parser("report", help="figures and report.md for a run directory")
    sp.add_argument("run_dir", help="a `codesign run` output directory")
    sp.add_argument("--out", default=None, help="output directory (default: RUN_DIR/report)")
    sp.add_argument("--compare", default=None, help="a `codesign compare` directory (strategies figure)")
    sp.add_argument("--tracking", default=None, help="a `codesign validate tracking` directory")
    sp.add_argument("--push", default=None, help="a `codesign validate push` directory")
    sp.add_argument("--trials", type=int, default=10, help="trials for the alignment figure (default 10)")
    sp.add_argument("--cycles", type=float, default=1.0, help="gait cycles per alignment trial")
    sp.add_argument("--workers", type=int, default=None, help="parallel processes")
    sp.add_argument("--no-render", action="store_true", help="skip the rendered image strip")
    sp.set_defaults(func=cmd_report)

    for extra in _EXTRA_COMMANDS:
        extra(sub)
    return p


_EXTRA_COMMANDS: list = []
# Commands defined in their own modules register themselves here.
from . import cli_run, cli_train  # noqa: E402,F401


def main(argv=None) -> int:
    warnings.filterwarnings("ignore", message=".*empty prefix.*")
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    # "--forces -200,-150" would look like an option to argparse: glue the value on
    for i in range(len(argv) - 1):
        if argv[i] == "--forces" and argv[i + 1][:1] == "-" and argv[i + 1][1:2].isdigit():
            argv[i:i + 2] = [f"--forces={argv[i + 1]}", ""]
    args = parser.parse_args([a for a in argv if a != ""])
    try:
        return int(args.func(args) or 0)
    except CodesignError as exc:
        print(f"codesign: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("codesign: interrupted (results written so far are kept)", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place that turns surprises into one line
        if os.environ.get("CODESIGN_DEBUG"):
            raise
        print(f"codesign: internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
              "(set CODESIGN_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
