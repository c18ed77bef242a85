"""Registers the muscle-driven tracking human controller."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    return {"tracking": "codesign_tracking.controller:TrackingController"}
