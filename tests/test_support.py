"""Accounting of the balance aid (external support): the force it applies per axis, the mechanical
power and work it does on the body, and the C_support cost term.  Work is checked against force x
displacement on a real episode with a known applied root force."""
import numpy as np
import pytest

from codesign import registry
from codesign.analysis import metrics
from codesign.interfaces import Controller
from codesign.sim.compose import Composition
from codesign.sim.rollout import rollout

BW = 700.0


def _record(aid, vel, t):
    return {"t": t, "aid": np.tile(aid, (len(t), 1)), "root_vel": np.tile(vel, (len(t), 1))}


def test_aid_work_known_answer():
    """10 N along x on a root moving 2 m/s along x, 3 N m about z while it turns at 0.5 rad/s:
    P = 20 + 1.5 W; over 2 s, 43 J; per 1.25 s cycle 26.875 J; forward (-y here) force 0."""
    t = np.linspace(0, 2, 201)
    rec = _record([10, 0, 0, 0, 0, 3], [2, 0, 0, 0, 0, 0.5], t)
    meta = {"body_weight_n": BW, "period": 1.25, "forward": [0, -1, 0]}
    w = metrics.aid_work(rec, meta)
    assert w["force_mean_n"] == pytest.approx([10, 0, 0]) and w["force_mean_bw"][0] == pytest.approx(10 / BW)
    assert w["forward_mean_n"] == pytest.approx(0.0)
    assert w["power_mean_w"] == pytest.approx(21.5) and w["work_j"] == pytest.approx(43.0)
    assert w["work_per_cycle_j"] == pytest.approx(43.0 * 1.25 / 2)
    # braking: the positive part is zero, the net work negative
    back = metrics.aid_work(_record([-10, 0, 0, 0, 0, 0], [2, 0, 0, 0, 0, 0], t), meta)
    assert back["work_j"] == pytest.approx(-40.0) and back["positive_work_j"] == 0.0
    # a forward push along the model's forward axis
    fwd = metrics.aid_work(_record([0, -7, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], t), meta)
    assert fwd["forward_mean_n"] == pytest.approx(7.0) and fwd["power_mean_w"] == 0.0


def test_support_cost_is_zero_without_aid_and_grows_with_it():
    t = np.linspace(0, 1, 11)
    meta = {"body_weight_n": BW}
    assert metrics.support_cost(_record([0] * 6, [0] * 6, t), meta) == 0.0
    assert metrics.support_cost(_record([3, 4, 0, 0, 0, 2], [0] * 6, t), meta) == pytest.approx(5 + 2)


class KnownPush(Controller):
    """A 'human controller' that holds the muscles at rest and applies a known world force to the
    root (as an aid, through qfrc_applied), and integrates its exact work step by step."""
    role, name = "human", "known_push"

    def __init__(self, force):
        self.force = np.asarray(force, float)
        self.work = 0.0

    def reset(self, ctx, data, t0):
        root = ctx.model.joint(ctx.human.root_joint)
        self._d, self._b = int(root.dofadr[0]), int(root.bodyid[0])
        self._x = None

    def __call__(self, ctx, data, t):
        x = data.xpos[self._b].copy()
        if self._x is not None:
            self.work += float(self.force @ (x - self._x))     # the force acted over the last step
        self._x = x
        data.ctrl[ctx.human_actuators] = 0.0
        data.qfrc_applied[self._d:self._d + 3] += self.force

    def aid(self):
        return np.r_[self.force, 0.0, 0.0, 0.0]


