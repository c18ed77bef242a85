"""Gait figures and the gait objective on synthetic records: step length x cadence = speed, cost of
transport x speed = net metabolic rate, two GRF humps counted, the speed band and the head's
acceleration measured as defined."""
import numpy as np
import pytest

from codesign.analysis import gait
from codesign_objectives.gait import Gait, head_acceleration_rms


def _walk(speed=1.25, step_time=0.55, T=6.0, dt=0.01, bw=700.0):
    """Feet alternating stances of 0.65 s (right at 0, left half a stride later), each stance a
    double-hump vertical force of 1.1 / 1.05 BW with a 0.8 BW dip; the pelvis moving at ``speed``."""
    t = np.arange(0.0, T, dt)
    grf = np.zeros((len(t), 2, 3))
    stance = 0.65
    for k in (0, 1):
        for s0 in np.arange(0.3 + k * step_time, T, 2 * step_time):
            x = (t - s0) / stance
            on = (x >= 0) & (x < 1)
            shape = np.where(x < 0.5, np.interp(x, [0, 0.25, 0.5], [0.0, 1.1, 0.8]),
                             np.interp(x, [0.5, 0.75, 1.0], [0.8, 1.05, 0.0]))
            grf[on, k, 2] = shape[on] * bw
    root = np.stack([np.zeros_like(t), -speed * t, np.full_like(t, 0.93)], axis=1)
    rec = {"t": t, "grf": grf, "root_pos": root, "head_pos": root + [0, 0, 0.6]}
    meta = {"body_weight_n": bw, "forward": [0.0, -1.0, 0.0], "human_joints": []}
    return rec, meta


def test_cadence_step_length_speed_consistent():
    rec, meta = _walk(speed=1.3, step_time=0.55)
    g = gait.gait_summary(rec, meta)
    assert g["speed_m_s"] == pytest.approx(1.3, rel=1e-6)
    assert g["cadence_steps_per_min"] == pytest.approx(60 / 0.55, rel=0.02)
    assert g["step_length_m"] * g["cadence_steps_per_min"] / 60 == pytest.approx(g["speed_m_s"], rel=1e-9)


def test_a_foot_that_bounces_within_its_stance_takes_no_extra_step():
    rec, meta = _walk(speed=1.2, step_time=0.55)
    t, grf = rec["t"], rec["grf"].copy()
    for k in (0, 1):                      # each stance unloads for 60 ms at 0.3 s in and lands again
        for s0 in np.arange(0.3 + k * 0.55, t[-1], 1.1):
            grf[(t >= s0 + 0.3) & (t < s0 + 0.36), k, 2] = 0.0
    bouncing = dict(rec, grf=grf)
    from codesign.analysis import metrics
    raw = metrics.heel_strikes(grf[:, 0, 2], 0.01)
    assert len(raw) > 1.5 * len(metrics.heel_strikes(rec["grf"][:, 0, 2], 0.01))   # the re-landings are strikes
    g = gait.gait_summary(bouncing, meta)
    assert g["cadence_steps_per_min"] == pytest.approx(60 / 0.55, rel=0.02)
    assert g["step_length_m"] == pytest.approx(1.2 * 0.55, rel=0.02)
    r, l = gait.alternating(raw, metrics.heel_strikes(grf[:, 1, 2], 0.01))
    assert np.all(np.diff(t[r]) == pytest.approx(1.1, abs=0.02))                    # strides, not bounces
    assert len(gait._cycles(bouncing, meta, "r")) == len(r) - 1


def test_a_swinging_foot_that_scuffs_behind_the_stance_foot_takes_no_step():
    rec, meta = _walk(speed=1.2, step_time=0.55)
    t, grf = rec["t"], rec["grf"].copy()
    fwd = np.array(meta["forward"])
    # heels: the stance foot's planted, the swinging one moving from 0.3 m behind to 0.3 m ahead
    feet = np.zeros((len(t), 2, 3))
    for k in (0, 1):
        s0 = 0.3 + k * 0.55
        phase = ((t - s0) % 1.1) / 1.1                          # 0 at this foot's strike
        swing = np.clip((phase - 0.59) / 0.41, 0.0, 1.0)        # off the ground from 59 % on
        x = np.where(phase < 0.59, 0.3 - phase / 0.59 * 0.6, -0.3 + swing * 0.6)   # relative to the pelvis
        feet[:, k] = rec["root_pos"] + x[:, None] * fwd
    scuffed = grf.copy()
    for s0 in np.arange(0.3, t[-1], 1.1):                        # the right foot touches 0.1 s after lift-off
        scuffed[(t >= s0 + 0.75) & (t < s0 + 0.85), 0, 2] = 300.0
    plain = gait.gait_summary(dict(rec, foot_pos=feet), meta)
    g = gait.gait_summary(dict(rec, grf=scuffed, foot_pos=feet), meta)
    assert g["cadence_steps_per_min"] == pytest.approx(plain["cadence_steps_per_min"], rel=1e-9)
    assert g["cadence_steps_per_min"] == pytest.approx(60 / 0.55, rel=0.02)
    without_heels = gait.gait_summary(dict(rec, grf=scuffed), meta)     # a scuff counts without them
    assert without_heels["cadence_steps_per_min"] > 1.2 * g["cadence_steps_per_min"]


