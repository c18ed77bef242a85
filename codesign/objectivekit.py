"""Helpers for writing an :class:`codesign.interfaces.Objective`: a graded fall penalty, terms as
floats, the usual normalized weighted sum.  Plugins import them from here (the plugin API)."""
from __future__ import annotations

import math
from typing import Mapping


def graded_penalty(scale: float, n_terms: int, fraction_survived) -> float:
    """``scale`` x ``n_terms`` plus up to ``scale`` more the earlier the episode failed: above any
    plausible normalized total (each term is about 1 at the default design), and graded so the
    optimizer still learns from failures."""
    try:
        f = float(fraction_survived)
    except (TypeError, ValueError):
        f = 0.0
    f = min(max(f if math.isfinite(f) else 0.0, 0.0), 1.0)
    return float(scale * n_terms + scale * (1.0 - f))

def term_value(x) -> float:
    """``x`` as a float for a terms dict, NaN where it is not a number (a missing metric)."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")

def normalized_sum(weights, names, terms: Mapping[str, float], baseline: Mapping[str, float] | None) -> float:
    """sum of w * term / baseline over ``names`` (a term whose baseline is missing, zero or
    non-finite enters un-normalized; a non-finite term is left out): the usual ``total``."""
    out = 0.0
    for w, k in zip(weights, names):
        try:
            v = float(terms.get(k, float("nan")))
            b = float((baseline or {}).get(k, float("nan")))
        except (TypeError, ValueError):
            continue
        if not math.isfinite(v):
            continue
        out += w * (v / b if math.isfinite(b) and b > 0 else v)
    return float(out)
