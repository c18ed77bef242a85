"""Starting reflex gains fitted to a recorded gait: the sensor stream and the group excitations of
a walking episode of another human controller (``tracking`` by default: it walks the built-in gait
with a bounded balance aid) are recorded once; CMA-ES then chooses the reflex parameters whose
circuits, replayed on that sensor stream, give the closest group excitations.  No simulation runs
inside the search, so thousands of candidates take minutes.  The result is only a starting point
for ``codesign fit-human`` (closed loop, no aid): replaying open loop says nothing about balance.

    python -m codesign_reflex.imitate --out FILE [--seconds 6] [--budget 3000] [--human myolegs]
"""
from __future__ import annotations

import argparse
import json
import sys

import mujoco
import numpy as np

from codesign.errors import CodesignError

from . import params as P
from .controller import ReflexController
from .groups import GROUPS

NG = len(GROUPS)


def record(human: str = "myolegs", seconds: float = 6.0, controller: str = "tracking", t0: float = 0.0):
    """(sensor rows, target group excitations, reflex controller, ctx, scratch data) of one episode."""
    from codesign.api import Setup, SetupSpec, Stepper, muscle_fibres
    s = Setup(SetupSpec(human=human, device=None, task="walk", human_controller=controller,
                        task_options={"trials": 1}))
    m, ctx, ctrl = s.comp.model, s.comp.ctx, s.human_ctrl
    d = mujoco.MjData(m)
    s.comp.reset(d, s.references[0].pose(t0))
    ctrl.reset(ctx, d, t0)
    reflex = ReflexController(params="start")
    scratch = mujoco.MjData(m)                # the first state, kept as it is for the replays
    s.comp.reset(scratch, s.references[0].pose(t0))
    work = mujoco.MjData(m)
    mujoco.mj_copyData(work, m, scratch)
    reflex.reset(ctx, work, t0)
    # F0-weighted mean excitation per group: the target the group's one stimulation should match
    f0 = muscle_fibres(m, ctx.human_actuators)["F0"]
    W = reflex._W * f0[None, :]
    W = W / np.maximum(W.sum(axis=1, keepdims=True), 1e-12)
    rows, target = [], []
    n = int(round(seconds / m.opt.timestep))
    count = [0]

    def sample(ctx_, data, t):         # after the controller wrote this step's excitations
        if count[0] % reflex._every == 0:
            rows.append(reflex._sense(data).copy())
            target.append(W @ data.ctrl[ctx.human_actuators])
        count[0] += 1
    stepper = Stepper(s.comp, [ctrl, sample])
    for k in range(n):
        stepper.step(d, t0 + k * m.opt.timestep)
    return np.array(rows), np.array(target), reflex, ctx, scratch, s


def replay_loss(reflex, ctx, scratch, rows, target, values) -> float:
    """Mean squared difference of the replayed stimulations from the target excitations.  ``scratch``
    is the episode's first state, left untouched: each replay resets on a copy of it (a reset writes
    the initial activations), so the loss of given values is always the same."""
    work = mujoco.MjData(ctx.model)
    mujoco.mj_copyData(work, ctx.model, scratch)
    reflex.p.update(values)
    reflex.reset(ctx, work, 0.0)
    out = np.empty_like(target)
    for i, row in enumerate(rows):
        out[i] = reflex.replay(row)
    return float(np.mean((out - target) ** 2))


def fit(rows, target, reflex, ctx, scratch, budget: int = 3000, seed: int = 0, progress=None) -> tuple[dict, float, float]:
    import nevergrad as ng
    dims = P.dimensions()
    lo = np.array([d.lower for d in dims])
    hi = np.array([d.upper for d in dims])
    x0 = (np.array([d.default for d in dims]) - lo) / (hi - lo)
    param = ng.p.Array(init=x0, lower=0.0, upper=1.0)
    param.random_state = np.random.RandomState(seed)
    # initial step 0.1 of each range: nevergrad starts CMA at scale * 0.15 / 6 on >= 18 bounded dims
    opt = ng.optimizers.ParametrizedCMA(scale=0.1 * 6 / 0.15)(parametrization=param, budget=budget)
    names = [d.name for d in dims]

    def values(u):
        return dict(zip(names, (lo + np.clip(u, 0, 1) * (hi - lo)).tolist()))
    start = replay_loss(reflex, ctx, scratch, rows, target, values(x0))
    best = (start, x0)
    for i in range(budget):
        c = opt.ask()
        loss = replay_loss(reflex, ctx, scratch, rows, target, values(c.value))
        opt.tell(c, loss)
        if loss < best[0]:
            best = (loss, np.array(c.value))
        if progress and i % 100 == 0:
            progress(i, best[0])
    return values(best[1]), start, best[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--human", default="myolegs")
    ap.add_argument("--controller", default="tracking")
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--budget", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    try:
        rows, target, reflex, ctx, scratch, _ = record(a.human, a.seconds, a.controller)
        vals, start, best = fit(rows, target, reflex, ctx, scratch, a.budget, a.seed,
                                progress=lambda i, b: print(f"imitate: {i}/{a.budget} best MSE {b:.5f}", flush=True))
    except CodesignError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    prov = {"command": "python -m codesign_reflex.imitate " + " ".join(sys.argv[1:] if argv is None else argv),
            "recorded": {"human": a.human, "controller": a.controller, "seconds": a.seconds},
            "excitation_mse_start": start, "excitation_mse_best": best, "budget": a.budget}
    P.save(a.out, vals, prov)
    print(json.dumps({"mse_start": start, "mse_best": best, "out": a.out}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
