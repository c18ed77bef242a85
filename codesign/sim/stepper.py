"""The one physics step path: every command that steps a composed model (``rollout``, the RL
environment) steps it here.

A step, in the spirit of dm_control's composer ``before_step`` / ``after_step`` callbacks:

1. the applied forces are cleared (``qfrc_applied``, ``xfrc_applied``): whatever acts this step is
   written again by the hooks that follow;
2. the before-step hooks run in order, each called as ``hook(ctx, data, t)``: external pushes first,
   then the device's controller, then the human's (a human controller that predicts the next state,
   as tracking does, then sees this step's device torque, as the body feels it);
3. ``mj_step``;
4. divergence is checked (MuJoCo's bad-qacc warning or a non-finite acceleration);
5. the after-step hooks run, called as ``hook(ctx, data, t + dt)``.

A :class:`Controller` is a before-step hook as it is."""
from __future__ import annotations

from typing import Callable, Iterable, Sequence

import mujoco
import numpy as np

Hook = Callable[[object, mujoco.MjData, float], None]


def diverged(data: mujoco.MjData) -> bool:
    """MuJoCo's bad-qacc warning, or a non-finite acceleration."""
    return data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not np.isfinite(data.qacc).all()


class Pushes:
    """Before-step hook: external forces on human segments (``rollout.Push``: world force from
    ``start`` for ``duration`` seconds after the episode's start ``t0``)."""

    def __init__(self, comp, pushes: Sequence, t0: float = 0.0):
        m = comp.model
        self.t0 = float(t0)
        self.items = [(p, m.body(comp.human.segment_map[p.segment]).id) for p in pushes]

    def __call__(self, ctx, data, t: float) -> None:
        for p, b in self.items:
            if p.start <= t - self.t0 < p.start + p.duration:
                data.xfrc_applied[b, :3] = p.force


class Stepper:
    """Steps one composition: ``step(data, t)`` advances ``data`` by one physics step and returns
    True when the simulation diverged."""

    def __init__(self, comp, before: Iterable[Hook] = (), after: Iterable[Hook] = ()):
        self.comp = comp
        self.model = comp.model
        self.ctx = comp.ctx
        self.dt = float(comp.model.opt.timestep)
        self.before = [h for h in before if h is not None]
        self.after = [h for h in after if h is not None]

    @classmethod
    def for_episode(cls, comp, human_ctrl, device_ctrl=None, pushes: Sequence = (), t0: float = 0.0,
                    after: Iterable[Hook] = ()) -> "Stepper":
        """The episode order: pushes, the device's controller, the human's."""
        return cls(comp, [Pushes(comp, pushes, t0) if pushes else None, device_ctrl, human_ctrl], after)

    def step(self, data: mujoco.MjData, t: float) -> bool:
        ctx = self.ctx
        data.qfrc_applied[:] = 0.0
        data.xfrc_applied[:] = 0.0
        for hook in self.before:
            hook(ctx, data, t)
        mujoco.mj_step(self.model, data)
        if diverged(data):
            return True
        for hook in self.after:
            hook(ctx, data, t + self.dt)
        return False
