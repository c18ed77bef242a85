"""The reflex controller's per-tick arithmetic, compiled with numba.

A tick reads a dozen sensors and evaluates about two hundred scalar expressions per leg; in Python
that cost about as much as the physics step it controls. Compiled, the tick costs a few
microseconds (``bench/bench_reflex.py``). The code is the circuit of ``controller.py``'s
docstring, written once here: ``controller.py`` only gathers MuJoCo's arrays and writes the
excitations.

Numba compiles with IEEE semantics (no fast-math), so the arithmetic is the same operations in the
same order as plain Python floats; ``tests/test_reflex.py`` checks the compiled tick against the
reference Python circuit on recorded sensor rows.

Layouts shared with ``controller.py``:

* a sensor row (``ROW``): foot loads 0-1, sagittal leg angles 2-3, frontal leg angles 4-5, hip /
  knee / ankle angles 6-11 (right, left), trunk pitch 12 and roll 13, pelvis forward and rightward
  speed 14-15, pelvis offsets over each foot 16-17, hip rotations 18-19, the pelvis ahead of each
  leg's stance foot 20-21 (the other leg's ankle), subtalar angles 22-23 (inversion > 0), the
  pelvis' heading from the target heading 24 (counter-clockwise from above > 0), group forces
  ``GF : GF + 2 NG`` (right groups, then left) and group fibre lengths ``GF + 2 NG : GF + 4 NG``;
* the phase of each leg, one row of 0/1 flags (``PHASE``);
* the parameters, one array in ``params.NAMES`` order.
"""
from __future__ import annotations

import math
from enum import IntEnum

from numba import njit

from . import params as P
from .groups import GROUPS

NG = len(GROUPS)
#: the first group column of a sensor row
GF = 25
ROW = GF + 4 * NG
#: phase flags per leg, in this column order
PHASE = ("contact", "st", "sw", "flex_k", "hold_k", "stop_l", "hold_l", "unloaded")
CONTACT, ST, SW, FLEX_K, HOLD_K, STOP_L, HOLD_L, UNLOADED = range(len(PHASE))
#: the most ticks the "unloaded" column counts (int8 flags)
UNLOADED_MAX = 100
#: foot load (body weights) above which a foot counts as loaded (stance), below which as unloaded
LOAD_ON, LOAD_OFF = 0.05, 0.02
PRE_STIM = 0.01
HAB, HAD, HFL, GLU, HAM, RF, VAS, BFSH, GAS, SOL, TA = (GROUPS.index(g) for g in
                                                      ("HAB", "HAD", "HFL", "GLU", "HAM", "RF", "VAS",
                                                       "BFSH", "GAS", "SOL", "TA"))
#: parameter indices into the parameter array (``p[Q.alpha0]``): numba reads IntEnum members as constants
Q = IntEnum("Q", {n: k for k, n in enumerate(P.NAMES)})


@njit(cache=True)
def _pos(x):
    """``max(x, 0.0)`` exactly as Python gives it (a NaN passes through)."""
    return 0.0 if x < 0.0 else x


@njit(cache=True)
def _stim(x):
    return PRE_STIM if x < PRE_STIM else (1.0 if x > 1.0 else x)


