"""studies/hil_diagnosis.py: the ideal ankle torque is the documented profile on the human's ankle
DoFs and nothing else; the paired change and the bad input."""

import numpy as np
import pytest

from conftest import load_study


def _study():
    return load_study("hil_diagnosis")


def test_bad_input_is_a_one_line_error(tmp_path, capsys):
    mod = _study()
    for argv, words in ((["--shifted", "48,25"], "PEAK,RISE,FALL"), (["--shifted", "30,40,10"], "outside 0-100"),
                        (["--trials", "0"], "--trials"), (["--human-controller-options", "[1]"], "JSON object"),
                        (["--device-options", "{"], "--device-options"),
                        (["--ideal-torques", "0.5,x"], "comma-separated"), (["--ideal-torques", "0,0.5"], "(0, 1]")):
        assert mod.main(["--out", str(tmp_path / "x"), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)


def test_ideal_torque_conditions_scale_the_generic_profile_only():
    mod = _study()
    rows = mod.conditions(None, (0.5, 0.75), ideal_only=True)
    assert [r[1] for r in rows] == [None] * 4                     # no exoskeleton in any
    extra = {r[3]["torque_Nm_kg"]: r for r in rows[2:]}
    assert set(extra) == {0.5, 0.75}
    for x, (label, _, dc, opts, base) in extra.items():
        assert dc == "ideal" and base == "no device, no torque" and f"{x:g} N m/kg" in label
        assert {k: v for k, v in opts.items() if k != "torque_Nm_kg"} == \
            {k: v for k, v in mod.GENERIC.items() if k != "torque_Nm_kg"}
    assert len(mod.conditions(None, (0.5,))) == len(mod.conditions(None)) + 1


def test_paired_change_leaves_out_falls():
    mod = _study()
    base = [{"net_w_kg": 10.0, "fell": False}, {"net_w_kg": 20.0, "fell": False}, {"net_w_kg": 10.0, "fell": False}]
    cond = [{"net_w_kg": 9.0, "fell": False}, {"net_w_kg": 30.0, "fell": True}, {"net_w_kg": 11.0, "fell": False}]
    pc = mod.paired(cond, base)
    assert pc["n"] == 2 and pc["n_lower"] == 1 and pc["pct"] == pytest.approx([-10.0, 10.0])
    assert pc["mean_pct"] == pytest.approx(0.0)


@pytest.mark.slow
def test_ideal_torque_is_the_profile_on_the_ankle_dofs_only():
    import mujoco

    from codesign.sim.setup import Setup, SetupSpec
    from codesign_openexo_control.controllers import reference_percent_gait, zhang_collins_torque
    mod = _study()
    setup = Setup(SetupSpec(human="myolegs", device=None, task_options={"trials": 1}))
    ctx, m = setup.comp.ctx, setup.comp.model
    data = mujoco.MjData(m)
    ctrl = mod.ideal_controller(mod.GENERIC)
    ctrl.reset(ctx, data, 0.0)
    dofs = {s: d for s, (d, _) in ctrl._dofs.items()}
    mass = float(np.sum(m.body_mass))
    assert mass == pytest.approx(75.0, rel=0.05)          # myolegs' 75 kg: the torque is per body mass
    T = float(ctx.reference.period)
    seen = 0.0
    for frac in np.linspace(0.0, 1.0, 21, endpoint=False):
        t = frac * T
        data.qfrc_applied[:] = 0.0
        ctrl(ctx, data, t)
        for side, dof in dofs.items():
            want = zhang_collins_torque(reference_percent_gait(ctx.reference, t, side), 0.25 * mass, 53.0, 25.0, 10.0)
            assert data.qfrc_applied[dof] == pytest.approx(-want)      # plantarflexion: negative ankle angle
            seen = max(seen, want)
        others = np.delete(data.qfrc_applied, list(dofs.values()))
        assert np.all(others == 0.0)
    assert seen == pytest.approx(0.25 * mass, rel=0.1)      # the profile's peak is reached on the 5 % grid
    # the left side is the right half a cycle later
    r = reference_percent_gait(ctx.reference, 0.1 * T, "r")
    assert reference_percent_gait(ctx.reference, 0.6 * T, "l") == pytest.approx(r)
