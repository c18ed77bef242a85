"""The Pareto section of ``codesign report`` for a ``codesign run --pareto`` directory: pairwise
scatter plots of the normalized cost terms (every evaluated design, the front highlighted, the
default design marked) and the front as a table (pareto.json, written by the run)."""
from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np

from ..errors import CodesignError


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def read_front(run_dir: Path) -> dict:
    p = Path(run_dir) / "pareto.json"
    if not p.is_file():
        raise CodesignError(f"{run_dir} is a --pareto run without pareto.json (it has not finished a call "
                            f"yet); run `codesign run --resume {run_dir}` to write it")
    return json.loads(p.read_text())


def plot_front(evals: list[dict], doc: dict, path: Path, labels: dict[str, tuple[str, str]]) -> None:
    plt = _plt()
    terms = doc["terms"]
    pairs = list(itertools.combinations(range(len(terms)), 2))
    ok = [e for e in evals if e.get("status") == "ok" and e.get("losses") is not None]
    L = np.array([e["losses"] for e in ok], float).reshape(-1, len(terms))
    F = np.array([[f["losses"][t] for t in terms] for f in doc["front"]], float).reshape(-1, len(terms))
    d0 = np.array([doc["default"]["losses"][t] for t in terms], float)
    cols = min(3, len(pairs))
    nrows = -(-len(pairs) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(3.6 * cols, 3.4 * nrows), squeeze=False)
    for ax, (i, j) in zip(axes.flat, pairs):
        ax.plot(L[:, i], L[:, j], "o", ms=3, color="0.65", label=f"evaluated ({len(L)})")
        ax.plot(F[:, i], F[:, j], "o", ms=6, mfc="none", mec="C3", mew=1.5, label=f"Pareto front ({len(F)})")
        ax.plot([d0[i]], [d0[j]], "*", ms=12, color="C0", label="default design")
        ax.set_xlabel(f"{labels.get(terms[i], (terms[i],))[0]}\n(/ default)", fontsize=8)
        ax.set_ylabel(f"{labels.get(terms[j], (terms[j],))[0]}\n(/ default)", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(pairs):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"Non-dominated designs of {len(terms)} normalized costs (front in all {len(terms)} at once; "
                 "failed designs not shown)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pareto_section(run: dict, out: Path, labels: dict[str, tuple[str, str]]) -> tuple[list[str], dict]:
    """report.md lines and report.json numbers of a Pareto run; writes out/pareto.png."""
    doc = read_front(run["dir"])
    terms = doc["terms"]
    plot_front(run["evals"], doc, Path(out) / "pareto.png", labels)
    md = ["## Pareto front", "", "![pareto](pareto.png)", "",
          (f"{doc['front_size']} non-dominated designs of {doc['n_evaluations']} evaluations in "
           f"({', '.join(terms)}), each divided by the default design's value (hypervolume reference "
           f"{doc['reference']:g} on every axis); the default design is "
           f"{'on' if doc['default_on_front'] else 'not on'} the front."), "",
          "| evaluation | " + " | ".join(f"{labels.get(t, (t, '-'))[0]} (/ default; {t})" for t in terms)
          + " | total |", "| --- " * (len(terms) + 2) + "|"]
    for f in [doc["default"]] + [f for f in doc["front"] if f["id"] != 0]:
        name = f"{f['id']} (default)" if f["id"] == 0 else str(f["id"])
        raw = [f["terms"].get(t) for t in terms]
        cells = [f"{f['losses'][t]:.4f} ({_fmt(v)} {labels.get(t, (t, ''))[1]})" for t, v in zip(terms, raw)]
        md.append(f"| {name} | " + " | ".join(cells) + f" | {f['total']:.4f} |")
    md.append("")
    numbers = {"terms": terms, "front_size": doc["front_size"], "front_ids": [f["id"] for f in doc["front"]],
               "reference": doc["reference"], "default_on_front": doc["default_on_front"]}
    return md, numbers


def _fmt(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.4g}"