@njit(cache=True)
def sense(row, xanchor, hip_j, ank_j, qpos, qadr, qsign, trunk_mat, trunk_up, qvel, root_dof,
          pelvis_pos, half_width, heading):
    """The kinematic sensors (row 2-24) from MuJoCo's arrays; loads and group signals are filled
    by the caller. ``heading``: the target heading, a horizontal unit vector (x, y)."""
    h0, h1 = xanchor[hip_j[0]], xanchor[hip_j[1]]
    a0, a1 = xanchor[ank_j[0]], xanchor[ank_j[1]]
    rx, ry = h0[0] - h1[0], h0[1] - h1[1]
    n = math.sqrt(rx * rx + ry * ry)            # (not hypot: numba's and libm's differ in the last bit)
    n = n if n > 1e-9 else 1e-9
    rx, ry = rx / n, ry / n                     # rightward, horizontal
    fx, fy = -ry, rx                            # forward = up x right
    for s in range(2):
        hip, ank = (h0, a0) if s == 0 else (h1, a1)
        lx, ly, lz = ank[0] - hip[0], ank[1] - hip[1], ank[2] - hip[2]
        down = -lz
        row[2 + s] = math.atan2(lx * fx + ly * fy, down)
        lat = lx * rx + ly * ry
        row[4 + s] = math.atan2(lat if s == 0 else -lat, down)
    for k in range(6):                          # hip r l, knee r l, ankle r l
        row[6 + k] = qpos[qadr[k]] / qsign[k]
    row[18] = qpos[qadr[6]] / qsign[6]          # hip rotation r l (internal > 0)
    row[19] = qpos[qadr[7]] / qsign[7]
    row[22] = qpos[qadr[8]] / qsign[8]          # subtalar r l (inversion > 0)
    row[23] = qpos[qadr[9]] / qsign[9]
    u0 = trunk_mat[0] * trunk_up[0] + trunk_mat[1] * trunk_up[1] + trunk_mat[2] * trunk_up[2]
    u1 = trunk_mat[3] * trunk_up[0] + trunk_mat[4] * trunk_up[1] + trunk_mat[5] * trunk_up[2]
    u2 = trunk_mat[6] * trunk_up[0] + trunk_mat[7] * trunk_up[1] + trunk_mat[8] * trunk_up[2]
    row[12] = math.atan2(u0 * fx + u1 * fy, u2)
    row[13] = math.atan2(u0 * rx + u1 * ry, u2)
    vx, vy = qvel[root_dof], qvel[root_dof + 1]
    row[14] = vx * fx + vy * fy
    row[15] = vx * rx + vy * ry
    # pelvis offset towards each side over the other (stance) foot, minus half the hip width
    row[16] = (pelvis_pos[0] - a1[0]) * rx + (pelvis_pos[1] - a1[1]) * ry - half_width
    row[17] = (a0[0] - pelvis_pos[0]) * rx + (a0[1] - pelvis_pos[1]) * ry - half_width
    # pelvis ahead of the other (stance) leg's ankle, forward: the sagittal placement's offset
    row[20] = (pelvis_pos[0] - a1[0]) * fx + (pelvis_pos[1] - a1[1]) * fy
    row[21] = (pelvis_pos[0] - a0[0]) * fx + (pelvis_pos[1] - a0[1]) * fy
    # the pelvis' heading (forward, square to the hip axis) from the target heading
    row[24] = math.atan2(heading[0] * fy - heading[1] * fx, heading[0] * fx + heading[1] * fy)


@njit(cache=True)
def _contact(phase, s, load, lift_ticks):
    """A foot's contact, with hysteresis in load; a loaded foot unloads once its load has stayed
    below LOAD_OFF for more than ``lift_ticks`` ticks (0: at the first)."""
    if not phase[s, CONTACT]:
        now = load > LOAD_ON
        phase[s, CONTACT] = now
        phase[s, UNLOADED] = 0
        return now
    if load > LOAD_OFF:
        phase[s, UNLOADED] = 0
        return True
    if phase[s, UNLOADED] < UNLOADED_MAX:
        phase[s, UNLOADED] += 1
    if phase[s, UNLOADED] > lift_ticks:
        phase[s, CONTACT] = 0
        phase[s, UNLOADED] = 0
        return False
    return True


@njit(cache=True)
def initial_phase(phase, s, load, alpha, alpha0):
    """A leg's phase at the first tick, from the state itself."""
    st = load > LOAD_ON
    phase[s, :] = 0
    phase[s, CONTACT] = st
    phase[s, ST] = st
    phase[s, SW] = not st
    if not st:                                  # a leg in the air at reset: swinging forward
        phase[s, FLEX_K] = alpha < alpha0 - 0.3
        phase[s, HOLD_K] = not phase[s, FLEX_K]


