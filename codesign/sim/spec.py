"""The plain, picklable description of a setup: plugin names and their options.  No simulation
code is imported here, so the command line can build one without loading MuJoCo."""
from __future__ import annotations

import dataclasses

#: a role left to the installed plugins' default (``registry.defaults``); ``device=None`` is no device
DEFAULT = "<default>"
_ROLES = ("human", "device", "interface", "task", "human_controller")


@dataclasses.dataclass
class SetupSpec:
    """Plain, picklable description of a setup (ships to worker processes / Dask workers).  A role
    not given takes the plugin the installed plugins name for it (hook ``codesign_defaults``)."""
    human: str = DEFAULT
    device: str | None = DEFAULT
    interface: str = DEFAULT
    task: str = DEFAULT
    human_controller: str = DEFAULT
    device_controller: str | None = None      # None: the device's default controller
    human_options: dict = dataclasses.field(default_factory=dict)
    device_options: dict = dataclasses.field(default_factory=dict)
    task_options: dict = dataclasses.field(default_factory=dict)
    interface_options: dict = dataclasses.field(default_factory=dict)
    human_controller_options: dict = dataclasses.field(default_factory=dict)
    device_controller_options: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        missing = [r for r in _ROLES if getattr(self, r) == DEFAULT]
        if missing:
            from .. import registry
            d = registry.defaults()               # asked once; a role no plugin names is an error
            for r in missing:
                setattr(self, r, d[r] if r in d else registry.default(r))
