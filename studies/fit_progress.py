"""Progress of a ``codesign fit-human`` run: per evaluation the time walked before a fall (or the
whole episode) and the cost, with their running bests; for a run graded on new starts each
generation (``--fresh-starts``), each CMA generation's median and best walk as well, the one
measure there that compares candidates on equal starts; writes PREFIX.json and PREFIX.png.

    python studies/fit_progress.py RUN_DIR --out bench/results/reflex_fit_s1_progress
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

from codesign.errors import CodesignError
from codesign.optimize.store import Store, read_config


def progress(run: Path) -> dict:
    rows = Store(run).read()
    if not rows:
        raise CodesignError(f"{run}: no evaluations stored")
    cfg = read_config(run)
    length = float(cfg["episode"]["duration"]) + float(cfg["episode"].get("warmup") or 0.0)
    # an evaluation walks its trials (each ``repeats`` times) one after the other and stops at the
    # first fall (unless ``all_trials``), and ``survived`` is the simulated time over all walks'
    # length: times the walks, it is the time walked in all (without all_trials: the first walk's,
    # unless that one was walked through)
    trials = int(cfg["episode"].get("trials") or 1) * int(cfg["episode"].get("repeats") or 1)
    # a run graded on several entries (``--humans``) stores the smallest fraction any entry survived:
    # the time walked is then the worst entry's
    walked = np.array([float(r.get("survived") or 0.0) * length * trials for r in rows])
    cost = np.array([float(r["total"]) for r in rows])
    best = min(rows, key=lambda r: r["total"])
    marks = [n for n in (1, 10, 100, 250, 500, 1000, 2000, 4000, 6000, 10000) if n <= len(rows)] + [len(rows)]
    return {"run": str(run), "command": cfg.get("command"), "evaluations": len(rows),
            "episode_s": length, "trials": trials,
            "entries": len((cfg.get("population") or {}).get("humans") or []) or None, "all_trials": bool(cfg["episode"].get("all_trials")), "walked_s": walked.round(3).tolist(), "cost": cost.round(4).tolist(),
            "best_walked_s_at": {str(n): float(walked[:n].max()) for n in sorted(set(marks))},
            "walked_all": int((np.array([r["status"] for r in rows]) == "ok").sum()),
            "best": {"id": best["id"], "total": best["total"], "status": best["status"],
                     "reason": best["reason"], "terms": best["terms"]},
            "mean_wall_s_per_evaluation": float(np.nanmean([r["wall_s"] for r in rows])),
            "generations": _generations(rows, walked, cfg) if cfg["episode"].get("fresh_starts") else None}


def _generations(rows, walked, cfg) -> list[dict]:
    """Per CMA generation (the engine's ask index over the population size; the start design
    apart), the median and best time walked in all, on the starts drawn for that generation, and
    the share of its candidates that walked every walk through; for a run graded on several bodies
    or grounds (``--humans``), that share per entry as well (``entries``, by label)."""
    pop = int(cfg.get("popsize") or 16)
    by = {}
    for r, w in zip(rows, walked):
        if r.get("ask_index") is not None:
            by.setdefault(1 + int(r["ask_index"]) // pop, []).append((r, float(w)))
    out = []
    for g, v in sorted(by.items()):
        if len(v) != pop:
            continue
        w = [x for _, x in v]
        row = {"generation": g, "n": len(v), "median_walked_s": round(float(np.median(w)), 2),
               "best_walked_s": round(float(np.max(w)), 2),
               "walked_through_share": round(sum(r["status"] == "ok" for r, _ in v) / len(v), 3)}
        if v[0][0].get("bodies"):
            labels = [b["label"] for b in v[0][0]["bodies"]]
            row["entries"] = {lab: round(sum(r["bodies"][i]["status"] == "ok" for r, _ in v) / len(v), 3)
                              for i, lab in enumerate(labels)}
        out.append(row)
    return out


def plot(p: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    w = np.array(p["walked_s"])
    n = np.arange(1, len(w) + 1)
    gens = p.get("generations")
    entries = bool(gens) and "entries" in gens[0]
    cols = 1 + bool(gens) + entries
    fig, axes = plt.subplots(1, cols, figsize=(5.5 * cols + 1, 3.6), squeeze=False)
    ax = axes[0, 0]
    ax.plot(n, w, ".", ms=2, alpha=0.3, label="each evaluation")
    ax.plot(n, np.maximum.accumulate(w), "-", lw=2, label="best so far")
    for k in range(1, p["trials"] + 1):      # the end of each trial (an evaluation walks them in turn)
        ax.axhline(k * p["episode_s"], color="k", ls=":", lw=1,
                   label=f"{'k trials walked through' if p.get('all_trials') else 'end of a trial'} "
                         f"({p['episode_s']:g} s each)" if k == 1 else None)
    ax.set_xlabel("evaluation")
    ax.set_ylabel(("time walked over all trials (s)" if p.get("all_trials") else "time walked before a fall (s)")
                  + (", worst entry" if p.get("entries") else ""))
    ax.set_title(f"fit-human: {p['walked_all']} of {p['evaluations']} evaluations walked all "
                 f"{p['trials']} trial{'s' if p['trials'] > 1 else ''}", fontsize=9)
    ax.legend(fontsize=8)
    if gens:
        g = axes[0, 1]
        x = [r["generation"] for r in gens]
        g.plot(x, [r["median_walked_s"] for r in gens], "-", lw=1.5, label="median of the generation")
        g.plot(x, [r["best_walked_s"] for r in gens], ".", ms=3, alpha=0.5, label="best of the generation")
        g.axhline(p["trials"] * p["episode_s"], color="k", ls=":", lw=1, label="every walk through")
        g.set_xlabel("CMA generation (new starts each)")
        g.set_ylabel("time walked over all walks (s)")
        g.legend(fontsize=8)
    if entries:
        e = axes[0, 2]
        x = [r["generation"] for r in gens]
        for lab in gens[0]["entries"]:
            e.plot(x, [r["entries"][lab] for r in gens], "-", lw=1, label=lab)
        e.plot(x, [r["walked_through_share"] for r in gens], "k-", lw=2, label="every entry")
        e.set_ylim(-0.03, 1.03)
        e.set_xlabel("CMA generation")
        e.set_ylabel("share of candidates walking through")
        e.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--out", required=True, help="output prefix (PREFIX.json, PREFIX.png)")
    a = ap.parse_args(argv)
    try:
        p = progress(Path(a.run))
    except CodesignError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(p, indent=1, default=float))
    plot(p, out.with_suffix(".png"))
    print(json.dumps({k: p[k] for k in ("evaluations", "walked_all", "best_walked_s_at")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