@njit(cache=True)
def _update_phase(phase, s, contact, alpha, dalpha, knee, a_tgt, knee_sw_tgt, alpha_delta, flex_lead,
                  alpha_land):
    # touch-down: stance, once the swing has brought the leg within alpha_land of its placement
    # (a toe that scuffs the ground behind the hip does not end the swing; alpha_land 2, the
    # starting value, accepts any touch-down, as first written)
    if contact and not phase[s, ST] and alpha > a_tgt - alpha_land:
        phase[s, :] = 0
        phase[s, CONTACT] = 1
        phase[s, ST] = 1
    elif not contact and phase[s, ST]:          # lift-off: swing, flex the knee first
        phase[s, :] = 0
        phase[s, SW] = 1
        phase[s, FLEX_K] = 1
    if phase[s, SW]:
        if phase[s, FLEX_K]:
            # early-swing knee flexion ends at its target, or once the leg is within flex_lead of its
            # placement: a knee that never reaches the target (the vasti's tone against the short
            # head) would else keep the swing in flexion to touch-down, without its braking and
            # landing phases (flex_lead -0.5, the starting value: 0.5 rad past the target, never)
            if knee > knee_sw_tgt or alpha > a_tgt - flex_lead:
                phase[s, FLEX_K] = 0
                phase[s, HOLD_K] = 1
        else:
            if phase[s, HOLD_K] and alpha > a_tgt:
                phase[s, HOLD_K] = 0
            if alpha > a_tgt - alpha_delta:
                phase[s, STOP_L] = 1
            if phase[s, STOP_L] and dalpha < 0:  # the leg started to retract
                phase[s, HOLD_L] = 1


