"""Built-in normative adult gait (no data file needed), in canonical coordinates.

Key points (value at % gait cycle, 0 % = right heel strike) are typical values read from the
published normal-walking curves of
  * D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed., Wiley 2009,
    Appendix A (normal-cadence sagittal hip, knee and ankle angles);
  * J. Perry & J. M. Burnfield, *Gait Analysis: Normal and Pathological Function*, 2nd ed.,
    SLACK 2010 (sagittal key events: knee 15-20 deg loading response, 60 deg peak in swing, ankle
    ~15 deg plantarflexion at toe-off, hip 10-20 deg extension in terminal stance; pelvis ~4 deg);
  * M. P. Kadaba, H. K. Ramakrishnan, M. E. Wootten, "Measurement of lower extremity kinematics
    during level walking", J Orthop Res 8:383-392, 1990 (frontal/transverse hip and pelvis curves);
  * M. P. Murray, S. B. Sepic, E. J. Barnard, "Patterns of sagittal rotation of the upper limbs in
    walking", Phys Ther 47:272-284, 1967 (shoulder and elbow swing, ~30 deg and ~20 deg ranges).
They are rounded, smoothed "textbook" shapes, not a digitised data set.  Each table is interpolated
with a periodic cubic spline, sampled, and fitted with the same Fourier series as measured data.
Left side = right side shifted by 50 %.  Pelvis and trunk values follow OpenSim's axes (tilt about
the right axis, list about the forward axis, rotation about the vertical axis, right-hand rule):
anterior pelvic tilt, right-side-down list and right-side-forward rotation are negative, positive
and positive.  Pelvis tilt is relative to standing (the ~10 deg ASIS-PSIS offset of clinical data
is left out), so tilt 0 is the human model's neutral pelvis.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
from scipy.interpolate import CubicSpline

from .reference import DEFAULT_HARMONICS, PeriodicReference, fit_fourier

PERIOD = 1.10        # s, stride time at natural cadence (~109 steps/min; Winter: 105-112)
SPEED = 1.25         # m/s  -> stride length 1.375 m
PELVIS_HEIGHT = 0.93  # m, mean pelvis_ty; the task refits it to each human's legs
KNEE_MIN = np.radians(0.5)

# (% cycle, degrees) for the right side.  "full" tables span the whole cycle; "sym" tables give
# the first half of a curve that repeats every 50 % (double bump); "anti" ones a half cycle that
# repeats with opposite sign (left-right mirrored whole-body coordinates).
JOINT_TABLES = {
    # Thigh relative to vertical (Perry: +20 at initial contact, -20 at terminal stance, +25 in
    # mid-swing; Winter's curve has the same shape) plus the ~2 deg mean anterior pelvic tilt below.
    # Clinical hip curves (Kadaba: ~+35..-5) include a ~10 deg ASIS-PSIS offset that a neutral
    # model pelvis lacks; with them the trailing rigid foot dug 5 cm into the floor on myolegs.
    # Winter's thigh extends almost linearly through stance; a linear table keeps the hip moving
    # over the stance foot at a steadier speed (measured on myolegs: median 1.02 m/s, IQR 0.89-1.32).
    "hip_flexion": [(0, 22), (8, 21), (20, 12), (30, 3), (40, -7), (50, -17), (57, -16), (62, -10),
                    (70, 5), (80, 20), (87, 27), (94, 25), (100, 22)],
    # Kadaba: adduction peak ~7 deg in loading response, ~-7 abduction around toe-off
    "hip_adduction": [(0, 1), (15, 7), (30, 5), (45, 2), (55, -3), (65, -7), (75, -5), (88, 0), (100, 1)],
    # Kadaba: small internal rotation in stance, external around toe-off/early swing
    "hip_rotation": [(0, 2), (15, 5), (35, 2), (50, -1), (65, -6), (80, -2), (92, 2), (100, 2)],
    # Perry/Winter: 5 at HS, ~19 loading response at 15 %, ~5 at 40 %, 40 at toe-off, ~62 at 72 %
    "knee_angle": [(0, 5), (5, 11), (15, 19), (25, 14), (40, 6), (45, 8), (50, 14), (60, 38), (66, 55),
                   (72, 62), (80, 52), (86, 38), (91, 22), (96, 8), (100, 5)],
    # Winter/Perry: -6 after HS, +10 dorsiflexion at ~45 %, ~-16 plantarflexion at 62 %
    "ankle_angle": [(0, 0), (7, -6), (15, -2), (30, 5), (45, 10), (52, 7), (58, -5), (62, -16),
                    (66, -12), (72, 0), (78, 8), (84, 11), (90, 9), (95, 4), (100, 0)],
    # Murray 1967: arm swings opposite the ipsilateral leg; right arm back at right heel strike
    "shoulder_elevation": [(0, -14), (8, -15), (30, -6), (55, 9), (65, 8), (85, -6), (100, -14)],
    "elbow_flexion": [(0, 16), (10, 15), (30, 22), (55, 36), (70, 32), (85, 22), (100, 16)],
}
BODY_TABLES = {
    # name: (kind, half-cycle points in degrees)
    "pelvis_tilt": ("sym", [(0, -1.0), (10, -0.5), (35, -3.5)]),        # ~3 deg, twice per cycle
    "pelvis_list": ("anti", [(0, 0), (12, -4), (30, -2), (45, 0.5)]),   # swing side drops ~4 deg
    "pelvis_rotation": ("anti", [(0, 4), (12, 3), (25, 0), (37, -3)]),  # +-4 deg, right forward at HS
    "lumbar_extension": ("sym", [(0, -0.7), (10, -1.0), (35, 1.0)]),    # opposes pelvic tilt
    "lumbar_bending": ("anti", [(0, 0), (12, 3.5), (30, 2), (45, -0.5)]),  # keeps the trunk upright
    "lumbar_rotation": ("anti", [(0, -5), (12, -4), (25, 0), (37, 4)]),    # thorax counter-rotation
}
PELVIS_TRANSLATION_TABLES = {  # metres
    # vertical double bump, 2.5 cm peak to peak: low in double support, high at mid-stance
    "pelvis_ty": ("sym", [(0, -0.008), (7, -0.0125), (30, 0.0125)]),
    # forward-speed fluctuation ~+-0.06 m/s (slowest at mid-stance) -> +-5 mm about v*t
    "pelvis_tx": ("sym", [(5, 0.0), (17.5, 0.005), (30, 0.0), (42.5, -0.005)]),
    # lateral sway ~+-2 cm toward the stance leg (tz is to the right)
    "pelvis_tz": ("anti", [(0, -0.006), (5, 0.0), (30, 0.02)]),
}


SAGITTAL = {"hip": "hip_flexion", "knee": "knee_angle", "ankle": "ankle_angle"}
#: No change: the textbook tables.
IDENTITY = {**{f"{k}_{p}": v for k in SAGITTAL for p, v in (("off", 0.0), ("amp", 1.0), ("shift", 0.0))},
            "tilt_off": 0.0, "lumbar_off": 0.0, "arm_amp": 1.0, "frontal_amp": 1.0, "transverse_amp": 1.0,
            "period_scale": 1.0}
#: Coordinates each amplitude key scales about their means (both sides where a name has them); the
#: hip/knee/ankle keys act on SAGITTAL, tilt_off on pelvis_tilt, lumbar_off on lumbar_extension.
AMPLITUDE_GROUPS = {"arm_amp": ("shoulder_elevation", "elbow_flexion"),
                    "frontal_amp": ("hip_adduction", "pelvis_list", "lumbar_bending", "pelvis_tz"),
                    "transverse_amp": ("hip_rotation", "pelvis_rotation", "lumbar_rotation")}


def full_adaptation(adaptation: Mapping[str, float]) -> dict[str, float]:
    """``adaptation`` with every missing key at its IDENTITY value; unknown keys: ValueError."""
    a = {**IDENTITY, **adaptation}
    unknown = set(a) - set(IDENTITY)
    if unknown:
        raise ValueError(f"unknown gait adaptation key(s): {', '.join(sorted(unknown))}")
    return a


def coordinates_of(names, base: str) -> list[str]:
    """The coordinates among ``names`` that ``base`` names: itself, or its right and left sides."""
    return [n for n in names if n == base or n in (f"{base}_r", f"{base}_l")]


#: The tables adapted to the myo_sim body (tasks/codesign_walk/README.md, "Adapted to the model"):
#: candidate 38 of a 58-candidate search with ``python -m codesign_walk.adapt`` (CMA-ES, myofullbody
#: and the tracking controller in the loop, 3 start phases x 2.5 cycles).  In words: a slightly
#: flexed-knee (+7.7 deg) and dorsiflexed (+6.9 deg) gait with 24 % less hip excursion, 6 deg more
#: posterior pelvic tilt with 6.9 deg of lumbar flexion against it (3.7 in the search, which ran before
#: the lumbar joints were scaled to torso-vs-pelvis angles: the same posture), a third less frontal and 40 %
#: less transverse motion, and a 4 % longer stride time.
ADAPTATION: dict[str, float] = {
    "hip_off": 2.2311, "hip_amp": 0.763, "hip_shift": -0.0245,
    "knee_off": 7.7326, "knee_amp": 1.1045, "knee_shift": -0.0176,
    "ankle_off": 6.903, "ankle_amp": 0.9451, "ankle_shift": 0.0192,
    "tilt_off": 5.8298, "lumbar_off": -6.868,
    "arm_amp": 0.9092, "frontal_amp": 0.6467, "transverse_amp": 0.5967, "period_scale": 1.0425,
}


#: What measured motion gets by default (``WalkTask`` with a file): the posture part of ADAPTATION --
#: its constant offsets of hip (+2.2 deg), knee (+7.7 deg flexion), ankle (+6.9 deg dorsiflexion) and
#: pelvis tilt (+5.8 deg posterior) -- and none of its amplitude, timing or lumbar changes, which
#: describe the textbook tables rather than the body.  Measured (tasks/codesign_walk/README.md,
#: "Measured motion on this body"): the gait10dof18musc OpenSim trial walked 5 cycles from 14/20 start phases
#: as recorded and 20/20 with these offsets; the whole ADAPTATION gave 19/20 and
#: its leg changes without the pelvis-tilt (and lumbar) offsets 0/20.
FILE_ADAPTATION: dict[str, float] = {k: ADAPTATION[k] for k in ("hip_off", "knee_off", "ankle_off", "tilt_off")}

#: What a file gets instead when the posture retarget leaves its stance inconsistent on the human's
#: legs (``task.backward_travel`` above ``task.MAX_BACKWARD_TRAVEL``): the whole ADAPTATION but its
#: lumbar offset and arm amplitude, which correct the textbook tables' own trunk curve and arm swing.
#: Its smaller hip and larger knee excursions give the feet the double support that, e.g., OpenSim's
#: tutorial ``normal.mot`` lacks on these legs (README, "Measured motion on this body").
FILE_ADAPTATION_FULL: dict[str, float] = {k: v for k, v in ADAPTATION.items() if k not in ("lumbar_off", "arm_amp")}


def _expand(kind: str, pts):
    """Whole-cycle (%, value) points from a full, symmetric or antisymmetric half table."""
    if kind == "full":
        return list(pts)
    sign = 1.0 if kind == "sym" else -1.0
    return list(pts) + [(p + 50, sign * v) for p, v in pts]


def _spline(points, shift: float = 0.0):
    """Periodic cubic spline through (%, value) points, as a function of cycle fraction.
    ``shift`` (fraction) delays the curve (left leg: 0.5).  A point at 100 % must repeat 0 %."""
    pts = sorted(points)
    if pts[-1][0] >= 100:
        assert pts[0][0] == 0 and abs(pts[-1][1] - pts[0][1]) < 1e-12, "100 % must equal 0 %"
        pts = pts[:-1]
    p = np.array([x for x, _ in pts], float) / 100.0
    v = np.array([y for _, y in pts], float)
    p, v = np.append(p, p[0] + 1.0), np.append(v, v[0])     # close the loop
    cs = CubicSpline(p, v, bc_type="periodic")
    return lambda s: cs((np.asarray(s) - shift - p[0]) % 1.0 + p[0])


def normative_curves(n: int = 200, shifts: Mapping[str, float] | None = None
                     ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Cycle fraction (n points in [0, 1)) and every canonical coordinate (rad, m; pelvis_tx without
    the speed term, pelvis_ty about 0).  ``shifts`` delays joint tables (name without side, cycle
    fraction) on both sides."""
    s = np.arange(n) / n
    shifts = shifts or {}
    out = {}
    for joint, pts in JOINT_TABLES.items():
        for side, shift in (("r", 0.0), ("l", 0.5)):
            out[f"{joint}_{side}"] = np.radians(_spline(pts, shift + shifts.get(joint, 0.0))(s))
    for name, (kind, pts) in BODY_TABLES.items():
        out[name] = np.radians(_spline(_expand(kind, pts))(s))
    for name, (kind, pts) in PELVIS_TRANSLATION_TABLES.items():
        out[name] = _spline(_expand(kind, pts))(s)
    return s, out


