"""Registers the humanoid collaborator device."""
from codesign import hookimpl


@hookimpl
def codesign_devices():
    return {}
