"""OpenExo's firmware controllers (naubiomech/OpenExo, ExoCode/src/Controller.cpp, commit 7871826)
as device controllers, on the simulated sensors of :mod:`.sensors`.

* ``zhang_collins`` (``ZhangCollins::calc_motor_cmd``): ankle plantarflexion torque, a two-piece
  cubic Hermite spline over percent gait through (peak_time - rise_time, 0), (peak_time, torque),
  (peak_time + fall_time, 0) with end slopes 0, 0 and 1.5 x the secant of the fall piece; zero
  outside (Zhang et al. 2017, Science 356:1280).
* ``pjmc`` (``ProportionalJointMoment::calc_motor_cmd``): in toe stance, plantarflexion torque
  ``stance_max * max(0, (min(toe_fsr, 1.2) - thr) / (1 - thr))`` with thr the toe FSR's upper contact
  threshold (0.25); in swing the constant ``swing_max`` (Gasparri et al. 2019, IEEE TNSRE 27:751).
* ``hip_profile`` (``FranksCollinsHip::calc_motor_cmd``): hip extension then flexion torque, two
  zero-slope Hermite splines: extension over a gait cycle shifted to start at ``start_percent_gait``
  (so it can begin before heel strike), flexion over percent gait (Franks et al. 2021, Wearable
  Technologies 2:e16).

Torque magnitudes are design dimensions normalised by body mass (N m/kg; the firmware's are N m).
Each controller writes only the device actuators of its joints (the others get 0), in the device's
own sign, measured from the model at reset, and clipped to each actuator's ctrlrange.  The
firmware's optional PID torque loop is not modelled: the simulated motor applies its command exactly.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

import mujoco
import numpy as np

from codesign.errors import CodesignError
from codesign.interfaces import Controller, Dimension

from .sensors import OPTION_NAMES, Encoders, FootSensors, SensorOptions

PHASE_SOURCES = ("fsr", "reference")


# ------------------------------------------------------------------ the firmware's formulas

def hermite3(x: float, nodes, peak: float, end_slope_factor: float) -> float:
    """OpenExo's ``_spline_generation``: a cubic Hermite through (n1, 0), (n2, peak), (n3, 0) with
    slopes 0 at n1 and n2 and ``end_slope_factor`` x (0 - peak)/(n3 - n2) at n3; 0 outside [n1, n3]."""
    n1, n2, n3 = nodes
    if not np.isfinite(x) or x < n1 or x > n3:
        return 0.0
    xs, ys = (n1, n2, n3), (0.0, peak, 0.0)
    h = (n2 - n1, n3 - n2)
    delta = ((ys[1] - ys[0]) / h[0], (ys[2] - ys[1]) / h[1])
    dy = (0.0, 0.0, end_slope_factor * delta[1])
    k = 0 if x < n2 else 1
    if k == 1 and x == n3:          # the firmware's last interval is half-open: exactly 0 at n3
        return 0.0
    a = delta[k]
    b = (a - dy[k]) / h[k]
    c = (dy[k + 1] - a) / h[k]
    d = (c - b) / h[k]
    s = x - xs[k]
    return ys[k] + s * (dy[k] + s * (b + (x - xs[k + 1]) * d))


def reference_percent_gait(ref, t, side: str):
    """Percent gait (0-100) of ``side`` at time ``t`` (s, or an array of times) on the reference
    clock: phase 0 is the right heel strike, the left one half a cycle later."""
    tau = t / float(ref.period) + float(ref.phase) - (0.0 if side == "r" else 0.5)
    return 100.0 * (tau % 1.0)


def zhang_collins_torque(percent_gait: float, torque: float, peak_time: float, rise_time: float,
                         fall_time: float) -> float:
    """Plantarflexion torque (unit of ``torque``) at ``percent_gait`` (0-100, NaN = unknown -> 0)."""
    return hermite3(percent_gait, (peak_time - rise_time, peak_time, peak_time + fall_time), torque, 1.5)


def pjmc_torque(toe_fsr: float, toe_stance: bool, stance_max: float, swing_max: float = 0.0,
                threshold: float = 0.25) -> float:
    """Plantarflexion torque (unit of ``stance_max``): proportional to the rescaled toe FSR in stance;
    ``swing_max`` in swing, in the firmware's swing sign (positive = dorsiflexion), returned negated."""
    if toe_stance:
        fsr = min(toe_fsr, 1.2)
        return max(0.0, (fsr - threshold) / (1.0 - threshold) * stance_max)
    return -swing_max


