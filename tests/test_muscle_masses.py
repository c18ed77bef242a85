"""myo_sim humans' leg muscle masses from their anatomy (Rajagopal et al. 2016: peak force from MRI
volume at 0.6 MPa; data/rajagopal2016_muscles.json): the formula per muscle, a leg muscle mass in
people's range, scaling with the body, and what the episode meta carries to the energy model."""
import pytest

from codesign import registry

#: Janssen et al. 2000 (J Appl Physiol 89:81, MRI of 468 adults): skeletal muscle is about 38 % of a
#: man's body mass and 31 % of a woman's, and about 55 % of it lies in the lower body, so the lower
#: body's muscle is about 17-21 % of body mass; the legs alone somewhat less
LEG_MUSCLE_SHARE = (0.13, 0.22)


def _human(**opts):
    h = registry.create("humans", "myolegs", **opts)
    return h, h.build_spec().compile()


def test_each_leg_muscle_is_its_force_times_rajagopals_fibre_length_over_0_6_mpa():
    h, m = _human()
    masses = h.muscle_masses(m)
    assert len(masses) == 80
    table, tension = __import__("codesign_myosim.human", fromlist=["x"]).rajagopal_muscles()
    assert tension == 0.6e6 and len(table) == 40
    f0 = float(m.actuator("vaslat_r").gainprm[2])
    assert masses["vaslat_r"] == pytest.approx(f0 * 0.0994 / 0.6e6 * 1059.7, rel=1e-3)   # L_opt 9.94 cm
    assert masses["vaslat_l"] == pytest.approx(masses["vaslat_r"], rel=0.05)


def test_the_legs_muscle_mass_is_in_peoples_range_and_the_old_formula_was_not():
    from codesign.api import muscle_fibres
    h, m = _human()
    body = float(m.body_subtreemass[0])
    legs = sum(h.muscle_masses(m).values())
    assert LEG_MUSCLE_SHARE[0] < legs / body < LEG_MUSCLE_SHARE[1]                  # 14.4 kg of 75 kg
    muscles = [i for i in range(m.nu) if m.actuator(i).name in h.muscle_masses(m)]
    formula = float(muscle_fibres(m, muscles)["mass"].sum())                           # 0.25 MPa, MuJoCo L0
    assert formula / body > 0.5                                                       # 44.7 kg: not a person's


def test_masses_scale_with_the_body_as_force_times_length():
    h0, m0 = _human()
    h1, m1 = _human(height_m=1.60, mass_kg=58)
    f = h1.factors
    ratio = sum(h1.muscle_masses(m1).values()) / sum(h0.muscle_masses(m0).values())
    assert ratio == pytest.approx(f.mass ** (2 / 3) * f.length, rel=1e-6)


def test_the_episode_meta_carries_the_masses_and_other_humans_keep_the_formula():
    from codesign.sim.rollout import muscle_meta
    h, m = _human()
    ids = list(range(m.nu))
    meta = muscle_meta(m, ids, h.muscle_masses(m))
    assert len(meta["muscle_mass_kg"]) == len(ids)
    assert meta["muscle_mass_kg"][ids.index(m.actuator("soleus_r").id)] == pytest.approx(h.muscle_masses(m)["soleus_r"])
    assert "muscle_mass_kg" not in muscle_meta(m, ids, {})


def test_the_full_body_weighs_its_legs_by_anatomy_and_nothing_else():
    h = registry.create("humans", "myofullbody")
    m = h.build_spec().compile()
    masses = h.muscle_masses(m)
    legs, _ = _human()
    assert set(masses) == set(legs.muscle_masses(legs.build_spec().compile()))   # the same 80 leg muscles
    assert m.nu > 400                                                           # its trunk and arms: the formula
