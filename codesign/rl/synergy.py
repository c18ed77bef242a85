"""Muscle synergies in the spirit of DynSyn: group muscles whose lengths change together.

1. Random passive motion: every canonical joint is drawn independently and uniformly from the range
   the reference covers over its cycle (widened by ``margin`` rad, clipped to the joint range); every
   other scalar human joint that no equality drives (subtalar, mtp, spine, wrist, fingers, ...) is
   drawn within ``other_fraction`` of its range around its neutral value; coupled joints follow their
   equality polynomials.  ``actuator_length`` of every muscle is recorded at each sample.
2. Each muscle's length signal is centred and scaled to unit norm (a muscle that does not change
   length gets a zero signal), so the cosine similarity of two muscles is the correlation of their
   length changes.  Distance = 1 - cosine.
3. A small deterministic k-medoids (k-medoids++ seeding + alternating assignment/medoid update,
   ``n_init`` restarts, all driven by one ``numpy`` Generator seeded with ``seed``) clusters the
   muscles; each cluster is one synergy group, and the policy outputs one activation per group.

The map is saved as JSON: ``{"muscles": [...], "groups": [[names], ...], "muscle_to_group": {name: g}}``.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping, Sequence

import mujoco
import numpy as np

from ..errors import CodesignError
from ..humankit import apply_couplings, subtree_joints
from ..interfaces import Pose
from ..sim.compose import compiled_human


_SCALAR = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


# ---------------------------------------------------------------------------------- k-medoids
def kmedoids(dist: np.ndarray, k: int, seed: int = 0, n_init: int = 8, max_iter: int = 100
             ) -> tuple[np.ndarray, np.ndarray, float]:
    """Cluster ``n`` items with a symmetric distance matrix into ``k`` groups.

    Returns ``(labels, medoids, cost)``; deterministic for a given ``seed``.  Labels are renumbered in
    order of each cluster's first member, so equal partitions give equal labels."""
    dist = np.asarray(dist, float)
    n = dist.shape[0]
    if not 1 <= k <= n:
        raise CodesignError(f"synergies: need 1 <= groups <= {n} muscles, got {k}")
    rng = np.random.default_rng(seed)
    best = None
    for _ in range(max(1, n_init)):
        # k-medoids++ seeding
        med = [int(rng.integers(n))]
        for _ in range(1, k):
            d2 = np.min(dist[:, med], axis=1) ** 2
            d2[med] = 0.0
            p = d2 / d2.sum() if d2.sum() > 0 else None
            choice = int(rng.choice(n, p=p)) if p is not None else int(rng.choice(np.setdiff1d(np.arange(n), med)))
            med.append(choice)
        med = np.array(med)
        for _ in range(max_iter):
            labels = np.argmin(dist[:, med], axis=1)
            labels[med] = np.arange(k)          # a medoid belongs to its own cluster
            new = med.copy()
            for c in range(k):
                members = np.flatnonzero(labels == c)
                within = dist[np.ix_(members, members)].sum(axis=1)
                new[c] = members[np.argmin(within)]
            if np.array_equal(np.sort(new), np.sort(med)):
                med = new
                break
            med = new
        labels = np.argmin(dist[:, med], axis=1)
        labels[med] = np.arange(k)
        cost = float(dist[np.arange(n), med[labels]].sum())
        if best is None or cost < best[2] - 1e-12:
            best = (labels, med, cost)
    labels, med, cost = best
    # canonical numbering: by first appearance
    order, remap = [], {}
    for lab in labels:
        if lab not in remap:
            remap[lab] = len(remap)
            order.append(lab)
    labels = np.array([remap[x] for x in labels])
    med = np.array([med[o] for o in order])
    return labels, med, cost


