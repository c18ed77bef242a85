"""Registers MS-Human-700 (the model is not shipped: see README.md for where to get it)."""
from codesign import hookimpl


@hookimpl
def codesign_humans():
    from .human import MSHuman700
    return {"ms_human_700": MSHuman700}
