"""The reflex legs with the pelvis on rails: can the leg circuits produce people's joint angles when
the balance is taken off them entirely?

Every physics step the reflex controller's own rails aid (option ``fit_rails`` 1: a stiff
spring-damper on the pelvis, position 20,000 N/m and 2,000 N s/m, orientation 2,000 N m/rad and 200
N m s/rad, in the world frame) pulls it along the reference gait's own pelvis path (the walk task's
variant, from its start), so the body cannot fall and its forward speed, height and orientation are
people's; only the legs are left to the reflexes.
Reported per walk: the sagittal hip, knee and ankle angles over each leg's gait cycles against the
reference's (``gait.cycle_rms``, rad), how much of the body weight the rails carry (RMS of their
vertical force over body weight: a leg that carries the body leaves them little), and the cadence.

``fit`` searches the leg circuits' parameters (``--free``, default every one but the initial state)
by CMA-ES (nevergrad) on ``cycle_rms + w_rails x rails_bw`` over ``--trials`` walks of ``--seconds``:
with no falls the search sees the legs' kinematics directly, not through survival. A low cost means
the circuits can walk people's angles while carrying the body; a high one that no setting of them
does, balance aside.

    python studies/reflex_rails.py walk --params FILE [--set JSON] [--trials 2] [--seconds 4] [--keep up,pitch]
    python studies/reflex_rails.py fit --params FILE --budget 600 --out FILE [--trials 2] [--seconds 3]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import warnings

import mujoco
import numpy as np

warnings.filterwarnings("ignore")
from codesign.analysis import gait  # noqa: E402
from codesign.errors import CodesignError  # noqa: E402
from codesign.humankit import fallen  # noqa: E402
from codesign.sim.rollout import Recorder  # noqa: E402
from codesign.sim.setup import Setup, SetupSpec  # noqa: E402
from codesign.sim.stepper import Stepper  # noqa: E402
from codesign_reflex import params as P  # noqa: E402
from codesign_reflex.controller import RAIL_AXES  # noqa: E402
from reflexkit import bounded_cma, parse_changes, run_main, walker_command  # noqa: E402

RECORD_EVERY = 10


class _AidOnly:
    """A before-step hook: the controller's fitting aids (here the rails) without its reflexes."""

    def __init__(self, controller):
        self.c = controller

    def __call__(self, ctx, data, t: float) -> None:
        self.c.fitting_aid(data, t)


def _setup(params, trials: int, keep=RAIL_AXES):
    """The walk task with the reflex legs on rails; ``keep``: the rails' components applied
    (``RAIL_AXES``), the others left free."""
    return Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                           human_controller_options={"params": params, "fit_rails": 1.0,
                                                     "fit_rails_axes": list(keep)},
                           task_options={"trials": trials}))


def walk(s, i: int, seconds: float, lift: float = 0.0, limp: bool = False) -> dict:
    """One walk on rails from variant ``i``'s start: cycle RMS (rad), rails' vertical force RMS and
    mean (BW), their mean positive power on the pelvis (W per N of body weight), cadence, the right
    leg's median stance ankle and knee (deg), and how long it walked (``walked_s``: with every axis
    kept the body cannot fall). ``lift`` (m) raises the rails (and the body) off the ground;
    ``limp``: no controller, every muscle unexcited (the physics check: hanging limp in the air, the
    rails carry the body's weight)."""
    m, ctx, c = s.comp.model, s.comp.ctx, s.human_ctrl
    d = mujoco.MjData(m)
    s.use_reference(i)
    ref = s.comp.reference
    s.comp.reset(d, ref.pose(0.0))
    if lift:
        d.qpos[m.jnt_qposadr[m.joint(ctx.human.root_joint).id] + 2] += lift
        mujoco.mj_forward(m, d)
    c.reset(ctx, d, 0.0)                 # the rails start where the body is
    if limp:
        d.act[:] = 0.0
        d.ctrl[:] = 0.0
    pelvis = m.body(ctx.human.segment_map["pelvis"]).id
    n = int(round(seconds / m.opt.timestep))
    stepper = Stepper(s.comp, [_AidOnly(c) if limp else c])
    rec = Recorder(s.comp, c, None)
    rec.capture(d, 0.0, ref.pose(0.0))
    up, error, power = [], [], []
    walked = seconds
    vel = np.zeros(6)
    for step in range(1, n + 1):
        t = (step - 1) * m.opt.timestep
        target = c.rails_target(t)
        error.append(float(np.linalg.norm(target - d.xpos[pelvis])))
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, pelvis, vel, 0)     # world frame
        if stepper.step(d, t):
            walked = t
            break
        a = c.aid()
        up.append(float(a[2]))
        power.append(float(a[:3] @ vel[3:] + a[3:] @ vel[:3]))
        if not limp and fallen(ctx, d):
            walked = step * m.opt.timestep
            break
        if step % RECORD_EVERY == 0:
            rec.capture(d, step * m.opt.timestep, ref.pose(step * m.opt.timestep))
    record, meta = rec.arrays(), rec.meta()
    meta.update(period=ref.period, ref_phase=float(ref.phase), duration_s=d.time)
    bw = float(meta["body_weight_n"])
    summary = gait.gait_summary(record, meta, warmup=min(1.0, 0.25 * seconds))
    stance = np.asarray(record.get("human_stance_r", np.zeros(len(record["t"])))) == 1.0
    joints = list(meta["human_joints"])
    q = np.degrees(np.asarray(record["human_q"]))
    out = {"trial": i, "cycle_rms_rad": round(gait.cycle_rms(record, meta), 4),
           "rails_bw": round(float(np.sqrt(np.mean(np.square(up)))) / bw, 3),
           "rails_mean_up_bw": round(float(np.mean(up)) / bw, 3),
           "pelvis_error_rms_m": round(float(np.sqrt(np.mean(np.square(error)))), 4),
           "rails_positive_power_w_per_n": round(float(np.mean(np.maximum(power, 0.0))) / bw, 3),
           "walked_s": round(walked, 3),
           "cadence_per_min": round(float(summary.get("cadence_steps_per_min", float("nan"))), 1)}
    for j in gait.SAGITTAL:
        if f"normative_rms_deg/{j}" in summary:
            out[f"{j}/rms_deg"] = round(float(summary[f"normative_rms_deg/{j}"]), 1)
            out[f"{j}/r"] = round(float(summary[f"normative_r/{j}"]), 2)
    if stance.any():
        for j in ("knee_angle_r", "ankle_angle_r"):
            out[f"{j}/stance_median_deg"] = round(float(np.median(q[stance, joints.index(j)])), 1)
    return out


