"""Physics checks of reported quantities not covered elsewhere: over whole strides the ground and the
balance aid carry the body's weight; the force-plate reader recovers a known body weight and humps
from a synthetic plate file; the recorded device torque is the torque MuJoCo applied at the device
joint, and the reported device work is its integral of torque times joint speed."""
import numpy as np
import pytest

from codesign.analysis import forceplates, metrics
from codesign.sim.rollout import rollout
from codesign.sim.setup import Setup, SetupSpec
from codesign.sim.stepper import Stepper


@pytest.mark.slow
def test_ground_and_aid_carry_body_weight_over_whole_strides():
    """Walking (tracking, myolegs): the mean of vertical GRF (both feet) + the aid's vertical force over
    whole right strides is the body weight (the centre of mass returns to the same height and speed
    after a stride, so its mean vertical acceleration is zero)."""
    s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="tracking",
                        task_options={"trials": 1}))
    period = s.references[0].period
    record, meta = rollout(s.comp, s.human_ctrl, None, 3.2 * period, record_every=1)
    assert not meta["fell"]
    bw = meta["body_weight_n"]
    fz = record["grf"][:, :, 2].sum(axis=1) + record["aid"][:, 2]
    hs = metrics.heel_strikes(record["grf"][:, 0, 2], float(meta["timestep"]))
    assert len(hs) >= 3, hs
    a, b = int(hs[1]), int(hs[-1])                    # whole strides after the first (start transient)
    assert fz[a:b].mean() == pytest.approx(bw, rel=0.03), (fz[a:b].mean(), bw)
    assert record["grf"][a:b, :, 2].sum(axis=1).mean() > 0.5 * bw        # the ground carries most of it


def _plate_file(path, weight, stride=1.1, dt=0.002, strides=3):
    """Two plates, one per foot, each a two-hump stance over 62 % of the stride, the left half a
    stride later; scaled so their sum averages ``weight`` over a stride."""
    t = np.arange(0.0, strides * stride, dt)

    def stance(ph):
        s = ph / 0.62
        on = (ph < 0.62)
        humps = np.exp(-((s - 0.22) / 0.12) ** 2) + np.exp(-((s - 0.78) / 0.12) ** 2) + 0.55 * np.sin(np.pi * s)
        return np.where(on, humps, 0.0)
    r = stance((t / stride) % 1.0)
    l = stance((t / stride + 0.5) % 1.0)
    one = (t < stride)
    scale = weight / (r[one] + l[one]).mean()
    r, l = r * scale, l * scale
    lines = ["name synthetic", f"nRows={len(t)}", "nColumns=3", "endheader",
             "time\tground_force_r_vy\tground_force_l_vy"]
    lines += [f"{a:.4f}\t{b:.6f}\t{c:.6f}" for a, b, c in zip(t, r, l)]
    path.write_text("\n".join(lines) + "\n")
    return r.max() / weight


def test_force_plates_recover_a_known_body_weight_and_humps(tmp_path):
    f = tmp_path / "plates.mot"
    peak_bw = _plate_file(f, weight=700.0)
    out = forceplates.measured_cycles(f)
    assert out["weight_n"] == pytest.approx(700.0, rel=0.01)
    assert set(out["plates"]) == {"ground_force_r", "ground_force_l"}
    assert len(out["cycles"]) >= 3                     # complete cycles on both plates
    assert np.allclose(out["peaks_bw"], peak_bw, rtol=0.02)
    assert out["cycles"].shape[1] == 101 and out["cycles"][:, 68:96].max() < 0.01   # swing: no force


@pytest.mark.slow
def test_device_torque_is_applied_and_work_is_its_integral():
    """OpenExo on myolegs with its own controller: at every step the recorded device torque (the
    pair's actuator force) times its gear is the generalized force MuJoCo applied at the device joint;
    the reported device work equals torque x joint speed integrated step by step."""
    s = Setup(SetupSpec(human="myolegs", device="openexo", interface="straps", task="walk",
                        human_controller="tracking", task_options={"trials": 1}))
    comp, m = s.comp, s.comp.model
    recorded = [p for p in comp.ctx.pairs if p.canonical in comp.ctx.human_joints]    # the record's pairs
    sel = [i for i, p in enumerate(recorded) if p.actuator]
    pairs = [recorded[i] for i in sel]
    act = np.array([m.actuator(p.actuator).id for p in pairs])
    dof = np.array([m.jnt_dofadr[m.joint(p.device_joint).id] for p in pairs])
    gear = m.actuator_gear[act, 0]
    import mujoco
    d = mujoco.MjData(m)
    ref = comp.reference
    comp.reset(d, ref.pose(0.0))
    s.human_ctrl.reset(comp.ctx, d, 0.0)
    s.device_ctrl.reset(comp.ctx, d, 0.0)
    stepper = Stepper.for_episode(comp, s.human_ctrl, s.device_ctrl)
    dt = m.opt.timestep
    work = np.zeros(len(pairs))
    applied_max = 0.0
    for k in range(250):
        assert not stepper.step(d, k * dt)
        tau = d.actuator_force[act] * gear
        # the actuator is the only source of force at the device joint besides passive ones: read it back
        np.testing.assert_allclose(d.qfrc_actuator[dof], tau, atol=1e-9)
        work += tau * d.qvel[dof] * dt
        applied_max = max(applied_max, float(np.abs(tau).max()))
    assert applied_max > 0.5                           # the controller applied torque
    record, meta = rollout(comp, s.human_ctrl, s.device_ctrl, 250 * dt, record_every=1)
    assert len(record["t"]) == 251                     # recorded every step
    p = metrics.device_power(record, meta)
    names = [metrics._unique_names(meta["pairs"])[i] for i in sel]
    reported = np.array([p["pairs"][n]["positive_work_j"] + p["pairs"][n]["negative_work_j"] for n in names])
    assert reported.shape == work.shape
    np.testing.assert_allclose(reported, work, rtol=0.05, atol=0.02)


