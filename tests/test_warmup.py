"""The optimization episode's warmup: simulated, then left out of the objective (the start-up
transient after reset must not be what the optimizer minimizes)."""
import json

import numpy as np
import pytest

from codesign.analysis import metrics
from codesign.optimize.engine import run_optimization
from codesign.optimize.evaluate import evaluate, get_objective
from codesign.sim.jobs import Job, run_job
from codesign.sim.spec import SetupSpec
from conftest import refused
from test_optimize import FAST, SPEC, config


def test_after_warmup_cuts_every_per_sample_array_alike():
    t = np.arange(10) * 0.1
    rec = {"t": t, "q": np.arange(20.0).reshape(10, 2), "aid": np.ones((10, 6)), "names": ["a", "b"]}
    cut = metrics.after_warmup(rec, {"dt": 0.1}, 0.35)
    assert np.allclose(cut["t"], t[4:]) and cut["q"].shape == (6, 2) and cut["q"][0, 0] == 8.0
    assert cut["aid"].shape == (6, 6) and cut["names"] == ["a", "b"]       # not per-sample: untouched
    # nothing to measure after it (a fall during the warmup): the record stays whole
    assert len(metrics.after_warmup(rec, {"dt": 0.1}, 0.95)["t"]) == 10
    assert len(metrics.after_warmup(rec, {"dt": 0.1}, 0.0)["t"]) == 10


@pytest.mark.slow
def test_evaluate_leaves_the_warmup_out_of_the_terms():
    """Terms of a 0.2 s measured part after a 0.15 s warmup are the objective on that part of one
    0.35 s episode, and differ from the terms of the whole episode (its start has the reset)."""
    got = evaluate(SPEC, {}, {"duration": 0.2, "warmup": 0.15})
    assert got["status"] == "ok" and got["survived"] == pytest.approx(1.0)
    record, meta = run_job(SetupSpec(**SPEC), Job(trial=0, t0=0.0, duration=0.35, design={}))
    obj = get_objective("human_centric")
    want = obj.terms(metrics.after_warmup(record, meta, 0.15), meta)
    whole = obj.terms(record, meta)
    for k in ("C_kinematic", "C_effort", "C_interaction"):
        assert got["terms"][k] == pytest.approx(want[k], rel=1e-9), k
    assert whole["C_interaction"] != pytest.approx(want["C_interaction"], rel=1e-3)


@pytest.mark.slow
def test_run_json_fixes_the_task_warmup(tmp_path):
    cfg = config(budget=1)
    cfg["episode"].pop("warmup")
    run_optimization(tmp_path / "r", cfg, show_progress=False)
    ep = json.loads((tmp_path / "r" / "run.json").read_text())["episode"]
    period = 1.14675                     # the built-in gait's stride (s)
    assert ep["warmup"] == pytest.approx(0.25 * period, rel=1e-3)


def test_bad_warmup_is_refused(capsys, tmp_path):
    fast = [a for a in FAST]
    i = fast.index("--warmup")
    fast[i + 1] = "-0.1"
    assert "--warmup" in refused(capsys, "run", *fast, "--budget", "2", "--out", str(tmp_path / "x"))
