"""Objective ``human_centric``: kinematic tracking, muscle effort, interaction force and the external
support the human needed, each normalized by the default design's value.

terms (per episode, averaged over trials by the optimizer):
  C_kinematic   mean over joints of the RMS joint tracking error, rad  (metrics.tracking_error)
  C_effort      time integral of the sum of squared muscle forces, N^2 s (metrics.muscle_effort)
  C_interaction peak strap tension, N (metrics.peak_strap_force); with ``interaction="cuff_mean"``
                the mean over cuffs of each cuff's peak, so every cuff counts, not only the one
                with the largest force
  C_support     RMS balance-aid force + RMS aid moment per metre, N (metrics.support_cost): a design
                that makes the human lean on the aid costs more; 0 for an aid-free human controller
  C_metabolic   net metabolic rate of the muscles, W/kg (codesign.analysis.metabolics, Umberger 2010
                by default; ``metabolic_model``); enters the total with ``metabolic_weight``
                (default 0: recorded, not optimized), beside or instead of C_effort
total = w1 C_kin/C_kin0 + w2 C_eff/C_eff0 + w3 C_int/C_int0 + w4 C_sup/C_sup0 + wm C_met/C_met0
(baseline = default design's terms; weights default 1, 1, 1, 1; three weights leave w4 = 1;
``weights=(1, 0, 1, 1), metabolic_weight=1`` optimizes metabolic cost instead of squared forces).  Besides the cost terms,
``terms`` returns the aid's accounting as diagnostics that enter no total (keys ``aid_...``: force
RMS and mean forward force in body weights, mean and positive mechanical power in W, positive work
per gait cycle in J), so every stored evaluation says how much the aid did.
A term whose baseline is missing, zero or non-finite enters un-normalized; a NaN term (e.g. no straps)
is left out.  Failed episodes (fall, divergence, crash) get ``penalty(fraction_survived)``: a finite
value above any plausible feasible total, larger the earlier the episode ended."""
from __future__ import annotations

import math
from typing import Any, Mapping

from codesign.objectivekit import graded_penalty, normalized_sum, term_value
from codesign.api import metabolics, metrics
from codesign.errors import CodesignError
from codesign.interfaces import Objective

TERMS = ("C_kinematic", "C_effort", "C_interaction", "C_support", "C_metabolic")
TERM_INFO = {"C_kinematic": ("mean joint tracking error", "rad"),
             "C_effort": ("muscle effort ∫Σ F² dt", "N² s"),
             "C_interaction": ("peak strap force", "N"),
             "C_support": ("external support (aid force RMS + moment RMS / 1 m)", "N"),
             "C_metabolic": ("net metabolic rate", "W/kg")}
#: how C_interaction reads the strap tensions: option value -> (label, function of peak_strap_force's result)
INTERACTION = {"peak": ("peak strap force", lambda ps: ps["peak_n"]),
               "cuff_mean": ("mean over cuffs of each cuff's peak strap force",
                             lambda ps: (sum(v["peak_n"] for v in ps["per_cuff"].values()) / len(ps["per_cuff"])
                                         if ps["per_cuff"] else float("nan")))}
#: diagnostics recorded with every evaluation (no weight): term -> (metrics.aid_* key, label, unit)
AID_DIAGNOSTICS = {"aid_force_rms_bw": ("force_rms_bw", "aid force RMS", "BW"),
                   "aid_forward_mean_bw": ("forward_mean_bw", "aid mean forward force", "BW"),
                   "aid_power_mean_w": ("power_mean_w", "aid mean power on the body", "W"),
                   "aid_power_positive_mean_w": ("power_positive_mean_w", "aid mean positive power", "W"),
                   "aid_positive_work_per_cycle_j": ("positive_work_per_cycle_j", "aid positive work per cycle",
                                                     "J")}


