"""The walk task's ``ground`` option: a step or a slope ahead (codesign.interfaces.Ground), laid as
static boxes with the floor's contact properties, and the fall test measured from the floor below."""
import math
import warnings

import mujoco
import numpy as np
import pytest

from codesign.humankit import fallen
from codesign.interfaces import CodesignError, Ground
from codesign.sim.setup import Setup, SetupSpec

warnings.filterwarnings("ignore")


def _setup(ground):
    return Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                           task_options={"trials": 1, "ground": ground}))


def _floor_below(m, d, point):
    """Height of the first static (world) geom straight below ``point`` (mj_ray; 1 m to the side of the body)."""
    gid = np.zeros(1, np.int32)
    dist = mujoco.mj_ray(m, d, point, np.array([0.0, 0.0, -1.0]), None, 1, -1, gid)
    assert gid[0] >= 0 and m.geom_bodyid[gid[0]] == 0
    return point[2] - dist


@pytest.mark.parametrize("ground", [{"at_m": 2.0, "step_m": -0.05}, {"at_m": 1.5, "step_m": 0.03, "slope_deg": 5},
                                    {"at_m": 1.0, "slope_deg": -4}])
def test_the_floor_is_where_the_option_puts_it(ground):
    s = _setup(ground)
    m = s.comp.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    g, f = Ground(**ground), s.comp.geometry.forward
    lateral = np.cross([0.0, 0.0, 1.0], f)
    for dist in (-3.0, 0.5, g.at_m - 0.01, g.at_m + 0.01, g.at_m + 2.0, 20.0):
        for side in (-1.0, 1.0):
            p = f * dist + 1.0 * side * lateral + np.array([0.0, 0.0, 3.0])
            want = 0.0 if dist < g.at_m else g.step_m + (dist - g.at_m) * math.tan(math.radians(g.slope_deg))
            assert _floor_below(m, d, p) == pytest.approx(want, abs=1e-6), (dist, side)
            assert s.comp.ctx.ground_height(p[0], p[1]) == pytest.approx(want, abs=1e-9)
    names = {m.geom(i).name for i in range(m.ngeom) if m.geom_bodyid[i] == 0}
    assert {"ground_flat", "ground_ahead"} <= names and "floor" not in names


def test_feet_stand_on_the_step_and_the_fall_test_measures_from_the_floor_below():
    """The standing body moved 3 m ahead onto a 30 cm step down (lowered with it) touches the step's
    box and has not fallen, although its pelvis is below the flat floor's fall height."""
    s = _setup({"at_m": 1.0, "step_m": -0.3})
    m, ctx = s.comp.model, s.comp.ctx
    d = mujoco.MjData(m)
    s.comp.reset(d)
    root = m.joint(ctx.human.root_joint).qposadr[0]
    d.qpos[root:root + 3] += s.comp.geometry.forward * 3.0 + np.array([0.0, 0.0, -0.3])
    mujoco.mj_forward(m, d)
    ahead = m.geom("ground_ahead").id
    assert any(ahead in (c.geom1, c.geom2) for c in d.contact[:d.ncon])
    assert not fallen(ctx, d)
    flat = _setup(None)
    d2 = mujoco.MjData(flat.comp.model)
    flat.comp.reset(d2)
    d2.qpos[root + 2] -= 0.4
    mujoco.mj_forward(flat.comp.model, d2)
    assert fallen(flat.comp.ctx, d2)       # the same height over the flat floor is a fall


def test_an_empty_ground_lays_the_flat_box_floor_and_none_keeps_the_plane():
    boxes, plain = _setup({}), _setup(None)
    assert boxes.comp.ctx.ground_height(3.0, -7.0) == 0.0
    assert plain.comp.ground is None and plain.comp.ctx.ground_height is None
    m = plain.comp.model
    assert [m.geom(i).name for i in range(m.ngeom) if m.geom_bodyid[i] == 0] == ["floor"]


@pytest.mark.parametrize("bad", [{"step_m": 1.0}, {"slope_deg": "steep"}, {"at_m": -1}, {"height": 0.1}, [0.1]])
def test_bad_ground_is_a_one_line_error(bad):
    with pytest.raises(CodesignError) as e:
        _setup(bad)
    assert "ground" in str(e.value) and "\n" not in str(e.value)
