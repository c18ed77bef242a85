"""Registers the walking task and its ``--reference`` option."""
from codesign import hookimpl


@hookimpl
def codesign_tasks():
    return {"walk": "codesign_walk.task:WalkTask"}


@hookimpl
def codesign_addoption(parser):
    parser.add_argument("--reference", default=None,
                        help="walk: reference motion file (OpenSim .mot/.sto), or 'textbook' for the built-in "
                             "gait's unadapted tables (default: the built-in gait)")


@hookimpl
def codesign_configure_spec(args, spec):
    if getattr(args, "reference", None):
        spec.task_options["reference"] = args.reference


#: the platform's defaults: the walking study of the paper (the full body tracking the built-in gait
#: with the OpenExo strapped on, scored by the human-centric cost); fitting a human's own controller
#: and training a policy start on the lighter myolegs
DEFAULTS = {"task": "walk", "human": "myofullbody", "device": "openexo", "interface": "straps",
            "human_controller": "tracking", "objective": "human_centric"}
COMMAND_DEFAULTS = {"fit-human": {"human": "myolegs", "device": None, "human_controller": "reflex",
                                  "objective": "gait"},
                    "validate": {"device": None},
                    "train": {"human": "myolegs"}, "synergies": {"human": "myolegs"}}


@hookimpl
def codesign_defaults(command):
    return {**DEFAULTS, **COMMAND_DEFAULTS.get(command, {})}
