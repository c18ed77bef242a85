"""Statistics of the strategy comparison (bootstrap intervals, paired tests), the staged strategy
(structure, then co from its best) and its resume, and ``codesign compare``'s intervals and plot.

The staged-strategy logic is checked fast with a stand-in for the simulation (a quadratic cost of
the design, run inline with one worker); the same on the real fast setup (myolegs, 0.3 s) is slow."""
import json
import shutil

import numpy as np
import pytest

from codesign import cli
from codesign.analysis.statistics import (bootstrap_band, bootstrap_ci, format_table, min_attainable_p,
                                          paired_comparison, sign_test, summarize_strategies)
from codesign.optimize import engine
from codesign.optimize.store import read_evaluations

from test_optimize import FAST, SPEC, check_store, config


# -- statistics ----------------------------------------------------------------------------------
def test_bootstrap_ci_is_deterministic_and_covers_the_true_median():
    x = np.random.default_rng(1).lognormal(size=9)
    assert bootstrap_ci(x, seed=3) == bootstrap_ci(x, seed=3)
    lo, hi = bootstrap_ci(x)
    assert lo <= np.median(x) <= hi
    assert bootstrap_ci([2.0]) == (2.0, 2.0)
    m_lo, m_hi = bootstrap_ci(x, stat=np.mean, level=0.5)
    assert m_lo < np.mean(x) < m_hi
    rng = np.random.default_rng(7)
    true_median = 1.0                                   # lognormal(0, 1): median e**0
    hits = 0
    for k in range(200):
        lo, hi = bootstrap_ci(rng.lognormal(size=30), n_boot=2000, seed=k)
        hits += lo <= true_median <= hi
    assert hits >= 170, hits                            # nominal 95 %; percentile bootstrap under-covers a bit
    with pytest.raises(ValueError):
        bootstrap_ci(x, level=1.5)


def test_bootstrap_band_per_evaluation_index():
    curves = np.array([[1.0, 0.9, 0.8], [1.0, 0.95, 0.9], [1.0, 0.97, 0.7], [1.0, 0.92, 0.85]])
    med, lo, hi = bootstrap_band(curves, n_boot=500)
    assert np.allclose(med, np.median(curves, 0))
    assert np.all(lo <= med) and np.all(med <= hi) and lo[0] == hi[0] == 1.0