def cost(rows, w_rails: float) -> float:
    vals = [r["cycle_rms_rad"] + w_rails * r["rails_bw"] for r in rows]
    return float(np.mean([v if np.isfinite(v) else 2.0 + w_rails * r["rails_bw"] for v, r in zip(vals, rows)]))


def fit(params, free, budget: int, trials: int, seconds: float, w_rails: float, step: float, out: str,
        keep=RAIL_AXES) -> dict:
    s = _setup(params, trials, keep)
    base = dict(s.human_ctrl.p)
    opt, decode = bounded_cma(free, base, budget, step, popsize=16)
    best, t0 = (float("inf"), None, None), time.time()
    for k in range(budget):
        cand = opt.ask()
        values = decode(cand)
        s.human_ctrl.set_parameters({n: values[n] for n in free})
        rows = [walk(s, i, seconds) for i in range(trials)]
        c = cost(rows, w_rails)
        opt.tell(cand, c)
        if c < best[0]:
            best = (c, values, rows)
            P.save(out, values, {"study": "reflex_rails fit", "evaluation": k, "cost": c, "rows": rows})
        if k % 20 == 0:
            print(json.dumps({"evaluation": k, "best_cost": round(best[0], 4), "best_rows": best[2],
                              "elapsed_s": round(time.time() - t0)}), flush=True)
    return {"cost": best[0], "rows": best[2]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    w = walker_command(sub, "walk")
    w.add_argument("--trials", type=int, default=2)
    w.add_argument("--seconds", type=float, default=4.0)
    w.add_argument("--keep", default=",".join(RAIL_AXES),
                   help="the rails' components applied, comma-separated (default all: " + ",".join(RAIL_AXES) + ")")
    f = walker_command(sub, "fit", changes=False)
    f.add_argument("--free", default=None, help="JSON list of parameter names (default: all but init_*)")
    f.add_argument("--budget", type=int, default=600)
    f.add_argument("--trials", type=int, default=2)
    f.add_argument("--seconds", type=float, default=3.0)
    f.add_argument("--w-rails", type=float, default=1.0, help="cost per BW of the rails' vertical force RMS")
    f.add_argument("--keep", default=",".join(RAIL_AXES), help="the rails' components applied (as for walk)")
    f.add_argument("--step", type=float, default=0.05)
    f.add_argument("--out", required=True)
    a = ap.parse_args(argv)

    keep = [k for k in a.keep.split(",") if k]

    def body():
        if a.what == "walk":
            if a.trials < 1 or a.seconds <= 0:
                raise CodesignError("--trials must be >= 1 and --seconds > 0")
            s = _setup(a.params, a.trials, keep)
            s.human_ctrl.set_parameters(parse_changes(a.set))
            for i in range(a.trials):
                print(json.dumps(walk(s, i, a.seconds)), flush=True)
        else:
            try:
                free = json.loads(a.free) if a.free else [n for n in P.NAMES if n not in P.INIT]
            except json.JSONDecodeError:
                free = None
            if not isinstance(free, list) or not free or not set(free) <= set(P.NAMES):
                raise CodesignError("--free: a JSON list of reflex parameter names")
            print(json.dumps(fit(a.params, free, a.budget, a.trials, a.seconds, a.w_rails, a.step, a.out, keep)))
    return run_main(body)


if __name__ == "__main__":
    raise SystemExit(main())
