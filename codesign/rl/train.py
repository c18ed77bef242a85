"""Train the human motor policy with rsl-rl's OnPolicyRunner (PPO) on :class:`MuscleWalkEnv`.

Everything the frozen ``policy`` controller needs besides the rsl-rl checkpoint (``model_<it>.pt``:
actor/critic weights incl. the actor's observation normalizer, optimizer state) is written to
``policy_meta.json`` in the same directory: human, task options, environment/MDP config, observation
size, synergy map, muscle order and the actor's network config.  TensorBoard event files are
written there too (rsl-rl's writer).  ``resume`` continues from a checkpoint (weights, optimizer,
iteration count) with the synergy map and MDP of that run.
"""
from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import re
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner
from tensordict import TensorDict

from .. import registry
from ..errors import CodesignError
from ..sim.compose import compiled_human
from .env import EnvConfig, MuscleWalkEnv
from .synergy import SynergyMap, compute_synergies

META_FILE = "policy_meta.json"
FORMAT = 1


@dataclasses.dataclass
class TrainConfig:
    hidden: tuple[int, ...] = (256, 256)
    activation: str = "elu"
    init_std: float = 0.5
    learning_rate: float = 1e-3
    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    entropy_coef: float = 0.0
    gamma: float = 0.99
    lam: float = 0.95
    desired_kl: float = 0.01
    schedule: str = "adaptive"
    save_interval: int = 50


def runner_cfg(tc: TrainConfig) -> dict:
    """The OnPolicyRunner train_cfg (rsl-rl-lib 5.5.1 layout: algorithm/actor/critic class dicts)."""
    hidden = [int(h) for h in tc.hidden]
    return {
        "num_steps_per_env": int(tc.num_steps_per_env),
        "save_interval": int(tc.save_interval),
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "logger": "tensorboard",
        "check_for_nan": True,
        "algorithm": {
            "class_name": "rsl_rl.algorithms:PPO",
            "num_learning_epochs": int(tc.num_learning_epochs), "num_mini_batches": int(tc.num_mini_batches),
            "clip_param": 0.2, "gamma": tc.gamma, "lam": tc.lam, "value_loss_coef": 1.0,
            "entropy_coef": tc.entropy_coef, "learning_rate": tc.learning_rate, "max_grad_norm": 1.0,
            "use_clipped_value_loss": True, "schedule": tc.schedule, "desired_kl": tc.desired_kl,
        },
        "actor": {
            "class_name": "rsl_rl.models:MLPModel", "hidden_dims": hidden, "activation": tc.activation,
            "obs_normalization": True,
            "distribution_cfg": {"class_name": "rsl_rl.modules:GaussianDistribution", "init_std": tc.init_std,
                                 "std_type": "log"},
        },
        "critic": {"class_name": "rsl_rl.models:MLPModel", "hidden_dims": hidden, "activation": tc.activation,
                   "obs_normalization": True},
    }


def check_device(device: str) -> str:
    dev = str(device or "cpu")
    if dev.startswith("cuda"):
        if not torch.cuda.is_available():
            raise CodesignError(f"--device {dev} requested but torch sees no CUDA GPU (torch {torch.__version__})")
    elif dev != "cpu":
        raise CodesignError(f"--device must be cpu or cuda[:N], got {dev!r}")
    return dev


def latest_checkpoint(path) -> Path:
    """``path`` itself if it is a file, else the ``model_<it>.pt`` with the highest it in it."""
    p = Path(path)
    if p.is_file():
        return p
    if p.is_dir():
        found = sorted(((int(m.group(1)), f) for f in p.glob("model_*.pt")
                        if (m := re.fullmatch(r"model_(\d+)\.pt", f.name))), key=lambda x: x[0])
        if found:
            return found[-1][1]
        raise CodesignError(f"no model_<iteration>.pt checkpoint in {p}")
    raise CodesignError(f"checkpoint not found: {p}")


