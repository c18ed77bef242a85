"""OpenExo's firmware controllers on simulated sensors (plugins/codesign_openexo_control): the FSR
and percent-gait models, each controller's torque against its documented formula, the device's
sign and torque limits, bad input, and the FSR order on a recorded myolegs episode."""
import itertools
import types

import mujoco
import numpy as np
import pytest
from codesign_openexo_control import controllers as C
from codesign_openexo_control import sensors as S

from codesign import registry
from codesign.errors import CodesignError

NAMES = ("zhang_collins", "pjmc", "hip_profile")


def _hermite(x, x0, x1, y0, y1, m0, m1):
    """Textbook cubic Hermite on [x0, x1] (independent of the plugin's Newton form)."""
    h = x1 - x0
    u = (x - x0) / h
    return ((2 * u**3 - 3 * u**2 + 1) * y0 + (u**3 - 2 * u**2 + u) * h * m0
            + (-2 * u**3 + 3 * u**2) * y1 + (u**3 - u**2) * h * m1)


def _with_phase(ctrl, percent, mass=80.0, toe=(0.0, False)):
    """A controller fed synthetic sensor values (no model): phase, toe FSR reading and contact."""
    ctrl.mass = mass
    ctrl._ref = None
    ctrl.sensors = types.SimpleNamespace(percent={"r": percent, "l": percent},
                                         reading=lambda r, s: toe[0], contact=lambda r, s: toe[1])
    return ctrl


def test_registered_lazily_with_design_dimensions():
    cat = registry.catalogue()["controllers"]
    for n in NAMES:
        assert isinstance(cat[n]["factory"], str) and cat[n]["factory"].startswith("codesign_openexo_control.")
        ctrl = registry.create("controllers", n)
        assert ctrl.role == "device" and ctrl.name == n
        dims = ctrl.parameter_space()
        assert dims and all(d.kind == "control" and d.unit and d.lower <= d.default <= d.upper for d in dims)
        # every combination of bounds is a valid profile, so the optimizer never proposes a bad one
        for corner in ({d.name: d.lower for d in dims}, {d.name: d.upper for d in dims}):
            ctrl.set_parameters(corner)
    zc = {d.name: d for d in registry.create("controllers", "zhang_collins").parameter_space()}
    assert set(zc) == {"torque_Nm_kg", "peak_time", "rise_time", "fall_time"}
    assert zc["torque_Nm_kg"].unit == "N m/kg" and zc["peak_time"].unit == "% gait"


def test_zhang_collins_matches_its_spline():
    """Nodes (peak - rise, 0), (peak, torque), (peak + fall, 0); slopes 0, 0, 1.5 x fall secant."""
    tq, pk, rise, fall = 20.0, 53.0, 25.0, 10.0
    for p in (0.0, 27.9, 63.1, 80.0, 100.0, float("nan")):
        assert C.zhang_collins_torque(p, tq, pk, rise, fall) == 0.0
    assert C.zhang_collins_torque(pk, tq, pk, rise, fall) == pytest.approx(tq)
    for p in np.linspace(28.0, 62.99, 40):
        want = (_hermite(p, 28, 53, 0, tq, 0, 0) if p < 53 else _hermite(p, 53, 63, tq, 0, 0, -1.5 * tq / fall))
        assert C.zhang_collins_torque(p, tq, pk, rise, fall) == pytest.approx(want, abs=1e-9)
    assert C.zhang_collins_torque(40.5, tq, pk, rise, fall) == pytest.approx(tq / 2)   # rise midpoint
    # the controller: N m/kg x body mass, at the estimated phase
    ctrl = _with_phase(registry.create("controllers", "zhang_collins", torque_Nm_kg=0.3, peak_time=50,
                                       rise_time=20, fall_time=12), 50.0, mass=80.0)
    assert ctrl.torque("r", 0.0) == pytest.approx(24.0)
    ctrl.sensors.percent["r"] = 40.0
    assert ctrl.torque("r", 0.0) == pytest.approx(24.0 * _hermite(40, 30, 50, 0, 1, 0, 0))
    ctrl.sensors.percent["r"] = float("nan")           # phase unknown: no torque
    assert ctrl.torque("r", 0.0) == 0.0


