"""Multi-objective runs (``codesign run --pareto``): nevergrad's front is the non-dominated set, the
loss vector is the objective's normalization per term, a run killed with SIGKILL and resumed writes
the same front as an uninterrupted one, and the report plots and lists it."""
import json
from pathlib import Path

import numpy as np
import pytest

from codesign import registry
from codesign.optimize import pareto as mo
from codesign.optimize.engine import _loss, _make_optimizer, _tell_value, run_optimization
from codesign.optimize.store import read_evaluations
from conftest import refused, run_cli, run_cli_killed_at

FAST = ["--human", "myolegs", "--human-controller", "support", "--trials", "1", "--duration", "0.3", "--warmup", "0"]
TERMS = ["C_kinematic", "C_effort", "C_interaction"]


def test_non_dominated():
    L = [[1, 1], [0.5, 2], [2, 0.5], [1, 1], [1.5, 1.5], [0.5, 2.5]]
    assert mo.non_dominated(L).tolist() == [0, 1, 2]       # duplicate 3 and dominated 4, 5 left out


def test_nevergrad_front_is_the_non_dominated_set_inside_the_reference():
    """CMA told loss vectors (the engine's calls) keeps exactly the non-dominated designs whose every
    loss is within the reference point."""
    def f(x):
        return [1 + 10 * (x[0] - 0.5) ** 2 + x[1] - 0.5, 1 + 10 * (x[0] - 0.45) ** 2 + 0.5 - x[1],
                1 + 40 * (x[2] - 0.5) ** 2 + x[3] - 0.5]

    opt = _make_optimizer(4, seed=0, workers=2, init=np.full(4, 0.5))
    mo.tell_reference(opt, 3, 1.1)
    x0 = np.full(4, 0.5)
    _tell_value(opt, x0, f(x0))
    rows = [{"id": 0, "coords": x0.tolist(), "losses": f(x0)}]
    for i in range(1, 40):
        c = opt.ask()
        rows.append({"id": i, "coords": c.value.tolist(), "losses": f(c.value)})
        opt.tell(c, _loss(rows[-1]["losses"]))
    L = np.array([r["losses"] for r in rows])
    inside = np.all(L <= 1.1, axis=1)
    assert (~inside).any(), "the test needs designs beyond the reference point"
    expect = [int(i) for i in mo.non_dominated(L) if inside[i]]
    got = [r["id"] for r in mo.front_rows(opt, rows)]
    assert got == expect and len(got) >= 5


def test_loss_vector_is_the_unweighted_normalization():
    obj = registry.create("objectives", "human_centric", weights=(1.0, 2.0, 0.5, 0.0))
    base = {"C_kinematic": 0.2, "C_effort": 100.0, "C_interaction": 50.0}
    res = {"status": "ok", "terms": {"C_kinematic": 0.1, "C_effort": 150.0, "C_interaction": float("nan")},
           "survived": 1.0}
    one = lambda xs: xs[0]
    assert mo.loss_vector(obj, [res], [base], TERMS, one) == pytest.approx([0.5, 1.5, 0.0])   # NaN: left out
    assert mo.loss_vector(obj, [{"status": "ok", "terms": base}], [base], TERMS, one) == pytest.approx([1, 1, 1])
    fell = {"status": "fell", "terms": base, "survived": 0.25}
    assert mo.loss_vector(obj, [fell], [base], TERMS, one) == pytest.approx([obj.penalty(0.25)] * 3)


def test_resolve_terms():
    hc = lambda **kw: registry.create("objectives", "human_centric", **kw)
    assert mo.resolve({}, hc(weights=(1, 1, 1, 0)), "human_centric") == {"terms": TERMS, "reference": 2.0}
    met = mo.resolve({"reference": 3}, hc(weights=(1, 0, 1, 0), metabolic_weight=1), "human_centric")
    assert met == {"terms": ["C_kinematic", "C_metabolic", "C_interaction"], "reference": 3.0}
    # the default: the objective's pareto_terms (support stays out), not every weighted term
    assert mo.resolve({}, hc(), "human_centric")["terms"] == TERMS
    assert mo.weighted_terms(hc()) == TERMS + ["C_support"]
    for bad, msg in (({"terms": ["C_kinematic", "nope"]}, "no cost term 'nope'"),
                     ({"terms": ["C_kinematic", "C_metabolic"]}, "weight 0"),
                     ({"terms": ["C_kinematic"]}, "at least 2"),
                     ({"terms": ["C_kinematic", "C_kinematic"]}, "twice"),
                     ({"reference": 1.0}, "reference"), ({"size": 3}, "unknown key")):
        with pytest.raises(Exception, match=msg):
            mo.resolve(bad, hc(), "human_centric")


