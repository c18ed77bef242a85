"""codesign report on a small real run: every figure, numbers that match the store."""
import json

import numpy as np
import pytest

from codesign.reports.report import min_so_far
from codesign.optimize.store import read_jsonl
from conftest import run_cli

FAST = ["--human", "myolegs", "--human-controller", "support", "--duration", "0.3", "--warmup", "0", "--trials", "2", "--quiet"]


@pytest.fixture(scope="module")
def dirs(tmp_path_factory):
    base = tmp_path_factory.mktemp("report")
    run_cli("run", *FAST, "--budget", "4", "--workers", "1", "--out", base / "run")
    run_cli("compare", *FAST, "--budget", "3", "--seeds", "1", "--workers", "1", "--out", base / "cmp")
    run_cli("validate", "tracking", "--human", "myolegs", "--human-controller", "support", "--trials", "1",
            "--cycles", "0.3", "--workers", "1", "--out", base / "vt")
    run_cli("validate", "push", "--human", "myolegs", "--human-controller", "support", "--trials", "1",
            "--forces", "50", "--duration", "0.1", "--workers", "1", "--out", base / "vp")
    run_cli("report", base / "run", "--compare", base / "cmp", "--tracking", base / "vt", "--push", base / "vp",
            "--trials", "2", "--cycles", "0.3", "--workers", "1", "--reference-controller", "zero",
            "--out", base / "rep")
    return base


@pytest.mark.slow
def test_every_figure_written(dirs):
    rep = dirs / "rep"
    for png in ("progress.png", "strategies.png", "alignment.png", "tracking.png", "push_recovery.png"):
        assert (rep / png).stat().st_size > 10_000, png
    md = (rep / "report.md").read_text()
    for section in ("Optimization progress", "Strategies", "Joint-axis alignment", "Optimized design",
                    "Tracking validation", "Push recovery"):
        assert f"## {section}" in md


@pytest.mark.slow
def test_numbers_match_the_store(dirs):
    evals = sorted(read_jsonl(dirs / "run" / "evaluations.jsonl"), key=lambda e: e["id"])
    numbers = json.loads((dirs / "rep" / "report.json").read_text())
    totals = [e["total"] for e in evals]
    assert numbers["n_evaluations"] == len(evals) == 4
    assert numbers["best_cost"] == pytest.approx(min(totals))
    assert numbers["progress"]["C_kinematic"]["default"] == pytest.approx(evals[0]["terms"]["C_kinematic"])
    assert f"{min(totals):.4f}" in (dirs / "rep" / "report.md").read_text()
    cmp_evals = read_jsonl(next((dirs / "cmp").glob("co_seed*")) / "evaluations.jsonl")
    final = min_so_far([e["total"] for e in cmp_evals])[-1] / cmp_evals[0]["total"]
    assert numbers["strategies"]["co"]["median_final"] == pytest.approx(final)


@pytest.mark.slow
def test_alignment_reported_for_both_designs(dirs):
    numbers = json.loads((dirs / "rep" / "report.json").read_text())
    for jt in ("hip", "ankle"):
        for design in ("default", "optimized"):
            v = numbers["alignment"][jt][design]
            assert np.isfinite(v["distance_m_mean"]) and 0 <= v["angle_rad_mean"] < 0.6
            assert 0 <= v["distance_m_sd"] < 0.05 and 0 <= v["angle_rad_sd"] < 0.6


@pytest.mark.slow
def test_heldout_trials_paired_against_the_reference_controller(dirs):
    held = json.loads((dirs / "rep" / "report.json").read_text())["heldout"]
    assert set(held["conditions"]) == {"default", "optimized", "zero"}
    assert all(c["trials"] == 2 for c in held["conditions"].values())
    per = held["per_trial"]
    for pair, (a, b) in (("optimized vs default", ("optimized", "default")), ("optimized vs zero", ("optimized", "zero"))):
        c = held["pairs"][pair]["C_effort"]
        walked = [(x, y) for x, y in zip(per[a], per[b]) if not (x["fell"] or y["fell"])]
        assert c["n"] == len(walked)
        assert c["mean_diff"] == pytest.approx(np.mean([x["C_effort"] - y["C_effort"] for x, y in walked]))
    assert "## Held-out trials" in (dirs / "rep" / "report.md").read_text()


@pytest.mark.slow
def test_unknown_reference_controller_is_one_line_error(dirs):
    p = run_cli("report", dirs / "run", "--reference-controller", "nosuch", "--out", dirs / "bad", check=False)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "nosuch" in p.stderr
    assert not (dirs / "bad" / "report.md").exists()