def hip_nodes(p: Mapping[str, float], start_percent_gait: float, mid_duration: float):
    """(extension nodes in the shifted cycle, flexion nodes in percent gait), as the firmware."""
    ext_peak = p["trough_percent_gait"]
    ext_rise = p["trough_onset_percent_gait"]
    ext_fall = (p["mid_time"] - mid_duration / 2) - ext_peak
    flex_peak = p["peak_percent_gait"]
    flex_rise = flex_peak - (p["mid_time"] + mid_duration / 2)
    flex_fall = p["peak_offset_percent_gait"]
    shift = 100.0 - start_percent_gait
    ext = (ext_peak - ext_rise, ext_peak, ext_peak + ext_fall)
    flex = (flex_peak - flex_rise - shift, flex_peak - shift, flex_peak + flex_fall - shift)
    return ext, flex


def hip_profile_torque(percent_gait: float, p: Mapping[str, float], start_percent_gait: float = 84.0,
                       mid_duration: float = 1.6) -> float:
    """Hip torque, flexion positive (units of the two magnitudes).  The extension spline runs on the
    cycle shifted to start at ``start_percent_gait`` (the firmware times it from that crossing; with
    steady steps that is ``(percent_gait - start) mod 100``), the flexion spline on percent gait."""
    if not np.isfinite(percent_gait):
        return 0.0
    ext, flex = hip_nodes(p, start_percent_gait, mid_duration)
    shifted = (percent_gait - start_percent_gait) % 100.0
    return (hermite3(shifted, ext, -p["trough_normalized_torque_Nm_kg"], 0.0)
            + hermite3(percent_gait, flex, p["peak_normalized_torque_Nm_kg"], 0.0))


# ------------------------------------------------------------------ the controllers

class _OpenExoController(Controller):
    role = "device"
    name = "openexo_control"
    #: joint type driven ("ankle" or "hip") and the controller's own constructor options
    joint = "ankle"
    own_options: ClassVar[dict] = {}

    def __init__(self, **options):
        dims = {d.name: d for d in self.parameter_space()}
        known = set(OPTION_NAMES) | set(self.own_options) | set(dims) | {"phase_source"}
        for k in options:
            if k not in known:
                raise CodesignError(f"{self.name}: unknown option '{k}' (known: {', '.join(sorted(known))})")
        self.sensor_options = SensorOptions(**{k: v for k, v in options.items() if k in OPTION_NAMES})
        self.options = {**self.own_options, **{k: options[k] for k in self.own_options if k in options}}
        self.phase_source = options.get("phase_source", "fsr")
        if self.phase_source not in PHASE_SOURCES:
            raise CodesignError(f"{self.name}: phase_source must be one of {PHASE_SOURCES}, got {self.phase_source!r}")
        self.values = {n: d.default for n, d in dims.items()}
        self.set_parameters({k: v for k, v in options.items() if k in dims})
        self._extras: dict[str, float] = {}

    # -- parameters ------------------------------------------------------------------------
    def set_parameters(self, values):
        names = {d.name for d in self.parameter_space()}
        new = dict(self.values)
        for k, v in values.items():
            if k not in names:
                raise CodesignError(f"{self.name}: unknown parameter '{k}' (parameters: {', '.join(sorted(names))})")
            try:
                new[k] = float(v)
            except (TypeError, ValueError):
                raise CodesignError(f"{self.name}: parameter '{k}' must be a number, got {v!r}") from None
            if not math.isfinite(new[k]):
                raise CodesignError(f"{self.name}: parameter '{k}' must be finite, got {v!r}")
        self.check(new)
        self.values = new

    def check(self, v: Mapping[str, float]) -> None:
        """Refuse an inconsistent profile (one line)."""

    # -- the loop --------------------------------------------------------------------------
    def reset(self, ctx, data, t0):
        m = ctx.model
        self.mass = ctx.body_weight / abs(float(m.opt.gravity[2]) or 9.81)
        mujoco.mj_kinematics(m, data)
        self._rows = []
        joints = {}
        for p in ctx.pairs:
            if p.actuator is None:
                continue
            jt, side = self._joint_of(p.canonical)
            j = m.joint(p.device_joint).id
            a = m.actuator(p.actuator).id
            joints[p.canonical] = j
            if jt != self.joint:
                continue
            hj = ctx.human_joints.get(p.canonical)
            if hj is None:
                continue
            self._rows.append((jt, side, a, self.device_sign(ctx, data, p.canonical, j, hj, a), *self._limits(m, a)))
        self.sensors = FootSensors(ctx, data, self.sensor_options, t0)
        o = self.sensor_options
        self.encoders = Encoders(m, joints, o.encoder_noise, o.encoder_delay, o.seed)
        self._ref = ctx.reference
        self._extras = {}

    @staticmethod
    def _joint_of(canonical: str) -> tuple[str, str]:
        base, side = canonical.rsplit("_", 1)
        return {"ankle_angle": "ankle", "hip_flexion": "hip"}.get(base, base), side

    @staticmethod
    def _limits(m, a) -> tuple[float, float]:
        lo, hi = -np.inf, np.inf
        if m.actuator_ctrllimited[a]:
            lo, hi = m.actuator_ctrlrange[a]
        if m.actuator_forcelimited[a]:
            g = m.actuator_gainprm[a, 0] or 1.0
            flo, fhi = sorted(m.actuator_forcerange[a] / g)
            lo, hi = max(lo, flo), min(hi, fhi)
        return float(lo), float(hi)

    @staticmethod
    def device_sign(ctx, data, canonical: str, device_joint: int, human_joint: int, actuator: int) -> float:
        """Device ctrl per N m of torque in the canonical positive direction (flexion, ankle
        dorsiflexion): the device hinge's world axis against the human joint's, times the human
        model's sign for that joint, times the actuator gear's sign."""
        m = ctx.model
        same = float(np.sign(data.xaxis[device_joint] @ data.xaxis[human_joint]) or 1.0)
        gear = float(np.sign(m.actuator_gear[actuator, 0] * m.actuator_gainprm[actuator, 0]) or 1.0)
        return same * gear * float(np.sign(ctx.human.joint_sign(canonical)) or 1.0)

    def phase(self, side: str, t: float) -> float:
        if self.phase_source == "reference" and self._ref is not None and getattr(self._ref, "period", None):
            return reference_percent_gait(self._ref, t, side)
        return self.sensors.percent[side]

    def torque(self, side: str, t: float) -> float:
        """Anatomical torque (N m): plantarflexion positive at the ankle, flexion positive at the hip."""
        raise NotImplementedError

    def __call__(self, ctx, data, t):
        m = ctx.model
        self.sensors.update(m, data, t)
        self.encoders.update(data, t)
        data.ctrl[ctx.device_actuators] = 0.0
        ex = self._extras
        for side in self.sensors.sides:
            for r in ("heel", "toe"):
                ex[f"fsr_{r}_{side}"] = self.sensors.reading(r, side)
                ex[f"fsr_raw_{r}_{side}"] = self.sensors.raw[f"{r}_{side}"]
            ex[f"percent_gait_{side}"] = self.phase(side, t)
        for jt, side, a, sign, lo, hi in self._rows:
            tau = self.torque(side, t)
            canonical = -tau if jt == "ankle" else tau        # ankle: plantarflexion = -dorsiflexion
            u = min(max(sign * canonical, lo), hi)
            data.ctrl[a] = u
            applied = sign * u
            ex[f"torque_{jt}_{side}"] = -applied if jt == "ankle" else applied

    def extras(self):
        return dict(self._extras)


