"""How the reflex walker (myolegs) turns, and how its feet hold the ground; each prints a small table.

* ``heading``: from each start state, the pelvis' heading (from the start's, counter-clockwise seen
  from above > 0) over the walk: its largest turn and when, each hip's rotation range (internal > 0),
  and the largest turn of a stance foot while it lies within 25 deg of flat; in each leg's stance,
  the muscles' median hip rotation moment (N m, internal > 0) and how often the HAB group is
  saturated; with the planar aid, its heading moment's RMS and peak. Unaided, the fitted walkers turn
  50 deg within 0.6 s, their hips on the rotation stops, where the planar aid's heading spring
  holds them (docs/reflex-human.md, "Twelfth round").
* ``slip``: how fast the loaded foot contacts slide. At every physics step each foot-floor contact
  carrying more than 50 N is followed as a material point of its foot to the next step; its
  horizontal speed, weighted by the load, over all such contacts and over those of a foot that
  barely rotates (below 0.5 rad/s: a flat foot), with the friction used (tangential over normal
  force). A Coulomb foot below its friction limit does not slide at all.
* ``lateral``: the sideways balance, step by step. At each touch-down, the margin of stability
  (Hof et al. 2005, J Biomech 38:1): the landing ankle's distance outside the extrapolated centre
  of mass (the whole body's centre of mass plus its sideways speed over ``omega0 = sqrt(g / l)``,
  ``l`` its height at the start), in the pelvis' frame; and the body's sideways speed there. A
  negative margin is a step that lands inside the extrapolated centre of mass: the body's sideways
  motion then carries it over the new stance foot. Per walk: the margins' median and smallest, the
  share of negative ones, the largest sideways speed at a touch-down, the step width (ankles
  apart at touch-down, sideways), how far the landing leg's frontal angle is from the frontal
  placement target (``alpha_f0 + c_fv v + c_fd d`` on the newest sensor row; the circuit reads it
  20 ms older), and the last three steps before the end.

    python studies/reflex_heading.py heading --params FILE [--set JSON] [--planar G --axes lat roll yaw]
    python studies/reflex_heading.py slip --params FILE [--human-options '{"foot_contact": "myosim"}']
    python studies/reflex_heading.py slip --human-controller tracking
    python studies/reflex_heading.py lateral --params FILE [--planar 1 --axes yaw lat=0.5]

Each takes ``--trials`` (start states: the built-in gait's variants), ``--seconds``,
``--human-options`` (the myo_sim human's options, e.g. its ``foot_contact``), and two run-time model
changes for diagnosis only: ``--mj-opt`` (MuJoCo options, e.g. an elliptic cone and ``impratio``)
and ``--torsion`` (torsional friction on the feet, m, which their condim 3 leaves out).
"""
from __future__ import annotations

import argparse
import json
import math
import warnings

import mujoco
import numpy as np

warnings.filterwarnings("ignore")
from codesign.errors import CodesignError  # noqa: E402
from codesign.humankit import fallen  # noqa: E402
from codesign.sim.setup import Setup, SetupSpec  # noqa: E402
from codesign_reflex.groups import GROUPS  # noqa: E402
from reflex_diagnostics import _tick, _walker as reflex_walker  # noqa: E402
from reflexkit import parse_changes, run_main  # noqa: E402

FEET = ("calcn_r", "toes_r", "calcn_l", "toes_l")
#: a contact counts as loaded above this normal force (N); a foot as flat below this rotation speed
LOADED_N, FLAT_RAD_S = 50.0, 0.5
FLAT_COS = math.cos(math.radians(25.0))


#: run-time changes to the model for a diagnostic (``--mj-opt``, ``--torsion``); none by default
MODEL_CHANGES: dict = {}


def _changed(s):
    """The walker with MODEL_CHANGES applied: ``opt`` (mjOption fields, e.g. cone, impratio,
    noslip_iterations) and ``torsion`` (m: condim 4 with this torsional friction on the feet)."""
    m = s.comp.model
    for k, v in MODEL_CHANGES.get("opt", {}).items():
        if not hasattr(m.opt, k):
            raise CodesignError(f"--mj-opt: MuJoCo has no option {k!r}")
        setattr(m.opt, k, v)
    torsion = MODEL_CHANGES.get("torsion")
    if torsion:
        for g in range(m.ngeom):
            if m.body(m.geom_bodyid[g]).name in FEET and (m.geom_contype[g] or m.geom_conaffinity[g]):
                m.geom_condim[g] = 4
                m.geom_friction[g, 1] = torsion
    return s, m, s.comp.ctx, s.human_ctrl, mujoco.MjData(m)


