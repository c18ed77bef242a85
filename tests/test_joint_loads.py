"""Joint loads against physics: a hanging leg carries its own weight, a supported standing leg
carries the ground force minus its own weight, and in walking the recorded intersegmental hip force
equals an inverse dynamics of the same motion computed independently (finite differences of the
leg's centre of mass and the measured ground force).  The joint contact estimate adds the muscle
forces crossing the joint, so it is never below the intersegmental force in quiet stance."""
import numpy as np
import pytest

from codesign import registry
from codesign.interfaces import Controller, Pose, Reference
from codesign.modeltools import subtree_bodies
from codesign.sim.compose import Composition
from codesign.sim.rollout import rollout

G = 9.81


class StaticReference(Reference):
    """A pose held still: the support harness holds the pelvis at ``height``."""
    period, name = 1.0, "static"

    def __init__(self, height: float):
        self.height = height

    def pose(self, t):
        return Pose(joints={}, pelvis={"pelvis_ty": self.height})


@pytest.fixture(scope="module")
def legs():
    return registry.create("humans", "myolegs")


def _comp(human, reference):
    return Composition(human, None, None, reference=reference)


def _subtree_weight(comp, joint: str) -> float:
    m = comp.model
    b = m.jnt_bodyid[m.joint(comp.human.joint_map[joint]).id]
    return float(m.body_subtreemass[b] * G)


@pytest.mark.slow
def test_hanging_leg_carries_its_own_weight(legs):
    """Pelvis held 0.5 m above standing height, muscles at zero activation: after the legs settle,
    the intersegmental force at each hip, knee and ankle is the weight of everything below it,
    straight up (within 1 %; measured 2026-12-16: 0.05 % vertically)."""
    stand = legs.default_pose().pelvis["pelvis_ty"]
    comp = _comp(legs, StaticReference(stand + 0.5))
    support = registry.create("controllers", "support", tone=0.0)
    record, meta = rollout(comp, support, None, 3.0, stop_on_fall=False)   # the harness settles in ~2.5 s
    assert np.abs(record["grf"]).max() == 0.0                    # feet in the air all along
    late = record["t"] >= record["t"][-1] - 0.5
    for k, name in enumerate(meta["load_joints"]):
        side = name[-1]
        joint = {"hip": "hip_flexion", "knee": "knee_angle", "ankle": "ankle_angle"}[name[:-2]] + f"_{side}"
        w = _subtree_weight(comp, joint)
        f = record["joint_load"][late, k, :3].mean(0)
        assert f[2] == pytest.approx(w, rel=0.01), (name, f, w)
        # sideways: under 2 % of the leg's weight (measured 1.4 N of 132 N at the hip) (the two legs touch each other lightly, and a
        # contact between them is an external force on each leg)
        assert np.hypot(f[0], f[1]) < 0.02 * _subtree_weight(comp, f"hip_flexion_{side}"), (name, f, w)


@pytest.mark.slow
def test_standing_leg_carries_ground_force_minus_its_weight(legs):
    """Standing under the support harness (feet on the floor): per side, joint force = weight of the
    subtree below minus that foot's ground force (quiet stance, within 1 % BW); with the muscles' pull
    added, the contact estimate is larger; ground force + harness = body weight (within 1 %)."""
    comp = _comp(legs, StaticReference(legs.default_pose().pelvis["pelvis_ty"]))
    support = registry.create("controllers", "support")
    record, meta = rollout(comp, support, None, 1.5, stop_on_fall=False)
    bw = meta["body_weight_n"]
    late = record["t"] >= record["t"][-1] - 0.3
    grf = record["grf"][late].mean(0)
    assert grf[:, 2].min() > 0.05 * bw                               # both feet loaded
    assert grf[:, 2].sum() + record["aid"][late, 2].mean() == pytest.approx(bw, rel=0.01)
    for k, name in enumerate(meta["load_joints"]):
        side = name[-1]
        joint = {"hip": "hip_flexion", "knee": "knee_angle", "ankle": "ankle_angle"}[name[:-2]] + f"_{side}"
        expected = _subtree_weight(comp, joint) - grf["rl".index(side), 2]
        f = record["joint_load"][late, k, :3].mean(0)
        assert f[2] == pytest.approx(expected, abs=0.01 * bw), (name, f, expected)
        contact = np.linalg.norm(record["joint_contact_load"][late, k, :3], axis=1).mean()
        assert contact > np.linalg.norm(f)                          # muscle tone presses the joint


class LegProbe(Controller):
    """A 'device controller' that acts on nothing and samples, before every physics step, the right
    leg's centre of mass and the contact force on it (the state the recorder captured last)."""
    role, name = "device", "probe"

    def reset(self, ctx, data, t0):
        m = ctx.model
        self.b = m.jnt_bodyid[m.joint(ctx.human.joint_map["hip_flexion_r"]).id]
        self.sub = subtree_bodies(m, self.b)
        self.rows = []

    def __call__(self, ctx, data, t):
        import mujoco
        m = ctx.model
        f = np.zeros(3)
        f6 = np.zeros(6)
        for i in range(data.ncon):
            c = data.contact[i]
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if (b1 in self.sub) != (b2 in self.sub):
                mujoco.mj_contactForce(m, data, i, f6)
                w = c.frame.reshape(3, 3).T @ f6[:3]
                f += w if b2 in self.sub else -w
        self.rows.append((t, data.subtree_com[self.b].copy(), f))


@pytest.mark.slow
def test_walking_hip_force_matches_independent_inverse_dynamics(legs):
    """myolegs walking the built-in gait (tracking controller): over the stance phase of the right
    leg, the recorded intersegmental hip force equals m_leg (a_com - g) - F_ground, with a_com from
    second differences of the leg's centre of mass (within 5 % BW, median over stance)."""
    task = registry.create("tasks", "walk")
    comp = _comp(legs, task.references(legs, {"trials": 1})[0])
    probe = LegProbe()
    record, meta = rollout(comp, registry.create("controllers", "tracking"), probe, 1.2, record_every=1)
    assert not meta["fell"]
    bw = meta["body_weight_n"]
    dt = meta["timestep"]
    t = np.array([r[0] for r in probe.rows])
    com = np.array([r[1] for r in probe.rows])
    fground = np.array([r[2] for r in probe.rows])
    mass = _subtree_weight(comp, "hip_flexion_r") / G
    # probe row k (before step k) holds the state recorded after step k - 1 = record row k
    acc = (com[2:] - 2 * com[1:-1] + com[:-2]) / dt ** 2
    ind = mass * (acc - np.array([0, 0, -G])) - fground[1:-1]
    rec = record["joint_load"][1:len(probe.rows) - 1, meta["load_joints"].index("hip_r"), :3]
    stance = (fground[1:-1, 2] > 0.5 * bw) & (t[1:-1] > 0.2)
    assert stance.sum() > 50
    err = np.linalg.norm(rec[stance] - ind[stance], axis=1)
    assert np.median(err) < 0.05 * bw, (np.median(err) / bw)
    peak = np.linalg.norm(rec[stance], axis=1).max() / bw
    assert 0.5 < peak < 3.0