def test_pjmc_is_proportional_to_the_rescaled_toe_fsr():
    """stance: stance_max * max(0, (min(fsr, 1.2) - 0.25) / 0.75); swing: the swing setpoint."""
    for fsr, want in ((0.25, 0.0), (0.1, 0.0), (1.0, 30.0), (0.625, 15.0), (1.2, 38.0), (3.0, 38.0)):
        assert C.pjmc_torque(fsr, True, 30.0) == pytest.approx(want)
    assert C.pjmc_torque(0.9, False, 30.0) == 0.0
    assert C.pjmc_torque(0.9, False, 30.0, swing_max=2.0) == -2.0      # firmware: + = dorsiflexion
    ctrl = _with_phase(registry.create("controllers", "pjmc", stance_max_Nm_kg=0.2), 50.0, mass=75.0,
                       toe=(0.8, True))
    assert ctrl.torque("l", 0.0) == pytest.approx(15.0 * (0.8 - 0.25) / 0.75)
    ctrl.sensors.contact = lambda r, s: False
    assert ctrl.torque("l", 0.0) == 0.0


def test_hip_profile_matches_the_franks_collins_splines():
    ctrl = registry.create("controllers", "hip_profile")
    v = ctrl.values
    ext, flex = C.hip_nodes(v, 84.0, 1.6)
    # the firmware's node arithmetic on its SD-card defaults
    assert ext == pytest.approx((26.2 - 16.4, 26.2, 48.6 - 0.8))
    assert flex == pytest.approx((48.6 + 0.8 - 16, 81.9 - 16, 81.9 + 24.7 - 16))
    _with_phase(ctrl, 0.0, mass=80.0)
    ext_n, flex_n = 0.1 * 80, 0.1 * 80
    for p, want in ((26.2 - 16, -ext_n), (81.9 - 16, flex_n), (32.6, 0.0), (95.0, None)):
        ctrl.sensors.percent["r"] = p
        got = ctrl.torque("r", 0.0)
        if want is None:   # extension starts before heel strike, in the shifted cycle (95 % -> 11 %)
            assert got == pytest.approx(-ext_n * _hermite(11.0, ext[0], ext[1], 0, 1, 0, 0))
            assert got < 0
        else:
            assert got == pytest.approx(want, abs=1e-9)
    ctrl.sensors.percent["r"] = 58.0
    assert ctrl.torque("r", 0.0) == pytest.approx(flex_n * _hermite(58.0, flex[0], flex[1], 0, 1, 0, 0))
    ctrl.sensors.percent["r"] = 75.0
    assert ctrl.torque("r", 0.0) == pytest.approx(flex_n * _hermite(75.0, flex[1], flex[2], 1, 0, 0, 0))


@pytest.mark.parametrize("name, options, match", [
    ("zhang_collins", {"gain": 1.0}, "unknown option 'gain'"),
    ("pjmc", {"fsr_nois": 0.1}, "unknown option 'fsr_nois'"),
    ("zhang_collins", {"peak_time": 20.0, "rise_time": 30.0}, "outside 0-100 %"),
    ("zhang_collins", {"peak_time": 95.0, "fall_time": 10.0}, "outside 0-100 %"),
    ("zhang_collins", {"rise_time": 0.0}, "must be > 0"),
    ("hip_profile", {"trough_percent_gait": 45.0, "mid_time": 40.0}, "extension profile"),
    ("hip_profile", {"peak_percent_gait": 45.0, "mid_time": 50.0}, "flexion profile"),
    ("hip_profile", {"peak_percent_gait": 90.0, "peak_offset_percent_gait": 40.0}, "flexion profile"),
    ("zhang_collins", {"fsr_delay": -0.01}, "fsr_delay must be >= 0"),
    ("zhang_collins", {"phase_source": "imu"}, "phase_source"),
    ("pjmc", {"heel_position": 0.8, "toe_position": 0.7}, "heel_position < toe_position"),
])
def test_bad_input_is_one_line(name, options, match):
    with pytest.raises(CodesignError, match=match) as e:
        registry.create("controllers", name, **options)
    assert "\n" not in str(e.value)


