"""Diagnostics of the reflex walker's failures (myolegs), each printing a small table:

* ``frontal``: a parameter file walked with an external frontal-plane support on the pelvis (a
  damper on the sideways pelvis speed, N per m/s, and a spring-damper on the trunk's roll, N m per
  rad) at several strengths, from two start phases: if it still falls with the frontal plane held,
  the sagittal gait fails too.  The support is a diagnostic only; it is never part of a fit.
* ``starts``: the walk task's start states over one cycle of the built-in gait: the pelvis' forward
  speed, the deepest foot-ground penetration at the reset, and the peak total foot load over the
  first 50 ms with the unfitted reflexes (an episode that starts in the floor starts with a landing
  transient).
* ``placement``: where the feet land. From each of the first ``--trials`` start states (the
  built-in gait's variants, at their start phase), the time walked, the mean forward speed, the
  median sagittal leg angle (hip to ankle, foot ahead > 0) at touch-down and at lift-off, and the
  touch-downs per minute; ``--set`` changes some parameters first (a JSON object).  A walker's
  foot lands ahead of its hip, at about the placement target ``alpha0``.
* ``posture``: how the right leg's joints sit in stance and in swing. From each start state, the
  median (5th-95th percentile) of the hip flexion, adduction and rotation, knee, ankle, subtalar
  (inversion > 0) and mtp angles in stance and in swing (deg), and each joint's share of the time
  within 2 deg of a range limit: every fitted walker stood on the foot's outer edge (subtalar at
  +12 to +16 deg, its limit +20), which the foot-roll reflex (``K_sub``) addresses.
* ``limits``: what leans on the joints' range limits. From each start state, the joints' range-limit
  torque averaged over the walk (N m/kg, the gait cost's ``limit_torque`` term per joint, the largest
  first), and in the right leg's stance the median knee moment of the muscles, of passive tissue and
  of the limit (N m, extension < 0) with the knee's median angle: a knee on its extension stop
  held there by its own extensors is a muscle-made strut, not a passive lock.
* ``falls``: how each walk ends (a trip of a swing foot scuffing behind the hip, a collapse of the
  stance knee, or a fall forward, backward or sideways), with the trunk's lean, the stance knee and
  the last touch-down's leg angle at the fall, and the count of each ending.
* ``steps``: step by step, how each walk goes: at every touch-down the time, the leg, the pelvis'
  travel and mean speed since the other leg's touch-down, the pelvis height, the trunk's pitch and
  the leg angle, with the bounces (a foot that unloads and lands again within 0.4 s) counted apart,
  and the cadence: a walk that slows to a stand before it falls is a failure of speed regulation,
  not a trip.
* ``sensitivity``: how much a walk depends on its exact start. From each start state, the walk
  time as it is and with ``--reps`` small random changes of the start's joint speeds (normal, SD
  ``--eps`` rad/s or m/s per DoF, fixed seed): a robust gait walks as long from each; a fragile one
  loses its longest walks to changes far below anything measurable.

    python studies/reflex_diagnostics.py frontal --params FILE [--seconds 8]
    python studies/reflex_diagnostics.py starts
    python studies/reflex_diagnostics.py placement --params FILE [--set JSON] [--seconds 8] [--trials 3]
    python studies/reflex_diagnostics.py posture --params FILE [--set JSON] [--seconds 8] [--trials 3]
    python studies/reflex_diagnostics.py limits --params FILE [--set JSON] [--seconds 8] [--trials 3]
    python studies/reflex_diagnostics.py falls --params FILE [--set JSON] [--seconds 30] [--trials 3]
    python studies/reflex_diagnostics.py sensitivity --params FILE [--eps 1e-5] [--reps 5] [--seconds 12] [--trials 3]
    python studies/reflex_diagnostics.py steps --params FILE [--set JSON] [--seconds 8] [--trials 3]

Every walker sub-command takes ``--planar G``: the walk with the planar fitting aid at strength G
(the controller's ``fit_planar`` option), as a planar fit graded it.  Each physics step clears the
applied forces first, as the engine's stepper does.
"""
from __future__ import annotations

import argparse
import json
import sys
import warnings

import mujoco
import numpy as np

