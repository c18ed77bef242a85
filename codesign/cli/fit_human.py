"""``codesign fit-human``: fit a human motor controller's own parameters (a reflex walker's gains) by
CMA-ES on the gait objective, with the optimizer's engine (store, resume after a kill, progress, the
process pool or Dask).  Without a device it is the unassisted fit; with one (its design fixed at the
default) the human re-plans under it, warm-started from ``--init``; ``--joint`` searches the
device's design together with the gait (when the designer's cost is the human's own)."""
from __future__ import annotations

import dataclasses
import datetime
import json
import sys
from pathlib import Path

from .. import registry
from ..optimize.config import FIT_HUMAN_BUDGET
from ..runfiles import centroid, generation_of
from ..optimize.strategies import JOINT
from ..errors import CodesignError
from .options import add_execution_args, add_setup_args, json_object, spec_from
from .run import add_population_args, population_from, resume


def add_parser(sub) -> None:
    sp = sub.add_parser("fit-human", help="fit the human controller's parameters (CMA-ES on the gait cost), resumable")
    add_setup_args(sp, "fit-human")
    sp.add_argument("--init", default=None, metavar="FILE",
                    help="parameter file the search starts from (default: the controller's own default: "
                         "reflex: its shipped file); 'start' for the controller's unfitted starting values")
    sp.add_argument("--speed", type=float, default=None, help="target walking speed, m/s (reflex default 1.25)")
    sp.add_argument("--duration", type=float, default=10.0, help="measured seconds per trial (default 10)")
    sp.add_argument("--warmup", type=float, default=2.0,
                    help="seconds simulated first and left out of the cost (default 2)")
    sp.add_argument("--trials", type=int, default=1, help="reference variants (start states) per evaluation (default 1)")
    sp.add_argument("--all-trials", action="store_true",
                    help="walk every trial even after one falls, so a fall is graded by the time and distance "
                         "walked over all of them (default: an evaluation stops at its first fall)")
    sp.add_argument("--repeats", type=int, default=None,
                    help="walk each trial this many times, the repeats after the first from its start with "
                         "--start-noise on the joint speeds (the same draws for every candidate): a cost "
                         "that a walk's luck from one exact start cannot lower (default 1)")
    sp.add_argument("--start-noise", type=float, default=None,
                    help="SD of the repeats' noise on the start's joint speeds, rad/s or m/s (e.g. 0.01)")
    sp.add_argument("--fresh-starts", action="store_true",
                    help="perturb every walk (--start-noise) with new draws for each CMA generation, the same "
                         "within one: the fit cannot keep a gait that only survives a few fixed starts")
    sp.add_argument("--pushes", type=float, default=None, metavar="N",
                    help="push the pelvis by +-N newtons along the walk during every walk, one push per "
                         "--push-every s at a random time and sign (SCONE's perturbed gait: 100): "
                         "robustness fitted in, not hoped for")
    sp.add_argument("--push-every", type=float, default=None, metavar="S", help="seconds per push (default 4)")
    sp.add_argument("--push-duration", type=float, default=None, metavar="S", help="seconds each push lasts (default 0.2)")
    add_population_args(sp)
    sp.add_argument("--budget", type=int, default=None, help=f"evaluations, the start included (default {FIT_HUMAN_BUDGET})")
    sp.add_argument("--step", type=float, default=0.05,
                    help="CMA's initial step per parameter, as a fraction of its range (default 0.05)")
    sp.add_argument("--popsize", type=int, default=None,
                    help="CMA's candidates per generation (default: 4 + 3 ln(parameters); SCONE-size fits use 16-40)")
    sp.add_argument("--diagonal", action="store_true",
                    help="separable (diagonal) CMA: learns each parameter's own step within tens of "
                         "generations, where the full covariance of 60 parameters needs thousands")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--joint", nargs="?", const="all", default=None, choices=("all", "control", "structure"),
                    help="search the device's design together with the human's parameters: all of it "
                         "(default), or only its controller (human-in-the-loop tuning of a profile) or structure")
    sp.add_argument("--device-step", type=float, default=None,
                    help="with --joint: the device parameters' initial step, as a fraction of each range "
                         "(default: --step); a profile's few parameters can step further than tens of gains")
    objective = registry.defaults("fit-human").get("objective")
    sp.add_argument("--objective", default=objective, help=f"objective plugin (default: {objective})")
    sp.add_argument("--objective-options", default=None, metavar="JSON",
                    help="options of the objective, e.g. '{\"speed_band\": [1.1, 1.4]}'")
    sp.add_argument("--record-every", type=int, default=10,
                    help="physics steps between recorded samples during the fit (default 10)")
    add_execution_args(sp)
    sp.add_argument("--out", default=None, help="new run directory")
    sp.add_argument("--resume", default=None, metavar="DIR", help="continue the fit in DIR")
    sp.add_argument("--write", default=None, metavar="FILE",
                    help="also write the best parameters to FILE (e.g. the plugin's shipped file)")
    sp.add_argument("--pick", choices=("best", "centroid"), default="best",
                    help="what params.json and --write hold: the best evaluation (default), or the "
                         "centroid: the mean design of the last full CMA generation, which with "
                         "--fresh-starts is the fit's estimate (the best row is its luckiest draw)")
    sp.add_argument("--quiet", action="store_true", help="no progress output")
    sp.set_defaults(func=run)


