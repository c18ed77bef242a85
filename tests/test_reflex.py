"""The reflex human controller: nothing but muscles act (read back every step), the stance/swing
switch follows foot load, positive force feedback raises soleus excitation with its force, every
leg muscle is driven through a group, and bad parameter files are one-line errors."""
import json
import sys

import math

import mujoco
import numpy as np
import pytest

from codesign.errors import CodesignError
from codesign.modeltools import lowest_point, subtree_bodies
from codesign.sim.setup import Setup, SetupSpec
from codesign_reflex import params as P
from codesign_reflex.controller import SHIPPED, ReflexController
from codesign_reflex.groups import GROUPS, assign
from codesign_reflex.law import GF

from conftest import run_cli


@pytest.fixture(scope="module")
def setup():
    return Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                           human_controller_options={"params": "start"}))


def _fresh(setup, pose=None, **options):
    """(model, data, controller): the starting values (and ``options``) reset at ``pose`` (the
    first reference's start)."""
    m = setup.comp.model
    d = mujoco.MjData(m)
    setup.comp.reset(d, pose or setup.references[0].pose(0.0))
    ctrl = ReflexController(params="start", **options)
    ctrl.reset(setup.comp.ctx, d, 0.0)
    return m, d, ctrl


def _aid_rows(m, ctx, d, ctrl, pel, steps: int) -> np.ndarray:
    """The aid (``aid()``, force and moment) over ``steps`` physics steps, each checked to be
    exactly what the controller applied on the pelvis, with no generalized force applied."""
    rows = []
    for step in range(steps):
        d.qfrc_applied[:] = 0.0
        d.xfrc_applied[:] = 0.0
        ctrl(ctx, d, step * m.opt.timestep)
        a = ctrl.aid()
        np.testing.assert_allclose(a, d.xfrc_applied[pel], atol=1e-9)
        assert not np.any(d.qfrc_applied)
        rows.append(a)
        mujoco.mj_step(m, d)
    return np.array(rows)


def test_every_leg_muscle_has_a_group(setup):
    m = setup.comp.model
    names = [m.actuator(a).name for a in setup.comp.ctx.human_actuators]
    idx, left_out = assign(names)
    assert left_out == [] and (idx >= 0).all()
    # both legs, all eleven groups, each with at least one muscle
    assert sorted(set(idx.tolist())) == list(range(2 * len(GROUPS)))


def test_aid_is_exactly_zero_every_step(setup):
    m, d, ctrl = _fresh(setup)
    ctx = setup.comp.ctx
    bodies = sorted(subtree_bodies(m, m.jnt_bodyid[m.joint(ctx.human.root_joint).id]))
    for step in range(750):               # 1.5 s: stance, swing and the first fall if any
        d.qfrc_applied[:] = 0.0
        d.xfrc_applied[:] = 0.0
        ctrl(ctx, d, step * m.opt.timestep)
        assert not np.any(d.qfrc_applied), f"step {step}: qfrc_applied touched"
        assert not np.any(d.xfrc_applied[bodies]), f"step {step}: xfrc_applied touched"
        assert not np.any(ctrl.aid())
        mujoco.mj_step(m, d)
    # and it did drive the muscles (excitations vary, within MuJoCo's 0-1)
    u = d.ctrl[ctx.human_actuators]
    assert u.min() >= 0.01 - 1e-12 and u.max() <= 1.0 and np.ptp(u) > 0.05


def test_stance_swing_switch_follows_foot_load(setup):
    """Feet on the floor: both legs in stance; the same body lifted 0.3 m: both in swing."""
    m, d, ctrl = _fresh(setup, setup.human.default_pose())
    ctx = setup.comp.ctx
    for step in range(40):
        ctrl(ctx, d, step * m.opt.timestep)
        mujoco.mj_step(m, d)
    ex = ctrl.extras()
    assert ex["load_r"] > 0.2 and ex["load_l"] > 0.2
    assert ex["stance_r"] == 1.0 and ex["stance_l"] == 1.0
    root = m.joint(ctx.human.root_joint)
    d.qpos[root.qposadr[0] + 2] += 0.3
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    for step in range(40, 60):
        ctrl(ctx, d, step * m.opt.timestep)
        mujoco.mj_step(m, d)
    ex = ctrl.extras()
    assert ex["load_r"] == 0.0 and ex["load_l"] == 0.0
    assert ex["stance_r"] == 0.0 and ex["stance_l"] == 0.0


def _stance_after_unloading(setup, unloaded_ticks, **params):
    """The right leg's stance flag, tick by tick, replaying a loaded stance (right foot 0.8 BW,
    left in the air) whose load drops to 0 for ``unloaded_ticks`` ticks and comes back."""
    _, _, ctrl = _fresh(setup)
    ctrl.p.update(params)
    ctrl._phase, ctrl._n = None, 0
    ctrl._buf[:] = 0.0
    row = np.zeros(ctrl._buf.shape[1])
    row[GF + 2 * len(GROUPS):] = 1.0
    row[0], row[1] = 0.8, 0.0
    loads = [0.8] * (ctrl._nbuf + 2) + [0.0] * unloaded_ticks + [0.8] * (ctrl._nbuf + 2)
    out = []
    for load in loads:
        row[0] = load
        ctrl.replay(row)
        out.append(ctrl._info[0])
    return np.array(out), ctrl._tick_dt


def test_compiled_planar_aid_is_mujocos_rotation_arithmetic():
    """The compiled planar aid's rotation error is mju_mat2Quat + mju_quat2Vel's (every branch of the
    matrix-to-quaternion conversion, small and large angles), and its force and moment are the
    aid's formula (sideways spring-damper, roll and heading spring-damper, pitch removed)."""
    from codesign_reflex import law
    rng = np.random.default_rng(3)
    out = np.zeros(3)
    for k in range(200):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = (1e-6, 0.3, 1.6, 2.5, 3.1)[k % 5] * rng.choice((-1, 1))
        q = np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        q2, ref = np.zeros(4), np.zeros(3)
        mujoco.mju_mat2Quat(q2, R)
        mujoco.mju_quat2Vel(ref, q2, 1.0)
        law.rotation_vector(R.reshape(3, 3), out)
        assert np.allclose(out, ref, atol=1e-9), (angle, out, ref)
    # the force and moment against the formula, on random states
    for _ in range(20):
        g, lat = 0.7, np.array([0.6, 0.8, 0.0])
        p, vel, w_local = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        Rs = []
        for _r in range(3):
            qq = rng.normal(size=4)
            M = np.zeros(9)
            mujoco.mju_quat2Mat(M, qq / np.linalg.norm(qq))
            Rs.append(M.reshape(3, 3))
        R, R0, Rroot = Rs
        xfrc, aid, err = np.zeros(6), np.zeros(6), np.zeros(3)
        law.planar_aid(xfrc, aid, g, p, vel, lat, 0.2, R, R0, Rroot, w_local, err)
        q2, e = np.zeros(4), np.zeros(3)
        mujoco.mju_mat2Quat(q2, (R @ R0.T).ravel())
        mujoco.mju_quat2Vel(e, q2, 1.0)
        tau = -g * (400.0 * e + 40.0 * (Rroot @ w_local))
        tau -= (tau @ lat) * lat
        f = -g * (2000.0 * (p @ lat - 0.2) + 300.0 * (vel @ lat))
        assert np.allclose(xfrc, np.r_[f * lat, tau], atol=1e-9) and np.allclose(aid, xfrc, atol=0)


def test_lift_off_waits_lift_ms_of_unloading(setup):
    """lift_ms 0 (the starting value): one unloaded tick ends the stance (a bounce flips the leg to
    swing); with lift_ms the stance holds through shorter unloadings and ends after longer ones."""
    flags, dt = _stance_after_unloading(setup, 1)
    assert flags[0] == 1.0 and flags.min() == 0.0                 # as before: the bounce is a lift-off
    held, _ = _stance_after_unloading(setup, 2, lift_ms=3.5 * dt * 1e3)
    assert held.min() == 1.0                                       # 2 ticks < 3.5 ticks: still stance
    ended, _ = _stance_after_unloading(setup, 6, lift_ms=3.5 * dt * 1e3)
    first = int(np.argmin(ended))
    assert ended.min() == 0.0 and np.all(ended[:first] == 1.0)
    # the unloading reaches the circuits after the short delay; then 4 ticks (> 3.5) before lift-off
    onset = int(np.argmin(flags))
    assert first - onset == 4