warnings.filterwarnings("ignore")
from codesign.errors import CodesignError  # noqa: E402
from codesign.humankit import standing_heights, fallen  # noqa: E402
from codesign.sim.jobs import repeat_seed  # noqa: E402
from codesign.sim.rollout import perturb_start  # noqa: E402
from codesign.sim.setup import Setup, SetupSpec  # noqa: E402
from reflexkit import parse_changes, run_main  # noqa: E402

SUPPORTS = ((0.0, 0.0), (300.0, 0.0), (0.0, 300.0), (300.0, 300.0), (1000.0, 1000.0))


def _setup(params):
    return Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                           human_controller_options={"params": params}, task_options={"trials": 1}))


def walk_with_frontal_support(s, phase: float, seconds: float, k_lat: float, k_roll: float):
    """(time walked before a fall or the end, distance) with the support of the given strengths."""
    m, ctx, c = s.comp.model, s.comp.ctx, s.human_ctrl
    d = mujoco.MjData(m)
    s.comp.reset(d, s.references[0].pose(phase))
    c.reset(ctx, d, 0.0)
    pelvis = m.body(ctx.human.segment_map["pelvis"]).id
    hip = [ctx.human_joints[f"hip_flexion_{x}"] for x in "rl"]
    trunk = m.body(ctx.human.segment_map.get("torso", ctx.human.segment_map["pelvis"])).id
    up0 = d.xmat[trunk].reshape(3, 3).T @ np.array([0.0, 0.0, 1.0])
    root = m.joint(ctx.human.root_joint)
    dof, body = int(root.dofadr[0]), int(root.bodyid[0])
    x0 = d.qpos[:2].copy()
    for k in range(int(round(seconds / m.opt.timestep))):
        d.xfrc_applied[:] = 0.0
        c(ctx, d, k * m.opt.timestep)
        right = d.xanchor[hip[0]] - d.xanchor[hip[1]]
        right[2] = 0.0
        right /= np.linalg.norm(right)
        fwd = np.cross([0.0, 0.0, 1.0], right)
        d.xfrc_applied[pelvis, :3] += -k_lat * (d.qvel[dof:dof + 3] @ right) * right
        up = d.xmat[trunk].reshape(3, 3) @ up0
        w = d.xmat[body].reshape(3, 3) @ d.qvel[dof + 3:dof + 6]
        d.xfrc_applied[pelvis, 3:] += (k_roll * (np.cross(up, [0.0, 0.0, 1.0]) @ fwd) - 0.1 * k_roll * (w @ fwd)) * fwd
        mujoco.mj_step(m, d)
        if fallen(ctx, d):
            break
    return round(float(d.time), 2), round(float(np.linalg.norm(d.qpos[:2] - x0)), 2)


