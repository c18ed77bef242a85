"""Load OpenSim ``.mot``/``.sto`` joint-angle files and turn them into periodic references.

Format: free-text header lines (``key=value`` among them, ``inDegrees=yes|no``) closed by
``endheader``, then a line of column labels (tab or space separated, one of them ``time``), then
numbers.  Every problem with a file is a one-line :class:`CodesignError` naming the file.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

from codesign.interfaces import PELVIS_COORDS, CodesignError

from .reference import DEFAULT_HARMONICS, PeriodicReference, design_matrix, fit_fourier

#: OpenSim coordinate -> (canonical name, sign).  knee_angle's sign is read from the data (flexion is
#: negative in gait2392-family models, positive in Rajagopal's; see _knee_flexion_sign).
COORDINATE_MAP = {
    **{f"{j}_{s}": (f"{j}_{s}", 1.0) for j in ("hip_flexion", "hip_adduction", "hip_rotation",
                                             "ankle_angle") for s in "rl"},
    "knee_angle_r": ("knee_angle_r", -1.0), "knee_angle_l": ("knee_angle_l", -1.0),
    "lumbar_extension": ("lumbar_extension", 1.0), "lumbar_bending": ("lumbar_bending", 1.0),
    "lumbar_rotation": ("lumbar_rotation", 1.0),
    "arm_flex_r": ("shoulder_elevation_r", 1.0), "arm_flex_l": ("shoulder_elevation_l", 1.0),
    "elbow_flex_r": ("elbow_flexion_r", 1.0), "elbow_flex_l": ("elbow_flexion_l", 1.0),
    **{c: (c, 1.0) for c in PELVIS_COORDS},
}
REQUIRED = ("hip_flexion_r", "hip_flexion_l", "knee_angle_r", "knee_angle_l", "pelvis_ty")
TRANSLATIONS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")
#: The data has ~1-5 deg knee hyperextension; the human models' knees stop near 0.
KNEE_MIN = math.radians(0.5)
MIN_DURATION, MIN_FRAMES = 0.8, 20
PERIOD_RANGE = (0.8, 1.6)
#: A trial whose pelvis_tx travels less than this is treadmill walking.
TREADMILL_TRAVEL = 0.3
DEFAULT_BELT_SPEED = 1.0


def _column_name(label: str) -> str | None:
    """Plain OpenSim labels pass through; ``/jointset/hip_r/hip_flexion_r/value`` (.sto states)
    becomes ``hip_flexion_r``; speeds and other state variables are dropped."""
    if "/" not in label:
        return label
    parts = [p for p in label.split("/") if p]
    if len(parts) >= 2 and parts[-1] == "value":
        return parts[-2]
    return None


def read_table(path) -> tuple[dict[str, str], list[str], np.ndarray]:
    """Parse an OpenSim storage file: (header key/values, column labels, data array)."""
    path = Path(path)
    label = path.name
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise CodesignError(f"{label}: cannot read ({exc.strerror or exc})") from None
    end = next((i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader"), None)
    if end is None:
        raise CodesignError(f"{label}: no 'endheader' line (not an OpenSim .mot/.sto file)")
    header = {}
    for ln in lines[:end]:
        if "=" in ln:
            k, v = ln.split("=", 1)
            header[k.strip().lower()] = v.strip()
    body = [(i + 1, ln) for i, ln in enumerate(lines[end + 1:], start=end + 1) if ln.strip()]
    if not body:
        raise CodesignError(f"{label}: no column labels after 'endheader'")
    lineno, first = body[0]
    cols = [c.strip() for c in (first.split("\t") if "\t" in first else first.split())]
    while cols and not cols[-1]:   # spreadsheet exports pad every line with tabs (OpenSim's tutorial files)
        cols.pop()
    if "" in cols:
        raise CodesignError(f"{label}: empty column label (column {cols.index('') + 1}) on line {lineno}")
    if "time" not in [c.lower() for c in cols]:
        raise CodesignError(f"{label}: no 'time' column in the labels on line {lineno}")
    rows = []
    for lineno, ln in body[1:]:
        fields = ln.split()
        if len(fields) != len(cols):
            raise CodesignError(f"{label}: line {lineno} has {len(fields)} values, expected {len(cols)}")
        try:
            rows.append([float(f) for f in fields])
        except ValueError:
            bad = next(f for f in fields if not _is_float(f))
            raise CodesignError(f"{label}: unparseable number {bad[:20]!r} on line {lineno}") from None
    data = np.array(rows, float).reshape(-1, len(cols))
    return header, cols, data


def _is_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def load_coordinates(path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Time (s) and canonical coordinates (rad, m) of an OpenSim file, validated."""
    label = Path(path).name
    header, cols, data = read_table(path)
    lower = [c.lower() for c in cols]
    t = data[:, lower.index("time")]
    if not np.all(np.isfinite(data)):
        r, c = np.argwhere(~np.isfinite(data))[0]
        raise CodesignError(f"{label}: non-finite value in column '{cols[c]}' at row {r + 1}")
    if t.size < MIN_FRAMES or t[-1] - t[0] < MIN_DURATION:
        dur = t[-1] - t[0] if t.size else 0.0
        raise CodesignError(f"{label}: too short ({t.size} frames, {dur:.2f} s; need >= {MIN_FRAMES} "
                            f"frames and >= {MIN_DURATION} s)")
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise CodesignError(f"{label}: time is not strictly increasing at row {i + 2} (t = {t[i + 1]:g})")
    found = {}
    for j, c in enumerate(cols):
        name = _column_name(c)
        if name in COORDINATE_MAP:
            found[name] = data[:, j]
    missing = [c for c in REQUIRED if c not in found]
    if missing:
        raise CodesignError(f"{label}: missing required coordinates: {', '.join(missing)}")
    angles = [n for n in found if n not in TRANSLATIONS]
    flag = header.get("indegrees", "").lower()
    if flag in ("yes", "no"):
        degrees = flag == "yes"
    else:  # no flag: walking angles in degrees always exceed 2 pi somewhere (the knee swings ~60)
        degrees = max(np.abs(found[n]).max() for n in angles) > 2 * math.pi
    knee_sign = _knee_flexion_sign(found)
    out = {}
    for name, values in found.items():
        canon, sign = COORDINATE_MAP[name]
        if canon.startswith("knee_angle"):
            sign = knee_sign
        v = sign * values
        if name not in TRANSLATIONS and degrees:
            v = np.radians(v)
        if canon.startswith("knee_angle"):
            v = np.maximum(v, KNEE_MIN)
        out[canon] = v
    return t - t[0], out


