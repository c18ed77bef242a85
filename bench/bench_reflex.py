"""Wall seconds per simulated second of the ``reflex`` human controller on myolegs, side by side in
one run with raw ``mj_step`` of the same composed model:

* raw: ``mj_step`` alone, replaying the excitations the reflex loop wrote (same model, same inputs;
  open loop, so the replayed body takes another path once it diverges);
* reflex loop: ``mj_step`` plus the controller's call every physics step (it computes every 4 ms);
  the time inside the controller and inside ``mj_step`` are also timed on their own, so the
  controller's overhead is also given on exactly the steps it controlled;
* rollout: the whole episode path of every command (recording every 5 and every 10 steps, the
  fit's setting), whose recorder (contacts, joint loads by two RNE passes) costs more than the
  controller.

Episodes restart from the walking reference state whenever the human falls, until ``--seconds``
of simulated time are collected; configurations interleave over ``--repeat`` rounds so each sees
the shared machine's drift.  A full fit's wall time on 2 cores follows from the rollout figure.

    python bench/bench_reflex.py [--seconds 10] [--repeat 3] [--params FILE]
"""
import argparse
import time
import warnings

import mujoco
import numpy as np

warnings.filterwarnings("ignore")
from codesign.humankit import fallen  # noqa: E402
from codesign.sim.rollout import rollout  # noqa: E402
from codesign.sim.setup import Setup, SetupSpec  # noqa: E402


def loop(s, seconds):
    """(physics s, controller s, simulated s, excitation log) of the reflex loop."""
    m, ctx, c = s.comp.model, s.comp.ctx, s.human_ctrl
    d = mujoco.MjData(m)
    t_phys = t_ctrl = 0.0
    n = int(round(seconds / m.opt.timestep))
    log = np.zeros((n, m.nu))
    starts = []
    for k in range(n):
        if k == 0 or fallen(ctx, d):
            s.comp.reset(d, s.references[0].pose(0.0))
            c.reset(ctx, d, 0.0)
            starts.append(k)
        t0 = time.perf_counter()
        c(ctx, d, k * m.opt.timestep)
        t1 = time.perf_counter()
        mujoco.mj_step(m, d)
        t2 = time.perf_counter()
        t_ctrl += t1 - t0
        t_phys += t2 - t1
        log[k] = d.ctrl
    return t_phys, t_ctrl, n * m.opt.timestep, log, starts


def raw(s, log, starts):
    m, ctx = s.comp.model, s.comp.ctx
    d = mujoco.MjData(m)
    wall = 0.0
    starts = set(starts)
    for k in range(len(log)):
        if k in starts:
            s.comp.reset(d, s.references[0].pose(0.0))
        d.ctrl[:] = log[k]
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        wall += time.perf_counter() - t0
    return wall


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--params", default=None, help="reflex parameter file (default: the shipped one)")
    a = ap.parse_args()
    opts = {"params": a.params} if a.params else {}
    s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                        human_controller_options=opts, task_options={"trials": 1}))
    res = {"raw": [], "phys_in_loop": [], "loop": [], "ctrl_only": [], "rollout5": [], "rollout10": []}
    for _ in range(max(1, a.repeat)):
        tp, tc, sim, log, starts = loop(s, a.seconds)
        res["loop"].append((tp + tc) / sim)
        res["phys_in_loop"].append(tp / sim)
        res["ctrl_only"].append(tc / sim)
        res["raw"].append(raw(s, log, starts) / sim)
        for every in (5, 10):
            wall = simmed = 0.0
            while simmed < a.seconds:
                _, meta = rollout(s.comp, s.human_ctrl, None, a.seconds - simmed, record_every=every)
                wall += meta["wall_s"]
                simmed += max(meta["duration_s"], s.comp.model.opt.timestep)
            res[f"rollout{every}"].append(wall / simmed)
    best = {k: min(v) for k, v in res.items()}
    print(f"myolegs + reflex, {a.seconds:g} simulated s per round, best of {a.repeat} rounds (wall s per sim s):")
    print(f"  raw mj_step (replayed excitations)   {best['raw']:.4f}")
    print(f"  mj_step + reflex controller          {best['loop']:.4f}   {best['loop'] / best['raw']:.2f}x raw")
    print(f"    of which the controller            {best['ctrl_only']:.4f}")
    # the same steps' physics alone: the replay walks another trajectory (open loop), this one not
    print(f"    of which mj_step                   {best['phys_in_loop']:.4f}   controller overhead on the "
          f"same steps {(best['phys_in_loop'] + best['ctrl_only']) / best['phys_in_loop']:.2f}x")
    print(f"  rollout, recording every 5 steps     {best['rollout5']:.4f}   {best['rollout5'] / best['raw']:.2f}x raw")
    print(f"  rollout, recording every 10 steps    {best['rollout10']:.4f}   {best['rollout10'] / best['raw']:.2f}x raw")
    per_eval = best["rollout10"] * 12.0
    print(f"  one fit evaluation (2 s warm-up + 10 s walked, no fall): {per_eval:.1f} s; 6000 such "
          f"evaluations on 2 cores: {6000 * per_eval / 2 / 3600:.1f} h")


if __name__ == "__main__":
    main()