def frontal(params, seconds: float) -> list[dict]:
    s = _setup(params)
    rows = []
    for k_lat, k_roll in SUPPORTS:
        row = {"lateral_damping_n_per_mps": k_lat, "roll_stiffness_nm_per_rad": k_roll}
        for ph in (0.0, 0.5):
            row[f"walked_s_from_{ph}"], row[f"distance_m_from_{ph}"] = walk_with_frontal_support(
                s, ph, seconds, k_lat, k_roll)
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def starts(samples: int = 10) -> list[dict]:
    s = _setup("start")
    m, ctx, c = s.comp.model, s.comp.ctx, s.human_ctrl
    d = mujoco.MjData(m)
    ref = s.references[0]
    rows = []
    for t in np.arange(samples) * ref.period / samples:
        s.comp.reset(d, ref.pose(float(t)))
        depth = min((d.contact[i].dist for i in range(d.ncon)), default=0.0)
        c.reset(ctx, d, float(t))
        peak = 0.0
        for k in range(int(round(0.05 / m.opt.timestep))):
            c(ctx, d, float(t) + k * m.opt.timestep)
            mujoco.mj_step(m, d)
            mujoco.mj_forward(m, d)
            peak = max(peak, float(np.sum(c._loads(d))))
        row = {"t0_s": round(float(t), 3), "pelvis_speed_mps": round(float(ref.pose(float(t)).pelvis_velocities.get(
            "pelvis_tx", float("nan"))), 3), "deepest_penetration_mm": round(-1000.0 * float(depth), 1),
               "peak_foot_load_first_50ms_bw": round(peak, 2)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def _walker(params, changes: dict, trials: int, planar: float = 0.0, axes=None, human_options=None):
    """(setup, model, ctx, controller, data): myolegs + reflex with ``params`` and ``changes``, the
    planar fitting aid at ``planar`` (0: none) with its components ``axes`` (None: all), and the
    human's options ``human_options``."""
    options = {"params": params, **({"fit_planar": planar} if planar else {})}
    if planar and axes:
        options["fit_planar_axes"] = axes           # names, or a mapping name -> share
    s = Setup(SetupSpec(human="myolegs", human_options=human_options or {}, device=None, task="walk",
                        human_controller="reflex", human_controller_options=options,
                        task_options={"trials": trials}))
    s.human_ctrl.set_parameters(changes)
    return s, s.comp.model, s.comp.ctx, s.human_ctrl, mujoco.MjData(s.comp.model)


def _tick(m, ctx, c, d, t: float) -> None:
    """One physics step as the engine's stepper takes it: applied forces cleared (a fitting aid
    writes them anew each step), the controller, ``mj_step``."""
    d.qfrc_applied[:] = 0.0
    d.xfrc_applied[:] = 0.0
    c(ctx, d, t)
    mujoco.mj_step(m, d)


def placement(params, changes: dict, seconds: float, trials: int, planar: float = 0.0) -> list[dict]:
    s, m, ctx, c, d = _walker(params, changes, trials, planar)
    rows = []
    for i, ref in enumerate(s.references[:trials]):
        s.comp.reset(d, ref.pose(0.0))
        c.reset(ctx, d, 0.0)
        x0 = d.qpos[:2].copy()
        before = c.extras()
        prev = [before["stance_r"] == 1.0, before["stance_l"] == 1.0]
        down, up = [], []
        for k in range(int(round(seconds / m.opt.timestep))):
            _tick(m, ctx, c, d, k * m.opt.timestep)
            ex = c.extras()
            now = [ex["stance_r"] == 1.0, ex["stance_l"] == 1.0]
            row = c._buf[(c._n - 1) % c._nbuf]          # the newest sensor row: leg angles 2-3
            for side in range(2):
                if now[side] != prev[side]:
                    (down if now[side] else up).append(float(np.degrees(row[2 + side])))
            prev = now
            if fallen(ctx, d):
                break
        t = float(d.time)
        out = {"trial": i, "walked_s": round(t, 2),
               "speed_mps": round(float(np.linalg.norm(d.qpos[:2] - x0)) / max(t, 1e-9), 2),
               "touch_down_leg_angle_deg": round(float(np.median(down)), 1) if down else None,
               "lift_off_leg_angle_deg": round(float(np.median(up)), 1) if up else None,
               "touch_downs_per_min": round(60.0 * len(down) / max(t, 1e-9))}
        rows.append(out)
        print(json.dumps(out), flush=True)
    return rows


POSTURE_JOINTS = ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r", "knee_angle_r", "ankle_angle_r",
                  "subtalar_angle_r", "mtp_angle_r")


def posture(params, changes: dict, seconds: float, trials: int, planar: float = 0.0) -> list[dict]:
    s, m, ctx, c, d = _walker(params, changes, trials, planar)
    joints = [m.joint(n) for n in POSTURE_JOINTS]
    rows = []
    for i, ref in enumerate(s.references[:trials]):
        s.comp.reset(d, ref.pose(0.0))
        c.reset(ctx, d, 0.0)
        q, stance = [], []
        for k in range(int(round(seconds / m.opt.timestep))):
            _tick(m, ctx, c, d, k * m.opt.timestep)
            q.append([float(d.qpos[j.qposadr[0]]) for j in joints])
            stance.append(c.extras()["stance_r"] == 1.0)
            if fallen(ctx, d):
                break
        q, stance = np.degrees(np.array(q)), np.array(stance)
        out = {"trial": i, "walked_s": round(float(d.time), 2)}
        for col, j in enumerate(joints):
            lo, hi = np.degrees(j.range)
            for name, sel in (("stance", stance), ("swing", ~stance)):
                v = q[sel, col]
                if v.size:
                    out[f"{j.name}/{name}_deg"] = [round(float(x), 1) for x in np.percentile(v, (50, 5, 95))]
            out[f"{j.name}/at_limit"] = round(float(np.mean((q[:, col] < lo + 2) | (q[:, col] > hi - 2))), 2)
        rows.append(out)
        print(json.dumps(out), flush=True)
    return rows