def adapted_curves(adaptation: Mapping[str, float] | None = None, n: int = 200
                   ) -> tuple[float, dict[str, np.ndarray]]:
    """Period (s) and curves of the built-in gait after ``adaptation`` (None: ``ADAPTATION``; missing
    keys: ``IDENTITY``, so ``{}`` gives the textbook tables).  Each of hip, knee and ankle gets an
    offset (deg), an amplitude scale about its mean and a delay (cycle fraction); pelvis tilt and
    lumbar extension an offset; arm swing, frontal-plane and transverse-plane curves an amplitude scale."""
    a = full_adaptation(ADAPTATION if adaptation is None else adaptation)
    s, c = normative_curves(n, shifts={j: a[f"{k}_shift"] for k, j in SAGITTAL.items()})

    def scale(base, gain, offset_deg=0.0):
        for name in coordinates_of(c, base):
            m = c[name].mean()
            c[name] = m + np.radians(offset_deg) + gain * (c[name] - m)

    for k, j in SAGITTAL.items():
        scale(j, a[f"{k}_amp"], a[f"{k}_off"])
    for key, bases in AMPLITUDE_GROUPS.items():
        for base in bases:
            scale(base, a[key])
    for side in "rl":
        c[f"knee_angle_{side}"] = np.maximum(c[f"knee_angle_{side}"], KNEE_MIN)
    scale("pelvis_tilt", 1.0, a["tilt_off"])
    scale("lumbar_extension", 1.0, a["lumbar_off"])
    return PERIOD * a["period_scale"], c


