"""Registers the ``human_centric`` objective."""
from codesign import hookimpl


@hookimpl
def codesign_objectives():
    from .objective import HumanCentric
    return {"human_centric": HumanCentric}