def limits(params, changes: dict, seconds: float, trials: int, top: int = 6, planar: float = 0.0) -> list[dict]:
    s, m, ctx, c, d = _walker(params, changes, trials, planar)
    ids = {name: int(j) for name, j in ctx.human_joints.items()}
    row_of = np.full(m.njnt, -1, int)
    for k, j in enumerate(ids.values()):
        row_of[j] = k
    names = list(ids)
    knee = m.joint("knee_angle_r")
    kq, kd = int(knee.qposadr[0]), int(knee.dofadr[0])
    mass = float(np.sum(m.body_mass))
    rows = []
    for i, ref in enumerate(s.references[:trials]):
        s.comp.reset(d, ref.pose(0.0))
        c.reset(ctx, d, 0.0)
        acc, n, stance = np.zeros(len(names)), 0, []
        for k in range(int(round(seconds / m.opt.timestep))):
            _tick(m, ctx, c, d, k * m.opt.timestep)
            per = np.zeros(len(names))
            ne = d.nefc
            if ne:
                sel = d.efc_type[:ne] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT
                r = row_of[d.efc_id[:ne][sel]]
                ok = r >= 0
                np.add.at(per, r[ok], np.abs(d.efc_force[:ne][sel][ok]))
            acc += per
            n += 1
            if c.extras()["stance_r"] == 1.0:
                # the limit's force acts towards flexion at the extension stop: report it as a moment
                stance.append((float(d.qpos[kq]), float(d.qfrc_actuator[kd]), float(d.qfrc_passive[kd]),
                               per[row_of[knee.id]]))
            if fallen(ctx, d):
                break
        mean = acc / max(n, 1) / mass
        out = {"trial": i, "walked_s": round(float(d.time), 2),
               "limit_torque_n_m_per_kg": round(float(mean.sum()), 3),
               "largest": {names[j]: round(float(mean[j]), 3) for j in np.argsort(-mean)[:top]}}
        if stance:
            st = np.median(np.array(stance), axis=0)
            out.update({"stance_knee_deg": round(float(np.degrees(st[0])), 1),
                        "stance_knee_muscle_n_m": round(float(st[1]), 1),
                        "stance_knee_passive_n_m": round(float(st[2]), 1),
                        "stance_knee_limit_n_m": round(float(st[3]), 1)})
        rows.append(out)
        print(json.dumps(out), flush=True)
    return rows


def sensitivity(params, changes: dict, seconds: float, trials: int, eps: float, reps: int, planar: float = 0.0) -> list[dict]:
    s, m, ctx, c, d = _walker(params, changes, trials, planar)
    rows = []
    for i, ref in enumerate(s.references[:trials]):
        s.use_reference(i)
        walked = []
        for r in range(1 + reps):
            s.comp.reset(d, ref.pose(0.0))
            if r:                                   # the perturbation of fit-human --start-noise
                perturb_start(s.comp, d, eps, repeat_seed(i, r))
            c.reset(ctx, d, 0.0)
            for k in range(int(round(seconds / m.opt.timestep))):
                _tick(m, ctx, c, d, k * m.opt.timestep)
                if fallen(ctx, d):
                    break
            walked.append(round(float(d.time), 2))
        out = {"trial": i, "walked_s": walked[0], "perturbed_walked_s": walked[1:],
               "perturbed_mean_s": round(float(np.mean(walked[1:])), 2) if reps else None, "eps": eps}
        rows.append(out)
        print(json.dumps(out), flush=True)
    return rows


#: a leg's touch-down this soon after its own last one, with no other touch-down between, is a
#: bounce of the same stance (the foot unloaded below the stance threshold and landed again)
BOUNCE_S = 0.4