def test_unknown_or_bad_parameter_is_refused_and_leaves_values():
    ctrl = registry.create("controllers", "zhang_collins")
    before = dict(ctrl.values)
    with pytest.raises(CodesignError, match="unknown parameter 'peak'") as e:
        ctrl.set_parameters({"peak": 50})
    assert "\n" not in str(e.value)
    with pytest.raises(CodesignError, match="outside 0-100"):
        ctrl.set_parameters({"peak_time": 10.0})
    assert ctrl.values == before


def _steps(periods, fs=500.0, heel_end=0.30, toe_on=0.15, toe_off=0.62, noise=0.0, seed=0):
    """Synthetic heel/toe raw forces (N) for strikes separated by ``periods`` (s): heel loaded from
    the strike to heel_end, toe from toe_on to toe_off (fractions of each stride)."""
    rng = np.random.default_rng(seed)
    strikes = np.r_[0.2, 0.2 + np.cumsum(periods)]
    t = np.arange(0.0, strikes[-1], 1.0 / fs)
    heel, toe = np.zeros_like(t), np.zeros_like(t)
    for a, b in itertools.pairwise(strikes):
        u = (t - a) / (b - a)
        on = (u >= 0) & (u < 1)
        # the heel loads within ~10 ms of the strike (an impact), as in the recorded episodes
        heel += np.where(on & (u < heel_end), 700 * np.sin(np.pi * np.clip(u / heel_end, 0, 1)) ** 0.3, 0)
        toe += np.where(on & (u >= toe_on) & (u < toe_off),
                        800 * np.sin(np.pi * np.clip((u - toe_on) / (toe_off - toe_on), 0, 1)), 0)
    heel += rng.normal(0, noise, t.size)
    toe += rng.normal(0, noise, t.size)
    return t, np.maximum(heel, 0), np.maximum(toe, 0), strikes


def _estimate(t, heel, toe, delay=0.0, cal=600.0):
    fh, ft, ph, dl = S.FSR(0, cal), S.FSR(0, cal), S.GaitPhase(), S.Delay(delay)
    out = np.empty_like(t)
    for i, ti in enumerate(t):
        h, o = dl(ti, np.array([heel[i], toe[i]]))
        fh.read(h)
        ft.read(o)
        out[i] = ph.update(ti, fh.contact, ft.contact)
    return out


def _true_phase(t, strikes):
    k = np.searchsorted(strikes, t, side="right") - 1
    k = np.clip(k, 0, len(strikes) - 2)
    return 100 * (t - strikes[k]) / (strikes[k + 1] - strikes[k]), k


@pytest.mark.parametrize("periods, noise, delay", [
    (np.full(8, 1.10), 0.0, 0.0),                                          # steady
    (1.10 * (1 + 0.02 * np.random.default_rng(3).standard_normal(8)), 0.0, 0.0),   # 2 % stride jitter
    (np.linspace(1.0, 1.15, 8), 20.0, 0.0),                                # slowing down, noisy FSRs
    (np.full(8, 1.10), 0.0, 0.02),                                         # 20 ms sensor delay
])
def test_gait_phase_within_5_percent_after_three_steps(periods, noise, delay):
    t, heel, toe, strikes = _steps(periods, noise=noise)
    est = _estimate(t, heel, toe, delay=delay)
    true, k = _true_phase(t, strikes)
    # cold start, as the firmware: no estimate until three strike-to-strike times are known
    assert np.isnan(est[(k < 3) & (t > strikes[0])]).all()
    # from the fourth strike's detection on (the FSR needs a few ms to cross its threshold)
    after = (k >= 3) & ~((k == 3) & (t < strikes[3] + 0.05))
    d = np.abs(est[after] - true[after])
    err = np.minimum(d, 100 - d)           # phase is circular: 100 % just before a strike is 0 % after
    assert after.sum() > 1000 and np.isfinite(err).all() and err.max() <= 5.0, err.max()


