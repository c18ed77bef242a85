"""Muscle metabolic energy models (codesign.analysis.metabolics): basal-only at rest, hand-computed
Umberger 2010 / Umberger 2003 / Bhargava 2004 values for an isolated muscle, the mass formula, MuJoCo's
muscle curves, bad input, and a real walking episode."""
import math

import numpy as np
import pytest

from codesign.analysis import metabolics as mb
from codesign.errors import CodesignError

# one muscle: range (0.75, 1.05), F0 1000 N, lmin 0.5, lmax 1.6, vmax 10 L0/s, fpmax 1.3, fvmax 1.2;
# lengthrange 0.25..0.31 m -> L0 = 0.06 / 0.3 = 0.2 m, LT = 0.25 - 0.75 * 0.2 = 0.1 m
GAIN = [0.75, 1.05, 1000.0, 1.0, 0.5, 1.6, 10.0, 1.3, 1.2]
LR = [0.25, 0.31]
L0, LT, F0 = 0.2, 0.1, 1000.0
BODY_KG = 70.0
MASS = F0 / 0.25e6 * 1059.7 * L0          # 0.84776 kg


def one_muscle(act, exc, lnorm, vel, force=None, name="soleus_r", n=5):
    rec = {"t": np.arange(n) * 0.01,
           "act": np.full((n, 1), act), "excitation": np.full((n, 1), exc),
           "muscle_length": np.full((n, 1), LT + lnorm * L0), "muscle_velocity": np.full((n, 1), vel)}
    if force is not None:
        rec["muscle_force"] = np.full((n, 1), force)
    meta = {"muscles": [name], "muscle_gainprm": [GAIN], "muscle_lengthrange": [LR],
            "muscle_acc0": [1.0], "body_weight_n": BODY_KG * 9.81}
    return rec, meta


def test_parameters_and_mass_formula():
    _, meta = one_muscle(0, 0, 1, 0)
    p = mb.muscle_parameters(meta)
    assert p["L0"][0] == pytest.approx(L0) and p["LT"][0] == pytest.approx(LT)
    assert p["F0"][0] == F0
    assert p["mass"][0] == pytest.approx(MASS) == pytest.approx(0.84776)
    assert mb.muscle_parameters(meta, specific_tension=0.5e6)["mass"][0] == pytest.approx(MASS / 2)
    assert mb.muscle_parameters(meta, muscle_mass={"soleus_r": 0.3})["mass"][0] == 0.3
    # force < 0 in a model's gainprm: F0 = scale / acc0 (MuJoCo's rule)
    meta2 = dict(meta, muscle_gainprm=[[*GAIN[:2], -1.0, 200.0, *GAIN[4:]]], muscle_acc0=[0.5])
    assert mb.muscle_parameters(meta2)["F0"][0] == pytest.approx(400.0)
    # fibre types by name: table, default, overrides
    assert p["slow_twitch"][0] == 0.803
    assert mb.slow_twitch_ratio("tibant_l") == 0.70 and mb.slow_twitch_ratio("vaslat_r") == 0.455
    assert mb.slow_twitch_ratio("sart_r") == 0.5 and mb.slow_twitch_ratio("biceps_brachii") == 0.5
    assert mb.slow_twitch_ratio("soleus_r", {"soleus": 0.9}) == 0.9