def steps(params, changes: dict, seconds: float, trials: int, planar: float = 0.0) -> list[dict]:
    """Step by step, how each walk goes: at every touch-down the time, the leg, the pelvis' travel
    and mean speed since the last touch-down of the other leg, the pelvis height, the trunk's pitch
    and the leg angle; bounces (a leg landing again within ``BOUNCE_S`` of its own touch-down) are
    counted, not taken as steps.  A walk that slows step by step to a stand before it falls is a
    speed regulation that fails, not a trip."""
    s, m, ctx, c, d = _walker(params, changes, trials, planar)
    pelvis = m.body(ctx.human.segment_map["pelvis"]).id
    rows = []
    for i, ref in enumerate(s.references[:trials]):
        s.use_reference(i)
        s.comp.reset(d, ref.pose(0.0))
        c.reset(ctx, d, 0.0)
        prev, table, bounces = None, [], 0
        last = {"t": 0.0, "x": d.xpos[pelvis][:2].copy(), "leg": None}
        for k in range(int(round(seconds / m.opt.timestep))):
            _tick(m, ctx, c, d, k * m.opt.timestep)
            ex = c.extras()
            st = (ex["stance_r"] == 1.0, ex["stance_l"] == 1.0)
            row = c._buf[(c._n - 1) % c._nbuf]          # the newest sensor row: leg angles 2-3, pitch 12
            for leg in range(2):
                if prev is None or not st[leg] or prev[leg]:
                    continue
                if leg == last["leg"] and d.time - last["t"] < BOUNCE_S:
                    bounces += 1
                    continue
                x = d.xpos[pelvis][:2].copy()
                dt = float(d.time - last["t"])
                dx = float(np.linalg.norm(x - last["x"]))
                table.append([round(float(d.time), 2), "RL"[leg], round(dx, 3), round(dx / max(dt, 1e-9), 2),
                              round(float(d.xpos[pelvis][2]), 3), round(float(np.degrees(row[12])), 1),
                              round(float(np.degrees(row[2 + leg])), 1)])
                last = {"t": float(d.time), "x": x, "leg": leg}
            prev = st
            if fallen(ctx, d):
                break
        t = float(d.time)
        v = [r[3] for r in table[1:]]
        out = {"trial": i, "walked_s": round(t, 2), "steps": len(table), "bounces": bounces,
               "cadence_per_min": round(60.0 * len(table) / max(t, 1e-9)),
               "speed_first_3_steps": round(float(np.mean(v[:3])), 2) if v else None,
               "speed_last_3_steps": round(float(np.mean(v[-3:])), 2) if v else None,
               "columns": ["t_s", "leg", "travel_m", "speed_m_s", "pelvis_z_m", "trunk_pitch_deg",
                           "leg_angle_deg"], "table": table}
        rows.append(out)
        print(json.dumps(out), flush=True)
    return rows


#: the last seconds before a fall in which a scuffing swing foot counts as its cause
TRIP_WINDOW_S = 0.5
#: stance knee flexion (deg) above which a fall is a collapse of the stance leg
COLLAPSE_DEG = 45.0