def test_phase_estimator_ignores_outlier_steps_and_saturates():
    ph = S.GaitPhase()
    for ts in (0.0, 1.0, 2.0, 3.0):
        ph.update(ts, True, False)
        ph.update(ts + 0.5, False, False)
    assert ph.expected == pytest.approx(1.0)
    ph.update(3.1, True, False)                      # a 0.1 s "step": outside 0.25 x min -> ignored
    assert ph.expected == pytest.approx(1.0) and ph.step_times == [1.0, 1.0, 1.0]
    assert ph.percent(3.1 + 5.0) == 100.0            # a stop: saturates at 100 %


def test_fsr_calibration_and_refinement():
    f = S.FSR(0.0, 500.0)
    assert f.read(250.0) == pytest.approx(0.5) and f.contact
    assert f.read(100.0) == pytest.approx(0.2) and f.contact      # hysteresis: above the 0.15 off level
    assert f.read(50.0) == pytest.approx(0.1) and not f.contact
    assert f.read(100.0) == pytest.approx(0.2) and not f.contact  # below the 0.25 on level
    assert f.read(800.0) == pytest.approx(1.6)                    # not clipped (the firmware's read())
    # refinement: mean of the per-step maxima over complete steps
    _, heel, _, _ = _steps(np.full(9, 1.0))
    lo, hi = S.refine_calibration(heel)
    assert hi == pytest.approx(700.0, rel=0.01) and lo == pytest.approx(0.0, abs=1e-9)


def test_delay_and_encoder_noise():
    d = S.Delay(0.01)
    out = [float(d(i * 0.002, np.array([i]))[0]) for i in range(10)]
    assert out[:5] == [0.0] * 5 and out[5:] == [0.0, 1.0, 2.0, 3.0, 4.0]


# ------------------------------------------------------------------ on the composed model

@pytest.fixture(scope="module")
def legs_ref(legs_exo):
    """myolegs + openexo + straps (the session's composition), standing."""
    data = mujoco.MjData(legs_exo.model)
    legs_exo.reset(data, None)
    return legs_exo, data


def test_device_sign_is_measured_from_the_model(legs_ref):
    """Rotate each device hinge by +0.1 rad and see where its cuff goes: at the ankle +q lifts the
    toes (dorsiflexion) so plantarflexion torque is negative ctrl; at the hip +q swings the thigh
    cuff forward (flexion).  The controllers' ctrl signs must agree."""
    comp, data0 = legs_ref
    m = comp.model
    fwd = comp.geometry.forward
    moved = {}
    for side in "rl":
        for joint, body in ((f"ankle_{side}", f"foot_cuff_{side}"), (f"hip_flex_{side}", f"thigh_cuff_{side}")):
            d = mujoco.MjData(m)
            d.qpos[:] = data0.qpos
            mujoco.mj_kinematics(m, d)
            b = m.body(f"openexo_{body}").id
            j = m.joint(f"openexo_{joint}").id
            p0 = d.xpos[b].copy()
            tip0 = d.xpos[b] + d.xmat[b].reshape(3, 3) @ [0, 0, 0.1]   # cuff axis: forward along the foot
            d.qpos[m.jnt_qposadr[j]] += 0.1
            mujoco.mj_kinematics(m, d)
            tip1 = d.xpos[b] + d.xmat[b].reshape(3, 3) @ [0, 0, 0.1]
            moved[joint] = (tip1 - tip0)[2] if joint.startswith("ankle") else (d.xpos[b] - p0) @ fwd
    for side in "rl":
        assert moved[f"ankle_{side}"] > 0.002            # +q: toes up (dorsiflexion) on this device
        assert moved[f"hip_flex_{side}"] > 0.005          # +q: thigh forward (flexion)
    zc = registry.create("controllers", "zhang_collins")
    hip = registry.create("controllers", "hip_profile")
    d = mujoco.MjData(m)
    comp.reset(d, None)
    for ctrl in (zc, hip):
        ctrl.reset(comp.ctx, d, 0.0)
    zc.phase = lambda side, t: 53.0                       # at the peak: plantarflexion
    zc(comp.ctx, d, 0.0)
    for side in "rl":
        assert d.ctrl[m.actuator(f"openexo_ankle_motor_{side}").id] < -10.0
        assert d.ctrl[m.actuator(f"openexo_hip_motor_{side}").id] == 0.0
    for p, sign in ((65.9, 1.0), (10.2, -1.0)):           # flexion peak, extension peak
        hip.phase = lambda side, t, p=p: p
        hip(comp.ctx, d, 0.0)
        for side in "rl":
            assert np.sign(d.ctrl[m.actuator(f"openexo_hip_motor_{side}").id]) == sign
            assert d.ctrl[m.actuator(f"openexo_ankle_motor_{side}").id] == 0.0
        assert hip.extras()["torque_hip_r"] == pytest.approx(sign * 0.1 * hip.mass, rel=1e-6)


