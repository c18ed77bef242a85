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

    python bench/bench_tracking.py [--cycles 1] [--repeat 3]
"""
import argparse
import warnings

import numpy as np

warnings.filterwarnings("ignore")
from codesign import registry  # noqa: E402
from codesign.sim.rollout import rollout  # noqa: E402
from codesign.sim.setup import Setup, SetupSpec  # noqa: E402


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
    sims, reasons = [0.0] * len(configs), [""] * len(configs)
    repeat = max(1, a.repeat)
    for rep in range(1 + repeat):        # rep 0: the first episode (cache build)
        for i, s in enumerate(setups):
            _, meta = rollout(s.comp, s.human_ctrl, s.device_ctrl, a.cycles * s.references[0].period)
            ratios[i].append(meta["wall_s"] / max(meta["duration_s"], 1e-9))
            sims[i], reasons[i] = meta["duration_s"], reasons[i] or meta["reason"]
    base = min(ratios[0][1:])
    print(f"{'':<32} {'':>16}  wall s per sim s: first episode / later episodes best, median of {repeat}")
    for (h, d, low), r, sim, reason in zip(configs, ratios, sims, reasons):
        later = r[1:]
        name = f"{h}{' low-aid' if low else ''}{' + ' + d if d else ''}"
        print(f"{name:<32} simulated {sim:5.2f} s  {r[0]:5.2f} / {min(later):5.2f}, {float(np.median(later)):5.2f}"
              f"  ({min(later) / base:.1f}x myolegs){'  ' + reason if reason else ''}")


if __name__ == "__main__":
    main()