def test_positive_force_feedback_raises_soleus_excitation(setup):
    """Standing (stance): soleus excitation grows with the soleus group's force; in the air (swing)
    the same force does not excite it."""
    ctx = setup.comp.ctx
    m = setup.comp.model
    sol = [i for i, a in enumerate(ctx.human_actuators) if m.actuator(a).name == "soleus_r"][0]
    sol_act = m.actuator_actadr[ctx.human_actuators[sol]]

    def excitation(act, lift):
        _, d, ctrl = _fresh(setup, setup.human.default_pose())
        ctrl.p["G_SOL"] = 1.5
        if lift:
            d.qpos[m.joint(ctx.human.root_joint).qposadr[0] + 2] += 0.3
        for step in range(30):            # longer than the 20 ms ankle delay
            d.act[sol_act] = act          # hold the soleus' activation, so its force is set
            d.qvel[:] = 0.0
            mujoco.mj_forward(m, d)
            ctrl(ctx, d, step * m.opt.timestep)
        return float(d.ctrl[ctx.human_actuators[sol]])
    low, high = excitation(0.05, False), excitation(0.8, False)
    assert high > low + 0.05
    assert excitation(0.8, True) == pytest.approx(excitation(0.05, True), abs=1e-9)


def _replayed(setup, row_updates, group="SOL", ramp=None, **params):
    """The right ``group``'s stimulation after a sensor row held longer than every delay; ``ramp``
    (column -> rate per s): those columns grow at that rate from their value, tick by tick."""
    _, _, ctrl = _fresh(setup)
    ctrl.p.update(params)
    ctrl._phase, ctrl._n = None, 0
    ctrl._buf[:] = 0.0
    row = np.zeros(ctrl._buf.shape[1])
    row[GF + 2 * len(GROUPS):] = 1.0                  # every group at its optimal fibre length
    for k, v in row_updates.items():
        row[k] = v
    start = row.copy()
    for tick in range(ctrl._nbuf + 2):
        for k, rate in (ramp or {}).items():
            row[k] = start[k] + rate * tick * ctrl._tick_dt
        stim = ctrl.replay(row)
    return float(stim[GROUPS.index(group)])


def test_swing_placement_moves_ahead_with_the_pelvis_over_the_stance_foot(setup):
    """Sagittal placement (Song & Geyer's d term): the right leg swinging, the pelvis d m ahead of
    the left (stance) ankle, its hip flexors drive towards alpha0 + c_d d; c_d = 0 ignores d."""
    gains = dict(tone_hip=0.05, Kp_swing_hfl=1.0, Kd_swing_hfl=0.0, alpha0=0.3, c_v=0.0)
    swing_r = {0: 0.0, 1: 1.0, 2: 0.0, 3: -0.2}
    base = _replayed(setup, swing_r, group="HFL", c_d=1.0, **gains)
    ahead = _replayed(setup, {**swing_r, 20: 0.2}, group="HFL", c_d=1.0, **gains)
    assert base == pytest.approx(0.05 + 1.0 * 0.3, abs=1e-9)
    assert ahead == pytest.approx(0.05 + 1.0 * (0.3 + 1.0 * 0.2), abs=1e-9)
    assert _replayed(setup, {**swing_r, 20: 0.2}, group="HFL", c_d=0.0, **gains) == pytest.approx(base, abs=1e-12)


def test_swing_frontal_placement_is_damped_by_the_leg_rate(setup):
    """Kd_swing_had / Kd_swing_hab: a swinging right leg moving outward at 0.5 rad/s (its frontal
    angle at the placement target, P terms off) excites HAD by Kd_swing_had x 0.5 and leaves HAB at
    its floor; moving inward, HAB by Kd_swing_hab x 0.5; at 0 the rate drives nothing."""
    from codesign_reflex import law as LAW

    def swing(rate, group, **gains):
        # the left foot loaded (the right leg swings), the right leg's frontal angle 0.01 + rate x t
        return _replayed(setup, {1: 1.0, 4: 0.01}, group=group, ramp={4: rate}, alpha_f0=0.0, c_fv=0.0,
                         c_fd=0.0, Kp_swing_hab=0.0, Kp_swing_had=0.0, **gains)

    gains = dict(Kd_swing_hab=0.6, Kd_swing_had=0.8)
    # the target is 0, the leg 0.01 + rate x t out: with the P terms off only the rate acts
    assert swing(0.5, "HAD", **gains) == pytest.approx(LAW.PRE_STIM + 0.8 * 0.5, abs=1e-9)
    assert swing(0.5, "HAB", **gains) == pytest.approx(LAW.PRE_STIM, abs=1e-12)
    assert swing(-0.5, "HAB", **gains) == pytest.approx(LAW.PRE_STIM + 0.6 * 0.5, abs=1e-9)
    assert swing(-0.5, "HAD", **gains) == pytest.approx(LAW.PRE_STIM, abs=1e-12)
    assert swing(0.5, "HAD", Kd_swing_hab=0.0, Kd_swing_had=0.0) == pytest.approx(LAW.PRE_STIM, abs=1e-12)


def test_stance_stretch_reflex_excites_a_lengthened_soleus(setup):
    """Length feedback: in stance the soleus group is excited in proportion to its stretch beyond
    L_SOL0 (per optimal fibre length); not below it, and not in swing."""
    sol_len = GF + 2 * len(GROUPS) + GROUPS.index("SOL")
    gains = dict(G_SOL=0.0, tone_SOL=0.05, K_SOL_L=4.0, L_SOL0=1.0, K_SOL_push=0.0)   # above the floor
    stance = {0: 1.0, 1: 1.0}
    long = _replayed(setup, {**stance, sol_len: 1.1}, **gains)
    short = _replayed(setup, {**stance, sol_len: 0.95}, **gains)
    assert long == pytest.approx(short + 4.0 * 0.1, abs=1e-9)
    assert _replayed(setup, {sol_len: 1.1}, **gains) == pytest.approx(short, abs=1e-9)     # swing: no load


def test_sensed_soleus_length_grows_with_dorsiflexion(setup):
    """The stretch reflex's sensor: the soleus group's fibre length (in optimal lengths) is near 1 in
    the standing pose and grows monotonically as the ankle dorsiflexes (soleus spans only the ankle)."""
    m, d, ctrl = _fresh(setup, setup.human.default_pose())
    ank = m.jnt_qposadr[setup.comp.ctx.human_joints["ankle_angle_r"]]
    sign = setup.human.joint_sign("ankle_angle_r")
    col = GF + 2 * len(GROUPS) + GROUPS.index("SOL")
    lengths = []
    for deg in (-20, -10, 0, 10, 20):
        d.qpos[ank] = sign * np.radians(deg)
        mujoco.mj_forward(m, d)
        lengths.append(ctrl._sense(d)[col])
    assert 0.8 < lengths[2] < 1.3, lengths
    assert np.all(np.diff(lengths) > 0), lengths


def test_sensed_pelvis_offset_over_the_stance_foot_is_sagittal(setup):
    """The d sensor: standing, the pelvis frame (its origin 6.5 cm ahead of the ankles) is within
    10 cm of either ankle, fore-aft; both hips flexed 0.3 rad put the ankles about leg length x
    sin(0.3) further ahead (the pelvis behind them)."""
    m, d, ctrl = _fresh(setup, setup.human.default_pose())
    mujoco.mj_forward(m, d)
    stand = ctrl._sense(d)[20:22].copy()
    assert np.all(np.abs(stand) < 0.1), stand
    for side in "rl":
        j = setup.comp.ctx.human_joints[f"hip_flexion_{side}"]
        d.qpos[m.jnt_qposadr[j]] = setup.human.joint_sign(f"hip_flexion_{side}") * 0.3
    mujoco.mj_forward(m, d)
    flexed = ctrl._sense(d)[20:22]
    assert np.all(flexed - stand < -0.2), (stand, flexed)      # legs about 0.85 m: 0.25 m


def test_push_off_grows_as_the_stance_leg_goes_behind(setup):
    """The push-off pathway: soleus excitation per rad of the stance leg behind alpha_push."""
    gains = dict(G_SOL=0.0, tone_SOL=0.05, K_SOL_L=0.0, K_SOL_push=3.0, alpha_push=0.0)
    stance = {0: 1.0, 1: 1.0}
    behind = _replayed(setup, {**stance, 2: -0.2, 3: 0.2}, **gains)
    ahead = _replayed(setup, {**stance, 2: 0.1, 3: -0.1}, **gains)
    assert behind == pytest.approx(ahead + 3.0 * 0.2, abs=1e-9)


def test_trailing_leg_plantarflexor_drive_is_cut_by_the_other_legs_load(setup):
    """In double support the trailing leg's stance plantarflexor drive is scaled by 1 - k_ds_push x
    the other leg's load (so a leg far behind can unload and swing); the leading leg's is not, and
    k_ds_push 0 leaves it whole."""
    gains = dict(G_SOL=0.0, tone_SOL=0.05, K_SOL_L=0.0, K_SOL_push=2.0, alpha_push=0.0)
    trailing = {0: 0.3, 1: 0.6, 2: -0.3, 3: 0.2}             # right behind, both feet loaded
    leading = {0: 0.3, 1: 0.6, 2: -0.1, 3: -0.3}              # right ahead of the left, both behind the hip
    assert _replayed(setup, trailing, k_ds_push=0.0, **gains) == pytest.approx(0.05 + 2.0 * 0.3, abs=1e-9)
    assert _replayed(setup, trailing, k_ds_push=1.0, **gains) == pytest.approx(0.05 + 2.0 * 0.3 * 0.4, abs=1e-9)
    assert _replayed(setup, leading, k_ds_push=1.0, **gains) == pytest.approx(0.05 + 2.0 * 0.1, abs=1e-9)