def _knee_flexion_sign(found) -> float:
    """Canonical knee flexion is positive; OpenSim models disagree: gait2392 / gait2354 /
    gait10dof18musc count flexion negative (range -120..10 deg), Rajagopal 2015's walker knee
    positive (0..120).  A walking knee flexes ~60 deg in swing and never hyperextends more than ~10,
    so the sign of the largest excursion of either knee says which convention a file uses."""
    v = np.concatenate([found["knee_angle_r"], found["knee_angle_l"]])
    return -1.0 if v[np.argmax(np.abs(v))] < 0 else 1.0


def _symmetric_residual(t, q, period, harmonics=6) -> float:
    """RMS of one Fourier series fit jointly to the right leg at t and the left leg at t + T/2.

    Left-right symmetry pins the period even when the file holds less than one cycle (a plain
    periodic fit is then satisfied by any T longer than the data)."""
    res = []
    for j in ("hip_flexion", "knee_angle"):
        a = np.vstack([design_matrix(t, period, harmonics), design_matrix(t + period / 2, period, harmonics)])
        y = np.concatenate([q[f"{j}_r"], q[f"{j}_l"]])
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        res.append(a @ coef - y)
    return float(np.sqrt(np.mean(np.concatenate(res) ** 2)))


def estimate_period(t, q, bounds=PERIOD_RANGE) -> float:
    """Gait period (s): coarse grid over ``bounds`` of the symmetric fit residual, then refined."""
    grid = np.arange(bounds[0], bounds[1] + 1e-9, 0.01)
    res = np.array([_symmetric_residual(t, q, T) for T in grid])
    i = int(np.argmin(res))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    opt = minimize_scalar(lambda T: _symmetric_residual(t, q, T), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-4})
    return float(opt.x)


def estimate_belt_speed(t, q, period) -> float:
    """Belt speed (m/s) from planar leg kinematics: in mid-stance the foot rides the belt, so the belt
    speed is how fast the hip moves forward over the ankle.  Thigh and shank are each taken as half
    of (mean pelvis height - 0.15 m): OpenSim's pelvis origin sits ~7 cm above the hip centres and
    the ankle ~8 cm above the floor (a rough guess; it gives ~1.0 m/s on the gait10dof18musc trial)."""
    seg = 0.5 * (float(np.mean(q["pelvis_ty"])) - 0.15)
    tilt = q.get("pelvis_tilt", np.zeros_like(t))
    speeds = []
    for s in "rl":
        thigh = tilt + q[f"hip_flexion_{s}"]
        shank = thigh - q[f"knee_angle_{s}"]
        d = seg * (np.sin(thigh) + np.sin(shank))     # ankle ahead of hip (m)
        v = -np.gradient(d, t)
        # mid-stance: the leg is near vertical and the ankle moves backwards relative to the hip
        mask = (np.abs(d) < 0.15) & (v > 0) & (q[f"knee_angle_{s}"] < math.radians(25))
        speeds.append(v[mask])
    v = np.concatenate(speeds)
    return float(np.median(v)) if v.size else DEFAULT_BELT_SPEED


