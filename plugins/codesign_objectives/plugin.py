"""Registers the human-centric co-design objective."""
from codesign import hookimpl


@hookimpl
def codesign_objectives():
    return {"human_centric": "codesign_objectives.objective:HumanCentric"}
