"""The sensors as OpenExo's firmware sees them: heel and toe force-sensitive resistors (FSRs), joint
encoders, and the firmware's percent-gait estimate from ground strikes.

Where each rule comes from (naubiomech/OpenExo, ExoCode/src, commit 7871826):

* ``FSR::read`` (FSR.cpp): ``calibrated = (raw - cal_min) / (cal_max - cal_min)``; the calibration
  is the min/max over a 5 s window (``_cal_time = 5000`` ms, FSR.h), then refined to the mean of the
  per-step max and min over ``_num_steps = 7`` steps (steps split by a Schmitt trigger at 0.33/0.66
  of the calibration range).  The reading is not clipped (the PJMC controller saturates it at 1.2).
* Ground contact (``FSR::_calc_ground_contact``): a Schmitt trigger on the calibrated reading, on
  above ``_upper_threshold_percent_ground_contact = 0.25``, off below
  ``_lower_threshold_percent_ground_contact = 0.15`` (FSR.h; ``fsr_config::FSR_UPPER_THRESHOLD`` /
  ``FSR_LOWER_THRESHOLD`` in Config.h).
* Ground strike (``Side::_check_ground_strike``): from swing (heel and toe both off), a rising edge
  of the heel *or* the toe contact (the toe for flat-foot landings).
* Expected step duration (``Side::_update_expected_duration``): the mean of the last
  ``_num_steps_avg = 3`` strike-to-strike times; a new time enters only if it lies within
  [0.25 x min, 1.75 x max] of the stored ones (``expected_duration_window_*_coeff``, SideData.cpp).
* Percent gait (``Side::_calc_percent_gait``): ``100 * (t - t_strike) / expected``, saturated at 100;
  -1 (unknown, here NaN) while no expected duration exists.

What is ours (the simulation side, "assumed" in the README): the raw FSR value is the normal contact
force (N) between the floor and the foot in a region along the foot's long axis; calibration from
body weight or from a measured episode instead of a 5 s standing/walking window; the firmware
computes the mean as soon as its 3-slot buffer is full (the firmware waits one more strike); the
optional warm start that seeds the buffer with the reference gait's period.
"""
from __future__ import annotations

import collections
import dataclasses
from collections.abc import Mapping

import mujoco
import numpy as np

from codesign.errors import CodesignError
from codesign.modeltools import subtree_bodies

REGIONS = ("heel", "toe")
#: OpenExo FSR.h ground-contact Schmitt thresholds (fraction of the calibrated reading)
UPPER_THRESHOLD = 0.25
LOWER_THRESHOLD = 0.15
#: OpenExo Side.h _num_steps_avg and SideData.cpp expected-duration window
NUM_STEPS_AVG = 3
WINDOW = (0.25, 1.75)
#: OpenExo FSR.h calibration refinement: steps averaged and its Schmitt thresholds
REFINE_STEPS = 7
REFINE_THRESHOLDS = (0.33, 0.66)


def schmitt(value: float, state: bool, lower: float, upper: float) -> bool:
    """OpenExo's utils::schmitt_trigger: on above ``upper``, off below ``lower``, else unchanged."""
    if value >= upper:
        return True
    if value <= lower:
        return False
    return bool(state)


def refine_calibration(raw, steps: int = REFINE_STEPS) -> tuple[float, float]:
    """OpenExo's calibration refinement on a raw FSR series: the initial calibration is its min/max;
    steps are split by a Schmitt trigger at 33 %/66 % of that range; returns (mean of the per-step
    minima, mean of the per-step maxima) over up to ``steps`` complete steps (fewer if the series
    has fewer; the plain min/max if it has none)."""
    x = np.nan_to_num(np.asarray(raw, float).ravel())
    if x.size == 0:
        raise CodesignError("FSR calibration: empty series")
    lo, hi = float(x.min()), float(x.max())
    if not hi > lo:
        return lo, hi
    mid = (lo + hi) / 2
    lower, upper = (lo + f * (hi - lo) for f in REFINE_THRESHOLDS)
    state, smax, smin, maxima, minima = bool(x[0] >= upper), mid, mid, [], []
    for v in x:
        smax, smin = max(smax, v), min(smin, v)
        new = schmitt(v, state, lower, upper)
        if new and not state:                   # a new low -> high transition: the next step
            maxima.append(smax)
            minima.append(smin)
            smax = smin = mid
        state = new
    # the firmware adds a step's extremes at the *next* rising edge; the first entry holds the part
    # of the series before the first rising edge, which has no complete step: drop it
    maxima, minima = maxima[1:steps + 1], minima[1:steps + 1]
    if not maxima:
        return lo, hi
    return float(np.mean(minima)), float(np.mean(maxima))


