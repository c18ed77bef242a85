"""Registers the reflex-based human controller."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    return {"reflex": "codesign_reflex.controller:ReflexController"}
