"""Registers the frozen RL policy human controller and its ``--policy`` option.  The controller
module imports torch, so it is named by string and loaded only when a policy is used."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    return {"policy": "codesign_policy.controller:PolicyController"}


@hookimpl
def codesign_addoption(parser):
    parser.add_argument("--policy", default=None, metavar="DIR",
                        help="policy checkpoint (model_<it>.pt or its training directory) for --human-controller policy")


@hookimpl
def codesign_configure_spec(args, spec):
    if getattr(args, "policy", None):
        spec.human_controller_options["checkpoint"] = args.policy
