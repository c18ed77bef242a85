"""Registers the human-device interfaces: compliant straps and rigid welds."""
from codesign import hookimpl


@hookimpl
def codesign_interfaces():
    from .interface import Straps, Welds
    return {"straps": Straps, "weld": Welds}
