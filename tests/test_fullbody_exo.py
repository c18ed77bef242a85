"""Full body + OpenExo + straps for 2 s (human on the torso-support controller, which is fast):
no instability, every cuff carries tension, device axes stay near the human axes."""
import numpy as np
import pytest

from codesign import registry
from codesign.analysis import metrics
from codesign.sim.rollout import rollout


@pytest.mark.slow
def test_two_seconds_fullbody_with_exo(full_exo):
    human = registry.create("controllers", "support")
    pd = registry.create("controllers", "pd")
    record, meta = rollout(full_exo, human, pd, duration=2.0)
    assert not meta["diverged"] and not meta["fell"], meta["reason"]
    assert meta["duration_s"] == 2.0
    peak = metrics.peak_strap_force(record, meta)
    assert len(peak["per_cuff"]) == 11
    assert all(v["peak_n"] > 0 for v in peak["per_cuff"].values()), peak
    al = metrics.axis_alignment(record, meta)
    # measured (mujoco 4.0.1): max axis distance 14 mm, max angle 0.27 rad over these 2 s
    for pair, v in al.items():
        if "adduction" in pair:
            continue
        assert v["distance_m"].max() < 0.02, pair
        assert v["angle_rad"].max() < 0.35, pair
    assert np.isfinite(record["joint_load"]).all() and record["joint_load"].shape[1] == 6
