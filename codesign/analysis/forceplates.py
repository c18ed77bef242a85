"""Measured ground reaction forces (OpenSim .mot/.sto force-plate files) on the platform's terms:
vertical force per plate in body weights over the gait cycle, beside the simulated feet.

A force-plate file is a tab-separated table after an ``endheader`` line, with one group of
columns per plate; the vertical force is the column ending in ``_vy`` (OpenSim's y is up), e.g.
``ground_force_vy`` / ``1_ground_force_vy`` or ``ground_force_r_vy`` / ``ground_force_l_vy``.
Body weight is not in the files: it is estimated as the mean total vertical force over one stride
of a plate (heel strike to its next heel strike), over which the centre of mass's mean vertical
acceleration is zero -- valid when the other foot stays on the plates during that stride."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CodesignError
from . import metrics


def read_mot(path) -> dict[str, np.ndarray]:
    """Columns of a .mot/.sto file by label (numbers after ``endheader``)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise CodesignError(f"cannot read force-plate file {path} ({type(exc).__name__})") from None
    try:
        end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    except StopIteration:
        raise CodesignError(f"{path}: no 'endheader' line (not an OpenSim .mot/.sto file)") from None
    labels = lines[end + 1].split()
    try:
        rows = np.array([[float(x) for x in ln.split()] for ln in lines[end + 2:] if ln.strip()])
    except ValueError:
        raise CodesignError(f"{path}: a data row is not all numbers") from None
    if rows.ndim != 2 or rows.shape[1] != len(labels) or len(rows) < 10:
        raise CodesignError(f"{path}: expected a table of {len(labels)} columns with at least 10 rows")
    return dict(zip(labels, rows.T))


def vertical_forces(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """plate name -> vertical force (N) for every ``*force*_vy`` column."""
    out = {k[: -len("_vy")]: np.asarray(v, float) for k, v in columns.items()
           if k.endswith("_vy") and "force" in k}
    if not out:
        raise CodesignError("no vertical force column (a label ending in '_vy', e.g. ground_force_vy)")
    return out


def body_weight(t, plates: dict[str, np.ndarray]) -> float:
    """Mean total vertical force over the first stride of any plate (N); NaN without a stride."""
    dt = float(np.median(np.diff(t)))
    total = sum(plates.values())
    for fz in plates.values():
        hs = metrics.heel_strikes(fz, dt)
        if len(hs) >= 2:
            return float(total[hs[0]:hs[1]].mean())
    return float("nan")


def measured_cycles(path, n: int = 101, weight_n: float | None = None) -> dict:
    """Vertical force of every complete gait cycle in a force-plate file, in body weights over
    0-100 % of the cycle: {"cycles": (K, n), "weight_n", "plates", "peaks_bw", "file"}."""
    cols = read_mot(path)
    if "time" not in cols:
        raise CodesignError(f"{path}: no 'time' column")
    t = cols["time"]
    plates = vertical_forces(cols)
    w = float(weight_n) if weight_n else body_weight(t, plates)
    if not np.isfinite(w) or w <= 0:
        raise CodesignError(f"{path}: no complete stride on any plate to estimate body weight from; "
                            "give the weight")
    dt = float(np.median(np.diff(t)))
    cycles, peaks = [], []
    for fz in plates.values():
        hs = metrics.heel_strikes(fz, dt)
        for a, b in zip(hs[:-1], hs[1:]):
            cycles.append(metrics.normalize_to_cycle(fz / w, [(int(a), int(b))], n)[0])
            peaks.append(float(fz[a:b].max() / w))
    if not cycles:
        raise CodesignError(f"{path}: no complete gait cycle (heel strike to heel strike) on any plate")
    return {"cycles": np.array(cycles), "weight_n": w, "plates": list(plates), "peaks_bw": peaks,
            "file": Path(path).name}


def simulated_cycles(results, n: int = 101) -> np.ndarray:
    """Vertical GRF (BW) of every complete simulated gait cycle of both feet, (K, n)."""
    out = []
    for record, meta in results:
        bw = float(meta["body_weight_n"])
        for k, side in enumerate("rl"):
            cyc = [c for c in metrics.gait_cycles(record, meta, side) if c[1] - c[0] > 2]
            fz = np.asarray(record["grf"], float)[:, k, 2] / bw
            if cyc and "grf" in record:
                out.extend(metrics.normalize_to_cycle(fz, cyc, n))
    return np.array(out)


def plot_grf(sim: np.ndarray, measured: list[dict], path, title: str = "") -> None:
    import matplotlib
    matplotlib.use("Agg")     # before pyplot: no display needed
    import matplotlib.pyplot as plt
    x = np.linspace(0, 100, sim.shape[1] if len(sim) else 101)
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    if len(sim):
        m, s = sim.mean(0), sim.std(0)
        ax.fill_between(x, m - s, m + s, color="C0", alpha=0.3, lw=0)
        ax.plot(x, m, color="C0", label=f"simulated (mean ± sd, {len(sim)} cycles)")
    for k, meas in enumerate(measured):
        for i, c in enumerate(meas["cycles"]):
            ax.plot(x, c, color=f"C{k + 1}", lw=1, alpha=0.8,
                    label=f"{meas['file']} ({meas['weight_n']:.0f} N)" if i == 0 else None)
    ax.set_xlabel("gait cycle (% from heel strike)")
    ax.set_ylabel("vertical ground reaction force (BW)")
    ax.set_title(title or "vertical GRF per foot: simulated vs force plates", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
