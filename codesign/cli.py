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
    p.add_argument("--reference", default=None, help="reference motion file (OpenSim .mot/.sto) for the task")
    p.add_argument("--human-controller", default=human_controller,
                   help=f"human motor controller plugin (default: {human_controller})")
    p.add_argument("--policy", default=None, help="policy checkpoint for --human-controller policy")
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
    hc = {}
    if getattr(args, "policy", None):
        hc["checkpoint"] = args.policy
    return SetupSpec(human=args.human, device=None if args.device in (None, "none") else args.device,
                     interface=args.interface, task=args.task, human_controller=args.human_controller,
                     device_controller=args.device_controller,
                     human_options={"path": args.human_path} if args.human_path else {},
                     task_options={"reference": args.reference} if args.reference else {},
                     interface_options=iface, human_controller_options=hc)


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

    for extra in _EXTRA_COMMANDS:
        extra(sub)
    return p


_EXTRA_COMMANDS: list = []


def main(argv=None) -> int:
    warnings.filterwarnings("ignore", message=".*empty prefix.*")
    parser = build_parser()
    args = parser.parse_args(argv)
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
