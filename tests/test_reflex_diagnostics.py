"""studies/reflex_diagnostics.py: its walks are the engine's episodes (the same physics step, the
applied forces cleared each step, so a fitting aid acts as it acted in the fit), and ``steps``
reports touch-downs of alternating legs with their speeds and the cadence."""

import sys

import mujoco
import numpy as np

from conftest import ROOT, load_study
from codesign.sim.rollout import rollout

sys.path.insert(0, str(ROOT / "studies"))           # the studies import their shared helpers


def _walk(mod, m, ctx, c, d, s, n, clear=True):
    s.comp.reset(d, s.references[0].pose(0.0))
    c.reset(ctx, d, 0.0)
    for k in range(n):
        if clear:
            mod._tick(m, ctx, c, d, k * m.opt.timestep)
        else:
            c(ctx, d, k * m.opt.timestep)
            mujoco.mj_step(m, d)
    return d.qpos.copy()


def test_a_diagnostic_walk_with_the_planar_aid_is_the_engines_episode_bit_for_bit():
    mod = load_study("reflex_diagnostics")
    s, m, ctx, c, d = mod._walker("start", {}, 1, planar=1.0)
    s.use_reference(0)
    n = 150                                        # 0.3 s, while the aid holds the swaying start
    record, _ = rollout(s.comp, c, None, n * m.opt.timestep, record_every=n)
    q = _walk(mod, m, ctx, c, d, s, n)
    assert np.abs(d.xfrc_applied).max() > 0.0      # the aid acted on this walk
    assert np.array_equal(d.xpos[m.body(ctx.human.segment_map["pelvis"]).id], record["root_pos"][-1])
    # without the clearing the aid's forces pile up step on step: another walk
    assert not np.array_equal(_walk(mod, m, ctx, c, d, s, n, clear=False), q)


def test_steps_reports_touch_downs_of_alternating_legs_with_speed_and_cadence():
    mod = load_study("reflex_diagnostics")
    row = mod.steps("start", {}, 1.5, 1)[0]
    legs = [r[1] for r in row["table"]]
    assert row["steps"] == len(legs) >= 2 and set(legs) == {"R", "L"}
    assert all(a != b for a, b in zip(legs, legs[1:]))       # bounces are counted apart
    assert abs(row["cadence_per_min"] - 60.0 * row["steps"] / row["walked_s"]) <= 1.0   # walked_s is rounded
    assert all(0.0 <= r[3] < 5.0 for r in row["table"])