class ZhangCollins(_OpenExoController):
    """Ankle plantarflexion torque over percent gait (OpenExo ``zhang_collins``)."""
    name = "zhang_collins"
    joint = "ankle"

    def parameter_space(self):
        # defaults: the generic profile of the issue (peak ~0.25 N m/kg at ~53 % gait, rise ~25 %,
        # fall ~10 %; Zhang et al. 2017's optimised values were not available here: assumed);
        # bounds keep every combination a valid profile (onset >= 0 %, end <= 85 %)
        return (Dimension("torque_Nm_kg", "N m/kg", 0.0, 0.35, 0.25, "control",
                          "peak plantarflexion torque per body mass (OpenExo 'torque', N m)"),
                Dimension("peak_time", "% gait", 40.0, 60.0, 53.0, "control", "time of the peak torque"),
                Dimension("rise_time", "% gait", 10.0, 40.0, 25.0, "control", "zero torque to peak"),
                Dimension("fall_time", "% gait", 5.0, 25.0, 10.0, "control", "peak to zero torque"))

    def check(self, v):
        if not (v["rise_time"] > 0 and v["fall_time"] > 0):
            raise CodesignError(f"{self.name}: rise_time and fall_time must be > 0 % gait, got "
                                f"{v['rise_time']:g} and {v['fall_time']:g}")
        onset, end = v["peak_time"] - v["rise_time"], v["peak_time"] + v["fall_time"]
        if onset < 0 or end > 100:
            raise CodesignError(f"{self.name}: profile from {onset:g} to {end:g} % gait lies outside 0-100 % "
                                f"(peak_time {v['peak_time']:g}, rise_time {v['rise_time']:g}, fall_time {v['fall_time']:g})")

    def torque(self, side, t):
        v = self.values
        return zhang_collins_torque(self.phase(side, t), v["torque_Nm_kg"] * self.mass, v["peak_time"],
                                    v["rise_time"], v["fall_time"])