def read_meta(checkpoint) -> dict:
    ck = latest_checkpoint(checkpoint)
    mp = ck.parent / META_FILE
    try:
        meta = json.loads(mp.read_text())
    except FileNotFoundError:
        raise CodesignError(f"{mp} missing: a policy checkpoint needs the {META_FILE} written by 'codesign train'") from None
    except (OSError, ValueError) as exc:
        raise CodesignError(f"{mp} is not readable ({type(exc).__name__})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CodesignError(f"{mp}: unsupported policy meta format")
    return meta


def default_groups(n_muscles: int) -> int:
    return max(8, n_muscles // 4)


def _resolve_synergy(human, refs, synergies, seed: int, out: Path, muscles: Sequence[str]) -> SynergyMap:
    if synergies in (None, "none", 0, "0"):
        return SynergyMap.identity(muscles)
    k = default_groups(len(muscles)) if synergies == "auto" else int(synergies)
    cache = out / "synergies.json"
    if cache.is_file():
        try:
            s = SynergyMap.load(cache)
            if s.groups == k and s.muscles == list(muscles) and s.info.get("seed") == seed:
                return s
        except CodesignError:
            pass
    s = compute_synergies(human, k, seed=seed, references=refs)
    s.save(cache)
    return s


def warm_up_normalizers(runner, env: MuscleWalkEnv, steps: int) -> None:
    """Fit the actor's/critic's observation normalizers on one rollout of the initial policy before
    anything is learned (so iteration 0 and the 'before' evaluation already see normalized inputs)."""
    alg = runner.alg
    obs = env.get_observations().to(runner.device)
    batch = [obs["policy"]]
    with torch.inference_mode():
        for _ in range(steps):
            obs = env.step(alg.actor(obs, stochastic_output=True).to(env.device))[0].to(runner.device)
            batch.append(obs["policy"])
    flat = torch.cat(batch).clone()
    td = TensorDict({"policy": flat}, batch_size=[flat.shape[0]], device=runner.device)
    alg.train_mode()
    alg.actor.update_normalization(td)
    alg.critic.update_normalization(td)
    env.reset()
    env.episode_stats.clear()


def evaluate(env: MuscleWalkEnv, act, max_steps: int | None = None) -> dict:
    """First episode of every env of ``env`` (reset first) under ``act(obs_tensordict) -> actions``:
    mean return and length (control steps).  Deterministic for a given env seed and policy."""
    env.rng = np.random.default_rng(env.seed)
    obs = env.reset()
    n = env.num_envs
    ret, length, done = np.zeros(n), np.zeros(n, int), np.zeros(n, bool)
    limit = max_steps or env.max_episode_length
    with torch.inference_mode():
        for _ in range(limit):
            obs, r, d, _ = env.step(act(obs))
            r, d = r.cpu().numpy(), d.cpu().numpy().astype(bool)
            ret[~done] += r[~done]
            length[~done] += 1
            done |= d
            if done.all():
                break
    return {"mean_return": float(ret.mean()), "mean_length": float(length.mean()), "episodes": int(n)}


def train(human: str | None = None, task: str | None = None, out="runs/policy", envs: int = 64, iterations: int = 100,
          device: str = "cpu", resume=None, synergies: Any = "auto", seed: int = 0,
          train_cfg: TrainConfig | None = None, env_cfg: EnvConfig | None = None, trials: int = 10,
          quiet: bool = False, human_options: dict | None = None, eval_envs: int = 0,
          task_options: dict | None = None) -> dict:
    """Train (or resume) a policy; returns a summary with per-iteration episode statistics.  ``human``
    and ``task`` default to the plugins named for ``train`` (``registry.defaults``)."""
    human = human or registry.default("human", "train")
    task = task or registry.default("task", "train")

    device = check_device(device)
    if envs < 1 or iterations < 1:
        raise CodesignError("--envs and --iterations must be >= 1")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tc = train_cfg or TrainConfig()
    ec = env_cfg or EnvConfig()
    resume_ck, resume_meta = None, None
    if resume:
        resume_ck = latest_checkpoint(resume)
        resume_meta = read_meta(resume_ck)
        human = resume_meta["human"]
        task = resume_meta["task"]
        trials = resume_meta.get("trials", trials)
        task_options = resume_meta.get("task_options", task_options)
        ec = EnvConfig.from_json(resume_meta["env_cfg"])
        tc = dataclasses.replace(tc, **{k: v for k, v in resume_meta.get("train_cfg", {}).items()
                                        if k in ("hidden", "activation", "init_std")})
    np.random.seed(seed)
    torch.manual_seed(seed)
    h = registry.create("humans", human, **(human_options or {}))
    refs = registry.create("tasks", task).references(h, {**(task_options or {}), "trials": trials})
    if not refs:
        raise CodesignError(f"task '{task}' produced no reference motion")
    hm = compiled_human(h)
    muscles = [hm.actuator(a).name for a in range(hm.nu)]
    if resume_meta is not None:
        syn = SynergyMap.from_json(resume_meta["synergy"])
    else:
        syn = _resolve_synergy(h, refs, synergies, seed, out, muscles)
    env = MuscleWalkEnv(h, refs, envs, synergy=syn, cfg=ec, torch_device=device, seed=seed)
    cfg = runner_cfg(tc)
    sink = io.StringIO() if quiet else None
    redirect = contextlib.redirect_stdout(sink) if quiet else contextlib.nullcontext()
    with redirect:
        runner = OnPolicyRunner(env, cfg, log_dir=str(out), device=device)
        if resume_meta is not None:
            if resume_meta["obs_dim"] != env.num_obs or resume_meta["num_actions"] != env.num_actions:
                raise CodesignError("checkpoint does not match this environment (observation/action sizes differ)")
            try:
                runner.load(str(resume_ck), map_location=device)
            except Exception as exc:  # noqa: BLE001 - torch raises many types for a bad file
                raise CodesignError(f"cannot load checkpoint {resume_ck} ({type(exc).__name__})") from None
            runner.current_learning_iteration += 1
        meta = {
            "format": FORMAT, "human": human, "task": task, "trials": trials, "task_options": task_options or {}, "seed": seed,
            "env_cfg": ec.to_json(), "train_cfg": dataclasses.asdict(tc), "obs_dim": env.num_obs,
            "num_actions": env.num_actions, "muscles": env.observer.muscle_names,
            "tracked_joints": env.observer.tracked, "key_segments": env.observer.key_segments,
            "actor": cfg["actor"], "synergy": syn.to_json(), "control_dt": env.dt,
        }
        (out / META_FILE).write_text(json.dumps(meta, indent=1))
        start_it = runner.current_learning_iteration
        if resume_meta is None:
            warm_up_normalizers(runner, env, tc.num_steps_per_env)
        eval_env = MuscleWalkEnv(h, refs, eval_envs, synergy=syn, cfg=ec, torch_device=device, seed=seed + 1000) \
            if eval_envs else None
        before = evaluate(eval_env, runner.get_inference_policy(device)) if eval_env else None
        runner.alg.train_mode()
        step0 = env.global_step
        t0 = time.perf_counter()
        runner.learn(num_learning_iterations=iterations)
        wall = time.perf_counter() - t0
        after = evaluate(eval_env, runner.get_inference_policy(device)) if eval_env else None
    n = tc.num_steps_per_env
    per_it: dict[int, list] = {}
    for gstep, ret, length in env.episode_stats:
        per_it.setdefault(start_it + (gstep - step0) // n, []).append((ret, length))
    rows = [{"iteration": it, "episodes": len(v), "mean_return": float(np.mean([r for r, _ in v])),
             "mean_length": float(np.mean([l for _, l in v]))} for it, v in sorted(per_it.items())]
    steps = (env.global_step - step0) * envs
    final = out / f"model_{runner.current_learning_iteration}.pt"
    summary = {"out": str(out), "checkpoint": str(final), "start_iteration": start_it,
               "last_iteration": runner.current_learning_iteration, "env_steps": steps, "wall_s": wall,
               "env_steps_per_s": steps / wall if wall > 0 else None, "num_obs": env.num_obs,
               "num_actions": env.num_actions, "synergy_groups": syn.groups, "per_iteration": rows,
               "eval_before": before, "eval_after": after}
    (out / "train_summary.json").write_text(json.dumps(summary, indent=1))
    summary["runner"] = runner
    summary["env"] = env
    return summary
