"""Registers the OpenExo-style exoskeleton."""
from codesign import hookimpl


@hookimpl
def codesign_devices():
    return {"openexo": "codesign_openexo.device:OpenExo"}
