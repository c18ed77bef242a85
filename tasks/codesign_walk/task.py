"""The ``walk`` task: periodic gait references (built-in normative or an OpenSim file), each with its
pelvis height refitted so that this human's feet reach the floor."""
from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from codesign.humankit import lowest_point
from codesign.interfaces import CodesignError, Ground, Human, Pose, Task

from .normative import ADAPTATION, FILE_ADAPTATION, FILE_ADAPTATION_FULL, IDENTITY, normative_reference
from .opensim import file_references
from .retarget import adapt_reference
from .reference import PeriodicReference, design_matrix, fit_fourier

#: mean over the cycle of the lowest foot point (m): ~1 cm into the floor, so the stance foot carries
#: weight through MuJoCo's soft contact instead of hovering (see docs/human-control.md)
FOOT_TARGET = -0.01
OPTIONS = ("reference", "trials", "belt_speed", "adaptation", "trunk_lean_deg", "ground")
#: Harmonics of the pelvis translation that the no-slip fit keeps.  The per-frame no-slip pelvis has
#: kinks where the stance foot changes; with the joints' 8 harmonics the fit turned them into ringing:
#: on the gait10dof18musc OpenSim trial its 6th and 8th harmonics of pelvis_tx were 5.7 and 3.4 mm (peak forward
#: accelerations ~5 m/s^2 each) where the measured pelvis has 0.8 and 0.3 mm.  Muscles cannot make
#: such accelerations, so the tracking controller's balance aid saturated; with 4 harmonics
#: myofullbody walked 4 of 4 start phases x 4 cycles instead of 1 of 4 (measured, README).
PELVIS_HARMONICS = 4

_COMPILED: dict[str, tuple[Any, Any]] = {}     # human key -> (model, data), compiled once


def _human_key(human: Human) -> str:
    # name plus info(): two instances of one human class built with different options differ
    return f"{type(human).__module__}.{type(human).__qualname__}:{human.name}:{sorted(human.info().items())!r}"


def _model_data(human: Human, model=None):
    """``model`` with fresh data, or the human's own model compiled once and cached."""
    import mujoco
    if model is not None:
        return model, mujoco.MjData(model)
    key = _human_key(human)
    if key not in _COMPILED:
        with warnings.catch_warnings():   # myo_sim's specs warn about their own empty attach prefix
            warnings.filterwarnings("ignore", message=".*empty prefix.*")
            m = human.build_spec().compile()
        _COMPILED[key] = (m, mujoco.MjData(m))
    return _COMPILED[key]


def foot_heights(reference: PeriodicReference, human: Human, model=None, samples: int = 20) -> np.ndarray:
    """Lowest foot point (m) at ``samples`` times over one cycle of ``reference`` on ``human``."""
    model, data = _model_data(human, model)
    geoms = human.foot_geoms(model)
    out = []
    for t in np.arange(samples) * reference.period / samples:
        human.set_pose(model, data, reference.pose(float(t)))
        out.append(lowest_point(model, data, geoms))
    return np.array(out)


def fit_pelvis_height(reference: PeriodicReference, human: Human, model=None, target: float = FOOT_TARGET,
                      samples: int = 20) -> PeriodicReference:
    """Copy of ``reference`` with a constant ``pelvis_height_offset`` such that the cycle mean of the
    per-frame lowest foot point is ``target``.  One step suffices: foot heights move 1:1 with
    pelvis_ty (the reference's joint angles do not change)."""
    low = foot_heights(reference, human, model, samples)
    dz = reference.pelvis_height_offset + target - float(np.mean(low))
    return reference.replace(pelvis_height_offset=dz)


def _forward_axis(human: Human, model, data) -> np.ndarray:
    """World direction of canonical pelvis_tx for this human (models may face any way)."""
    pelvis = model.body(human.segment_map["pelvis"]).id
    pts = []
    for tx in (0.0, 1.0):
        human.set_pose(model, data, Pose(joints={}, pelvis={"pelvis_tx": tx, "pelvis_ty": 1.0}))
        pts.append(data.xpos[pelvis].copy())
    return (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])


