"""``codesign train``: a human motor policy with rsl-rl PPO over muscle synergies."""
from __future__ import annotations

import json

from .. import registry
from ..errors import CodesignError
from .options import json_object


def _synergies_arg(text: str):
    t = str(text).strip().lower()
    if t in ("none", "auto"):
        return t
    try:
        k = int(t)
    except ValueError:
        raise CodesignError(f"--synergies must be a group count, 'auto' or 'none', got {text!r}") from None
    if k < 1:
        raise CodesignError("--synergies must be >= 1 (or 'none')")
    return k


def _hidden_arg(text: str) -> tuple[int, ...]:
    try:
        dims = tuple(int(x) for x in str(text).split(",") if x.strip())
    except ValueError:
        dims = ()
    if not dims or min(dims) < 1:
        raise CodesignError(f"--hidden must be comma-separated layer sizes like 256,256, got {text!r}")
    return dims


def add_parser(sub) -> None:
    sp = sub.add_parser("train", help="train a human motor policy with rsl-rl PPO (muscle synergies)")
    d = registry.defaults("train")
    sp.add_argument("--human", default=d.get("human"), help=f"human plugin (default: {d.get('human')})")
    sp.add_argument("--human-options", default=None, metavar="JSON",
                    help="options of the human as a JSON object (ms_human_700: '{\"path\": DIR}')")
    sp.add_argument("--task", default=d.get("task"), help="task plugin providing the reference motions")
    sp.add_argument("--trials", type=int, default=10, help="reference variants (default 10)")
    sp.add_argument("--envs", type=int, default=64, help="parallel environments (default 64)")
    sp.add_argument("--iterations", type=int, default=1000, help="PPO iterations (default 1000)")
    sp.add_argument("--steps-per-env", type=int, default=24, help="rollout steps per env per iteration")
    sp.add_argument("--device", default="cpu", help="cpu or cuda (refused when torch sees no GPU)")
    sp.add_argument("--resume", default=None, help="checkpoint (model_<it>.pt or its directory) to continue")
    sp.add_argument("--synergies", default="auto", help="synergy groups K, 'auto' (muscles/4) or 'none'")
    sp.add_argument("--hidden", default="256,256", help="actor/critic hidden layers (default 256,256)")
    sp.add_argument("--learning-rate", type=float, default=1e-3)
    sp.add_argument("--episode-s", type=float, default=5.0, help="episode time limit, s")
    sp.add_argument("--push-prob", type=float, default=0.002, help="push start probability per control step")
    sp.add_argument("--push-force", type=float, default=100.0, help="max push force, N")
    sp.add_argument("--save-interval", type=int, default=50, help="checkpoint every k iterations")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--quiet", action="store_true", help="no per-iteration report on stdout")
    sp.add_argument("--out", required=True, help="output directory")
    sp.set_defaults(func=run)


def run(args) -> int:
    from ..rl.env import EnvConfig          # torch and rsl-rl: only when training
    from ..rl.train import TrainConfig, check_device, train
    check_device(args.device)
    tc = TrainConfig(hidden=_hidden_arg(args.hidden), num_steps_per_env=args.steps_per_env,
                     save_interval=args.save_interval, learning_rate=args.learning_rate)
    ec = EnvConfig(episode_s=args.episode_s, push_prob=args.push_prob, push_force=args.push_force)
    s = train(human=args.human, task=args.task, out=args.out, envs=args.envs, iterations=args.iterations,
              device=args.device, resume=args.resume, synergies=_synergies_arg(args.synergies), seed=args.seed,
              train_cfg=tc, env_cfg=ec, trials=args.trials, quiet=args.quiet,
              human_options=json_object(args.human_options, "--human-options") or None)
    rows = s["per_iteration"]
    last = rows[-1] if rows else {}
    print(json.dumps({"checkpoint": s["checkpoint"], "iterations": [s["start_iteration"], s["last_iteration"]],
                      "env_steps": s["env_steps"], "env_steps_per_s": s["env_steps_per_s"],
                      "synergy_groups": s["synergy_groups"], "last_mean_return": last.get("mean_return"),
                      "last_mean_length": last.get("mean_length")}, default=float))
    print(f"wrote {s['out']} (TensorBoard logs, model_<it>.pt, policy_meta.json, train_summary.json)")
    return 0
