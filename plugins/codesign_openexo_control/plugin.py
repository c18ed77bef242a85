"""Registers OpenExo's firmware controllers as device controllers."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    return {}
