"""studies/reflex_rails.py: the rails hold the pelvis on the reference's path, and a limp body
hung from them in the air weighs on them its own weight."""
import sys

from conftest import ROOT, load_study

sys.path.insert(0, str(ROOT / "studies"))           # the studies import their shared helpers


def test_rails_carry_a_limp_body_in_the_air_and_hold_it_on_the_reference_path():
    mod = load_study("reflex_rails")
    s = mod._setup("start", 1)
    row = mod.walk(s, 0, 1.2, lift=0.3, limp=True)
    assert abs(row["rails_mean_up_bw"] - 1.0) < 0.05           # the whole weight, nothing on the ground
    assert row["pelvis_error_rms_m"] < 0.05
    walking = mod.walk(s, 0, 1.2)                               # the reflexes on the ground: legs carry some
    assert walking["rails_mean_up_bw"] < 0.9