def _walker(params, changes: dict, trials: int, planar: float, axes, human_options: dict,
            controller: str = "reflex"):
    if controller != "reflex":                  # another human controller, with its own defaults
        return _changed(Setup(SetupSpec(human="myolegs", human_options=human_options, device=None,
                                        task="walk", human_controller=controller,
                                        task_options={"trials": trials})))
    return _changed(reflex_walker(params, changes, trials, planar, axes, human_options)[0])


def _yaw(R) -> float:
    """Heading of a body's x axis on the ground (rad)."""
    return math.atan2(R[1, 0], R[0, 0])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def heading(params, changes, seconds, trials, planar=0.0, axes=None, human_options=None) -> list[dict]:
    s, m, ctx, c, d = _walker(params, changes, trials, planar, axes, human_options or {})
    hips = [m.joint(f"hip_rotation_{x}") for x in "rl"]
    hip_j = [ctx.human_joints[f"hip_flexion_{x}"] for x in "rl"]
    calcn = [m.body(f"calcn_{x}").id for x in "rl"]
    rows = []
    for i, ref in enumerate(s.references[:trials]):
        s.comp.reset(d, ref.pose(0.0))
        c.reset(ctx, d, 0.0)
        mujoco.mj_kinematics(m, d)

        def pelvis_heading():
            r = d.xanchor[hip_j[0]] - d.xanchor[hip_j[1]]          # rightward; forward = up x right
            return math.atan2(r[0], -r[1])

        h0 = pelvis_heading()
        peak, t_peak = 0.0, 0.0
        rot = [[math.inf, -math.inf], [math.inf, -math.inf]]
        foot0 = [None, None]
        foot_turn = 0.0
        moment, saturated = [[], []], [[], []]
        aid_yaw = []
        hab = [GROUPS.index("HAB"), len(GROUPS) + GROUPS.index("HAB")]
        for k in range(int(round(seconds / m.opt.timestep))):
            _tick(m, ctx, c, d, k * m.opt.timestep)
            h = math.degrees(_wrap(pelvis_heading() - h0))
            if abs(h) > abs(peak):
                peak, t_peak = h, float(d.time)
            ex = c.extras()
            aid_yaw.append(float(c.aid()[5]))          # the planar aid's heading moment, if any
            for side in range(2):
                q = math.degrees(float(d.qpos[hips[side].qposadr[0]]) * c._qsign[6 + side])
                rot[side] = [min(rot[side][0], q), max(rot[side][1], q)]
                R = d.xmat[calcn[side]].reshape(3, 3)
                # a stance foot's heading, while it lies within 25 deg of flat (tilted further, the
                # heading of its long axis is mostly its pitch)
                on = ex["stance_r" if side == 0 else "stance_l"] == 1.0
                if on:
                    moment[side].append(float(d.qfrc_actuator[hips[side].dofadr[0]]) * c._qsign[6 + side])
                    saturated[side].append(c._stim[hab[side]] >= 0.99)
                stance = on and math.hypot(R[0, 0], R[1, 0]) > FLAT_COS
                yaw = _yaw(R)
                if stance and foot0[side] is None:
                    foot0[side] = yaw
                elif stance:
                    foot_turn = max(foot_turn, abs(math.degrees(_wrap(yaw - foot0[side]))))
                else:
                    foot0[side] = None
            if fallen(ctx, d):
                break
        out = {"trial": i, "walked_s": round(float(d.time), 2), "peak_turn_deg": round(peak, 1),
               "peak_turn_at_s": round(t_peak, 2),
               "hip_rotation_r_deg": [round(v, 1) for v in rot[0]],
               "hip_rotation_l_deg": [round(v, 1) for v in rot[1]],
               "stance_foot_turn_max_deg": round(foot_turn, 1)}
        if planar:
            out["aid_yaw_moment_nm"] = {"rms": round(float(np.sqrt(np.mean(np.square(aid_yaw)))), 1),
                                        "peak": round(float(np.max(np.abs(aid_yaw))), 1)}
        for side, x in enumerate("rl"):
            if moment[side]:
                out[f"stance_hip_rotation_moment_{x}_nm"] = round(float(np.median(moment[side])), 1)
                out[f"stance_HAB_saturated_{x}"] = round(float(np.mean(saturated[side])), 2)
        rows.append(out)
        print(json.dumps(out), flush=True)
    return rows