class FSR:
    """One force-sensitive resistor: raw value -> calibrated reading -> ground-contact state."""

    def __init__(self, cal_min: float = 0.0, cal_max: float | None = None,
                 lower: float = LOWER_THRESHOLD, upper: float = UPPER_THRESHOLD):
        if not 0 <= lower < upper:
            raise CodesignError(f"FSR thresholds: need 0 <= lower < upper, got {lower}, {upper}")
        self.cal_min, self.cal_max = float(cal_min), cal_max
        self.lower, self.upper = float(lower), float(upper)
        self.contact = False
        self.reading = 0.0

    def read(self, raw: float) -> float:
        if self.cal_max is not None and self.cal_max > self.cal_min:
            self.reading = (float(raw) - self.cal_min) / (self.cal_max - self.cal_min)
            self.contact = schmitt(self.reading, self.contact, self.lower, self.upper)
        else:                                    # not calibrated yet: the raw value, no contact
            self.reading, self.contact = float(raw), False
        return self.reading


class Delay:
    """A pure time delay of ``delay`` s on a signal sampled every call (zero-order hold)."""

    def __init__(self, delay: float):
        self.delay = float(delay)
        self.buf: collections.deque = collections.deque()

    def __call__(self, t: float, value):
        if self.delay <= 0:
            return value
        self.buf.append((t, value))
        while len(self.buf) > 1 and self.buf[1][0] <= t - self.delay + 1e-12:
            self.buf.popleft()
        t_old, v_old = self.buf[0]
        return v_old if t_old <= t - self.delay + 1e-12 else np.zeros_like(np.asarray(value, float))


class GaitPhase:
    """OpenExo's percent-gait estimate for one side, from the heel and toe contact states."""

    def __init__(self, num_steps_avg: int = NUM_STEPS_AVG, window: tuple[float, float] = WINDOW):
        if int(num_steps_avg) < 1:
            raise CodesignError(f"num_steps_avg must be >= 1, got {num_steps_avg}")
        self.n = int(num_steps_avg)
        self.window = window
        self.step_times: list[float] = []          # newest first, at most n
        self.expected = np.nan                     # expected step duration, s
        self.last_strike = np.nan
        self.prev_heel = self.prev_toe = False
        self.strike = False

    def warm_start(self, last_strike: float, duration: float) -> None:
        """As if the wearer had walked steadily with ``duration`` s steps, the last strike at
        ``last_strike`` (the buffer full, as after a calibration walk)."""
        self.step_times = [float(duration)] * self.n
        self.expected = float(duration)
        self.last_strike = float(last_strike)

    def _update_expected(self, step: float) -> None:
        if len(self.step_times) < self.n:
            self.step_times.insert(0, step)
        elif self.window[0] * min(self.step_times) <= step <= self.window[1] * max(self.step_times):
            self.step_times = [step] + self.step_times[:-1]
        else:
            return                                  # an outlier step (a stop, a stumble): ignored
        if len(self.step_times) == self.n:
            self.expected = float(np.mean(self.step_times))

    def update(self, t: float, heel: bool, toe: bool) -> float:
        """Feed the contact states at time t; returns percent gait (0-100) or NaN while unknown."""
        self.strike = False
        if not self.prev_heel and not self.prev_toe and (heel or toe):
            self.strike = True
            if np.isfinite(self.last_strike):
                self._update_expected(t - self.last_strike)
            self.last_strike = t
        self.prev_heel, self.prev_toe = bool(heel), bool(toe)
        return self.percent(t)

    def percent(self, t: float) -> float:
        if not (np.isfinite(self.expected) and np.isfinite(self.last_strike)) or self.expected <= 0:
            return np.nan
        return float(min(100.0 * (t - self.last_strike) / self.expected, 100.0))


