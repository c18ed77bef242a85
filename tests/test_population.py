"""Population co-design (``codesign run --humans FILE.json``): every design on every body, each body
normalized by its own default design, costs combined by mean or worst, per-body terms stored,
resumable, reported; bad population files are one-line errors."""
import json
from pathlib import Path

import numpy as np
import pytest

from codesign import cli, registry
from codesign.optimize import population as pop
from codesign.optimize.engine import _total
from codesign.optimize.store import read_evaluations
from conftest import refused

FAST = ["--human-controller", "support", "--trials", "1", "--duration", "0.3", "--warmup", "0"]
#: two bodies that exist today: myolegs with its soft feet (the default) and with myo_sim's own contact
BODIES = [{"human": "myolegs", "label": "soft feet"},
          {"human": "myolegs", "human_options": {"foot_contact": "myosim"}, "label": "myosim feet"}]


def test_bad_population_files(tmp_path, capsys):
    out = str(tmp_path / "x")

    def bad(content, *extra):
        f = tmp_path / "humans.json"
        f.write_text(content if isinstance(content, str) else json.dumps(content))
        return refused(capsys, "run", *FAST, "--humans", str(f), *extra, "--out", out)

    assert "no such file" in refused(capsys, "run", *FAST, "--humans", str(tmp_path / "none.json"), "--out", out)
    assert "not valid JSON" in bad("[{")
    assert "JSON list" in bad({"human": "myolegs"})
    assert "non-empty" in bad([])
    assert "no_such" in bad([{"human": "myolegs", "human_options": {"no_such": 1}}])
    assert "entry 2: expected an object" in bad([{"human": "myolegs"}, "myofullbody"])
    assert "unknown key(s) height" in bad([{"human": "myolegs", "height": 1.8}])
    assert "unknown human 'nobody'" in bad([{"human": "nobody"}])
    assert "foot_contact" in bad([{"human": "myolegs", "human_options": {"foot_contact": "box"}}])
    assert "entry 1" in bad([{"human": "myolegs", "human_options": {"no_such": 1}}])
    assert "human_options must be an object" in bad([{"human": "myolegs", "human_options": [1]}])
    assert "task_options must be an object" in bad([{"human": "myolegs", "task_options": 3}])
    assert "entry 2: walk task: ground must be an object" in bad(
        [{"human": "myolegs"}, {"human": "myolegs", "task_options": {"ground": {"tilt": 3}}}])
    assert "same body twice" in bad([{"human": "myolegs"}, {"human": "myolegs", "human_options": {}}])
    assert "--population-combine must be one of mean, worst" in bad(BODIES, "--population-combine", "median")
    assert "drop --human-options" in bad(BODIES, "--human-options", "{}")
    assert "needs --humans" in refused(capsys, "run", *FAST, "--population-combine", "worst", "--out", out)
    assert "fixed when a run starts" in refused(capsys, "run", "--resume", out, "--humans", "x.json")
    assert not Path(out).exists()


