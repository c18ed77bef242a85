"""Registers the collaborative tasks (a human and a robot handling one object)."""
from codesign import hookimpl


@hookimpl
def codesign_tasks():
    return {"co_hold": "codesign_collab.task:CoHold"}
