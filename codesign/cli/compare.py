"""``codesign compare``: the strategies (co, control, structure) over several seeds."""
from __future__ import annotations

import json
import statistics
from pathlib import Path

from ..errors import CodesignError
from .options import add_setup_args
from .run import STRATEGIES, add_episode_args, config


def add_parser(sub) -> None:
    sp = sub.add_parser("compare", help="run co/control/structure for several seeds and compare")
    add_setup_args(sp)
    add_episode_args(sp)
    sp.add_argument("--seeds", type=int, default=3, help="seeds per strategy (default 3)")
    sp.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    sp.add_argument("--strategies", default=None, help="comma-separated subset (default: co,control,structure)")
    sp.add_argument("--out", required=True, help="output directory")
    sp.set_defaults(func=run)


def run(args) -> int:
    from ..optimize.engine import check_config, cost_curve, run_optimization   # only when run
    from ..optimize.store import read_evaluations, write_json_atomic
    if args.seeds <= 0:
        raise CodesignError("--seeds must be > 0")
    strategies = args.strategies.split(",") if args.strategies else list(STRATEGIES)
    for s in strategies:
        if s not in STRATEGIES:
            raise CodesignError(f"unknown strategy '{s}' (known: {', '.join(STRATEGIES)})")
    cfgs = {(s, k): config(args, s, args.seed + k) for s in strategies for k in range(args.seeds)}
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
    write_json_atomic(out / "compare.json", result)
    print(json.dumps({s: v["median_final_cost"] for s, v in result["strategies"].items()}))
    print(f"wrote {out / 'compare.json'}")
    return 0