def test_the_default_start_carries_the_weight_without_a_landing_transient():
    """An episode started at the reference's mid-stance (the default: Job t0 None) lands no harder
    than the steady walk's peaks; one started at the cycle's phase 0 (a heel strike, the swing heel
    above the floor) starts in the air and lands far harder (myolegs, tracking)."""
    from codesign.sim.jobs import Job, run_job
    spec = SetupSpec(human="myolegs", device=None, task="walk", human_controller="tracking",
                     task_options={"trials": 1})
    period = Setup(spec).references[0].period
    out = {}
    for name, t0 in (("mid", None), ("heel", 0.0)):
        record, meta = run_job(spec, Job(t0=t0, duration=1.5 * period, record_every=1))
        assert not meta["fell"]
        steady = max(metrics.grf_peaks(record, meta, warmup=0.6 * period)["peak_vertical_bw"])
        out[name] = (metrics.start_landing_bw(record, meta), steady)
    (mid, steady), (heel, _) = out["mid"], out["heel"]
    assert mid <= 1.05 * steady, out
    assert heel > mid + 0.2, out


def test_a_controller_fitted_from_another_start_starts_there_by_default():
    """The default start is the human controller's own where it names one (reflex: each variant's
    t = 0, where its parameters were fitted), else the reference's mid-stance (tracking)."""
    from codesign.sim.jobs import start_of
    for controller, expect in (("reflex", lambda r: 0.0), ("tracking", lambda r: r.mid_stance_time())):
        s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller=controller,
                            task_options={"trials": 2}))
        for ref in s.references:
            assert start_of(ref, s.human_ctrl) == pytest.approx(expect(ref))
    assert s.references[0].mid_stance_time() > 0.1


def test_muscle_power_is_the_power_of_the_muscles_joint_torques():
    """Walking 1 s (reflex, myolegs): the recorded muscles' summed power, force x shortening speed,
    is at each step the power of their generalized forces on the joints, qfrc_actuator . qvel (the
    muscles are myolegs' only actuators), so its time mean is the muscles' net work rate; and on two
    antagonists, one shortening at +10 W while the other absorbs 6 W, the split and the
    cancellation index are as defined."""
    import mujoco
    s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                        task_options={"trials": 1}))
    m, ctx = s.comp.model, s.comp.ctx
    assert all(m.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE for i in range(m.nu))
    data = mujoco.MjData(m)
    stepper = Stepper.for_episode(s.comp, s.human_ctrl, None, (), 0.0)
    s.comp.reset(data, s.references[0].pose(0.0))
    s.human_ctrl.reset(ctx, data, 0.0)
    forces, vels, joint_power = [], [], []
    for k in range(200):
        stepper.step(data, k * m.opt.timestep)
        mujoco.mj_forward(m, data)                  # forces and speeds of the same state
        forces.append(-data.actuator_force.copy())
        vels.append(data.actuator_velocity.copy())
        joint_power.append(float(data.qfrc_actuator @ data.qvel))
    rec = {"muscle_force": np.array(forces), "muscle_velocity": np.array(vels), "t": np.arange(200) * m.opt.timestep}
    meta = {"muscles": [m.actuator(i).name for i in range(m.nu)]}
    mp = metrics.muscle_power(rec, meta)
    assert mp["net_w"] == pytest.approx(np.mean(joint_power), rel=1e-6, abs=1e-6)
    assert mp["positive_w"] > 0 > mp["negative_w"]
    assert mp["positive_w"] + mp["negative_w"] == pytest.approx(mp["net_w"])
    two = metrics.muscle_power({"muscle_force": np.array([[100.0, 60.0]]), "muscle_velocity": np.array([[-0.1, 0.1]]),
                                "t": np.zeros(1)}, {"muscles": ["agonist", "antagonist"]})
    assert two["per_muscle"]["agonist"]["positive_w"] == pytest.approx(10.0)
    assert two["per_muscle"]["antagonist"]["negative_w"] == pytest.approx(-6.0)
    assert two["net_w"] == pytest.approx(4.0) and two["absolute_w"] == pytest.approx(16.0)
    assert two["cancellation"] == pytest.approx(4.0)
