"""Registers the myo_sim humans (pip package myo-sim ships the models: nothing is downloaded)."""
import functools

from codesign import hookimpl


@hookimpl
def codesign_humans():
    from .human import MyoSimHuman
    return {
        "myofullbody": functools.partial(MyoSimHuman, "myofullbody"),
        "myolegs": functools.partial(MyoSimHuman, "myolegs"),
    }
