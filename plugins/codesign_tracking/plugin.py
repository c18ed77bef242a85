"""Registers the ``tracking`` human motor controller (computed-muscle-control style, no training)."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    from .controller import TrackingController
    return {"tracking": TrackingController}
