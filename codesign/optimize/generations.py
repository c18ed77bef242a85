"""CMA generations of a stored run: which generation an evaluation belongs to, and a full
generation's mean design (a fresh-starts fit's estimate of its gait; the best row is the luckiest
draw on one generation's starts)."""
from __future__ import annotations

from ..errors import CodesignError


def generation_of(row: dict, popsize: int) -> int:
    """A stored evaluation's CMA generation, numbered as the engine draws ``--fresh-starts`` for
    it: 0 the start, then 1 + ask // popsize."""
    ask = row.get("ask_index")
    return 0 if ask is None else 1 + int(ask) // int(popsize)


def centroid(stored: list[dict], popsize: int, generation: int | None = None) -> tuple[int, dict, list[dict]]:
    """(generation, mean design, its rows): the mean of one full CMA generation's designs (default
    the last full one). With fresh starts it is the fit's estimate of the gait; the best row is the
    luckiest draw on one generation's starts."""
    gens: dict[int, list[dict]] = {}
    for r in stored:
        if r.get("ask_index") is not None:
            gens.setdefault(generation_of(r, popsize), []).append(r)
    full = sorted(g for g, rows in gens.items() if len(rows) >= popsize)
    if not full:
        raise CodesignError(f"no full generation of {popsize} evaluations stored yet")
    g = full[-1] if generation is None else generation
    if g not in full:
        raise CodesignError(f"generation {g} is not a full one (full: {full[0]}-{full[-1]})")
    rows = gens[g]
    keys = rows[0]["design"].keys()
    return g, {k: sum(float(r["design"][k]) for r in rows) / len(rows) for k in keys}, rows
