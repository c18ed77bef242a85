"""Registers OpenExo's firmware controllers as device controllers (factories are strings: nothing
heavy is imported until one is used)."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    return {"zhang_collins": "codesign_openexo_control.controllers:ZhangCollins",
            "pjmc": "codesign_openexo_control.controllers:ProportionalJointMoment",
            "hip_profile": "codesign_openexo_control.controllers:HipProfile",
            "ideal_ankle": "codesign_openexo_control.ideal:IdealAnkleTorque"}