def test_double_support_push_off_grows_with_the_other_legs_load(setup):
    """The trailing leg's push-off drive: K_SOL_ds x the other leg's load, only while this leg trails
    in double support (the leading leg, and single stance, get none)."""
    gains = dict(G_SOL=0.0, tone_SOL=0.05, K_SOL_L=0.0, K_SOL_push=0.0, K_SOL_ds=1.0)
    trailing = {0: 0.3, 1: 0.6, 2: -0.3, 3: 0.2}
    leading = {0: 0.3, 1: 0.6, 2: -0.1, 3: -0.3}
    single = {0: 1.0, 1: 0.0, 2: -0.3, 3: 0.2}
    assert _replayed(setup, trailing, **gains) == pytest.approx(0.05 + 1.0 * 0.6, abs=1e-9)
    assert _replayed(setup, leading, **gains) == pytest.approx(0.05, abs=1e-9)
    assert _replayed(setup, single, **gains) == pytest.approx(0.05, abs=1e-9)


def test_stumble_on_a_swinging_foot_lifts_the_leg(setup):
    """A swinging foot that touches the ground behind its placement (no touch-down: alpha_land)
    excites BFSH, HFL and TA by K_stumble x its load; with K_stumble 0 the same contact changes
    nothing."""
    def stims(k_stumble, load):
        _, _, ctrl = _fresh(setup)
        ctrl.p.update(dict(K_stumble=k_stumble, alpha_land=0.1, K_BFSH_flex=0.0, Kd_BFSH_alpha=0.0,
                           Kp_swing_hfl=0.0, Kd_swing_hfl=0.0, K_TA=0.0, tone_hip=0.05))
        ctrl._phase, ctrl._n = None, 0
        ctrl._buf[:] = 0.0
        row = np.zeros(ctrl._buf.shape[1])
        row[GF + 2 * len(GROUPS):] = 1.0
        row[1], row[2], row[3] = 1.0, -0.4, 0.1           # right in the air, far behind; left loaded
        for _ in range(ctrl._nbuf + 2):
            ctrl.replay(row)
        row[0] = load                                     # the right toe scuffs the ground
        for _ in range(ctrl._nbuf + 2):
            stim = ctrl.replay(row)
        assert ctrl._phase[0, 2] == 1                     # still swinging
        return np.array([stim[GROUPS.index(g)] for g in ("BFSH", "HFL", "TA")])
    off = stims(0.0, 0.2)
    assert stims(0.0, 0.0) == pytest.approx(off, abs=1e-12)
    assert stims(2.0, 0.2) == pytest.approx(off + 2.0 * 0.2, abs=1e-9)


def test_stance_hip_takes_up_the_swinging_legs_hip_torque(setup):
    """k_comp: the stance leg's GLU gets k_comp x load x the swinging leg's HFL stimulation above
    tone (its last tick's command); 0 leaves the stance hip as it was."""
    def right(k_comp):
        _, _, ctrl = _fresh(setup)
        ctrl.p.update(dict(k_comp=k_comp, Kp_trunk_ext=0.0, Kd_trunk_ext=0.0, Kp_trunk_flx=0.0, Kd_trunk_flx=0.0,
                           tone_hip=0.05, Kp_swing_hfl=1.0, Kd_swing_hfl=0.0, alpha0=0.3, c_v=0.0, c_d=0.0))
        ctrl._phase, ctrl._n = None, 0
        ctrl._buf[:] = 0.0
        row = np.zeros(ctrl._buf.shape[1])
        row[GF + 2 * len(GROUPS):] = 1.0
        row[0], row[1], row[2], row[3] = 0.8, 0.0, 0.0, -0.2     # right loaded, left swinging behind
        for _ in range(ctrl._nbuf + 2):
            stim = ctrl.replay(row).copy()
        ng = len(GROUPS)
        return stim[GROUPS.index("GLU")], stim[ng + GROUPS.index("HFL")]
    glu0, hfl_left = right(0.0)
    glu1, hfl_left1 = right(0.5)
    assert hfl_left == pytest.approx(0.05 + 1.0 * 0.5, abs=1e-9) and hfl_left1 == hfl_left
    assert glu0 == pytest.approx(0.05, abs=1e-9)
    assert glu1 == pytest.approx(0.05 + 0.5 * 0.8 * (hfl_left - 0.05), abs=1e-9)


def test_force_feedback_signal_is_capped_at_f_cap(setup):
    """Positive force feedback reads the group force up to F_cap: above it the excitation stops
    growing with the force (4, the upper bound, caps nothing reached)."""
    gains = dict(G_SOL=1.0, tone_SOL=0.0, K_SOL_L=0.0, K_SOL_push=0.0)
    stance = {0: 1.0, 1: 0.0, 2: 0.0, 3: 0.2}
    sol = GF + GROUPS.index("SOL")
    def at(force, cap):
        return _replayed(setup, {**stance, sol: force}, F_cap=cap, **gains)
    assert at(0.3, 4.0) == pytest.approx(0.3, abs=1e-9)
    assert at(0.6, 4.0) == pytest.approx(0.6, abs=1e-9)
    assert at(0.3, 0.4) == pytest.approx(0.3, abs=1e-9)
    assert at(0.6, 0.4) == pytest.approx(0.4, abs=1e-9)


def test_plantarflexion_protection_cuts_the_stance_plantarflexors_past_ank_off(setup):
    """Past ank_off the stance SOL (and GAS) drive falls by K_ank_prot per rad; above it, or at
    K_ank_prot 0 (the starting value), nothing changes; tibialis anterior's inhibition reads the
    drive before the cut."""
    gains = dict(G_SOL=0.0, tone_SOL=0.0, K_SOL_L=2.0, L_SOL0=0.5, K_SOL_push=0.0, ank_off=-0.2)
    stance = {0: 1.0, 1: 0.0, 2: 0.0, 3: 0.2}
    ankle_r = 10                                   # the sensor row's right ankle column
    def sol(ankle, k, group="SOL"):
        return _replayed(setup, {**stance, ankle_r: ankle}, group=group, K_ank_prot=k, **gains)
    assert sol(-0.4, 0.0) == pytest.approx(1.0, abs=1e-9)      # 2 x (1 - 0.5): saturated drive
    assert sol(-0.4, 2.0) == pytest.approx(1.0 - 2.0 * 0.2, abs=1e-9)
    assert sol(-0.1, 2.0) == pytest.approx(1.0, abs=1e-9)      # above ank_off: no cut
    ta = dict(K_TA=1.0, ankle_tgt=0.0, G_TA_SOL=0.5)
    assert _replayed(setup, {**stance, ankle_r: -0.4}, group="TA", K_ank_prot=2.0, **gains, **ta) == \
        pytest.approx(_replayed(setup, {**stance, ankle_r: -0.4}, group="TA", K_ank_prot=0.0, **gains, **ta), abs=1e-12)


def test_tibialis_anterior_has_a_swing_target_and_a_stance_load_cut(setup):
    """Tibialis anterior's length reflex: in stance it is cut by k_TA_load x the leg's load, in swing
    its target is ankle_tgt + d_ankle_tgt_sw; each leaves the other phase alone, and both at 0 (the
    starting values) give one target and gain in every phase."""
    gains = dict(K_TA=1.0, ankle_tgt=0.1, G_TA_SOL=0.0, G_SOL=0.0, tone_SOL=0.0, K_SOL_L=0.0,
                 K_SOL_push=0.0, K_stumble=0.0)
    ankle_r = 10                                   # the sensor row's right ankle column
    stance = {0: 0.5, 1: 0.5, 2: 0.0, 3: 0.2, ankle_r: -0.2}
    swing = {0: 0.0, 1: 1.0, 2: 0.0, 3: 0.2, ankle_r: -0.2}
    def ta(row, **p):
        return _replayed(setup, row, group="TA", **gains, **p)
    assert ta(stance) == pytest.approx(0.01 + 0.3, abs=1e-9)
    assert ta(stance, k_TA_load=0.5) == pytest.approx(0.01 + 0.3 * (1 - 0.5 * 0.5), abs=1e-9)
    assert ta(stance, d_ankle_tgt_sw=-0.1) == pytest.approx(ta(stance), abs=1e-12)
    assert ta(swing) == pytest.approx(0.01 + 0.3, abs=1e-9)
    assert ta(swing, d_ankle_tgt_sw=-0.1) == pytest.approx(0.01 + 0.2, abs=1e-9)
    assert ta(swing, k_TA_load=0.5) == pytest.approx(ta(swing), abs=1e-12)


