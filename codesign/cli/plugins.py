"""``codesign plugins``: every registered plugin and the distribution that provides it."""
from __future__ import annotations

import json

from .. import registry


def add_parser(sub) -> None:
    sp = sub.add_parser("plugins", help="list every registered plugin and the distribution providing it")
    sp.add_argument("--json", action="store_true", help="machine-readable output")
    sp.set_defaults(func=run)


def run(args) -> int:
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