def test_combined_cost_and_failures():
    obj = registry.create("objectives", "human_centric", weights=(1.0, 1.0, 1.0, 0.0))
    b1 = {"C_kinematic": 0.2, "C_effort": 100.0, "C_interaction": 50.0}
    b2 = {"C_kinematic": 0.4, "C_effort": 300.0, "C_interaction": 10.0}
    r1 = {"status": "ok", "terms": {"C_kinematic": 0.1, "C_effort": 100.0, "C_interaction": 50.0}, "survived": 1.0}
    r2 = {"status": "ok", "terms": {"C_kinematic": 0.4, "C_effort": 600.0, "C_interaction": 10.0}, "survived": 1.0}
    mean, per = pop.total(obj, [r1, r2], [b1, b2], pop.combiner("mean"), _total)
    assert per == pytest.approx([2.5, 4.0]) and mean == pytest.approx(3.25)       # each body by its own baseline
    assert pop.total(obj, [r1, r2], [b1, b2], pop.combiner("worst"), _total)[0] == pytest.approx(4.0)
    fell = {"status": "fell", "terms": r2["terms"], "survived": 0.5, "reason": "fell at t=0.1 s"}
    for how in pop.COMBINE:
        assert pop.total(obj, [r1, fell], [b1, b2], pop.combiner(how), _total)[0] == pytest.approx(obj.penalty(0.5))
    m = pop.merged([r1, fell], ["a", "b"])
    assert m["status"] == "fell" and m["reason"] == "b: fell at t=0.1 s" and m["survived"] == 0.5
    assert m["terms"]["C_effort"] == pytest.approx(350.0)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three population runs of the two bodies (one worker, deterministic): budget 4 (mean), the same
    truncated to 2 evaluations plus a partial line and resumed, and budget 3 worst-case with --pareto."""
    base = tmp_path_factory.mktemp("population")
    f = base / "humans.json"
    f.write_text(json.dumps(BODIES))
    common = ["run", *FAST, "--humans", str(f), "--workers", "1", "--seed", "1", "--quiet"]
    assert cli.main([*common, "--budget", "4", "--out", str(base / "mean")]) == 0
    cut = base / "cut"
    assert cli.main([*common, "--budget", "4", "--out", str(cut)]) == 0
    store = cut / "evaluations.jsonl"
    lines = store.read_bytes().split(b"\n")
    store.write_bytes(b"\n".join(lines[:2]) + b"\n" + lines[2][:50])      # killed mid-write of the third
    assert len(read_evaluations(cut)) == 2
    assert cli.main(["run", "--resume", str(cut), "--quiet"]) == 0
    assert cli.main([*common, "--budget", "3", "--population-combine", "worst", "--pareto",
                     "C_kinematic,C_effort,C_interaction", "--out", str(base / "worst")]) == 0
    return base


@pytest.mark.slow
def test_every_design_on_every_body(runs):
    rows = read_evaluations(runs / "mean")
    cfg = json.loads((runs / "mean" / "run.json").read_text())
    assert [e["label"] for e in cfg["population"]["humans"]] == ["soft feet", "myosim feet"]
    assert cfg["population"]["combine"] == "mean" and cfg["spec"]["human"] == "myolegs"
    obj = registry.create("objectives", "human_centric")
    assert len(rows) == 4
    for r in rows:
        assert [b["label"] for b in r["bodies"]] == ["soft feet", "myosim feet"]
        assert all(b["status"] == "ok" for b in r["bodies"])
        for i, b in enumerate(r["bodies"]):        # each body against its own default-design terms
            assert b["total"] == pytest.approx(obj.total(b["terms"], rows[0]["bodies"][i]["terms"]))
        assert r["total"] == pytest.approx(np.mean([b["total"] for b in r["bodies"]]))
    assert [b["total"] for b in rows[0]["bodies"]] == pytest.approx([4.0, 4.0])
    t0 = [b["terms"] for b in rows[0]["bodies"]]
    assert any(t0[0][k] != t0[1][k] for k in ("C_kinematic", "C_effort", "C_interaction")), \
        "the two foot contacts should give different episodes"
    assert rows[0]["terms"]["C_effort"] == pytest.approx(np.mean([t["C_effort"] for t in t0]))


@pytest.mark.slow
def test_resumed_population_equals_uninterrupted(runs):
    a, b = read_evaluations(runs / "mean"), read_evaluations(runs / "cut")
    assert [r["total"] for r in a] == [r["total"] for r in b]
    assert [[x["terms"] for x in r["bodies"]] for r in a] == [[x["terms"] for x in r["bodies"]] for r in b]
    assert [r["design"] for r in a] == [r["design"] for r in b]


@pytest.mark.slow
def test_worst_case_with_pareto(runs):
    rows = read_evaluations(runs / "worst")
    for r in rows:
        assert r["total"] == pytest.approx(max(b["total"] for b in r["bodies"]))
        for k, t in enumerate(("C_kinematic", "C_effort", "C_interaction")):
            per = [b["terms"][t] / rows[0]["bodies"][i]["terms"][t] for i, b in enumerate(r["bodies"])]
            assert r["losses"][k] == pytest.approx(max(per))
    doc = json.loads((runs / "worst" / "pareto.json").read_text())
    assert doc["front"] and all(len(f["bodies"]) == 2 for f in doc["front"])


@pytest.mark.slow
def test_a_worker_keeps_every_body_built(runs):
    """Alternating bodies does not rebuild them (one cached setup per process would)."""
    from codesign.optimize import evaluate as ev
    from codesign.sim import jobs
    specs = [json.loads((runs / "mean" / "run.json").read_text())["spec"]]
    specs.append({**specs[0], "human_options": {"foot_contact": "myosim"}})
    ep = {"duration": 0.05, "bodies": 2}
    ev.evaluate(specs[0], {}, ep)
    first = ev.get_setup(specs[0])
    ev.evaluate(specs[1], {}, ep)
    second = ev.get_setup(specs[1])
    assert second is not first
    ev.evaluate(specs[0], {}, ep)
    assert ev.get_setup(specs[0]) is first and list(jobs._SETUPS.values()) == [second, first]
    jobs.keep_setups(1)                              # back to one: the oldest goes
    assert list(jobs._SETUPS.values()) == [first]


@pytest.mark.slow
def test_report_lists_each_body(runs):
    from codesign.reports.report import make_report
    numbers = make_report(runs / "mean", runs / "rep", trials=1, cycles=0.3, workers=1, render=False)
    md = (runs / "rep" / "report.md").read_text()
    assert "## Population" in md
    rows = read_evaluations(runs / "mean")
    best = min(rows, key=lambda r: r["total"])
    for i, label in enumerate(("soft feet", "myosim feet")):
        nb = numbers["population"]["bodies"][label]
        assert nb["best_total"] == pytest.approx(best["bodies"][i]["total"])
        assert nb["terms"]["C_effort"]["default"] == pytest.approx(rows[0]["bodies"][i]["terms"]["C_effort"])
        assert f"| {label} | normalized cost | 4.0000 | {best['bodies'][i]['total']:.4f} |" in md


def test_setup_cache_keeps_the_most_recent(monkeypatch):
    """One built Setup per process by default; keep_setups(n) keeps the n most recently used."""
    from codesign.sim import jobs
    from codesign.sim.spec import SetupSpec
    built = []
    monkeypatch.setattr(jobs, "Setup", lambda spec: built.append(spec) or object())
    monkeypatch.setattr(jobs, "_SETUPS", {})
    a, b = SetupSpec(human="a"), SetupSpec(human="b")
    first = jobs.setup_for(a)
    jobs.setup_for(b)
    assert jobs.setup_for(a) is not first and len(built) == 3          # one kept: a was rebuilt
    try:
        jobs.keep_setups(2)
        x, y = jobs.setup_for(a), jobs.setup_for(b)
        assert jobs.setup_for(a) is x and jobs.setup_for(b) is y and len(built) == 4
    finally:
        jobs.keep_setups(1)
    assert list(jobs._SETUPS.values()) == [y]


def test_setup_cache_sees_a_rewritten_parameter_file(monkeypatch, tmp_path):
    """A spec naming a file whose content changed is built anew (a study that rewrites a parameter
    file between walks walks the new one); an unchanged file keeps the cached Setup."""
    import os
    from codesign.sim import jobs
    from codesign.sim.spec import SetupSpec
    built = []
    monkeypatch.setattr(jobs, "Setup", lambda spec: built.append(spec) or object())
    monkeypatch.setattr(jobs, "_SETUPS", {})
    f = tmp_path / "p.json"
    f.write_text('{"parameters": {"a": 1}}')
    spec = SetupSpec(human="a", human_controller_options={"params": str(f)})
    first = jobs.setup_for(spec)
    assert jobs.setup_for(spec) is first and len(built) == 1
    f.write_text('{"parameters": {"a": 22}}')
    st = os.stat(f)
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))   # a later write, whatever the clock
    assert jobs.setup_for(spec) is not first and len(built) == 2


def test_fit_human_refuses_a_bad_population(tmp_path, capsys):
    out = str(tmp_path / "fit")
    assert "no such file" in refused(capsys, "fit-human", "--humans", str(tmp_path / "none.json"), "--out", out)
    f = tmp_path / "humans.json"
    f.write_text(json.dumps(BODIES))
    assert "drop --human-options" in refused(capsys, "fit-human", "--humans", str(f), "--human-options", "{}",
                                             "--out", out)
    assert "needs --humans" in refused(capsys, "fit-human", "--population-combine", "worst", "--out", out)
    assert not Path(out).exists()


def test_fit_human_grades_each_body_on_its_own_ground(tmp_path):
    """``fit-human --humans``: a body's ``task_options`` are its own ground (the run's task options
    otherwise), every candidate walks every entry, and run.json keeps the population."""
    humans = tmp_path / "humans.json"
    humans.write_text(json.dumps([{"human": "myolegs", "label": "flat"},
                                  {"human": "myolegs", "task_options": {"ground": {"at_m": 0.0, "step_m": -0.05}},
                                   "label": "step down"}]))
    assert pop.body_specs({"task_options": {"trials": 2}}, {"humans": pop.check_humans(json.loads(humans.read_text()))}
                          )[1]["task_options"] == {"trials": 2, "ground": {"at_m": 0.0, "step_m": -0.05}}
    out = tmp_path / "fit"
    assert cli.main(["fit-human", "--device", "none", "--humans", str(humans), "--budget", "2", "--duration", "0.4",
                     "--warmup", "0", "--popsize", "4", "--workers", "1", "--quiet", "--out", str(out)]) == 0
    rows = read_evaluations(out)
    assert len(rows) == 2 and all([b["label"] for b in r["bodies"]] == ["flat", "step down"] for r in rows)
    flat, down = rows[0]["bodies"]
    assert "task_options" in down and "task_options" not in flat
    # the same design and start on two grounds: the 5 cm drop under the start changes the walk
    assert flat["terms"]["speed"] != down["terms"]["speed"]
    cfg = json.loads((out / "run.json").read_text())
    assert cfg["population"]["humans"][1]["task_options"] == {"ground": {"at_m": 0.0, "step_m": -0.05}}
