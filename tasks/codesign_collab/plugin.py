"""Registers the collaboration tasks."""
from codesign import hookimpl


@hookimpl
def codesign_tasks():
    return {}