def test_a_humans_anatomical_masses_come_first_and_can_be_turned_off():
    """``muscle_mass_kg`` in the meta (the human's anatomy) replaces the formula where it is finite;
    ``human_masses=False`` is the formula again; an explicit ``muscle_mass`` overrides both."""
    _, meta = one_muscle(0, 0, 1, 0)
    given = dict(meta, muscle_mass_kg=[0.4])
    p = mb.muscle_parameters(given)
    assert p["mass"][0] == 0.4 and p["mass_from_human"][0]
    p = mb.muscle_parameters(given, human_masses=False)
    assert p["mass"][0] == pytest.approx(MASS) and not p["mass_from_human"][0]
    assert mb.muscle_parameters(dict(meta, muscle_mass_kg=[float("nan")]))["mass"][0] == pytest.approx(MASS)
    p = mb.muscle_parameters(given, muscle_mass={"soleus_r": 0.3})
    assert p["mass"][0] == 0.3 and not p["mass_from_human"][0]
    # the heat terms scale with the mass: at rest-free activation the muscle's rate halves with it
    rec, _ = one_muscle(0.5, 0.5, 1, 0)
    full = mb.metabolic_rate(rec, dict(meta, muscle_mass_kg=[0.8]))["mean_w"]["activation_maintenance"]
    half = mb.metabolic_rate(rec, dict(meta, muscle_mass_kg=[0.4]))["mean_w"]["activation_maintenance"]
    assert half == pytest.approx(full / 2)
    assert mb.metabolic_rate(rec, dict(meta, muscle_mass_kg=[0.4]), human_masses=False)["muscle_mass_kg"][0] \
        == pytest.approx(MASS)


def test_mujoco_curves_match_mujoco():
    import mujoco
    prm = np.array(GAIN, float)
    lr = np.array(LR, float)
    rng = np.random.default_rng(1)
    for _ in range(200):
        L, V = rng.uniform(0.0, 2.0), rng.uniform(-1.2, 0.5)
        length, vel = LT + L * L0, V * L0 * GAIN[6]
        gain = -mujoco.mju_muscleGain(length, vel, lr, 1.0, prm)
        bias = -mujoco.mju_muscleBias(length, lr, 1.0, prm)
        assert F0 * mb.mujoco_fl(L, 0.5, 1.6) * mb.mujoco_fv(V, 1.2) == pytest.approx(gain, abs=1e-9)
        assert F0 * mb.mujoco_fp(L, 1.6, 1.3) == pytest.approx(bias, abs=1e-9)
    # act = 1, optimal length, zero velocity: the force is F0
    assert -mujoco.mju_muscleGain(LT + L0, 0.0, lr, 1.0, prm) == pytest.approx(F0)


@pytest.mark.parametrize("model", sorted(mb.MODELS))
def test_rest_gives_only_basal(model):
    rec, meta = one_muscle(0.0, 0.0, 1.0, 0.0, force=0.0)
    r = mb.metabolic_rate(rec, meta, model)
    assert np.allclose(r["rate_w"]["total"], 1.2 * BODY_KG)
    assert r["mean_w_per_kg"]["basal"] == pytest.approx(1.2)
    assert r["mean_w_per_kg"]["total"] == pytest.approx(1.2)
    for c in (*mb.COMPONENTS, "net", "muscles"):
        assert r["mean_w"][c] == 0.0
    # OpenSim's floor applies to a silent muscle too: 1 W/kg of muscle on top of basal
    r = mb.metabolic_rate(rec, meta, model, min_heat_rate="always")
    assert r["mean_w"]["total"] == pytest.approx(1.2 * BODY_KG + 1.0 * MASS)


