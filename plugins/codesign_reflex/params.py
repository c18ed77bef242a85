"""The reflex controller's parameters: names, units, bounds and starting values; the parameter file.

Sign conventions (the controller's sensors, ``controller.py``): leg angle ``alpha`` is the hip->ankle
line from the downward vertical in the heading's sagittal plane, positive with the foot ahead of the
hip; ``alpha_f`` the same in the frontal plane, positive with the foot outward; trunk pitch ``theta``
positive leaning forward; knee flexion and ankle dorsiflexion positive.  Gains turn a radian, a
rad/s or a normalized group force (force / summed peak isometric force) into a stimulation (0-1).

Starting values are plausible magnitudes of Song & Geyer's (2015) circuit gains for these units, not
a fitted set: ``codesign fit-human`` fits them (docs/reflex-human.md).  One set serves both legs."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from codesign.errors import CodesignError
from codesign.interfaces import Dimension

# name, unit, lower, start, upper, doc
_TABLE = (
    # supraspinal layer: targets
    ("theta_tgt", "rad", -0.15, 0.03, 0.25, "trunk pitch target (forward lean > 0)"),
    ("alpha0", "rad", 0.05, 0.33, 0.6, "swing-leg placement angle at the target speed"),
    ("c_v", "rad s/m", -0.4, 0.1, 0.6, "placement change per m/s above the target speed"),
    ("c_d", "rad/m", -1.0, 0.0, 2.0, "placement change per m of the pelvis ahead of the stance foot"),
    ("alpha_land", "rad", 0.0, 2.0, 2.0, "leg angle before the placement target from which a swinging leg's touch-down starts stance"),
    ("alpha_delta", "rad", 0.0, 0.08, 0.3, "leg angle before the target at which the swing is braked"),
    ("alpha_f0", "rad", -0.1, 0.03, 0.2, "frontal placement angle (foot outward > 0)"),
    ("c_fv", "rad s/m", -0.5, 0.2, 1.0, "frontal placement per m/s of sideways pelvis speed"),
    ("c_fd", "rad/m", -2.0, 0.5, 4.0, "frontal placement per m of pelvis offset over the stance foot"),
    ("knee_sw_tgt", "rad", 0.4, 1.0, 1.5, "knee flexion that ends early-swing flexion"),
    ("flex_lead", "rad", -0.5, -0.5, 0.6, "leg angle before the target at which early-swing knee flexion ends, if the knee has not reached knee_sw_tgt"),
    ("knee_tgt", "rad", 0.0, 0.1, 0.5, "knee flexion held for landing"),
    ("knee_off_st", "rad", -0.05, 0.1, 0.35, "stance knee flexion below which extension is resisted"),
    ("ankle_tgt", "rad", -0.45, -0.05, 0.3, "ankle angle below which tibialis anterior is stretched"),
    # tonic stimulation (Geyer & Herr 2010's pre-stimulations), added in every phase
    ("tone_VAS", "1", 0.0, 0.09, 0.3, "vasti"),
    ("vas_sw", "1", 0.0, 1.0, 1.0, "share of the vasti's tone kept in swing"),
    ("tone_SOL", "1", 0.0, 0.02, 0.3, "soleus and gastrocnemius groups"),
    ("tone_hip", "1", 0.0, 0.05, 0.3, "GLU, HFL and HAM"),
    # stance: positive force feedback
    ("G_SOL", "1", 0.0, 1.2, 4.0, "soleus group force feedback"),
    ("G_GAS", "1", 0.0, 1.0, 4.0, "gastrocnemius force feedback"),
    ("G_VAS", "1", 0.0, 1.5, 4.0, "vasti force feedback"),
    ("G_RF", "1", 0.0, 0.2, 2.0, "rectus femoris force feedback"),
    # stance: stretch (length) reflexes, on the group's fibre length in optimal lengths L0
    ("K_SOL_L", "1/L0", 0.0, 0.0, 10.0, "soleus group length feedback in stance"),
    ("L_SOL0", "L0", 0.6, 1.0, 1.4, "soleus group length above which it is excited"),
    ("K_GAS_L", "1/L0", 0.0, 0.0, 10.0, "gastrocnemius length feedback in stance"),
    ("L_GAS0", "L0", 0.6, 1.0, 1.4, "gastrocnemius length above which it is excited"),
    ("K_VAS_L", "1/L0", 0.0, 0.0, 10.0, "vasti length feedback in stance"),
    ("L_VAS0", "L0", 0.6, 1.0, 1.4, "vasti length above which they are excited"),
    ("alpha_push", "rad", -0.5, -0.1, 0.3, "stance leg angle behind which the plantarflexors push off"),
    ("K_SOL_push", "1/rad", 0.0, 0.0, 8.0, "soleus group excitation per rad of the leg behind alpha_push"),
    ("K_GAS_push", "1/rad", 0.0, 0.0, 8.0, "gastrocnemius excitation per rad of the leg behind alpha_push"),
    ("k_ds_push", "1", 0.0, 0.0, 1.0, "share of the other leg's load by which a trailing leg's plantarflexor stance drive is cut in double support"),
    ("G_TA_SOL", "1", 0.0, 0.5, 3.0, "soleus stimulation inhibiting tibialis anterior in stance"),
    ("K_TA", "1/rad", 0.0, 1.5, 6.0, "tibialis anterior length (ankle angle) feedback"),
    # tibialis anterior by phase (both 0: one target and gain in every phase, as before): people's TA
    # is quiet in mid-stance and only lifts the toes in swing, where one target in both phases keeps it on
    ("d_ankle_tgt_sw", "rad", -0.5, 0.0, 0.2, "tibialis anterior's ankle target in swing, from ankle_tgt"),
    ("k_TA_load", "1", 0.0, 0.0, 1.0, "share of tibialis anterior's length feedback cut by the stance leg's load"),
    ("K_VAS_knee", "1/rad", 0.0, 2.0, 10.0, "vasti inhibition near knee extension"),
    ("K_BFSH_knee", "1/rad", 0.0, 2.0, 10.0, "biceps short head near knee extension"),
    # stance: trunk balance by the hip muscles, scaled by the leg's load
    ("Kp_trunk_ext", "1/rad", 0.0, 1.5, 8.0, "GLU/HAM on trunk forward lean"),
    ("Kd_trunk_ext", "s/rad", 0.0, 0.2, 1.5, "GLU/HAM on trunk pitch rate"),
    ("Kp_trunk_flx", "1/rad", 0.0, 1.5, 8.0, "HFL on trunk backward lean"),
    ("Kd_trunk_flx", "s/rad", 0.0, 0.2, 5.0, "HFL on trunk backward pitch rate"),
    ("r_HAM_GLU", "1", 0.0, 0.7, 3.0, "hamstrings' share of the GLU trunk stimulation"),
    ("Kp_roll_hab", "1/rad", 0.0, 2.0, 10.0, "stance abductors on the pelvis dropping to the other side"),
    ("Kd_roll_hab", "s/rad", 0.0, 0.2, 1.5, "stance abductors on the roll rate"),
    ("Kp_roll_had", "1/rad", 0.0, 1.0, 10.0, "stance adductors on the pelvis rising on the other side"),
    ("Kd_roll_had", "s/rad", 0.0, 0.1, 1.5, "stance adductors on the roll rate"),
    ("tone_HAB", "1", 0.0, 0.05, 0.4, "tonic stance abductor stimulation, scaled by load"),
    # swing: leg placement (hip PD on the leg angle), knee flexion, braking and landing
    ("Kp_swing_hfl", "1/rad", 0.0, 3.0, 10.0, "HFL towards the placement angle"),
    ("Kd_swing_hfl", "s/rad", 0.0, 0.2, 1.5, "HFL damping of the leg's swing rate"),
    ("Kp_swing_glu", "1/rad", 0.0, 1.0, 8.0, "GLU against overshooting the placement angle"),
    ("Kd_swing_glu", "s/rad", 0.0, 0.2, 1.5, "GLU damping of the leg's swing rate"),
    ("Kp_swing_hab", "1/rad", 0.0, 2.0, 10.0, "HAB towards the frontal placement angle"),
    ("Kp_swing_had", "1/rad", 0.0, 2.0, 10.0, "HAD towards the frontal placement angle"),
    # the frontal placement's damping: on the P terms alone the swing leg overshot or fell short of
    # its frontal target by 3-18 deg at touch-down, where a step 5 cm too wide drives the body
    # sideways at 0.6-0.9 m/s by the next one (0: off, the circuit as before)
    ("Kd_swing_hab", "s/rad", 0.0, 0.0, 2.0, "HAB against the swing leg's inward frontal rate"),
    ("Kd_swing_had", "s/rad", 0.0, 0.0, 2.0, "HAD against the swing leg's outward frontal rate"),
    ("K_BFSH_flex", "1/rad", 0.0, 1.5, 6.0, "BFSH flexing the knee in early swing"),
    ("Kd_BFSH_alpha", "s/rad", 0.0, 0.2, 1.5, "BFSH with the leg's forward swing rate"),
    ("Kd_RF_hold", "s/rad", 0.0, 0.1, 1.0, "RF resisting knee flexion while the knee is held"),
    ("K_HAM_stop", "1/rad", 0.0, 2.0, 10.0, "hamstrings braking the swing near the target"),
    ("G_BFSH_HAM", "1", 0.0, 1.0, 3.0, "BFSH co-activation above HAM0 of hamstring stimulation"),
    ("HAM0", "1", 0.0, 0.1, 0.5, "hamstring stimulation above which BFSH co-activates"),
    ("K_hold_hip", "1/rad", 0.0, 1.0, 6.0, "hip PD holding the placed leg (HFL/GLU)"),
    ("K_hold_vas", "1/rad", 0.0, 1.0, 6.0, "VAS extending the knee to its landing angle"),
    ("K_hold_bfsh", "1/rad", 0.0, 1.0, 6.0, "BFSH flexing the knee to its landing angle"),
    # hip rotation: myolegs' hips rotate (+-40 deg) and no group is a rotator, so the rotating
    # muscles are excited by their own moment arms (0: off, as the circuit was first published)
    ("K_hip_rot", "1/rad", 0.0, 0.0, 10.0, "hip rotators, by their moment arms, against rotation from rot_tgt"),
    ("Kd_hip_rot", "s/rad", 0.0, 0.0, 2.0, "the same on the hip's rotation rate"),
    ("rot_tgt", "rad", -0.3, 0.0, 0.3, "hip rotation the rotators hold (internal > 0)"),
    # heading: the swing leg's forward swing and the stance glutei (external rotators) spin the
    # pelvis over the stance foot (50 deg in 0.5 s unaided, where the planar aid holds it); the stance
    # hip's rotators turn it back to the target heading, a supraspinal signal (0: off, as before)
    ("K_yaw", "1/rad", 0.0, 0.0, 10.0, "stance hip rotators, by their moment arms and load, against the pelvis' heading error"),
    ("Kd_yaw", "s/rad", 0.0, 0.0, 2.0, "the same on the heading's rate"),
    # HAB's rotators: piriformis and the posterior gluteus medius rotate the hip externally more
    # than they abduct it; with the group saturating in stance they turned the fitted walkers' stance
    # hips to the rotation stop (1: the group's full stimulation, as before)
    ("HAB_ext", "1", 0.0, 1.0, 1.0, "share of the HAB group's stimulation its rotators (rotation arm above abduction arm) get"),
    # reciprocal inhibition of the hip's rotators: the rotation and heading reflexes above excite
    # the muscles that turn the hip back; on myolegs the external rotators' capacity (the glutei
    # maximi, piriformis, posterior gluteus medius: about 137 N m at full excitation) is four to
    # five times the internal rotators' (25-34 N m), so a stance HAB or GLU drive near saturation
    # turns the hip out beyond what excitation can undo; this share of the same drive inhibits the
    # muscles that turn it the wrong way (0: off, the circuit as before)
    ("rot_inh", "1", 0.0, 0.0, 1.0, "inhibition of the hip's wrong-way rotators per unit of the rotation reflexes' drive"),
    # foot roll: the shank's plantarflexors that the SOL group merges invert the foot more than its
    # peroneals evert it, so with the group on in stance every fitted walker stood on the foot's
    # outer edge at the subtalar limit; the muscles are excited by their own subtalar moment arms
    # against the roll (0: off, the circuit as before)
    ("K_sub", "1/rad", 0.0, 0.0, 10.0, "shank muscles, by their subtalar moment arms, against the foot's roll from sub_tgt"),
    ("Kd_sub", "s/rad", 0.0, 0.0, 2.0, "the same on the roll rate"),
    ("sub_tgt", "rad", -0.2, 0.0, 0.2, "subtalar angle the foot-roll reflex holds (inversion > 0)"),
    # stance ankle: people push off in double support, after the other leg's touch-down, while the
    # leg-angle drive above (alpha_push) starts it wherever the leg passes alpha_push, and on
    # MuJoCo's flat force-length plateau force feedback above 1 saturates; these gate a push-off
    # drive by the other leg's load and cap the force signal (0, 0 and 4: the circuit as before)
    ("K_SOL_ds", "1/BW", 0.0, 0.0, 4.0, "trailing leg's soleus group excitation per body weight on the other leg in double support"),
    ("K_GAS_ds", "1/BW", 0.0, 0.0, 4.0, "the same for the gastrocnemius"),
    ("F_cap", "1", 0.2, 4.0, 4.0, "cap on the normalized plantarflexor force signal of the positive force feedback"),
    # swing: a foot that touches the ground behind its placement (a stumble; it does not start stance)
    # excites the knee flexor, the hip flexors and the dorsiflexors by its load: the elevating
    # strategy of people's stumbling corrective reaction (0: off, the circuit as before)
    ("K_stumble", "1/BW", 0.0, 0.0, 10.0, "BFSH, HFL and TA excitation per body weight on a swinging foot"),
    # stance hip: the swing leg's hip muscles pitch the pelvis as they swing the leg; the stance hip
    # takes that torque up, as SIMBICON's (Yin et al. 2007) stance hip does, from a copy of the
    # swing leg's hip commands one tick old (0: off, the circuit as before)
    ("k_comp", "1", 0.0, 0.0, 1.5, "stance GLU (HFL) per unit of the swinging leg's HFL (GLU) stimulation above tone, by load"),
    # stance ankle: plantarflexion protection, as the knee's extension protection (K_VAS_knee): on
    # MuJoCo's wide force-length curve the plantarflexors' force feedback runs the ankle to its
    # plantarflexion limit, and every fitted walker stood there with tibialis anterior co-contracting;
    # the stance plantarflexor drive is cut as the ankle passes ank_off (0: off, the circuit as before)
    ("K_ank_prot", "1/rad", 0.0, 0.0, 10.0, "stance SOL/GAS inhibition per rad of plantarflexion past ank_off"),
    ("ank_off", "rad", -0.6, -0.25, 0.1, "stance ankle angle below which the plantarflexors are inhibited"),
    # lift-off once the stance foot's load has stayed below the unloading threshold for lift_ms: on
    # myo-sim's stiff contact the fitted walkers' stance feet unload for one to a few ticks and land
    # again (half of all their unloadings), and each flipped the leg's circuits to swing (0: at
    # once, the circuit as before)
    ("lift_ms", "ms", 0.0, 0.0, 40.0, "time a stance foot's load stays below the unloading threshold before lift-off"),
    # the initial state, fitted with the gains as SCONE does: offsets to the start state's sagittal
    # joint angles (right, left) and hip speeds, and the pelvis' forward speed; the feet kept at the
    # start's height above the ground (all 0: the reference's start, as before)
    ("init_hip_r", "rad", -0.3, 0.0, 0.3, "start offset of the right hip's flexion"),
    ("init_hip_l", "rad", -0.3, 0.0, 0.3, "start offset of the left hip's flexion"),
    ("init_knee_r", "rad", -0.3, 0.0, 0.3, "start offset of the right knee's flexion"),
    ("init_knee_l", "rad", -0.3, 0.0, 0.3, "start offset of the left knee's flexion"),
    ("init_ankle_r", "rad", -0.3, 0.0, 0.3, "start offset of the right ankle's dorsiflexion"),
    ("init_ankle_l", "rad", -0.3, 0.0, 0.3, "start offset of the left ankle's dorsiflexion"),
    ("init_dhip_r", "rad/s", -2.0, 0.0, 2.0, "start offset of the right hip's flexion speed"),
    ("init_dhip_l", "rad/s", -2.0, 0.0, 2.0, "start offset of the left hip's flexion speed"),
    ("init_dv", "m/s", -0.5, 0.0, 0.5, "start offset of the pelvis' horizontal speed, along its motion"),
)
#: the parameters that set the initial state, not the circuit (applied once, at reset)
INIT = tuple(r[0] for r in _TABLE if r[0].startswith("init_"))

NAMES = tuple(r[0] for r in _TABLE)
START = {r[0]: r[3] for r in _TABLE}
_INDEX = {n: k for k, n in enumerate(NAMES)}


class Values(dict):
    """Parameter values by name, with ``vec``: the same values in ``NAMES`` order, the array the
    compiled circuit reads, kept in step on every assignment (so an edit of one value, a fit's
    ``set_parameters`` or a test's, reaches the next tick)."""

    def __init__(self, values=()):
        super().__init__()
        self.vec = np.zeros(len(NAMES))
        self.update(values)

    def __setitem__(self, name, value):
        self.vec[_INDEX[name]] = value            # KeyError for a name the controller has not
        super().__setitem__(name, float(value))

    def update(self, *args, **kw):
        for k, v in dict(*args, **kw).items():
            self[k] = v

    def _fixed(self, *_args, **_kw):
        raise TypeError("reflex parameters: names cannot be removed or added this way")
    __delitem__ = pop = popitem = setdefault = clear = _fixed

    def __reduce__(self):                          # pickled (process pools) as a plain mapping
        return (Values, (dict(self),))


def dimensions(current=None) -> list[Dimension]:
    """The parameters as design dimensions of kind "human" (the fit's search space), their defaults
    at ``current`` (a fit starts there) or the starting values."""
    cur = current or START
    return [Dimension(n, u, lo, hi, cur[n], "human", doc) for n, u, lo, s, hi, doc in _TABLE]


def check(values, source: str = "parameters", fill: bool = True) -> dict[str, float]:
    """Every name known, every value a finite number within its bounds; with ``fill``, missing names
    keep their starting values (else only the given ones are returned).  One-line CodesignError
    otherwise."""
    if not isinstance(values, dict):
        raise CodesignError(f"{source}: expected a JSON object of parameter values, got {type(values).__name__}")
    unknown = sorted(set(values) - set(NAMES))
    if unknown:
        raise CodesignError(f"{source}: unknown reflex parameter(s) {', '.join(unknown[:5])}"
                            f"{' ...' if len(unknown) > 5 else ''} (this controller has {len(NAMES)}: "
                            f"{NAMES[0]}, {NAMES[1]}, ...)")
    out = dict(START) if fill else {}
    bounds = {r[0]: (r[2], r[4]) for r in _TABLE}
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise CodesignError(f"{source}: parameter {k} must be a finite number, got {v!r}")
        lo, hi = bounds[k]
        if not lo <= v <= hi:
            raise CodesignError(f"{source}: parameter {k} = {v:g} is outside its bounds [{lo:g}, {hi:g}]")
        out[k] = float(v)
    return out


def load(path) -> tuple[dict[str, float], dict]:
    """(parameters, the file's provenance block) from a parameter file: {"parameters": {...},
    "provenance": {...}} or a bare {name: value} object, or a run's best.json ({"design": {name:
    {"value": v}}})."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise CodesignError(f"reflex parameter file not found: {p}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CodesignError(f"reflex parameter file {p} is not valid JSON ({type(exc).__name__})") from None
    if isinstance(doc, dict) and isinstance(doc.get("design"), dict):       # a run's best.json
        values = {k: (v.get("value") if isinstance(v, dict) else v) for k, v in doc["design"].items()}
        values = {k: v for k, v in values.items() if k in NAMES}
        return check(values, f"reflex parameter file {p}"), {"from_run_best": str(p)}
    if isinstance(doc, dict) and "parameters" in doc:
        return check(doc["parameters"], f"reflex parameter file {p}"), dict(doc.get("provenance") or {})
    return check(doc, f"reflex parameter file {p}"), {}


def save(path, values, provenance: dict | None = None) -> None:
    values = check(dict(values))
    Path(path).write_text(json.dumps({"parameters": values, "provenance": provenance or {}}, indent=1) + "\n")
