"""The plugins' validated defaults (hook ``codesign_spec_defaults``): the full body walks with the
low-aid settings unless told otherwise, nothing the user gave is overwritten, and runs store them."""
import argparse
import json

import pytest

from codesign import registry
from codesign.cli.main import build_parser
from codesign.cli.options import spec_from
from codesign.sim.spec import SetupSpec

LOW_AID = ({"trunk_lean_deg": 30.0}, {"force_cap": 8.0})


def _spec(*argv):
    return spec_from(build_parser().parse_args(["simulate", "--out", "o", *argv]))


def test_full_body_walk_gets_the_low_aid_settings():
    s = _spec()
    assert (s.human, s.task, s.human_controller) == ("myofullbody", "walk", "tracking")
    assert (s.task_options, s.human_controller_options) == LOW_AID


def test_given_options_are_kept_and_others_untouched():
    s = _spec("--task-options", '{"trunk_lean_deg": null, "trials": 2}',
              "--human-controller-options", '{"force_cap": 40}')
    assert s.task_options == {"trunk_lean_deg": None, "trials": 2}       # null: the adaptation's own lean
    assert s.human_controller_options == {"force_cap": 40}
    for argv in (("--human", "myolegs"), ("--task", "co_hold"), ("--human-controller", "support")):
        s = _spec(*argv)
        assert "trunk_lean_deg" not in s.task_options and "force_cap" not in s.human_controller_options, argv


def test_aid_off_gets_the_lean_but_no_cap():
    """The aid-free mode refuses any cap, so the defaults must not add one."""
    from codesign_tracking.controller import TrackingController
    s = _spec("--human-controller-options", '{"aid": "off"}')
    assert s.human_controller_options == {"aid": "off"} and s.task_options == LOW_AID[0]
    TrackingController(**s.human_controller_options)      # accepted


def test_python_callers_apply_them_explicitly_and_twice_is_once():
    s = SetupSpec()
    assert s.task_options == {} and s.human_controller_options == {}
    registry.apply_spec_defaults(registry.apply_spec_defaults(s))
    assert (s.task_options, s.human_controller_options) == LOW_AID


def test_run_config_stores_them_for_the_body_the_population_names(tmp_path):
    from codesign.cli.run import add_parser, config
    sub = argparse.ArgumentParser().add_subparsers()
    add_parser(sub)
    parse = lambda *a: sub.choices["run"].parse_args(["--out", "x", *a])
    spec = config(parse(), "co", 0)["spec"]
    assert spec["task_options"]["trunk_lean_deg"] == 30.0 and spec["human_controller_options"] == LOW_AID[1]
    bodies = tmp_path / "bodies.json"
    bodies.write_text(json.dumps([{"human": "myolegs"}, {"human": "myolegs", "human_options": {"height_m": 1.6}}]))
    spec = config(parse("--humans", str(bodies)), "co", 0)["spec"]
    assert spec["human"] == "myolegs" and spec["human_controller_options"] == {}


@pytest.mark.parametrize("argv", [["--human-controller-options", '{"aid": "off", "force_cap": 8}']])
def test_re_enabling_the_aid_in_the_aid_free_mode_is_still_refused(argv):
    from codesign.errors import CodesignError
    from codesign_tracking.controller import TrackingController
    with pytest.raises(CodesignError, match="aid='off' takes no force_cap"):
        TrackingController(**_spec(*argv).human_controller_options)