def test_report_on_non_run_dir_is_one_line_error(tmp_path):
    p = run_cli("report", tmp_path, check=False)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "not a run directory" in p.stderr


def test_alignment_trials_start_at_validates_phases():
    """File references carry a phase offset (variant i of n starts at i / n of the cycle); the report's
    alignment trials must start where validate's do, so every trial starts at a different phase."""
    from types import SimpleNamespace

    from codesign.runners.validate import start_time, trial_jobs
    n = 4
    refs = [SimpleNamespace(period=1.2, phase=i / n) for i in range(n)]
    jobs = trial_jobs(refs, {}, trials=n, cycles=1.0)
    assert [j.t0 for j in jobs] == [start_time(refs[i], i / n) for i in range(n)]
    phases = sorted(round((j.t0 / 1.2 + refs[i].phase) % 1.0, 9) for i, j in enumerate(jobs))
    assert phases == [i / n for i in range(n)]          # the old t0 = i/n * period gave 0, 0.5, 0, 0.5
    assert all(j.duration == pytest.approx(1.2) for j in jobs)
    warm = trial_jobs(refs, {}, trials=n, cycles=1.0, warmup=0.3)     # the run's warmup comes first
    assert [j.t0 for j in warm] == [j.t0 for j in jobs] and all(j.duration == pytest.approx(1.5) for j in warm)
    same = trial_jobs(refs, {}, trials=n, cycles=2.0, same_start=True)   # validate --same-start
    assert [j.t0 for j in same] == [0.0] * n and [j.trial for j in same] == list(range(n))
    assert all(j.duration == pytest.approx(2.4) for j in same)
    assert all(j.start_noise == 0.0 and j.noise_seed == 0 for j in same)
    noisy = trial_jobs(refs, {}, trials=n, cycles=2.0, same_start=True, start_noise=0.01)   # --start-noise
    other = trial_jobs(refs, {}, trials=n, cycles=2.0, same_start=True, start_noise=0.01, seed=1)
    seeds = [j.noise_seed for j in noisy] + [j.noise_seed for j in other]
    assert len(set(seeds)) == 2 * n and all(j.start_noise == 0.01 for j in noisy)
    assert not set(seeds) & {1000 * i + r for i in range(n) for r in range(1, 10)}   # not a fit's repeats


def test_task_episodes_simulate_the_warmup_and_cut_it(monkeypatch):
    """Task figures see what the run's evaluations measured: warmup + episode simulated, warmup cut."""
    from codesign.reports import report
    seen = []

    def fake_run_jobs(spec, jobs, workers=None, scheduler=None):
        seen.extend(jobs)
        return [({"t": np.arange(0.0, j.duration + 1e-9, 0.1), "x": np.arange(len(np.arange(0.0, j.duration + 1e-9, 0.1)))},
                 {"dt": 0.1}) for j in jobs]
    monkeypatch.setattr(report, "run_jobs", fake_run_jobs)
    eps = report.TaskEpisodes(None, {"default": {}, "optimized": {"a": 1.0}}, duration=0.3, warmup=0.2)
    rec, _ = eps["optimized"]
    assert [j.duration for j in seen] == [pytest.approx(0.5)] * 2 and seen[1].design == {"a": 1.0}
    assert rec["t"][0] == pytest.approx(0.2) and len(rec["x"]) == len(rec["t"]) == 4


