"""Hand changes of a reflex parameter file, each walked from the same held-out starts: falls, net
metabolic rate (Umberger 2010, the muscles' anatomical masses), cost of transport and speed.

``--set`` is a JSON list of parameter changes (objects), each walked on its own against the file as
it is (the first row); starts as every reflex study pairs its conditions (the walk task's variant
starts, joint speeds perturbed by ``--start-noise`` with validate's seeds for ``--seed``).
Writes ``summary.json`` and ``table.md``.

    python studies/reflex_sweep.py --set '[{"k_TA_load": 0.6}, {"K_TA": 4.0}]' --trials 4 \\
        --seconds 12 --out runs/sweep [--params FILE]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from codesign.analysis.metabolics import metabolic_rate
from codesign.errors import CodesignError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reflexkit import reflex_spec, run_main, shipped_file, walk_arguments, walk_trials  # noqa: E402


def parse_set(text: str) -> list[dict]:
    try:
        changes = json.loads(text)
    except json.JSONDecodeError:
        raise CodesignError("--set: not a JSON list of objects") from None
    if not isinstance(changes, list) or not all(isinstance(c, dict) for c in changes):
        raise CodesignError("--set: not a JSON list of objects")
    return changes


def walk(params, args) -> dict:
    spec = reflex_spec(args.human, params)
    results = walk_trials(spec, {}, args.trials, args.seconds, args.warmup, args.start_noise, args.seed,
                          args.workers, "sweep")
    walked = [(r, m) for r, m in results if not (m["fell"] or m["diverged"])]
    rates = [metabolic_rate(r, m, warmup=args.warmup) for r, m in walked]

    def mean(f):
        return float(np.mean([f(x) for x in rates])) if rates else float("nan")
    return {"falls": len(results) - len(walked), "walked_s": [float(m["duration_s"]) for _, m in results],
            "net_w_kg": mean(lambda x: x["mean_w_per_kg"]["net"]), "cot_j_kg_m": mean(lambda x: x["net_cost_of_transport"]),
            "speed_m_s": mean(lambda x: x["speed_m_s"])}


def table(out: dict) -> str:
    lines = [f"Hand changes of {out['params']}, {out['trials']} held-out starts x {out['seconds']} s each", "",
             "| change | falls | net W/kg | CoT J/(kg m) | speed m/s |", "| --- | --- | --- | --- | --- |"]
    for row in out["rows"]:
        lines.append(f"| {json.dumps(row['change']) if row['change'] else 'as it is'} | {row['falls']} of {out['trials']} | "
                     f"{row['net_w_kg']:.2f} | {row['cot_j_kg_m']:.2f} | {row['speed_m_s']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--set", required=True, help="a JSON list of parameter changes, each walked on its own")
    walk_arguments(p, trials=4, seconds=12.0)
    args = p.parse_args(argv)

    def body():
        from codesign_reflex import params as P
        changes = parse_set(args.set)
        if args.trials < 1 or args.seconds <= args.warmup:
            raise CodesignError("need --trials >= 1 and --seconds > --warmup")
        source = shipped_file(args.human) if args.params == "shipped" else args.params
        if not Path(source).is_file():
            raise CodesignError(f"--params {source}: no such file")
        base, _ = P.load(source)
        variants = [P.check({**base, **change}) for change in changes]   # names and bounds, before walking
        rows = [{"change": {}, **walk(source, args)}]
        for change, values in zip(changes, variants):
            rows.append({"change": change, **walk(values, args)})
            print(table({"params": args.params, "trials": args.trials, "seconds": args.seconds, "rows": rows[-1:]})
                  .splitlines()[-1], flush=True)
        out = {"params": args.params, "human": args.human, "trials": args.trials, "seconds": args.seconds,
               "warmup_s": args.warmup, "start_noise": args.start_noise, "seed": args.seed, "rows": rows,
               "metabolic_model": "umberger2010, anatomical muscle masses"}
        d = Path(args.out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "summary.json").write_text(json.dumps(out, indent=1))
        (d / "table.md").write_text(table(out))
        print(table(out))
    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
