"""The ideal ankle torque (device controller ``ideal_ankle``): the Zhang-Collins profile straight on
the human's ankle DoFs, with no device."""
import mujoco
import numpy as np
import pytest
from codesign_openexo_control.controllers import zhang_collins_torque

from codesign import registry
from codesign.errors import CodesignError
from codesign.sim.setup import Setup
from codesign.sim.spec import SetupSpec


@pytest.fixture(scope="module")
def legs():
    """myolegs, no device, the ideal torque at 0.4 N m/kg (above the OpenExo motor's 0.35 bound)."""
    return Setup(registry.apply_spec_defaults(SetupSpec(
        human="myolegs", device=None, device_controller="ideal_ankle",
        device_controller_options={"torque_Nm_kg": 0.4, "phase_source": "reference"})))


def test_built_values_are_the_design_defaults(legs):
    """A human fit keeps the device at its default design: the default must be the torque given,
    not the profile's 0.25 N m/kg."""
    assert legs.space.default[legs.space.names.index("torque_Nm_kg")] == pytest.approx(0.4)
    full = legs.design({})
    assert full["torque_Nm_kg"] == pytest.approx(0.4)
    assert legs.device_ctrl.values["torque_Nm_kg"] == pytest.approx(0.4)


def test_bad_torque_is_one_line():
    with pytest.raises(CodesignError, match=r"torque_Nm_kg must lie in \[0, 1\]"):
        registry.create("controllers", "ideal_ankle", torque_Nm_kg=1.5)
    with pytest.raises(CodesignError, match=r"peak_time must lie in \[40, 60\]"):
        registry.create("controllers", "ideal_ankle", peak_time=70.0)
    with pytest.raises(CodesignError, match="unknown option"):
        registry.create("controllers", "ideal_ankle", torqe=0.2)


def test_applies_the_profile_on_the_ankles_only_and_plantarflexes(legs):
    """At the profile's peak (53 % gait on the reference clock) the right ankle DoF gets exactly
    torque x body mass in the plantarflexion direction, nothing else is touched; applied to the
    model, that generalized force changes the accelerations by M^-1 tau, and the ankle's own
    acceleration turns towards plantarflexion (ankle_angle is dorsiflexion-positive)."""
    comp, ctrl = legs.comp, legs.device_ctrl
    m = comp.model
    data = mujoco.MjData(m)
    legs.design({})
    comp.reset(data)
    ref = comp.ctx.reference
    t = (0.53 - float(ref.phase)) % 1.0 * float(ref.period)      # right side at 53 % gait
    ctrl.reset(comp.ctx, data, 0.0)
    data.qfrc_applied[:] = 0.0
    ctrl(comp.ctx, data, t)
    mass = float(np.sum(m.body_mass))
    dof_r = int(m.jnt_dofadr[m.joint(comp.ctx.human.joint_map["ankle_angle_r"]).id])
    dof_l = int(m.jnt_dofadr[m.joint(comp.ctx.human.joint_map["ankle_angle_l"]).id])
    expected = zhang_collins_torque(53.0, 0.4 * mass, 53.0, 25.0, 10.0)
    assert expected == pytest.approx(0.4 * mass)
    assert ctrl.extras()["torque_ankle_r"] == pytest.approx(0.4 * mass, rel=1e-6)
    assert data.qfrc_applied[dof_r] == pytest.approx(-0.4 * mass, rel=1e-6)
    assert ctrl.extras()["torque_ankle_l"] == 0.0                  # the left side at 3 % gait
    others = np.delete(data.qfrc_applied, [dof_r, dof_l])
    assert np.all(others == 0.0)
    tau = data.qfrc_applied.copy()
    data.qvel[:] = 0.0
    data.qfrc_applied[:] = 0.0
    mujoco.mj_forward(m, data)
    acc0 = data.qacc.copy()
    data.qfrc_applied[:] = tau
    mujoco.mj_forward(m, data)
    dacc = data.qacc - acc0
    assert dacc[dof_r] < 0.0                                       # towards plantarflexion
    # without constraints (contacts and joint limits switched off) the change is M^-1 tau exactly
    flags = m.opt.disableflags
    m.opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    try:
        data.qfrc_applied[:] = 0.0
        mujoco.mj_forward(m, data)
        acc0 = data.qacc.copy()
        data.qfrc_applied[:] = tau
        mujoco.mj_forward(m, data)
        assert data.nefc == 0
    finally:
        m.opt.disableflags = flags
    Mdacc = np.zeros(m.nv)
    mujoco.mj_mulM(m, data, Mdacc, data.qacc - acc0)
    assert Mdacc == pytest.approx(tau, abs=1e-6 * mass)


