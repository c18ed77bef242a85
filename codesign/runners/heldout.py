"""Held-out trials of a run: the default and the optimized design (and optionally the optimized
structure under another device controller, e.g. the device switched off) walked on trials the
optimizer never saw -- other start phases and reference variants -- with the run's objective terms
per trial and paired comparisons between conditions.  Trial 0 starts at phase 0 of variant 0, the
trial a run evaluates by default: with the run's episode length it reproduces the stored terms.

Why: a run evaluates every design on the same trial (t0 = 0 by default), so the best of a budget-100
search is partly chosen on that trial's noise.  Differences that survive on other start phases, paired
trial by trial, are the ones worth reporting; the experiment this replaces (human-in-the-loop
optimization) likewise compares conditions on fresh walking bouts against the device at zero torque.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..progress import Progress
from ..sim.jobs import run_jobs, setup_for
from ..sim.setup import SetupSpec
from ..analysis import metrics
from ..analysis.statistics import paired_change
from .validate import trial_jobs


def run_trials(spec: SetupSpec, design: dict, trials: int, cycles: float, workers=None, scheduler=None,
               warmup: float = 0.0, label: str = "trials", same_start: bool = False,
               start_noise: float = 0.0) -> list[tuple[dict, dict]]:
    """(record, meta) per trial with the first ``warmup`` s cut, as the run's evaluations measured
    (``same_start``, ``start_noise``: :func:`codesign.runners.validate.trial_jobs`'s)."""
    jobs = trial_jobs(setup_for(spec).references, design, trials, cycles, warmup, same_start=same_start,
                      start_noise=start_noise)
    bar, done = Progress(len(jobs), label, unit="trial"), []
    out = run_jobs(spec, jobs, workers, scheduler, on_done=lambda i, m: (done.append(i), bar.set(len(done))))
    bar.close()
    return [(metrics.after_warmup(r, m, warmup), m) for r, m in out]


def reference_condition(spec: SetupSpec, design: dict, controller: str, options: dict | None = None):
    """(spec, design) of ``design``'s structure driven by device controller ``controller``: the
    design's values of every dimension the new setup has (its structure; the old controller's
    parameters are dropped, the new controller's stay at their defaults)."""
    ref_spec = dataclasses.replace(spec, device_controller=controller,
                                   device_controller_options=dict(options or {}))
    names = set(setup_for(ref_spec).space.names)
    return ref_spec, {k: v for k, v in design.items() if k in names}


def terms_per_trial(objective, episodes) -> list[dict]:
    """The objective's terms of each (record, meta), plus whether the trial fell."""
    return [{**objective.terms(r, m), "fell": bool(m.get("fell") or m.get("diverged"))} for r, m in episodes]


def _mean_sd(values) -> dict:
    return {"mean": float(np.mean(values)), "sd": float(np.std(values))} if values else {"mean": None, "sd": None}


def compare_conditions(per_condition: dict[str, list[dict]], terms, pairs) -> dict:
    """Per condition: falls and each term's mean and sd over the trials that walked; per pair
    ``(a, b)``: each term's paired comparison ``a - b`` over the trials both walked, in the term's
    unit and in % of ``b``'s value on the same trial."""
    out = {"conditions": {}, "pairs": {}, "per_trial": {k: [{t: r.get(t) for t in (*terms, "fell")} for r in rows]
                                                          for k, rows in per_condition.items()}}
    for name, rows in per_condition.items():
        ok = [r for r in rows if not r["fell"]]
        out["conditions"][name] = {"trials": len(rows), "falls": len(rows) - len(ok), "terms": {
            t: _mean_sd([r[t] for r in ok if np.isfinite(r.get(t, np.nan))]) for t in terms}}
    for a, b in pairs:
        both = [(x, y) for x, y in zip(per_condition[a], per_condition[b]) if not (x["fell"] or y["fell"])]
        res = {}
        for t in terms:
            xy = [(x[t], y[t]) for x, y in both if np.isfinite(x.get(t, np.nan)) and np.isfinite(y.get(t, np.nan))]
            if len(xy) < 2:
                continue
            x, y = np.array(xy).T
            res[t] = paired_change(x, y)
        out["pairs"][f"{a} vs {b}"] = res
    return out


def section(result: dict, labels: dict, cycles: float, warmup: float, reference: str | None,
            start_noise: float = 0.0) -> list[str]:
    """report.md lines of :func:`compare_conditions`'s result (``start_noise`` > 0: the trials
    started from the walker's own initial state with that noise, as the run was graded)."""
    conds = result["conditions"]
    n = next(iter(conds.values()))["trials"]
    starts = (f"{n} trials from the walker's own initial state, each with its own draw of start-speed "
              f"noise (SD {start_noise:g}), as the run's starts were made but not the run's draws"
              if start_noise > 0 else
              f"{n} trials, trial i from phase i/{n} of the cycle on reference variant i (trial 0, from phase 0, "
              "is the run's own trial when it evaluated one trial from t0 = 0; the others it never saw)")
    md = ["## Held-out trials", "",
          f"{starts}, {cycles:g} gait cycles each after the run's {warmup:.3g} s warmup; terms as the run's "
          "objective measures them, mean ± sd over the trials that walked"
          + (f"; `{reference}`: the optimized structure with that device controller" if reference else "")
          + ".", "",
          "| term | " + " | ".join(conds) + " |", "| --- |" + " --- |" * len(conds),
          "| falls | " + " | ".join(f"{c['falls']}/{c['trials']}" for c in conds.values()) + " |"]
    terms = list(next(iter(conds.values()))["terms"])
    for t in terms:
        label, unit = labels.get(t, (t, ""))
        cells = [("n/a" if v["mean"] is None else f"{v['mean']:.4g} ± {v['sd']:.2g}")
                 for v in (c["terms"][t] for c in conds.values())]
        md.append(f"| {label} ({unit}) | " + " | ".join(cells) + " |")
    md.append("")
    for pair, res in result["pairs"].items():
        if not res:
            continue
        md += [f"Paired, {pair} (difference on each trial both walked; negative: the first is lower):", "",
               "| term | mean change (%) | median change (%) [95 % CI] | lower in | sign-test p |",
               "| --- | --- | --- | --- | --- |"]
        for t, c in res.items():
            label = labels.get(t, (t, ""))[0]
            pct = "n/a" if c["median_pct"] is None else \
                f"{c['median_pct']:+.2f} [{c['ci_pct'][0]:+.2f}, {c['ci_pct'][1]:+.2f}]"
            mean = "n/a" if c["mean_pct"] is None else f"{c['mean_pct']:+.2f}"
            md.append(f"| {label} | {mean} | {pct} | {c['n_lower']} of {c['n']} | {c['sign_test_p']:.3g} "
                      f"(smallest possible {c['min_attainable_p']:.3g}) |")
        md.append("")
    return md
