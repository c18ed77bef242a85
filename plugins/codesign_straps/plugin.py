"""Registers the human-device interfaces (compliant straps, rigid welds) and the strap options."""
from codesign import hookimpl


@hookimpl
def codesign_interfaces():
    return {"straps": "codesign_straps.interface:Straps", "weld": "codesign_straps.interface:Welds"}


@hookimpl
def codesign_addoption(parser):
    parser.add_argument("--strap-stiffness", type=float, default=None, help="strap stiffness, N/m per strap")
    parser.add_argument("--strap-damping", type=float, default=None, help="strap damping, N s/m per strap")


@hookimpl
def codesign_configure_spec(args, spec):
    if getattr(args, "strap_stiffness", None) is not None:
        spec.interface_options["stiffness"] = args.strap_stiffness
    if getattr(args, "strap_damping", None) is not None:
        spec.interface_options["damping"] = args.strap_damping
