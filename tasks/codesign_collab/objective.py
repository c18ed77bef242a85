"""Objective ``collab_human``: what a collaboration costs the human, each term normalized by the
default design's value (``--objective collab_human`` with ``--task co_hold`` or ``co_carry``).

terms (per episode, after ``warmup`` s; averaged over trials by the optimizer):
  C_effort      time integral of the sum of squared muscle forces, N^2 s (metrics.muscle_effort)
  C_hand_peak   peak force of one human hand on the box, N
  C_hand_mean   mean force of the human's hands on the box, N
  C_shoulder    RMS intersegmental shoulder moment, mean of both sides, N m
  C_lumbar      RMS intersegmental L5/S1 moment, N m
  C_tilt        RMS tilt of the box, deg
  C_support     RMS balance-aid force + RMS aid moment per metre, N (as human_centric: a design that
                makes the human lean on the aid costs more; 0 for an aid-free human controller)
total = sum_i w_i C_i / C_i0 (baseline = the default design's terms; weights default 1).  Besides
the cost terms, ``terms`` returns diagnostics that enter no total: the balance aid's accounting
(``aid_*``, as human_centric reports it), the human's tracking error, each party's weight share,
peak shoulder / lumbar moments, the robot's peak torque ratio, the base's standoff error, the box's
drop, ``dropped`` and ``held_fraction``.  A dropped box (its centre 0.15 m below its start or
tilted past 45 deg, :func:`codesign_collab.metrics.drop_time`) is a failed evaluation: its total is
``penalty(held_fraction)``, as a fall's is ``penalty(survived)``."""
from __future__ import annotations

import math
from typing import Any, Mapping

from codesign.objectivekit import graded_penalty, normalized_sum, term_value
from codesign.api import metrics
from codesign.errors import CodesignError
from codesign.interfaces import Objective

from .metrics import collab_summary

TERM_INFO = {"C_effort": ("muscle effort ∫Σ F² dt", "N² s"),
             "C_hand_peak": ("peak human hand force", "N"),
             "C_hand_mean": ("mean human hand force", "N"),
             "C_shoulder": ("shoulder moment RMS", "N m"),
             "C_lumbar": ("L5/S1 moment RMS", "N m"),
             "C_tilt": ("box tilt RMS", "deg"),
             "C_support": ("external support (aid force RMS + moment RMS / 1 m)", "N")}
TERMS = tuple(TERM_INFO)
#: diagnostics: term -> (collab_summary or metrics.aid_* key, label, unit)
DIAGNOSTICS = {"aid_force_rms_bw": ("force_rms_bw", "aid force RMS", "BW"),
               "aid_forward_mean_bw": ("forward_mean_bw", "aid mean forward force", "BW"),
               "aid_power_mean_w": ("power_mean_w", "aid mean power on the body", "W"),
               "aid_power_positive_mean_w": ("power_positive_mean_w", "aid mean positive power", "W"),
               "aid_positive_work_per_cycle_j": ("positive_work_per_cycle_j", "aid positive work per cycle", "J"),
               "tracking_rms_rad": ("tracking_rms_rad", "joint tracking error", "rad"),
               "human_share": ("human_share", "human's share of the weight", "1"),
               "robot_share": ("robot_share", "robot's share of the weight", "1"),
               "shoulder_moment_peak_nm": ("shoulder_moment_peak_nm", "peak shoulder moment", "N m"),
               "lumbar_moment_peak_nm": ("lumbar_moment_peak_nm", "peak L5/S1 moment", "N m"),
               "tilt_max_deg": ("tilt_max_deg", "peak box tilt", "deg"),
               "drop_m": ("drop_m", "box drop", "m"),
               "torque_ratio_peak": ("torque_ratio_peak", "robot peak torque / limit", "1"),
               "standoff_error_max_m": ("standoff_error_max_m", "base standoff error (max)", "m"),
               "dropped": ("dropped", "box dropped", "0/1"),
               "held_fraction": ("held_fraction", "episode fraction before a drop", "1")}
_AID = {"force_rms_bw", "forward_mean_bw", "power_mean_w", "power_positive_mean_w", "positive_work_per_cycle_j"}


class CollabHuman(Objective):
    name = "collab_human"

    def __init__(self, weights=None, warmup: float = 0.2, penalty_scale: float = 10.0):
        if weights is None:
            weights = [1.0] * len(TERMS)
        if isinstance(weights, Mapping):
            unknown = set(weights) - set(TERMS)
            if unknown:
                raise CodesignError(f"collab_human: unknown weight(s) {', '.join(sorted(unknown))} "
                                    f"(terms: {', '.join(TERMS)})")
            weights = [weights.get(k, 1.0) for k in TERMS]
        try:
            weights = tuple(float(w) for w in weights)
        except (TypeError, ValueError):
            raise CodesignError(f"collab_human: weights must be {len(TERMS)} numbers, got {weights!r}") from None
        if len(weights) != len(TERMS) or not all(math.isfinite(w) and w >= 0 for w in weights):
            raise CodesignError(f"collab_human: weights must be {len(TERMS)} finite numbers >= 0 "
                                f"({', '.join(TERMS)}), got {weights!r}")
        self.weights = weights
        self.warmup = float(warmup)
        self.penalty_scale = float(penalty_scale)

    def terms(self, record: Mapping[str, Any], meta: Mapping[str, Any]) -> dict[str, float]:
        if "coupling_force" not in record:
            raise CodesignError("collab_human: the episode has no task object (use a collaboration task, "
                                "e.g. --task co_hold or co_carry)")
        t = record["t"]
        w = min(self.warmup, 0.5 * float(t[-1] - t[0]))     # a short episode keeps its second half
        s = collab_summary(record, meta, warmup=w)
        aid = {**metrics.aid_summary(record, meta, warmup=w), **metrics.aid_work(record, meta, warmup=w)}
        out = {"C_effort": metrics.muscle_effort(record, meta, warmup=w),
               "C_hand_peak": s["human_hand_force_peak_n"], "C_hand_mean": s["human_hand_force_mean_n"],
               "C_shoulder": s.get("shoulder_moment_rms_nm", float("nan")),
               "C_lumbar": s.get("lumbar_moment_rms_nm", float("nan")),
               "C_tilt": s["tilt_rms_deg"],
               "C_support": metrics.support_cost(record, meta, warmup=w)}
        for name, (key, _, _) in DIAGNOSTICS.items():
            out[name] = aid[key] if key in _AID else s.get(key, float("nan"))
        return {k: term_value(v) for k, v in out.items()}

    def total(self, terms: Mapping[str, float], baseline: Mapping[str, float] | None) -> float:
        if term_value(terms.get("dropped")) > 0:
            return self.penalty(term_value(terms.get("held_fraction")))
        return normalized_sum(self.weights, TERMS, terms, baseline)

    def term_info(self) -> dict[str, tuple[str, str]]:
        return dict(TERM_INFO)

    def diagnostic_info(self) -> dict[str, tuple[str, str]]:
        """The aid's accounting (the report lists these as the external support); the other
        diagnostics are stored with every evaluation and drawn by the task's report figures."""
        return {name: (label, unit) for name, (key, label, unit) in DIAGNOSTICS.items() if key in _AID}

    def penalty(self, fraction_survived: float) -> float:
        """Finite cost of a failed episode (fall, divergence, dropped box): penalty_scale x number of
        terms, plus up to penalty_scale more the less of the episode went well."""
        return graded_penalty(self.penalty_scale, len(self.weights), fraction_survived)
