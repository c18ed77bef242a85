"""Registers the myo_sim humans (pip package myo-sim ships the models: nothing is downloaded), and
the full body's validated walking settings."""
from codesign import hookimpl

#: The full body's low-aid walking (docs/aid-free-walking.md, measured 10 x 5 cycles with no fall on
#: the built-in gait, two OpenSim files and with the exoskeleton): the trunk leaned 30 deg forward over
#: the pelvis lets the tracking controller's balance aid be capped at 8 N per world axis (about 1 % BW
#: RMS, under 0.5 % BW forward).  myolegs has no trunk to lean and falls at 8 N, so it keeps 40 N.
FULLBODY_WALK = {"task_options": {"trunk_lean_deg": 30.0}, "human_controller_options": {"force_cap": 8.0}}


@hookimpl
def codesign_humans():
    return {"myofullbody": "codesign_myosim.human:myofullbody", "myolegs": "codesign_myosim.human:myolegs"}


@hookimpl
def codesign_spec_defaults(spec):
    if (spec.human, spec.task, spec.human_controller) != ("myofullbody", "walk", "tracking"):
        return
    for k, v in FULLBODY_WALK["task_options"].items():
        spec.task_options.setdefault(k, v)
    if spec.human_controller_options.get("aid", "on") != "off":    # aid "off" takes no caps
        for k, v in FULLBODY_WALK["human_controller_options"].items():
            spec.human_controller_options.setdefault(k, v)
