"""The core's API for plugins.

A plugin may import from ``codesign`` the contracts and kits -- ``codesign`` (``hookimpl``),
``codesign.interfaces``, ``codesign.errors``, ``codesign.humankit``, ``codesign.modeltools``,
``codesign.progress``, ``codesign.registry``, ``codesign.objectivekit``, ``codesign.runfiles`` --
and the names below, from here.  Everything else in
the core is internal and may change between versions; ``tests/test_architecture.py`` checks that
the built-in plugins keep to this list, as a third-party one should.

Names load on first use (the RL ones import torch), so ``from codesign.api import metrics`` costs
only what it uses."""
from __future__ import annotations

import importlib

#: name -> (module, attribute; None: the module itself)
_EXPORTS = {
    # analysis of an episode record (the objectives' library) and the energy model
    "metrics": ("codesign.analysis.metrics", None),
    "metabolics": ("codesign.analysis.metabolics", None),
    "gait_analysis": ("codesign.analysis.gait", None),
    "line_distance_angle": ("codesign.analysis.metrics", "line_distance_angle"),
    "start_time": ("codesign.runners.validate", "start_time"),
    # the episode record's schema (key -> shape, unit, meaning, when)
    "RECORD": ("codesign.sim.record", "RECORD"),
    # models, setups and stepping
    "compiled_human": ("codesign.sim.compose", "compiled_human"),
    "Setup": ("codesign.sim.setup", "Setup"),
    "SetupSpec": ("codesign.sim.spec", "SetupSpec"),
    "Stepper": ("codesign.sim.stepper", "Stepper"),
    # running episodes in parallel and storing results
    "Job": ("codesign.sim.jobs", "Job"),
    "run_job": ("codesign.sim.jobs", "run_job"),
    "setup_for": ("codesign.sim.jobs", "setup_for"),
    "make_executor": ("codesign.sim.executors", "make_executor"),
    "map_ordered": ("codesign.sim.executors", "map_ordered"),
    "append_jsonl": ("codesign.runfiles", "append_jsonl"),
    "read_jsonl": ("codesign.runfiles", "read_jsonl"),
    # the RL policy's environment pieces (torch)
    "EnvConfig": ("codesign.rl.env", "EnvConfig"),
    "Observer": ("codesign.rl.env", "Observer"),
    "excitation": ("codesign.rl.env", "excitation"),
    "SynergyMap": ("codesign.rl.synergy", "SynergyMap"),
    "check_device": ("codesign.rl.train", "check_device"),
    "latest_checkpoint": ("codesign.rl.train", "latest_checkpoint"),
    "read_meta": ("codesign.rl.train", "read_meta"),
}
__all__ = sorted([*_EXPORTS, "muscle_fibres"])


def muscle_fibres(model, actuators) -> dict:
    """Per muscle (actuator ids ``actuators``) the fibre parameters the energy model reads: F0, L0,
    tendon length LT, mass, ... (``metabolics.muscle_parameters`` of the model's MuJoCo muscles):
    one formula for the platform."""
    from ..analysis.metabolics import muscle_parameters
    from ..sim.rollout import muscle_meta
    return muscle_parameters(muscle_meta(model, actuators))


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"codesign.api has no {name!r} (the plugin API: {', '.join(__all__)})")
    module, attr = _EXPORTS[name]
    obj = importlib.import_module(module)
    value = obj if attr is None else getattr(obj, attr)
    globals()[name] = value
    return value


def __dir__():
    return __all__