def joint_strategy(joint: str | None) -> str:
    """The engine strategy of ``--joint`` [all|control|structure] (none: the human alone)."""
    if joint is None:
        return "human"
    return "joint" if joint == "all" else f"joint_{joint}"


def config(args) -> dict:
    spec = spec_from(args, defaults=False)      # defaults below, once the population has named the body
    population = population_from(args, spec)
    registry.apply_spec_defaults(spec)
    if args.init is not None:
        spec.human_controller_options["params"] = args.init
    if args.speed is not None:
        spec.human_controller_options["speed"] = args.speed
    for flag, v in (("--duration", args.duration), ("--trials", args.trials), ("--step", args.step),
                    ("--record-every", args.record_every)):
        if not v > 0:
            raise CodesignError(f"{flag} must be > 0, got {v}")
    if args.warmup < 0:
        raise CodesignError(f"--warmup must be >= 0, got {args.warmup}")
    spec.task_options.setdefault("trials", args.trials)
    if args.pushes is None and (args.push_every is not None or args.push_duration is not None):
        raise CodesignError("--push-every and --push-duration apply to --pushes only")
    pushes = None if args.pushes is None else {
        "force_n": args.pushes, "every_s": 4.0 if args.push_every is None else args.push_every,
        "duration_s": 0.2 if args.push_duration is None else args.push_duration}
    if args.device_step is not None and not args.joint:
        raise CodesignError("--device-step applies to --joint only")
    if args.joint and spec.device is None and spec.device_controller is None:
        raise CodesignError("--joint searches a device's design with the gait: name a --device or a --device-controller")
    return {"spec": dataclasses.asdict(spec), "strategy": joint_strategy(args.joint),
            "budget": FIT_HUMAN_BUDGET if args.budget is None else args.budget, "workers": args.workers,
            "scheduler": args.scheduler, "seed": args.seed, "step0": args.step,
            **({"popsize": args.popsize} if args.popsize is not None else {}),
            **({"device_step0": args.device_step} if args.device_step is not None else {}),
            **({"cma_diagonal": True} if args.diagonal else {}),
            **({"population": population} if population else {}),
            "episode": {"duration": args.duration, "warmup": args.warmup, "t0": 0.0, "trials": args.trials,
                        "record_every": args.record_every, **({"all_trials": True} if args.all_trials else {}),
                        **({"repeats": args.repeats} if args.repeats is not None else {}),
                        **({"start_noise": args.start_noise} if args.start_noise is not None else {}),
                        **({"fresh_starts": True} if args.fresh_starts else {}),
                        **({"pushes": pushes} if pushes else {})},
            "objective": args.objective, "objective_options": json_object(args.objective_options, "--objective-options"),
            "command": "codesign fit-human " + " ".join(sys.argv[2:] if sys.argv[1:2] == ["fit-human"] else [])}


