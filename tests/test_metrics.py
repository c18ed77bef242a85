"""Known-answer tests for codesign.metrics on small synthetic records."""
import json

import numpy as np
import pytest
from scipy.optimize import minimize

from codesign.analysis import metrics as M


def make_record(T=201, dt=0.01, J=3, P=2, Mu=4, S=3, K=2, seed=0):
    """A small synthetic episode record + meta with the documented keys and shapes."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) * dt
    rec = {
        "t": t,
        "human_q": rng.normal(size=(T, J)) * 0.01, "human_qd": np.zeros((T, J)),
        "ref_q": np.zeros((T, J)), "ref_qd": np.zeros((T, J)),
        "device_q": np.zeros((T, P)), "device_qd": np.ones((T, P)),
        "device_torque": np.ones((T, P)),
        "axis_human": np.tile([0.0, 1.0, 0.0], (T, P, 1)),
        "anchor_human": np.zeros((T, P, 3)),
        "axis_device": np.tile([0.0, 1.0, 0.0], (T, P, 1)),
        "anchor_device": np.tile([0.01, 0.0, 0.0], (T, P, 1)),
        "act": np.full((T, Mu), 0.1), "muscle_force": np.full((T, Mu), 100.0),
        "strap_tension": np.zeros((T, S)),
        "grf": np.zeros((T, 2, 3)), "aid": np.zeros((T, 6)),
        "joint_load": np.zeros((T, K, 6)), "root_pos": np.zeros((T, 3)),
    }
    meta = {
        "human_joints": ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"][:J],
        "pairs": ["hip_flexion_r", "hip_flexion_l"][:P],
        "muscles": ["glmax1_r", "glmax2_r", "soleus_r", "soleus_l"][:Mu],
        "strap_groups": ["thigh_r", "thigh_r", "belt"][:S],
        "load_joints": ["hip_r", "knee_r"][:K],
        "body_weight_n": 700.0, "dt": dt, "fell": False,
    }
    return rec, meta


# ------------------------------------------------------------ line geometry

def test_parallel_offset_lines():
    d, a = M.line_distance_angle([0, 0, 0], [1, 0, 0], [5, 0.3, 0.4], [-2, 0, 0])
    assert d == pytest.approx(0.5) and a == pytest.approx(0.0, abs=1e-12)


def test_near_parallel_is_stable():
    eps = 1e-13
    d, a = M.line_distance_angle([0, 0, 0], [1, 0, 0], [0, 0.2, 0], [1, eps, 0])
    assert d == pytest.approx(0.2, rel=1e-6) and a == pytest.approx(eps, rel=1e-3)


def test_intersecting_lines_known_angle():
    th = np.deg2rad(35.0)
    d, a = M.line_distance_angle([1, 2, 3], [1, 0, 0], [1, 2, 3], [np.cos(th), np.sin(th), 0])
    assert d == pytest.approx(0.0, abs=1e-12) and a == pytest.approx(th)
    # an obtuse crossing is the same undirected axis pair
    d, a = M.line_distance_angle([0, 0, 0], [1, 0, 0], [2, 0, 0], [-np.cos(th), np.sin(th), 0])
    assert d == pytest.approx(0.0, abs=1e-12) and a == pytest.approx(th)


def test_skew_perpendicular():
    d, a = M.line_distance_angle([0, 0, 0], [1, 0, 0], [0, 0, 1], [0, 1, 0])
    assert d == pytest.approx(1.0) and a == pytest.approx(np.pi / 2)


def test_undirected_axes():
    _, a = M.line_distance_angle([0, 0, 0], [0.3, -1, 2], [1, 1, 1], [-0.3, 1, -2])
    assert a == pytest.approx(0.0, abs=1e-12)


def test_general_skew_matches_brute_force():
    rng = np.random.default_rng(3)
    p1, d1, p2, d2 = rng.normal(size=(4, 3))
    d, a = M.line_distance_angle(p1, d1, p2, d2)
    res = minimize(lambda st: np.sum((p1 + st[0] * d1 - p2 - st[1] * d2) ** 2), [0.0, 0.0],
                   method="BFGS", options={"gtol": 1e-12})
    assert d == pytest.approx(np.sqrt(res.fun), abs=1e-6)
    c = abs(d1 @ d2) / np.linalg.norm(d1) / np.linalg.norm(d2)
    assert a == pytest.approx(np.arccos(c))


def test_vectorized_shapes_and_zero_direction():
    p = np.zeros((5, 4, 3))
    d = np.tile([0.0, 0.0, 1.0], (5, 4, 1))
    dist, ang = M.line_distance_angle(p, d, p + [1.0, 0, 0], d)
    assert dist.shape == ang.shape == (5, 4) and np.allclose(dist, 1.0)
    dist, ang = M.line_distance_angle([0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 0, 1])
    assert np.isnan(dist) and np.isnan(ang)


def test_axis_alignment_and_summary():
    rec, meta = make_record()
    al = M.axis_alignment(rec, meta)
    assert set(al) == {"hip_flexion_r", "hip_flexion_l"}
    assert al["hip_flexion_r"]["distance_m"].shape == (len(rec["t"]),)
    assert np.allclose(al["hip_flexion_l"]["distance_m"], 0.01)
    s = M.alignment_summary(al)
    assert s["types"]["hip"]["distance_mean_m"] == pytest.approx(0.01)
    assert s["pairs"]["hip_flexion_r"]["angle_max_rad"] == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------ gait events

def synthetic_contact(seed=1):
    """1.1 s strides, 62 % stance, 800 N stance with noise, touch-down bounces and swing blips."""
    dt, stride, T = 0.005, 1.1, 1340  # ends in swing
    rng = np.random.default_rng(seed)
    t = np.arange(T) * dt
    ph = ((t - 0.3) % stride) / stride
    fz = np.where(ph < 0.62, 800.0 * np.sin(np.pi * np.minimum(ph / 0.62, 1)) ** 0.3, 0.0)
    fz = fz * (t >= 0.3)
    fz += rng.normal(scale=8.0, size=T)
    strikes = np.round((0.3 + stride * np.arange(7)) / dt).astype(int)
    strikes = strikes[strikes < T]
    for s in strikes:                       # bounce: drops to zero twice just after touch-down
        fz[s + 3: s + 5] = 0.0
        fz[s + 8] = 0.0
        fz[s + 60] = 20.0                   # mid-stance dip into the hysteresis band
    for s in strikes[:-1]:                  # swing blips (scuffs) of 10-20 ms
        sw = s + int(0.8 * stride / dt)
        fz[sw: sw + 3] = 300.0
    return fz, dt, strikes


def test_heel_strikes_with_chatter():
    fz, dt, truth = synthetic_contact()
    hs = M.heel_strikes(fz, dt)
    assert len(hs) == len(truth)           # no false positives, none missed
    assert np.max(np.abs(hs - truth)) <= 1


def test_heel_strikes_explicit_threshold_and_initial_contact():
    fz, dt, truth = synthetic_contact(seed=2)
    fz[:20] = 700.0                         # already in contact at t=0: not a strike
    hs = M.heel_strikes(fz, dt, threshold=50.0)
    assert 0 not in hs and np.max(np.abs(hs - truth)) <= 1


def test_gait_cycles_from_grf_and_phase_fallback():
    fz, dt, truth = synthetic_contact()
    rec, meta = make_record(T=len(fz), dt=dt)
    rec["grf"][:, 1, 2] = fz
    cyc = M.gait_cycles(rec, meta, side="l")
    assert len(cyc) == len(truth) - 1
    assert all(abs(a - ta) <= 1 and abs(b - tb) <= 1 for (a, b), ta, tb in zip(cyc, truth, truth[1:]))
    assert M.gait_cycles(rec, meta, side="r") == []          # no right contact, no period
    cyc = M.gait_cycles(rec, meta, side="r", period=1.0)
    assert cyc[0] == (0, 200) and len(cyc) == 6                # 6.7 s record
    cyc = M.gait_cycles(rec, meta, side="r", period=1.0, t0=0.3)
    assert cyc[0] == (60, 260) and cyc[-1] == (1060, 1260)


def test_normalize_to_cycle_sine():
    dt, period = 0.01, 1.0
    t = np.arange(400) * dt
    x = np.sin(2 * np.pi * t / period)
    cycles = M.phase_cycles(t, period)
    assert cycles == [(0, 100), (100, 200), (200, 300)]
    y = M.normalize_to_cycle(x, cycles)
    assert y.shape == (3, 101)
    assert np.allclose(y, np.sin(2 * np.pi * np.linspace(0, 1, 101)), atol=1e-9)
    # non-integer cycle lengths interpolate; trailing dims are kept
    y = M.normalize_to_cycle(np.stack([x, 2 * x], 1), [(10, 87)], n=11)
    assert y.shape == (1, 11, 2)
    pos = 10 + 77 * np.linspace(0, 1, 11)
    assert np.allclose(y[0, :, 1], 2 * np.interp(pos, np.arange(400), x))
    assert M.normalize_to_cycle(x, []).shape == (0, 101)


# ------------------------------------------------------------ record metrics

def test_tracking_error():
    rec, meta = make_record()
    rec["human_q"][:] = [0.1, -0.2, 0.0]
    rec["human_q"][:50, 2] = 5.0                         # transient removed by warm-up
    te = M.tracking_error(rec, meta, warmup=0.5)
    assert te["per_joint_rms_rad"] == pytest.approx({"hip_flexion_r": 0.1, "knee_angle_r": 0.2,
                                                     "ankle_angle_r": 0.0})
    assert te["rms_rad"] == pytest.approx(0.1)
    assert set(M.tracking_error(rec, meta, joints=["knee_angle_r", "nope"])["per_joint_rms_rad"]) \
        == {"knee_angle_r"}


def test_muscle_effort_constant_force():
    rec, meta = make_record(T=201, dt=0.01, Mu=4)
    assert M.muscle_effort(rec, meta) == pytest.approx(100.0 ** 2 * 4 * 2.0)
    assert M.muscle_effort(rec, meta, warmup=0.5) == pytest.approx(100.0 ** 2 * 4 * 1.5)


def test_muscle_groups_heuristic_and_group_forces():
    rec, meta = make_record()
    assert M.muscle_groups(meta) == {"glmax_r": ["glmax1_r", "glmax2_r"], "soleus_r": ["soleus_r"],
                                     "soleus_l": ["soleus_l"]}
    assert M.muscle_groups({"muscles": ["addmagDist_l", "addmagProx_l"]}) == \
        {"addmag_l": ["addmagDist_l", "addmagProx_l"]}
    assert M.group_force_summary(rec, meta)["glmax_r"] == pytest.approx(200.0)
    meta["muscle_groups"] = {"ext": ["glmax1_r", "soleus_l"]}
    assert M.group_force_summary(rec, meta) == {"ext": pytest.approx(200.0)}


def test_peak_strap_force_per_cuff_and_curve():
    rec, meta = make_record()
    rec["strap_tension"][:, 0] = 10.0
    rec["strap_tension"][100, 1] = 50.0
    rec["strap_tension"][:, 2] = 4.0
    ps = M.peak_strap_force(rec, meta)
    assert ps["peak_n"] == 50.0
    assert ps["per_cuff"]["thigh_r"]["peak_n"] == 50.0 and ps["per_cuff"]["belt"]["peak_n"] == 4.0
    assert ps["per_cuff"]["belt"]["mean_n"] == pytest.approx(4.0)
    curve = M.strap_force_curve(rec, meta, cycles=[(0, 100), (100, 200)])
    assert curve["thigh_r"].shape == (2, 101)
    assert curve["thigh_r"][0, -1] == 50.0 and curve["thigh_r"][1, 0] == 50.0


def test_device_power_and_work():
    rec, meta = make_record(T=201, dt=0.01)
    rec["device_torque"][:, 1] = -2.0                  # absorbs 2 W
    dp = M.device_power(rec, meta)
    assert np.allclose(dp["pairs"]["hip_flexion_r"]["power_w"], 1.0)
    assert dp["pairs"]["hip_flexion_r"]["positive_work_j"] == pytest.approx(2.0)
    assert dp["pairs"]["hip_flexion_l"]["negative_work_j"] == pytest.approx(-4.0)
    assert dp["positive_work_j"] == pytest.approx(2.0) and dp["negative_work_j"] == pytest.approx(-4.0)


def test_joint_loads_summary():
    rec, meta = make_record()
    rec["joint_load"][:, 0, :3] = [0, 300, 400]        # |F| = 500 N
    rec["joint_load"][10, 0, :3] = [0, 0, 1400]
    rec["joint_load"][:, 1, 3:] = [3, 4, 0]
    s = M.joint_loads_summary(rec, meta)
    assert s["hip_r"]["force_peak_n"] == pytest.approx(1400) and s["hip_r"]["force_peak_bw"] == pytest.approx(2.0)
    assert s["knee_r"]["moment_mean_nm"] == pytest.approx(5.0)


def test_aid_summary_body_weight():
    rec, meta = make_record()
    rec["aid"][:, :3] = [0, 42, 56]                    # |F| = 70 N = 0.1 BW
    rec["aid"][::2, 3:] = [0, 0, 2.0]                  # moment 2 N m on half the samples
    rec["aid"][5, :3] = [0, 0, 140]
    a = M.aid_summary(rec, meta)
    assert a["force_peak_n"] == pytest.approx(140) and a["force_peak_bw"] == pytest.approx(0.2)
    f = np.full(201, 70.0); f[5] = 140
    assert a["force_rms_n"] == pytest.approx(np.sqrt(np.mean(f ** 2)))
    assert a["force_rms_bw"] == pytest.approx(a["force_rms_n"] / 700)
    assert a["moment_peak_nm"] == 2.0 and a["moment_rms_nm"] == pytest.approx(np.sqrt(4 * 101 / 201))


def test_over_trials():
    trials = [{"a": 1.0, "n": {"b": 2.0}, "fell": True, "c": np.array([1.0, 2.0]), "s": "x"},
              {"a": 3.0, "n": {"b": float("nan")}, "fell": False, "c": np.array([3.0, 6.0])}]
    o = M.over_trials(trials)
    assert o["a"] == {"mean": 2.0, "sd": pytest.approx(np.sqrt(2)), "n": 2}
    assert o["n/b"] == {"mean": 2.0, "sd": 0.0, "n": 1}
    assert o["fell"]["mean"] == 0.5 and "s" not in o
    assert np.allclose(o["c"]["mean"], [2, 4]) and np.allclose(o["c"]["sd"], [np.sqrt(2), np.sqrt(8)])
    with pytest.raises(ValueError):
        M.over_trials([{"c": np.zeros(2)}, {"c": np.zeros(3)}])


def test_summarize_is_flat_json():
    rec, meta = make_record()
    rec["strap_tension"][:, 2] = 4.0
    s = M.summarize(rec, meta)
    json.dumps(s, allow_nan=False)
    for k in ("joint_rms_rad", "per_joint_rms_rad/knee_angle_r", "muscle_effort", "peak_strap_force_n",
              "peak_strap_force_n/belt", "aid_force_rms_bw", "aid_force_peak_bw",
              "alignment_distance_mean_m", "alignment_distance_mean_m/hip",
              "alignment_angle_mean_rad/hip_flexion_l", "device_positive_work_j",
              "joint_load_peak_bw/hip_r"):
        assert k in s, k
    assert s["alignment_distance_mean_m/hip"] == pytest.approx(0.01)
    assert s["device_positive_work_j"] == pytest.approx(4.0)


def test_summarize_without_device():
    rec, meta = make_record(P=0, S=0)
    meta["pairs"], meta["strap_groups"] = [], []
    s = M.summarize(rec, meta)
    json.dumps(s, allow_nan=False)
    assert "device_positive_work_j" not in s and "alignment_distance_mean_m" not in s
    assert s["peak_strap_force_n"] is None


def test_reference_phase_aligns_trials_started_at_different_phases():
    from codesign.analysis.metrics import reference_phase
    t = np.arange(0, 2.2, 0.01)
    a = reference_phase({"t": t}, {"period": 1.1, "ref_phase": 0.0})
    b = reference_phase({"t": t}, {"period": 1.1, "ref_phase": 0.25})
    np.testing.assert_allclose(np.mod(b - a, 1.0), 0.25, atol=1e-9)
    assert a.min() >= 0 and a.max() < 1