def test_torque_limits_are_respected(legs_ref):
    """A heavy user at the upper bounds asks for more than the motors give: ankle 30 N m, hip 18 N m."""
    comp, _ = legs_ref
    m = comp.model
    d = mujoco.MjData(m)
    comp.reset(d, None)
    cases = (("zhang_collins", {"torque_Nm_kg": 0.35}, 53.0, "ankle", 30.0),
             ("pjmc", {"stance_max_Nm_kg": 0.35}, None, "ankle", 30.0),
             ("hip_profile", {"peak_normalized_torque_Nm_kg": 0.2}, 65.9, "hip", 18.0),
             ("hip_profile", {"trough_normalized_torque_Nm_kg": 0.2}, 10.2, "hip", 18.0))
    for name, params, p, joint, limit in cases:
        ctrl = registry.create("controllers", name, **params)
        ctrl.reset(comp.ctx, d, 0.0)
        ctrl.mass = 150.0
        if p is not None:
            ctrl.phase = lambda side, t, p=p: p
        else:
            ctrl.sensors.reading = lambda r, s: 1.2
            ctrl.sensors.contact = lambda r, s: True
            ctrl.sensors.update = lambda *a: None
        ctrl(comp.ctx, d, 0.0)
        for side in "rl":
            a = m.actuator(f"openexo_{joint}_motor_{side}").id
            assert m.actuator_ctrlrange[a][1] == pytest.approx(limit)
            assert abs(d.ctrl[a]) == pytest.approx(limit)
            assert abs(ctrl.extras()[f"torque_{joint}_{side}"]) == pytest.approx(limit)


