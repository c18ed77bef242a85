"""Registers device controllers: the decoupled PD law and a zero-torque baseline."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    from .controller import DecoupledPD, ZeroTorque
    return {"pd": DecoupledPD, "zero": ZeroTorque}