@dataclasses.dataclass
class SensorOptions:
    """Options of the simulated sensors (every controller of this plugin takes them)."""
    #: FSR calibration: "body_weight" (cal_max = fsr_cal_bw x body weight per region) or a mapping
    #: {"heel": N, "toe": N} (both sides) or {"heel_r": N, ...}: e.g. from :func:`calibration_from_record`
    fsr_calibration: str | Mapping[str, float] = "body_weight"
    #: calibrated maximum per region as a fraction of body weight: the per-foot peak force, as the
    #: firmware's refined calibration takes it, averaged over both feet of a recorded myolegs
    #: episode (heel 1.84 / 1.02 BW, toe 1.83 / 1.58 BW; see the README)
    fsr_cal_bw: Mapping[str, float] = dataclasses.field(default_factory=lambda: {"heel": 1.4, "toe": 1.7})
    #: where the heel and toe FSRs sit along the foot, fractions of its length from the back (the
    #: heel's centre; the ball of the foot, under the 1st metatarsal head / hallux)
    heel_position: float = 0.15
    toe_position: float = 0.75
    fsr_noise: float = 0.0           # std of the calibrated reading's noise (fraction of cal_max)
    fsr_delay: float = 0.0           # s
    encoder_noise: float = 0.0       # std, rad (angle) and rad/s x 10 (velocity)
    encoder_delay: float = 0.0       # s
    fsr_lower: float = LOWER_THRESHOLD
    fsr_upper: float = UPPER_THRESHOLD
    num_steps_avg: int = NUM_STEPS_AVG
    #: seed the step buffer with the reference gait's period and last strike (phase 0 = right heel
    #: strike, left at half a cycle); False: the firmware's cold start (no phase until 3 steps)
    warm_start: bool = True
    seed: int = 0

    def __post_init__(self):
        for k in ("fsr_noise", "fsr_delay", "encoder_noise", "encoder_delay"):
            if not float(getattr(self, k)) >= 0:
                raise CodesignError(f"{k} must be >= 0, got {getattr(self, k)}")
        if not 0 <= float(self.heel_position) < float(self.toe_position) <= 1:
            raise CodesignError(f"FSR positions: need 0 <= heel_position < toe_position <= 1 (fractions of "
                                f"foot length), got {self.heel_position}, {self.toe_position}")
        if not (isinstance(self.fsr_calibration, Mapping) or self.fsr_calibration == "body_weight"):
            raise CodesignError(f"fsr_calibration: 'body_weight' or a mapping region -> N, got {self.fsr_calibration!r}")


OPTION_NAMES = tuple(f.name for f in dataclasses.fields(SensorOptions))


