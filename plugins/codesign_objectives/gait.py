"""Objective ``gait``: the cost a walking person plausibly minimizes, for fitting a human controller
(``codesign fit-human``; docs/reflex-human.md).

    total = CoT + w_speed (speed outside the band / 0.1 m/s)^2 + w_limit * joint-limit torque
            + w_head * max(0, head acceleration RMS - head_free)

* ``CoT``: net metabolic cost of transport, J/(kg m): mean net metabolic rate of the muscles (W/kg,
  :mod:`codesign.analysis.metabolics`, ``metabolic_model``, Umberger 2010 by default) over the mean
  forward speed, the speed floored at ``min_speed`` so a human that stops is not rewarded;
* the speed band ``speed_band`` (m/s) the walker must keep;
* ``limit_torque``: the torque the joints' range limits apply, summed over the joints and averaged
  over time, N m per kg body mass (leaning on a hyperextended knee is not free);
* ``head_acc``: RMS of the head's acceleration (m/s^2, gravity excluded), above ``head_free``.

``w_track`` > 0 (default 0) adds ``w_track`` x the RMS (rad) of the sagittal hip, knee and ankle angles
from the task's reference at the same time: a curriculum for the first stage of a fit from unfitted
gains only (it rewards the reference's kinematics); a fit that reports a gait must end with a stage
at ``w_track`` 0 (docs/reflex-human.md).  ``w_cycle`` > 0 (default 0) adds ``w_cycle`` x the same RMS
over each leg's own gait cycles against the reference's cycle (``gait.cycle_rms``: the gait's shape,
whatever its cadence; a walker whose cadence differs from the reference's drifts out of phase with
it within a few strides, and the time-locked RMS then measures the phase, not the gait), as
MyoAssist's reflex fits compare strides with a reference stride; a curriculum term as ``w_track`` is:
without a complete cycle it pays ``w_cycle`` x 1 rad.  ``w_aid`` > 0 (default 0) adds ``w_aid`` x the
help a fitting aid gives (``aid_help``: the magnitude of its mean force over body weight, the
weight it carries and the propulsion it gives, plus its mean positive power on the pelvis over body
weight x 1 m/s, the energy it puts in): under an aid that can carry and pull the body (the reflex
controller's ``fit_rails``) the cheapest legs would otherwise let it, and an aid's RMS does not tell
a correction from a carry (``aid_bw``, recorded: its force's and moment's RMS over body weight).
``w_interaction`` > 0 (default 0) adds ``w_interaction`` x the interaction with a worn device
(``strap_peak_bw``, always recorded: the mean over cuffs of each cuff's peak strap tension over
body weight), for a designer's cost of the human's metabolic rate plus the force the device
presses on it.

A fall ends the episode with a cost above any walking total (``penalty``), lowered by the time
walked and by ``w_distance`` per metre walked forward before it (``failure_total``; over all the
evaluation's trials, ``summed_terms``): between walkers that all fall, one that makes progress beats
one that shuffles in place for as long.  The metres are credited at most at the speed band's top
(``cap_credit``, default on): a faster forward fall is not more progress.  A fall also pays the
walking total's posture terms (joint-limit torque, head acceleration) over what it walked, so that leaning on the joint limits is
not free for a candidate that falls; with ``fall_pays`` "effort" it pays the cost of transport of
what it walked as well (SCONE's effort measure counts whatever was walked), so that among fallers
that walk as long the cheaper gait wins."""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from codesign.objectivekit import graded_penalty, term_value
from codesign.api import gait_analysis, metabolics, metrics
from codesign.errors import CodesignError
from codesign.interfaces import Objective

TERMS = ("CoT", "speed_violation", "limit_torque", "head_acc")
INFO = {"CoT": ("net metabolic cost of transport", "J/(kg m)"),
        "speed_violation": ("speed outside the band", "m/s"),
        "limit_torque": ("joint-limit torque", "N m/kg"),
        "head_acc": ("head acceleration RMS", "m/s^2")}
