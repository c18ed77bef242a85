"""Registers the human-centric co-design objective and the gait objective a human fit minimizes."""
from codesign import hookimpl


@hookimpl
def codesign_objectives():
    return {"human_centric": "codesign_objectives.objective:HumanCentric", "gait": "codesign_objectives.gait:Gait"}