class HumanCentric(Objective):
    name = "human_centric"

    def __init__(self, weights=(1.0, 1.0, 1.0, 1.0), warmup: float = 0.0, penalty_scale: float = 10.0,
                 metabolic_weight: float = 0.0, metabolic_model: str = "umberger2010", interaction: str = "peak"):
        try:
            weights = tuple(float(w) for w in weights)
        except (TypeError, ValueError):
            raise CodesignError(f"human_centric weights must be 3 or 4 numbers, got {weights!r}") from None
        if len(weights) == 3:
            weights += (1.0,)                        # C_support stays on unless weighted explicitly
        if len(weights) != 4 or not all(math.isfinite(w) and w >= 0 for w in weights):
            raise CodesignError(f"human_centric weights must be 3 or 4 finite numbers >= 0 "
                                f"(kinematic, effort, interaction[, support]), got {weights!r}")
        self.weights = weights
        try:
            self.metabolic_weight = float(metabolic_weight)
        except (TypeError, ValueError):
            raise CodesignError(f"human_centric metabolic_weight must be a number, got {metabolic_weight!r}") from None
        if not (math.isfinite(self.metabolic_weight) and self.metabolic_weight >= 0):
            raise CodesignError(f"human_centric metabolic_weight must be finite and >= 0, got {metabolic_weight!r}")
        if metabolic_model not in metabolics.MODELS:
            raise CodesignError(f"unknown metabolic model {metabolic_model!r} (known: {', '.join(metabolics.MODELS)})")
        self.metabolic_model = metabolic_model
        if interaction not in INTERACTION:
            raise CodesignError(f"human_centric interaction must be one of {', '.join(INTERACTION)}, got {interaction!r}")
        self.interaction = interaction
        self.warmup = float(warmup)
        self.penalty_scale = float(penalty_scale)

    def terms(self, record: Mapping[str, Any], meta: Mapping[str, Any]) -> dict[str, float]:
        kin = metrics.tracking_error(record, meta, warmup=self.warmup)["rms_rad"] if "ref_q" in record \
            else float("nan")
        eff = metrics.muscle_effort(record, meta, warmup=self.warmup)
        inter = INTERACTION[self.interaction][1](metrics.peak_strap_force(record, meta, warmup=self.warmup))
        sup = metrics.support_cost(record, meta, warmup=self.warmup)
        aid = {**metrics.aid_summary(record, meta, warmup=self.warmup),
               **metrics.aid_work(record, meta, warmup=self.warmup)}
        met = (metabolics.metabolic_cost(record, meta, self.metabolic_model, warmup=self.warmup)
               if "muscle_length" in record and meta.get("muscle_gainprm") else float("nan"))
        costs = {"C_kinematic": kin, "C_effort": eff, "C_interaction": inter, "C_support": sup, "C_metabolic": met}
        return {**{k: term_value(v) for k, v in costs.items()},
                **{name: term_value(aid[key]) for name, (key, _, _) in AID_DIAGNOSTICS.items()}}

    def total(self, terms: Mapping[str, float], baseline: Mapping[str, float] | None) -> float:
        return normalized_sum(self.weights + (self.metabolic_weight,), TERMS, terms, baseline)

    def term_info(self) -> dict[str, tuple[str, str]]:
        return {**TERM_INFO, "C_interaction": (INTERACTION[self.interaction][0], "N")}

    def diagnostic_info(self) -> dict[str, tuple[str, str]]:
        return {name: (label, unit) for name, (_, label, unit) in AID_DIAGNOSTICS.items()}

    def pareto_terms(self) -> list[str]:
        """Tracking, effort (metabolic rate when it is weighted and squared forces are not) and
        interaction: the three human-centric costs a designer trades off; support stays out (it is
        a cost of the human controller's aid, not a design goal) unless named in ``--pareto``."""
        metabolic = self.metabolic_weight > 0 and self.weights[1] == 0
        effort = ("C_metabolic", self.metabolic_weight) if metabolic else ("C_effort", self.weights[1])
        return [t for t, w in (("C_kinematic", self.weights[0]), effort, ("C_interaction", self.weights[2])) if w > 0]

    def penalty(self, fraction_survived: float) -> float:
        """Finite cost of a failed episode: penalty_scale x number of weights, plus up to
        penalty_scale more the less of the episode was survived."""
        return graded_penalty(self.penalty_scale, len(self.weights), fraction_survived)
