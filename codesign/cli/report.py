"""``codesign report RUN_DIR``: figures and report.md of a run (and optional compare/validate dirs)."""
from __future__ import annotations

import json
from pathlib import Path

from .options import add_execution_args


def add_parser(sub) -> None:
    sp = sub.add_parser("report", help="figures and report.md for a run directory")
    sp.add_argument("run_dir", help="a `codesign run` output directory")
    sp.add_argument("--out", default=None, help="output directory (default: RUN_DIR/report)")
    sp.add_argument("--compare", default=None, help="a `codesign compare` directory (strategies figure)")
    sp.add_argument("--tracking", default=None, help="a `codesign validate tracking` directory")
    sp.add_argument("--push", default=None, help="a `codesign validate push` directory")
    sp.add_argument("--trials", type=int, default=10, help="trials for the alignment figure (default 10)")
    sp.add_argument("--cycles", type=float, default=1.0, help="gait cycles per alignment trial")
    add_execution_args(sp)
    sp.add_argument("--no-render", action="store_true", help="skip the rendered image strip")
    sp.set_defaults(func=run)


def run(args) -> int:
    from ..analysis.report import make_report   # loads MuJoCo and matplotlib: only when run
    numbers = make_report(args.run_dir, args.out, compare_dir=args.compare, tracking_dir=args.tracking,
                          push_dir=args.push, trials=args.trials, cycles=args.cycles, workers=args.workers,
                          render=not args.no_render, scheduler=args.scheduler)
    out = Path(args.out or Path(args.run_dir) / "report")
    print(json.dumps({k: numbers[k] for k in ("n_evaluations", "default_cost", "best_cost")}))
    print(f"wrote {out / 'report.md'} and its figures")
    return 0