def test_bad_pareto_inputs(tmp_path, capsys):
    out = str(tmp_path / "x")
    assert "staged" in refused(capsys, "run", *FAST, "--pareto", "--strategy", "staged", "--out", out)
    assert "no cost term 'C_nope'" in refused(capsys, "run", *FAST, "--pareto", "C_kinematic,C_nope", "--out", out)
    assert "weight 0" in refused(capsys, "run", *FAST, "--pareto", "C_kinematic,C_metabolic", "--out", out)
    assert "needs --pareto" in refused(capsys, "run", *FAST, "--pareto-reference", "3", "--out", out)
    assert "reference" in refused(capsys, "run", *FAST, "--pareto", "--pareto-reference", "0.5", "--out", out)
    assert "fixed when a run starts" in refused(capsys, "run", "--resume", out, "--pareto")
    assert "--weights or in --objective-options" in refused(capsys, "run", *FAST, "--pareto", "--weights", "1,1,1",
                                                         "--objective-options", '{"weights": [1, 1, 1]}', "--out", out)
    assert not Path(out).exists()


def _front(d: Path) -> dict:
    doc = json.loads((d / "pareto.json").read_text())
    return {k: doc[k] for k in ("terms", "reference", "front_size", "front", "default")}


@pytest.fixture(scope="module")
def killed_and_reference(tmp_path_factory):
    """A budget-10 --pareto run SIGKILLed after 4 evaluations and resumed, and the same run
    uninterrupted (one worker: the inline executor, so both are deterministic)."""
    base = tmp_path_factory.mktemp("pareto")
    d = base / "killed"
    killed_at = run_cli_killed_at(d, 4, "run", *FAST, "--budget", "10", "--workers", "1", "--seed", "2",
                                  "--pareto", ",".join(TERMS), "--out", d, "--quiet")
    assert not (d / "pareto.json").exists()
    run_cli("run", "--resume", d, "--quiet")
    cfg = json.loads((d / "run.json").read_text())
    for k in ("code_version", "design_names", "optimized"):
        cfg.pop(k)
    ref = base / "ref"
    run_optimization(ref, cfg, show_progress=False)
    return d, ref, killed_at


@pytest.mark.slow
def test_resumed_front_equals_uninterrupted(killed_and_reference):
    d, ref, killed_at = killed_and_reference
    assert 4 <= killed_at < 10
    rows, ref_rows = read_evaluations(d), read_evaluations(ref)
    assert len(rows) == len(ref_rows) == 10
    assert [r["losses"] for r in rows] == [r["losses"] for r in ref_rows]
    assert _front(d) == _front(ref)
    assert rows[0]["losses"] == pytest.approx([1.0, 1.0, 1.0])
    assert all(len(r["losses"]) == 3 and r["status"] == "ok" for r in rows)
    # the stored front is the non-dominated set of the stored loss vectors (inside the reference)
    doc = json.loads((d / "pareto.json").read_text())
    L = np.array([r["losses"] for r in rows])
    inside = np.all(L <= doc["reference"], axis=1)
    assert [f["id"] for f in doc["front"]] == [int(i) for i in mo.non_dominated(L) if inside[i]]
    for f in doc["front"]:
        r = rows[f["id"]]
        assert f["design"] == r["design"] and f["coords"] == r["coords"] and f["terms"] == r["terms"]
        assert list(f["losses"].values()) == r["losses"]
        # each loss is the term over the default design's
        assert f["losses"]["C_kinematic"] == pytest.approx(r["terms"]["C_kinematic"] / rows[0]["terms"]["C_kinematic"])
    summary = json.loads((d / "summary.json").read_text())
    assert summary["pareto_front_size"] == doc["front_size"] == len(doc["front"])
    # resuming a finished run rewrites the same front
    before = (d / "pareto.json").read_text()
    run_cli("run", "--resume", d, "--quiet")
    assert (d / "pareto.json").read_text() == before and len(read_evaluations(d)) == 10


@pytest.mark.slow
def test_report_plots_and_lists_the_front(killed_and_reference):
    from codesign.reports.report import make_report
    d, _, _ = killed_and_reference
    numbers = make_report(d, d / "rep", trials=1, cycles=0.3, workers=1, render=False)
    doc = json.loads((d / "pareto.json").read_text())
    assert numbers["pareto"]["front_ids"] == [f["id"] for f in doc["front"]]
    assert (d / "rep" / "pareto.png").stat().st_size > 10_000
    md = (d / "rep" / "report.md").read_text()
    assert "## Pareto front" in md and "![pareto](pareto.png)" in md
    for f in doc["front"]:
        assert any(line.startswith(f"| {f['id']}") and f"{f['total']:.4f}" in line for line in md.splitlines())