class ProportionalJointMoment(_OpenExoController):
    """Ankle plantarflexion torque proportional to the toe FSR in stance (OpenExo ``pjmc``)."""
    name = "pjmc"
    joint = "ankle"
    own_options: ClassVar[dict] = {"swing_max": 0.0}       # N m, the firmware's swing setpoint (positive = dorsiflexion)

    def parameter_space(self):
        # default 0.25 N m/kg, as zhang_collins's (assumed; the firmware's default stance_max is 0)
        return (Dimension("stance_max_Nm_kg", "N m/kg", 0.0, 0.35, 0.25, "control",
                          "torque at toe FSR reading 1, per body mass (OpenExo 'stance_max', N m)"),)

    def torque(self, side, t):
        s = self.sensors
        return pjmc_torque(s.reading("toe", side), s.contact("toe", side),
                           self.values["stance_max_Nm_kg"] * self.mass, float(self.options["swing_max"]),
                           self.sensor_options.fsr_upper)


class HipProfile(_OpenExoController):
    """Hip extension/flexion torque over percent gait (OpenExo ``franks_collins_hip``)."""
    name = "hip_profile"
    joint = "hip"
    # values the firmware reads once from the SD card, not tuned per step
    # (OpenExo SDCard/hipControllers/franksCollinsHip.csv)
    own_options: ClassVar[dict] = {"start_percent_gait": 84.0, "mid_duration": 1.6}

    def parameter_space(self):
        # timing defaults: OpenExo's SD-card parameter file (franksCollinsHip.csv, from Franks et
        # al. 2021); magnitudes 0.1 N m/kg (assumed; 18 N m is 0.21 N m/kg of an 84 kg body).
        # Bounds keep every combination valid with the default start_percent_gait and mid_duration.
        return (Dimension("trough_normalized_torque_Nm_kg", "N m/kg", 0.0, 0.2, 0.1, "control",
                          "peak hip extension torque per body mass"),
                Dimension("peak_normalized_torque_Nm_kg", "N m/kg", 0.0, 0.2, 0.1, "control",
                          "peak hip flexion torque per body mass"),
                Dimension("trough_onset_percent_gait", "% gait", 5.0, 20.0, 16.4, "control",
                          "rise of the extension torque (before its peak; shifted cycle)"),
                Dimension("trough_percent_gait", "% gait", 20.0, 35.0, 26.2, "control",
                          "peak extension torque (shifted cycle: starts at start_percent_gait)"),
                Dimension("mid_time", "% gait", 40.0, 55.0, 48.6, "control",
                          "middle of the zero-torque pause between extension and flexion (shifted cycle)"),
                Dimension("peak_percent_gait", "% gait", 65.0, 90.0, 81.9, "control",
                          "peak flexion torque (shifted cycle)"),
                Dimension("peak_offset_percent_gait", "% gait", 5.0, 25.0, 24.7, "control",
                          "fall of the flexion torque (after its peak)"))

    def check(self, v):
        start, mid = float(self.options["start_percent_gait"]), float(self.options["mid_duration"])
        if not (0 <= start <= 100 and 0 <= mid < 100):
            raise CodesignError(f"{self.name}: start_percent_gait must be in 0-100 and mid_duration in 0-100 % gait")
        ext, flex = hip_nodes(v, start, mid)
        if not (v["trough_onset_percent_gait"] > 0 and v["peak_offset_percent_gait"] > 0):
            raise CodesignError(f"{self.name}: trough_onset_percent_gait and peak_offset_percent_gait must be > 0")
        if not (0 <= ext[0] < ext[1] < ext[2] <= 100):
            raise CodesignError(f"{self.name}: extension profile {ext[0]:g}-{ext[1]:g}-{ext[2]:g} % (shifted cycle) is "
                                "not ordered within 0-100 % (trough_percent_gait - trough_onset_percent_gait "
                                ">= 0 and trough_percent_gait < mid_time - mid_duration/2)")
        if not (0 <= flex[0] < flex[1] < flex[2] <= 100):
            raise CodesignError(f"{self.name}: flexion profile {flex[0]:g}-{flex[1]:g}-{flex[2]:g} % gait is not "
                                "ordered within 0-100 % (mid_time + mid_duration/2 < peak_percent_gait and "
                                "peak_percent_gait + peak_offset_percent_gait <= 200 - start_percent_gait)")

    def torque(self, side, t):
        return hip_profile_torque(self.phase(side, t), {**self.values,
                                  "trough_normalized_torque_Nm_kg": self.values["trough_normalized_torque_Nm_kg"] * self.mass,
                                  "peak_normalized_torque_Nm_kg": self.values["peak_normalized_torque_Nm_kg"] * self.mass},
                                  float(self.options["start_percent_gait"]), float(self.options["mid_duration"]))
