"""Entry point of the built-in walk task (registered under the ``codesign`` entry-point group)."""
from codesign import hookimpl


@hookimpl
def codesign_tasks():
    from .task import WalkTask   # imported lazily: listing plugins must not load scipy/mujoco
    return {"walk": WalkTask}