def test_paired_comparison_on_known_inputs():
    a = [1.0, 2.0, 3.0, 4.0, 5.0]
    p = paired_comparison(a, [1.5, 3.0, 4.0, 6.0, 4.0])          # diffs -0.5 -1 -1 -2 +1
    assert p["n"] == 5 and p["median_diff"] == -1.0 and p["diffs"] == [-0.5, -1.0, -1.0, -2.0, 1.0]
    assert p["frac_a_better"] == 0.8 and p["n_a_better"] == 4 and p["n_ties"] == 0
    assert p["sign_test_p"] == pytest.approx(2 * 6 / 32)          # P(at most 1 of 5 positive), two-sided
    assert p["ci"][0] <= -1.0 <= p["ci"][1] <= 1.0
    assert 0.0625 < p["wilcoxon_p"] < 1.0
    # every seed better: the smallest p five seeds can give, 0.0625 (never below 0.05)
    best = paired_comparison(a, [x + 1 for x in a])
    assert best["frac_a_better"] == 1.0 and best["median_diff"] == -1.0 and best["ci"] == [-1.0, -1.0]
    assert best["sign_test_p"] == best["wilcoxon_p"] == best["min_attainable_p"] == pytest.approx(0.0625)
    assert min_attainable_p(5) == 0.0625 and min_attainable_p(6) == pytest.approx(1 / 32)
    # ties are dropped from the tests; all ties: nothing to test
    tie = paired_comparison([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert tie["n_ties"] == 3 and tie["sign_test_p"] == tie["wilcoxon_p"] == 1.0 and tie["median_diff"] == 0.0
    assert sign_test([0.0, -1.0, -2.0]) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        paired_comparison([1.0], [1.0, 2.0])


def test_summarize_strategies_and_table():
    finals = {"co": [0.95, 0.96, 0.94, 0.95, 0.97], "control": [0.97, 0.98, 0.97, 0.99, 0.98],
              "structure": [0.94, 0.95, 0.95, 0.94, 0.96]}
    s = summarize_strategies(finals)
    assert set(s["strategies"]) == set(finals) and set(s["paired"]) == {"co_vs_control", "co_vs_structure"}
    co = s["strategies"]["co"]
    assert co["median"] == 0.95 and co["n"] == 5 and co["ci"][0] <= 0.95 <= co["ci"][1]
    assert co["finals"] == finals["co"] and co["min"] == 0.94 and co["max"] == 0.97
    assert s["paired"]["co_vs_control"]["frac_a_better"] == 1.0
    assert s == summarize_strategies(finals)                       # seeded: reproducible
    table = format_table(s)
    assert "95% CI" in table and "co vs control" in table and "0.0625" in table


def test_strategies_tuple_is_written_once():
    """One STRATEGIES tuple (optimize/strategies.py): nothing else in the core assigns one."""
    import ast
    from pathlib import Path

    from codesign.optimize.strategies import STRATEGIES
    assert "staged" in STRATEGIES and "human" in STRATEGIES
    core = Path(engine.__file__).resolve().parents[1]
    defs = [str(p.relative_to(core)) for p in core.rglob("*.py") for n in ast.walk(ast.parse(p.read_text()))
            if isinstance(n, ast.Assign) and any(getattr(t, "id", None) == "STRATEGIES" for t in n.targets)]
    assert defs == ["optimize/strategies.py"], defs


# -- the staged strategy, with a stand-in simulation ------------------------------------------------
def _fake_evaluate(space):
    """A quadratic cost of the normalized design, its minimum off the default in every dimension."""
    target = np.where([d.kind == "structure" for d in space.dims], 0.7, 0.35)

    def evaluate(spec, design, episode):
        u = space.normalize(np.array([design[n] for n in space.names]))
        c = 1.0 + 40.0 * float(np.sum((u - target) ** 2))
        return {"terms": {"C_kinematic": c, "C_effort": 1.0, "C_interaction": 1.0, "C_support": 1.0},
                "status": "ok", "reason": "", "survived": 1.0, "wall_s": 0.0, "worker": "fake:0"}
    return evaluate


@pytest.fixture()
def fake_sim(monkeypatch):
    space = engine.get_setup(SPEC).space
    monkeypatch.setattr(engine, "evaluate", _fake_evaluate(space))
    return space


def _check_staged(rows, space, n1, seed):
    """Stage 1 searches structure with the gains at default; stage 2 starts CMA at stage 1's best."""
    ctrl = [n for n in space.names if n not in space.subset("structure")]
    default = dict(zip(space.names, space.default.tolist()))
    assert [r["stage"] for r in rows] == [1] * n1 + [2] * (len(rows) - n1)
    assert all(r["strategy"] == "staged" for r in rows)
    for r in rows[:n1]:
        assert all(r["design"][k] == default[k] for k in ctrl) and len(r["coords"]) == len(space.subset("structure"))
    assert all(len(r["coords"]) == len(space.names) for r in rows[n1:])
    best1 = min(rows[:n1], key=lambda r: (r["total"], r["id"]))
    centre = np.array([best1["normalized"][n] for n in space.names])
    # the first stage-2 ask is exactly what a CMA centred on the stage-1 best proposes first
    opt = engine._make_optimizer(len(space.names), engine._stage_seed(seed, 1), 1, init=centre)
    engine._tell_value(opt, centre, best1["total"])
    assert np.allclose(rows[n1]["coords"], opt.ask().value, rtol=0, atol=1e-12)
    assert rows[n1]["ask_index"] == 0
    return best1, centre


def test_staged_runs_structure_then_co_from_its_best(tmp_path, fake_sim):
    space = fake_sim
    s = engine.run_optimization(tmp_path / "st", config(strategy="staged", budget=24, seed=2), show_progress=False)
    rows = check_store(tmp_path / "st", 24)
    assert s["stage1_budget"] == 12 and json.loads((tmp_path / "st" / "run.json").read_text())["stage1_budget"] == 12
    best1, centre = _check_staged(rows, space, 12, seed=2)
    assert best1["id"] > 0, "the stand-in cost should improve on the default in stage 1"
    assert s["stages"] == [{"start_id": 12, "from_id": best1["id"], "from_cost": best1["total"]}]
    # stage 2's asks centre on the stage-1 best (not on the default) with the usual step
    u2 = np.array([list(r["normalized"].values()) for r in rows[12:]])
    assert np.abs(u2.mean(0) - centre).max() < 4 * engine.STEP0
    struct = [space.names.index(n) for n in space.subset("structure")]
    u0 = space.normalize(space.default)
    assert np.abs(u2.mean(0)[struct] - centre[struct]).mean() < np.abs(u2.mean(0)[struct] - u0[struct]).mean()
    # stage 1 samples exactly as a structure run of the same seed
    engine.run_optimization(tmp_path / "s", config(strategy="structure", budget=12, seed=2), show_progress=False)
    assert [r["design"] for r in read_evaluations(tmp_path / "s")] == [r["design"] for r in rows[:12]]
    assert engine.cost_curve(rows)[0] == 1.0 and len(engine.cost_curve(rows)) == 24


@pytest.mark.parametrize("keep", [5, 12, 17])      # inside stage 1, at the boundary, inside stage 2
def test_staged_resume_matches_an_uninterrupted_run(tmp_path, fake_sim, keep):
    ref = tmp_path / "ref"
    engine.run_optimization(ref, config(strategy="staged", budget=24, seed=4, workers=1), show_progress=False)
    d = tmp_path / "cut"
    shutil.copytree(ref, d)
    (d / "summary.json").unlink()
    lines = (d / "evaluations.jsonl").read_bytes().splitlines(keepends=True)
    (d / "evaluations.jsonl").write_bytes(b"".join(lines[:keep]) + lines[keep][:30])   # killed mid-write
    assert len(read_evaluations(d)) == keep
    engine.run_optimization(d, resume=True, show_progress=False)
    a, b = check_store(d, 24), read_evaluations(ref)
    for k in ("design", "total", "stage", "batch", "ask_index"):
        assert [r[k] for r in a] == [r[k] for r in b], k


def test_staged_budget_below_the_boundary_and_bad_stage1(tmp_path, fake_sim):
    cfg = {**config(strategy="staged", budget=3), "stage1_budget": 5}
    s = engine.run_optimization(tmp_path / "short", cfg, show_progress=False)
    rows = check_store(tmp_path / "short", 3)
    assert s["stage1_budget"] == 5 and s["stages"] == [] and {r["stage"] for r in rows} == {1}
    engine.run_optimization(tmp_path / "short", resume=True, overrides={"budget": 7}, show_progress=False)
    rows = check_store(tmp_path / "short", 7)                       # the boundary stays at 5
    assert [r["stage"] for r in rows] == [1] * 5 + [2] * 2
    from codesign.errors import CodesignError
    with pytest.raises(CodesignError, match="stage1_budget"):
        engine.check_config({**config(strategy="staged"), "stage1_budget": 0})
    with pytest.raises(CodesignError, match="staged"):
        engine.check_config({**config(strategy="co"), "stage1_budget": 2})


def test_compare_five_seeds_prints_intervals(tmp_path, fake_sim, capsys):
    out = tmp_path / "cmp"
    assert cli.main(["compare", *FAST, "--budget", "6", "--seeds", "5", "--workers", "1", "--out", str(out),
                     "--strategies", "co,control,structure,staged", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "95% CI" in printed and "co vs staged" in printed and "smallest possible p here: 0.0625" in printed
    res = json.loads((out / "compare.json").read_text())
    assert res["seeds"] == [0, 1, 2, 3, 4] and set(res["paired"]) == {"co_vs_control", "co_vs_structure",
                                                                        "co_vs_staged"}
    for s, v in res["strategies"].items():
        assert len(v["final"]) == 5 and v["ci"][0] <= v["median_final_cost"] <= v["ci"][1], s
        assert all(len(c) == 6 for c in v["curves"].values())
    assert res["strategies"]["staged"]["stage1_budget"] == 3
    p = res["paired"]["co_vs_structure"]
    assert p["n"] == 5 and len(p["diffs"]) == 5
    assert (out / "compare.png").stat().st_size > 10_000


# -- the real fast setup -----------------------------------------------------------------------------
@pytest.mark.slow
def test_staged_on_the_simulation_and_resume(tmp_path):
    space = engine.get_setup(SPEC).space
    ref = tmp_path / "ref"
    engine.run_optimization(ref, config(strategy="staged", budget=6, seed=1), show_progress=False)
    rows = check_store(ref, 6)
    _check_staged(rows, space, 3, seed=1)
    d = tmp_path / "cut"
    shutil.copytree(ref, d)
    lines = (d / "evaluations.jsonl").read_bytes().splitlines(keepends=True)
    (d / "evaluations.jsonl").write_bytes(b"".join(lines[:2]) + lines[2][:40])        # killed in stage 1
    assert cli.main(["run", "--resume", str(d), "--quiet"]) == 0
    a = check_store(d, 6)
    assert [r["design"] for r in a] == [r["design"] for r in rows]
    assert [r["stage"] for r in a] == [r["stage"] for r in rows] and a[:2] == rows[:2]
    # the re-simulated totals: approx, so that this checks the replay (exact with the stand-in above)
    # and not whether a simulation repeats to the last bit (test_optimize's determinism tests do)
    assert [r["total"] for r in a] == pytest.approx([r["total"] for r in rows], rel=1e-3)


@pytest.mark.slow
def test_compare_writes_intervals_and_plot(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert cli.main(["compare", *FAST, "--budget", "2", "--seeds", "2", "--workers", "1", "--out", str(out),
                     "--strategies", "co,structure,staged", "--quiet"]) == 0
    assert "95% CI" in capsys.readouterr().out
    res = json.loads((out / "compare.json").read_text())
    for v in res["strategies"].values():
        assert len(v["final"]) == 2 and len(v["ci"]) == 2 and v["ci"][0] <= v["median_final_cost"] <= v["ci"][1]
    assert set(res["paired"]) == {"co_vs_structure", "co_vs_staged"}
    assert (out / "compare.png").stat().st_size > 10_000


def test_paired_change_in_units_and_percent_of_the_second():
    from codesign.analysis.statistics import paired_change
    c = paired_change([9.0, 22.0, 27.0], [10.0, 20.0, 30.0])
    assert c["n"] == 3 and c["diff"] == pytest.approx([-1.0, 2.0, -3.0]) and c["n_lower"] == 2
    assert c["pct"] == pytest.approx([-10.0, 10.0, -10.0]) and c["mean_pct"] == pytest.approx(-10.0 / 3)
    assert c["median_pct"] == pytest.approx(-10.0) and c["sd_pct"] == pytest.approx(np.std([-10, 10, -10], ddof=1))
    assert c["mean_diff"] == pytest.approx(-2.0 / 3) and c["min_attainable_p"] == pytest.approx(0.25)
    assert paired_change([1.0, 2.0], [0.0, 1.0])["pct"] is None      # no percentage of a zero
