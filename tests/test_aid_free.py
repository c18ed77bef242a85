"""The aid-free human controller mode: nothing but muscles, passive tissue, gravity and contact acts
on the human -- read back from qfrc_applied / xfrc_applied on every human DoF and body at every
step -- and an option that would re-enable support is refused in one line."""
import numpy as np
import pytest

from codesign import registry
from codesign.errors import CodesignError
from codesign.interfaces import Controller
from codesign.modeltools import subtree_bodies
from codesign.sim.compose import Composition
from codesign.sim.rollout import rollout

from conftest import run_cli


class AppliedProbe(Controller):
    """A 'device controller' called before the human's each step; it checks the human controller of
    the previous step through what was applied to the body: the rollout clears qfrc_applied and
    xfrc_applied before the controllers run, so what is there now is what was applied last step."""
    role, name = "device", "applied_probe"

    def __init__(self):
        self.max_generalized = 0.0
        self.max_body = 0.0
        self.steps = 0

    def reset(self, ctx, data, t0):
        m = ctx.model
        root = m.jnt_bodyid[m.joint(ctx.human.root_joint).id]
        self.bodies = np.array(sorted(subtree_bodies(m, root)), int)
        self.dofs = np.asarray(ctx.human_dofs, int)

    def __call__(self, ctx, data, t):
        pass

    def after(self, data):
        self.max_generalized = max(self.max_generalized, float(np.abs(data.qfrc_applied[self.dofs]).max()))
        self.max_body = max(self.max_body, float(np.abs(data.xfrc_applied[self.bodies]).max()))
        self.steps += 1


class Checked(Controller):
    """Wraps the human controller: after each of its calls, the probe reads what it applied."""
    role, name = "human", "checked"

    def __init__(self, inner, probe):
        self.inner, self.probe = inner, probe

    def reset(self, ctx, data, t0):
        self.inner.reset(ctx, data, t0)
        self.probe.reset(ctx, data, t0)

    def __call__(self, ctx, data, t):
        self.inner(ctx, data, t)
        self.probe.after(data)

    def aid(self):
        return self.inner.aid()


@pytest.mark.slow
def test_aid_off_applies_nothing_to_the_human():
    human = registry.create("humans", "myolegs")
    ref = registry.create("tasks", "walk").references(human, {"trials": 1})[0]
    comp = Composition(human, None, None, reference=ref)
    probe = AppliedProbe()
    ctrl = Checked(registry.create("controllers", "tracking", aid="off"), probe)
    record, meta = rollout(comp, ctrl, None, 0.3, stop_on_fall=False)
    assert probe.steps == int(round(0.3 / meta["timestep"]))
    assert probe.max_generalized == 0.0 and probe.max_body == 0.0
    assert np.all(record["aid"] == 0.0)
    # the same probe sees the aid of the default mode: the check can fail
    probe_on = AppliedProbe()
    rollout(comp, Checked(registry.create("controllers", "tracking"), probe_on), None, 0.1)
    assert probe_on.max_generalized > 1.0


@pytest.mark.parametrize("opts", [{"aid": "off", "force_cap": 40}, {"aid": "off", "moment_cap": [0, 0, 5]}])
def test_options_that_reenable_support_are_refused(opts):
    with pytest.raises(CodesignError, match="aid='off'"):
        registry.create("controllers", "tracking", **opts)


@pytest.mark.slow
def test_refused_in_one_line_on_the_command_line(tmp_path):
    proc = run_cli("simulate", "--human", "myolegs", "--device", "none", "--human-controller-options",
                   '{"aid": "off", "force_cap": 40}', "--duration", "0.1", "--out", tmp_path, check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "aid='off'" in lines[0], proc.stderr
