"""``codesign report RUN_DIR``: figures and report.md of a run (and optional compare/validate dirs)."""
from __future__ import annotations

import json
from pathlib import Path

from .options import add_execution_args, json_object


def add_parser(sub) -> None:
    sp = sub.add_parser("report", help="figures and report.md for a run directory")
    sp.add_argument("run_dir", help="a `codesign run` (or `codesign fit-human`) output directory")
    sp.add_argument("--out", default=None, help="output directory (default: RUN_DIR/report)")
    sp.add_argument("--compare", default=None, help="a `codesign compare` directory (strategies figure)")
    sp.add_argument("--tracking", default=None, help="a `codesign validate tracking` directory")
    sp.add_argument("--push", default=None, help="a `codesign validate push` directory")
    sp.add_argument("--study", action="append", default=None, metavar="DIR",
                    help="a study's output directory (its summary.json, table.md and figures, e.g. "
                         "studies/reflex_adaptation.py --out DIR) to include; repeatable")
    sp.add_argument("--pick", choices=("best", "centroid"), default="best",
                    help="the optimized design: the best evaluation (default), or the mean design of the "
                         "last full CMA generation (a --fresh-starts fit's estimate; its best row is the "
                         "luckiest draw on one generation's starts)")
    sp.add_argument("--trials", type=int, default=10,
                    help="held-out trials for the alignment figure and the paired terms (default 10)")
    sp.add_argument("--cycles", type=float, default=1.0, help="gait cycles per held-out trial")
    sp.add_argument("--reference-controller", default=None, metavar="NAME",
                    help="also walk the optimized structure with this device controller (e.g. zero: the "
                         "device switched off) and compare it with the optimized design, trial by trial")
    sp.add_argument("--reference-controller-options", default=None, metavar="JSON",
                    help="options of the reference device controller as a JSON object")
    add_execution_args(sp)
    sp.add_argument("--no-render", action="store_true", help="skip the rendered image strip")
    sp.set_defaults(func=run)


def run(args) -> int:
    from ..reports.report import make_report   # loads MuJoCo and matplotlib: only when run
    numbers = make_report(args.run_dir, args.out, compare_dir=args.compare, tracking_dir=args.tracking,
                          push_dir=args.push, study_dirs=args.study or (), pick=args.pick, trials=args.trials, cycles=args.cycles, workers=args.workers,
                          render=not args.no_render, scheduler=args.scheduler,
                          reference_controller=args.reference_controller,
                          reference_controller_options=json_object(args.reference_controller_options,
                                                                    "--reference-controller-options"))
    out = Path(args.out or Path(args.run_dir) / "report")
    print(json.dumps({k: numbers[k] for k in ("n_evaluations", "default_cost", "best_cost")}))
    print(f"wrote {out / 'report.md'} and its figures")
    return 0