# ---------------------------------------------------------------------------------- sampling
def passive_lengths(human, references: Sequence | None = None, samples: int = 600, seed: int = 0,
                    margin: float = 0.2, other_fraction: float = 0.3, model=None) -> tuple[list[str], np.ndarray]:
    """Muscle names and an array (samples, muscles) of actuator lengths under random passive poses."""
    m = model if model is not None else compiled_human(human)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    jmap = human.joint_map
    # per canonical joint: range covered by the references (+ margin), else the joint range
    lo, hi = {}, {}
    if references:
        for ref in references:
            grid = np.linspace(0.0, ref.period, 40, endpoint=False)
            for t in grid:
                for c, v in ref.pose(float(t)).joints.items():
                    lo[c], hi[c] = min(lo.get(c, v), v), max(hi.get(c, v), v)
    canon_ranges = {}
    for c, jn in jmap.items():
        j = m.joint(jn).id
        rlo, rhi = (m.jnt_range[j] if m.jnt_limited[j] else (-np.pi, np.pi))
        sign = human.joint_sign(c)
        if c in lo:
            a, b = lo[c] - margin, hi[c] + margin
        else:   # canonical joint the reference does not drive: within its range around neutral
            half = other_fraction * 0.5 * (rhi - rlo)
            q0 = m.qpos0[m.jnt_qposadr[j]] / sign
            a, b = q0 - half, q0 + half
        # clip to the model range (in canonical sign)
        clo, chi = sorted((rlo / sign, rhi / sign))
        canon_ranges[c] = (max(a, clo), min(b, chi))
    canonical_joint_ids = {m.joint(jn).id for jn in jmap.values()}
    dependents = {int(m.eq_obj1id[e]) for e in range(m.neq)
                  if m.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT and m.eq_active0[e]}
    others = [j for j in subtree_joints(m, human.root_joint) if int(m.jnt_type[j]) in _SCALAR
              and j not in canonical_joint_ids and j not in dependents]
    base_pelvis = human.default_pose().pelvis
    muscles = [m.actuator(a).name for a in range(m.nu)]
    out = np.zeros((samples, m.nu))
    for s in range(samples):
        joints = {c: float(rng.uniform(a, b)) for c, (a, b) in canon_ranges.items()}
        human.set_pose(m, d, Pose(joints=joints, pelvis=dict(base_pelvis)))
        for j in others:
            qa = m.jnt_qposadr[j]
            rlo, rhi = (m.jnt_range[j] if m.jnt_limited[j] else (-np.pi, np.pi))
            half = other_fraction * 0.5 * (rhi - rlo)
            d.qpos[qa] = np.clip(m.qpos0[qa] + rng.uniform(-half, half), rlo, rhi)
        apply_couplings(m, d)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        mujoco.mj_transmission(m, d)
        out[s] = d.actuator_length
    return muscles, out


def similarity(lengths: np.ndarray) -> np.ndarray:
    """Cosine similarity of the centred, normalised length-change signals (muscles x muscles)."""
    x = lengths - lengths.mean(axis=0, keepdims=True)
    norm = np.linalg.norm(x, axis=0)
    x = np.where(norm > 1e-9, x / np.maximum(norm, 1e-12), 0.0)
    s = x.T @ x
    # a muscle that never changes length is similar only to itself
    np.fill_diagonal(s, 1.0)
    return np.clip(s, -1.0, 1.0)


class SynergyMap:
    """muscle -> group.  ``expand(a)`` maps (..., groups) activations to (..., muscles)."""

    def __init__(self, muscles: Sequence[str], labels: Sequence[int], info: Mapping | None = None):
        self.muscles = list(muscles)
        self.labels = np.asarray(labels, int)
        self.groups = int(self.labels.max()) + 1 if len(self.labels) else 0
        self.info = dict(info or {})

    @classmethod
    def identity(cls, muscles: Sequence[str]) -> "SynergyMap":
        return cls(muscles, np.arange(len(muscles)), {"method": "none"})

    def group_members(self) -> list[list[str]]:
        return [[self.muscles[i] for i in np.flatnonzero(self.labels == g)] for g in range(self.groups)]

    def expand(self, a):
        """Group activations (..., groups) -> muscle excitations (..., muscles) (numpy or torch)."""
        return a[..., self.labels]

    def reorder(self, muscles: Sequence[str]) -> np.ndarray:
        """Labels for the muscles in ``muscles`` order (missing names raise a CodesignError)."""
        idx = {n: i for i, n in enumerate(self.muscles)}
        missing = [n for n in muscles if n not in idx]
        if missing:
            raise CodesignError(f"synergy map does not cover muscle(s) {', '.join(missing[:5])}"
                                f"{' ...' if len(missing) > 5 else ''}")
        return self.labels[[idx[n] for n in muscles]]

    def to_json(self) -> dict:
        return {"muscles": self.muscles, "groups": self.group_members(),
                "muscle_to_group": {n: int(g) for n, g in zip(self.muscles, self.labels)}, "info": self.info}

    def save(self, path) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(self.to_json(), indent=1))

    @classmethod
    def from_json(cls, obj: Mapping) -> "SynergyMap":
        try:
            muscles = list(obj["muscles"])
            table = obj["muscle_to_group"]
            labels = [int(table[n]) for n in muscles]
        except (KeyError, TypeError, ValueError) as exc:
            raise CodesignError(f"not a synergy map ({type(exc).__name__}: {exc})") from None
        return cls(muscles, labels, obj.get("info", {}))

    @classmethod
    def load(cls, path) -> "SynergyMap":
        try:
            obj = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise CodesignError(f"cannot read synergy map {path} ({type(exc).__name__})") from None
        return cls.from_json(obj)


def compute_synergies(human, groups: int, seed: int = 0, references: Sequence | None = None,
                      samples: int = 600, n_init: int = 8) -> SynergyMap:
    """Random passive motion -> length-change similarity -> k-medoids groups."""
    muscles, lengths = passive_lengths(human, references, samples=samples, seed=seed)
    sim = similarity(lengths)
    labels, medoids, cost = kmedoids(1.0 - sim, groups, seed=seed, n_init=n_init)
    return SynergyMap(muscles, labels, {"method": "dynsyn-kmedoids", "groups": int(groups), "seed": int(seed),
                                        "samples": int(samples), "cost": cost, "human": human.name,
                                        "medoids": [muscles[i] for i in medoids]})
