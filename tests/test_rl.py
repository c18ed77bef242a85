"""RL human motor policy: synergies, a short PPO training that must learn, the frozen controller.

The learning check compares the deterministic policy on the same 8 fixed start states before and after
training (first episode of each).  With learning rate 0 the same run stays flat (measured: length
30.1 -> 29.5 steps, return 57.1 -> 55.6), with learning it rises (30.1 -> 41.3, 57.1 -> 72.3), so the
thresholds below are met only by learning.  (rsl-rl's own per-iteration mean episode stats are not
used for this: early iterations only see the episodes that end soonest, so they rise even at lr 0.)
"""
import json
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from codesign import registry
from codesign.interfaces import CodesignError

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def legs():
    h = registry.create("humans", "myolegs")
    return h, registry.create("tasks", "walk").references(h, {"trials": 10})


@pytest.mark.slow
def test_synergies_partition_deterministic_vasti(legs):
    from codesign.rl.synergy import compute_synergies
    h, refs = legs
    a = compute_synergies(h, 20, seed=3, references=refs, samples=400)
    b = compute_synergies(h, 20, seed=3, references=refs, samples=400)
    assert len(a.muscles) == 80 and sorted(sum(a.group_members(), [])) == sorted(a.muscles)
    assert a.groups == 20 and all(len(g) > 0 for g in a.group_members())
    assert np.array_equal(a.labels, b.labels)
    lab = dict(zip(a.muscles, a.labels))
    for s in "rl":
        assert lab[f"vasmed_{s}"] == lab[f"vaslat_{s}"] == lab[f"vasint_{s}"]
    assert lab["vaslat_r"] != lab["vaslat_l"]
    # JSON round trip
    from codesign.rl.synergy import SynergyMap
    c = SynergyMap.from_json(json.loads(json.dumps(a.to_json())))
    assert np.array_equal(c.labels, a.labels)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from codesign.rl.env import EnvConfig
    from codesign.rl.train import TrainConfig, train
    out = tmp_path_factory.mktemp("policy")
    t = time.perf_counter()
    # the textbook gait and myo-sim's own foot contact, as in the measurements above: the learning
    # check is about PPO, not about the gait or the feet (on the adapted gait 40 iterations gave
    # 23.1 -> 24.6 steps; with the soft feet 30 -> 29.5 steps (2026-12-16): too short a run to say)
    s = train("myolegs", out=out, envs=32, iterations=40, synergies=8, seed=0, trials=10, quiet=True, eval_envs=8,
              task_options={"reference": "textbook"}, human_options={"foot_contact": "myosim"},
              train_cfg=TrainConfig(hidden=(128, 128), learning_rate=3e-4, init_std=0.3, num_steps_per_env=16,
                                    save_interval=20),
              env_cfg=EnvConfig(push_prob=0.0, episode_s=2.0))
    s["total_s"] = time.perf_counter() - t
    return out, s


@pytest.mark.slow
def test_short_training_learns(trained):
    out, s = trained
    print("train", {k: s[k] for k in ("wall_s", "total_s", "env_steps", "env_steps_per_s", "eval_before", "eval_after")})
    before, after = s["eval_before"], s["eval_after"]
    assert after["mean_length"] >= 1.2 * before["mean_length"], (before, after)
    assert after["mean_return"] >= 1.15 * before["mean_return"], (before, after)
    # artifacts: TensorBoard events, periodic + final checkpoints, meta
    assert list(out.glob("events.out.tfevents.*"))
    assert {p.name for p in out.glob("model_*.pt")} >= {"model_0.pt", "model_20.pt", "model_39.pt"}
    meta = json.loads((out / "policy_meta.json").read_text())
    assert meta["num_actions"] == 8 and len(meta["muscles"]) == 80


@pytest.mark.slow
def test_policy_controller_in_rollout(trained, legs):
    import mujoco
    from codesign.sim.compose import Composition
    from codesign_policy.controller import PolicyController
    from codesign.sim.rollout import rollout
    out, _ = trained
    h, refs = legs
    comp = Composition(h, reference=refs[2])
    ctrl = PolicyController(checkpoint=str(out))          # directory: latest checkpoint
    assert ctrl.policy.path.name == "model_39.pt"
    rec, meta = rollout(comp, ctrl, None, 0.2, t0=0.1)
    assert not meta["diverged"] and meta["duration_s"] == pytest.approx(0.2)
    assert rec["act"].min() >= 0.0 and rec["act"].max() <= 1.0
    d = mujoco.MjData(comp.model)
    comp.reset(d, refs[2].pose(0.0))
    ctrl.reset(comp.ctx, d, 0.0)
    ctrl(comp.ctx, d, 0.0)
    u = d.ctrl[comp.ctx.human_actuators]
    assert u.min() >= 0.0 and u.max() <= 1.0 and u.max() > 0.0
    # held between policy steps (100 Hz with 2 ms physics)
    d.ctrl[:] = -1
    ctrl(comp.ctx, d, 0.002)
    assert np.array_equal(d.ctrl[comp.ctx.human_actuators], u)


@pytest.mark.slow
def test_resume_continues(trained, tmp_path):
    from codesign.rl.train import TrainConfig, train
    out, _ = trained
    s = train(out=tmp_path, envs=4, iterations=1, resume=out / "model_39.pt", quiet=True,
              train_cfg=TrainConfig(num_steps_per_env=8))
    assert s["start_iteration"] == 40 and (tmp_path / "model_40.pt").is_file()


def test_missing_checkpoint_is_a_one_line_error(tmp_path):
    from codesign_policy.controller import PolicyController
    with pytest.raises(CodesignError, match="not found"):
        PolicyController(checkpoint=str(tmp_path / "nope.pt"))
    with pytest.raises(CodesignError, match="needs a checkpoint"):
        PolicyController()


