"""Leg muscles merged into Song & Geyer's (2015) eleven functional groups per leg.

Every muscle of a myo_sim leg belongs to exactly one group, chosen by its main action in walking, so
the reflex controller drives all of them: a muscle's excitation is its group's stimulation.
Patterns match the muscle name without its ``_r``/``_l`` side suffix (first match wins)."""
from __future__ import annotations

import re

import numpy as np

GROUPS = ("HAB", "HAD", "HFL", "GLU", "HAM", "RF", "VAS", "BFSH", "GAS", "SOL", "TA")

#: (pattern, group): gluteus medius/minimus, tensor fasciae latae and piriformis abduct the hip;
#: the adductors and gracilis adduct it; iliacus, psoas and sartorius flex it; the toe and
#: peroneal plantarflexors and tibialis posterior act with soleus at the ankle; the toe extensors
#: dorsiflex with tibialis anterior.
PATTERNS = (
    (r"^(glmed|glmin|tfl|piri)", "HAB"),
    (r"^(add|grac)", "HAD"),
    (r"^(iliacus|psoas|sart)", "HFL"),
    (r"^glmax", "GLU"),
    (r"^(bflh|semimem|semiten)", "HAM"),
    (r"^recfem", "RF"),
    (r"^vas", "VAS"),
    (r"^bfsh", "BFSH"),
    (r"^gas", "GAS"),
    (r"^(soleus|fdl|fhl|perbrev|perlong|tibpost)", "SOL"),
    (r"^(tibant|edl|ehl)", "TA"),
)
_SIDE = re.compile(r"_(r|l)$")


def group_of(name: str) -> tuple[str, int] | None:
    """(group, side: 0 right / 1 left) of a leg muscle name, None for a muscle outside the legs."""
    m = _SIDE.search(name)
    if m is None:
        return None
    stem = name[:m.start()].lower()
    for pattern, group in PATTERNS:
        if re.match(pattern, stem):
            return group, 0 if m.group(1) == "r" else 1
    return None


def assign(names) -> tuple[np.ndarray, list[str]]:
    """Per muscle the index into the stacked stimulation vector (right groups 0-10, left 11-21),
    -1 for a muscle no group takes; and the names left out."""
    idx, left_out = [], []
    for n in names:
        g = group_of(n)
        if g is None:
            idx.append(-1)
            left_out.append(n)
        else:
            idx.append(g[1] * len(GROUPS) + GROUPS.index(g[0]))
    return np.array(idx, int), left_out
