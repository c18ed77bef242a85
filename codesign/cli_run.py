"""``codesign run`` (one optimization, resumable) and ``codesign compare`` (the three strategies over
several seeds).  Registered into codesign.cli at import time."""
from __future__ import annotations

import dataclasses
import json
import statistics
from pathlib import Path

from . import cli
from .interfaces import CodesignError


def _episode_args(p):
    p.add_argument("--cycles", type=float, default=None, help="gait cycles per episode (default: task's duration)")
    p.add_argument("--duration", type=float, default=None, help="episode length in s (overrides --cycles)")
    p.add_argument("--trials", type=int, default=1, help="reference variants averaged per evaluation (default 1)")
    p.add_argument("--budget", type=int, default=300, help="number of evaluations, default design included (300)")
    p.add_argument("--workers", type=int, default=None,
                   help="parallel evaluations (default: os.cpu_count(); with --scheduler: the cluster's threads)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:port)")
    p.add_argument("--objective", default="human_centric", help="objective plugin (default: human_centric)")
    p.add_argument("--weights", default=None, help="objective weights w1,w2,w3 (default 1,1,1)")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def _config(args, strategy: str, seed: int) -> dict:
    spec = cli._spec_from(args)
    if args.trials is not None:
        if args.trials <= 0:
            raise CodesignError("--trials must be > 0")
        spec.task_options["trials"] = args.trials
    if args.duration is not None and args.duration <= 0:
        raise CodesignError("--duration must be > 0")
    if args.cycles is not None and args.cycles <= 0:
        raise CodesignError("--cycles must be > 0")
    opts = {}
    if args.weights:
        try:
            opts["weights"] = [float(w) for w in args.weights.split(",")]
        except ValueError:
            raise CodesignError(f"--weights must be comma-separated numbers, got '{args.weights}'") from None
    return {"spec": dataclasses.asdict(spec), "strategy": strategy, "budget": args.budget,
            "workers": args.workers, "scheduler": args.scheduler, "seed": seed,
            "episode": {"duration": args.duration, "cycles": args.cycles, "t0": 0.0, "trials": args.trials},
            "objective": args.objective, "objective_options": opts}


def cmd_run(args) -> int:
    from .optimize import STRATEGIES, check_config, run_optimization
    if args.resume:
        if args.out and Path(args.out) != Path(args.resume):
            raise CodesignError("give either --resume DIR or --out DIR, not both")
        if args.budget is not None and args.budget <= 0:
            raise CodesignError(f"--budget must be a positive integer, got {args.budget}")
        if not (Path(args.resume) / "run.json").exists():
            raise CodesignError(f"cannot resume {args.resume}: no run.json there")
        summary = run_optimization(args.resume, resume=True, show_progress=not args.quiet,
                                   overrides={"budget": args.budget, "workers": args.workers,
                                              "scheduler": args.scheduler})
        out = Path(args.resume)
    else:
        if not args.out:
            raise CodesignError("--out DIR is required (or --resume DIR)")
        if args.strategy not in STRATEGIES:
            raise CodesignError(f"unknown strategy '{args.strategy}' (known: {', '.join(STRATEGIES)})")
        args.budget = 300 if args.budget is None else args.budget
        cfg = _config(args, args.strategy, args.seed)
        check_config(cfg)
        summary = run_optimization(args.out, cfg, show_progress=not args.quiet)
        out = Path(args.out)
    print(json.dumps({k: summary[k] for k in ("n_evaluations", "best_cost", "default_cost", "wall_s",
                                              "evaluations_per_s")}, default=float))
    print(f"wrote {out / 'evaluations.jsonl'}, {out / 'best.json'} and {out / 'summary.json'}")
    return 0


def cmd_compare(args) -> int:
    from .optimize import STRATEGIES, check_config, cost_curve, run_optimization
    from .store import read_evaluations
    if args.seeds <= 0:
        raise CodesignError("--seeds must be > 0")
    strategies = args.strategies.split(",") if args.strategies else list(STRATEGIES)
    for s in strategies:
        if s not in STRATEGIES:
            raise CodesignError(f"unknown strategy '{s}' (known: {', '.join(STRATEGIES)})")
    cfgs = {(s, k): _config(args, s, args.seed + k) for s in strategies for k in range(args.seeds)}
    for c in cfgs.values():
        check_config(c)
    out = Path(args.out)
    result = {"budget": args.budget, "seeds": [args.seed + k for k in range(args.seeds)], "strategies": {}}
    for s in strategies:
        curves, finals = {}, []
        for k in range(args.seeds):
            d = out / f"{s}_seed{k}"
            done = d / "summary.json"
            if done.exists() and json.loads(done.read_text()).get("n_evaluations") == args.budget:
                pass                                      # finished earlier: reuse
            elif (d / "run.json").exists():
                run_optimization(d, resume=True, show_progress=not args.quiet, overrides={"budget": args.budget})
            else:
                run_optimization(d, cfgs[(s, k)], show_progress=not args.quiet)
            curve = cost_curve(read_evaluations(d))
            curves[f"seed{k}"] = curve
            finals.append(curve[-1])
        result["strategies"][s] = {"curves": curves, "final": finals, "median_final_cost": statistics.median(finals)}
    out.mkdir(parents=True, exist_ok=True)
    from .store import write_json_atomic
    write_json_atomic(out / "compare.json", result)
    print(json.dumps({s: v["median_final_cost"] for s, v in result["strategies"].items()}))
    print(f"wrote {out / 'compare.json'}")
    return 0


def register(sub) -> None:
    sp = sub.add_parser("run", help="optimize a design (CMA-ES), resumable")
    cli._setup_args(sp)
    _episode_args(sp)
    sp.set_defaults(budget=None)
    sp.add_argument("--strategy", default="co", help="co (all dims), control, or structure (default: co)")
    sp.add_argument("--seed", type=int, default=0, help="optimizer seed (default 0)")
    sp.add_argument("--out", default=None, help="new run directory")
    sp.add_argument("--resume", default=None, metavar="DIR", help="continue the run in DIR")
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("compare", help="run co/control/structure for several seeds and compare")
    cli._setup_args(sp)
    _episode_args(sp)
    sp.add_argument("--seeds", type=int, default=3, help="seeds per strategy (default 3)")
    sp.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    sp.add_argument("--strategies", default=None, help="comma-separated subset (default: co,control,structure)")
    sp.add_argument("--out", required=True, help="output directory")
    sp.set_defaults(func=cmd_compare)


cli._EXTRA_COMMANDS.append(register)