def test_fitted_initial_state_offsets_the_start_and_keeps_the_feet_on_the_ground(setup):
    """The init_* parameters move the start's sagittal joint angles and hip speeds by their values
    (in the controller's conventions) and the pelvis' speed along its motion, with the feet as deep
    in the ground as before; all at 0 the reference's start is untouched, bit for bit."""
    m, ctx = setup.comp.model, setup.comp.ctx
    ref = setup.references[0].pose(0.0)
    d0 = mujoco.MjData(m)
    setup.comp.reset(d0, ref)
    q_ref, v_ref = d0.qpos.copy(), d0.qvel.copy()
    ReflexController(params="start").reset(ctx, d0, 0.0)
    feet = setup.human.foot_geoms(m)
    low_ref = lowest_point(m, d0, feet)
    assert np.array_equal(d0.qpos, q_ref) and np.array_equal(d0.qvel, v_ref)
    off = {"init_hip_r": 0.1, "init_knee_l": 0.2, "init_ankle_r": -0.1, "init_dhip_l": 0.5, "init_dv": 0.2}
    d = mujoco.MjData(m)
    setup.comp.reset(d, ref)
    ctrl = ReflexController(params={**P.START, **off})
    ctrl.reset(ctx, d, 0.0)
    h = setup.human
    def angle(q, name):
        return q[m.jnt_qposadr[m.joint(ctx.human_joints[name]).id]] / h.joint_sign(name)
    assert angle(d.qpos, "hip_flexion_r") - angle(q_ref, "hip_flexion_r") == pytest.approx(0.1, abs=1e-9)
    assert angle(d.qpos, "knee_angle_l") - angle(q_ref, "knee_angle_l") == pytest.approx(0.2, abs=1e-9)
    assert angle(d.qpos, "ankle_angle_r") - angle(q_ref, "ankle_angle_r") == pytest.approx(-0.1, abs=1e-9)
    assert angle(d.qpos, "hip_flexion_l") == pytest.approx(angle(q_ref, "hip_flexion_l"), abs=1e-12)
    dof = m.jnt_dofadr[m.joint(ctx.human_joints["hip_flexion_l"]).id]
    assert (d.qvel[dof] - v_ref[dof]) / h.joint_sign("hip_flexion_l") == pytest.approx(0.5, abs=1e-9)
    root = m.jnt_dofadr[m.joint(h.root_joint).id]
    assert np.hypot(*d.qvel[root:root + 2]) - np.hypot(*v_ref[root:root + 2]) == pytest.approx(0.2, abs=1e-9)
    assert lowest_point(m, d, feet) == pytest.approx(low_ref, abs=1e-9)


def test_early_swing_knee_flexion_ends_near_placement_even_if_the_knee_lags():
    """The swing's knee-flexion phase ends at the knee target, or once the leg is within flex_lead of
    its placement target; at flex_lead -0.5 (the starting value) only the knee ends it."""
    from codesign_reflex import law as LAW
    def after(alpha, knee, flex_lead):
        phase = np.zeros((2, len(LAW.PHASE)), np.int8)
        phase[0, LAW.SW] = phase[0, LAW.FLEX_K] = 1
        LAW._update_phase(phase, 0, False, alpha, 1.0, knee, 0.3, 1.0, 0.08, flex_lead, 2.0)
        return bool(phase[0, LAW.FLEX_K]), bool(phase[0, LAW.HOLD_K])
    assert after(0.25, 0.4, 0.1) == (False, True)          # within 0.1 of the 0.3 target
    assert after(0.15, 0.4, 0.1) == (True, False)          # not yet
    assert after(0.25, 0.4, -0.5) == (True, False)         # the circuit as first written
    assert after(-0.2, 1.1, -0.5) == (False, True)         # the knee target reached


def test_vasti_tone_in_swing_is_its_share_of_the_stance_tone(setup):
    """tone_VAS acts in stance; in swing only vas_sw of it (people's vasti are silent in swing); at
    vas_sw 1 the tone is the same in every phase."""
    gains = dict(tone_VAS=0.2, G_VAS=0.0, K_VAS_L=0.0, K_VAS_knee=0.0, K_hold_vas=0.0)
    stance, swing = {0: 1.0, 1: 1.0, 8: 0.3, 9: 0.3}, {8: 0.3, 9: 0.3}
    assert _replayed(setup, swing, group="VAS", vas_sw=0.25, **gains) == pytest.approx(0.05, abs=1e-9)
    assert _replayed(setup, swing, group="VAS", vas_sw=1.0, **gains) == pytest.approx(0.2, abs=1e-9)
    assert _replayed(setup, stance, group="VAS", vas_sw=0.25, **gains) == pytest.approx(0.2, abs=1e-9)


def test_touch_down_starts_stance_only_near_placement_with_alpha_land():
    """A swinging leg whose foot touches the ground starts stance once it is within alpha_land of its
    placement target (0.3 rad here); at alpha_land 2 (the starting value) any touch-down does."""
    from codesign_reflex import law as LAW
    def stance_after(alpha, alpha_land):
        phase = np.zeros((2, len(LAW.PHASE)), np.int8)
        phase[0, LAW.SW] = phase[0, LAW.HOLD_K] = phase[0, LAW.CONTACT] = 1
        LAW._update_phase(phase, 0, True, alpha, 1.0, 0.2, 0.3, 1.0, 0.08, -0.5, alpha_land)
        return bool(phase[0, LAW.ST]), bool(phase[0, LAW.SW])
    assert stance_after(-0.3, 2.0) == (True, False)
    assert stance_after(-0.3, 0.2) == (False, True)        # scuffing behind the hip: still swinging
    assert stance_after(0.15, 0.2) == (True, False)


def test_parameter_file_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(CodesignError, match="not valid JSON"):
        ReflexController(params=bad)
    unknown = tmp_path / "unknown.json"
    unknown.write_text(json.dumps({"parameters": {"G_SOL": 1.0, "gain_of_nothing": 2.0}}))
    with pytest.raises(CodesignError, match="unknown reflex parameter"):
        ReflexController(params=unknown)
    out = tmp_path / "out.json"
    out.write_text(json.dumps({"G_SOL": 99.0}))
    with pytest.raises(CodesignError, match="outside its bounds"):
        ReflexController(params=out)
    with pytest.raises(CodesignError, match="not found"):
        ReflexController(params=tmp_path / "missing.json")


@pytest.mark.parametrize("content", ["[1, 2", '{"parameters": {"alpha0": "far"}}'])
def test_cli_bad_parameter_file_is_one_line_exit_2(tmp_path, content):
    f = tmp_path / "p.json"
    f.write_text(content)
    proc = run_cli("simulate", "--human", "myolegs", "--device", "none", "--human-controller", "reflex",
                   "--human-controller-options", json.dumps({"params": str(f)}), "--duration", "0.1",
                   "--out", tmp_path / "o", check=False)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "reflex" in proc.stderr


def test_parameter_file_round_trip(tmp_path):
    values = dict(P.START, G_SOL=1.7)
    P.save(tmp_path / "p.json", values, {"command": "test"})
    loaded, prov = P.load(tmp_path / "p.json")
    assert loaded == values and prov == {"command": "test"}


@pytest.mark.skipif(not SHIPPED.exists(), reason="no shipped parameter file yet")
def test_shipped_parameters_walk_five_seconds():
    from codesign.sim.rollout import rollout
    s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex"))
    rec, meta = rollout(s.comp, s.human_ctrl, None, 5.0, record_every=10)
    assert not meta["fell"], meta["reason"]
    fwd = np.array(meta["forward"])
    assert (rec["root_pos"][-1] - rec["root_pos"][0]) @ fwd > 4.0      # walked, not stood
    assert not np.any(rec["aid"])


@pytest.mark.skipif(not SHIPPED.exists(), reason="no shipped parameter file yet")
def test_shipped_parameters_walk_thirty_seconds_from_a_perturbed_start_with_no_aid():
    """The shipped walker (fit G5) from a held-out perturbation of the second variant's start (the
    validation's SD, a seed of its own): 30 s without a fall, at least 0.9 m/s on average, the aid
    zero at every recorded step."""
    from codesign.sim.rollout import rollout
    s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                        task_options={"trials": 2}))
    s.use_reference(1)
    rec, meta = rollout(s.comp, s.human_ctrl, None, 30.0, record_every=20, start_noise=0.01, noise_seed=7)
    assert not meta["fell"], meta["reason"]
    fwd = np.array(meta["forward"])
    assert (rec["root_pos"][-1] - rec["root_pos"][0]) @ fwd > 27.0
    assert not np.any(rec["aid"])