def test_umberger2010_concentric_matches_formula():
    """Umberger (2010) / OpenSim Umberger2010MuscleMetabolicsProbe, shortening at 2 L0/s, L < L0."""
    act, exc, vel, force = 0.6, 0.8, -0.4, 300.0         # vn = -2 L0/s; passive force 0 at L = 0.95
    rec, meta = one_muscle(act, exc, 0.95, vel, force=force)
    r = mb.metabolic_rate(rec, meta, "umberger2010", recruitment=False)
    fst = 0.803
    A = exc                                                # exc > act
    am = 1.5 * A ** 0.6 * (128 * (1 - fst) + 25)          # W/kg
    a_st, a_ft = 100 / (10 / 2.5), 153 / 10
    sl = 1.5 * A ** 2 * (min(a_st * 2.0, 100) * fst + a_ft * 2.0 * (1 - fst))
    w = force * 0.4 / MASS
    assert r["mean_w"]["activation_maintenance"] == pytest.approx(am * MASS)
    assert r["mean_w"]["shortening_lengthening"] == pytest.approx(sl * MASS)
    assert r["mean_w"]["mechanical_work"] == pytest.approx(w * MASS)
    assert r["mean_w"]["min_heat_clamp"] == 0.0
    assert r["mean_w"]["total"] == pytest.approx(1.2 * BODY_KG + (am + sl + w) * MASS)
    assert r["mean_w"]["total"] == pytest.approx(297.43688, rel=1e-6)   # 84 basal + 55.855 + 37.582 + 120
    assert r["per_muscle_mean_w"]["soleus_r"] == pytest.approx((am + sl + w) * MASS)
    assert mb.metabolic_cost(rec, meta, recruitment=False) == pytest.approx((am + sl + w) * MASS / BODY_KG)

    # OpenSim's default: Bhargava's orderly recruitment sets the slow-twitch share from the excitation
    us = fst * math.sin(math.pi / 2 * exc)
    uf = (1 - fst) * (1 - math.cos(math.pi / 2 * exc))
    f = us / (us + uf)
    r = mb.metabolic_rate(rec, meta, "umberger2010")
    am_rec = 1.5 * A ** 0.6 * (128 * (1 - f) + 25)
    assert r["mean_w"]["activation_maintenance"] == pytest.approx(am_rec * MASS)

    # on the descending limb (L > L0) the heat rates are scaled by the active force-length factor
    rec, meta = one_muscle(act, exc, 1.2, vel, force=force)
    r = mb.metabolic_rate(rec, meta, "umberger2010", recruitment=False)
    fl = float(mb.mujoco_fl(1.2, 0.5, 1.6))
    fpass = F0 * float(mb.mujoco_fp(1.2, 1.6, 1.3))
    h = 128 * (1 - fst) + 25
    am_desc = 1.5 * A ** 0.6 * (0.4 * h + 0.6 * h * fl)
    assert r["mean_w"]["activation_maintenance"] == pytest.approx(am_desc * MASS)
    assert r["mean_w"]["shortening_lengthening"] == pytest.approx(sl * fl * MASS)
    assert r["mean_w"]["mechanical_work"] == pytest.approx(max(force - fpass, 0) * 0.4)


def test_lengthening_umberger2010_vs_2003():
    act, exc, vel, force = 0.5, 0.3, 0.2, 400.0           # vn = +1 L0/s, A = (u + a) / 2 = 0.4
    rec, meta = one_muscle(act, exc, 0.9, vel, force=force)
    A = 0.4
    r10 = mb.metabolic_rate(rec, meta, "umberger2010", recruitment=False)
    r03 = mb.metabolic_rate(rec, meta, "umberger2003", recruitment=False)
    assert r10["mean_w"]["mechanical_work"] == 0.0                       # negative work excluded
    assert r10["mean_w"]["shortening_lengthening"] == pytest.approx(1.5 * A * 0.3 * 25 * 1.0 * MASS)
    assert r03["mean_w"]["mechanical_work"] == pytest.approx(-force * vel)  # negative work counted
    assert r03["mean_w"]["shortening_lengthening"] == pytest.approx(1.5 * A * 4.0 * 25 * 1.0 * MASS)


def test_bhargava2004_concentric_matches_formula():
    act, exc, vel, force = 0.6, 0.8, -0.4, 300.0
    rec, meta = one_muscle(act, exc, 0.95, vel, force=force, name="vaslat_r")
    r = mb.metabolic_rate(rec, meta, "bhargava2004")
    fst = 0.455
    us = fst * math.sin(math.pi / 2 * exc)
    uf = (1 - fst) * (1 - math.cos(math.pi / 2 * exc))
    g = 0.5 + (0.95 - 0.5) / 0.5 * 0.5                     # OpenSim's piecewise-linear curve at 0.95
    adot = MASS * (40 * us + 133 * uf)
    mdot = MASS * g * (74 * us + 111 * uf)
    sdot = 0.25 * force * 0.4
    wdot = force * 0.4
    assert r["mean_w"]["activation"] == pytest.approx(adot)
    assert r["mean_w"]["maintenance"] == pytest.approx(mdot)
    assert r["mean_w"]["shortening_lengthening"] == pytest.approx(sdot)
    assert r["mean_w"]["mechanical_work"] == pytest.approx(wdot)
    assert r["mean_w"]["total"] == pytest.approx(1.2 * BODY_KG + adot + mdot + sdot + wdot)


