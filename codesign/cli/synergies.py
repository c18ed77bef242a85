"""``codesign synergies``: muscle synergy groups (random passive motion + k-medoids)."""
from __future__ import annotations

from pathlib import Path

from .. import registry
from ..errors import CodesignError
from .options import json_object


def add_parser(sub) -> None:
    sp = sub.add_parser("synergies", help="compute muscle synergy groups (random passive motion + k-medoids)")
    d = registry.defaults("synergies")
    sp.add_argument("--human", default=d.get("human"), help=f"human plugin (default: {d.get('human')})")
    sp.add_argument("--human-options", default=None, metavar="JSON",
                    help="options of the human as a JSON object (ms_human_700: '{\"path\": DIR}')")
    sp.add_argument("--task", default=d.get("task"), help="task whose references set the joint ranges ('none': joint ranges)")
    sp.add_argument("--trials", type=int, default=10)
    sp.add_argument("--groups", type=int, required=True, help="number of groups K")
    sp.add_argument("--samples", type=int, default=600, help="random passive poses")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--out", default=None, help="JSON file to write (muscle -> group)")
    sp.set_defaults(func=run)


def run(args) -> int:
    from ..rl.synergy import compute_synergies   # MuJoCo: only when run
    if args.groups < 1:
        raise CodesignError("--groups must be >= 1")
    human = registry.create("humans", args.human, **json_object(args.human_options, "--human-options"))
    refs = registry.create("tasks", args.task).references(human, {"trials": args.trials}) if args.task != "none" else None
    syn = compute_synergies(human, args.groups, seed=args.seed, references=refs, samples=args.samples)
    for g, members in enumerate(syn.group_members()):
        print(f"{g:3d}: {' '.join(members)}")
    if args.out:
        syn.save(Path(args.out))
        print(f"wrote {args.out} ({len(syn.muscles)} muscles in {syn.groups} groups)")
    return 0