def normative_reference(variant: int = 0, harmonics: int = DEFAULT_HARMONICS,
                        adaptation: Mapping[str, float] | None = None) -> PeriodicReference:
    """The built-in gait (adapted to the model unless ``adaptation`` says otherwise: ``{}`` is the
    textbook gait); ``variant`` 1..9 (any int) changes it deterministically and slightly:
    cadence +-5 %, stride length +-3 % (speed follows), each curve's amplitude about its mean +-5 %."""
    period, curves = adapted_curves(adaptation)
    s = np.arange(len(curves["pelvis_ty"])) / len(curves["pelvis_ty"])
    speed = SPEED * PERIOD / period       # same stride length
    if variant:
        rng = np.random.default_rng(1000 + int(variant))
        cadence, stride = 1 + rng.uniform(-0.05, 0.05), 1 + rng.uniform(-0.03, 0.03)
        period, speed = period / cadence, speed * cadence * stride
        groups = sorted({k[:-2] if k[-2:] in ("_r", "_l") else k for k in curves})
        gain = {g: 1 + rng.uniform(-0.05, 0.05) for g in groups}
        for k, v in curves.items():
            g = gain[k[:-2] if k[-2:] in ("_r", "_l") else k]   # same gain both sides: symmetric gait
            curves[k] = v.mean() + g * (v - v.mean())
    curves["pelvis_ty"] = curves["pelvis_ty"] - curves["pelvis_ty"].mean() + PELVIS_HEIGHT
    t = s * period
    coeffs, rms = {}, {}
    for k, y in curves.items():
        coeffs[k], rms[k], _ = fit_fourier(t, y, period, harmonics)
    coeffs["pelvis_tx"][0] = 0.0
    kind = "textbook" if adaptation is not None and not adaptation else "normative"
    return PeriodicReference(period=period, coeffs=coeffs, speed=speed, name=f"{kind}#{variant}",
                             fit_rms=rms, lower={k: KNEE_MIN for k in coeffs if k.startswith("knee")},
                             source=f"built-in {kind} gait")
