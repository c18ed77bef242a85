"""Registers the ``policy`` human controller: a frozen rsl-rl PPO policy trained by ``codesign train``."""
from codesign import hookimpl


@hookimpl
def codesign_controllers():
    from codesign.rl.policy import PolicyController
    return {"policy": PolicyController}
