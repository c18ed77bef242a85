"""Registers the myo_sim humans (pip package myo-sim ships the models: nothing is downloaded)."""
from codesign import hookimpl


@hookimpl
def codesign_humans():
    return {"myofullbody": "codesign_myosim.human:myofullbody", "myolegs": "codesign_myosim.human:myolegs"}