class FootSensors:
    """Heel and toe FSRs of both feet on a composed model, plus the per-side percent-gait estimate.

    Raw FSR values: each floor contact's normal force on a foot is shared between the heel and the
    toe sensor as between the two supports of a rigid beam (lever rule) by the contact point's
    position x along the foot's long axis: toe share = clip((x - x_heel) / (x_toe - x_heel), 0, 1).
    The long axis is the model's forward direction at the standing pose, carried by the calcaneus
    frame; x_heel and x_toe are ``heel_position`` and ``toe_position`` of the foot's extent (its
    collision geoms at the standing pose, toes included).  So a heel strike loads the heel sensor
    only, a flat foot both, and push-off the toe sensor only."""

    def __init__(self, ctx, data, opts: SensorOptions, t0: float):
        m = ctx.model
        self.opts = opts
        self.rng = np.random.default_rng(opts.seed)
        self.sides = [s for s in "rl" if f"calcn_{s}" in ctx.human.segment_map]
        self.calcn, self.bodies, self.axis, self.split, self.extent = {}, {}, {}, {}, {}
        geoms = ctx.human.foot_geoms(m)
        # the foot's long axis and extent, measured at the human's standing pose on scratch data:
        # forward = up x right (as the composer defines it), right from the left to the right hip
        neutral = mujoco.MjData(m)
        ctx.human.set_pose(m, neutral, ctx.human.default_pose())
        mujoco.mj_kinematics(m, neutral)
        f = self._forward(ctx, m, neutral)
        for s in self.sides:
            b = m.body(ctx.human.segment_map[f"calcn_{s}"]).id
            self.calcn[s] = b
            self.bodies[s] = subtree_bodies(m, b)
            self.axis[s] = neutral.xmat[b].reshape(3, 3).T @ f
            pts = self._geom_extent(m, neutral, [g for g in geoms if m.geom_bodyid[g] in self.bodies[s]])
            x = (pts - neutral.xpos[b]) @ f
            lo, hi = float(x.min()), float(x.max())
            self.split[s] = (lo + opts.heel_position * (hi - lo), lo + opts.toe_position * (hi - lo))
            self.extent[s] = (lo, hi)                      # m along the foot from the calcaneus origin
        bw = ctx.body_weight
        self.fsr: dict[str, FSR] = {}
        for s in self.sides:
            for r in REGIONS:
                cal = self._cal_max(r, s, bw)
                self.fsr[f"{r}_{s}"] = FSR(0.0, cal, opts.fsr_lower, opts.fsr_upper)
        self.delay = Delay(opts.fsr_delay)
        self.phase = {s: GaitPhase(opts.num_steps_avg) for s in self.sides}
        if opts.warm_start and ctx.reference is not None and getattr(ctx.reference, "period", None):
            T = float(ctx.reference.period)
            tau = t0 + float(ctx.reference.phase) * T    # reference time at t0
            for s in self.sides:
                off = 0.0 if s == "r" else 0.5
                since = ((tau / T - off) % 1.0) * T                        # time since this side's strike
                self.phase[s].warm_start(t0 - since, T)
        self.raw = {k: 0.0 for k in self.fsr}
        self.percent = {s: np.nan for s in self.sides}
        # a foot that carries load at reset is in stance until it leaves the floor: its FSRs may sit
        # below the contact threshold now (late stance) and rise above it at push-off, which is no
        # strike (the firmware starts standing, calibrating, so it never starts mid-stride)
        # (data.contact is current: the composer's reset ran mj_forward)
        raw = self.forces(m, data)
        self.locked = {s: raw[f"heel_{s}"] + raw[f"toe_{s}"] > 0.0 for s in self.sides}
        for s in self.sides:
            self.phase[s].prev_heel = self.phase[s].prev_toe = self.locked[s]

    def _cal_max(self, region, side, bw):
        c = self.opts.fsr_calibration
        if isinstance(c, Mapping):
            for key in (f"{region}_{side}", region):
                if key in c:
                    return float(c[key])
            raise CodesignError(f"fsr_calibration has no value for '{region}_{side}' or '{region}'")
        frac = self.opts.fsr_cal_bw
        if region not in frac:
            raise CodesignError(f"fsr_cal_bw has no value for '{region}'")
        return float(frac[region]) * bw

    @staticmethod
    def _forward(ctx, m, data) -> np.ndarray:
        """World forward at the standing pose: up x (right hip centre - left hip centre)."""
        hips = [ctx.human_joints.get(f"hip_flexion_{s}") for s in "rl"]
        if None in hips:
            pts = [data.xpos[m.body(ctx.human.segment_map[f"calcn_{s}"]).id] for s in "rl"]
        else:
            pts = [data.xanchor[j] for j in hips]
        right = np.asarray(pts[0]) - np.asarray(pts[1])
        f = np.cross([0.0, 0.0, 1.0], right)
        if not np.linalg.norm(f) > 1e-9:
            raise CodesignError("cannot find the foot's forward axis (hips or feet not apart)")
        return f / np.linalg.norm(f)

    @staticmethod
    def _geom_extent(m, data, geoms) -> np.ndarray:
        """Corner points of the geoms' oriented boxes (world): enough for the extent along an axis."""
        out = []
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        for g in geoms:
            t, size = m.geom_type[g], m.geom_size[g]
            G = mujoco.mjtGeom
            if t == G.mjGEOM_SPHERE:
                half = np.full(3, size[0])
            elif t == G.mjGEOM_CAPSULE:
                half = np.array([size[0], size[0], size[1] + size[0]])
            elif t == G.mjGEOM_CYLINDER:
                half = np.array([size[0], size[0], size[1]])
            elif t in (G.mjGEOM_BOX, G.mjGEOM_ELLIPSOID):
                half = size[:3]
            else:
                half = m.geom_aabb[g][3:]
            R = data.geom_xmat[g].reshape(3, 3)
            out.append(data.geom_xpos[g] + (signs * half) @ R.T)
        if not out:
            raise CodesignError("no foot geoms for the FSRs")
        return np.concatenate(out)

    def forces(self, m, data) -> dict[str, float]:
        """Raw FSR values now: normal floor-contact force (N) per region and side."""
        out = dict.fromkeys(self.fsr, 0.0)
        n = data.ncon
        if n == 0:
            return out
        if not hasattr(self, "_geom_side"):
            self._geom_side = np.full(m.ngeom, -1, int)
            for k, s in enumerate(self.sides):
                self._geom_side[np.isin(m.geom_bodyid, list(self.bodies[s]))] = k
        con = data.contact
        g = con.geom[:n]
        world = m.geom_bodyid[g] == 0
        side = self._geom_side[g]
        foot = np.where(world[:, 0], side[:, 1], np.where(world[:, 1], side[:, 0], -1))
        idx = np.flatnonzero(foot >= 0)
        if idx.size == 0:
            return out
        fn = np.empty(idx.size)
        f6 = np.zeros(6)
        for j, i in enumerate(idx.tolist()):
            mujoco.mj_contactForce(m, data, i, f6)
            fn[j] = f6[0]
        pos = con.pos[idx]
        xpos, xmat = data.xpos, data.xmat
        for k, s in enumerate(self.sides):
            sel = foot[idx] == k
            if not sel.any():
                continue
            b = self.calcn[s]
            x = (pos[sel] - xpos[b]) @ (xmat[b].reshape(3, 3) @ self.axis[s])
            xh, xt = self.split[s]
            w = np.clip((x - xh) / (xt - xh), 0.0, 1.0)
            out[f"heel_{s}"] = float(((1.0 - w) * fn[sel]).sum())
            out[f"toe_{s}"] = float((w * fn[sel]).sum())
        return out

    def update(self, m, data, t: float) -> None:
        raw = self.forces(m, data)
        keys = list(self.fsr)
        vec = self.delay(t, np.array([raw[k] for k in keys]))
        if self.opts.fsr_noise > 0:
            cal = np.array([self.fsr[k].cal_max or 0.0 for k in keys])
            vec = vec + self.rng.normal(0.0, self.opts.fsr_noise, len(keys)) * cal
        for k, v in zip(keys, vec.tolist(), strict=True):
            v = max(v, 0.0)                          # an FSR's voltage cannot go below its rest value
            self.raw[k] = v
            self.fsr[k].read(v)
        for s in self.sides:
            heel, toe = self.fsr[f"heel_{s}"].contact, self.fsr[f"toe_{s}"].contact
            if self.locked[s]:
                if raw[f"heel_{s}"] + raw[f"toe_{s}"] > 0.0:   # the true force, not the noisy one
                    heel = toe = True                # still in the stance it started in
                else:
                    self.locked[s] = False           # off the floor: from now on the FSRs decide
            self.percent[s] = self.phase[s].update(t, heel, toe)

    def reading(self, region: str, side: str) -> float:
        return self.fsr[f"{region}_{side}"].reading

    def contact(self, region: str, side: str) -> bool:
        return self.fsr[f"{region}_{side}"].contact