def falls(params, changes: dict, seconds: float, trials: int, planar: float = 0.0) -> list[dict]:
    """How each walk ends: a trip (a swinging foot loaded while behind the hip in the last
    ``TRIP_WINDOW_S``, with no touch-down ahead of the hip after it), a collapse of the stance knee
    (above ``COLLAPSE_DEG`` at the fall), or a fall forward, backward or sideways (the head's offset
    from the pelvis in the heading's frame, whichever is larger)."""
    s, m, ctx, c, d = _walker(params, changes, trials, planar)
    (pelvis, _), (head, _) = standing_heights(ctx)    # the bodies the fall test measures
    knees = [m.jnt_qposadr[m.joint(f"knee_angle_{x}").id] for x in "rl"]
    rows, kinds = [], {}
    for i, ref in enumerate(s.references[:trials]):
        s.use_reference(i)
        s.comp.reset(d, ref.pose(0.0))
        c.reset(ctx, d, 0.0)
        scuffs, downs = [], []                 # (time, leg, leg angle) of swing-foot loads, touch-downs
        prev, row = None, None
        fell = False
        for k in range(int(round(seconds / m.opt.timestep))):
            _tick(m, ctx, c, d, k * m.opt.timestep)
            ex = c.extras()
            row = c._buf[(c._n - 1) % c._nbuf]          # the newest sensor row: leg angles 2-3
            st = (ex["stance_r"] == 1.0, ex["stance_l"] == 1.0)
            for leg in range(2):
                load = ex["load_r" if leg == 0 else "load_l"]
                if not st[leg] and load > 0.05 and row[2 + leg] < 0.0:
                    scuffs.append((d.time, leg, float(row[2 + leg])))
                if prev is not None and st[leg] and not prev[leg]:
                    downs.append((d.time, leg, float(row[2 + leg])))
            prev = st
            if fallen(ctx, d):
                fell = True
                break
        t = float(d.time)
        rx, ry = (row[12], row[13]) if row is not None else (0.0, 0.0)
        off = d.xpos[head] - d.xpos[pelvis]
        hip_r, hip_l = d.xanchor[m.joint("hip_flexion_r").id], d.xanchor[m.joint("hip_flexion_l").id]
        right = (hip_r - hip_l)[:2] / max(np.linalg.norm((hip_r - hip_l)[:2]), 1e-9)
        fwd = np.array([-right[1], right[0]])
        f_off, s_off = float(off[:2] @ fwd), float(off[:2] @ right)
        stance_knee = max((np.degrees(d.qpos[knees[leg]]) for leg in range(2) if prev and prev[leg]), default=0.0)
        recent = [x for x in scuffs if x[0] > t - TRIP_WINDOW_S]
        kind = "walked"
        if fell:
            if recent and not any(dn[0] > recent[0][0] and dn[2] > 0.0 for dn in downs):
                kind = "trip"
            elif stance_knee > COLLAPSE_DEG:
                kind = "knee collapse"
            elif abs(s_off) > abs(f_off):
                kind = "sideways"
            else:
                kind = "forward" if f_off > 0 else "backward"
        kinds[kind] = kinds.get(kind, 0) + 1
        out = {"trial": i, "walked_s": round(t, 2), "end": kind,
               "head_ahead_m": round(f_off, 3), "head_sideways_m": round(s_off, 3),
               "trunk_pitch_deg": round(float(np.degrees(rx)), 1), "trunk_roll_deg": round(float(np.degrees(ry)), 1),
               "stance_knee_deg": round(float(stance_knee), 1),
               "last_touch_down_leg_angle_deg": round(float(np.degrees(downs[-1][2])), 1) if downs else None,
               "scuff_s_in_window": round(len(recent) * m.opt.timestep, 3)}
        rows.append(out)
        print(json.dumps(out), flush=True)
    print(json.dumps({"ends": kinds}), flush=True)
    return rows


def _walker_parser(sub, name: str, seconds: float = 8.0):
    """A sub-command that walks a parameter file (``--set`` changes some first) from ``--trials`` starts."""
    p = sub.add_parser(name)
    p.add_argument("--params", required=True)
    p.add_argument("--set", default="{}", help="parameters to change first, a JSON object")
    p.add_argument("--seconds", type=float, default=seconds)
    p.add_argument("--trials", type=int, default=3)
    p.add_argument("--planar", type=float, default=0.0,
                   help="walk with the planar fitting aid at this strength (the fit_planar option, 0-1)")
    return p


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    f = sub.add_parser("frontal")
    f.add_argument("--params", required=True)
    f.add_argument("--seconds", type=float, default=8.0)
    sub.add_parser("starts")
    for name in ("placement", "posture", "limits", "steps"):
        _walker_parser(sub, name)
    _walker_parser(sub, "falls", seconds=30.0)
    se = _walker_parser(sub, "sensitivity", seconds=12.0)
    se.add_argument("--eps", type=float, default=1e-5, help="SD of the start's joint-speed change")
    se.add_argument("--reps", type=int, default=5)
    a = ap.parse_args(argv)

    def body():
        if a.what == "frontal":
            frontal(a.params, a.seconds)
        elif a.what == "placement":
            placement(a.params, parse_changes(a.set), a.seconds, a.trials, planar=a.planar)
        elif a.what == "posture":
            posture(a.params, parse_changes(a.set), a.seconds, a.trials, planar=a.planar)
        elif a.what == "limits":
            limits(a.params, parse_changes(a.set), a.seconds, a.trials, planar=a.planar)
        elif a.what == "falls":
            falls(a.params, parse_changes(a.set), a.seconds, a.trials, planar=a.planar)
        elif a.what == "sensitivity":
            sensitivity(a.params, parse_changes(a.set), a.seconds, a.trials, a.eps, a.reps, planar=a.planar)
        elif a.what == "steps":
            steps(a.params, parse_changes(a.set), a.seconds, a.trials, planar=a.planar)
        else:
            starts()
    return run_main(body)

if __name__ == "__main__":
    raise SystemExit(main())