def stance_speeds(reference: PeriodicReference, human: Human, model=None, samples: int = 50) -> np.ndarray:
    """Backward speed (m/s) of the stance foot's calcaneus relative to the pelvis at ``samples``
    times over the cycle (stance foot = the foot whose lowest point is lower).  Walking without
    slipping means ``speed`` equals these."""
    model, data = _model_data(human, model)
    fwd = _forward_axis(human, model, data)
    geoms = human.foot_geoms(model)
    cal = {s: model.body(human.segment_map[f"calcn_{s}"]).id for s in "rl"}
    # geoms of each foot: walk up the tree from the geom's body to a calcaneus
    side = {}
    for g in geoms:
        b = model.geom_bodyid[g]
        while b not in cal.values():
            b = model.body_parentid[b]
        side.setdefault(b, []).append(g)
    still, h, out = reference.replace(speed=0.0), 1e-4, []
    for t in np.arange(samples) * reference.period / samples:
        human.set_pose(model, data, still.pose(float(t)))
        b = min(side, key=lambda k: lowest_point(model, data, side[k]))
        x0 = data.xpos[b] @ fwd
        human.set_pose(model, data, still.pose(float(t) + h))
        out.append(-(data.xpos[b] @ fwd - x0) / h)
    return np.array(out)


def fit_speed(reference: PeriodicReference, human: Human, model=None, samples: int = 50) -> PeriodicReference:
    """Copy of ``reference`` whose forward speed is the median stance-foot speed on this human, so
    the stance foot stays (in the median) where it landed.  The shared OpenSim trial gives 1.02 m/s
    on myolegs, where the notes found a 1.0 m/s belt made the feet barely slide."""
    return reference.replace(speed=float(np.median(stance_speeds(reference, human, model, samples))))


def _support_point(model, data, g) -> np.ndarray:
    """World point of geom ``g`` that is lowest (its support point along -z)."""
    import mujoco
    G = mujoco.mjtGeom
    t, size = int(model.geom_type[g]), model.geom_size[g]
    c, r = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
    az = r[2]                                   # z components of the local axes
    down = np.array([0.0, 0.0, 1.0])
    if t == G.mjGEOM_SPHERE:
        return c - size[0] * down
    if t == G.mjGEOM_CAPSULE:
        return c - np.sign(az[2] or 1.0) * size[1] * r[:, 2] - size[0] * down
    if t == G.mjGEOM_ELLIPSOID:
        w = (size ** 2) * az                    # local direction, scaled: support of an ellipsoid
        return c - r @ w / np.sqrt(np.sum((size * az) ** 2))
    if t == G.mjGEOM_BOX:
        return c - r @ (np.sign(az) * size)
    q = c.copy()                                # meshes etc.: straight below the centre
    q[2] = lowest_point(model, data, [g])
    return q


def no_slip_profile(reference: PeriodicReference, human: Human, model=None, samples: int = 100):
    """(ts, vel, low, swing): per sample over one cycle, the pelvis forward velocity (m/s) that keeps the
    stance foot's lowest material point still (the stance foot is the lower one), that point's
    height with the pelvis at ``reference``'s pelvis_ty, and the other foot's height above it (m).
    The spread of ``vel`` says how hard the joint angles make the body's forward motion: a person's
    pelvis speed varies by about +-0.1 m/s over a stride."""
    model, data = _model_data(human, model)
    fwd = _forward_axis(human, model, data)
    geoms = human.foot_geoms(model)
    cal = {model.body(human.segment_map[f"calcn_{s}"]).id for s in "rl"}
    feet: dict[int, list[int]] = {}
    for g in geoms:
        b = model.geom_bodyid[g]
        while b not in cal:
            b = model.body_parentid[b]
        feet.setdefault(b, []).append(g)
    base = reference.replace(phase=0.0, speed=0.0, pelvis_height_offset=0.0)
    flat = dict(base.coeffs)
    if "pelvis_tx" in flat:
        flat["pelvis_tx"] = np.zeros_like(flat["pelvis_tx"])
    still = base.replace(coeffs=flat)
    period, h = reference.period, 1e-4
    ts = np.arange(samples) * period / samples
    vel, low, swing = np.zeros(samples), np.zeros(samples), np.zeros(samples)
    for i, t in enumerate(ts):
        human.set_pose(model, data, still.pose(float(t)))
        lows = {k: lowest_point(model, data, feet[k]) for k in feet}
        foot = min(lows, key=lows.get)
        g = min(feet[foot], key=lambda k: lowest_point(model, data, [k]))
        p = _support_point(model, data, g)
        b = model.geom_bodyid[g]
        local = data.xmat[b].reshape(3, 3).T @ (p - data.xpos[b])       # the material point
        low[i] = p[2]
        swing[i] = max(lows.values()) - lows[foot]
        human.set_pose(model, data, still.pose(float(t) + h))
        p2 = data.xpos[b] + data.xmat[b].reshape(3, 3) @ local
        vel[i] = -((p2 - p) @ fwd) / h
    return ts, vel, low, swing


