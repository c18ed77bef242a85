"""Wall seconds per simulated second of the muscle-driven ``tracking`` human controller (the whole
rollout: controller QP + physics + recording), side by side: myolegs, myofullbody, and myofullbody
wearing the OpenExo (PD device controller).  One process, one gait cycle of the built-in gait each,
twice: the first episode builds the controller's reference cache (set_pose on a 10 ms grid), the
second is what every later evaluation of an optimization sees (same reference and start: the cache
is reused).

    python bench/bench_tracking.py [--cycles 1]
"""
import argparse
import warnings

warnings.filterwarnings("ignore")
from codesign.rollout import rollout  # noqa: E402
from codesign.session import Setup, SetupSpec  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=float, default=1.0)
    a = ap.parse_args()
    rows = []
    for human, device in (("myolegs", None), ("myofullbody", None), ("myofullbody", "openexo")):
        s = Setup(SetupSpec(human=human, device=device, human_controller="tracking", task_options={"trials": 1}))
        ref = s.references[0]
        ratios, reason = [], ""
        for _ in range(2):
            _, meta = rollout(s.comp, s.human_ctrl, s.device_ctrl, a.cycles * ref.period)
            ratios.append(meta["wall_s"] / max(meta["duration_s"], 1e-9))
            reason = reason or meta["reason"]
        rows.append((f"{human}{' + ' + device if device else ''}", meta["duration_s"], ratios, reason))
    base = rows[0][2][1]
    print(f"{'':<24} {'':>16}  wall s per sim s: first episode / later episodes")
    for name, sim, (first, later), reason in rows:
        print(f"{name:<24} simulated {sim:5.2f} s  {first:5.2f} / {later:5.2f}  ({later / base:.1f}x myolegs)"
              f"{'  ' + reason if reason else ''}")


if __name__ == "__main__":
    main()
