"""Muscle metabolic energy models on an episode record: pure numpy, no simulation, no plugin imports.

Models (see ``docs/metabolics.md`` for the equations, parameters and sources):

* ``umberger2010`` -- Umberger (2010), J R Soc Interface 7:1329, as OpenSim's
  ``Umberger2010MuscleMetabolicsProbe`` computes it with ``include_negative_mechanical_work=false``
  (positive contractile work only, lengthening heat 0.3 alpha_S,ST).
* ``umberger2003`` -- Umberger et al. (2003), Comput Methods Biomech Biomed Eng 6:99, the same probe
  with ``include_negative_mechanical_work=true`` (OpenSim's default: negative work counted, lengthening
  heat 4 alpha_S,ST).
* ``bhargava2004`` -- Bhargava et al. (2004), J Biomech 37:81, as OpenSim's
  ``Bhargava2004MuscleMetabolicsProbe`` with its defaults.

Muscle states come from MuJoCo's rigid-tendon muscle (``mju_muscleGain``/``mju_muscleBias``): per
muscle the optimal fibre length ``L0 = (lengthrange[1]-lengthrange[0]) / (range[1]-range[0])``, the
tendon length ``LT = lengthrange[0] - range[0] * L0``, the normalised fibre length
``(actuator_length - LT) / L0``, fibre velocity = actuator velocity (m/s, > 0 lengthening), peak
isometric force ``F0 = gainprm[2]`` (``scale / acc0`` where a model leaves it negative) and the
maximum shortening velocity ``vmax`` (gainprm[6], optimal lengths per second).

Record keys used: ``t``, ``act``, ``excitation``, ``muscle_length``, ``muscle_velocity`` and, when
present, ``muscle_force`` (total tension, N; the active fibre force is it minus MuJoCo's passive force;
without it the active force is computed from MuJoCo's curves). Meta keys: ``muscles``,
``muscle_gainprm``, ``muscle_lengthrange``, ``muscle_acc0`` and ``body_weight_n`` (or
``body_mass_kg``); ``forward`` and the record's ``root_pos`` give the walking speed.
"""
from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from codesign.errors import CodesignError

G = 9.81
#: OpenSim MetabolicMuscleParameter defaults: specific tension (Pa) and density (kg/m^3)
SPECIFIC_TENSION = 0.25e6
DENSITY = 1059.7
DEFAULT_SLOW_TWITCH = 0.5

#: Fraction of slow-twitch (type I) fibres by muscle-name pattern (the name with its _r/_l side
#: suffix removed, lower case; first match wins). Values: Uchida et al. (2016) PLoS ONE 11:e0150378,
#: Table S1, from Johnson et al. (1973) J Neurol Sci 18:111 where measured (as tabulated in Falisse
#: et al. 2019's getSlowTwitchRatios.m); 0.5 where no data. Fast-twitch fraction = 1 - value.
SLOW_TWITCH_TABLE: tuple[tuple[str, float], ...] = (
    (r"^(gl(ut(eus)?)?_?(max|med|min))", 0.55),          # gluteus maximus/medius/minimus
    (r"^semimem", 0.4925),
    (r"^semiten", 0.425),
    (r"^(bflh|bifemlh|bf_?lh|biceps_?femoris_?l)", 0.5425),
    (r"^(bfsh|bifemsh|bf_?sh|biceps_?femoris_?s)", 0.529),
    (r"^add_?mag", 0.552),                               # adductor magnus (all heads)
    (r"^add_?(long|brev)", 0.50),
    (r"^(rec_?fem|rectus_?femoris)", 0.3865),
    (r"^vas_?med", 0.503),
    (r"^vas_?int", 0.543),
    (r"^vas_?lat", 0.455),
    (r"^(gas_?med|med_?gas)", 0.566),
    (r"^(gas_?lat|lat_?gas)", 0.507),
    (r"^sol", 0.803),
    (r"^(tib_?ant|ta$)", 0.70),
    (r"^(tib_?post)", 0.60),
    (r"^(fdl|flex_?dig)", 0.60),
    (r"^(fhl|flex_?hal)", 0.60),
    (r"^(per_?brev|per_?long)", 0.60),
    (r"^per_?tert", 0.75),
    (r"^(edl|ext_?dig|ehl|ext_?hal)", 0.75),
    (r"^(ercspn|erector|il_|iliocost|ltp|longissimus)", 0.60),   # erector spinae (myofullbody IL_*, LTp*)
    (r"^(intobl|int_?obl|io\d)", 0.56),                  # internal oblique (myofullbody IO1..)
    (r"^(extobl|ext_?obl|eo\d)", 0.58),                  # external oblique (myofullbody EO1..)
    # no fibre-type data (0.5): sartorius, gracilis, tensor fasciae latae, iliacus, psoas,
    # piriformis, pectineus, gemelli, quadratus femoris, everything in the upper body
)

