"""Run files, read and written: ``run.json`` (a run's configuration), ``evaluations.jsonl`` (one JSON
line per finished evaluation), JSON written atomically, JSON lines appended with fsync.

A small module with no simulation or optimizer in it, so whatever reads runs (the report, studies,
plugins) does not depend on the optimizer: ``codesign.optimize.store`` writes through it.  Reading
tolerates a truncated last line (a run killed mid-write)."""
from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path
from typing import Any

from . import __version__
from .errors import CodesignError

RUN_FILE = "run.json"
EVAL_FILE = "evaluations.jsonl"


def code_version() -> str:
    """codesign.__version__ plus the git commit of the source tree when there is one."""
    commit = None
    try:
        r = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=Path(__file__).resolve().parent,
                           capture_output=True, text=True, timeout=5)
        if r.returncode == 0:
            commit = r.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return f"{__version__}+{commit}" if commit else __version__


def _clean(x):
    """JSON-safe: non-finite floats become null."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    try:
        f = float(x)
    except (TypeError, ValueError):
        return str(x)
    if isinstance(x, int):
        return x
    return f if math.isfinite(f) else None


def write_json_atomic(path: Path, data: Any) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        json.dump(_clean(data), fh, indent=1)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_study(out_dir: Path, result: dict, table_md: str) -> None:
    """A study script's ``results.json`` (atomically) and ``table.md`` in ``out_dir``; the table also
    goes to stdout."""
    out_dir = Path(out_dir)
    write_json_atomic(out_dir / "results.json", result)
    (out_dir / "table.md").write_text(table_md)
    print(table_md)


def design_of(row: dict) -> dict[str, float]:
    """The named design values of a stored evaluation (rows written before 0.2.0 call it "vector")."""
    return row["design"] if "design" in row else row["vector"]


def coords_of(row: dict) -> list[float]:
    """The optimizer's own coordinates of a stored evaluation (before 0.2.0: "x")."""
    return row["coords"] if "coords" in row else row["x"]


def read_config(run_dir: Path) -> dict:
    p = Path(run_dir) / RUN_FILE
    if not p.exists():
        raise CodesignError(f"{run_dir} is not a run directory (no {RUN_FILE})")
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise CodesignError(f"{p} is not valid JSON: {exc.msg} at line {exc.lineno}") from None


def append_jsonl(path: Path, row: dict) -> None:
    """Append one JSON line and fsync it: once this returns, the row survives a kill -9."""
    line = json.dumps(_clean(row), separators=(",", ":")) + "\n"
    with open(path, "a") as fh:
        fh.write(line)
        fh.flush()
        os.fsync(fh.fileno())


def read_jsonl(path: Path) -> list[dict]:
    """Every complete line of an append-only JSON-lines file; a truncated last line (a kill
    mid-write) is ignored, a garbled line before it is an error."""
    p = Path(path)
    if not p.exists():
        return []
    rows = []
    lines = p.read_bytes().split(b"\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            if i >= len(lines) - 2:     # the last (possibly unterminated) line: a partial write
                break
            raise CodesignError(f"{p} line {i + 1} is not valid JSON (the store is damaged)") from None
    return rows


def read_evaluations(run_dir: Path) -> list[dict]:
    """Every complete evaluation of a run directory (see :func:`read_jsonl`)."""
    return read_jsonl(Path(run_dir) / EVAL_FILE)


# -- CMA generations of a stored run ------------------------------------------------------------
#: what each joint strategy (the human's parameters searched with the device's) stands for among the
#: device strategies: the same split of the device's dimensions, with the human adapting in the search
JOINT_AS = {"joint": "co", "joint_control": "control", "joint_structure": "structure"}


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
