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