@njit(cache=True)
def law(S, M, L, dS, dK, dT, dF, p, speed, phase, stim, tick_dt):
    """The reflex circuits on the delayed rows S (short), M (medium), L (long delay) and the rates
    dS (leg angles), dK (knees), dT (trunk pitch, roll), dF (frontal leg angles); updates ``phase``
    and writes ``stim`` (right groups, then left). ``tick_dt``: the tick's period (s)."""
    load0, load1 = S[0], S[1]
    # supraspinal layer (long delay): placement targets
    v_err = L[14] - speed
    a_tgt = p[Q.alpha0] + p[Q.c_v] * v_err
    # unloaded ticks a stance foot may have before lift-off (lift_ms 0: none, as before)
    lift_ticks = int(math.ceil(p[Q.lift_ms] * 1e-3 / tick_dt - 1e-9)) if p[Q.lift_ms] > 0.0 else 0
    contact0 = _contact(phase, 0, load0, lift_ticks)
    contact1 = _contact(phase, 1, load1, lift_ticks)
    trail = -1
    if contact0 and contact1:
        trail = 0 if (S[2] - a_tgt) < (S[3] - a_tgt) else 1
    a_common = a_tgt
    # efference copy: each leg's hip flexor and extensor commands of the last tick, and whether it swung
    e_hfl0, e_hfl1 = _pos(stim[HFL] - p[Q.tone_hip]), _pos(stim[NG + HFL] - p[Q.tone_hip])
    e_glu0, e_glu1 = _pos(stim[GLU] - p[Q.tone_hip]), _pos(stim[NG + GLU] - p[Q.tone_hip])
    e_sw0, e_sw1 = phase[0, SW] == 1, phase[1, SW] == 1
    for s in range(2):
        load_s = load0 if s == 0 else load1
        load_c = load1 if s == 0 else load0
        # this leg's placement: further ahead the further the pelvis is ahead of the stance foot
        # (Song & Geyer 2015's d term; 0: the velocity term alone)
        a_tgt = a_common + p[Q.c_d] * L[20 + s]
        _update_phase(phase, s, contact0 if s == 0 else contact1, S[2 + s], dS[s], M[8 + s], a_tgt,
                      p[Q.knee_sw_tgt], p[Q.alpha_delta], p[Q.flex_lead], p[Q.alpha_land])
        st, sw = phase[s, ST] == 1, phase[s, SW] == 1
        sw0 = st and trail == s
        st_st = st and not sw0
        load_c = load_c if load_c < 1.0 else 1.0
        ld = load_s if load_s < 1.0 else 1.0
        alpha, dalpha = S[2 + s], dS[s]
        theta = S[12] - p[Q.theta_tgt]
        dtheta = dT[0]
        roll = S[13] if s == 0 else -S[13]      # trunk leaning towards this leg's side > 0
        droll = dT[1] if s == 0 else -dT[1]
        knee, dknee, ankle = M[8 + s], dK[s], L[10 + s]
        f0 = GF + s * NG                        # group forces, medium (F) and long (FL) delay
        l0 = GF + (2 + s) * NG                  # group fibre lengths (L0): long (LL), medium (LM)
        af_tgt = p[Q.alpha_f0] + p[Q.c_fv] * (L[15] if s == 0 else -L[15]) \
            + p[Q.c_fd] * L[16 + s]
        e_a = a_tgt - alpha                     # > 0: the leg is behind its placement target
        e_f = af_tgt - S[4 + s]
        swing_w = (load_c if sw0 else 0.0) + (1.0 if sw else 0.0)
        keep = (1.0 if st_st else 0.0) + ((1.0 - load_c) if sw0 else 0.0)
        hold_l = 1.0 if phase[s, HOLD_L] else 0.0
        # hip, sagittal: trunk PD in stance, placement PD in swing, hold before landing
        glu3 = ld * _pos(p[Q.Kp_trunk_ext] * theta + p[Q.Kd_trunk_ext] * dtheta) if st else 0.0
        hfl3 = ld * _pos(-p[Q.Kp_trunk_flx] * theta - p[Q.Kd_trunk_flx] * dtheta) if st else 0.0
        hfl6 = swing_w * _pos(p[Q.Kp_swing_hfl] * e_a - p[Q.Kd_swing_hfl] * dalpha)
        glu6 = swing_w * _pos(-p[Q.Kp_swing_glu] * e_a + p[Q.Kd_swing_glu] * dalpha)
        hfl10 = hold_l * _pos(p[Q.K_hold_hip] * e_a)
        # stance hip against the swinging leg's hip torque on the pelvis
        other_sw = e_sw1 if s == 0 else e_sw0
        comp = p[Q.k_comp] * ld if (st and other_sw) else 0.0
        glu_c = comp * (e_hfl1 if s == 0 else e_hfl0)
        hfl_c = comp * (e_glu1 if s == 0 else e_glu0)
        # a swinging foot on the ground (behind its placement: else stance has begun) lifts the leg
        stumble = p[Q.K_stumble] * ld if sw else 0.0
        glu10 = hold_l * _pos(-p[Q.K_hold_hip] * e_a)
        # hip, frontal: pelvis roll in stance, frontal placement in swing
        hab3 = ld * (p[Q.tone_HAB] + _pos(p[Q.Kp_roll_hab] * -roll + p[Q.Kd_roll_hab] * -droll)) \
            if st else 0.0
        had3 = ld * _pos(p[Q.Kp_roll_had] * roll + p[Q.Kd_roll_had] * droll) if st else 0.0
        hab6 = swing_w * _pos(p[Q.Kp_swing_hab] * e_f - p[Q.Kd_swing_hab] * dF[s])
        had6 = swing_w * _pos(-p[Q.Kp_swing_had] * e_f + p[Q.Kd_swing_had] * dF[s])
        # hamstrings: trunk share in stance, braking near the target in swing
        ham9 = (1.0 if phase[s, STOP_L] else 0.0) \
            * _pos(p[Q.K_HAM_stop] * (alpha - (a_tgt - p[Q.alpha_delta])))
        ham = p[Q.r_HAM_GLU] * glu3 + ham9
        # knee
        off = _pos(p[Q.knee_off_st] - knee)  # > 0: the stance knee close to extension
        vas = keep * (p[Q.G_VAS] * M[f0 + VAS] - p[Q.K_VAS_knee] * off
                      + p[Q.K_VAS_L] * _pos(M[l0 + VAS] - p[Q.L_VAS0])) \
            + hold_l * _pos(p[Q.K_hold_vas] * (knee - p[Q.knee_tgt]))
        rf = keep * p[Q.G_RF] * M[f0 + RF] \
            + (1.0 if phase[s, HOLD_K] else 0.0) * _pos(p[Q.Kd_RF_hold] * dknee)
        flex_w = (load_c if sw0 else 0.0) + (1.0 if phase[s, FLEX_K] else 0.0)
        bfsh = keep * p[Q.K_BFSH_knee] * off \
            + flex_w * _pos(p[Q.K_BFSH_flex] * (p[Q.knee_sw_tgt] - knee) + p[Q.Kd_BFSH_alpha] * dalpha) \
            + _pos(p[Q.G_BFSH_HAM] * (ham9 - p[Q.HAM0])) \
            + hold_l * _pos(p[Q.K_hold_bfsh] * (p[Q.knee_tgt] - knee)) + stumble
        # ankle: stance plantarflexors by positive force feedback plus a stretch (length) reflex,
        # which gives the ankle a stable stance equilibrium where force feedback alone runs away,
        # and push-off driven by the leg angle: excited once the stance leg is behind alpha_push
        # A trailing leg's drive is cut by k_ds_push x the other leg's load in double support: else a
        # leg far behind pins its toes with saturated plantarflexors, its load never falls below
        # LOAD_OFF and its swing never starts (k_ds_push 0: the circuit as before, bit for bit)
        push = _pos(p[Q.alpha_push] - alpha)
        unload = 1.0 - p[Q.k_ds_push] * load_c if sw0 else 1.0
        # The trailing leg pushes off by K_*_ds x the other leg's load (0: no such drive), and the
        # force signal is capped at F_cap (4, the upper bound, is above any group force reached)
        cap = p[Q.F_cap]
        f_sol = L[f0 + SOL] if L[f0 + SOL] < cap else cap
        f_gas = L[f0 + GAS] if L[f0 + GAS] < cap else cap
        ds = load_c if sw0 else 0.0
        sol = (p[Q.G_SOL] * f_sol + p[Q.K_SOL_L] * _pos(L[l0 + SOL] - p[Q.L_SOL0])
               + p[Q.K_SOL_push] * push) * unload + p[Q.K_SOL_ds] * ds if st else 0.0
        gas = (p[Q.G_GAS] * f_gas + p[Q.K_GAS_L] * _pos(L[l0 + GAS] - p[Q.L_GAS0])
               + p[Q.K_GAS_push] * push) * unload + p[Q.K_GAS_ds] * ds if st else 0.0
        # plantarflexion protection: the stance drive cut past ank_off (K_ank_prot 0: as before);
        # tibialis anterior's reciprocal inhibition keeps reading the drive before the cut
        sol_ta = sol
        if st and p[Q.K_ank_prot] != 0.0:
            prot = p[Q.K_ank_prot] * _pos(p[Q.ank_off] - ankle)
            sol -= prot
            gas -= prot
        # tibialis anterior: its length reflex on a swing target of its own, and cut by the stance load
        ta_tgt = p[Q.ankle_tgt] + (p[Q.d_ankle_tgt_sw] if sw else 0.0)
        ta_len = p[Q.K_TA] * (ta_tgt - ankle) * ((1.0 - p[Q.k_TA_load] * ld) if st else 1.0)
        ta = _pos(ta_len) - (p[Q.G_TA_SOL] * sol_ta if st else 0.0) + stumble
        o = s * NG
        hip0, ank0 = p[Q.tone_hip], p[Q.tone_SOL]
        stim[o + HAB] = _stim(PRE_STIM + hab3 + hab6)
        stim[o + HAD] = _stim(PRE_STIM + had3 + had6)
        stim[o + HFL] = _stim(hip0 + hfl3 + hfl6 + hfl10 + stumble + hfl_c)
        stim[o + GLU] = _stim(hip0 + glu3 + glu6 + glu10 + glu_c)
        stim[o + HAM] = _stim(hip0 + ham)
        stim[o + RF] = _stim(PRE_STIM + rf)
        # the vasti are silent in people's swing; tone_VAS x vas_sw there (1: the same tone in every phase)
        tone_vas = p[Q.tone_VAS] if st else p[Q.tone_VAS] * p[Q.vas_sw]
        stim[o + VAS] = _stim(tone_vas + vas)
        stim[o + BFSH] = _stim(PRE_STIM + bfsh)
        stim[o + GAS] = _stim(ank0 + gas)
        stim[o + SOL] = _stim(ank0 + sol)
        stim[o + TA] = _stim(PRE_STIM + ta)