DIAGNOSTICS = {"speed": ("mean forward speed", "m/s"), "C_metabolic": ("net metabolic rate", "W/kg"),
               "track_rms": ("sagittal angles from the reference, RMS", "rad"),
               "cycle_rms": ("sagittal angles over the gait cycle from the reference's, RMS", "rad"),
               "aid_bw": ("a fitting aid's force and moment, RMS over body weight (x 1 m)", "1"),
               "aid_help": ("a fitting aid's mean force over body weight plus its mean positive power "
                            "over body weight x 1 m/s", "1"),
               "distance_m": ("distance walked forward (over an evaluation's trials, in all)", "m"),
               "strap_peak_bw": ("interaction: mean over cuffs of each cuff's peak strap tension, over body weight", "1")}
#: the most distance a failed evaluation is credited with (m): keeps every failure above any walk
#: (3000 - 10 x 100 = 2000, above standing still's 1210 and any walking total)
MAX_CREDIT_M = 100.0
#: what a fall pays besides its penalty, over what it walked: the posture terms (joint-limit torque,
#: head acceleration), or those and the cost of transport ("effort", as SCONE's effort measure counts
#: whatever was walked), so that between fallers that walked as long the cheaper gait wins
FALL_PAYS = ("posture", "effort")


def head_acceleration_rms(record: Mapping[str, Any]) -> float:
    """RMS over time of the head's acceleration (second difference of its recorded position)."""
    if "head_pos" not in record or len(record["t"]) < 5:
        return float("nan")
    t = np.asarray(record["t"], float)
    x = np.asarray(record["head_pos"], float)
    dt = float(np.median(np.diff(t)))
    acc = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt ** 2
    return float(np.sqrt(np.mean(np.sum(acc ** 2, axis=1))))


def aid_rms_bw(record: Mapping[str, Any], meta: Mapping[str, Any]) -> float:
    """RMS of the aid's force magnitude over body weight plus RMS of its moment's over body weight x
    1 m (record ``aid``); NaN without it."""
    bw = float(meta.get("body_weight_n") or 0.0)
    if "aid" not in record or not len(record["aid"]) or bw <= 0:
        return float("nan")
    a = np.asarray(record["aid"], float)
    return float(np.sqrt(np.mean(np.sum(a[:, :3] ** 2, axis=1))) / bw
                 + np.sqrt(np.mean(np.sum(a[:, 3:] ** 2, axis=1))) / bw)


def aid_help(record: Mapping[str, Any], meta: Mapping[str, Any]) -> float:
    """What an aid gives the body: the magnitude of its mean force over body weight (weight carried,
    propulsion) plus its mean positive power on the pelvis (aid . root velocity, force and moment)
    over body weight x 1 m/s (energy put in); NaN without the record's ``aid`` and ``root_vel``."""
    bw = float(meta.get("body_weight_n") or 0.0)
    if "aid" not in record or "root_vel" not in record or not len(record["aid"]) or bw <= 0:
        return float("nan")
    a, v = np.asarray(record["aid"], float), np.asarray(record["root_vel"], float)
    power = np.sum(a * v, axis=1)
    return float(np.linalg.norm(a[:, :3].mean(axis=0)) / bw + np.mean(np.maximum(power, 0.0)) / bw)


def strap_peak_bw(record: Mapping[str, Any], meta: Mapping[str, Any]) -> float:
    """Mean over the cuffs of each cuff's peak strap tension, over body weight (``human_centric``'s
    ``interaction="cuff_mean"``: every cuff counts, not only the most loaded); NaN without straps."""
    bw = float(meta.get("body_weight_n") or 0.0)
    s = np.asarray(record.get("strap_tension", np.zeros((0, 0))), float)
    if bw <= 0 or s.ndim != 2 or not s.shape[1] or not len(s):
        return float("nan")
    per = metrics.peak_strap_force(record, meta)["per_cuff"]
    return float(np.mean([c["peak_n"] for c in per.values()])) / bw


