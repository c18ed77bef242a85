"""The Zhang-Collins ankle profile as an *ideal* device: the torque acts straight on the human's
ankle joints, with no mass, no straps and no motor.  Simulation studies of assistance use such a
device to ask what a human can turn into a saving at all (Uchida et al. 2016, PLoS ONE
11:e0163417; Dembia et al. 2017, PLoS ONE 12:e0180320), and the human adaptation of the reflex
walker is measured on it.

The torque is timed by the same percent-gait estimate as the firmware's (heel and toe load of the
human's own feet, :class:`.sensors.FootSensors`), so it follows the walker's own steps, not the
reference gait's clock; ``phase_source: "reference"`` uses that clock instead.  It is written to
``data.qfrc_applied`` of the two ankle DoFs only (the stepper clears those forces every step), and
recorded per step as ``device_torque_ankle_<side>`` (N m, plantarflexion positive) and
``device_power_ankle_<side>`` (W, torque times the ankle's plantarflexion speed).

Run with no device: ``--device none --device-controller ideal_ankle``.  Its parameters are the
profile's, and their defaults are the values it was built with (``--device-controller-options
'{"torque_Nm_kg": 0.4}'``), so a fit of the human with the device fixed (``codesign fit-human``)
keeps the torque it was given.  The peak torque goes up to 1 N m/kg (the OpenExo motor's bound,
0.35, does not apply to an ideal device)."""
from __future__ import annotations

import dataclasses

import numpy as np

from codesign.errors import CodesignError

from .controllers import ZhangCollins

#: the ideal device's peak torque bound, N m/kg: about people's own peak ankle moment in walking
#: (1.3-1.6 N m/kg, Winter 2009) less a margin, so that the profile cannot replace the ankle
TORQUE_MAX = 1.0


class IdealAnkleTorque(ZhangCollins):
    """Zhang-Collins plantarflexion torque on the human's ankle DoFs (no device needed)."""
    name = "ideal_ankle"

    def parameter_space(self):
        dims = []
        built = getattr(self, "values", None)            # None while the constructor asks for the names
        for d in super().parameter_space():
            if d.name == "torque_Nm_kg":
                d = dataclasses.replace(d, upper=TORQUE_MAX, doc="peak plantarflexion torque per body mass, "
                                        "applied on the joint (ideal device)")
            if built is not None:
                d = dataclasses.replace(d, default=built[d.name])
            dims.append(d)
        return tuple(dims)

    def set_parameters(self, values):
        # the dimensions' bounds (the torque's raised to TORQUE_MAX) checked here, since the values
        # become the dimensions' defaults: one line, not a dataclass error later
        bounds = {d.name: (d.lower, d.upper) for d in self.parameter_space()}
        for k, v in values.items():
            try:
                x = float(v)
            except (TypeError, ValueError):
                continue                                  # the base class words that error
            if k in bounds and not bounds[k][0] <= x <= bounds[k][1]:
                lo, hi = bounds[k]
                raise CodesignError(f"{self.name}: {k} must lie in [{lo:g}, {hi:g}], got {x:g}")
        super().set_parameters(values)

    def reset(self, ctx, data, t0):
        super().reset(ctx, data, t0)
        m = ctx.model
        self._dofs = {}
        for s in self.sensors.sides:
            name = ctx.human.joint_map.get(f"ankle_angle_{s}")
            if name is None:
                continue
            j = m.joint(name).id
            # qfrc per N m of canonical dorsiflexion torque: the model's sign for that joint
            self._dofs[s] = (int(m.jnt_dofadr[j]), float(np.sign(ctx.human.joint_sign(f"ankle_angle_{s}")) or 1.0))
        if not self._dofs:
            raise CodesignError(f"{self.name}: the human '{ctx.human.info().get('name', '?')}' has no ankle joints")

    def __call__(self, ctx, data, t):
        m = ctx.model
        self.sensors.update(m, data, t)
        ex = self._extras
        for side, (dof, sign) in self._dofs.items():
            ex[f"percent_gait_{side}"] = self.phase(side, t)
            tau = self.torque(side, t)                    # plantarflexion positive
            data.qfrc_applied[dof] = sign * -tau          # ankle_angle is dorsiflexion-positive
            ex[f"torque_ankle_{side}"] = tau
            # plantarflexion speed = -(canonical dorsiflexion speed) = -sign * qvel
            ex[f"power_ankle_{side}"] = tau * -sign * float(data.qvel[dof])


def recorded_power(record) -> np.ndarray:
    """The torque's power over both ankles at each recorded sample (W; a side the record lacks, or a
    sample before the controller's first call, counts 0)."""
    sides = [np.nan_to_num(np.asarray(record[k], float)) for k in ("device_power_ankle_r", "device_power_ankle_l")
             if k in record]
    return np.sum(sides, axis=0) if sides else np.zeros(len(record["t"]))
