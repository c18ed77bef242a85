"""Statistics of a strategy comparison (``codesign compare``): medians with bootstrap confidence
intervals of each strategy's final normalized cost over seeds, and paired comparisons of two
strategies run on the same seeds.

Pure numpy (plus scipy.stats for the signed-rank test); no simulation.  Matplotlib is imported
inside :func:`plot_comparison` only, so importing this module stays cheap.

The intervals are *percentile bootstrap* intervals: resample the seeds with replacement
``n_boot`` times, compute the statistic on each resample, take the ``(1 - level)/2`` and
``(1 + level)/2`` quantiles.  With few seeds (5) the bootstrap distribution of the median lives on
the observed values themselves, so the interval is close to the span from the 1st/2nd to the
4th/5th smallest value and covers the true median less often than ``level`` promises; read it as a
description of the spread across seeds, not as an exact 95 % guarantee.  The exact sign-test and
signed-rank p-values of :func:`paired_comparison` do not depend on resampling; with n paired seeds
their smallest attainable two-sided p is 2 / 2**n (0.0625 for n = 5), so five seeds can never reach
p < 0.05 however consistent the difference is (``min_attainable_p`` says so in the output)."""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

#: how the intervals are computed, written next to them in compare.json
CI_METHOD = "percentile bootstrap over seeds"


def _resample_index(n: int, n_boot: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, n, size=(n_boot, n))