@pytest.mark.slow
def test_bad_checkpoints_are_one_line_errors(trained, tmp_path):
    """A corrupt checkpoint beside a real run's metadata, and corrupt metadata (needs the trained run)."""
    from codesign_policy.controller import PolicyController
    out, _ = trained
    bad = tmp_path / "model_1.pt"
    bad.write_bytes(b"not a torch file")
    (tmp_path / "policy_meta.json").write_text((out / "policy_meta.json").read_text())
    with pytest.raises(CodesignError, match="cannot load"):
        PolicyController(checkpoint=str(bad))
    (tmp_path / "policy_meta.json").write_text("{broken")
    with pytest.raises(CodesignError, match="not readable"):
        PolicyController(checkpoint=str(bad))


@pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is present")
def test_cuda_refused_without_gpu():
    from codesign.rl.train import check_device
    with pytest.raises(CodesignError, match="CUDA"):
        check_device("cuda")


def test_policy_controller_resolves_lazily_through_the_registry():
    """The registry holds the policy controller (which imports torch) as a string until it is used."""
    from codesign import registry
    from codesign_policy.controller import PolicyController
    factory = registry.catalogue()["controllers"]["policy"]["factory"]
    assert isinstance(factory, str) and registry.resolve(factory) is PolicyController
    assert PolicyController.role == "human" and PolicyController.name == "policy"


@pytest.mark.slow
def test_cli_synergies_and_train_errors(tmp_path, capsys):
    from codesign.cli import main
    f = tmp_path / "syn.json"
    assert main(["synergies", "--human", "myolegs", "--groups", "12", "--samples", "200", "--out", str(f)]) == 0
    assert len(json.loads(f.read_text())["muscle_to_group"]) == 80
    assert main(["train", "--synergies", "x", "--out", str(tmp_path / "r")]) == 2
    if not torch.cuda.is_available():
        assert main(["train", "--device", "cuda", "--out", str(tmp_path / "r")]) == 2
    assert "error" in capsys.readouterr().err


@pytest.mark.slow
def test_policy_is_the_evaluator_of_codesign_run(trained, tmp_path):
    """A trained checkpoint drives the human inside `codesign run` on a 2-process pool (spawned
    workers: a forked child of a torch-loaded parent deadlocked)."""
    import json

    from conftest import run_cli
    out_dir, _ = trained
    run_cli("run", "--human", "myolegs", "--human-controller", "policy", "--policy", out_dir, "--budget", "3",
            "--workers", "2", "--duration", "0.3", "--warmup", "0", "--out", tmp_path / "run", "--quiet", timeout=300)
    rows = [json.loads(line) for line in (tmp_path / "run" / "evaluations.jsonl").read_text().splitlines()]
    assert len(rows) == 3 and all(r["status"] in ("ok", "fell") for r in rows)
    import os
    import socket
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["workers"] == 2
    # evaluated in the pool's processes, not in the test's or the command's main process
    assert all(r["worker"].startswith(socket.gethostname() + ":") for r in rows)
    assert f"{socket.gethostname()}:{os.getpid()}" not in {r["worker"] for r in rows}


class _ConstantTorque:
    """A device controller writing one command to every device actuator, counting its calls."""
    role, name = "device", "constant"

    def __init__(self):
        self.calls = 0

    def reset(self, ctx, data, t0):
        self.calls = 0

    def __call__(self, ctx, data, t):
        self.calls += 1
        data.ctrl[ctx.device_actuators] = 0.3


def test_env_wears_a_device_and_pushes_through_the_one_step_path(legs):
    """The RL environment steps through ``sim.stepper.Stepper`` (as ``rollout`` does): a worn device's
    controller runs every physics step and its command reaches the device, the policy's excitation
    is held over the control step, and a push acts on the pelvis or torso with its configured size."""
    from codesign.rl.env import EnvConfig, MuscleWalkEnv
    from codesign.sim.stepper import Stepper
    h, refs = legs
    cfg = EnvConfig(push_prob=1.0, push_force=100.0, push_min_fraction=0.5, push_duration=(0.1, 0.1))
    env = MuscleWalkEnv(h, refs[:1], 2, cfg=cfg, seed=1, robot=registry.create("devices", "openexo"),
                        interface=registry.create("interfaces", "straps"), robot_controller=_ConstantTorque)
    ctx = env.ctx
    assert len(ctx.device_actuators) > 0 and all(isinstance(s, Stepper) for s in env.steppers)
    a = np.full((2, env.num_actions), 0.2)        # excitation (0.2 + 1) / 2 = 0.6
    env.step_numpy(a)
    for i, d in enumerate(env.datas):
        assert env.robot_ctrls[i].calls == cfg.frame_skip
        np.testing.assert_allclose(d.ctrl[ctx.device_actuators], 0.3)
        np.testing.assert_allclose(d.ctrl[env.observer.muscles], 0.6)
        pushed = np.linalg.norm(d.xfrc_applied[env.observer.push_bodies, :3], axis=1)
        assert 50.0 - 1e-9 <= pushed.max() <= 100.0 + 1e-9, pushed
    # without a device the same env builds and the device controller factory is refused alone
    with pytest.raises(CodesignError):
        MuscleWalkEnv(h, refs[:1], 1, robot_controller=_ConstantTorque)


def test_observation_size_matches_the_observation(legs):
    from codesign.rl.env import MuscleWalkEnv
    h, refs = legs
    env = MuscleWalkEnv(h, refs[:1], 1, seed=0)
    obs = env.observer.observe(env.datas[0], env.tables[0], 0.0)
    assert obs.shape == (env.observer.obs_dim,) == (env.num_obs,)