@pytest.mark.slow
def test_recorded_episode_fsr_order_and_applied_profile(tmp_path):
    """myolegs walking 1.2 s with zhang_collins: at every heel strike of the ground reaction force
    the heel FSR rises before (or with) the toe FSR; at toe-off the heel FSR has unloaded before the
    toe FSR; the applied torque peaks near peak_time at the commanded N m/kg x mass."""
    from codesign.analysis import metrics
    from codesign.sim.rollout import rollout
    from codesign.sim.setup import Setup
    from codesign.sim.spec import SetupSpec
    setup = Setup(SetupSpec(human="myolegs", device_controller="zhang_collins"))
    assert {"torque_Nm_kg", "peak_time", "thigh_cuff_distance"} <= set(setup.space.names)
    setup.design({})
    record, meta = rollout(setup.comp, setup.human_ctrl, setup.device_ctrl, 1.2)
    assert not meta["fell"] and not meta["diverged"]
    t, dt = record["t"], meta["record_dt"]
    mass = meta["body_weight_n"] / 9.81
    n_strikes = 0
    for i, side in enumerate("rl"):
        fz = record["grf"][:, i, 2]
        heel, toe = record[f"device_fsr_heel_{side}"], record[f"device_fsr_toe_{side}"]
        hon, ton = heel > S.UPPER_THRESHOLD, toe > S.UPPER_THRESHOLD
        for s in metrics.heel_strikes(fz, dt):
            n_strikes += 1
            stance_end = s + np.argmax(fz[s:] < 1.0) if (fz[s:] < 1.0).any() else len(fz)
            a = max(s - 3, 0)
            assert hon[a:stance_end].any() and ton[a:stance_end].any()
            h_first = a + np.argmax(hon[a:stance_end])
            t_first = a + np.argmax(ton[a:stance_end])
            assert t[h_first] <= t[t_first]                          # heel first at the strike
            assert abs(t[h_first] - t[s]) <= 0.02                    # the FSR sees the strike
            if stance_end < len(fz):                                 # toe-off inside the episode
                h_last = a + np.flatnonzero(hon[a:stance_end]).max()
                t_last = a + np.flatnonzero(ton[a:stance_end]).max()
                assert t[h_last] < t[t_last]                         # the toe unloads last
                assert t[stance_end] - t[t_last] <= 0.1              # ... at toe-off
                last = stance_end - 1                                # the last loaded sample
                assert record[f"device_fsr_raw_toe_{side}"][last] > record[f"device_fsr_raw_heel_{side}"][last]
        tau, pg = record[f"device_torque_ankle_{side}"], record[f"device_percent_gait_{side}"]
        k = int(np.nanargmax(tau))
        assert tau[k] == pytest.approx(0.25 * mass, rel=0.05)        # 0.25 N m/kg, below 30 N m
        assert abs(pg[k] - 53.0) <= 3.0
    assert n_strikes >= 2
    cal = S.calibration_from_record(record)
    assert set(cal) == {"heel_r", "toe_r", "heel_l", "toe_l"} and all(v > 100 for v in cal.values())


def test_standing_feet_are_in_stance_and_sensor_options_act(legs_ref):
    """Standing at reset: both feet loaded, heel and toe on, no strike on the first call (a foot on
    the floor at reset is in stance).  fsr_noise perturbs the readings reproducibly (seed);
    fsr_delay holds them at 0 for the delay."""
    comp, _ = legs_ref
    m = comp.model

    def first_calls(n=1, **opts):
        d = mujoco.MjData(m)
        comp.reset(d, None)
        ctrl = registry.create("controllers", "zhang_collins", **opts)
        ctrl.reset(comp.ctx, d, 0.0)
        out = []
        for i in range(n):
            ctrl(comp.ctx, d, i * m.opt.timestep)
            out.append(ctrl.extras())
        return ctrl, out

    ctrl, (ex,) = first_calls()
    bw = comp.ctx.body_weight
    for side in "rl":
        total = ex[f"fsr_raw_heel_{side}"] + ex[f"fsr_raw_toe_{side}"]
        assert 0.3 * bw < total < 0.7 * bw                       # about half the weight per foot
        assert ex[f"fsr_heel_{side}"] > 0.1 and ex[f"fsr_toe_{side}"] > 0.05
        assert ctrl.sensors.locked[side] and not ctrl.sensors.phase[side].strike
        assert np.isnan(ex[f"percent_gait_{side}"])             # no reference: cold start, no phase
        assert ex[f"torque_ankle_{side}"] == 0.0
    _, (n1,) = first_calls(fsr_noise=0.05, seed=1)
    _, (n2,) = first_calls(fsr_noise=0.05, seed=1)
    _, (n3,) = first_calls(fsr_noise=0.05, seed=2)
    assert n1 == n2 and n1 != n3
    dif = [abs(n1[f"fsr_heel_{s}"] - ex[f"fsr_heel_{s}"]) for s in "rl"]
    assert 0 < max(dif) < 0.3
    _, seq = first_calls(n=8, fsr_delay=0.01)
    assert [e["fsr_raw_heel_r"] for e in seq[:5]] == [0.0] * 5 and seq[5]["fsr_raw_heel_r"] > 0


def test_codesign_plugins_lists_the_controllers():
    import json

    from conftest import run_cli
    out = json.loads(run_cli("plugins", "--json").stdout)
    assert {"zhang_collins", "pjmc", "hip_profile", "pd"} <= set(out["controllers"])