def sagittal_rms(record: Mapping[str, Any], meta: Mapping[str, Any]) -> float:
    """RMS (rad) over time and the sagittal hip / knee / ankle joints of the angle minus the reference."""
    if "ref_q" not in record or "human_q" not in record or not len(record["t"]):
        return float("nan")
    joints = list(meta.get("human_joints", []))
    idx = [joints.index(f"{j}_{s}") for j in ("hip_flexion", "knee_angle", "ankle_angle") for s in "rl"
           if f"{j}_{s}" in joints]
    if not idx:
        return float("nan")
    e = np.asarray(record["human_q"])[:, idx] - np.asarray(record["ref_q"])[:, idx]
    return float(np.sqrt(np.nanmean(e ** 2)))


class Gait(Objective):
    name = "gait"
    #: an evaluation's distance is what its trials walked in all: a candidate that walks one trial
    #: through and falls early in the next has walked further than one that falls in the first
    summed_terms = ("distance_m",)

    def __init__(self, speed_band=(1.1, 1.4), w_speed: float = 10.0, w_limit: float = 10.0,
                 w_head: float = 0.5, head_free: float = 1.0, min_speed: float = 0.3, w_distance: float = 10.0,
                 w_track: float = 0.0, w_cycle: float = 0.0, w_aid: float = 0.0, w_interaction: float = 0.0,
                 fall_pays: str = "posture", cap_credit: bool = True,
                 metabolic_model: str = "umberger2010", warmup: float = 0.0):
        try:
            lo, hi = (float(v) for v in speed_band)
            self.w = {k: float(v) for k, v in (("speed", w_speed), ("limit", w_limit), ("head", w_head),
                                               ("distance", w_distance), ("track", w_track),
                                                               ("cycle", w_cycle), ("aid", w_aid),
                                                               ("interaction", w_interaction))}
            self.head_free, self.min_speed, self.warmup = float(head_free), float(min_speed), float(warmup)
        except (TypeError, ValueError):
            raise CodesignError("gait objective: speed_band is two numbers; the weights, head_free, "
                                "min_speed and warmup are numbers") from None
        if fall_pays not in FALL_PAYS:
            raise CodesignError(f"gait objective: fall_pays must be one of {', '.join(FALL_PAYS)}, got {fall_pays!r}")
        self.fall_pays = fall_pays
        if not isinstance(cap_credit, bool):
            raise CodesignError("gait objective: cap_credit must be true or false")
        self.cap_credit = cap_credit
        if not (0 < lo < hi) or min(self.w.values()) < 0 or self.min_speed <= 0:
            raise CodesignError(f"gait objective: need 0 < speed_band low < high, weights >= 0, min_speed > 0")
        if metabolic_model not in metabolics.MODELS:
            raise CodesignError(f"unknown metabolic model {metabolic_model!r} (known: {', '.join(metabolics.MODELS)})")
        self.band, self.model = (lo, hi), metabolic_model

    def terms(self, record, meta) -> dict[str, float]:
        if self.warmup:
            record = metrics.after_warmup(record, meta, self.warmup)
        met = metabolics.metabolic_rate(record, meta, self.model)
        speed = met["speed_m_s"]
        net = met["mean_w_per_kg"]["net"]
        lo, hi = self.band
        viol = max(lo - speed, speed - hi, 0.0) if math.isfinite(speed) else float("nan")
        mass = metabolics.body_mass(meta)
        t = np.asarray(record["t"], float)
        distance = speed * float(t[-1] - t[0]) if math.isfinite(speed) and len(t) > 1 else float("nan")
        lim = (float(np.mean(np.sum(record["limit_torque"], axis=1))) / mass
               if "limit_torque" in record and len(record["limit_torque"]) else float("nan"))
        return {"CoT": net / max(speed, self.min_speed) if math.isfinite(speed) else float("nan"),
                "speed_violation": viol, "limit_torque": lim, "head_acc": head_acceleration_rms(record),
                "speed": speed, "C_metabolic": net, "distance_m": distance, "track_rms": sagittal_rms(record, meta),
                "cycle_rms": gait_analysis.cycle_rms(record, meta) if self.w["cycle"] else float("nan"),
                "aid_bw": aid_rms_bw(record, meta), "aid_help": aid_help(record, meta),
                "strap_peak_bw": strap_peak_bw(record, meta)}

    def total(self, terms, baseline=None) -> float:
        t = {k: float(terms.get(k, float("nan"))) for k in TERMS}
        if not all(math.isfinite(v) for v in t.values()):
            return float("nan")
        return float(t["CoT"] + self.w["speed"] * (t["speed_violation"] / 0.1) ** 2 + self._track(terms)
                     + self.w["limit"] * t["limit_torque"]
                     + self.w["head"] * max(0.0, t["head_acc"] - self.head_free) + self._interaction(terms))

    def _interaction(self, terms) -> float:
        """``w_interaction`` x the straps' peak tension over body weight (0 without straps: nothing
        worn presses on the body)."""
        if not self.w["interaction"]:
            return 0.0
        v = term_value(terms.get("strap_peak_bw"))
        return self.w["interaction"] * v if math.isfinite(v) else 0.0

    def penalty(self, fraction_survived: float) -> float:
        # base 3000: above any walk's total (standing still costs 10 x 11^2 = 1210 in the speed term
        # alone, walking backwards at 0.3 m/s 1960), even after the distance credit of a failure
        return graded_penalty(100.0, 30, fraction_survived)

    def failure_total(self, terms, fraction_survived: float) -> float:
        d = term_value(terms.get("distance_m"))
        credit = min(max(d, 0.0), MAX_CREDIT_M) if math.isfinite(d) else 0.0
        if self.cap_credit:
            # progress is credited up to the speed band's top: a faster forward fall covers more
            # ground in the time it lasts, and uncapped the fits' best fallers ran at 1.6-2.0 m/s
            v = term_value(terms.get("speed"))
            if math.isfinite(v) and v > self.band[1]:
                credit *= self.band[1] / v
        return (self.penalty(fraction_survived) - self.w["distance"] * credit + self._track(terms)
                + self._posture_price(terms))

    def _posture_price(self, terms) -> float:
        """What a fall's walk paid in the walking total's own posture terms (joint-limit torque,
        head acceleration), and with ``fall_pays`` "effort" its cost of transport, as far as they
        were measured: without it, standing on the joint limits was free for every candidate that
        fell, and the fits' fallers lean on them (ankles at the plantarflexion stop, knees locked,
        hips at the external-rotation stop: 2.6 N m/kg)."""
        out = 0.0
        paid = [("limit_torque", self.w["limit"], 0.0), ("head_acc", self.w["head"], self.head_free)]
        if self.fall_pays == "effort":
            paid.append(("CoT", 1.0, 0.0))
        for key, w, free in paid:
            v = term_value(terms.get(key))
            if math.isfinite(v):
                out += w * max(0.0, v - free)
        return out

    def _track(self, terms) -> float:
        """The curriculum terms: ``w_track`` x the time-locked RMS, ``w_cycle`` x the cycle RMS (1 rad
        where either is not measured), ``w_aid`` x the aid's help (1 where not measured)."""
        out = 0.0
        for w, key in ((self.w["track"], "track_rms"), (self.w["cycle"], "cycle_rms"), (self.w["aid"], "aid_help")):
            if not w:
                continue
            r = term_value(terms.get(key))
            out += w * r if math.isfinite(r) else w * 1.0
        return out

    def term_info(self):
        return dict(INFO)

    def diagnostic_info(self):
        return dict(DIAGNOSTICS)