#: Most a file's stance may ask the pelvis to move backwards per cycle (m) before the posture
#: retarget is judged inconsistent (see backward_travel).  Measured on myofullbody with the posture
#: offsets: the gait10dof18musc OpenSim trial 2.5 mm, Gait2354 subject01_walk1 7 mm (both walk every start
#: phase), Moco's example3DWalking 62 mm and OpenSim's tutorial normal.mot 150 mm (both fall).
MAX_BACKWARD_TRAVEL = 0.02


def backward_travel(reference: PeriodicReference, human: Human, model=None, samples: int = 100,
                    profile=None) -> float:
    """How far (m per cycle) the pelvis would have to move *backwards* for the stance foot not to
    slip: the no-slip velocity's negative part, integrated.  In a kinematically consistent gait the
    lower foot always moves backwards under the pelvis (the built-in gait: never below 0.49 m/s);
    where the lower foot moves forwards it is lifting off before the other one has landed -- joint
    angles whose double support this body's legs cannot reproduce.  ``profile``: that
    ``no_slip_profile(reference, human, model, samples)``, when the caller already has it."""
    _, vel, _, _ = no_slip_profile(reference, human, model, samples) if profile is None else profile
    return float(np.clip(-vel, 0.0, None).sum() * reference.period / samples)


def _cycle_key(reference: PeriodicReference) -> tuple:
    """What no_slip_profile depends on: the cycle, not a variant's phase, speed or name (the task's
    variants of one file are one cycle at different phases)."""
    return (reference.period, tuple(sorted(reference.lower.items())),
            tuple((k, np.asarray(v).tobytes()) for k, v in reference.coeffs.items()))


