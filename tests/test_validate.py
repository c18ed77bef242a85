"""validate tracking / push: outputs, recovery-time definition, bad motion files."""
import json

import numpy as np
import pytest

from codesign.runners.validate import recovery_time
from conftest import run_cli


def test_recovery_time_on_synthetic_error():
    t = np.arange(0, 3, 0.01)
    q = np.zeros((len(t), 2))
    err = np.where((t > 0.5) & (t < 1.3), 0.2, 0.01)       # error high until 1.3 s
    q[:, 0] = err
    q[:, 1] = err
    rec = {"t": t, "human_q": q, "ref_q": np.zeros_like(q)}
    meta = {"human_joints": ["knee_angle_r", "hip_flexion_r"], "t0": 0.0, "fell": False, "diverged": False}
    assert recovery_time(rec, meta, push_end=0.7) == pytest.approx(0.6, abs=0.011)
    meta["fell"] = True
    assert np.isnan(recovery_time(rec, meta, push_end=0.7))


@pytest.mark.slow
def test_validate_tracking_writes_summary_and_figure(tmp_path):
    run_cli("validate", "tracking", "--human", "myolegs", "--human-controller", "support", "--trials", "2",
            "--cycles", "0.5", "--workers", "1", "--out", tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())
    for k in ("joint_rms_rad", "per_joint_rms_rad", "trials", "fell_trials", "balance_aid_force_rms_bw",
              "balance_aid_force_peak_bw", "wall_s_per_sim_s"):
        assert k in s
    assert s["trials"] == 2 and set(s["per_joint_rms_rad"]) >= {"hip_flexion_r", "knee_angle_l"}
    assert (tmp_path / "tracking.png").stat().st_size > 10_000
    # the torso support holds the body up (no fall) and carries part of its weight (the legs are
    # limp at its default tone), so its aid is a sizeable fraction of body weight, below one
    assert s["fell_trials"] == 0
    assert 0.2 < s["balance_aid_force_rms_bw"] < 1.0 and s["balance_aid_force_peak_bw"] >= s["balance_aid_force_rms_bw"]
    assert 0.0 < s["joint_rms_rad"] < 1.0