class Encoders:
    """Device joint encoders: angle and velocity of the given joints, optional noise and delay."""

    def __init__(self, m, joints: Mapping[str, int], noise: float = 0.0, delay: float = 0.0, seed: int = 0):
        self.names = list(joints)
        self.qadr = np.array([m.jnt_qposadr[j] for j in joints.values()], int)
        self.dadr = np.array([m.jnt_dofadr[j] for j in joints.values()], int)
        self.noise, self.rng, self.delay = float(noise), np.random.default_rng(seed + 1), Delay(delay)
        self.q = np.zeros(len(self.names))
        self.qd = np.zeros(len(self.names))

    def update(self, data, t: float) -> None:
        v = self.delay(t, np.concatenate([data.qpos[self.qadr], data.qvel[self.dadr]]))
        if self.noise > 0:
            n = len(self.names)
            v = v + self.rng.normal(0.0, self.noise, 2 * n) * np.repeat([1.0, 10.0], n)
        self.q, self.qd = v[:len(self.names)], v[len(self.names):]


def calibration_from_record(record: Mapping[str, np.ndarray], steps: int = REFINE_STEPS) -> dict[str, float]:
    """An FSR calibration ({"heel_r": N, ...}, the refined maxima) from an episode recorded with one
    of this plugin's controllers (its ``device_fsr_raw_<region>_<side>`` extras): OpenExo's
    calibration refinement, run offline.  Pass the result as ``fsr_calibration``."""
    out = {}
    for key, series in record.items():
        if key.startswith("device_fsr_raw_"):
            _, hi = refine_calibration(series, steps)
            out[key[len("device_fsr_raw_"):]] = hi
    if not out:
        raise CodesignError("no FSR data in this record (device_fsr_raw_* keys): record it with an "
                            "openexo_control controller")
    return out