def run(args) -> int:
    from ..optimize.engine import check_config, run_optimization
    from ..optimize.store import read_config
    if args.resume:
        if args.out:
            raise CodesignError("give either --resume DIR or --out DIR, not both")
        summary, out = resume(args)
    else:
        if not args.out:
            raise CodesignError("--out DIR is required (or --resume DIR)")
        cfg = config(args)
        check_config(cfg)
        summary = run_optimization(args.out, cfg, show_progress=not args.quiet)
        out = Path(args.out)
    written = write_parameters(out, read_config(out), args.write, args.pick)
    print(json.dumps({k: summary[k] for k in ("n_evaluations", "best_cost", "default_cost", "wall_s")}, default=float))
    print(f"wrote {', '.join(str(w) for w in written)}")
    return 0


def write_parameters(out: Path, cfg: dict, extra: str | None, pick: str = "best",
                     generation: int | None = None, own: bool = True) -> list[Path]:
    """The human parameters a fit found as a parameter file (params.json in the run unless not
    ``own``, and ``extra``), with the run that made it: the best evaluation's (``pick`` "best"), or
    the mean design of a full CMA generation ("centroid"; ``generation`` None: the last full one)."""
    from ..optimize.store import Store, code_version
    stored = Store(out).read()
    if not stored:
        raise CodesignError(f"{out}: no evaluation stored yet")
    if pick == "centroid":
        popsize = cfg.get("popsize")
        if not popsize:
            raise CodesignError(f"{out}: the run has no fixed --popsize, so no generation to average")
        g, design, rows = centroid(stored, popsize, generation)
        picked = {"centroid_of_generation": g, "of": max(generation_of(r, popsize) for r in stored),
                  "generation_walked_share_median": sorted(r.get("survived", 0.0) for r in rows)[len(rows) // 2]}
    elif pick == "best":
        best = min([r for r in stored if r["status"] == "ok"] or stored, key=lambda r: r["total"])
        design = best["design"]
        picked = {"evaluation": best["id"], "status": best["status"], "cost": best["total"], "terms": best["terms"]}
    else:
        raise CodesignError(f"pick must be 'best' or 'centroid', got {pick!r}")
    setup_human = registry.create("controllers", cfg["spec"]["human_controller"],
                                  **cfg["spec"]["human_controller_options"])
    # bound to the run's human as the run's setups were, so the parameters it held fixed are theirs
    setup_human.bind(registry.create("humans", cfg["spec"]["human"], **(cfg["spec"].get("human_options") or {})))
    names = [d.name for d in setup_human.parameter_space()]
    # the parameters the fit held fixed (a controller's ``free`` subset) are written too: the file
    # must reproduce the walker without the run's options
    values = {**setup_human.parameter_values(), **{k: design[k] for k in names if k in design}}
    hco = cfg["spec"].get("human_controller_options") or {}
    free = hco.get("free")                       # the human parameters searched
    # the options the walker was fitted with (e.g. posture gains), which a controller may take from its file
    fitted_with = {k: v for k, v in hco.items() if k not in ("free", "params")}
    doc = {"parameters": values,
           "provenance": {"command": cfg.get("command", "codesign fit-human"), "run": str(out),
                          **({"free": list(free)} if free else {}),
                          **({"controller_options": fitted_with} if fitted_with else {}),
                          **picked, "evaluations": len(stored),
                          "human": cfg["spec"]["human"], "device": cfg["spec"]["device"],
                          "episode": cfg["episode"], "objective": cfg["objective"],
                          "objective_options": cfg["objective_options"],
                          "code_version": code_version(), "date": datetime.date.today().isoformat()}}
    if (cfg["spec"]["device"] or cfg["spec"].get("device_controller")) and cfg["strategy"] in JOINT:
        doc["device_design"] = {k: v for k, v in design.items() if k not in names}
    paths = ([out / "params.json"] if own else []) + ([Path(extra)] if extra else [])
    for p in paths:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(doc, indent=1, default=float) + "\n")
    return paths