@pytest.mark.slow
def test_validate_push_writes_per_force(tmp_path):
    run_cli("validate", "push", "--human", "myolegs", "--human-controller", "support", "--trials", "1",
            "--forces", "-50,50", "--duration", "0.1", "--workers", "2", "--out", tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert set(s["per_force"]) == {"-50.0", "50.0"}
    for r in s["per_force"].values():
        assert r["falls"] == 0 and r["trials"] == 1                     # the support holds the body
        assert r["recovery_mean_s"] is None or 0.0 <= r["recovery_mean_s"] <= 0.1 + 1e-9
        assert r["peak_speed_dev_mps"] > 0.0                             # the push moved the pelvis
    assert (tmp_path / "push_recovery.png").stat().st_size > 10_000


@pytest.mark.parametrize("content,needle", [
    ("no header here\n1 2 3\n", "header"),
    ("name x\nendheader\ntime\thip_flexion_r\n" + "".join(f"{i / 100}\t{i % 7}\n" for i in range(200)), "missing"),
    ("name x\nendheader\ntime\thip_flexion_r\n0\t1\n0.01\t2\n", "too short"),
])
@pytest.mark.slow
def test_bad_motion_file_one_line_error(tmp_path, content, needle):
    f = tmp_path / "bad.mot"
    f.write_text(content)
    p = run_cli("validate", "tracking", "--human", "myolegs", "--human-controller", "support", "--reference", f,
                "--trials", "1", "--cycles", "0.2", "--out", tmp_path / "o", check=False)
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and needle in p.stderr.lower(), p.stderr


@pytest.mark.parametrize("text,needle", [('{"force_cap": [1', "not valid json"), ("[1]", "expected a json object"),
                                         ('{"bogus": 1}', "unknown option")])
@pytest.mark.slow
def test_bad_controller_options_one_line_error(tmp_path, text, needle):
    p = run_cli("validate", "tracking", "--human", "myolegs", "--human-controller-options", text,
                "--trials", "1", "--cycles", "0.2", "--out", tmp_path / "o", check=False)
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and needle in p.stderr.lower(), p.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("text,needle", [('{"adaptation": {"kne": 1}}', "adaptation"), ('{"trials": 0}', "trials"),
                                         ("[]", "expected a json object")])
@pytest.mark.slow
def test_bad_task_options_one_line_error(tmp_path, text, needle):
    """--task-options reaches the task, which refuses what it does not know before any simulation."""
    p = run_cli("validate", "tracking", "--human", "myolegs", "--device", "none", "--task-options", text,
                "--trials", "1", "--cycles", "0.2", "--out", tmp_path / "o", check=False)
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and needle in p.stderr.lower(), p.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_controller_options_reach_the_controller(tmp_path):
    """--human-controller-options goes to the controller: per-axis caps bound the reported aid."""
    run_cli("validate", "tracking", "--human", "myolegs", "--device", "none", "--human-controller-options",
            '{"force_cap": [5, 5, 5], "moment_cap": 2}', "--trials", "1", "--cycles", "0.3", "--out", tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["balance_aid_force_peak_bw"] * s["balance_aid_force_rms_n"] / s["balance_aid_force_rms_bw"] \
        <= np.sqrt(3) * 5 + 1e-6
    assert s["balance_aid_moment_peak_nm"] <= np.sqrt(3) * 2 + 1e-6


def test_start_phases_spread_evenly_whatever_the_reference_phase():
    """File trials carry phase i/trials already; validate's trial i must still start at phase i/trials
    (adding i/trials of a period on top made trials i and i + 5 of 10 start at the same phase)."""
    from types import SimpleNamespace
    from codesign.runners.validate import start_time
    T, n = 1.2, 10
    for shifted in (True, False):
        refs = [SimpleNamespace(period=T, phase=(i / n if shifted else 0.0)) for i in range(n)]
        phases = [round(((start_time(r, i / n) / T + r.phase) % 1.0) * n, 9) % n for i, r in enumerate(refs)]
        assert phases == pytest.approx(list(range(n)))



@pytest.mark.slow
def test_validate_push_phases_start_together_and_push_at_spread_phases(tmp_path):
    """--phases: every trial starts at the reference's start; trial i's push comes (i mod phases) /
    phases of a period after the settle time."""
    from codesign.runners.validate import validate_push
    from codesign.sim.setup import SetupSpec
    spec = SetupSpec(human="myolegs", device=None, task="walk", human_controller="support")
    s = validate_push(spec, [60.0], 0.1, 2, tmp_path, settle=1.2, after=0.2, workers=1, phases=2)
    r = s["per_force"]["60.0"]
    period = s["period_s"]
    assert r["trials"] == 2 and r["push_start_s"] == pytest.approx([1.2, 1.2 + period / 2])
    assert r["start_t0_s"] == [0.0, 0.0]
    assert (tmp_path / "push_recovery.png").exists()


@pytest.mark.parametrize("args,needle", [(("--start-noise", "-0.1"), "--start-noise"), (("--seed", "-1"), "--seed")])
def test_bad_start_noise_one_line_error(tmp_path, args, needle):
    p = run_cli("validate", "tracking", "--human", "myolegs", "--human-controller", "reflex", "--trials", "1",
                "--cycles", "0.2", *args, "--out", tmp_path / "o", check=False)
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and needle in p.stderr, p.stderr
    assert not (tmp_path / "o").exists()


def test_perturbed_starts_are_recorded_and_change_the_walk(tmp_path):
    """--start-noise: trials from one variant's start differ by their own draw; the summary says so."""
    def walk(noise):
        out = tmp_path / f"n{noise}"
        run_cli("validate", "tracking", "--human", "myolegs", "--device", "none", "--human-controller", "reflex",
                "--trials", "1", "--cycles", "0.4", "--same-start", "--start-noise", str(noise), "--out", out,
                "--workers", "1")
        return json.loads((out / "summary.json").read_text())
    calm, noisy = walk(0.0), walk(0.05)
    assert (calm["start_noise"], noisy["start_noise"], noisy["seed"]) == (0.0, 0.05, 0)
    assert noisy["per_trial"][0]["joint_rms_rad"] != calm["per_trial"][0]["joint_rms_rad"]