_SIDE = re.compile(r"_(r|l)$", re.IGNORECASE)


def slow_twitch_ratio(name: str, overrides: Mapping[str, float] | None = None) -> float:
    """Slow-twitch fibre fraction of a muscle: ``overrides`` (exact name, then stem, then regex on the
    stem) before :data:`SLOW_TWITCH_TABLE`, 0.5 where nothing matches."""
    stem = _SIDE.sub("", name).lower()
    if overrides:
        for key in (name, stem):
            if key in overrides:
                return float(overrides[key])
        for pat, val in overrides.items():
            if re.search(pat, stem):
                return float(val)
    for pat, val in SLOW_TWITCH_TABLE:
        if re.search(pat, stem):
            return val
    return DEFAULT_SLOW_TWITCH


# ---------------------------------------------------------------- MuJoCo's muscle curves (numpy)

def mujoco_fl(L, lmin, lmax):
    """MuJoCo's active force-length curve (engine_util_misc.c mju_muscleGainLength), vectorised."""
    L, lmin, lmax = np.broadcast_arrays(np.asarray(L, float), lmin, lmax)
    a, b = 0.5 * (lmin + 1), 0.5 * (1 + lmax)
    eps = 1e-15
    out = np.zeros(L.shape)
    m1 = (L >= lmin) & (L <= a)
    m2 = (L > a) & (L <= 1)
    m3 = (L > 1) & (L <= b)
    m4 = (L > b) & (L <= lmax)
    x = (L - lmin) / np.maximum(eps, a - lmin)
    out = np.where(m1, 0.5 * x * x, out)
    x = (1 - L) / np.maximum(eps, 1 - a)
    out = np.where(m2, 1 - 0.5 * x * x, out)
    x = (L - 1) / np.maximum(eps, b - 1)
    out = np.where(m3, 1 - 0.5 * x * x, out)
    x = (lmax - L) / np.maximum(eps, lmax - b)
    out = np.where(m4, 0.5 * x * x, out)
    return out


def mujoco_fv(V, fvmax):
    """MuJoCo's force-velocity curve; V = velocity / (L0 vmax), > 0 lengthening."""
    V, fvmax = np.broadcast_arrays(np.asarray(V, float), fvmax)
    y = fvmax - 1
    return np.where(V <= -1, 0.0,
                    np.where(V <= 0, (V + 1) ** 2,
                             np.where(V <= y, fvmax - (y - V) ** 2 / np.maximum(1e-15, y), fvmax)))


def mujoco_fp(L, lmax, fpmax):
    """MuJoCo's passive force curve, in units of F0 (mju_muscleBias / -force)."""
    L, lmax, fpmax = np.broadcast_arrays(np.asarray(L, float), lmax, fpmax)
    b = 0.5 * (1 + lmax)
    x1 = (L - 1) / np.maximum(1e-15, b - 1)
    x2 = (L - b) / np.maximum(1e-15, b - 1)
    return np.where(L <= 1, 0.0, np.where(L <= b, fpmax * 0.5 * x1 * x1, fpmax * (0.5 + x2)))


# ---------------------------------------------------------------- parameters and states