@njit(cache=True)
def loads(out, con_geom, con_adr, con_dim, efc_force, geom_side, elliptic, bw):
    """Each foot's normal contact force over body weight (``out``: right, left), from MuJoCo's
    constraint forces: an elliptic cone's normal row, or a pyramid's 2 (dim - 1) edge forces."""
    out[0] = 0.0
    out[1] = 0.0
    for i in range(con_geom.shape[0]):
        side = max(geom_side[con_geom[i, 0]], geom_side[con_geom[i, 1]])
        adr = con_adr[i]
        if side < 0 or adr < 0:
            continue
        if elliptic:
            normal = efc_force[adr]
        else:
            ne = max(2 * (con_dim[i] - 1), 1)
            normal = efc_force[adr]
            for e in range(1, ne):
                normal += efc_force[adr + e]
        out[side] += normal
    out[0] /= bw
    out[1] /= bw


@njit(cache=True)
def groups(row, act_force, act_length, muscles, grouped, group_idx, w_force, w_len, LT, L0):
    """Group forces (summed force over the group's summed peak isometric force) and group fibre
    lengths (the F0-weighted mean of (length - tendon) / L0) into the row."""
    row[GF:GF + 4 * NG] = 0.0
    for j in range(grouped.shape[0]):
        k = grouped[j]
        a = muscles[k]
        g = group_idx[j]
        row[GF + g] += -act_force[a] * w_force[j]
        row[GF + 2 * NG + g] += w_len[j] * ((act_length[a] - LT[k]) / L0[k])


