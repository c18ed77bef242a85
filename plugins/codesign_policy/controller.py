"""The frozen ``policy`` human controller: an rsl-rl actor trained by ``codesign train``, run with
``torch.no_grad`` inside the codesign rollout.

Observations come from :class:`codesign.rl.env.Observer` (the training environment's own code), read
from ``ctx``/``data``/``ctx.reference``; the policy runs at the training control rate (every
``frame_skip`` physics steps, 100 Hz) and the excitations are held in between.  Works on a composed
model (device attached): only the human's joints, bodies and muscles are read, by name.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

import torch
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from codesign.errors import CodesignError
from codesign.interfaces import Controller, SimContext
from codesign.api import EnvConfig, Observer, SynergyMap, check_device, excitation, latest_checkpoint, read_meta


class FrozenPolicy:
    """Actor network + metadata from a checkpoint; ``excitations(obs)`` is batched inference:
    (N, obs_dim) numpy -> (N, muscles) excitations in [0, 1] (muscle order of ``meta['muscles']``)."""

    def __init__(self, checkpoint, device: str = "cpu"):
        self.torch = torch
        self.device = check_device(device)
        self.path = latest_checkpoint(checkpoint)
        self.meta = read_meta(self.path)
        try:
            saved = torch.load(str(self.path), map_location=self.device, weights_only=True)
            state = saved["actor_state_dict"]
        except Exception as exc:  # noqa: BLE001 - torch raises many types for a corrupt file
            raise CodesignError(f"cannot load policy checkpoint {self.path} ({type(exc).__name__})") from None
        m = self.meta
        cls, kw = resolve_class(m["actor"])
        dummy = TensorDict({"policy": torch.zeros(1, m["obs_dim"])}, batch_size=[1])
        self.actor = cls(dummy, {"actor": ["policy"]}, "actor", m["num_actions"], **kw)
        try:
            self.actor.load_state_dict(state)
        except RuntimeError as exc:
            raise CodesignError(f"policy checkpoint {self.path} does not match its {self.path.parent}/policy_meta.json "
                                f"({str(exc).splitlines()[0][:120]})") from None
        self.actor.to(self.device).eval()
        self.synergy = SynergyMap.from_json(m["synergy"])
        self.labels = self.synergy.reorder(m["muscles"])
        self.env_cfg = EnvConfig.from_json(m["env_cfg"])
        self.iteration = saved.get("iter")

    @property
    def obs_dim(self) -> int:
        return int(self.meta["obs_dim"])

    def actions(self, obs: np.ndarray) -> np.ndarray:
        torch = self.torch
        x = torch.as_tensor(np.atleast_2d(obs), dtype=torch.float32, device=self.device)
        with torch.no_grad():
            a = self.actor(TensorDict({"policy": x}, batch_size=[x.shape[0]], device=self.device))
        return a.cpu().numpy().astype(float)

    def excitations(self, obs: np.ndarray) -> np.ndarray:
        return excitation(self.actions(obs))[:, self.labels]


class PolicyController(Controller):
    """Human motor controller from a ``codesign train`` checkpoint.  Options: ``checkpoint`` (a
    ``model_<it>.pt`` or the training directory: its latest checkpoint), ``device`` (cpu)."""
    role = "human"
    name = "policy"

    def __init__(self, checkpoint: str | None = None, device: str = "cpu", **unknown):
        if unknown:
            raise CodesignError(f"policy controller: unknown option(s) {', '.join(sorted(unknown))} "
                                "(known: checkpoint, device)")
        if not checkpoint:
            raise CodesignError("policy controller needs a checkpoint (--policy PATH to a 'codesign train' output)")
        if not Path(checkpoint).exists():
            raise CodesignError(f"policy checkpoint not found: {checkpoint}")
        self.policy = FrozenPolicy(checkpoint, device)
        self._u = None

    def reset(self, ctx: SimContext, data, t0: float) -> None:
        if ctx.reference is None:
            raise CodesignError("the policy controller needs a reference motion (a task)")
        meta = self.policy.meta
        self.observer = Observer(ctx, self.policy.env_cfg)
        if self.observer.muscle_names != list(meta["muscles"]):
            raise CodesignError(f"policy was trained on human '{meta['human']}' with other muscles than this model's")
        if self.observer.obs_dim != self.policy.obs_dim:
            raise CodesignError(f"policy expects {self.policy.obs_dim} observations, this model gives "
                                f"{self.observer.obs_dim} (trained on human '{meta['human']}')")
        self.table = self.observer.table(ctx.reference)
        self.every = int(self.policy.env_cfg.frame_skip)
        self._calls = 0
        self._u = np.zeros(len(self.observer.muscles))

    def __call__(self, ctx: SimContext, data, t: float) -> None:
        if self._calls % self.every == 0:
            obs = self.observer.observe(data, self.table, t)
            self._u = self.policy.excitations(obs[None])[0]
        self._calls += 1
        data.ctrl[self.observer.muscles] = self._u

    def extras(self) -> dict[str, np.ndarray]:
        return {} if self._u is None else {"excitation": np.array(self._u, float)}
