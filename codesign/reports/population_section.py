"""The population section of ``codesign report`` (a ``codesign run --humans`` directory): each
body's cost terms for the default and the best design."""
from __future__ import annotations

import math


def body_section(evals: list[dict], cfg: dict, labels: dict[str, tuple[str, str]]) -> tuple[list[str], dict]:
    """report.md lines and report.json numbers of a population run: each body's cost terms for the
    default design and for the best design (by the combined cost), and its normalized cost."""
    pop = cfg["population"]
    best = min(evals, key=lambda e: e["total"])
    d0 = evals[0]
    numbers = {"combine": pop.get("combine", "mean"), "best_id": best["id"], "bodies": {}}
    md = ["## Population", "",
          (f"{len(pop['humans'])} bodies, costs combined by `{numbers['combine']}`; each body normalized by "
           f"its own default-design evaluation.  Best design: evaluation {best['id']} (combined cost "
           f"{best['total']:.4f}).  The progress figure and table above show each term averaged over the "
           "bodies; the alignment figure below is of the first body."), "",
          "| body | term | default | best |", "| --- | --- | --- | --- |"]
    for i, e in enumerate(pop["humans"]):
        b0, bb = d0["bodies"][i], best["bodies"][i]
        nb = numbers["bodies"][e["label"]] = {"default_total": b0["total"], "best_total": bb["total"],
                                               "best_status": bb["status"], "terms": {}}
        md.append(f"| {e['label']} | normalized cost | {b0['total']:.4f} | {bb['total']:.4f} |")
        for t, (lab, unit) in labels.items():
            if t not in b0["terms"]:
                continue
            v0, vb = b0["terms"].get(t), bb["terms"].get(t)
            nb["terms"][t] = {"default": v0, "best": vb}
            md.append(f"| {e['label']} | {lab} ({unit}) | {_fmt(v0)} | {_fmt(vb)} |")
    md.append("")
    return md, numbers


def _fmt(x) -> str:
    return "n/a" if x is None or not math.isfinite(float(x)) else f"{float(x):.4g}"
