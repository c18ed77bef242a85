"""``codesign run``: one optimization (CMA-ES over the design space), resumable after a kill; with
``--pareto`` the non-dominated set of the objective's cost terms, with ``--humans`` one design for a
population of bodies."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from .. import registry
from ..errors import CodesignError
from ..optimize.config import DEFAULT_BUDGET
from .options import add_execution_args, add_setup_args, json_object, spec_from


def add_episode_args(p) -> None:
    """Options of the evaluation episodes and the objective (run and compare)."""
    p.add_argument("--cycles", type=float, default=None, help="gait cycles per episode (default: task's duration)")
    p.add_argument("--duration", type=float, default=None, help="episode length in s (overrides --cycles)")
    p.add_argument("--warmup", type=float, default=None,
                   help="s simulated before each episode's measured part and left out of the objective "
                        "(default: the task's; walk: a quarter gait cycle)")
    p.add_argument("--trials", type=int, default=1, help="reference variants averaged per evaluation (default 1)")
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET,
                   help=f"number of evaluations, default design included ({DEFAULT_BUDGET})")
    add_execution_args(p)
    p.add_argument("--objective", default=None, help="objective plugin (default: the task's)")
    p.add_argument("--weights", default=None, help="objective weights, comma-separated (the objective's own, see its README)")
    p.add_argument("--objective-options", default=None, metavar="JSON",
                   help="options of the objective as a JSON object, e.g. '{\"metabolic_weight\": 1}'")
    add_population_args(p)
    p.add_argument("--quiet", action="store_true", help="no progress output")


def add_population_args(p) -> None:
    p.add_argument("--humans", default=None, metavar="FILE",
                   help="population: a JSON list of bodies, each {\"human\": NAME, \"human_options\": "
                        "{...}[, \"task_options\": {...}][, \"label\": TEXT]} (task_options: that body's ground, "
                        "e.g. {\"ground\": {\"slope_deg\": 3}}); every design is evaluated on each (replaces --human)")
    p.add_argument("--population-combine", default=None, metavar="HOW",
                   help="with --humans: how the bodies' normalized costs combine, mean or worst (default: mean)")


def _task_objective(task: str) -> str:
    """The objective a task asks for when ``--objective`` is not given (``Task.default_objective``)."""
    return registry.create("tasks", task).default_objective()


def config(args, strategy: str, seed: int) -> dict:
    """The run configuration (run.json) of one optimization from the parsed options."""
    spec = spec_from(args, defaults=False)     # defaults below, once the population has named the body
    if args.trials is not None:
        if args.trials <= 0:
            raise CodesignError("--trials must be > 0")
        spec.task_options["trials"] = args.trials
    opts = json_object(getattr(args, "objective_options", None), "--objective-options")
    if args.weights:
        if "weights" in opts:
            raise CodesignError("give the weights either with --weights or in --objective-options, not both")
        try:
            opts["weights"] = [float(w) for w in args.weights.split(",")]
        except ValueError:
            raise CodesignError(f"--weights must be comma-separated numbers, got '{args.weights}'") from None
    objective = args.objective or _task_objective(spec.task)
    population = population_from(args, spec)
    registry.apply_spec_defaults(spec)
    cfg = {"spec": dataclasses.asdict(spec), "strategy": strategy, "budget": args.budget,
           "workers": args.workers, "scheduler": args.scheduler, "seed": seed,
           "episode": {"duration": args.duration, "cycles": args.cycles, "warmup": args.warmup, "t0": None,
                       "trials": args.trials},
           "objective": objective, "objective_options": opts}
    if population:
        cfg["population"] = population
    pareto = _pareto(args)
    if pareto is not None:
        cfg["pareto"] = pareto
    return cfg


def population_from(args, spec) -> dict | None:
    """The population of ``--humans FILE`` [``--population-combine HOW``] (None without it), checked;
    with one, ``spec`` (before its defaults are applied) names its first body, as the run's spec does
    for reports and tools."""
    from ..optimize.population import check_humans, combiner, read_humans
    combine = getattr(args, "population_combine", None)
    if not getattr(args, "humans", None):
        if combine is not None:
            raise CodesignError("--population-combine needs --humans FILE")
        return None
    if args.human_options:
        raise CodesignError("--humans gives each body's options; drop --human-options")
    combiner(combine or "mean")
    population = {"humans": check_humans(read_humans(args.humans)), "combine": combine or "mean"}
    first = population["humans"][0]
    spec.human, spec.human_options = first["human"], dict(first["human_options"])
    return population


def _pareto(args) -> dict | None:
    terms, ref = getattr(args, "pareto", None), getattr(args, "pareto_reference", None)
    if terms is None:
        if ref is not None:
            raise CodesignError("--pareto-reference needs --pareto")
        return None
    out = {"terms": [t.strip() for t in terms.split(",") if t.strip()] if terms else None}
    if ref is not None:
        out["reference"] = ref
    return out


def add_parser(sub) -> None:
    sp = sub.add_parser("run", help="optimize a design (CMA-ES), resumable")
    add_setup_args(sp, "run")
    add_episode_args(sp)
    sp.set_defaults(budget=None)
    sp.add_argument("--strategy", default="co", help="co (all dims), control, structure, or staged (structure, then co from its best) (default: co)")
    sp.add_argument("--seed", type=int, default=0, help="optimizer seed (default 0)")
    sp.add_argument("--pareto", nargs="?", const="", default=None, metavar="TERMS",
                    help="multi-objective: the non-dominated set of these comma-separated cost terms (default: "
                         "the objective's pareto_terms, else its weighted terms), e.g. C_kinematic,C_effort,C_interaction; written to "
                         "pareto.json")
    sp.add_argument("--pareto-reference", type=float, default=None, metavar="R",
                    help="with --pareto: the hypervolume reference point on every axis, in units of the default "
                         "design's value (default 2)")
    sp.add_argument("--out", default=None, help="new run directory")
    sp.add_argument("--resume", default=None, metavar="DIR", help="continue the run in DIR")
    sp.set_defaults(func=run)


def resume(args) -> tuple[dict, Path]:
    """Continue the run in ``args.resume`` with the budget / workers / scheduler given; (summary, dir)."""
    from ..optimize.engine import run_optimization
    if not (Path(args.resume) / "run.json").exists():
        raise CodesignError(f"cannot resume {args.resume}: no run.json there")
    summary = run_optimization(args.resume, resume=True, show_progress=not args.quiet,
                               overrides={"budget": args.budget, "workers": args.workers,
                                          "scheduler": args.scheduler})
    return summary, Path(args.resume)


def run(args) -> int:
    from ..optimize.engine import check_config, run_optimization   # nevergrad, MuJoCo: only when run
    if args.resume:
        if args.out and Path(args.out) != Path(args.resume):
            raise CodesignError("give either --resume DIR or --out DIR, not both")
        if args.budget is not None and args.budget <= 0:
            raise CodesignError(f"--budget must be a positive integer, got {args.budget}")
        fixed = [f for f, v in (("--pareto", args.pareto), ("--pareto-reference", args.pareto_reference),
                                ("--humans", args.humans), ("--population-combine", args.population_combine),
                                ("--objective-options", args.objective_options)) if v is not None]
        if fixed:
            raise CodesignError(f"{fixed[0]} is fixed when a run starts; --resume continues {args.resume} as it "
                                "was started (see its run.json)")
        summary, out = resume(args)
    else:
        if not args.out:
            raise CodesignError("--out DIR is required (or --resume DIR)")
        args.budget = DEFAULT_BUDGET if args.budget is None else args.budget
        cfg = config(args, args.strategy, args.seed)
        check_config(cfg)
        summary = run_optimization(args.out, cfg, show_progress=not args.quiet)
        out = Path(args.out)
    keys = ("n_evaluations", "best_cost", "default_cost", "wall_s", "evaluations_per_s", "pareto_front_size")
    print(json.dumps({k: summary[k] for k in keys if k in summary}, default=float))
    extra = f", {out / 'pareto.json'}" if "pareto_front_size" in summary else ""
    print(f"wrote {out / 'evaluations.jsonl'}, {out / 'best.json'}{extra} and {out / 'summary.json'}")
    return 0
