"""Registers the torso-support human controller (a test harness)."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    return {"support": "codesign_support.controller:TorsoSupport"}
