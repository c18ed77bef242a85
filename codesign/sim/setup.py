"""Build a runnable setup (human, device, interface, task reference, controllers, design space) from
plugin names, and evaluate a design on it.  Used by the CLI, the optimizer workers and the tests."""
from __future__ import annotations

from typing import Any, Mapping

from .. import registry
from ..design import DesignSpace
from ..errors import CodesignError
from .compose import Composition
from .spec import SetupSpec


class Setup:
    """Instantiated plugins + composition.  ``design(values)`` applies a named design vector."""

    def __init__(self, spec: SetupSpec):
        self.spec = spec
        # refuse unknown names before any (slow) model building
        for kind, name in (("humans", spec.human), ("devices", spec.device), ("interfaces", spec.interface),
                           ("tasks", spec.task), ("controllers", spec.human_controller),
                           ("controllers", spec.device_controller)):
            if name and name not in registry.names(kind):
                known = ", ".join(registry.names(kind)) or "none"
                raise CodesignError(f"unknown {kind[:-1]} '{name}' (known {kind}: {known})")
        self.human = registry.create("humans", spec.human, **spec.human_options)
        self.task = registry.create("tasks", spec.task)
        self.references = self.task.references(self.human, spec.task_options)
        if not self.references:
            raise CodesignError(f"task '{spec.task}' produced no reference motion")
        self.device = registry.create("devices", spec.device, **spec.device_options) if spec.device else None
        self.interface = registry.create("interfaces", spec.interface, **spec.interface_options) if self.device else None
        self.human_ctrl = registry.create("controllers", spec.human_controller, **spec.human_controller_options)
        if getattr(self.human_ctrl, "role", "human") != "human":
            raise CodesignError(f"controller '{spec.human_controller}' is a {self.human_ctrl.role} controller, "
                                "not a human controller")
        self.human_ctrl.bind(self.human)
        dc = spec.device_controller or (self.device.default_controller if self.device else None)
        self.device_ctrl = registry.create("controllers", dc, **spec.device_controller_options) if dc else None
        if self.device_ctrl is not None and getattr(self.device_ctrl, "role", "device") != "device":
            raise CodesignError(f"controller '{dc}' is not a device controller")
        self.comp = Composition(self.human, self.device, self.interface, reference=self.references[0],
                                task=self.task, ground=self.task.ground(spec.task_options))
        dims = list(self.device.structure_space() if self.device else ())
        dims += list(self.device_ctrl.parameter_space() if self.device_ctrl else ())
        # the human controller's own parameters (kind "human": a reflex walker's gains), searched only
        # by the strategies that fit the human (codesign.optimize.engine.dims_for)
        dims += list(self.human_ctrl.parameter_space())
        paired = {p.canonical for p in self.comp.ctx.pairs}
        #: dimensions that act on nothing this device couples (left out of the space, at their defaults)
        self.inactive = {d.name: d.default for d in dims if d.needs and not paired.intersection(d.needs)}
        self.space = DesignSpace([d for d in dims if d.name not in self.inactive])

    def design(self, values: Mapping[str, float]) -> dict[str, float]:
        """Validate and apply a (partial) named design; returns the full design.  Values of inactive
        dimensions (``self.inactive``: e.g. a design file written for a human with arms) are
        ignored: they change nothing on this setup."""
        full = self.space.validate({k: v for k, v in values.items() if k not in self.inactive})
        structure = {k: full[k] for k in self.space.subset("structure")}
        if structure:
            self.comp.apply_structure(structure)
        if self.device_ctrl is not None:
            self.device_ctrl.set_parameters({k: full[k] for k in self.space.subset("control")})
        human = self.space.subset("human")
        if human:
            self.human_ctrl.set_parameters({k: full[k] for k in human})
        return full

    def use_reference(self, index: int) -> None:
        ref = self.references[index % len(self.references)]
        self.comp.reference = ref
        self.comp.ctx.reference = ref


def describe(setup: Setup) -> dict[str, Any]:
    return {"human": setup.human.info(), "device": setup.spec.device, "interface": setup.spec.interface,
            "task": setup.spec.task, "human_controller": setup.spec.human_controller,
            "device_controller": getattr(setup.device_ctrl, "name", None),
            "references": [r.name for r in setup.references]}