@pytest.mark.slow
def test_the_full_body_walks_on_the_legs_fitted_for_it():
    """myofullbody given no file takes the one shipped for it (its legs fitted on the full body, with
    its posture gains) and walks 8 s from its start with no aid; on the myolegs file, with the
    default posture, it falls within 3 s."""
    from codesign.sim.rollout import rollout
    s = Setup(SetupSpec(human="myofullbody", device=None, task="walk", human_controller="reflex"))
    assert s.human_ctrl.provenance["file"].endswith("myofullbody_walk.json")
    assert s.human_ctrl.posture["k_length"] > 10
    rec, meta = rollout(s.comp, s.human_ctrl, None, 8.0, record_every=20)
    assert not meta["fell"], meta["reason"]
    assert (rec["root_pos"][-1] - rec["root_pos"][0]) @ np.array(meta["forward"]) > 6.0
    assert not np.any(rec["aid"])
    legs = Setup(SetupSpec(human="myofullbody", device=None, task="walk", human_controller="reflex",
                           human_controller_options={"params": str(SHIPPED)}))
    _, meta = rollout(legs.comp, legs.human_ctrl, None, 3.0, record_every=20)
    assert meta["fell"]


@pytest.mark.slow
def test_fit_human_writes_a_loadable_parameter_file_and_resumes(tmp_path):
    out = tmp_path / "fit"
    run_cli("fit-human", "--init", "start", "--budget", "3", "--duration", "0.3", "--warmup", "0.1",
            "--workers", "1", "--quiet", "--out", out)
    values, prov = P.load(out / "params.json")
    assert set(values) == set(P.NAMES)
    assert prov["evaluations"] == 3 and prov["command"].startswith("codesign fit-human")
    run_cli("fit-human", "--resume", out, "--budget", "5", "--workers", "1", "--quiet",
            "--write", tmp_path / "copy.json")
    rows = (out / "evaluations.jsonl").read_text().splitlines()
    assert len(rows) == 5
    assert json.loads(rows[0])["strategy"] == "human"
    assert P.load(tmp_path / "copy.json")[1]["evaluations"] == 5
    ReflexController(params=tmp_path / "copy.json")      # the file drives the controller


def test_fit_human_with_a_free_subset_writes_the_fixed_parameters_too(tmp_path):
    """A fit over some parameters (``free``) writes every parameter: the ones it held fixed keep
    the init file's values, so the file reproduces the walker without the run's options."""
    init = tmp_path / "init.json"
    P.save(init, {**P.START, "alpha_land": 0.3, "K_TA": 2.5})
    out = tmp_path / "fit"
    run_cli("fit-human", "--init", init, "--human-controller-options", json.dumps({"free": ["alpha0", "c_v"]}),
            "--budget", "3", "--duration", "0.3", "--warmup", "0.1", "--workers", "1", "--quiet", "--out", out)
    doc = json.loads((out / "params.json").read_text())
    written = doc["parameters"]
    assert set(written) == set(P.NAMES)
    assert written["alpha_land"] == 0.3 and written["K_TA"] == 2.5
    assert doc["provenance"]["free"] == ["alpha0", "c_v"]       # what a re-fit of this file searches


def test_a_file_carries_the_posture_gains_it_was_fitted_with(tmp_path):
    """fit-human writes the controller options a walker was fitted with (not its free list nor
    its start file) into the file's provenance; the controller takes the posture gains from the
    file unless it is given its own."""
    out = tmp_path / "fit"
    posture = {"tone": 0.05, "k_length": 20.0, "k_velocity": 2.0}
    run_cli("fit-human", "--init", "start", "--human-controller-options",
            json.dumps({"free": ["alpha0", "c_v"], "posture": posture}),
            "--budget", "2", "--duration", "0.3", "--warmup", "0.1", "--workers", "1", "--quiet", "--out", out)
    prov = json.loads((out / "params.json").read_text())["provenance"]
    assert prov["controller_options"] == {"posture": posture}
    assert ReflexController(params=out / "params.json").posture == posture
    own = {"tone": 0.02, "k_length": 4.0, "k_velocity": 0.3}
    assert ReflexController(params=out / "params.json", posture=own).posture == own
    assert ReflexController(params=SHIPPED).posture == own                 # the shipped file: the defaults
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"parameters": dict(P.START), "provenance": {"controller_options": {"posture": {"tone": -1}}}}))
    with pytest.raises(CodesignError, match="posture"):
        ReflexController(params=bad)


def test_a_controller_given_no_file_takes_the_file_shipped_for_its_human(tmp_path, monkeypatch):
    """No file given: the shipped (myolegs) one, and once bound to a human the plugin ships a file
    for (the setup binds it before reading the design space), that file with the posture gains it
    was fitted with; not when a file or posture was given, and only once."""
    import types
    import codesign_reflex.controller as C
    monkeypatch.setattr(C, "SHIPPED", tmp_path / "myolegs_walk.json")
    P.save(tmp_path / "myolegs_walk.json", {**P.START, "K_TA": 1.0})
    posture = {"tone": 0.05, "k_length": 20.0, "k_velocity": 2.0}
    P.save(tmp_path / "myofullbody_walk.json", {**P.START, "K_TA": 2.0},
           {"controller_options": {"posture": posture}})
    full, legs = types.SimpleNamespace(name="myofullbody"), types.SimpleNamespace(name="myolegs")
    assert ReflexController.own_file("myolegs") is None and ReflexController.own_file("ms_human_700") is None
    c = ReflexController()
    assert c.p["K_TA"] == 1.0
    c.bind(legs)
    assert c.p["K_TA"] == 1.0
    c = ReflexController()
    c.bind(full)
    assert c.p["K_TA"] == 2.0 and c.posture == posture and c.provenance["file"].endswith("myofullbody_walk.json")
    assert {d.name: d.default for d in c.parameter_space()}["K_TA"] == 2.0     # a fit's defaults
    c.set_parameters({"K_TA": 3.0})
    c.bind(full)                                                     # once only
    assert c.p["K_TA"] == 3.0
    c = ReflexController(params=tmp_path / "myolegs_walk.json")      # a file given: kept
    c.bind(full)
    assert c.p["K_TA"] == 1.0
    own = {"tone": 0.01, "k_length": 1.0, "k_velocity": 0.1}
    c = ReflexController(posture=own)                                # its posture given: kept
    c.bind(full)
    assert c.p["K_TA"] == 2.0 and c.posture == own