@njit(cache=True)
def _rate(buf, i, nbuf, lo, tick_dt, out):
    """Two-tick difference of row ``i``'s columns lo, lo + 1 (zero before there are two)."""
    if i < 2:
        out[0] = 0.0
        out[1] = 0.0
        return
    a, b = buf[i % nbuf], buf[(i - 2) % nbuf]
    out[0] = (a[lo] - b[lo]) / (2 * tick_dt)
    out[1] = (a[lo + 1] - b[lo + 1]) / (2 * tick_dt)


@njit(cache=True)
def excite(ctrl, ctrl_grouped, group_idx, stim, w_rot, S, drot, p, w_sub, L, dsub, info, dyaw, hab_rot):
    """Each grouped muscle's excitation: its group's stimulation plus the hip-rotation reflex, by
    the muscle's rotation moment arm ``w_rot`` (signed, canonical: > 0 rotates the hip internally;
    0 for a muscle that barely rotates it), against the rotation from ``rot_tgt`` (short delay),
    and in stance, by load, against the pelvis' heading error and its rate ``dyaw`` (long delay,
    supraspinal); and the foot-roll reflex, by its subtalar arm ``w_sub`` (> 0 inverts the foot),
    against the roll from ``sub_tgt`` (long delay, as the ankle). ``info``: stance and load (right,
    left) as the circuits saw them; ``hab_rot``: HAB's rotators, which get ``HAB_ext`` of the group's
    stimulation. ``rot_inh``: the share of the rotation drive that inhibits the wrong-way rotators."""
    K, Kd, tgt = p[Q.K_hip_rot], p[Q.Kd_hip_rot], p[Q.rot_tgt]
    Ks, Kds, stgt = p[Q.K_sub], p[Q.Kd_sub], p[Q.sub_tgt]
    Ky, Kdy = p[Q.K_yaw], p[Q.Kd_yaw]
    hab_ext = p[Q.HAB_ext]
    inh = p[Q.rot_inh]
    # heading: a pelvis turned counter-clockwise over the right stance foot has rotated that hip
    # externally, over the left one internally; each stance hip rotates it back, by load
    yaw = (0.0, 0.0)
    if Ky != 0.0 or Kdy != 0.0:
        turn = Ky * L[24] + Kdy * dyaw
        l0 = info[2] if info[2] < 1.0 else 1.0
        l1 = info[3] if info[3] < 1.0 else 1.0
        yaw = (turn * l0 if info[0] else 0.0, -turn * l1 if info[1] else 0.0)
    for j in range(ctrl_grouped.shape[0]):
        g = group_idx[j]
        u = stim[g]
        if hab_ext != 1.0 and hab_rot[j]:
            u = _stim(u * hab_ext)
        s = 0 if g < NG else 1
        w = w_rot[j]
        # w x (0 - x) is -w x x exactly: with the heading reflex off, the rotation reflex as before
        if w != 0.0 and (K != 0.0 or Kd != 0.0 or Ky != 0.0 or Kdy != 0.0):
            v = w * (yaw[s] - (K * (S[18 + s] - tgt) + Kd * drot[s]))
            # a muscle that turns the hip the way the drive turns it back is excited, one that turns
            # it further inhibited by rot_inh of the same drive (x - 0 * y is x exactly: as before)
            u = _stim(u + _pos(v) - inh * _pos(-v))
        w = w_sub[j]
        if w != 0.0 and (Ks != 0.0 or Kds != 0.0):
            u = _stim(u + _pos(-w * (Ks * (L[22 + s] - stgt) + Kds * dsub[s])))
        ctrl[ctrl_grouped[j]] = u