def test_cycle_rms_sees_the_gait_shape_whatever_the_cadence():
    """A walker with the reference's joint curves at another stride time: zero cycle RMS, though
    the time-locked RMS (w_track's) is large; a different curve shape is seen by both."""
    from codesign_objectives.gait import sagittal_rms
    rec, meta = _walk(step_time=0.55)                      # strides of 1.1 s, right strikes at 0.3 + 1.1 k
    t = rec["t"]
    joints = [f"{j}_{s}" for j in gait.SAGITTAL for s in "rl"]

    def shape(x, k):
        return (0.3 + 0.1 * k) * np.sin(2 * np.pi * x) + 0.1 * np.cos(4 * np.pi * x)
    ref_period = 0.9
    ref_q = np.stack([shape(t / ref_period + (0.5 if s == "l" else 0.0), k)
                      for k, _ in enumerate(gait.SAGITTAL) for s in "rl"], axis=1)
    sim_q = np.stack([shape((t - (0.3 if s == "r" else 0.85)) / 1.1, k)
                      for k, _ in enumerate(gait.SAGITTAL) for s in "rl"], axis=1)
    meta = dict(meta, human_joints=joints, period=ref_period, ref_phase=0.0)
    same = dict(rec, human_q=sim_q, ref_q=ref_q)
    assert gait.cycle_rms(same, meta) < 0.04                 # binning and strike detection: ~1 deg
    assert sagittal_rms(same, meta) > 0.1
    other = dict(same, human_q=sim_q + 0.2 * np.sin(2 * np.pi * 3 * t)[:, None])
    assert gait.cycle_rms(other, meta) > 0.1
    assert np.isnan(gait.cycle_rms(dict(same, grf=np.zeros_like(rec["grf"])), meta))   # no cycle


def test_two_humps_counted():
    rec, meta = _walk()
    g = gait.gait_summary(rec, meta)
    assert g["stances"] >= 8
    assert g["grf_two_humps_fraction"] == 1.0
    assert g["grf_peak1_bw"] == pytest.approx(1.1, abs=0.02)
    assert g["grf_peak2_bw"] == pytest.approx(1.05, abs=0.02)
    flat = dict(rec, grf=np.where(rec["grf"] > 0, 700.0, 0.0))      # one plateau: no humps
    assert gait.gait_summary(flat, meta)["grf_two_humps_fraction"] == 0.0


def test_head_acceleration_of_a_known_motion():
    t = np.arange(0.0, 4.0, 0.005)
    a, w = 0.02, 2 * np.pi * 2.0                # 2 cm at 2 Hz vertical bounce
    head = np.stack([np.zeros_like(t), np.zeros_like(t), 1.5 + a * np.sin(w * t)], axis=1)
    expected = a * w ** 2 / np.sqrt(2)          # RMS of a sine's acceleration
    assert head_acceleration_rms({"t": t, "head_pos": head}) == pytest.approx(expected, rel=0.01)


