"""Registers the device controllers: the decoupled joint PD and zero torque."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    return {"pd": "codesign_pd.controller:DecoupledPD", "zero": "codesign_pd.controller:ZeroTorque"}