def test_recorded_power_is_torque_times_plantarflexion_speed(legs):
    """Walking 1 s: the recorded power is torque x (-ankle speed), and its integral is the work the
    applied generalized force did on the ankle DoF."""
    from codesign.sim.rollout import rollout
    legs.design({})
    record, meta = rollout(legs.comp, legs.human_ctrl, legs.device_ctrl, 1.0, record_every=1)
    tau, power = record["device_torque_ankle_r"], record["device_power_ankle_r"]
    qd = record["human_qd"][:, meta["human_joints"].index("ankle_angle_r")]   # canonical: dorsiflexion +
    assert np.nanmax(tau) > 0.3 * 0.4 * float(meta["body_weight_n"]) / 9.81
    ok = np.isfinite(power)
    assert np.all(power[ok & (tau == 0)] == 0.0)
    dt = float(np.median(np.diff(record["t"])))
    work = float(np.nansum(power) * dt)
    assert abs(work) > 0.5                                          # J: the torque did work
    assert work == pytest.approx(float(np.nansum(tau * -qd) * dt), rel=0.05)


def test_fit_human_refits_under_the_torque_it_is_given_and_joint_searches_it(tmp_path):
    """``fit-human`` with the ideal torque fixed (protocol 1) evaluates every candidate at the torque
    given (0.4 N m/kg, not the profile's default); ``--joint`` (protocol 2) searches the profile
    with the gait and writes it as the device design; ``--joint`` with neither a device nor a
    device controller is a one-line error, exit 2."""
    import json

    from conftest import run_cli
    free = json.dumps({"free": ["alpha0", "c_v"]})
    common = ("--human", "myolegs", "--device", "none", "--device-controller", "ideal_ankle",
              "--init", "start", "--human-controller-options", free, "--budget", "3", "--duration", "0.3",
              "--warmup", "0.1", "--workers", "1", "--quiet")
    out = tmp_path / "refit"
    run_cli("fit-human", *common, "--device-controller-options", '{"torque_Nm_kg": 0.4}', "--out", out)
    rows = [json.loads(r) for r in (out / "evaluations.jsonl").read_text().splitlines()]
    assert [r["design"]["torque_Nm_kg"] for r in rows] == [0.4] * 3
    assert len({r["design"]["c_v"] for r in rows}) > 1                 # the gait is searched
    joint = tmp_path / "joint"
    run_cli("fit-human", *common, "--joint", "--device-step", "0.2", "--out", joint)
    rows = [json.loads(r) for r in (joint / "evaluations.jsonl").read_text().splitlines()]
    assert len({r["design"]["peak_time"] for r in rows}) > 1             # the profile is searched
    assert json.loads((joint / "run.json").read_text())["device_step0"] == 0.2

    design = json.loads((joint / "params.json").read_text())["device_design"]
    assert {"torque_Nm_kg", "peak_time", "rise_time", "fall_time"} <= set(design)
    bad = run_cli("fit-human", "--human", "myolegs", "--device", "none", "--joint", "--budget", "2",
                  "--out", tmp_path / "bad", check=False)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--device-controller" in bad.stderr
    bad = run_cli("fit-human", *common, "--device-step", "0.2", "--out", tmp_path / "bad2", check=False)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--joint only" in bad.stderr


def test_joint_control_searches_the_human_and_the_device_controller_only(tmp_path):
    """``--joint control`` (human-in-the-loop tuning of a profile): the gait and the device
    controller's parameters are searched, the device's structure stays at its default."""
    import json

    from conftest import run_cli
    free = json.dumps({"free": ["alpha0", "c_v"]})
    out = tmp_path / "jc"
    run_cli("fit-human", "--human", "myolegs", "--device", "openexo", "--device-controller", "zhang_collins",
            "--init", "start", "--human-controller-options", free, "--budget", "3", "--duration", "0.2",
            "--warmup", "0.1", "--workers", "1", "--quiet", "--joint", "control", "--device-step", "0.2", "--out", out)
    cfg = json.loads((out / "run.json").read_text())
    assert cfg["strategy"] == "joint_control"
    assert {"alpha0", "c_v", "torque_Nm_kg", "peak_time"} <= set(cfg["optimized"])
    assert not any(n.startswith(("hip_module", "shank_cuff")) for n in cfg["optimized"])
    rows = [json.loads(r) for r in (out / "evaluations.jsonl").read_text().splitlines()]
    assert len({r["design"]["peak_time"] for r in rows}) > 1 and len({r["design"]["c_v"] for r in rows}) > 1
    assert len({r["design"]["shank_cuff_distance"] for r in rows}) == 1
