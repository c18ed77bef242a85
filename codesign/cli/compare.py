"""``codesign compare``: the strategies over several seeds, with medians, bootstrap intervals and
paired (same-seed) comparisons of co against each other strategy (:mod:`codesign.analysis.statistics`)."""
from __future__ import annotations

import json
from pathlib import Path

from ..errors import CodesignError
from .options import add_setup_args
from ..optimize.strategies import STRATEGIES
from .run import add_episode_args, config

#: compared when --strategies is not given: co against the two single-domain searches; staged
#: (structure, then co from its best) is the fourth, opt-in: --strategies co,control,structure,staged
DEFAULT_STRATEGIES = ("co", "control", "structure")
#: the strategy the paired comparisons take as "a" (a - other, per seed)
REFERENCE = "co"


def add_parser(sub) -> None:
    sp = sub.add_parser("compare", help="run the strategies for several seeds and compare them statistically")
    add_setup_args(sp, "compare")
    add_episode_args(sp)
    sp.add_argument("--seeds", type=int, default=5, help="seeds per strategy (default 5)")
    sp.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    sp.add_argument("--strategies", default=None,
                    help=f"comma-separated, of {','.join(STRATEGIES)} (default: {','.join(DEFAULT_STRATEGIES)})")
    sp.add_argument("--runs", default=None, metavar="DIR",
                    help="compare the runs already in DIR (its <strategy>_seed<k> run directories, from "
                         "`codesign compare` or a study such as studies/reflex_strategies.py, whose joint fits "
                         "count as the strategy they split the design as) over the evaluations every run has; "
                         "nothing is run")
    sp.add_argument("--out", required=True, help="output directory")
    sp.set_defaults(func=run)


def existing_runs(d: Path) -> dict[str, list[Path]]:
    """strategy -> its run directories in ``d`` by seed: ``<name>_seed<k>`` holding a run, labelled by
    the run's own strategy (a joint fit by the device strategy it stands for, runfiles.JOINT_AS)."""
    from ..runfiles import JOINT_AS
    found: dict[str, dict[int, Path]] = {}
    for sub in sorted(Path(d).glob("*_seed*")):
        stem, _, k = sub.name.rpartition("_seed")
        if not k.isdigit() or not (sub / "run.json").is_file() or not (sub / "evaluations.jsonl").is_file():
            continue
        strategy = json.loads((sub / "run.json").read_text()).get("strategy") or stem
        found.setdefault(JOINT_AS.get(strategy, strategy), {})[int(k)] = sub
    if not found:
        raise CodesignError(f"--runs {d}: no <strategy>_seed<k> run directories in it")
    return {s: [runs[k] for k in sorted(runs)] for s, runs in found.items()}


def _stage_boundary(run_dir: Path) -> int | None:
    try:
        return json.loads((run_dir / "run.json").read_text()).get("stage1_budget")
    except (OSError, ValueError):
        return None


def run(args) -> int:
    from ..optimize.engine import check_config, run_optimization   # only when run
    if args.runs:
        return summarize(existing_runs(Path(args.runs)), Path(args.out), None)
    if args.seeds <= 0:
        raise CodesignError("--seeds must be > 0")
    strategies = args.strategies.split(",") if args.strategies else list(DEFAULT_STRATEGIES)
    for s in strategies:
        if s not in STRATEGIES:
            raise CodesignError(f"unknown strategy '{s}' (known: {', '.join(STRATEGIES)})")
    if len(set(strategies)) != len(strategies):
        raise CodesignError(f"--strategies names a strategy twice: {args.strategies}")
    cfgs = {(s, k): config(args, s, args.seed + k) for s in strategies for k in range(args.seeds)}
    for c in cfgs.values():
        check_config(c)
    out = Path(args.out)
    runs: dict[str, list[Path]] = {}
    for s in strategies:
        for k in range(args.seeds):
            d = out / f"{s}_seed{k}"
            done = d / "summary.json"
            if done.exists() and json.loads(done.read_text()).get("n_evaluations") == args.budget:
                pass                                      # finished earlier: reuse
            elif (d / "run.json").exists():
                run_optimization(d, resume=True, show_progress=not args.quiet, overrides={"budget": args.budget})
            else:
                run_optimization(d, cfgs[(s, k)], show_progress=not args.quiet)
            runs.setdefault(s, []).append(d)
    return summarize(runs, out, args.budget, [args.seed + k for k in range(args.seeds)])


def summarize(runs: dict[str, list[Path]], out: Path, budget: int | None, seeds=None) -> int:
    """compare.json, compare.png and the table of ``runs`` (strategy -> run directories by seed) over
    their first ``budget`` evaluations (None: as many as every run has)."""
    from ..analysis.statistics import CI_METHOD, format_table, plot_comparison, summarize_strategies
    from ..optimize.engine import cost_curve
    from ..optimize.store import read_evaluations, write_json_atomic
    rows = {d: read_evaluations(d) for ds in runs.values() for d in ds}
    if budget is None:
        budget = min(len(r) for r in rows.values())
    if budget < 1:
        raise CodesignError("a run to compare holds no evaluation yet")
    seeds = seeds if seeds is not None else list(range(max(len(ds) for ds in runs.values())))
    result = {"budget": budget, "seeds": seeds, "strategies": {}}
    curves_of, finals_of, boundaries = {}, {}, {}
    for s, dirs in runs.items():
        curves, finals = {}, []
        for k, d in enumerate(dirs):
            curve = cost_curve(rows[d])[:budget]       # equal total evaluations for all
            curves[f"seed{k}"] = curve
            finals.append(curve[-1])
            if s == "staged" and _stage_boundary(d) is not None:
                boundaries[s] = _stage_boundary(d)
        curves_of[s], finals_of[s] = list(curves.values()), finals
        result["strategies"][s] = {"curves": curves, "final": finals, "runs": [str(d) for d in dirs]}
    stats = summarize_strategies(finals_of, reference=REFERENCE)
    for s, v in stats["strategies"].items():
        result["strategies"][s].update(median_final_cost=v["median"], ci=v["ci"], ci_level=v["ci_level"],
                                       n_seeds=v["n"], min_final_cost=v["min"], max_final_cost=v["max"])
        if s in boundaries:
            result["strategies"][s]["stage1_budget"] = boundaries[s]
    result["paired"] = stats["paired"]
    result["statistics"] = {
        "final_cost": "min cost over the run's first `budget` evaluations / the default design's cost",
        "ci": f"{CI_METHOD} of the median, 10000 resamples, resampling seed 0",
        "paired": f"per seed k (the same CMA seed for both strategies): {REFERENCE} - other; negative = {REFERENCE} "
                  "better; sign test and Wilcoxon signed-rank p two-sided, zero differences dropped; with n "
                  "nonzero differences neither can go below min_attainable_p = 2 / 2**n (0.0625 for n = 5)"}
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "compare.json", result)
    plot_comparison(curves_of, stats, out / "compare.png", boundaries=boundaries)
    print(format_table(stats, reference=REFERENCE))
    print(f"wrote {out / 'compare.json'} and {out / 'compare.png'}")
    return 0
