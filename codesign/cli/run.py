"""``codesign run``: one optimization (CMA-ES over the design space), resumable after a kill."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ..errors import CodesignError
from .options import add_execution_args, add_setup_args, spec_from

STRATEGIES = ("co", "control", "structure", "staged")     # codesign.optimize.engine.STRATEGIES (tested equal)


def add_episode_args(p) -> None:
    """Options of the evaluation episodes and the objective (run and compare)."""
    p.add_argument("--cycles", type=float, default=None, help="gait cycles per episode (default: task's duration)")
    p.add_argument("--duration", type=float, default=None, help="episode length in s (overrides --cycles)")
    p.add_argument("--trials", type=int, default=1, help="reference variants averaged per evaluation (default 1)")
    p.add_argument("--budget", type=int, default=300, help="number of evaluations, default design included (300)")
    add_execution_args(p)
    p.add_argument("--objective", default="human_centric", help="objective plugin (default: human_centric)")
    p.add_argument("--weights", default=None, help="objective weights (human_centric: kinematic,effort,interaction[,support]; default 1,1,1,1)")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def config(args, strategy: str, seed: int) -> dict:
    """The run configuration (run.json) of one optimization from the parsed options."""
    spec = spec_from(args)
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


def add_parser(sub) -> None:
    sp = sub.add_parser("run", help="optimize a design (CMA-ES), resumable")
    add_setup_args(sp)
    add_episode_args(sp)
    sp.set_defaults(budget=None)
    sp.add_argument("--strategy", default="co", help="co (all dims), control, structure, or staged (structure, then co from its best) (default: co)")
    sp.add_argument("--seed", type=int, default=0, help="optimizer seed (default 0)")
    sp.add_argument("--out", default=None, help="new run directory")
    sp.add_argument("--resume", default=None, metavar="DIR", help="continue the run in DIR")
    sp.set_defaults(func=run)


def run(args) -> int:
    from ..optimize.engine import check_config, run_optimization   # nevergrad, MuJoCo: only when run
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
        cfg = config(args, args.strategy, args.seed)
        check_config(cfg)
        summary = run_optimization(args.out, cfg, show_progress=not args.quiet)
        out = Path(args.out)
    print(json.dumps({k: summary[k] for k in ("n_evaluations", "best_cost", "default_cost", "wall_s",
                                              "evaluations_per_s")}, default=float))
    print(f"wrote {out / 'evaluations.jsonl'}, {out / 'best.json'} and {out / 'summary.json'}")
    return 0