def test_min_heat_and_nonnegative_power():
    # barely active muscle, lengthening fast with negative work (umberger2003): total power >= 0
    rec, meta = one_muscle(0.01, 0.01, 1.0, 1.0, force=300.0)
    r = mb.metabolic_rate(rec, meta, "umberger2003")
    per = r["per_muscle_mean_w"]["soleus_r"]
    assert per >= 0.0
    r = mb.metabolic_rate(rec, meta, "umberger2003", forbid_negative_total_power=False)
    assert r["per_muscle_mean_w"]["soleus_r"] < 0.0
    # weakly active and still: heat lifted to 1 W/kg of muscle
    rec, meta = one_muscle(1e-6, 1e-6, 1.0, 0.0, force=0.0)
    r = mb.metabolic_rate(rec, meta, "umberger2010")
    assert r["per_muscle_mean_w"]["soleus_r"] == pytest.approx(1.0 * MASS)
    off = mb.metabolic_rate(rec, meta, "umberger2010", min_heat_rate="off")
    assert off["mean_w"]["min_heat_clamp"] == 0


def test_speed_and_cost_of_transport():
    rec, meta = one_muscle(0.3, 0.3, 1.0, -0.1, force=200.0, n=101)
    rec["root_pos"] = np.c_[1.2 * rec["t"], np.zeros(101), np.ones(101)]
    meta["forward"] = [1.0, 0.0, 0.0]
    r = mb.metabolic_rate(rec, meta)
    assert r["speed_m_s"] == pytest.approx(1.2)
    assert r["net_cost_of_transport"] == pytest.approx(r["mean_w_per_kg"]["net"] / 1.2)
    assert mb.metabolic_cost(rec, meta, per="distance") == pytest.approx(r["net_cost_of_transport"])


def test_bad_input_is_one_line_error():
    rec, meta = one_muscle(0.1, 0.1, 1.0, 0.0)
    with pytest.raises(CodesignError) as e:
        mb.metabolic_rate(rec, meta, "margaria1968")
    msg = str(e.value)
    assert "\n" not in msg and "margaria1968" in msg
    assert all(k in msg for k in mb.MODELS)
    with pytest.raises(CodesignError, match="no option"):
        mb.metabolic_rate(rec, meta, "bhargava2004", aerobic_factor=1.0)
    with pytest.raises(CodesignError, match="per must be"):
        mb.metabolic_cost(rec, meta, per="stride")
    with pytest.raises(CodesignError, match="lacks"):
        mb.metabolic_rate({"t": rec["t"], "act": rec["act"]}, meta)
    with pytest.raises(CodesignError, match="min_heat_rate"):
        mb.metabolic_rate(rec, meta, min_heat_rate="sometimes")


@pytest.mark.slow
def test_walking_episode_rate_finite_and_positive():
    from codesign.sim.rollout import rollout
    from codesign.sim.setup import Setup
    from codesign.sim.spec import SetupSpec
    s = Setup(SetupSpec(human="myolegs", device=None))
    s.use_reference(0)
    rec, meta = rollout(s.comp, s.human_ctrl, None, 0.6)
    assert not meta["diverged"]
    for model in mb.MODELS:
        r = mb.metabolic_rate(rec, meta, model, warmup=0.2)
        w = r["mean_w_per_kg"]
        assert np.isfinite(r["rate_w"]["total"]).all()
        assert w["net"] > 0 and w["total"] > w["basal"] == pytest.approx(1.2)
        assert w["net"] == pytest.approx(sum(w[c] for c in mb.COMPONENTS))
        assert len(r["per_muscle_mean_w"]) == 80 and min(r["per_muscle_mean_w"].values()) >= 0
        assert r["muscle_mass_from_human"].all()        # myolegs' 80 leg muscles: Rajagopal's anatomy
    c = mb.metabolic_cost(rec, meta, warmup=0.2)
    assert np.isfinite(c) and c > 0