def fit_file(path, belt_speed=None, harmonics: int = DEFAULT_HARMONICS, period: float | None = None,
             t_window: tuple[float, float] | None = None) -> PeriodicReference:
    """Periodic reference of an OpenSim file (or of the time window ``t_window`` of it).

    ``belt_speed``: None (1.0 m/s for treadmill trials), ``"auto"`` (estimated) or m/s.  Treadmill
    trials (pelvis_tx travels < 0.3 m) get ``speed = belt_speed``; overground ones their mean forward
    velocity.  The mean of pelvis_tx/tz is removed so every trial starts near the origin."""
    t, q = load_coordinates(path)
    return fit_coordinates(t, q, name=Path(path).stem, belt_speed=belt_speed, harmonics=harmonics,
                           period=period, t_window=t_window, source=str(path))


def fit_coordinates(t, q, name="opensim", belt_speed=None, harmonics=DEFAULT_HARMONICS, period=None,
                    t_window=None, source="") -> PeriodicReference:
    """Periodic reference of sampled canonical coordinates (see :func:`fit_file`)."""
    if period is None:
        period = estimate_period(t, q)
    if t_window is not None:
        m = (t >= t_window[0]) & (t <= t_window[1])
        t, q = t[m], {k: v[m] for k, v in q.items()}
    # A linear drift is fitted alongside each series and dropped: slow posture changes (the shared
    # trial's lumbar angle drifts 8 deg in 2.5 s) are not part of the cycle, and on a one-cycle
    # window it absorbs the end-to-start jump.  It is only identifiable over >= ~one period.
    trend = t[-1] - t[0] >= 0.9 * period
    coeffs, rms, slope = {}, {}, {}
    for k, y in q.items():
        coeffs[k], rms[k], slope[k] = fit_fourier(t, y, period, harmonics, trend=trend)
    tx = q.get("pelvis_tx")
    if tx is None or np.ptp(tx) < TREADMILL_TRAVEL:
        # treadmill: pelvis_tx is periodic as recorded; the belt speed is added on top
        if belt_speed == "auto":
            speed = estimate_belt_speed(t, q, period)
        else:
            speed = DEFAULT_BELT_SPEED if belt_speed is None else float(belt_speed)
    else:  # overground: the fitted drift of pelvis_tx is the mean walking speed
        speed = slope["pelvis_tx"] if trend else float(np.polyfit(t, tx, 1)[0])
        if not trend:
            coeffs["pelvis_tx"], rms["pelvis_tx"], _ = fit_fourier(t, tx - speed * t, period, harmonics)
    coeffs.setdefault("pelvis_tx", np.zeros(2 * harmonics + 1))
    for k in ("pelvis_tx", "pelvis_tz"):  # start every trial near the origin
        if k in coeffs:
            coeffs[k] = coeffs[k].copy()
            coeffs[k][0] = 0.0
    return PeriodicReference(period=period, coeffs=coeffs, speed=speed, name=name, fit_rms=rms,
                             lower={k: KNEE_MIN for k in q if k.startswith("knee_angle")}, source=source)


def file_references(path, trials: int = 10, belt_speed=None, harmonics: int = DEFAULT_HARMONICS
                    ) -> list[PeriodicReference]:
    """``trials`` references from one file: the whole-file fit plus, when the file holds >= 2 cycles,
    one fit per cycle; these are cycled through with evenly spread phase offsets."""
    t, q = load_coordinates(path)
    stem = Path(path).stem
    full = fit_coordinates(t, q, name=stem, belt_speed=belt_speed, harmonics=harmonics, source=str(path))
    T = full.period
    bases = [full]
    ncycles = int((t[-1] + 1e-9) // T)
    if ncycles >= 2:
        for c in range(ncycles):
            bases.append(fit_coordinates(t, q, name=f"{stem}_cycle{c + 1}", belt_speed=full.speed,
                                         harmonics=harmonics, period=T, t_window=(c * T, (c + 1) * T),
                                         source=str(path)))
    return [bases[i % len(bases)].replace(phase=i / trials, name=f"{bases[i % len(bases)].name}#{i}")
            for i in range(trials)]