@pytest.mark.slow
def test_reported_work_equals_force_times_displacement():
    """myolegs, 150 N forward and 100 N up on the root for 0.4 s: the work the metrics report from
    the record (every 5th step, trapezoid rule) equals the force times the root's displacement."""
    comp = Composition(registry.create("humans", "myolegs"), None, None,
                       reference=registry.create("tasks", "walk").references(
                           registry.create("humans", "myolegs"), {"trials": 1})[0])
    fwd = comp.geometry.forward
    force = 150.0 * fwd + np.array([0, 0, 100.0])
    ctrl = KnownPush(force)
    record, meta = rollout(comp, ctrl, None, 0.4, stop_on_fall=False)
    w = metrics.aid_work(record, meta)
    assert abs(ctrl.work) > 5.0                              # the body really moved under the force
    assert w["work_j"] == pytest.approx(ctrl.work, rel=0.03, abs=0.05)
    assert w["forward_mean_n"] == pytest.approx(150.0)
    assert np.allclose(record["aid"][:, :3], force)
    s = metrics.summarize(record, meta)
    assert s["aid_work_j"] == pytest.approx(w["work_j"]) and s["aid_forward_mean_n"] == pytest.approx(150.0)


def test_human_centric_has_a_support_term():
    obj = registry.create("objectives", "human_centric")
    t = np.linspace(0, 1, 11)
    meta = {"body_weight_n": BW, "human_joints": [], "muscles": [], "strap_groups": []}
    rec = {**_record([30, 0, 40, 0, 0, 0], [1, 0, 0, 0, 0, 0], t), "muscle_force": np.ones((11, 1))}
    terms = obj.terms(rec, meta)
    assert terms["C_support"] == pytest.approx(50.0) and terms["aid_force_rms_bw"] == pytest.approx(50 / BW)
    assert terms["aid_power_mean_w"] == pytest.approx(30.0)
    base = dict(terms)
    # twice the support at the same everything else costs one more (its weight, 1 by default)
    more = obj.terms({**rec, "aid": rec["aid"] * 2}, meta)
    assert obj.total(more, base) - obj.total(terms, base) == pytest.approx(1.0)
    assert "C_support" in obj.term_info() and "aid_power_mean_w" in obj.diagnostic_info()
    with pytest.raises(Exception, match="3 or 4"):
        registry.create("objectives", "human_centric", weights=(1, 1))


def test_metabolic_term_is_recorded_and_weighted_on_request():
    """C_metabolic is always a term (NaN without muscle states); metabolic_weight puts it in the total."""
    base = {"C_kinematic": 0.2, "C_effort": 100.0, "C_interaction": 50.0, "C_support": 10.0, "C_metabolic": 3.0}
    off = registry.create("objectives", "human_centric")
    on = registry.create("objectives", "human_centric", weights=(1, 0, 1, 1), metabolic_weight=2.0)
    worse = {**base, "C_metabolic": 4.5}
    assert off.total(worse, base) == pytest.approx(off.total(base, base))
    assert on.total(worse, base) - on.total(base, base) == pytest.approx(2.0 * 0.5)
    assert on.total({**base, "C_effort": 200.0}, base) == pytest.approx(on.total(base, base))  # effort off
    with pytest.raises(Exception, match="unknown metabolic model"):
        registry.create("objectives", "human_centric", metabolic_model="nope")


def test_interaction_reads_the_peak_or_every_cuff():
    """interaction="peak": the largest strap force anywhere; "cuff_mean": each cuff's peak, averaged
    over cuffs (a cuff far below the largest one still counts)."""
    t = np.linspace(0, 1, 11)
    tension = np.zeros((11, 3))
    tension[5, 0], tension[2, 1], tension[7, 2] = 40.0, 10.0, 4.0     # cuff a: straps 0 and 1, cuff b: strap 2
    meta = {"body_weight_n": BW, "human_joints": [], "muscles": [], "strap_groups": ["a", "a", "b"]}
    rec = {**_record([0] * 6, [0] * 6, t), "muscle_force": np.ones((11, 1)), "strap_tension": tension}
    peak = registry.create("objectives", "human_centric").terms(rec, meta)["C_interaction"]
    mean = registry.create("objectives", "human_centric", interaction="cuff_mean")
    assert peak == pytest.approx(40.0) and mean.terms(rec, meta)["C_interaction"] == pytest.approx(22.0)
    assert "each cuff" in mean.term_info()["C_interaction"][0]
    with pytest.raises(Exception, match="interaction must be one of"):
        registry.create("objectives", "human_centric", interaction="sum")
