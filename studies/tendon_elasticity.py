"""How much of the reflex walker's energy is the rigid tendons': its recorded walks re-decomposed with a
series-elastic tendon (``codesign.analysis.tendon``) at their recorded tensions, and the net
metabolic rate (Umberger 2010, the muscles' anatomical masses) computed for each.

Per condition (rigid, then each ``--strains`` value, the tendon's strain at the peak isometric force):
the mean net rate and its terms over the trials that walked, the tendons' stored and returned power,
and the muscles whose energy changes most. An estimate at fixed forces: it says how much fibre work
the tendons MuJoCo lacks would take over on this gait, not the gait a compliant muscle would walk.
Writes ``summary.json``, ``table.md`` and ``tendon_elasticity.png``.

    python studies/tendon_elasticity.py --trials 5 --seconds 10 --out runs/tendon
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from codesign.analysis.metabolics import metabolic_rate
from codesign.analysis.tendon import series_elastic_record, tendon_work
from codesign.errors import CodesignError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reflexkit import reflex_spec, run_main, walk_arguments, walk_trials, write_study  # noqa: E402

TERMS = ("activation_maintenance", "shortening_lengthening", "mechanical_work")
TOP_MUSCLES = 8


def condition(results, warmup: float, strain: float | None) -> dict:
    """Mean figures over the trials that walked, rigid (``strain`` None) or with the tendon."""
    rows, per_muscle = [], []
    for rec, meta in results:
        if meta["fell"] or meta["diverged"]:
            continue
        r = rec if strain is None else series_elastic_record(rec, meta, strain)
        met = metabolic_rate(r, meta, warmup=warmup)
        row = {"net_w_kg": met["mean_w_per_kg"]["net"], "cot_j_kg_m": met["net_cost_of_transport"],
               **{k: met["mean_w_per_kg"][k] for k in TERMS}}
        if strain is not None:
            tw = tendon_work(rec, meta, strain, warmup)
            row.update({k: v / met["body_mass_kg"] for k, v in tw.items()})
        rows.append(row)
        per_muscle.append(met["per_muscle_mean_w"])
    if not rows:
        raise CodesignError("every trial fell: nothing to decompose")
    out = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
    out["net_w_kg_sd"] = float(np.std([r["net_w_kg"] for r in rows], ddof=1)) if len(rows) > 1 else 0.0
    out["trials"] = len(rows)
    out["per_muscle_w"] = {n: float(np.mean([p[n] for p in per_muscle])) for n in per_muscle[0]}
    return out


def table(out: dict) -> str:
    lines = [f"Tendon elasticity, {out['params']} ({out['walked']} of {out['trials']} trials walked, "
             f"{out['seconds']} s each)", "",
             "| tendon | net W/kg | activation + maintenance | shortening | work | stored W/kg | returned W/kg |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for c in out["conditions"]:
        s = c.get("stored_w", float("nan"))
        lines.append(f"| {c['label']} | {c['net_w_kg']:.2f} ± {c['net_w_kg_sd']:.2f} | "
                     f"{c['activation_maintenance']:.2f} | {c['shortening_lengthening']:.2f} | "
                     f"{c['mechanical_work']:.2f} | {s:.2f} | {c.get('returned_w', float('nan')):.2f} |")
    lines += ["", "Muscles whose energy changes most (W, rigid -> most compliant):", ""]
    for n, a, b in out["top_muscles"]:
        lines.append(f"* {n}: {a:.1f} -> {b:.1f}")
    return "\n".join(lines) + "\n"


def plot(out: dict, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 4))
    labels = [c["label"] for c in out["conditions"]]
    bottom = np.zeros(len(labels))
    for k, colour in zip(TERMS, ("tab:blue", "tab:orange", "tab:red")):
        v = np.array([c[k] for c in out["conditions"]])
        ax.bar(labels, v, bottom=bottom, label=k.replace("_", " "), color=colour)
        bottom += v
    ax.axhspan(2.0, 3.5, color="tab:green", alpha=0.2, label="people, level walking")
    ax.set_ylabel("net metabolic rate (W/kg)")
    ax.set_title("The same walks, re-decomposed with a series-elastic tendon")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--strains", default="0.033,0.049", help="tendon strains at the peak isometric force")
    walk_arguments(p, trials=5, seconds=10.0)
    args = p.parse_args(argv)

    def body():
        try:
            strains = [float(x) for x in args.strains.split(",") if x.strip()]
        except ValueError:
            raise CodesignError(f"--strains {args.strains!r}: not a comma-separated list of numbers") from None
        if not strains or args.trials < 1 or args.seconds <= args.warmup:
            raise CodesignError("need --strains, --trials >= 1 and --seconds > --warmup")
        spec = reflex_spec(args.human, args.params)
        results = walk_trials(spec, {}, args.trials, args.seconds, args.warmup, args.start_noise, args.seed,
                              args.workers, "tendon")
        conds = [{"label": "rigid (MuJoCo)", "strain_at_f0": 0.0, **condition(results, args.warmup, None)}]
        conds += [{"label": f"strain {s:g}", "strain_at_f0": s, **condition(results, args.warmup, s)} for s in strains]
        a, b = conds[0]["per_muscle_w"], conds[-1]["per_muscle_w"]
        top = sorted(a, key=lambda n: -abs(a[n] - b[n]))[:TOP_MUSCLES]
        out = {"params": args.params, "human": args.human, "trials": args.trials,
               "walked": conds[0]["trials"], "seconds": args.seconds, "warmup_s": args.warmup,
               "start_noise": args.start_noise, "seed": args.seed, "conditions": conds,
               "top_muscles": [(n, a[n], b[n]) for n in top],
               "metabolic_model": "umberger2010, anatomical muscle masses"}
        write_study(args.out, out, table, plot, "tendon_elasticity.png")
    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