def bootstrap_ci(values: Sequence[float], stat: Callable = np.median, level: float = 0.95,
                 n_boot: int = 10000, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``stat`` (called as ``stat(sample, axis=-1)``, e.g. np.median
    or np.mean) of ``values``: ``n_boot`` resamples with replacement drawn by numpy's default
    generator seeded with ``seed`` (the same inputs give the same interval).  One value gives a
    zero-width interval; none gives (nan, nan)."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    x = np.asarray(values, float).ravel()
    if x.size == 0:
        return (math.nan, math.nan)
    boots = stat(x[_resample_index(x.size, int(n_boot), seed)], axis=-1)
    lo, hi = np.quantile(boots, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return (float(lo), float(hi))


def bootstrap_band(curves, stat: Callable = np.median, level: float = 0.95, n_boot: int = 2000,
                   seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per evaluation index: ``stat`` over seeds and its percentile bootstrap interval.  ``curves``:
    (n_seeds, n_evaluations), e.g. the min-cost-so-far of every seed; the seeds are resampled as
    whole curves (one index draw for every column).  Returns (centre, lo, hi), each (n_evaluations,)."""
    a = np.asarray(curves, float)
    if a.ndim != 2 or a.shape[0] == 0:
        raise ValueError("curves must be a non-empty (n_seeds, n_evaluations) array")
    centre = stat(a, axis=0)
    boots = stat(a[_resample_index(a.shape[0], int(n_boot), seed)], axis=1)     # (n_boot, n_evaluations)
    lo, hi = np.quantile(boots, [(1.0 - level) / 2.0, (1.0 + level) / 2.0], axis=0)
    return centre, lo, hi


def sign_test(diffs: Sequence[float]) -> float:
    """Exact two-sided sign test of median(diffs) = 0; zero differences are dropped.  1.0 when
    nothing is left."""
    d = np.asarray(diffs, float)
    d = d[d != 0]
    n = d.size
    if n == 0:
        return 1.0
    k = int(min((d > 0).sum(), (d < 0).sum()))
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return float(min(1.0, 2.0 * tail))


def signed_rank_test(diffs: Sequence[float]) -> float:
    """Two-sided Wilcoxon signed-rank p-value (scipy.stats.wilcoxon; zero differences dropped, exact
    null distribution when scipy can use it).  1.0 when every difference is zero."""
    d = np.asarray(diffs, float)
    d = d[d != 0]
    if d.size == 0:
        return 1.0
    from scipy.stats import wilcoxon     # scipy.stats is slow to import: only when a test is run
    return float(wilcoxon(d, alternative="two-sided").pvalue)


def min_attainable_p(n: int) -> float:
    """The smallest two-sided p-value the exact sign and signed-rank tests can give with ``n`` nonzero
    paired differences: every difference of the same sign, 2 / 2**n."""
    return float(min(1.0, 2.0 / 2.0 ** n)) if n > 0 else 1.0


def paired_comparison(a: Sequence[float], b: Sequence[float], level: float = 0.95, n_boot: int = 10000,
                      seed: int = 0) -> dict:
    """Compare per-seed paired final costs: ``a[i]`` and ``b[i]`` come from the same seed (the same
    CMA seed for both strategies).  Differences are ``a - b``: negative means ``a`` found the lower
    (better) cost.  Returns n, median_diff, ci (percentile bootstrap of the median difference,
    resampling the pairs), frac_a_better (share of seeds with a < b), n_a_better, n_ties,
    sign_test_p, wilcoxon_p (two-sided, zeros dropped), min_attainable_p and the diffs."""
    x, y = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired comparison needs as many values on each side ({x.size} vs {y.size})")
    if x.size == 0:
        raise ValueError("paired comparison of no seeds")
    d = x - y
    nonzero = int((d != 0).sum())
    lo, hi = bootstrap_ci(d, np.median, level, n_boot, seed)
    return {"n": int(d.size), "median_diff": float(np.median(d)), "ci": [lo, hi], "ci_level": level,
            "ci_method": CI_METHOD, "frac_a_better": float((d < 0).mean()), "n_a_better": int((d < 0).sum()),
            "n_ties": int(d.size - nonzero), "sign_test_p": sign_test(d), "wilcoxon_p": signed_rank_test(d),
            "min_attainable_p": min_attainable_p(nonzero), "diffs": d.tolist()}


def paired_change(a: Sequence[float], b: Sequence[float], n_boot: int = 10000, seed: int = 0) -> dict:
    """Change of ``a`` against ``b`` measured on the same trials (same start phase and reference),
    in the quantity's unit and in % of ``b`` on each trial: n, diff and pct (per trial), mean_diff,
    median_diff and ci (bootstrap of the median difference), mean_pct, sd_pct (sample sd), median_pct
    and ci_pct (None where some ``b`` is 0), n_lower (trials with a < b), and the exact sign-test and
    signed-rank p-values with the smallest p these n trials allow."""
    x, y = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    c = paired_comparison(x, y, n_boot=n_boot, seed=seed)
    pct = 100.0 * (x / y - 1.0) if np.all(y != 0) else None
    cp = None if pct is None else bootstrap_ci(pct, np.median, 0.95, n_boot, seed)
    return {"n": c["n"], "diff": c["diffs"], "pct": None if pct is None else pct.tolist(),
            "mean_diff": float(np.mean(x - y)), "median_diff": c["median_diff"], "ci": c["ci"],
            "mean_pct": None if pct is None else float(pct.mean()),
            "sd_pct": None if pct is None or pct.size < 2 else float(pct.std(ddof=1)),
            "median_pct": None if pct is None else float(np.median(pct)), "ci_pct": None if cp is None else list(cp),
            "n_lower": c["n_a_better"], "sign_test_p": c["sign_test_p"], "wilcoxon_p": c["wilcoxon_p"],
            "min_attainable_p": c["min_attainable_p"]}


def summarize_strategies(finals: Mapping[str, Sequence[float]], reference: str = "co", level: float = 0.95,
                         n_boot: int = 10000, seed: int = 0) -> dict:
    """``finals``: strategy -> per-seed final costs, seed k at position k for every strategy.
    Returns {"strategies": {s: {n, median, ci, ci_level, ci_method, min, max, finals}},
    "paired": {"<reference>_vs_<s>": paired_comparison(reference, s)}} for every other strategy with
    as many seeds as the reference (paired on the first common seeds otherwise)."""
    out: dict = {"strategies": {}, "paired": {}}
    for s, v in finals.items():
        x = np.asarray(v, float).ravel()
        lo, hi = bootstrap_ci(x, np.median, level, n_boot, seed)
        out["strategies"][s] = {"n": int(x.size), "median": float(np.median(x)) if x.size else math.nan,
                                "ci": [lo, hi], "ci_level": level, "ci_method": CI_METHOD,
                                "min": float(x.min()) if x.size else math.nan,
                                "max": float(x.max()) if x.size else math.nan, "finals": x.tolist()}
    if reference in finals:
        ref = list(finals[reference])
        for s, v in finals.items():
            if s == reference:
                continue
            n = min(len(ref), len(v))
            if n:
                out["paired"][f"{reference}_vs_{s}"] = paired_comparison(ref[:n], list(v)[:n], level, n_boot, seed)
    return out


def format_table(summary: dict, reference: str = "co") -> str:
    """The readable table ``codesign compare`` prints."""
    strat = summary["strategies"]
    lines = []
    if strat:
        level = next(iter(strat.values()))["ci_level"]
        head = f"{'strategy':<10} {'seeds':>5} {'median':>8}  {f'{level:.0%} CI (bootstrap)':<22} per-seed final cost / default"
        lines += ["final cost (min over the run / default design's cost; lower is better)", head]
        for s, v in strat.items():
            ci = f"[{v['ci'][0]:.4f}, {v['ci'][1]:.4f}]"
            lines.append(f"{s:<10} {v['n']:>5} {v['median']:>8.4f}  {ci:<22} "
                         + " ".join(f"{f:.4f}" for f in v["finals"]))
    if summary.get("paired"):
        lines += ["", f"paired by seed: {reference} - other (negative: {reference} better)"]
        for key, p in summary["paired"].items():
            other = key.split("_vs_", 1)[1]
            lines.append(f"{reference} vs {other:<10} median diff {p['median_diff']:+.4f} "
                         f"[{p['ci'][0]:+.4f}, {p['ci'][1]:+.4f}], {reference} better on {p['n_a_better']}/{p['n']} seeds"
                         f" (ties {p['n_ties']}), sign test p={p['sign_test_p']:.3g}, Wilcoxon p={p['wilcoxon_p']:.3g}"
                         f" (smallest possible p here: {p['min_attainable_p']:.3g})")
    return "\n".join(lines)


def plot_comparison(curves: Mapping[str, Sequence[Sequence[float]]], summary: dict, path,
                    boundaries: Mapping[str, int] | None = None, level: float = 0.95, seed: int = 0) -> None:
    """compare.png: left, per strategy the median over seeds of the min-cost-so-far curve (normalized
    by the default design's cost) against the evaluation index, with its percentile bootstrap band
    shaded; right, every seed's final cost as a dot with the median (bar) and its interval.
    ``boundaries``: strategy -> evaluation index where a staged strategy switches stage (dotted)."""
    import matplotlib                    # only here: importing statistics.py must not load matplotlib
    matplotlib.use("Agg")                # before pyplot: no display needed
    import matplotlib.pyplot as plt

    names = list(curves)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.0), gridspec_kw={"width_ratios": [2.2, 1]})
    for k, s in enumerate(names):
        runs = [np.asarray(c, float) for c in curves[s] if len(c)]
        if not runs:
            continue
        n = min(len(r) for r in runs)
        a = np.stack([r[:n] for r in runs])
        med, lo, hi = bootstrap_band(a, level=level, seed=seed)
        x = np.arange(n)
        ax.fill_between(x, lo, hi, color=f"C{k}", alpha=0.15, lw=0, step="post")
        ax.step(x, med, where="post", color=f"C{k}", label=f"{s} (median of {len(runs)} seeds)")
        if boundaries and s in boundaries:
            ax.axvline(boundaries[s] - 0.5, color=f"C{k}", ls=":", lw=1, label=f"{s}: next stage starts")
    ax.set_xlabel("evaluation index")
    ax.set_ylabel("min cost so far / default's cost")
    ax.set_title(f"median over seeds, {level:.0%} bootstrap band", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    rng = np.random.default_rng(seed)
    for k, s in enumerate(names):
        v = summary["strategies"].get(s)
        if not v:
            continue
        f = np.asarray(v["finals"], float)
        bx.plot(k + rng.uniform(-0.12, 0.12, f.size), f, "o", color=f"C{k}", ms=4, alpha=0.8)
        bx.errorbar([k + 0.3], [v["median"]], yerr=[[v["median"] - v["ci"][0]], [v["ci"][1] - v["median"]]],
                    fmt="s", color="k", ms=5, capsize=3)
    bx.set_xticks(range(len(names)), names)
    bx.set_xlim(-0.5, len(names) - 0.3)
    bx.set_ylabel("final cost / default's cost")
    bx.set_title("per-seed finals; median and CI (black)", fontsize=9)
    bx.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