@njit(cache=True)
def circuits(buf, n, lags, tick_dt, p, speed, phase, init, stim, info, rates):
    """The circuits on the ring buffer's delayed rows (row ``n`` the newest; ``lags``: short,
    medium, long, in ticks), the first tick (``init``) setting each leg's phase from the state;
    writes the groups' stimulations into ``stim`` and stance and load (right, left) into ``info``."""
    nbuf = buf.shape[0]
    ls, lm, ll = lags[0], lags[1], lags[2]
    S = buf[max(n - ls, 0) % nbuf]
    M = buf[max(n - lm, 0) % nbuf]
    L = buf[max(n - ll, 0) % nbuf]
    _rate(buf, n - ls, nbuf, 2, tick_dt, rates[0])      # leg angle rates
    _rate(buf, n - lm, nbuf, 8, tick_dt, rates[1])      # knee rates
    _rate(buf, n - ls, nbuf, 12, tick_dt, rates[2])     # trunk pitch, roll rates
    _rate(buf, n - ls, nbuf, 4, tick_dt, rates[6])      # frontal leg angle rates (outward > 0)
    if init:
        for s in range(2):
            initial_phase(phase, s, S[s], S[2 + s], p[Q.alpha0])
    law(S, M, L, rates[0], rates[1], rates[2], rates[6], p, speed, phase, stim, tick_dt)
    info[0] = phase[0, ST]
    info[1] = phase[1, ST]
    info[2] = S[0]
    info[3] = S[1]


@njit(cache=True)
def tick(buf, n, lags, tick_dt, p, speed, phase, init, stim, info, rates,
         xanchor, hip_j, ank_j, qpos, qadr, qsign, trunk_mat, trunk_up, qvel, root_dof, pelvis_pos,
         half_width, heading, con_geom, con_adr, con_dim, efc_force, geom_side, elliptic, bw,
         act_force, act_length, muscles, grouped, group_idx, w_force, w_len, LT, L0,
         ctrl, ctrl_grouped, w_rot, w_sub, hab_rot):
    """One control tick: sense into row ``n`` of the ring buffer ``buf``, run the circuits on the
    delayed rows, write the grouped muscles' excitations into ``ctrl``. ``info``: stance and load
    (right, left) as the circuit saw them; ``rates``: scratch (7 x 2); ``heading``: the target
    heading (x, y)."""
    nbuf = buf.shape[0]
    row = buf[n % nbuf]
    sense(row, xanchor, hip_j, ank_j, qpos, qadr, qsign, trunk_mat, trunk_up, qvel, root_dof,
          pelvis_pos, half_width, heading)
    loads(row[0:2], con_geom, con_adr, con_dim, efc_force, geom_side, elliptic, bw)
    groups(row, act_force, act_length, muscles, grouped, group_idx, w_force, w_len, LT, L0)
    circuits(buf, n, lags, tick_dt, p, speed, phase, init, stim, info, rates)
    ls = lags[0]
    S = buf[max(n - ls, 0) % nbuf]
    _rate(buf, n - ls, nbuf, 18, tick_dt, rates[3])     # hip rotation rates
    ll = lags[2]
    L = buf[max(n - ll, 0) % nbuf]
    _rate(buf, n - ll, nbuf, 22, tick_dt, rates[4])     # subtalar rates
    _rate(buf, n - ll, nbuf, 23, tick_dt, rates[5])     # subtalar left, heading rates
    excite(ctrl, ctrl_grouped, group_idx, stim, w_rot, S, rates[3], p, w_sub, L, rates[4], info, rates[5, 1],
           hab_rot)


