"""A start for the reflex walker's fit by closed-loop imitation over short horizons ("multiple
shooting"): from ``--phases`` states spread over the built-in gait's cycle (each trial's reference
variant), the reflexes walk ``--horizon`` seconds, and the cost is how far the body's sagittal and
frontal angles, pelvis height and forward speed stray from the reference over that time, plus a
small effort term; a fall inside a horizon costs its remaining time.  Short horizons keep the
search away from the falls that dominate long episodes, so CMA-ES (nevergrad) can pull the gains
towards a gait with the reference's kinematics.  The result is a start for ``codesign fit-human``
(which then fits the gait cost with no kinematic term), not a walker.

    python studies/reflex_shooting.py --params FILE --budget 1500 --out FILE [--phases 8] [--horizon 0.4]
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
from codesign.humankit import fallen  # noqa: E402
from codesign.sim.setup import Setup, SetupSpec  # noqa: E402
from reflexkit import bounded_cma, run_main  # noqa: E402

JOINTS = ("hip_flexion", "knee_angle", "ankle_angle", "hip_adduction")
PELVIS = ("pelvis_tilt", "pelvis_list")


class Shooting:
    def __init__(self, params, phases: int, horizon: float, variants: int):
        self.s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                                 human_controller_options={"params": params},
                                 task_options={"trials": variants}))
        self.m, self.ctx, self.c = self.s.comp.model, self.s.comp.ctx, self.s.human_ctrl
        self.d = mujoco.MjData(self.m)
        self.h = self.s.human
        self.starts = [(ref, (k + 0.5 * (i % 2)) / phases * ref.period)
                       for i, ref in enumerate(self.s.references[:variants]) for k in range(phases)]
        self.horizon = horizon
        J = self.ctx.human_joints
        self.names = [f"{j}_{s}" for j in JOINTS for s in "rl"]
        self.adr = np.array([self.m.jnt_qposadr[J[n]] for n in self.names])
        self.sign = np.array([self.h.joint_sign(n) for n in self.names])
        root = self.m.joint(self.h.root_joint)
        self.ra, self.rd = int(root.qposadr[0]), int(root.dofadr[0])
        self.pelvis = self.m.body(self.h.segment_map["pelvis"]).id

    def run(self, values) -> tuple[float, dict]:
        m, d, c = self.m, self.d, self.c
        c.set_parameters(values)
        n = int(round(self.horizon / m.opt.timestep))
        errs, fall_s, eff = [], 0.0, []
        for ref, t0 in self.starts:
            self.s.comp.reset(d, ref.pose(t0))
            c.reset(self.ctx, d, 0.0)
            z0 = float(d.xpos[self.pelvis][2]) - float(ref.pose(t0).pelvis.get("pelvis_ty", 0.0))
            for k in range(n):
                c(self.ctx, d, k * m.opt.timestep)
                mujoco.mj_step(m, d)
                if k % 5 == 4:
                    p = ref.pose(t0 + float(d.time))
                    q = self.sign * d.qpos[self.adr]
                    e = q - np.array([p.joints.get(nm, 0.0) for nm in self.names])
                    dz = (float(d.xpos[self.pelvis][2]) - z0) - float(p.pelvis.get("pelvis_ty", 0.0))
                    v = float(np.hypot(d.qvel[self.rd], d.qvel[self.rd + 1]))
                    dv = v - float(p.pelvis_velocities.get("pelvis_tx", v))
                    errs.append(np.concatenate([e, [dz / 0.1, dv / 1.0]]))
                    eff.append(float(np.mean(d.ctrl[self.ctx.human_actuators] ** 2)))
                if fallen(self.ctx, d):
                    fall_s += (n - k) * m.opt.timestep
                    break
        E = np.array(errs)
        rms = float(np.sqrt(np.mean(E ** 2))) if len(E) else 1.0
        cost = rms + 0.5 * float(np.mean(eff)) + 5.0 * fall_s / (self.horizon * len(self.starts))
        return cost, {"rms": rms, "effort": float(np.mean(eff)), "fallen_fraction": fall_s / (self.horizon * len(self.starts))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", required=True)
    ap.add_argument("--budget", type=int, default=1500)
    ap.add_argument("--phases", type=int, default=8)
    ap.add_argument("--variants", type=int, default=2)
    ap.add_argument("--horizon", type=float, default=0.4)
    ap.add_argument("--step", type=float, default=0.1, help="CMA's initial step, a fraction of each range")
    ap.add_argument("--popsize", type=int, default=24)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)

    def body():
        from codesign_reflex import params as P
        base, _ = P.load(a.params)
        sh = Shooting(a.params, a.phases, a.horizon, a.variants)
        opt, decode = bounded_cma(P.NAMES, base, a.budget, a.step, a.popsize, a.seed)
        start, info0 = sh.run(base)
        best = (start, dict(base), info0)
        t0 = time.time()
        for i in range(a.budget):
            cand = opt.ask()
            vals = decode(cand)
            cost, info = sh.run(vals)
            opt.tell(cand, cost)
            if cost < best[0]:
                best = (cost, vals, info)
            if (i + 1) % 50 == 0:
                print(f"[shooting] {i + 1}/{a.budget} best {best[0]:.4f} {json.dumps({k: round(v, 4) for k, v in best[2].items()})}"
                      f" (start {start:.4f}) {time.time() - t0:.0f} s", flush=True)
                P.save(a.out, best[1], {"command": "python studies/reflex_shooting.py " + " ".join(sys.argv[1:] if argv is None else argv),
                                        "from": a.params, "cost": best[0], "terms": best[2], "start_cost": start,
                                        "evaluations": i + 1, "note": "closed-loop imitation over short horizons: a start for fit-human, not a walker"})
        print(f"wrote {a.out}")
    return run_main(body)

if __name__ == "__main__":
    raise SystemExit(main())
