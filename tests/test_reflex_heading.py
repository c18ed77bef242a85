"""studies/reflex_heading.py: the heading the planar aid holds reads as held, and the foot-slip
measure follows loaded contacts and stays within the friction cone."""
import sys

from conftest import ROOT, load_study

sys.path.insert(0, str(ROOT / "studies"))           # the studies import their shared helpers


def test_heading_under_the_planar_aid_stays_near_the_start_and_hips_within_their_range():
    mod = load_study("reflex_heading")
    row, = mod.heading("start", {}, 0.8, 1, planar=1.0)
    assert abs(row["peak_turn_deg"]) < 5.0                  # the aid's heading spring: 400 N m/rad
    for side in ("r", "l"):
        lo, hi = row[f"hip_rotation_{side}_deg"]
        assert -42.0 < lo <= hi < 42.0                        # myolegs' hip rotation range: +-40 deg


def test_slip_follows_loaded_contacts_within_the_friction_cone():
    mod = load_study("reflex_heading")
    row, = mod.slip("start", {}, 0.6, 1, planar=1.0)
    assert row["loaded_contacts"] > 100
    s = row["all_slip_mm_s"]
    assert 0 <= s["median"] <= s["p90"]
    assert 0 < row["all_friction_used_median"] <= 2 ** 0.5   # a pyramidal cone's corner at most


def test_margin_of_stability_is_the_ankle_outside_the_extrapolated_centre_of_mass():
    """Hof's margin: a right ankle 0.10 m right of a centre of mass moving right at 0.32 m/s with
    omega0 3.2/s lies 0.10 - 0.10 = 0 outside; moving left it has 0.20 m; mirrored for a left foot."""
    import numpy as np
    mod = load_study("reflex_heading")
    right = np.array([0.0, -1.0])                        # the pelvis' rightward axis: -y
    com, ankle_r, ankle_l = np.zeros(3), np.array([0.0, -0.10, 0.0]), np.array([0.0, 0.10, 0.0])
    v_right = np.array([0.0, -0.32, 0.0])
    assert abs(mod.margin_of_stability(com, v_right, ankle_r, right, 3.2, 0)) < 1e-12
    assert abs(mod.margin_of_stability(com, -v_right, ankle_r, right, 3.2, 0) - 0.20) < 1e-12
    assert abs(mod.margin_of_stability(com, -v_right, ankle_l, right, 3.2, 1)) < 1e-12
    assert abs(mod.margin_of_stability(com, v_right, ankle_l, right, 3.2, 1) - 0.20) < 1e-12


def test_lateral_margins_under_the_planar_aid_are_outside_and_steps_plausibly_wide():
    mod = load_study("reflex_heading")
    row, = mod.lateral("start", {}, 1.5, 1, planar=1.0)
    assert row["steps"] >= 2
    assert row["margin_cm_min"] > -5.0                 # the aid's sideways spring holds the pelvis
    assert 5.0 < row["step_width_cm_median"] < 40.0    # myolegs' hips are 17 cm apart