@njit(cache=True)
def rotation_vector(R, out):
    """The rotation vector (axis x angle, rad) of the rotation matrix ``R`` (3 x 3) into ``out``:
    MuJoCo's ``mju_mat2Quat`` then ``mju_quat2Vel`` with dt 1, written out so the planar aid runs
    compiled."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        w = 0.5 * math.sqrt(1.0 + tr)
        x, y, z = 0.25 * (R[2, 1] - R[1, 2]) / w, 0.25 * (R[0, 2] - R[2, 0]) / w, 0.25 * (R[1, 0] - R[0, 1]) / w
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        x = 0.5 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, y, z = 0.25 * (R[2, 1] - R[1, 2]) / x, 0.25 * (R[0, 1] + R[1, 0]) / x, 0.25 * (R[0, 2] + R[2, 0]) / x
    elif R[1, 1] > R[2, 2]:
        y = 0.5 * math.sqrt(1.0 - R[0, 0] + R[1, 1] - R[2, 2])
        w, x, z = 0.25 * (R[0, 2] - R[2, 0]) / y, 0.25 * (R[0, 1] + R[1, 0]) / y, 0.25 * (R[1, 2] + R[2, 1]) / y
    else:
        z = 0.5 * math.sqrt(1.0 - R[0, 0] - R[1, 1] + R[2, 2])
        w, x, y = 0.25 * (R[1, 0] - R[0, 1]) / z, 0.25 * (R[0, 2] + R[2, 0]) / z, 0.25 * (R[1, 2] + R[2, 1]) / z
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-15:
        out[0] = out[1] = out[2] = 0.0
        return
    angle = 2.0 * math.atan2(s, w)
    if angle > math.pi:
        angle -= 2.0 * math.pi
    out[0], out[1], out[2] = x / s * angle, y / s * angle, z / s * angle


@njit(cache=True)
def planar_aid(xfrc, aid, g, p, vel, lat, lat0, R, R0, R_root, w_local, err):
    """The planar fitting aid (controller ``fit_planar``): a sideways spring-damper on the pelvis
    (2,000 N/m, 300 N s/m) and a roll and heading spring-damper (400 N m/rad, 40 N m s/rad, pitch
    left free) towards the start's plane, scaled by ``g``; added to ``xfrc`` (the pelvis' row of
    ``xfrc_applied``) and to ``aid`` (force, moment). ``err``: scratch (3)."""
    f = -g * (2000.0 * (p[0] * lat[0] + p[1] * lat[1] + p[2] * lat[2] - lat0)
              + 300.0 * (vel[0] * lat[0] + vel[1] * lat[1] + vel[2] * lat[2]))
    Rrel = R @ R0.T
    rotation_vector(Rrel, err)
    w = R_root @ w_local
    tau0 = -g * (400.0 * err[0] + 40.0 * w[0])
    tau1 = -g * (400.0 * err[1] + 40.0 * w[1])
    tau2 = -g * (400.0 * err[2] + 40.0 * w[2])
    along = tau0 * lat[0] + tau1 * lat[1] + tau2 * lat[2]
    tau0, tau1, tau2 = tau0 - along * lat[0], tau1 - along * lat[1], tau2 - along * lat[2]
    for i in range(3):
        xfrc[i] += f * lat[i]
        aid[i] = f * lat[i]
    xfrc[3] += tau0
    xfrc[4] += tau1
    xfrc[5] += tau2
    aid[3] += tau0
    aid[4] += tau1
    aid[5] += tau2


#: the rails fitting aid's gains: pelvis position (N/m, N s/m) and orientation (N m/rad, N m s/rad)
RAILS_K, RAILS_D, RAILS_KR, RAILS_DR = 20000.0, 2000.0, 2000.0, 200.0


@njit(cache=True)
def rails_aid(xfrc, aid, g, p_t, R_t, v_t, w_t, p, R, v, w, err):
    """The rails fitting aid (controller ``fit_rails``): a spring-damper pulling the pelvis (position
    ``p``, rotation ``R``, linear and angular velocity ``v``, ``w``; world frame) to its target on
    the reference's path (``p_t``, ``R_t``, ``v_t``, ``w_t``), scaled by ``g``; added to ``xfrc``
    (the pelvis' row of ``xfrc_applied``) and to ``aid``. ``err``: scratch (3)."""
    rotation_vector(R_t @ R.T, err)
    for i in range(3):
        f = g * (RAILS_K * (p_t[i] - p[i]) + RAILS_D * (v_t[i] - v[i]))
        tau = g * (RAILS_KR * err[i] + RAILS_DR * (w_t[i] - w[i]))
        xfrc[i] += f
        xfrc[3 + i] += tau
        aid[i] += f
        aid[3 + i] += tau
