"""Where the reflex walker's energy goes, muscle group by muscle group.

From ``--trials`` held-out walks of a parameter file (the walk task's variant starts, speeds
perturbed by ``--start-noise``), per reflex group (both legs; the controller's own grouping): the
mean activation of the right leg's group in its stance and in its swing, the group's net metabolic
power (Umberger 2010, the muscles' anatomical masses) and share, and its fibres' positive and net
mechanical power. A group whose positive work far exceeds its net work works against its
antagonists; a group on through both phases is co-contracting. Writes ``summary.json``,
``table.md`` and ``energy_by_group.png``.

    python studies/reflex_energy.py --trials 5 --seconds 10 --out runs/energy [--params FILE]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from codesign.analysis.metabolics import metabolic_rate
from codesign.errors import CodesignError
from codesign_reflex.groups import GROUPS, group_of

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reflexkit import reflex_spec, run_main, walk_arguments, walk_trials, write_study  # noqa: E402


def trial_groups(rec, meta, warmup: float) -> dict:
    """Per group: right-leg stance / swing activation, W (metabolic, positive and net fibre power)."""
    names = list(meta["muscles"])
    sides = [group_of(n) for n in names]        # (group, side) of each leg muscle, the controller's own
    M = len(names)
    t = np.asarray(rec["t"], float)
    keep = t >= t[0] + warmup
    act = np.asarray(rec["act"], float).reshape(-1, M)
    power = -np.asarray(rec["muscle_force"], float).reshape(-1, M) * np.asarray(rec["muscle_velocity"], float).reshape(-1, M)
    stance = np.asarray(rec["human_stance_r"]).astype(bool)
    met = metabolic_rate(rec, meta, warmup=warmup)
    out = {}
    for g in GROUPS:
        idx = [i for i, gs in enumerate(sides) if gs and gs[0] == g]
        right = [i for i in idx if sides[i][1] == 0]
        if not idx:
            continue
        a = act[:, right].mean(axis=1) if right else np.full(t.size, np.nan)
        out[g] = {"stance_act": float(a[keep & stance].mean()), "swing_act": float(a[keep & ~stance].mean()),
                  "metabolic_w": float(sum(met["per_muscle_mean_w"][names[i]] for i in idx)),
                  "positive_work_w": float(np.clip(power[keep][:, idx], 0, None).sum(axis=1).mean()),
                  "net_work_w": float(power[keep][:, idx].sum(axis=1).mean())}
    return {"groups": out, "net_w_kg": float(met["mean_w_per_kg"]["net"]), "body_mass_kg": met["body_mass_kg"],
            "stance_share": float(stance[keep].mean())}


def table(out: dict) -> str:
    lines = [f"Energy by reflex group, {out['params']} ({out['walked']} of {out['trials']} trials walked, "
             f"{out['seconds']} s each): net {out['net_w_kg']:.2f} W/kg, right stance {100 * out['stance_share']:.0f} % of the time",
             "", "| group | activation, stance | activation, swing | metabolic W (share) | positive fibre work W | net fibre work W |",
             "| --- | --- | --- | --- | --- | --- |"]
    total = sum(v["metabolic_w"] for v in out["groups"].values())
    for g, v in sorted(out["groups"].items(), key=lambda kv: -kv[1]["metabolic_w"]):
        lines.append(f"| {g} | {v['stance_act']:.2f} | {v['swing_act']:.2f} | {v['metabolic_w']:.0f} "
                     f"({100 * v['metabolic_w'] / total:.0f} %) | {v['positive_work_w']:.0f} | {v['net_work_w']:+.0f} |")
    return "\n".join(lines) + "\n"


def plot(out: dict, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    items = sorted(out["groups"].items(), key=lambda kv: -kv[1]["metabolic_w"])
    x = np.arange(len(items))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    a1.bar(x, [v["metabolic_w"] for _, v in items], color="tab:red", label="metabolic")
    a1.bar(x, [v["positive_work_w"] for _, v in items], width=0.4, color="tab:orange", label="positive fibre work")
    a1.bar(x, [v["net_work_w"] for _, v in items], width=0.2, color="k", label="net fibre work")
    a1.set_xticks(x, [g for g, _ in items])
    a1.set_ylabel("W (both legs)")
    a1.legend(fontsize=8)
    a2.bar(x - 0.2, [v["stance_act"] for _, v in items], width=0.4, label="stance")
    a2.bar(x + 0.2, [v["swing_act"] for _, v in items], width=0.4, label="swing")
    a2.set_xticks(x, [g for g, _ in items])
    a2.set_ylabel("mean activation (right leg)")
    a2.set_ylim(0, 1)
    a2.legend(fontsize=8)
    fig.suptitle(f"Where the energy goes: {out['net_w_kg']:.1f} W/kg net")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    walk_arguments(p, trials=5, seconds=10.0)
    args = p.parse_args(argv)

    def body():
        if args.trials < 1 or args.seconds <= args.warmup:
            raise CodesignError("need --trials >= 1 and --seconds > --warmup")
        spec = reflex_spec(args.human, args.params)
        results = walk_trials(spec, {}, args.trials, args.seconds, args.warmup, args.start_noise, args.seed,
                              args.workers, "energy")
        per = [trial_groups(r, m, args.warmup) for r, m in results if not (m["fell"] or m["diverged"])]
        if not per:
            raise CodesignError("every trial fell: nothing to measure")
        groups = {g: {k: float(np.mean([q["groups"][g][k] for q in per])) for k in per[0]["groups"][g]}
                  for g in per[0]["groups"]}
        out = {"params": args.params, "human": args.human, "trials": args.trials, "walked": len(per),
               "seconds": args.seconds, "warmup_s": args.warmup, "start_noise": args.start_noise, "seed": args.seed,
               "net_w_kg": float(np.mean([q["net_w_kg"] for q in per])), "body_mass_kg": per[0]["body_mass_kg"],
               "stance_share": float(np.mean([q["stance_share"] for q in per])), "groups": groups,
               "metabolic_model": "umberger2010, anatomical muscle masses"}
        write_study(args.out, out, table, plot, "energy_by_group.png")
    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
