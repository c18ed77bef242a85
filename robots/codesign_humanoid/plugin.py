"""Registers the humanoid collaborator device and its Cartesian impedance controller."""
from codesign import hookimpl


@hookimpl
def codesign_devices():
    return {"humanoid": "codesign_humanoid.device:Humanoid"}


@hookimpl
def codesign_controllers():
    return {"humanoid_impedance": "codesign_humanoid.controller:HumanoidImpedance"}
