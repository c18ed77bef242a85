"""The plain, picklable description of a setup: plugin names and their options.  No simulation
code is imported here, so the command line can build one without loading MuJoCo."""
from __future__ import annotations

import dataclasses


@dataclasses.dataclass
class SetupSpec:
    """Plain, picklable description of a setup (ships to worker processes / Dask workers)."""
    human: str = "myofullbody"
    device: str | None = "openexo"
    interface: str = "straps"
    task: str = "walk"
    human_controller: str = "tracking"
    device_controller: str | None = None      # None: the device's default controller
    human_options: dict = dataclasses.field(default_factory=dict)
    device_options: dict = dataclasses.field(default_factory=dict)
    task_options: dict = dataclasses.field(default_factory=dict)
    interface_options: dict = dataclasses.field(default_factory=dict)
    human_controller_options: dict = dataclasses.field(default_factory=dict)
    device_controller_options: dict = dataclasses.field(default_factory=dict)
