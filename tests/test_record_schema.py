"""The episode record keeps to its declared schema (codesign/sim/record.py): every key rollout writes
is declared (or a controller's extra), every "always" key is there, and the shapes agree with the
meta's column names."""
import numpy as np

from codesign.sim.record import RECORD, declared
from codesign.sim.rollout import rollout
from codesign.sim.setup import Setup, SetupSpec


def test_rollout_writes_exactly_the_declared_keys():
    s = Setup(SetupSpec(human="myolegs", device="openexo", interface="straps", task="walk",
                        human_controller="tracking", task_options={"trials": 1}))
    rec, meta = rollout(s.comp, s.human_ctrl, s.device_ctrl, 0.05, record_every=5)
    undeclared = [k for k in rec if not declared(k)]
    assert not undeclared, undeclared
    always = [k for k, (_, _, _, when) in RECORD.items() if when == "always"]
    assert set(always) <= set(rec), set(always) - set(rec)
    assert {"device_q", "axis_human", "strap_tension", "ref_q"} <= set(rec)     # a worn device, a reference
    T = len(rec["t"])
    J, M, P = len(meta["human_joints"]), len(meta["muscles"]), len(meta["pairs"])
    K = len(meta["load_joints"])
    expect = {"human_q": (T, J), "act": (T, M), "muscle_force": (T, M), "grf": (T, 2, 3), "aid": (T, 6),
              "joint_load": (T, K, 6), "device_q": (T, P), "axis_human": (T, P, 3),
              "strap_tension": (T, len(meta["strap_groups"])), "limit_torque": (T, J)}
    for k, shape in expect.items():
        assert np.shape(rec[k]) == shape, (k, np.shape(rec[k]), shape)
    # every declared shape names T first
    assert all(shape.startswith("(T") for shape, *_ in RECORD.values())
