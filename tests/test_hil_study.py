"""studies/hil_replication.py: the three conditions, the resumable optimization and its bad input."""
import json

import pytest

from conftest import load_study


def _study():
    return load_study("hil_replication")


def test_bad_input_is_a_one_line_error(tmp_path, capsys):
    mod = _study()
    assert mod.main(["--out", str(tmp_path / "x"), "--budget", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "must be > 0" in err[0]
    assert mod.main(["--out", str(tmp_path / "x"), "--human-controller-options", "[1]"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--human-controller-options" in err[0]


@pytest.mark.slow
def test_three_conditions_on_a_short_run(tmp_path):
    mod = _study()
    out = tmp_path / "hil"
    args = ["--out", str(out), "--human", "myolegs", "--budget", "3", "--cycles", "0.7", "--warmup", "0.1",
            "--eval-trials", "1", "--workers", "1", "--human-controller-options", '{"wa": 20}']
    assert mod.main(args) == 0
    res = json.loads((out / "results.json").read_text())
    # the human controller's options reach the optimization and every condition
    assert res["protocol"]["human_controller_options"] == {"wa": 20}
    run = json.loads((out / "optimization" / "run.json").read_text())
    assert run["spec"]["human_controller_options"] == {"wa": 20} and run["episode"]["warmup"] == 0.0
    zero, generic, optimized = res["conditions"]
    assert [c["controller"] for c in res["conditions"]] == ["zero", "zhang_collins", "zhang_collins"]
    # zero torque applies none; the generic profile (peak at 53 % gait) applies its peak torque per kg
    assert zero["peak_device_torque_nm_kg"]["mean"] == 0.0
    assert generic["peak_device_torque_nm_kg"]["mean"] == pytest.approx(generic["design"]["torque_Nm_kg"], rel=0.05)
    for c in res["conditions"]:
        assert c["metabolic_w_kg"]["mean"] > 0 and c["fell"] == 0
        assert list(c["metabolic_w_kg"]["per_trial"]) == ["0"]
    # one trial: nothing to pair; the paired change needs two
    assert res["paired_vs_zero"]["optimized"] is None
    zero2 = {"metabolic_w_kg": {"per_trial": {"0": 10.0, "1": 20.0, "2": 30.0}}}
    half = {"metabolic_w_kg": {"per_trial": {"0": 9.0, "1": 18.0, "3": 1.0}}}
    p = mod.change_vs_zero(half, zero2)
    assert p["n"] == 2 and p["pct"] == pytest.approx([-10.0, -10.0]) and p["n_lower"] == 2
    assert (out / "profiles.png").stat().st_size > 0 and "zero torque" in (out / "table.md").read_text()
    # the optimization is an ordinary run: a second call without --resume refuses, with --resume continues
    assert mod.main(args) == 2
    resume = list(args)
    resume[resume.index("--budget") + 1] = "4"
    assert mod.main(resume + ["--resume"]) == 0
    rows = (out / "optimization" / "evaluations.jsonl").read_text().splitlines()
    assert len(rows) == 4
