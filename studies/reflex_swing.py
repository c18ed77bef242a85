"""The reflex controller's swing module on its own, with the pelvis held in the air (a diagnostic
support, never part of a walk): from the built-in gait's right-leg lift-off, how the swing
reflexes move the leg over the reference's swing time, against the reference's hip, knee and ankle
angles.  ``fit`` searches the swing-only parameters by CMA-ES (nevergrad) on that RMS plus a small
effort term, the way Geyer & Herr tuned their modules one at a time, and writes a parameter file:
the given file with the swing parameters replaced (a start for a walking fit, not a walker).

    python studies/reflex_swing.py show --params FILE [--set JSON]
    python studies/reflex_swing.py fit --params FILE --budget 600 --out FILE
"""
from __future__ import annotations

import argparse
import json
import sys
import warnings

import mujoco
import numpy as np

warnings.filterwarnings("ignore")
from codesign.sim.setup import Setup, SetupSpec  # noqa: E402
from reflexkit import bounded_cma, parse_changes, run_main, walker_command  # noqa: E402

#: the parameters that act only in swing (the stance and tone parameters are left as they are)
SWING = ("vas_sw", "alpha_delta", "knee_sw_tgt", "flex_lead", "knee_tgt", "ankle_tgt", "K_TA", "Kp_swing_hfl",
         "Kd_swing_hfl", "Kp_swing_glu", "Kd_swing_glu", "K_BFSH_flex", "Kd_BFSH_alpha", "Kd_RF_hold",
         "K_HAM_stop", "G_BFSH_HAM", "HAM0", "K_hold_hip", "K_hold_vas", "K_hold_bfsh")
JOINTS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
LIFT_OFF = 0.62          # fraction of the reference's cycle (0 = right heel strike) at right toe-off


class SwingBench:
    def __init__(self, params):
        self.s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                                 human_controller_options={"params": params}, task_options={"trials": 1}))
        self.m, self.ctx, self.c = self.s.comp.model, self.s.comp.ctx, self.s.human_ctrl
        self.d = mujoco.MjData(self.m)
        self.ref = self.s.references[0]
        self.t0 = LIFT_OFF * self.ref.period
        self.T = (1.0 - LIFT_OFF) * self.ref.period
        root = self.m.joint(self.s.human.root_joint)
        self.ra, self.rd = int(root.qposadr[0]), int(root.dofadr[0])
        self.adr = [self.m.jnt_qposadr[self.ctx.human_joints[j]] for j in JOINTS]
        self.sign = [self.s.human.joint_sign(j) for j in JOINTS]

    def run(self, values):
        """(times, simulated angles (n, 3), reference angles (n, 3), mean squared excitation)."""
        m, d, c, ctx = self.m, self.d, self.c, self.ctx
        c.set_parameters(values)
        c.speed, speed = 0.0, c.speed             # held still: no speed error in the placement
        try:
            self.s.comp.reset(d, self.ref.pose(self.t0))
            d.qpos[self.ra + 2] += 0.3                   # both feet off the floor
            d.qvel[self.rd:self.rd + 6] = 0.0
            mujoco.mj_forward(m, d)
            hold = d.qpos[self.ra:self.ra + 7].copy()
            c.reset(ctx, d, 0.0)
            ts, sim, ref, eff = [], [], [], []
            for k in range(int(round(self.T / m.opt.timestep))):
                c(ctx, d, k * m.opt.timestep)
                mujoco.mj_step(m, d)
                d.qpos[self.ra:self.ra + 7] = hold
                d.qvel[self.rd:self.rd + 6] = 0.0
                if k % 5 == 4:
                    t = float(d.time)
                    p = self.ref.pose(self.t0 + t)
                    ts.append(t)
                    sim.append([sg * d.qpos[a] for sg, a in zip(self.sign, self.adr)])
                    ref.append([p.joints.get(j, 0.0) for j in JOINTS])
                    eff.append(float(np.mean(d.ctrl[ctx.human_actuators] ** 2)))
            return np.array(ts), np.array(sim), np.array(ref), float(np.mean(eff))
        finally:
            c.speed = speed

    def cost(self, values) -> float:
        _, sim, ref, eff = self.run(values)
        return float(np.sqrt(np.mean((sim - ref) ** 2)) + 0.5 * eff)


def _show(bench, values):
    t, sim, ref, eff = bench.run(values)
    rms = np.degrees(np.sqrt(np.mean((sim - ref) ** 2, axis=0)))
    out = {"rms_deg": dict(zip(JOINTS, rms.round(1).tolist())), "mean_sq_excitation": round(eff, 4),
           "every_50ms_sim_ref_deg": [[round(float(x), 2), *np.degrees(a).round(0).tolist(), *np.degrees(b).round(0).tolist()]
                                      for x, a, b in zip(t[4::5], sim[4::5], ref[4::5])]}
    print(json.dumps(out))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    walker_command(sub, "show")
    f = walker_command(sub, "fit", changes=False)
    f.add_argument("--budget", type=int, default=600)
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--out", required=True)
    a = ap.parse_args(argv)

    def body():
        from codesign_reflex import params as P
        base, _ = P.load(a.params)
        bench = SwingBench(a.params)
        if a.what == "show":
            _show(bench, {**base, **P.check(parse_changes(a.set), "--set", fill=False)})
            return 0
        opt, decode = bounded_cma(SWING, base, a.budget, 0.1, seed=a.seed)
        start = bench.cost(base)
        best = (start, dict(base))
        for i in range(a.budget):
            cand = opt.ask()
            vals = decode(cand)
            cost = bench.cost(vals)
            opt.tell(cand, cost)
            if cost < best[0]:
                best = (cost, vals)
            if (i + 1) % 50 == 0:
                print(f"[swing fit] {i + 1}/{a.budget} best {best[0]:.4f} (start {start:.4f})", flush=True)
        P.save(a.out, best[1], {"command": "python studies/reflex_swing.py " + " ".join(sys.argv[1:] if argv is None else argv),
                                "from": a.params, "swing_cost": best[0], "start_cost": start,
                                "note": "swing parameters fitted with the pelvis held in the air; not a walker"})
        print(f"wrote {a.out}")
        _show(bench, best[1])
    return run_main(body)

if __name__ == "__main__":
    raise SystemExit(main())