def muscle_parameters(meta: Mapping[str, Any], specific_tension: float = SPECIFIC_TENSION,
                      density: float = DENSITY, slow_twitch: Mapping[str, float] | None = None,
                      muscle_mass: Mapping[str, float] | None = None,
                      human_masses: bool = True) -> dict[str, np.ndarray]:
    """Per-muscle parameters from the recorded MuJoCo muscle parameters (arrays of length M).

    A muscle's mass is, first found: ``muscle_mass`` (kg by name); with ``human_masses`` the human's
    anatomical mass recorded in the meta (``muscle_mass_kg``, from ``Human.muscle_masses``); else
    ``F0 / specific_tension * density * L0`` (OpenSim ``setMuscleMass``).  ``mass_from_human``
    marks the muscles whose mass is the human's."""
    for k in ("muscles", "muscle_gainprm", "muscle_lengthrange", "muscle_acc0"):
        if k not in meta:
            raise CodesignError(f"metabolics: episode meta lacks {k!r} (record the episode with the "
                                f"current codesign.sim.rollout)")
    if specific_tension <= 0 or density <= 0:
        raise CodesignError(f"metabolics: specific_tension and density must be > 0 "
                            f"(got {specific_tension}, {density})")
    names = list(meta["muscles"])
    g = np.asarray(meta["muscle_gainprm"], float).reshape(len(names), -1)
    lr = np.asarray(meta["muscle_lengthrange"], float).reshape(len(names), 2)
    acc0 = np.asarray(meta["muscle_acc0"], float).reshape(len(names))
    r0, r1 = g[:, 0], g[:, 1]
    L0 = (lr[:, 1] - lr[:, 0]) / np.maximum(1e-15, r1 - r0)
    if np.any(L0 <= 0):
        bad = [n for n, x in zip(names, L0) if x <= 0]
        raise CodesignError(f"metabolics: muscle(s) with no length range (L0 <= 0): {bad[:5]}")
    F0 = np.where(g[:, 2] > 0, g[:, 2], g[:, 3] / np.maximum(1e-15, acc0))
    mass = F0 / specific_tension * density * L0
    from_human = np.zeros(len(names), bool)
    if human_masses and meta.get("muscle_mass_kg") is not None:
        given = np.asarray(meta["muscle_mass_kg"], float).reshape(len(names))
        from_human = np.isfinite(given) & (given > 0)
        mass = np.where(from_human, given, mass)
    if muscle_mass:
        for i, n in enumerate(names):
            if n in muscle_mass:
                mass[i] = float(muscle_mass[n])
                from_human[i] = False
    st = np.array([slow_twitch_ratio(n, slow_twitch) for n in names])
    if np.any((st < 0) | (st > 1)):
        raise CodesignError("metabolics: slow-twitch ratios must lie in [0, 1]")
    return {"names": names, "L0": L0, "LT": lr[:, 0] - r0 * L0, "F0": F0, "mass": mass, "mass_from_human": from_human,
            "slow_twitch": st, "lmin": g[:, 4], "lmax": g[:, 5], "vmax": g[:, 6],
            "fpmax": g[:, 7], "fvmax": g[:, 8]}


