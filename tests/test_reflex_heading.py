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