def test_gait_objective_terms_and_total(monkeypatch):
    from codesign.analysis import metabolics
    rec, meta = _walk(speed=1.0)
    rec["limit_torque"] = np.full((len(rec["t"]), 3), 7.5)      # 22.5 N m summed
    meta["body_mass_kg"] = 75.0
    monkeypatch.setattr(metabolics, "metabolic_rate", lambda r, m, model: {
        "speed_m_s": metabolics.forward_speed(r, m), "mean_w_per_kg": {"net": 3.0}})
    obj = Gait(speed_band=(1.1, 1.4), w_speed=10, w_limit=10, w_head=0.5, head_free=1.0)
    terms = obj.terms(rec, meta)
    assert terms["CoT"] == pytest.approx(3.0 / 1.0)             # net W/kg over m/s
    assert terms["speed_violation"] == pytest.approx(0.1)
    assert terms["limit_torque"] == pytest.approx(22.5 / 75.0)
    total = obj.total(terms)
    assert total == pytest.approx(3.0 + 10 * 1.0 + 10 * 0.3 + 0.5 * max(0, terms["head_acc"] - 1.0))
    assert obj.penalty(0.9) > total and obj.penalty(0.1) > obj.penalty(0.9)
    # the cycle curriculum term: w_cycle x the cycle RMS, 1 rad where no cycle was measured
    cyc = Gait(speed_band=(1.1, 1.4), w_speed=10, w_limit=10, w_head=0.5, head_free=1.0, w_cycle=50)
    assert cyc.total({**terms, "cycle_rms": 0.2}) == pytest.approx(total + 50 * 0.2)
    assert cyc.total({**terms, "cycle_rms": float("nan")}) == pytest.approx(total + 50 * 1.0)
    assert cyc.failure_total({**terms, "cycle_rms": 0.2}, 0.5) == pytest.approx(
        obj.failure_total(terms, 0.5) + 50 * 0.2)
    # an aid's RMS, and its help: w_aid x (|mean force| / BW + mean positive power / (BW 1 m/s))
    from codesign_objectives.gait import aid_help, aid_rms_bw
    T = len(rec["t"])
    rec["aid"] = np.tile([0.0, 0.0, 70.0, 0.0, 35.0, 0.0], (T, 1))
    assert aid_rms_bw(rec, meta) == pytest.approx(70 / 700 + 35 / 700)
    rec["root_vel"] = np.zeros((T, 6))
    assert aid_help(rec, meta) == pytest.approx(70 / 700)                 # carries 10 % of the weight
    sign = np.where(np.arange(T) % 2 == 0, 1.0, -1.0)[:, None]
    rec["aid"] = sign * np.array([0.0, 140.0, 0.0, 0.0, 0.0, 0.0])        # corrections both ways
    rec["root_vel"] = np.tile([0.0, -1.25, 0.0, 0.0, 0.0, 0.0], (T, 1))
    assert aid_help(rec, meta) == pytest.approx(0.5 * 140 * 1.25 / 700)   # no mean force; the pushes' work
    helped = Gait(speed_band=(1.1, 1.4), w_speed=10, w_limit=10, w_head=0.5, head_free=1.0, w_aid=20)
    assert helped.total({**terms, "aid_help": 0.15}) == pytest.approx(total + 20 * 0.15)
    # the interaction: w_interaction x the mean over cuffs of each cuff's peak tension over body weight
    from codesign_objectives.gait import strap_peak_bw
    assert np.isnan(terms["strap_peak_bw"])                               # nothing worn
    rec["strap_tension"] = np.column_stack([np.linspace(0, 140, T), np.full(T, 70.0), np.full(T, 35.0)])
    meta["strap_groups"] = ["thigh_r", "thigh_r", "shank_r"]
    assert strap_peak_bw(rec, meta) == pytest.approx((140 + 35) / 2 / 700)
    pressed = Gait(speed_band=(1.1, 1.4), w_speed=10, w_limit=10, w_head=0.5, head_free=1.0, w_interaction=20)
    assert pressed.total({**terms, "strap_peak_bw": 0.1}) == pytest.approx(total + 20 * 0.1)
    assert pressed.total(terms) == pytest.approx(total)                   # no straps: no interaction


def test_limit_torque_carries_a_torque_that_pushes_a_joint_into_its_limit():
    """A hanging leg's knee pushed into hyperextension by a known torque, static: the recorded
    limit torque is that torque less what the muscles' passive tension already resists (qfrc_actuator
    at zero activation), within the coupled knee DoFs' share (about 1.5 N m)."""
    import mujoco
    from codesign.sim.rollout import Recorder
    from codesign.sim.setup import Setup, SetupSpec
    s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="support"))
    m = s.comp.model
    d = mujoco.MjData(m)
    s.comp.reset(d, s.human.default_pose())
    root = m.joint("root")
    qa, da = root.qposadr[0], root.dofadr[0]
    d.qpos[qa + 2] += 0.5                     # in the air: no contact
    q0 = d.qpos[qa:qa + 7].copy()
    kd = m.joint("knee_angle_r").dofadr[0]
    rec = Recorder(s.comp, s.human_ctrl)
    ki = rec.joints.index("knee_angle_r")
    tau = 30.0
    for _ in range(600):                      # settle against the limit, the pelvis held in place
        d.qpos[qa:qa + 7] = q0
        d.qvel[da:da + 6] = 0.0
        d.ctrl[:] = 0.0
        d.act[:] = 0.0
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[kd] = -tau
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    limit = rec._limit_torques(d)
    assert limit[ki] == pytest.approx(tau - d.qfrc_actuator[kd], abs=2.0)
    assert limit[ki] > 0.5 * tau
    others = np.delete(limit, ki)
    assert np.all(others >= 0.0)


def test_emg_on_timing_names_shown_muscles_within_the_cycle():
    """The figure's people's-EMG bars: one entry per muscle shown, each interval inside 0-100 % of
    the cycle and in order; soleus is on in mid-stance, tibialis anterior in swing."""
    from codesign.analysis.gait import EMG_MUSCLES, EMG_ON
    assert set(EMG_ON) == set(EMG_MUSCLES)
    for spans in EMG_ON.values():
        assert all(0 <= a < b <= 100 for a, b in spans)
    assert any(a <= 30 <= b for a, b in EMG_ON["soleus"]) and any(a <= 80 <= b for a, b in EMG_ON["tibant"])