def fit_ground_contact(reference: PeriodicReference, human: Human, model=None, samples: int = 100,
                       depth: float = 0.01, harmonics: int = PELVIS_HARMONICS, profile=None) -> PeriodicReference:
    """Make the reference kinematically consistent with this human's legs: per frame, the pelvis
    moves forward exactly as fast as the stance foot's lowest material point moves backward relative
    to it (no slip), and rises or sinks so that point sits ``depth`` in the floor.  Replaces
    pelvis_tx's periodic part, the speed and pelvis_ty; joint angles are untouched.  A constant
    speed and offset (``fit_speed`` + ``fit_pelvis_height``) left the built-in gait's stance foot
    sliding 0.2 m/s and the tracking controller falling (measured).  The new pelvis_tx / pelvis_ty keep
    ``harmonics`` harmonics (``PELVIS_HARMONICS``): smooth enough for muscles to follow.  ``profile``:
    ``no_slip_profile(reference, human, model, samples)``, when the caller already has it."""
    ts, vel, low, _ = no_slip_profile(reference, human, model, samples) if profile is None else profile
    period = reference.period
    speed = float(np.mean(vel))
    # pelvis_tx periodic part: integral of (v - mean v), zero mean
    x = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) - speed) * (period / samples)])[:samples]
    x -= x.mean()
    coeffs = dict(reference.coeffs)
    coeffs["pelvis_tx"], _, _ = fit_fourier(ts, x, period, harmonics)
    ty = reference.coeffs.get("pelvis_ty")
    ty_now = (design_matrix(ts, period, len(ty) // 2) @ ty) if ty is not None else np.zeros(samples)
    coeffs["pelvis_ty"], _, _ = fit_fourier(ts, ty_now - depth - low, period, harmonics)
    return reference.replace(coeffs=coeffs, speed=speed, pelvis_height_offset=0.0)


class WalkTask(Task):
    """Walking at a constant speed.  Options:

    * ``reference``: a .mot/.sto path; None or "normative" for the built-in gait adapted to the model;
      "textbook" for its unadapted tables.
    * ``adaptation``: a dict of ``normative.IDENTITY`` keys replacing the default change: for the
      built-in gait ``normative.ADAPTATION``; for a file ``normative.FILE_ADAPTATION`` (its posture
      part: constant joint offsets), or ``normative.FILE_ADAPTATION_FULL`` where the posture offsets
      leave the file's stance inconsistent on the human (``backward_travel``); ``{}`` takes the
      tables / the file as they are.
    * ``trunk_lean_deg``: trunk flexion over the pelvis (deg) replacing the lumbar offset of whichever
      adaptation applies (the built-in gait's is 6.9): 24 lets the full body walk with the balance
      aid's force capped at 8 N, 30 with the exoskeleton too (``docs/aid-free-walking.md``; the
      command line's default for myofullbody with the tracking controller).
    * ``trials``: how many reference variants (default 10).
    * ``belt_speed``: "auto" (default: fitted to the human so the stance foot does not slide, any
      reference), None (the built-in gait's own speed, 1.25 m/s nominal; 1.0 m/s for treadmill
      files), or m/s (the built-in gait and treadmill files; overground files keep their speed).
    * ``ground``: None (default: the human's flat floor) or ``{"at_m", "step_m", "slope_deg"}``: flat
      up to ``at_m`` (default 2) along the walking direction from the world origin, then a step of
      ``step_m`` (< 0: down) and a slope of ``slope_deg`` (< 0: downhill) beyond
      (``codesign.interfaces.Ground``).  The reference stays the flat-ground gait: a reference-free
      controller (``reflex``) meets the change as it comes; ``tracking`` keeps following flat ground."""
    name = "walk"

    def __init__(self, reference: str | None = None, trials: int = 10, belt_speed="auto", adaptation=None,
                 trunk_lean_deg=None, ground=None, **unknown):
        if unknown:
            raise CodesignError(f"walk task: unknown option(s) {', '.join(sorted(unknown))} "
                                f"(known: {', '.join(OPTIONS)})")
        self.options = self._check({"reference": reference, "trials": trials, "belt_speed": belt_speed,
                                    "adaptation": adaptation, "trunk_lean_deg": trunk_lean_deg,
                                    "ground": ground})
        self._cache: dict[tuple, list[PeriodicReference]] = {}

    @staticmethod
    def _check(o: dict) -> dict:
        try:
            o["trials"] = int(o["trials"])
        except (TypeError, ValueError):
            raise CodesignError(f"walk task: trials must be an integer, got {o['trials']!r}") from None
        if o["trials"] < 1:
            raise CodesignError(f"walk task: trials must be >= 1, got {o['trials']}")
        bs = o["belt_speed"]
        if bs is not None and bs != "auto":
            try:
                o["belt_speed"] = float(bs)
            except (TypeError, ValueError):
                raise CodesignError(f"walk task: belt_speed must be m/s or 'auto', got {bs!r}") from None
        ad = o.get("adaptation")
        if ad is not None:
            if not isinstance(ad, Mapping) or set(ad) - set(IDENTITY) or not all(
                    isinstance(v, (int, float)) and np.isfinite(v) for v in ad.values()):
                raise CodesignError(f"walk task: adaptation must map {', '.join(IDENTITY)} to numbers, got {ad!r}")
            o["adaptation"] = dict(sorted(ad.items()))
        lean = o.get("trunk_lean_deg")
        if lean is not None:
            if isinstance(lean, bool) or not isinstance(lean, (int, float)) or not -10 <= lean <= 45:
                raise CodesignError(f"walk task: trunk_lean_deg must be a number of degrees in -10..45, got {lean!r}")
            o["trunk_lean_deg"] = float(lean)
        g = o.get("ground")
        if g is not None and not isinstance(g, Ground):
            if not isinstance(g, Mapping) or set(g) - {f.name for f in dataclasses.fields(Ground)}:
                raise CodesignError(f"walk task: ground must be an object with at_m, step_m, slope_deg, got {g!r}")
            o["ground"] = Ground(**g)
        ref = o["reference"]
        if ref not in (None, "", "normative", "textbook"):
            p = Path(ref).expanduser()
            if not p.is_file():
                raise CodesignError(f"walk task: reference file not found: {ref}")
            if p.suffix.lower() not in (".mot", ".sto"):
                raise CodesignError(f"walk task: reference must be an OpenSim .mot or .sto file, got {p.name}")
            o["reference"] = str(p)
        elif ref != "textbook":
            o["reference"] = None
        return o

    def _base(self, opts: dict, adaptation=None) -> list[PeriodicReference]:
        """Reference variants before any human-specific height fit (cached per option set).
        ``adaptation`` (files only) overrides ``opts["adaptation"]``; neither: FILE_ADAPTATION."""
        ad = opts.get("adaptation") if adaptation is None else adaptation
        builtin = opts["reference"] in (None, "textbook")
        if builtin and opts["reference"] == "textbook":
            ad = {}
        if opts.get("trunk_lean_deg") is not None:     # the lumbar offset of whichever change applies
            base = ad if ad is not None else (ADAPTATION if builtin else FILE_ADAPTATION)
            ad = {**base, "lumbar_off": -float(opts["trunk_lean_deg"])}
        key = (opts["reference"], opts["trials"], opts["belt_speed"], None if ad is None else tuple(sorted(ad.items())))
        if key not in self._cache:
            if builtin:
                refs = [normative_reference(i, adaptation=ad) for i in range(opts["trials"])]
                if isinstance(opts["belt_speed"], float):
                    refs = [r.replace(speed=opts["belt_speed"]) for r in refs]
                self._cache[key] = refs
            else:
                refs = file_references(opts["reference"], opts["trials"], opts["belt_speed"])
                ad = FILE_ADAPTATION if ad is None else ad
                if ad:   # a belt speed the user fixed stays fixed whatever period_scale does
                    keep = isinstance(opts["belt_speed"], float)
                    refs = [adapt_reference(r, ad).replace(**({"speed": r.speed} if keep else {})) for r in refs]
                self._cache[key] = refs
        return self._cache[key]

    def _file_default(self, opts: dict, human: Human, profile) -> list[PeriodicReference]:
        """A file without an explicit adaptation: the posture retarget, or the fuller one where the
        posture offsets leave the stance inconsistent on this human's legs (``backward_travel``).
        ``profile(ref)``: its no-slip profile on ``human``."""
        refs = self._base(opts, FILE_ADAPTATION)
        travel = backward_travel(refs[0], human, profile=profile(refs[0]))
        if travel <= MAX_BACKWARD_TRAVEL:
            return refs
        warnings.warn(f"walk task: {Path(opts['reference']).name}: with the posture offsets its stance asks the "
                      f"pelvis to move {travel * 100:.0f} cm backwards per cycle on {human.name}; using "
                      f"normative.FILE_ADAPTATION_FULL (its hip/knee/ankle amplitudes and timing as well)",
                      stacklevel=2)
        return [r.replace(name=f"{r.name} (FILE_ADAPTATION_FULL)") for r in self._base(opts, FILE_ADAPTATION_FULL)]

    def _options(self, options: Mapping[str, Any] | None) -> dict:
        """This task's options with the walk options of ``options`` (others: not ours), checked."""
        opts = dict(self.options)
        opts.update({k: v for k, v in (options or {}).items() if k in OPTIONS})
        return self._check(opts)

    def ground(self, options: Mapping[str, Any] | None = None) -> Ground | None:
        """The ``ground`` option: a slope or a step ``at_m`` ahead of the world origin along the
        walking direction (codesign.interfaces.Ground); None: the human's flat floor."""
        return self._options(options)["ground"]

    def references(self, human: Human, options: Mapping[str, Any] | None = None) -> list[PeriodicReference]:
        opts = self._options(options)
        profiles: dict[tuple, tuple] = {}

        def profile(r):   # one no-slip profile per distinct cycle (~0.25 s each on myofullbody)
            key = _cycle_key(r)
            if key not in profiles:
                profiles[key] = no_slip_profile(r, human)
            return profiles[key]

        if opts["reference"] not in (None, "textbook") and opts["adaptation"] is None:
            refs = self._file_default(opts, human, profile)
        else:
            refs = self._base(opts)
        if opts["belt_speed"] == "auto":     # per-frame no-slip pelvis motion on this human's legs
            return [fit_ground_contact(r, human, profile=profile(r)) for r in refs]
        return [fit_pelvis_height(r, human) for r in refs]

    def default_duration(self) -> float:
        return 2.0 * self._base(self.options)[0].period

    def default_warmup(self) -> float:
        # A walker put on the reference pose and speed at t0 (a device's modules placed on the
        # segments) starts with a transient: the largest strap force of a one-cycle episode, 56 N at
        # 2 % of the cycle, was 1.8x the largest of the next cycle (myolegs + OpenExo,
        # docs/optimizer-notes.md), and it was what the interaction term optimized.  A quarter
        # cycle is simulated before the objective looks.
        return 0.25 * self._base(self.options)[0].period
