"""Env steps/s of the rsl-rl PPO training loop (collection + update) for myolegs and myofullbody with
[256,256] and [1024,1024,1024] networks, side by side.  One process, short measurements.

    python bench/bench_rl.py [--iterations 2] [--threads 1] [--device cpu]
"""
import argparse
import contextlib
import io
import time
import warnings

warnings.filterwarnings("ignore")


def measure(human_name, envs, steps, hidden, iterations, device, synergies):
    from rsl_rl.runners import OnPolicyRunner

    from codesign import registry
    from codesign.rl.env import EnvConfig, MuscleWalkEnv
    from codesign.rl.synergy import SynergyMap, compute_synergies
    from codesign.rl.train import TrainConfig, runner_cfg
    h = registry.create("humans", human_name)
    refs = registry.create("tasks", "walk").references(h, {"trials": 2})
    from codesign.sim.compose import compiled_human
    m = compiled_human(h)
    muscles = [m.actuator(a).name for a in range(m.nu)]
    syn = compute_synergies(h, synergies, references=refs, samples=200) if synergies else SynergyMap.identity(muscles)
    env = MuscleWalkEnv(h, refs, envs, synergy=syn, cfg=EnvConfig(), torch_device=device)
    cfg = runner_cfg(TrainConfig(hidden=hidden, num_steps_per_env=steps, save_interval=10 ** 9))
    with contextlib.redirect_stdout(io.StringIO()):
        runner = OnPolicyRunner(env, cfg, log_dir=None, device=device)
        runner.learn(1)                          # warm-up iteration
        t = time.perf_counter()
        runner.learn(iterations)
        wall = time.perf_counter() - t
    # collection alone with the same policy
    import torch
    obs = env.get_observations()
    t = time.perf_counter()
    with torch.inference_mode():
        for _ in range(steps):
            obs = env.step(runner.alg.act(obs.to(device)))[0]
    coll = time.perf_counter() - t
    return {"train": iterations * steps * envs / wall, "collect": steps * envs / coll,
            "obs": env.num_obs, "act": env.num_actions}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--device", default="cpu")
    a = ap.parse_args()
    import torch
    torch.set_num_threads(a.threads)
    cases = [("myolegs", 32, 24, 20), ("myofullbody", 16, 16, 104)]
    nets = [(256, 256), (1024, 1024, 1024)]
    print(f"torch threads {a.threads}, device {a.device}; env steps/s (PPO iteration incl. update | collection only)")
    print(f"{'human':<12} {'envs':>4} {'obs':>5} {'act':>4} " + " ".join(f"{str(list(n)):>24}" for n in nets))
    for human, envs, steps, k in cases:
        cells, info = [], None
        for net in nets:
            r = measure(human, envs, steps, net, a.iterations, a.device, k)
            info = r
            cells.append(f"{r['train']:>10.0f} | {r['collect']:>10.0f}")
        print(f"{human:<12} {envs:>4} {info['obs']:>5} {info['act']:>4} " + " ".join(f"{c:>24}" for c in cells), flush=True)


if __name__ == "__main__":
    main()
