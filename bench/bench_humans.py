"""mj_step steps/s of every human model side by side (one thread, standing pose, passive muscles),
MS-Human-700 included when $CODESIGN_MS700_PATH names its folder.

    python bench/bench_humans.py [--seconds 2]
"""
import argparse
import os
import time
import warnings
from pathlib import Path

import mujoco

warnings.filterwarnings("ignore")
from codesign import registry  # noqa: E402

MS700 = os.environ.get("CODESIGN_MS700_PATH") or str(Path(__file__).resolve().parents[1].parent / "shared/models/ms_human_700")


def steps_per_s(human, seconds):
    m = human.build_spec().compile()
    d = mujoco.MjData(m)
    human.set_pose(m, d, human.default_pose())
    n = int(seconds / m.opt.timestep)
    t = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return m, n / (time.perf_counter() - t)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=2.0)
    a = ap.parse_args()
    cases = [("myolegs", {}), ("myofullbody", {})]
    if Path(MS700, "MS-Human-700.xml").is_file():
        cases += [("ms_human_700", {"path": MS700, "variant": "locomotion"}),
                  ("ms_human_700", {"path": MS700, "variant": "full"})]
    else:
        print(f"(MS-Human-700 not found at {MS700}: skipped)")
    base = None
    for name, opts in cases:
        m, sps = steps_per_s(registry.create("humans", name, **opts), a.seconds)
        base = base or sps
        label = name + (f" ({opts['variant']})" if "variant" in opts else "")
        print(f"{label:<28} nu={m.nu:4d} nv={m.nv:4d}  {sps:8.0f} steps/s  "
              f"{sps * m.opt.timestep:5.1f}x real time  ratio to myolegs {sps / base:.2f}")


if __name__ == "__main__":
    main()
