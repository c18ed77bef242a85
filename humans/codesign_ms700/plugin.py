"""Registers MS-Human-700 (loaded from the user's own copy on disk) and ``--human-path``."""
from codesign import hookimpl


@hookimpl
def codesign_humans():
    return {"ms_human_700": "codesign_ms700.human:MSHuman700"}


@hookimpl
def codesign_addoption(parser):
    parser.add_argument("--human-path", default=None, metavar="DIR",
                        help="model folder for humans loaded from disk (ms_human_700)")


@hookimpl
def codesign_configure_spec(args, spec):
    if getattr(args, "human_path", None):
        spec.human_options["path"] = args.human_path