def muscle_states(record: Mapping[str, Any], p: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Fibre states (T x M) from the record: activation, excitation, normalised length, velocity (m/s
    and L0/s), MuJoCo's FL, active and passive fibre force (N)."""
    M = len(p["names"])
    need = ("act", "excitation", "muscle_length", "muscle_velocity")
    missing = [k for k in need if k not in record]
    if missing:
        raise CodesignError(f"metabolics: episode record lacks {missing} (record the episode with the "
                            f"current codesign.sim.rollout)")

    def arr(k):
        a = np.asarray(record[k], float)
        a = a.reshape(-1, M) if a.size else np.zeros((0, M))
        return a
    act, exc = arr("act"), arr("excitation")
    length, vel = arr("muscle_length"), arr("muscle_velocity")
    lnorm = (length - p["LT"]) / p["L0"]
    fl = mujoco_fl(lnorm, p["lmin"], p["lmax"])
    fpass = p["F0"] * mujoco_fp(lnorm, p["lmax"], p["fpmax"])
    if "muscle_force" in record:
        fact = np.maximum(arr("muscle_force") - fpass, 0.0)
    else:
        fact = p["F0"] * act * fl * mujoco_fv(vel / (p["L0"] * p["vmax"]), p["fvmax"])
    return {"act": act, "exc": exc, "lnorm": lnorm, "v": vel, "vnorm": vel / p["L0"], "fl": fl,
            "f_active": fact, "f_passive": fpass}


# ---------------------------------------------------------------- models (per muscle, W)

def _umberger(s, p, *, include_negative_work: bool, aerobic_factor: float = 1.5,
              recruitment: bool = True, forbid_negative_total_power: bool = True,
              min_heat_rate: str = "active", vmax: float | None = None,
              muscle_effort_scaling: float = 1.0):
    """Umberger et al. 2003 / Umberger 2010 per OpenSim's Umberger2010MuscleMetabolicsProbe
    (computeProbeInputs); rates in W/kg of muscle, returned in W."""
    u = muscle_effort_scaling * s["exc"]
    a = muscle_effort_scaling * s["act"]
    fa = muscle_effort_scaling * s["f_active"]
    ln, v, vn, fl = s["lnorm"], s["v"], s["vnorm"], s["fl"]
    A = np.where(u > a, u, 0.5 * (u + a))
    r = np.broadcast_to(p["slow_twitch"], u.shape).astype(float)
    if recruitment:                       # Bhargava's orderly recruitment (OpenSim default on)
        us = r * np.sin(0.5 * math.pi * u)
        uf = (1 - r) * (1 - np.cos(0.5 * math.pi * u))
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.where(u == 0, 1.0, us / (us + uf))
    S = aerobic_factor
    h = 128 * (1 - r) + 25
    A06 = np.power(np.maximum(A, 0.0), 0.6)
    am = np.where(ln <= 1.0, S * A06 * h, S * A06 * (0.4 * h + 0.6 * h * fl))
    vm = np.asarray(p["vmax"], float) if vmax is None else np.full(len(p["names"]), float(vmax))
    a_ft = 153.0 / vm
    a_st = 100.0 / (vm / 2.5)
    st = np.minimum(-a_st * vn, 100.0)
    ft = a_ft * vn * (1 - r)
    sh = S * A * A * (st * r - ft)
    lg = S * A * ((4.0 if include_negative_work else 0.3) * a_st * vn)
    sl = np.where(vn <= 0, sh, lg)
    sl = np.where(ln > 1.0, sl * fl, sl)
    w = -fa * v
    if not include_negative_work:
        w = np.where(v <= 0, w, 0.0)
    w = w / p["mass"]
    if forbid_negative_total_power:
        e = am + sl + w
        sl = np.where(e < 0, sl - e, sl)
    heat = am + sl
    clamp = _min_heat_clamp(heat, 1.0, A, min_heat_rate)
    m = p["mass"]
    return {"activation_maintenance": am * m, "shortening_lengthening": sl * m,
            "mechanical_work": w * m, "min_heat_clamp": clamp * m}


def _min_heat_clamp(heat, floor, A, mode):
    """The addition that lifts a muscle's heat rate to ``floor`` (Umberger 2003 p104): ``active`` where
    the muscle is excited or active (A > 0), ``always`` (OpenSim: also a silent muscle), ``off``."""
    if mode == "off":
        return np.zeros_like(heat)
    lift = np.maximum(floor - heat, 0.0)
    if mode == "always":
        return lift
    if mode == "active":
        return np.where(A > 0, lift, 0.0)
    raise CodesignError(f"metabolics: min_heat_rate must be 'active', 'always' or 'off' (got {mode!r})")


_BHARGAVA_FL = (np.array([0.0, 0.5, 1.0, 1.5, 2.0]), np.array([0.5, 0.5, 1.0, 0.0, 0.0]))


def _bhargava(s, p, *, include_negative_work: bool = True, forbid_negative_total_power: bool = True,
              min_heat_rate: str = "active", force_dependent_shortening: bool = False,
              activation_constants: tuple[float, float] = (40.0, 133.0),
              maintenance_constants: tuple[float, float] = (74.0, 111.0),
              muscle_effort_scaling: float = 1.0):
    """Bhargava et al. 2004 per OpenSim's Bhargava2004MuscleMetabolicsProbe (computeProbeInputs); W."""
    u = muscle_effort_scaling * s["exc"]
    a = muscle_effort_scaling * s["act"]
    fa = muscle_effort_scaling * s["f_active"]
    ftot = fa + s["f_passive"]
    ln, v, fl = s["lnorm"], s["v"], s["fl"]
    m, r = p["mass"], p["slow_twitch"]
    us = r * np.sin(0.5 * math.pi * u)
    uf = (1 - r) * (1 - np.cos(0.5 * math.pi * u))
    adot = m * (activation_constants[0] * us + activation_constants[1] * uf)
    g = np.interp(ln, *_BHARGAVA_FL)
    mdot = m * g * (maintenance_constants[0] * us + maintenance_constants[1] * uf)
    if force_dependent_shortening:
        alpha = np.where(v <= 0, 0.16 * a * fl * p["F0"] + 0.18 * ftot, 0.157 * ftot)
    else:
        alpha = np.where(v <= 0, 0.25 * ftot, 0.0)
    sdot = -alpha * v
    w = -fa * v
    if not include_negative_work:
        w = np.where(v <= 0, w, 0.0)
    if forbid_negative_total_power:
        e = adot + mdot + sdot + w
        sdot = np.where(e < 0, sdot - e, sdot)
    heat = adot + mdot + sdot
    A = np.maximum(u, a)
    clamp = _min_heat_clamp(heat / m, 1.0, A, min_heat_rate) * m
    return {"activation_maintenance": adot + mdot, "shortening_lengthening": sdot,
            "mechanical_work": w, "min_heat_clamp": clamp, "activation": adot, "maintenance": mdot}


#: name -> (per-muscle model, its fixed options). Each returns per-muscle rates in W (T x M).
MODELS: dict[str, tuple[Callable, dict]] = {
    "umberger2010": (_umberger, {"include_negative_work": False}),
    "umberger2003": (_umberger, {"include_negative_work": True}),
    "bhargava2004": (_bhargava, {}),
}

_COMMON = {"specific_tension", "density", "slow_twitch", "muscle_mass", "human_masses", "basal_coefficient",
           "basal_exponent", "body_mass", "warmup"}
_MODEL_OPTS = {
    "umberger2010": {"include_negative_work", "aerobic_factor", "recruitment",
                     "forbid_negative_total_power", "min_heat_rate", "vmax", "muscle_effort_scaling"},
    "bhargava2004": {"include_negative_work", "forbid_negative_total_power", "min_heat_rate",
                     "force_dependent_shortening", "activation_constants", "maintenance_constants",
                     "muscle_effort_scaling"},
}
_MODEL_OPTS["umberger2003"] = _MODEL_OPTS["umberger2010"]

COMPONENTS = ("activation_maintenance", "shortening_lengthening", "mechanical_work", "min_heat_clamp")


def _check_model(model: str, params: Mapping[str, Any]) -> None:
    if model not in MODELS:
        raise CodesignError(f"unknown metabolic model {model!r} (known: {', '.join(sorted(MODELS))})")
    bad = sorted(set(params) - _COMMON - _MODEL_OPTS[model])
    if bad:
        raise CodesignError(f"metabolic model {model!r} has no option(s) {bad} "
                            f"(options: {', '.join(sorted(_COMMON | _MODEL_OPTS[model]))})")


def body_mass(meta: Mapping[str, Any]) -> float:
    """Body mass (kg): meta["body_mass_kg"], else meta["body_weight_n"] / 9.81."""
    if meta.get("body_mass_kg"):
        return float(meta["body_mass_kg"])
    if meta.get("body_weight_n"):
        return float(meta["body_weight_n"]) / G
    raise CodesignError("metabolics: episode meta lacks body_weight_n (or body_mass_kg)")


def forward_speed(record: Mapping[str, Any], meta: Mapping[str, Any], mask=None) -> float:
    """Mean forward speed (m/s) of the recorded root position along meta["forward"]; NaN without it."""
    if "root_pos" not in record or "t" not in record:
        return float("nan")
    t = np.asarray(record["t"], float)
    pos = np.asarray(record["root_pos"], float)
    if mask is not None:
        t, pos = t[mask], pos[mask]
    if t.size < 2 or t[-1] <= t[0]:
        return float("nan")
    fwd = np.asarray(meta.get("forward", (1.0, 0.0, 0.0)), float)
    fwd = fwd / max(1e-12, float(np.linalg.norm(fwd)))
    return float((pos[-1] - pos[0]) @ fwd / (t[-1] - t[0]))


def metabolic_rate(record: Mapping[str, Any], meta: Mapping[str, Any], model: str = "umberger2010",
                   **params) -> dict[str, Any]:
    """Metabolic power of an episode by a muscle energy model (see :data:`MODELS`).

    ``params``: ``specific_tension`` (Pa, 0.25e6), ``density`` (kg/m^3, 1059.7), ``slow_twitch``
    (name/stem/regex -> slow-twitch fraction, over :data:`SLOW_TWITCH_TABLE`), ``muscle_mass``
    (name -> kg), ``human_masses`` (True: the human's anatomical masses where the meta has them;
    False: the formula for every muscle, the default before 2026-12-25), ``basal_coefficient`` (1.2 W/kg) and ``basal_exponent`` (1.0), ``body_mass`` (kg,
    default from meta), ``warmup`` (s ignored at the start for the means, 0) and the model's options
    (Umberger: ``aerobic_factor`` 1.5, ``recruitment`` True, ``forbid_negative_total_power`` True,
    ``min_heat_rate`` "active", ``vmax`` None = the muscle's own, ``include_negative_work``;
    Bhargava: ``include_negative_work`` True, ``force_dependent_shortening`` False, ...).

    Returns a dict: ``model``, ``t`` (T,), ``body_mass_kg``, ``muscles``, ``muscle_mass_kg`` (M,),
    ``slow_twitch`` (M,), ``rate_w`` and ``rate_w_per_kg`` (component -> (T,): ``total``, ``basal``,
    ``net`` = total - basal, ``muscles``, ``activation_maintenance``, ``shortening_lengthening``,
    ``mechanical_work``, ``min_heat_clamp``), ``mean_w`` and ``mean_w_per_kg`` (the same keys ->
    float, over t >= t0 + warmup), ``per_muscle_mean_w`` (name -> float), ``speed_m_s`` and
    ``net_cost_of_transport`` (J / (kg m) = mean net W/kg / speed; NaN when the speed is not > 0)."""
    _check_model(model, params)
    fn, fixed = MODELS[model]
    opts = dict(fixed)
    opts.update({k: v for k, v in params.items() if k in _MODEL_OPTS[model]})
    p = muscle_parameters(meta, params.get("specific_tension", SPECIFIC_TENSION),
                          params.get("density", DENSITY), params.get("slow_twitch"),
                          params.get("muscle_mass"), bool(params.get("human_masses", True)))
    s = muscle_states(record, p)
    per = fn(s, p, **opts)
    T = s["act"].shape[0]
    t = np.asarray(record["t"], float) if "t" in record else np.arange(T) * float(meta.get("dt", 1.0))
    mb = float(params["body_mass"]) if params.get("body_mass") else body_mass(meta)
    basal = params.get("basal_coefficient", 1.2) * mb ** params.get("basal_exponent", 1.0)
    rate = {c: per[c].sum(axis=1) for c in COMPONENTS}
    for c in ("activation", "maintenance"):
        if c in per:
            rate[c] = per[c].sum(axis=1)
    per_muscle = sum(per[c] for c in COMPONENTS)
    rate["muscles"] = per_muscle.sum(axis=1)
    rate["basal"] = np.full(T, float(basal))
    rate["total"] = rate["basal"] + rate["muscles"]
    rate["net"] = rate["muscles"].copy()
    warmup = float(params.get("warmup", 0.0))
    mask = t >= (t[0] + warmup - 1e-12) if T else np.zeros(0, bool)

    def mean(x):
        x = np.asarray(x)[mask]
        return float(np.mean(x, axis=0)) if x.size else float("nan")
    mean_w = {k: mean(v) for k, v in rate.items()}
    speed = forward_speed(record, meta, mask)
    net = mean_w["net"] / mb
    return {"model": model, "t": t, "body_mass_kg": mb, "muscles": p["names"],
            "muscle_mass_kg": p["mass"], "muscle_mass_from_human": p["mass_from_human"], "slow_twitch": p["slow_twitch"],
            "rate_w": rate, "rate_w_per_kg": {k: v / mb for k, v in rate.items()},
            "mean_w": mean_w, "mean_w_per_kg": {k: v / mb for k, v in mean_w.items()},
            "per_muscle_mean_w": {n: float(x) for n, x in
                                  zip(p["names"], per_muscle[mask].mean(axis=0) if mask.any()
                                      else np.full(len(p["names"]), np.nan))},
            "speed_m_s": speed,
            "net_cost_of_transport": net / speed if speed > 0 else float("nan")}


def metabolic_cost(record: Mapping[str, Any], meta: Mapping[str, Any], model: str = "umberger2010",
                   per: str = "time", **params) -> float:
    """Net metabolic cost of an episode (basal rate excluded), the ``C_metabolic`` objective term.

    ``per="time"`` (default): mean net metabolic rate, W/kg body mass -- robust when the speed is
    held by the tracked reference and defined for any episode; ``per="distance"``: net cost of
    transport, J/(kg m) (mean net W/kg over the mean forward speed; NaN when the body did not move
    forward)."""
    if per not in ("time", "distance"):
        raise CodesignError(f"metabolic_cost: per must be 'time' or 'distance' (got {per!r})")
    r = metabolic_rate(record, meta, model, **params)
    return r["mean_w_per_kg"]["net"] if per == "time" else r["net_cost_of_transport"]
