"""Wall seconds per simulated second of the muscle-driven ``tracking`` human controller (the whole
rollout: controller QP + physics + recording), side by side: myolegs, myofullbody with the
controller's own defaults (balance aid capped at 40 N, the adapted gait's 6.9 deg trunk lean), the
full body's low-aid walking that the setup commands default to (8 N, 30 deg:
``registry.apply_spec_defaults``), and the same wearing the OpenExo (PD device controller).  One process, one gait cycle of the built-in gait each,
twice: the first episode builds the controller's reference cache (set_pose on a 10 ms grid), the
second is what every later evaluation of an optimization sees (same reference and start: the cache
is reused).  The shared machine's speed drifts by 10-20 % between minutes, so later episodes are
repeated (``--repeat``) and the best and the median are printed; configurations interleave so each
sees the same drift.

Beside each, raw ``mj_step`` of the same composed model, replaying the inputs the controller wrote
(excitations and the aid) from the same start: the controller's overhead as a ratio, measured in
the same run.

    python bench/bench_tracking.py [--cycles 1] [--repeat 3]
"""
import argparse
import time
import warnings

import mujoco

import numpy as np

warnings.filterwarnings("ignore")
from codesign import registry  # noqa: E402
from codesign.sim.rollout import rollout  # noqa: E402
from codesign.sim.setup import Setup, SetupSpec  # noqa: E402


class _Logged:
    """The human controller, logging what it wrote each physics step (excitations and the aid's
    generalized force) so the same inputs can be replayed through raw ``mj_step``."""

    def __init__(self, ctrl):
        self.ctrl, self.log = ctrl, []

    def __getattr__(self, name):
        return getattr(self.ctrl, name)

    def reset(self, ctx, data, t0):
        self.log = []
        return self.ctrl.reset(ctx, data, t0)

    def __call__(self, ctx, data, t):
        self.ctrl(ctx, data, t)
        self.log.append((data.ctrl.copy(), data.qfrc_applied.copy()))


def raw_step(s, log) -> float:
    """Wall s of raw ``mj_step`` of the same composed model, from the episode's start state with
    the logged inputs (open loop: the device's torque comes from the logged ctrl too)."""
    m = s.comp.model
    d = mujoco.MjData(m)
    s.comp.reset(d, s.references[0].pose(0.0))
    wall = 0.0
    for ctrl, qfrc in log:
        d.ctrl[:] = ctrl
        d.qfrc_applied[:] = qfrc
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        wall += time.perf_counter() - t0
    return wall


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3, help="later episodes per configuration")
    a = ap.parse_args()
    configs = [("myolegs", None, False), ("myofullbody", None, False), ("myofullbody", None, True),
               ("myofullbody", "openexo", True)]
    specs = [SetupSpec(human=h, device=d, human_controller="tracking", task_options={"trials": 1})
             for h, d, _ in configs]
    setups = [Setup(registry.apply_spec_defaults(s) if low else s) for s, (_, _, low) in zip(specs, configs)]
    ratios = [[] for _ in configs]
    raws = [[] for _ in configs]
    sims, reasons = [0.0] * len(configs), [""] * len(configs)
    repeat = max(1, a.repeat)
    for rep in range(1 + repeat):        # rep 0: the first episode (cache build)
        for i, s in enumerate(setups):
            logged = _Logged(s.human_ctrl)
            _, meta = rollout(s.comp, logged, s.device_ctrl, a.cycles * s.references[0].period)
            sim = max(meta["duration_s"], 1e-9)
            ratios[i].append(meta["wall_s"] / sim)
            raws[i].append(raw_step(s, logged.log) / sim)
            sims[i], reasons[i] = meta["duration_s"], reasons[i] or meta["reason"]
    base = min(ratios[0][1:])
    print(f"{'':<32} {'':>16}  wall s per sim s: first episode / later episodes best, median of {repeat};"
          " raw mj_step of the same model and inputs (best)")
    for (h, d, low), r, raw, sim, reason in zip(configs, ratios, raws, sims, reasons):
        later = r[1:]
        name = f"{h}{' low-aid' if low else ''}{' + ' + d if d else ''}"
        print(f"{name:<32} simulated {sim:5.2f} s  {r[0]:5.2f} / {min(later):5.2f}, {float(np.median(later)):5.2f}"
              f"  ({min(later) / base:.1f}x myolegs)   raw {min(raw):.3f}: rollout {min(later) / min(raw):.1f}x raw"
              f"{'  ' + reason if reason else ''}")


if __name__ == "__main__":
    main()
