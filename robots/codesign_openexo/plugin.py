"""Registers the OpenExo-style exoskeleton device."""
from codesign import hookimpl


@hookimpl
def codesign_devices():
    from .device import OpenExo
    return {"openexo": OpenExo}