def slip(params, changes, seconds, trials, planar=0.0, axes=None, human_options=None,
         controller: str = "reflex") -> list[dict]:
    s, m, ctx, c, d = _walker(params, changes, trials, planar, axes, human_options or {}, controller)
    feet = {g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name in FEET}
    f6, w6 = np.zeros(6), np.zeros(6)
    rows = []
    for i, ref in enumerate(s.references[:trials]):
        s.comp.reset(d, ref.pose(0.0))
        c.reset(ctx, d, 0.0)
        speed, load, flat, used = [], [], [], []
        for k in range(int(round(seconds / m.opt.timestep))):
            points = []
            for j in range(d.ncon):
                con = d.contact[j]
                g = con.geom2 if con.geom2 in feet else (con.geom1 if con.geom1 in feet else None)
                if g is None:
                    continue
                mujoco.mj_contactForce(m, d, j, f6)
                if f6[0] < LOADED_N:
                    continue
                b = int(m.geom_bodyid[g])
                mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, w6, 0)
                R = d.xmat[b].reshape(3, 3)
                points.append((b, R.T @ (con.pos - d.xpos[b]), con.pos.copy(), float(f6[0]),
                               float(np.linalg.norm(w6[:3])) < FLAT_RAD_S, float(np.hypot(f6[1], f6[2]) / f6[0])))
            _tick(m, ctx, c, d, k * m.opt.timestep)
            for b, local, p0, fn, is_flat, mu in points:    # the same material point, one step on
                v = (d.xpos[b] + d.xmat[b].reshape(3, 3) @ local - p0) / m.opt.timestep
                speed.append(float(np.hypot(v[0], v[1])))
                load.append(fn)
                flat.append(is_flat)
                used.append(mu)
            if fallen(ctx, d):
                break
        speed, load, flat, used = map(np.array, (speed, load, flat, used))
        out = {"trial": i, "walked_s": round(float(d.time), 2), "loaded_contacts": int(speed.size)}
        for name, sel in (("all", np.ones(speed.size, bool)), ("flat_foot", flat)):
            if sel.any():
                out[f"{name}_slip_mm_s"] = {"load_weighted_mean": round(1e3 * float(np.average(speed[sel], weights=load[sel]))),
                                            "median": round(1e3 * float(np.median(speed[sel]))),
                                            "p90": round(1e3 * float(np.percentile(speed[sel], 90)))}
                out[f"{name}_friction_used_median"] = round(float(np.median(used[sel])), 2)
        rows.append(out)
        print(json.dumps(out), flush=True)
    return rows


def margin_of_stability(com, com_vel, ankle, right, omega0: float, side: int) -> float:
    """Hof's margin (m): the ankle's distance outside the extrapolated centre of mass along the
    pelvis' rightward axis ``right`` (``side`` 0: a right foot, outside is rightward; 1: left)."""
    xcom = float(np.dot(com[:2], right[:2])) + float(np.dot(com_vel[:2], right[:2])) / omega0
    a = float(np.dot(ankle[:2], right[:2]))
    return a - xcom if side == 0 else xcom - a


