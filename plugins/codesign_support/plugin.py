"""Registers the torso-support human controller (a test harness, not a walker)."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    from .controller import TorsoSupport
    return {"support": TorsoSupport}
