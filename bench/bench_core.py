"""Core speed, measured side by side in one run on the same compiled model:
raw mj_step steps/s of human+exo, the rollout loop's steps/s (recording every 5th step, the device
PD controller included, the human controller excluded: a no-op human), and the time to apply a new
design vector in place vs by recompiling.

    python bench/bench_core.py [--human myofullbody] [--seconds 2]
"""
import argparse
import time
import warnings

import mujoco
import numpy as np

warnings.filterwarnings("ignore")
from codesign import registry  # noqa: E402
from codesign.sim.compose import Composition  # noqa: E402
from codesign.interfaces import Controller  # noqa: E402
from codesign.sim.rollout import rollout  # noqa: E402


class Idle(Controller):
    role = "human"

    def reset(self, ctx, data, t0):
        pass

    def __call__(self, ctx, data, t):
        pass


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--human", default="myofullbody")
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per measurement")
    a = ap.parse_args()
    human = registry.create("humans", a.human)
    ref = registry.create("tasks", "walk").references(human, {"trials": 1})[0]
    comp = Composition(human, registry.create("devices", "openexo"), registry.create("interfaces", "straps"),
                       reference=ref)
    m = comp.model
    d = mujoco.MjData(m)
    n = int(a.seconds / m.opt.timestep)
    comp.reset(d, ref.pose(0.0))
    t = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    raw = n / (time.perf_counter() - t)
    pd = registry.create("controllers", "pd")
    _, meta = rollout(comp, Idle(), pd, a.seconds, stop_on_fall=False)
    loop = meta["duration_s"] / m.opt.timestep / meta["wall_s"]
    space = [dd for dd in comp.device.structure_space()]
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    k = 20
    for _ in range(k):
        comp.apply_structure({dd.name: rng.uniform(dd.lower, dd.upper) for dd in space})
        comp.reset(d, ref.pose(0.0))
    inplace = (time.perf_counter() - t) / k
    t = time.perf_counter()
    Composition(human, registry.create("devices", "openexo"), registry.create("interfaces", "straps"),
                structure={dd.name: dd.upper for dd in space}, reference=ref)
    rebuild = time.perf_counter() - t
    print(f"model: {a.human} + openexo + straps  (nv={m.nv}, nu={m.nu}, ntendon={m.ntendon})")
    print(f"raw mj_step            : {raw:9.0f} steps/s")
    print(f"rollout loop (PD+record): {loop:9.0f} steps/s   ratio loop/raw = {loop / raw:.2f}")
    print(f"apply design in place  : {1e3 * inplace:9.1f} ms (incl. reset)")
    print(f"rebuild + recompile    : {1e3 * rebuild:9.1f} ms   ratio = {rebuild / inplace:.0f}x")


if __name__ == "__main__":
    main()