def test_fit_human_centroid_is_the_mean_of_a_full_generation(tmp_path):
    """--pick centroid writes the mean design of the last full CMA generation (start = generation
    0, then 1 + ask // popsize), the fixed parameters kept; studies/fit_centroid.py reads any full
    generation of a run without touching the run's own file; a partial one is a one-line error."""
    from conftest import ROOT, load_study
    sys.path.insert(0, str(ROOT / "studies"))          # the studies import their shared helpers
    out = tmp_path / "fit"
    run_cli("fit-human", "--init", "start", "--human-controller-options", json.dumps({"free": ["alpha0", "c_v"]}),
            "--budget", "11", "--popsize", "4", "--duration", "0.3", "--warmup", "0.1", "--workers", "1",
            "--quiet", "--pick", "centroid", "--out", out)
    rows = [json.loads(r) for r in (out / "evaluations.jsonl").read_text().splitlines()]
    gen = {}
    for r in rows[1:]:
        gen.setdefault(1 + r["ask_index"] // 4, []).append(r["design"])
    assert sorted(gen) == [1, 2, 3] and [len(v) for v in gen.values()] == [4, 4, 2]
    written = json.loads((out / "params.json").read_text())
    assert written["provenance"]["centroid_of_generation"] == 2
    for k in ("alpha0", "c_v"):
        assert written["parameters"][k] == pytest.approx(np.mean([d[k] for d in gen[2]]), abs=1e-12)
    assert written["parameters"]["K_TA"] == P.START["K_TA"]
    mod = load_study("fit_centroid")
    before = (out / "params.json").read_text()
    assert mod.main([str(out), "--out", str(tmp_path / "g1.json"), "--generation", "1"]) == 0
    g1 = json.loads((tmp_path / "g1.json").read_text())["parameters"]
    assert g1["alpha0"] == pytest.approx(np.mean([d["alpha0"] for d in gen[1]]), abs=1e-12)
    assert (out / "params.json").read_text() == before
    assert mod.main([str(out), "--out", str(tmp_path / "g3.json"), "--generation", "3"]) == 2


def test_simulate_summary_has_gait_figures_as_strict_json(tmp_path):
    run_cli("simulate", "--human", "myolegs", "--device", "none", "--human-controller", "reflex",
            "--human-controller-options", '{"params": "start"}', "--duration", "0.6", "--out", tmp_path)
    text = (tmp_path / "summary.json").read_text()
    summary = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in summary.json"))
    for key in ("net_metabolic_w_per_kg", "cost_of_transport_j_per_kg_m", "speed_m_s",
                "cadence_steps_per_min", "step_length_m", "grf_peak1_bw", "grf_peak2_bw"):
        assert key in summary
    assert summary["net_metabolic_w_per_kg"] > 0 and summary["aid_force_rms_bw"] == 0.0


def test_fitting_aid_is_capped_and_reported(setup):
    """fit_aid_nm > 0 (early fit stages only): a moment on the trunk, at most the cap, reported by
    aid() exactly as applied; at its default 0 nothing is applied (test above)."""
    m = setup.comp.model
    d = mujoco.MjData(m)
    setup.comp.reset(d, setup.references[0].pose(0.0))
    ctrl = ReflexController(params="start", fit_aid_nm=15.0)
    ctx = setup.comp.ctx
    ctrl.reset(ctx, d, 0.0)
    trunk = m.body(setup.human.segment_map.get("torso", "pelvis")).id
    seen = 0.0
    for step in range(300):
        d.qfrc_applied[:] = 0.0
        d.xfrc_applied[:] = 0.0
        ctrl(ctx, d, step * m.opt.timestep)
        applied = d.xfrc_applied[trunk, 3:].copy()
        assert np.linalg.norm(applied) <= 15.0 + 1e-9
        np.testing.assert_allclose(ctrl.aid()[3:], applied)
        assert not np.any(ctrl.aid()[:3]) and not np.any(d.qfrc_applied)
        seen = max(seen, float(np.linalg.norm(applied)))
        mujoco.mj_step(m, d)
    assert seen > 1.0
    with pytest.raises(CodesignError, match="fit_aid_nm"):
        ReflexController(params="start", fit_aid_nm=-1)


def test_planar_fitting_aid_holds_the_sagittal_plane_and_is_reported(setup):
    """fit_planar > 0 (a fit's first stages only): a sideways force and a roll/heading moment on the
    pelvis, reported by aid() exactly as applied, with no pitch moment; the pelvis stays near its
    starting plane where without the aid the same start sways off it."""
    m = setup.comp.model
    ctx = setup.comp.ctx
    pel = m.body(setup.human.segment_map["pelvis"]).id
    drift = {}
    for g in (0.0, 1.0):
        d = mujoco.MjData(m)
        setup.comp.reset(d, setup.references[0].pose(0.0))
        ctrl = ReflexController(params="start", fit_planar=g)
        ctrl.reset(ctx, d, 0.0)
        v = d.qvel[ctrl._root_dof:ctrl._root_dof + 2]
        lat = np.cross((0.0, 0.0, 1.0), np.array([v[0], v[1], 0.0]) / np.hypot(v[0], v[1]))
        y0 = float(d.xpos[pel] @ lat)
        worst = 0.0
        for step in range(400):
            d.qfrc_applied[:] = 0.0
            d.xfrc_applied[:] = 0.0
            ctrl(ctx, d, step * m.opt.timestep)
            np.testing.assert_allclose(ctrl.aid(), d.xfrc_applied[pel])
            assert not np.any(d.qfrc_applied)
            if g > 0:
                assert abs(float(d.xfrc_applied[pel, 3:] @ lat)) < 1e-9   # pitch left free
            worst = max(worst, abs(float(d.xpos[pel] @ lat) - y0))
            mujoco.mj_step(m, d)
        drift[g] = worst
    assert drift[1.0] < 0.02 and drift[1.0] < 0.5 * drift[0.0], drift
    with pytest.raises(CodesignError, match="fit_planar"):
        ReflexController(params="start", fit_planar=2)


def test_rails_fitting_aid_pulls_the_pelvis_along_the_reference_path_and_is_reported(setup):
    """fit_rails > 0 (a fit's first stages only): a force and moment on the pelvis towards the
    reference's own pelvis path from the start, reported by aid() exactly as applied; the pelvis
    keeps to the path where the unfitted reflexes alone fall off it; the path repeats with the
    cycle's stride."""
    from codesign_reflex.controller import _rails_path
    m = setup.comp.model
    ctx = setup.comp.ctx
    pel = m.body(setup.human.segment_map["pelvis"]).id
    ref = setup.references[0]
    path = _rails_path(m, setup.human, pel, ref)
    p0, R0, _, _ = path.at(0.1)
    p1, R1, v1, _ = path.at(0.1 + ref.period)
    np.testing.assert_allclose(p1 - p0, path.stride, atol=1e-9)
    np.testing.assert_allclose(R1, R0, atol=1e-6)
    assert 0.8 < float(np.linalg.norm(path.stride[:2])) / ref.period < 1.6      # the reference's walking speed
    off = {}
    for g in (0.0, 1.0):
        _, d, ctrl = _fresh(setup, ref.pose(0.0), fit_rails=g)
        start = d.xpos[pel] - path.at(0.0)[0]
        worst = 0.0
        for step in range(750):
            d.qfrc_applied[:] = 0.0
            d.xfrc_applied[:] = 0.0
            t = step * m.opt.timestep
            ctrl(ctx, d, t)
            np.testing.assert_allclose(ctrl.aid(), d.xfrc_applied[pel])
            assert not np.any(d.qfrc_applied)
            worst = max(worst, float(np.linalg.norm(d.xpos[pel] - (path.at(t)[0] + start))))
            mujoco.mj_step(m, d)
        off[g] = worst
    assert off[1.0] < 0.1 and off[1.0] < 0.1 * off[0.0], off          # measured: 6 cm against 1.2 m
    with pytest.raises(CodesignError, match="fit_rails"):
        ReflexController(params="start", fit_rails=-1)


def test_rails_axes_apply_only_the_kept_components_and_leave_the_others_free(setup):
    """fit_rails_axes ["up", "pitch"]: the applied (and reported) wrench has no force along the
    stride or sideways and no roll or heading moment, while the full rails' wrench has all of them;
    the kept components are the full rails' own, so that a body on "up" alone is held up where it
    would fall; an unknown axis is a one-line error."""
    m, ctx = setup.comp.model, setup.comp.ctx
    pel = m.body(setup.human.segment_map["pelvis"]).id
    ref = setup.references[0]
    wrench, height = {}, {}
    for axes in (None, ["up", "pitch"]):
        _, d, ctrl = _fresh(setup, ref.pose(0.0), fit_rails=1.0, fit_rails_axes=axes)
        fwd = ctrl._path.stride * np.array([1.0, 1.0, 0.0])
        fwd /= np.linalg.norm(fwd)
        lat = np.cross((0.0, 0.0, 1.0), fwd)
        a = _aid_rows(m, ctx, d, ctrl, pel, 600)
        rows = np.stack([a[:, :3] @ fwd, a[:, :3] @ lat, a[:, 3:] @ fwd, a[:, 5]], axis=1)
        wrench[str(axes)] = np.abs(rows).max(axis=0)
        height[str(axes)] = float(d.xpos[pel, 2])
    assert np.all(wrench["['up', 'pitch']"] < 1e-6), wrench
    assert np.all(wrench["None"] > 1.0), wrench                 # N and N m: the full rails use them all
    assert height["['up', 'pitch']"] > 0.8     # held up: measured 0.89 m, without the rails 0.69 m
    with pytest.raises(CodesignError, match="fit_rails_axes"):
        ReflexController(params="start", fit_rails=1.0, fit_rails_axes=["forward"])


def test_planar_axes_apply_only_the_kept_components(setup):
    """fit_planar_axes ["lat"]: the applied (and reported) wrench is the full planar aid's sideways
    force alone (no moment), ["roll", "yaw"] its moments alone (no force), and all three together
    are the full aid, bit for bit; an unknown axis is a one-line error."""
    m, ctx = setup.comp.model, setup.comp.ctx
    pel = m.body(setup.human.segment_map["pelvis"]).id
    runs = {}
    for axes in (None, ["lat"], ["roll", "yaw"], ["yaw", "roll", "lat"]):
        _, d, ctrl = _fresh(setup, fit_planar=1.0, fit_planar_axes=axes)
        runs[str(axes)] = _aid_rows(m, ctx, d, ctrl, pel, 300)
    every = runs["None"]
    np.testing.assert_array_equal(runs["['yaw', 'roll', 'lat']"], every)
    only_lat, only_rot = runs["['lat']"], runs["['roll', 'yaw']"]
    assert np.abs(only_lat[:, 3:]).max() == 0.0 and np.abs(only_lat[:, :3]).max() > 1.0
    assert np.abs(only_rot[:, :3]).max() == 0.0 and np.abs(only_rot[:, 3:]).max() > 1.0
    assert np.abs(every[:, :3]).max() > 1.0 and np.abs(every[:, 3:]).max() > 1.0
    with pytest.raises(CodesignError, match="fit_planar_axes"):
        ReflexController(params="start", fit_planar=1.0, fit_planar_axes=["pitch"])


def test_planar_axes_shares_scale_each_component(setup):
    """fit_planar_axes {"lat": 1, "yaw": 0.5}: every step the applied wrench is the whole planar
    aid's sideways force in full and half its heading moment, with no roll moment; a share outside
    [0, 1] or of an unknown axis is a one-line error."""
    m, ctx = setup.comp.model, setup.comp.ctx
    pel = m.body(setup.human.segment_map["pelvis"]).id
    _, d, ctrl = _fresh(setup, fit_planar=1.0, fit_planar_axes={"lat": 1, "yaw": 0.5})
    lat, up = ctrl._lat, np.array([0.0, 0.0, 1.0])
    seen = np.zeros(2)
    for step in range(300):
        d.qfrc_applied[:] = 0.0
        d.xfrc_applied[:] = 0.0
        ctrl(ctx, d, step * m.opt.timestep)
        whole, applied = ctrl._planar_w, d.xfrc_applied[pel]
        np.testing.assert_allclose(applied[:3], (whole[:3] @ lat) * lat, atol=1e-9)
        np.testing.assert_allclose(applied[3:], 0.5 * whole[5] * up, atol=1e-9)
        seen = np.maximum(seen, np.abs([whole[:3] @ lat, whole[5]]))
        mujoco.mj_step(m, d)
    assert np.all(seen > 1.0), seen                 # N and N m: both components were at work
    for bad in ({"yaw": 1.5}, {"yaw": "half"}, {"pitch": 1.0}):
        with pytest.raises(CodesignError, match="fit_planar_axes"):
            ReflexController(params="start", fit_planar=1.0, fit_planar_axes=bad)


def _turned_excitations(setup, turn: float, **params):
    """(controller, excitations) from the task's start (left stance) with the target heading turned
    clockwise by ``turn`` (the pelvis counter-clockwise of it), ``params`` set, after 12 physics
    steps: past the long (supraspinal) delay, the state held."""
    m, ctx = setup.comp.model, setup.comp.ctx
    d = mujoco.MjData(m)
    setup.comp.reset(d, setup.references[0].pose(0.0))
    ctrl = ReflexController(params="start")
    ctrl.set_parameters(params)
    ctrl.reset(ctx, d, 0.0)
    c, s_ = math.cos(-turn), math.sin(-turn)
    h = ctrl._heading.copy()
    ctrl._heading[:] = (c * h[0] - s_ * h[1], s_ * h[0] + c * h[1])
    for k in range(12):
        ctrl(ctx, d, k * m.opt.timestep)
    return ctrl, d.ctrl.copy()


def test_heading_reflex_turns_a_stance_hip_against_the_pelvis_heading_error(setup):
    """K_yaw: with the pelvis turned counter-clockwise (from above) off the target heading, a
    loaded left stance hip's external rotators are excited and its internal rotators are not (a
    right one the other way round, by symmetry); the swing leg's rotators are untouched, and with
    K_yaw = Kd_yaw = 0 the heading error changes nothing."""
    def excitations(k_yaw: float, turn: float):
        return _turned_excitations(setup, turn, K_yaw=k_yaw)

    ctrl, base = excitations(5.0, 0.0)
    ex = ctrl.extras()
    assert ex["stance_l"] == 1.0 and ex["stance_r"] == 0.0 and ex["load_l"] > 0.3   # the start: left stance
    _, turned = excitations(5.0, 0.2)
    _, off = excitations(0.0, 0.2)
    _, off0 = excitations(0.0, 0.0)
    np.testing.assert_array_equal(off, off0)
    left = ctrl._group_idx >= len(GROUPS)
    w = ctrl._w_rot
    idx = ctrl._ctrl_grouped
    rise = turned[idx] - base[idx]
    assert rise[left & (w < 0)].max() > 0.1                   # left external rotators
    assert np.all(rise[left & (w > 0)] <= 1e-12)              # left internal rotators: not driven
    assert np.all(np.abs(rise[~left]) <= 1e-12)               # the right leg swings: untouched


def test_rotation_drive_inhibits_the_wrong_way_rotators_by_rot_inh(setup):
    """rot_inh: the heading reflex's drive on a loaded left stance hip (pelvis turned counter-
    clockwise) that excites its external rotators also inhibits its internal rotators by rot_inh of
    it (down to the floor); the external rotators and the swinging right leg are as at rot_inh 0."""
    def excitations(inh: float):
        return _turned_excitations(setup, 0.2, K_yaw=5.0, rot_inh=inh, tone_HAB=0.3, tone_hip=0.2)

    ctrl, off = excitations(0.0)
    _, on = excitations(1.0)
    assert ctrl.extras()["stance_l"] == 1.0
    left, w, idx = ctrl._group_idx >= len(GROUPS), ctrl._w_rot, ctrl._ctrl_grouped
    drop = on[idx] - off[idx]
    assert drop[left & (w > 0)].min() < -0.05                  # left internal rotators inhibited
    assert np.all(drop[left & (w > 0)] <= 1e-12)
    assert np.all(on[idx][left & (w > 0)] >= 0.01 - 1e-12)     # not below the floor
    assert np.all(np.abs(drop[left & (w <= 0)]) <= 1e-12)      # external rotators, non-rotators
    assert np.all(np.abs(drop[~left]) <= 1e-12)                # the swinging right leg


def test_hab_rotators_are_the_muscles_that_rotate_more_than_they_abduct(setup):
    """HAB's rotators on myolegs are piriformis and the posterior gluteus medius, on each leg; with
    HAB_ext 0.3 they get 0.3 of the group's stimulation (no rotation reflex on at the starting
    values) and every other muscle is as with 1 (to the group forces' small change at the reset,
    where the initial activations follow the excitations)."""
    m, ctx = setup.comp.model, setup.comp.ctx
    out = {}
    for share in (1.0, 0.3):
        d = mujoco.MjData(m)
        setup.comp.reset(d, setup.references[0].pose(0.0))
        ctrl = ReflexController(params="start")
        ctrl.set_parameters({"HAB_ext": share})
        ctrl.reset(ctx, d, 0.0)
        for k in range(12):
            ctrl(ctx, d, k * m.opt.timestep)
        out[share] = (ctrl, d.ctrl.copy())
    ctrl, full = out[1.0]
    _, part = out[0.3]
    idx = ctrl._ctrl_grouped
    names = sorted(m.actuator(int(a)).name for a in idx[ctrl._hab_rotators])
    assert names == ["glmed3_l", "glmed3_r", "piri_l", "piri_r"]
    rot = ctrl._hab_rotators
    np.testing.assert_allclose(part[idx[rot]], np.maximum(0.3 * full[idx[rot]], 0.01))
    np.testing.assert_allclose(part[idx[~rot]], full[idx[~rot]], atol=1e-3)
    assert full[idx[rot]].max() > 0.05                      # the stance abductors are on at the start


def test_harness_catches_a_falling_body_and_leaves_a_standing_one_alone(setup):
    """fit_harness (a fit's first stages only): nothing at all while the pelvis is above 85 % of its
    standing height and the trunk within 20 deg of upright (the walk's first 0.2 s); a limp body
    dropped from the start is caught above the fall height, where without the harness it falls; the
    aid is reported exactly as applied, and pushes only up and towards upright."""
    from codesign.humankit import fallen
    m, ctx = setup.comp.model, setup.comp.ctx
    pel = m.body(setup.human.segment_map["pelvis"]).id
    ref = setup.references[0]
    low = {}
    for g in (0.0, 1.0):
        _, d, ctrl = _fresh(setup, ref.pose(0.0), fit_harness=g)
        lowest, fell = 9.0, False
        for step in range(1000):
            d.qfrc_applied[:] = 0.0
            d.xfrc_applied[:] = 0.0
            ctrl(ctx, d, step * m.opt.timestep)
            d.ctrl[:] = 0.0                                     # limp: only the harness holds it
            np.testing.assert_allclose(ctrl.aid()[:3], d.xfrc_applied[pel, :3])
            assert ctrl.aid()[2] >= 0.0 and not np.any(ctrl.aid()[:2])
            if step < 100:
                assert not np.any(d.xfrc_applied)               # standing: nothing applied
            mujoco.mj_step(m, d)
            lowest = min(lowest, float(d.xpos[pel, 2]))
            fell = fell or fallen(ctx, d)
        low[g] = (lowest, fell)
    assert low[0.0][1] and not low[1.0][1], low     # measured: limp, it falls in 0.34 s; caught at 0.72 m
    assert low[1.0][0] > 0.65
    with pytest.raises(CodesignError, match="fit_harness"):
        ReflexController(params="start", fit_harness=2)


@pytest.mark.slow
def test_posture_reflex_holds_a_full_body_trunk_up():
    """myofullbody, the pelvis held in the air for 1 s: the stretch reflexes of the 336 muscles
    outside the legs keep the head within 10 cm of its standing height above the pelvis; with them
    off (tone only) the trunk folds over."""
    s = Setup(SetupSpec(human="myofullbody", device=None, task="walk", human_controller="reflex",
                        human_controller_options={"params": "start"}))
    m, ctx = s.comp.model, s.comp.ctx
    pelvis, head = m.body(s.human.segment_map["pelvis"]).id, m.body("head").id
    root = m.joint(s.human.root_joint)
    qa, da = root.qposadr[0], root.dofadr[0]

    def head_over_pelvis(posture):
        c = ReflexController(params="start", posture=posture)
        d = mujoco.MjData(m)
        s.comp.reset(d, s.human.default_pose())
        standing = d.xpos[head, 2] - d.xpos[pelvis, 2]
        q0 = d.qpos[qa:qa + 7].copy()
        q0[2] += 0.3
        c.reset(ctx, d, 0.0)
        assert c._others.size > 300
        for k in range(500):
            d.qpos[qa:qa + 7] = q0
            d.qvel[da:da + 6] = 0.0
            c(ctx, d, k * m.opt.timestep)
            mujoco.mj_step(m, d)
        return standing, d.xpos[head, 2] - d.xpos[pelvis, 2]
    standing, held = head_over_pelvis(None)
    _, folded = head_over_pelvis({"tone": 0.01, "k_length": 0.0, "k_velocity": 0.0})
    assert held > standing - 0.10
    assert folded < standing - 0.25


@pytest.mark.slow
def test_imitation_start_lowers_the_excitation_error_it_reports(tmp_path):
    """codesign_reflex.imitate: the fitted gains replay the recorded gait's group excitations
    closer than the starting values (the loss it reports is recomputed here)."""
    from codesign_reflex import imitate
    rows, target, reflex, ctx, scratch, _ = imitate.record("myolegs", 0.4)
    assert rows.shape[0] == target.shape[0] == 100 and target.shape[1] == 2 * len(GROUPS)
    values, start, best = imitate.fit(rows, target, reflex, ctx, scratch, budget=12, seed=1)
    assert best <= start
    assert imitate.replay_loss(reflex, ctx, scratch, rows, target, values) == pytest.approx(best)
    assert imitate.replay_loss(reflex, ctx, scratch, rows, target, dict(P.START)) == pytest.approx(start)


def test_set_parameters_changes_only_the_given_ones(tmp_path):
    """A fit over some parameters (``free``) keeps the others at the loaded file's values."""
    f = tmp_path / "p.json"
    P.save(f, {**P.START, "G_VAS": 2.5, "K_TA": 3.0})
    c = ReflexController(params=f, free=["K_TA"])
    assert [d.name for d in c.parameter_space()] == ["K_TA"]
    c.set_parameters({"K_TA": 4.0})
    assert c.p["K_TA"] == 4.0 and c.p["G_VAS"] == 2.5
    with pytest.raises(CodesignError, match="free"):
        ReflexController(params=f, free=["nothing"])


def test_published_start_maps_song_conventions(tmp_path):
    """MyoSuite's baseline in this controller's conventions: the swing target 69.1 deg from the
    horizontal is a leg 20.9 deg ahead of the vertical; the TA threshold phi_ankle 78.1 deg is 11.9
    deg of dorsiflexion; the file it writes loads."""
    from codesign_reflex import published
    p = published.myosuite_baseline()
    assert np.degrees(p["alpha0"]) == pytest.approx(90 - (0.7035372 * 20 + 55), abs=1e-4)
    assert np.degrees(p["ankle_tgt"]) == pytest.approx(90 - (0.9030468 * 20 + 60), abs=1e-4)
    assert p["G_GAS"] == pytest.approx(3.237641 * 1.2, rel=1e-6) and p["K_SOL_L"] == 0.0
    f = tmp_path / "myosuite.json"
    assert published.main(["--out", str(f)]) == 0
    assert ReflexController(params=f).p == pytest.approx(p)


def test_start_at_speed_sets_the_pelvis_speed_and_keeps_the_heading(setup):
    """``start_at_speed``: every start moves at the target speed, in the reference's direction."""
    m = setup.comp.model
    ctx = setup.comp.ctx
    dof = m.jnt_dofadr[m.joint(setup.human.root_joint).id]
    for t0 in (0.0, 0.3):                       # the built-in gait moves at 1.42 and 0.52 m/s there
        d = mujoco.MjData(m)
        setup.comp.reset(d, setup.references[0].pose(t0))
        v0 = d.qvel[dof:dof + 2].copy()
        ReflexController(params="start", speed=1.2, start_at_speed=True).reset(ctx, d, t0)
        v = d.qvel[dof:dof + 2]
        assert np.hypot(*v) == pytest.approx(1.2, rel=1e-9)
        assert np.dot(v, v0) / (np.linalg.norm(v) * np.linalg.norm(v0)) == pytest.approx(1.0, abs=1e-9)
    with pytest.raises(CodesignError, match="start_at_speed"):
        ReflexController(start_at_speed="yes")


_TICK_HASH = """
import hashlib, sys, warnings
warnings.filterwarnings("ignore")
import numpy as np
from codesign.sim.rollout import rollout
from codesign.sim.setup import Setup, SetupSpec
s = Setup(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                    human_controller_options={"params": "start"}, task_options={"trials": 1}))
rec, _ = rollout(s.comp, s.human_ctrl, None, 0.6, record_every=1)
print(hashlib.sha256(np.ascontiguousarray(rec["excitation"]).tobytes()).hexdigest())
"""


def test_compiled_tick_is_its_python_source_bit_for_bit():
    """numba compiles ``law.py`` with IEEE arithmetic: the episode's excitations are the same
    bits as the same source run as plain Python (NUMBA_DISABLE_JIT)."""
    import os
    import subprocess
    import sys
    hashes = []
    for disable in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": disable}
        out = subprocess.run([sys.executable, "-c", _TICK_HASH], env=env, capture_output=True, text=True,
                             timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        hashes.append(out.stdout.strip().splitlines()[-1])
    assert hashes[0] == hashes[1]


def _excitations_at(ctrl, ctx, m, d, qadr: int, sign: float, deg: float, **gains):
    """The grouped muscles' excitations and their groups' stimulations with one joint held at
    ``deg`` (canonical) for longer than every delay, after setting ``gains``."""
    ctrl.p.update(gains)
    d.qpos[qadr] = sign * np.radians(deg)
    mujoco.mj_forward(m, d)
    for _ in range(2 * ctrl._nbuf):
        ctrl(ctx, d, 0.0)
    return d.ctrl[ctrl._ctrl_grouped].copy(), ctrl._stim[ctrl._group_idx].copy()


def test_hip_rotation_reflex_excites_the_rotators_that_turn_the_hip_back(setup):
    """The hip-rotation reflex: with the right hip rotated externally, the muscles that rotate it
    internally (by MuJoCo's moment arms) are excited above their group's stimulation, the external
    rotators are not; rotated internally, the other way round; at gain 0 nothing changes."""
    m, d, ctrl = _fresh(setup, setup.human.default_pose())
    ctx = setup.comp.ctx
    rot = m.jnt_qposadr[ctx.human_joints["hip_rotation_r"]]
    sign = setup.human.joint_sign("hip_rotation_r")
    w = ctrl._w_rot
    right = ctrl._group_idx < len(GROUPS)
    internal = np.flatnonzero(right & (w > 0))
    external = np.flatnonzero(right & (w < 0))
    assert internal.size and external.size
    names = [m.actuator(a).name for a in ctrl._ctrl_grouped]
    assert any(names[k].startswith("glmax") for k in external)     # gluteus maximus: an external rotator

    def excitations(deg, **gains):
        return _excitations_at(ctrl, ctx, m, d, rot, sign, deg, **gains)

    u, group = excitations(-20.0, K_hip_rot=2.0, Kd_hip_rot=0.0, rot_tgt=0.0)
    assert np.all(u[internal] > group[internal] + 1e-3) and np.allclose(u[external], group[external])
    u, group = excitations(20.0)
    assert np.all(u[external] > group[external] + 1e-3) and np.allclose(u[internal], group[internal])
    u, group = excitations(-20.0, K_hip_rot=0.0)
    assert np.array_equal(u, group)


def test_foot_roll_reflex_everts_an_inverted_foot(setup):
    """The foot-roll reflex: with the right foot inverted, the muscles that evert it (the
    peroneals, by MuJoCo's subtalar moment arms) are excited above their group's stimulation and
    the invertors (tibialis posterior) are not; everted, the other way round; at gain 0 nothing
    changes. Without it the SOL group's invertors outweigh its peroneals: the walkers stood on the
    foot's outer edge at the subtalar limit."""
    m, d, ctrl = _fresh(setup, setup.human.default_pose())
    ctx = setup.comp.ctx
    sub = m.jnt_qposadr[m.joint("subtalar_angle_r").id]     # myo-sim: inversion > 0
    w = ctrl._w_sub
    right = ctrl._group_idx < len(GROUPS)
    names = [m.actuator(a).name for a in ctrl._ctrl_grouped]
    evertors = np.flatnonzero(right & (w < 0))
    invertors = np.flatnonzero(right & (w > 0))
    assert {names[k] for k in evertors} >= {"perlong_r", "perbrev_r"}
    assert "tibpost_r" in {names[k] for k in invertors}

    def excitations(deg, **gains):
        return _excitations_at(ctrl, ctx, m, d, sub, 1.0, deg, **gains)

    u, group = excitations(15.0, K_sub=2.0, Kd_sub=0.0, sub_tgt=0.0)
    assert np.all(u[evertors] > group[evertors] + 1e-3) and np.allclose(u[invertors], group[invertors])
    u, group = excitations(-15.0)
    assert np.all(u[invertors] > group[invertors] + 1e-3) and np.allclose(u[evertors], group[evertors])
    u, group = excitations(15.0, K_sub=0.0)
    assert np.array_equal(u, group)