def _fake_run(tmp_path, rows, popsize=2, best=None):
    d = tmp_path / "run"
    d.mkdir()
    (d / "run.json").write_text(json.dumps({"spec": {}, "strategy": "human", "popsize": popsize}))
    (d / "evaluations.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    if best:
        (d / "best.json").write_text(json.dumps(best))
    return d


def test_picked_design_is_best_json_else_the_best_stored_row_or_a_generations_mean(tmp_path):
    from codesign.reports.report import load_run, picked_design
    rows = [{"id": 0, "design": {"a": 0.0}, "total": 5.0, "status": "ok", "ask_index": None},
            {"id": 1, "design": {"a": 1.0}, "total": 1.0, "status": "fell", "ask_index": 0},
            {"id": 2, "design": {"a": 3.0}, "total": 2.0, "status": "ok", "ask_index": 1}]
    run = load_run(_fake_run(tmp_path, rows))
    assert picked_design(run)["design"] == {"a": {"value": 3.0}}          # the ok row beats a cheaper fall
    mean = picked_design(run, "centroid")
    assert mean["design"] == {"a": {"value": 2.0}} and mean["generation"] == 1
    run["best"] = {"design": {"a": {"value": 7.0}}}
    assert picked_design(run)["design"] == {"a": {"value": 7.0}}
    run["run"]["popsize"] = None
    with pytest.raises(Exception, match="popsize"):
        picked_design(run, "centroid")


def test_forces_figure_averages_each_group_and_cuff_over_the_cycles(tmp_path):
    from codesign.reports.report import force_curves, plot_forces
    t = np.arange(0, 3.0, 0.01)
    rec = {"t": t, "muscle_force": np.column_stack([np.full_like(t, 100.0), np.full_like(t, 40.0),
                                                     np.full_like(t, 9.0)]),
           "strap_tension": (10.0 + 5.0 * np.sin(2 * np.pi * t))[:, None]}
    meta = {"muscles": ["soleus_r", "tibant_r", "soleus_l"], "strap_groups": ["thigh_r"], "period": 1.0,
            "record_dt": 0.01}
    curves = force_curves([(rec, meta)])
    assert set(curves["muscles"]) == {"soleus_r", "tibant_r"} and curves["muscles"]["soleus_r"].shape[1] == 101
    assert set(curves["cuffs"]) == {"thigh_r"}
    doubled = {"muscles": {k: 2 * v for k, v in curves["muscles"].items()}, "cuffs": curves["cuffs"]}
    numbers = plot_forces(curves, doubled, tmp_path / "forces.png")
    assert (tmp_path / "forces.png").stat().st_size > 10_000
    assert numbers["muscles"]["soleus_r"]["default_mean_n"] == pytest.approx(100.0)
    assert numbers["muscles"]["soleus_r"]["optimized_mean_n"] == pytest.approx(200.0)
    assert numbers["cuffs"]["thigh_r"]["default_peak_n"] == pytest.approx(15.0, abs=0.1)


def test_a_study_directory_is_checked_before_anything_runs_and_included(tmp_path, capsys):
    from codesign.reports.report import study_section
    from conftest import refused
    run = _fake_run(tmp_path, [{"id": 0, "design": {}, "total": 1.0, "status": "ok", "terms": {}}])
    assert "not a study directory" in refused(capsys, "report", str(run), "--study", str(tmp_path / "nothing"))
    study = tmp_path / "hil"
    study.mkdir()
    (study / "summary.json").write_text(json.dumps({"x": 1}))
    (study / "table.md").write_text("# HIL\n\n| a | b |\n| --- | --- |\n| 1 | 2 |\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.figure()
    plt.savefig(study / "conditions.png")
    plt.close()
    out = tmp_path / "rep"
    out.mkdir()
    md, summary = study_section(study, out)
    assert summary == {"x": 1} and (out / "hil_conditions.png").is_file()
    assert "## Study: hil" in md and "## HIL" in md and "| 1 | 2 |" in md


@pytest.mark.slow
def test_report_on_a_fit_human_run_reports_its_centroid(tmp_path):
    run_cli("fit-human", "--init", "start", "--budget", "9", "--popsize", "4", "--duration", "0.3",
            "--warmup", "0.1", "--start-noise", "0.01", "--fresh-starts", "--workers", "1", "--quiet",
            "--out", tmp_path / "fit")
    run_cli("report", tmp_path / "fit", "--pick", "centroid", "--trials", "1", "--cycles", "0.3", "--no-render",
            "--workers", "1", "--out", tmp_path / "rep")
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "the mean design of generation 2 (`--pick centroid`)" in md and "## Held-out trials" in md
    assert "from the walker's own initial state" in md       # walked from perturbed starts, as graded


def test_heldout_section_says_how_the_trials_started():
    from codesign.runners import heldout
    per = {"default": [{"x": 1.0, "fell": False}, {"x": 2.0, "fell": True}],
           "optimized": [{"x": 0.5, "fell": False}, {"x": 1.5, "fell": False}]}
    result = heldout.compare_conditions(per, ["x"], [("optimized", "default")])
    assert result["conditions"]["default"]["falls"] == 1
    phases = "\n".join(heldout.section(result, {}, 8, 0.5, None))
    own = "\n".join(heldout.section(result, {}, 8, 0.5, None, start_noise=0.01))
    assert "from phase i/2" in phases and "own initial state" not in phases
    assert "own initial state" in own and "SD 0.01" in own and "phase i/" not in own