def lateral(params, changes, seconds, trials, planar=0.0, axes=None, human_options=None) -> list[dict]:
    s, m, ctx, c, d = _walker(params, changes, trials, planar, axes, human_options or {})
    hip_j = [m.joint(f"hip_flexion_{x}").id for x in "rl"]
    ank_j = [m.joint(f"ankle_angle_{x}").id for x in "rl"]
    root = int(m.body_rootid[m.body(s.human.segment_map["pelvis"]).id])
    p = c.parameter_values()
    rows = []
    for i, ref in enumerate(s.references[:trials]):
        s.comp.reset(d, ref.pose(0.0))
        c.reset(ctx, d, 0.0)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        omega0 = math.sqrt(-m.opt.gravity[2] / float(d.subtree_com[root][2]))
        ex = c.extras()
        prev = (ex["stance_r"] == 1.0, ex["stance_l"] == 1.0)
        steps = []            # (time, leg, margin m, sideways speed m/s, width m, target rad, leg rad)
        for k in range(int(round(seconds / m.opt.timestep))):
            _tick(m, ctx, c, d, k * m.opt.timestep)
            ex = c.extras()
            now = (ex["stance_r"] == 1.0, ex["stance_l"] == 1.0)
            for side in range(2):
                if now[side] and not prev[side]:
                    mujoco.mj_subtreeVel(m, d)
                    r = d.xanchor[hip_j[0]] - d.xanchor[hip_j[1]]
                    r = np.array([r[0], r[1]]) / max(float(np.hypot(r[0], r[1])), 1e-9)
                    mos = margin_of_stability(d.subtree_com[root], d.subtree_linvel[root],
                                              d.xanchor[ank_j[side]], r, omega0, side)
                    width = float(np.dot((d.xanchor[ank_j[0]] - d.xanchor[ank_j[1]])[:2], r))
                    row = c._buf[(c._n - 1) % c._nbuf]          # the newest sensor row
                    v_out = row[15] if side == 0 else -row[15]
                    target = p["alpha_f0"] + p["c_fv"] * v_out + p["c_fd"] * row[16 + side]
                    steps.append((float(d.time), "rl"[side], mos,
                                  float(np.dot(d.subtree_linvel[root][:2], r)), width, target, float(row[4 + side])))
            prev = now
            if fallen(ctx, d):
                break
        out = {"trial": i, "walked_s": round(float(d.time), 2), "steps": len(steps)}
        if steps:
            mos = np.array([x[2] for x in steps])
            out.update({"margin_cm_median": round(100 * float(np.median(mos)), 1),
                        "margin_cm_min": round(100 * float(mos.min()), 1),
                        "negative_share": round(float(np.mean(mos < 0)), 2),
                        "sideways_speed_max_mps": round(max(abs(x[3]) for x in steps), 2),
                        "step_width_cm_median": round(100 * float(np.median([x[4] for x in steps])), 1),
                        "placement_error_deg_median": round(float(np.degrees(np.median([abs(x[6] - x[5]) for x in steps]))), 1),
                        "last_steps": [{"t": round(t, 2), "leg": leg, "margin_cm": round(100 * mg, 1),
                                        "sideways_mps": round(v, 2), "target_deg": round(math.degrees(tg), 1),
                                        "leg_deg": round(math.degrees(a), 1)}
                                       for t, leg, mg, v, _, tg, a in steps[-3:]]})
        rows.append(out)
        print(json.dumps(out), flush=True)
    return rows


def _axes_arg(items):
    """``--axes``: names (each whole) or name=share items (a mapping), as ``fit_planar_axes`` takes."""
    if not items or not any("=" in x for x in items):
        return items
    out = {}
    for x in items:
        name, _, share = x.partition("=")
        try:
            out[name] = float(share) if share else 1.0
        except ValueError:
            raise CodesignError(f"--axes: {x!r} is not NAME or NAME=SHARE") from None
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=("heading", "slip", "lateral"))
    ap.add_argument("--params", default=None, help="a reflex parameter file (default: the shipped one)")
    ap.add_argument("--human-controller", default="reflex",
                    help="slip only: another human controller (e.g. tracking, with its fitting aid)")
    ap.add_argument("--set", default="{}", help="parameters to change first, a JSON object")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--planar", type=float, default=0.0, help="the planar fitting aid's strength (0: none)")
    ap.add_argument("--axes", nargs="+", default=None, help="the planar aid's components kept (lat roll yaw), or NAME=SHARE each")
    ap.add_argument("--human-options", default="{}", help="the human's options, a JSON object")
    ap.add_argument("--mj-opt", default="{}", help="MuJoCo options changed at run time, a JSON object "
                    '(e.g. {"cone": 1, "impratio": 10})')
    ap.add_argument("--torsion", type=float, default=0.0,
                    help="torsional friction on the feet (m; condim 4), set at run time (0: as built)")
    a = ap.parse_args(argv)

    def body():
        try:
            ho = json.loads(a.human_options)
            MODEL_CHANGES["opt"] = json.loads(a.mj_opt)
        except json.JSONDecodeError as e:
            raise CodesignError(f"--human-options / --mj-opt: not JSON: {e}") from None
        if a.torsion < 0:
            raise CodesignError("--torsion must be >= 0")
        MODEL_CHANGES["torsion"] = a.torsion
        axes = _axes_arg(a.axes)
        if a.what == "heading":
            heading(a.params, parse_changes(a.set), a.seconds, a.trials, a.planar, axes, ho)
        elif a.what == "lateral":
            lateral(a.params, parse_changes(a.set), a.seconds, a.trials, a.planar, axes, ho)
        else:
            slip(a.params, parse_changes(a.set), a.seconds, a.trials, a.planar, axes, ho, a.human_controller)
    return run_main(body)


if __name__ == "__main__":
    raise SystemExit(main())
