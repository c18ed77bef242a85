"""Optimization engine, store, resume, Dask and the run/compare CLI on the fast setup
(myolegs + openexo + straps, support controller, 0.3 s episodes, one reference)."""
import dataclasses
import json
import math

import numpy as np
import pytest

from codesign import cli
from codesign.errors import CodesignError
from codesign.optimize.engine import run_optimization
from codesign.optimize.evaluate import evaluate
from codesign.sim.spec import SetupSpec
from codesign.optimize.store import read_evaluations
from conftest import refused, run_cli, run_cli_killed_at

SPEC = dataclasses.asdict(SetupSpec(human="myolegs", device="openexo", interface="straps", task="walk",
                                    human_controller="support", task_options={"trials": 1}))
FAST = ["--human", "myolegs", "--human-controller", "support", "--trials", "1", "--duration", "0.3", "--warmup", "0"]


def config(strategy="co", budget=4, workers=1, seed=0, scheduler=None):
    return {"spec": SPEC, "strategy": strategy, "budget": budget, "workers": workers, "scheduler": scheduler,
            "seed": seed, "episode": {"duration": 0.3, "warmup": 0.0, "t0": None}, "objective": "human_centric",
            "objective_options": {}}


def rows_of(d):
    return read_evaluations(d)


def check_store(d, budget):
    rows = rows_of(d)
    assert len(rows) == budget
    assert [r["id"] for r in rows] == list(range(budget))
    keys = {tuple(np.round(list(r["normalized"].values()), 12)) for r in rows}
    assert len(keys) == budget, "a design vector was evaluated twice"
    for r in rows:
        assert set(r) >= {"design", "normalized", "terms", "total", "status", "reason", "wall_s", "worker",
                          "seed", "code_version"}
        assert math.isfinite(r["total"])
    return rows


@pytest.mark.slow
def test_evaluate_never_raises():
    ok = evaluate(SPEC, {}, {"duration": 0.3})
    costs = {"C_kinematic", "C_effort", "C_interaction", "C_support", "C_metabolic"}
    assert ok["status"] == "ok" and costs <= set(ok["terms"])
    assert {k for k in ok["terms"] if k not in costs} == {"aid_force_rms_bw", "aid_forward_mean_bw", "aid_power_mean_w",
                                                          "aid_power_positive_mean_w", "aid_positive_work_per_cycle_j"}
    assert all(ok["terms"][k] > 0 for k in costs) and ":" in ok["worker"]
    bad = evaluate(SPEC, {"no_such_dim": 1.0}, {"duration": 0.3})
    assert bad["status"] == "error" and "no_such_dim" in bad["reason"] and "\n" not in bad["reason"]


@pytest.mark.slow
def test_run_store_and_determinism(tmp_path):
    a = run_optimization(tmp_path / "a", config(budget=5, seed=3), show_progress=False)
    b = run_optimization(tmp_path / "b", config(budget=5, seed=3), show_progress=False)
    ra, rb = check_store(tmp_path / "a", 5), check_store(tmp_path / "b", 5)
    assert [r["total"] for r in ra] == [r["total"] for r in rb]
    assert ra[0]["total"] == pytest.approx(4.0)            # the default design normalizes to sum(w): 4 terms
    assert a["n_evaluations"] == 5 and a["best_cost"] == b["best_cost"]
    assert a["best_cost"] == min(r["total"] for r in ra) and a["default_cost"] == ra[0]["total"]
    assert a["best_id"] == min(ra, key=lambda r: r["total"])["id"]
    best = json.loads((tmp_path / "a" / "best.json").read_text())
    assert set(best["design"]) == set(ra[0]["design"]) and {"value", "unit"} <= set(best["design"]["hip_Kpr"])
    run_cfg = json.loads((tmp_path / "a" / "run.json").read_text())
    assert run_cfg["budget"] == 5 and run_cfg["strategy"] == "co"


@pytest.mark.slow
def test_strategies_freeze_other_dims(tmp_path):
    run_optimization(tmp_path / "s", config(strategy="structure", budget=3), show_progress=False)
    rows = rows_of(tmp_path / "s")
    d = rows[0]["design"]
    for r in rows[1:]:
        assert all(r["design"][k] == d[k] for k in d if k.startswith(("hip_K", "ankle_K", "elbow_K")))
        assert any(r["design"][k] != d[k] for k in d if not k.startswith(("hip_K", "ankle_K", "elbow_K")))


@pytest.mark.slow
def test_resume_after_kill(tmp_path, capsys):
    d = tmp_path / "run"
    assert cli.main(["run", *FAST, "--budget", "4", "--workers", "1", "--seed", "1", "--out", str(d), "--quiet"]) == 0
    store = d / "evaluations.jsonl"
    data = store.read_bytes()
    last = data.rstrip(b"\n").rfind(b"\n") + 1
    store.write_bytes(data[:last + 40])                 # kill -9 mid-write: a partial last line
    assert len(rows_of(d)) == 3
    assert cli.main(["run", "--resume", str(d), "--budget", "6", "--quiet"]) == 0
    rows = check_store(d, 6)
    assert json.loads((d / "summary.json").read_text())["n_evaluations"] == 6
    # the replayed optimizer continues exactly as an uninterrupted run would
    assert json.loads((d / "run.json").read_text())["spec"] == SPEC
    run_optimization(tmp_path / "ref", config(budget=6, seed=1), show_progress=False)
    assert [r["total"] for r in rows] == [r["total"] for r in rows_of(tmp_path / "ref")]
    # resuming a finished run does nothing more
    assert cli.main(["run", "--resume", str(d), "--quiet"]) == 0
    assert len(rows_of(d)) == 6


@pytest.mark.slow
def test_dask_cluster(tmp_path):
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        s = run_optimization(tmp_path / "dask", config(budget=4, workers=None, scheduler=cluster.scheduler_address),
                             show_progress=False)
    rows = check_store(tmp_path / "dask", 4)
    assert s["workers"] == 2 and all(r["status"] == "ok" for r in rows)


@pytest.mark.slow
def test_compare(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert cli.main(["compare", *FAST, "--budget", "2", "--seeds", "1", "--workers", "1", "--out", str(out),
                     "--quiet"]) == 0
    res = json.loads((out / "compare.json").read_text())
    assert set(res["strategies"]) == {"co", "control", "structure"}
    for v in res["strategies"].values():
        assert len(v["curves"]["seed0"]) == 2 and v["curves"]["seed0"][0] == pytest.approx(1.0)
        assert v["median_final_cost"] <= 1.0
    for s in ("co", "control", "structure"):
        assert len(rows_of(out / f"{s}_seed0")) == 2


@pytest.mark.slow
def test_bad_inputs(tmp_path, capsys):
    good = tmp_path / "good"
    assert cli.main(["run", *FAST, "--budget", "2", "--workers", "1", "--out", str(good), "--quiet"]) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in good.iterdir()}
    assert "strategy" in refused(capsys, "run", *FAST, "--strategy", "nope", "--out", str(tmp_path / "x"))
    assert "budget" in refused(capsys, "run", *FAST, "--budget", "0", "--out", str(tmp_path / "x"))
    assert "budget" in refused(capsys, "run", *FAST, "--budget", "-3", "--out", str(tmp_path / "x"))
    assert "budget" in refused(capsys, "run", "--resume", str(good), "--budget", "0")
    assert "scheduler" in refused(capsys, "run", *FAST, "--budget", "2", "--scheduler", "tcp://127.0.0.1:9",
                               "--out", str(tmp_path / "x"))
    assert "run.json" in refused(capsys, "run", "--resume", str(tmp_path))
    assert "already holds a run" in refused(capsys, "run", *FAST, "--budget", "2", "--out", str(good))
    assert "strategy" in refused(capsys, "compare", *FAST, "--strategies", "co,bad", "--out", str(tmp_path / "c"))
    assert not (tmp_path / "x").exists() and not (tmp_path / "c").exists()
    assert {p.name: p.read_bytes() for p in good.iterdir()} == before


@pytest.mark.slow
def test_cli_exit_code():
    proc = run_cli("run", "--strategy", "nope", "--out", "/nonexistent/x", check=False, timeout=120)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "unknown strategy 'nope'" in proc.stderr


def test_objective_normalization_and_penalty():
    from codesign import registry
    from codesign.optimize.engine import _total
    obj = registry.create("objectives", "human_centric", weights=(1.0, 2.0, 0.5))
    base = {"C_kinematic": 0.2, "C_effort": 100.0, "C_interaction": 50.0}
    assert obj.total(base, base) == pytest.approx(3.5)
    assert obj.total({**base, "C_effort": 50.0}, base) == pytest.approx(2.5)
    assert obj.total({**base, "C_interaction": float("nan")}, base) == pytest.approx(3.0)   # no straps
    early, late = obj.penalty(0.1), obj.penalty(0.9)
    assert math.isfinite(early) and early > late > 3.5 * 5
    fell = {"status": "fell", "terms": base, "survived": 0.5, "reason": "fell at t=0.1 s"}
    assert _total(obj, fell, base) == pytest.approx(obj.penalty(0.5))
    assert _total(obj, {"status": "error", "terms": {}, "survived": 0.0}, base) == pytest.approx(obj.penalty(0.0))
    with pytest.raises(Exception, match="weights"):
        registry.create("objectives", "human_centric", weights=(1.0, 2.0))


@pytest.mark.slow
def test_kill_9_then_resume_budget_24(tmp_path):
    """The acceptance scenario for real: a 2-worker run of budget 24 is SIGKILLed once it has at
    least 8 finished evaluations; --resume ends with exactly 24 distinct evaluations."""
    d = tmp_path / "run"
    done = run_cli_killed_at(d, 8, "run", *FAST, "--budget", "24", "--workers", "2", "--out", d, "--quiet",
                             timeout=240)
    assert 8 <= done < 24
    run_cli("run", "--resume", d, "--quiet")
    resumed = check_store(d, 24)
    # Against the same run uninterrupted: every evaluation stored before the kill is one the
    # uninterrupted run makes too (same ask, same cost).  After the resume the two part: the asks in
    # flight at the kill are lost and the fresh optimizer, told the stored rows in ask order, draws
    # anew, so the remaining evaluations differ (a measured nondeterminism of resuming a 2-worker
    # run; a 1-worker run resumes exactly, test_resume_after_kill).
    ref = tmp_path / "ref"
    run_cli("run", *FAST, "--budget", "24", "--workers", "2", "--out", ref, "--quiet", timeout=240)
    straight = {(r["ask_index"], round(r["total"], 12)) for r in check_store(ref, 24)}
    before = {(r["ask_index"], round(r["total"], 12)) for r in resumed if r["id"] < done}
    assert before <= straight, before - straight


def test_cma_starts_at_the_default_design():
    """The search starts around the default design (gains at 0.2 of their ranges), not the box centre."""
    from codesign.optimize.engine import _make_optimizer
    init = np.array([0.2, 0.2, 0.5, 0.8])
    opt = _make_optimizer(len(init), seed=0, workers=1, init=init)
    asks = np.array([opt.ask().value for _ in range(30)])
    assert np.all(np.abs(asks.mean(0) - init) < 0.08), asks.mean(0)
    assert np.all((asks >= 0.0) & (asks <= 1.0))


def test_cma_step_is_the_same_for_every_strategy_size():
    """co (21 dims), control (12) and structure (9) start with the same per-coordinate step, STEP0 of
    each range (nevergrad halves its own for >= 18 bounded dims; optimize._cma_scale undoes that)."""
    from codesign.optimize.engine import STEP0, _make_optimizer
    for k in (9, 12, 21):
        opt = _make_optimizer(k, seed=1, workers=1, init=np.full(k, 0.5))
        asks = np.array([opt.ask().value for _ in range(80)])
        assert asks.std(0).mean() == pytest.approx(STEP0, rel=0.2), (k, asks.std(0).mean())


def test_per_coordinate_step_multipliers():
    """``stds`` (a joint run's ``device_step0``) widens the first generation's step on its coordinates
    only: the device's few profile parameters step further than the human's many gains."""
    from codesign.optimize.engine import _make_optimizer
    opt = _make_optimizer(6, seed=2, workers=1, init=np.full(6, 0.5), step0=0.01, stds=[1, 1, 1, 1, 8, 8])
    sd = np.array([opt.ask().value for _ in range(120)]).std(0)
    assert sd[:4].mean() == pytest.approx(0.01, rel=0.25) and sd[4:].mean() == pytest.approx(0.08, rel=0.25), sd


def test_run_config_typed_round_trip_and_one_line_errors():
    """run.json reads into RunConfig and writes back unchanged (fixed entries kept); bad entries are
    one-line errors from the one check."""
    from codesign.optimize.config import DEFAULT_BUDGET, RunConfig
    stored = {"spec": {"human": "myolegs"}, "strategy": "staged", "budget": 24, "workers": 2, "scheduler": None,
              "seed": 3, "episode": {"duration": 1.0, "cycles": None, "warmup": 0.25, "t0": 0.0, "trials": 2},
              "objective": "human_centric", "objective_options": {"metabolic_weight": 1}, "stage1_budget": 12,
              "code_version": "x", "design_names": ["a"], "optimized": ["a"]}
    rc = RunConfig.from_dict(stored)
    assert rc.episode.warmup == 0.25 and rc.stage1_budget == 12 and rc.fixed["code_version"] == "x"
    assert rc.to_dict() == stored
    assert RunConfig(spec={}).budget == DEFAULT_BUDGET
    for bad, msg in (({"budget": 0}, "--budget"), ({"strategy": "nope"}, "unknown strategy"),
                     ({"episode": {"duration": -1}}, "duration"), ({"episode": {"warmup": -1}}, "--warmup"),
                     ({"episode": {"speed": 1}}, "unknown episode entry"), ({"step0": 0.9}, "step0"),
                     ({"strategy": "co", "stage1_budget": 3}, "staged strategy only"),
                     ({"workers": 0}, "--workers"), ({"popsize": 2}, "--popsize"), ({"popsize": 8.5}, "--popsize"),
                     ({"device_step0": 0.1}, "joint strategies only"),
                     ({"strategy": "joint", "stage1_budget": None, "device_step0": 0.7}, "--device-step")):
        with pytest.raises(CodesignError, match=msg):
            RunConfig.from_dict({**stored, **bad})
    assert RunConfig.from_dict({**stored, "popsize": 24}).to_dict()["popsize"] == 24


def test_popsize_sets_cma_candidates_per_generation():
    """``popsize`` reaches CMA: 24 candidates per generation instead of nevergrad's 4 + 3 ln(k)."""
    from codesign.optimize.engine import _make_optimizer
    for popsize, expect in ((None, 4 + int(3 * np.log(59))), (24, 24)):
        opt = _make_optimizer(59, 0, 2, init=np.full(59, 0.5), step0=0.05, popsize=popsize)
        opt.tell(opt.ask(), 1.0)
        assert opt.es.popsize == expect


def test_cma_diagonal_makes_a_separable_search_and_is_stored():
    """``cma_diagonal`` reaches pycma (a diagonal covariance: its off-diagonal terms stay zero as it
    learns) and survives the run configuration's round trip; left out, the covariance is full."""
    from codesign.optimize.config import RunConfig
    from codesign.optimize.engine import _make_optimizer
    rng = np.random.default_rng(0)
    for diagonal in (False, True):
        opt = _make_optimizer(12, 0, 1, init=np.full(12, 0.5), step0=0.05, popsize=8, diagonal=diagonal)
        for _ in range(6):   # generations on a rotated (non-separable) quadratic
            xs = [opt.ask() for _ in range(8)]
            for x in xs:
                v = np.asarray(x.value) - 0.5
                opt.tell(x, float(v @ v + 3 * v[0] * v[1]) + 1e-3 * rng.random())
        C = np.asarray(opt.es.C)
        off = np.abs(C - np.diag(np.diag(C))).max() if C.ndim == 2 else 0.0
        assert (off == 0.0) == diagonal, (diagonal, off)
    stored = RunConfig.from_dict({"spec": {"human": "myolegs"}, "cma_diagonal": True}).to_dict()
    assert stored["cma_diagonal"] is True
    assert "cma_diagonal" not in RunConfig.from_dict({"spec": {"human": "myolegs"}}).to_dict()
    with pytest.raises(CodesignError, match="cma_diagonal"):
        RunConfig.from_dict({"spec": {"human": "myolegs"}, "cma_diagonal": "yes"})


def test_summed_terms_add_up_over_trials_and_grade_a_longer_walk_better():
    """An objective's ``summed_terms`` (the gait cost's distance) add up over an evaluation's
    trials; the others are averaged.  So a candidate that walks its first trial through and falls
    early in the second is credited with both trials' metres, and beats one that falls in the first."""
    from codesign.optimize.evaluate import _mean_terms
    from codesign_objectives.gait import Gait
    per = [{"distance_m": 10.0, "CoT": 4.0}, {"distance_m": 2.0, "CoT": 6.0}]
    assert _mean_terms(per, Gait.summed_terms) == {"distance_m": 12.0, "CoT": 5.0}
    assert _mean_terms(per) == {"distance_m": 6.0, "CoT": 5.0}
    g = Gait()
    through_then_fell = g.failure_total(_mean_terms(per, Gait.summed_terms), 12.0 / 17.0)
    fell_in_first = g.failure_total({"distance_m": 9.0}, 7.0 / 17.0)
    assert through_then_fell < fell_in_first


def test_a_fall_pays_the_walks_posture_terms_and_stays_above_any_walk():
    """Two fallers that walked as far: the one that leaned on its joint limits (and shook its head
    more) costs more, by the walking total's own weights; both stay above a walk's total."""
    from codesign_objectives.gait import Gait
    g = Gait()
    light = {"distance_m": 8.0, "limit_torque": 0.2, "head_acc": 1.5}
    heavy = {"distance_m": 8.0, "limit_torque": 2.6, "head_acc": 14.6}
    assert g.failure_total(heavy, 0.3) - g.failure_total(light, 0.3) == pytest.approx(
        10 * (2.6 - 0.2) + 0.5 * (13.6 - 0.5))
    assert g.failure_total({"distance_m": 8.0}, 0.3) == g.failure_total({"distance_m": 8.0, "limit_torque": float("nan")}, 0.3)
    walk = {"CoT": 40.0, "speed_violation": 0.5, "limit_torque": 3.0, "head_acc": 20.0}
    assert g.failure_total({"distance_m": 1e3, "limit_torque": 0.0, "head_acc": 0.0}, 1.0) > g.total(walk)


def test_all_trials_walks_every_trial_after_a_fall():
    """By default an evaluation stops at its first fall; with ``all_trials`` every trial is walked,
    so the time survived and the distance (a summed term) cover them all, and the status still says
    it fell (with the first failing trial's reason)."""
    spec = dataclasses.asdict(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                                        human_controller_options={"params": "start"}, task_options={"trials": 2}))
    ep = {"duration": 2.0, "warmup": 0.0, "trials": 2, "objective": "gait", "record_every": 10}
    first = evaluate(spec, {}, ep)
    every = evaluate(spec, {}, {**ep, "all_trials": True})
    assert first["status"] == every["status"] == "fell"
    assert first["reason"].startswith("trial 0:") and every["reason"].startswith("trial 0:")
    assert first["survived"] < 0.5 and every["survived"] > first["survived"] + 0.2
    assert every["terms"]["distance_m"] > first["terms"]["distance_m"]


def test_a_fall_pays_its_cost_of_transport_with_fall_pays_effort():
    """With ``fall_pays`` "effort" a fall also pays the cost of transport of what it walked: of two
    fallers that walked as far on the same posture terms, the costlier gait costs more, by its CoT;
    the default leaves the CoT out; an unknown value is a one-line error."""
    from codesign_objectives.gait import Gait
    cheap = {"distance_m": 8.0, "limit_torque": 0.5, "head_acc": 2.0, "CoT": 5.0}
    dear = {**cheap, "CoT": 40.0}
    g = Gait(fall_pays="effort")
    assert g.failure_total(dear, 0.3) - g.failure_total(cheap, 0.3) == pytest.approx(35.0)
    assert Gait().failure_total(dear, 0.3) == Gait().failure_total(cheap, 0.3)
    assert g.failure_total(cheap, 0.3) > g.total({"CoT": 40.0, "speed_violation": 0.5, "limit_torque": 3.0,
                                                   "head_acc": 20.0})
    with pytest.raises(CodesignError, match="fall_pays"):
        Gait(fall_pays="everything")


def test_a_falls_distance_credit_is_capped_at_the_speed_bands_top():
    """Two fallers that covered 8 m: the one that did it at 2.0 m/s (a forward fall) is credited as if
    at 1.4 m/s, the band's top, so it costs more than one at 1.2 m/s; cap_credit false credits both."""
    from codesign_objectives.gait import Gait
    fast, paced = {"distance_m": 8.0, "speed": 2.0}, {"distance_m": 8.0, "speed": 1.2}
    g = Gait()
    assert g.failure_total(fast, 0.3) - g.failure_total(paced, 0.3) == pytest.approx(10 * 8.0 * (1 - 1.4 / 2.0))
    assert Gait(cap_credit=False).failure_total(fast, 0.3) == Gait(cap_credit=False).failure_total(paced, 0.3)


def test_repeats_walk_each_trial_again_from_perturbed_starts():
    """``repeats`` walks each trial again with ``start_noise`` on the start's joint speeds, the same
    draws for every candidate: deterministic, a different start from the first walk, and noise 0
    repeats the first walk exactly (its terms unchanged)."""
    from codesign.optimize.config import EpisodeConfig
    from codesign.sim.jobs import Job, run_job
    spec = SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex", task_options={"trials": 1})
    first = [run_job(spec, Job(duration=0.05, record_every=1, start_noise=s, noise_seed=1))[0]["human_qd"][0]
             for s in (0.0, 0.01, 0.01)]
    assert not np.allclose(first[0], first[1]) and np.array_equal(first[1], first[2])
    ep = {"duration": 0.2, "warmup": 0.0, "t0": 0.0, "trials": 1, "objective": "gait"}
    sd = dataclasses.asdict(spec)
    one = evaluate(sd, {}, ep)
    again = evaluate(sd, {}, {**ep, "repeats": 2, "start_noise": 0.0})
    assert one["status"] == again["status"] == "ok"
    assert again["terms"]["CoT"] == pytest.approx(one["terms"]["CoT"], rel=1e-12)
    noisy = [evaluate(sd, {}, {**ep, "repeats": 2, "start_noise": 0.05})["terms"]["CoT"] for _ in range(2)]
    assert noisy[0] == noisy[1] != one["terms"]["CoT"]
    for bad, msg in (({"repeats": 0}, "--repeats"), ({"start_noise": -1.0}, "--start-noise")):
        with pytest.raises(CodesignError, match=msg):
            EpisodeConfig(**bad).check()


def test_fresh_starts_draw_new_perturbations_for_each_generation_and_the_same_within_one():
    """``fresh_starts``: every walk perturbed, the draws the same for two candidates of one
    generation and new for the next; in a run the engine names each ask's generation (CMA's
    population of 4: asks 0-3 are generation 1, 4-7 generation 2; the start design generation 0),
    so the fit is graded on new starts as it goes; without ``start_noise`` it is a one-line error."""
    from codesign.optimize.config import EpisodeConfig
    from codesign.optimize import engine
    spec = SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex", task_options={"trials": 1})
    sd = dataclasses.asdict(spec)
    ep = {"duration": 0.2, "warmup": 0.0, "t0": 0.0, "trials": 1, "objective": "gait", "repeats": 1,
          "start_noise": 0.05, "fresh_starts": True}
    cot = {g: evaluate(sd, {}, {**ep, "generation": g})["terms"]["CoT"] for g in (1, 1, 2)}
    fixed = evaluate(sd, {}, {**ep, "fresh_starts": False})["terms"]["CoT"]       # repeat 1 alone: no noise
    assert len({cot[1], cot[2], fixed}) == 3
    assert evaluate(sd, {}, {**ep, "generation": 1})["terms"]["CoT"] == cot[1]
    with pytest.raises(CodesignError, match="--fresh-starts"):
        EpisodeConfig(fresh_starts=True).check()
    seen = []

    class Pool:
        def submit(self, fn, s, design, episode):
            seen.append(episode.get("generation"))
            raise RuntimeError("not run")

    run = engine._Search.__new__(engine._Search)
    run.episode, run.cfg, run.opt, run.workers, run.stage_no, run.bodies = ep, {"popsize": 4}, None, 1, 0, [sd]
    run.executor = Pool()
    for ask in (None, 0, 3, 4, 9):
        with pytest.raises(RuntimeError):
            run._submit({}, ask)
    assert seen == [0, 1, 1, 2, 3]


def test_push_train_is_one_push_per_window_along_the_walk_and_seeded():
    """``push_train``: one push per ``every_s`` window from ``start_s``, inside its window, +-F N along
    the horizontal walking direction; the same for one seed (a fit's common random numbers), new for
    another, and both signs drawn."""
    from codesign.sim.jobs import push_train
    fwd = (0.0, -1.0, 0.1)                       # myolegs walks along -y; the vertical part is dropped
    train = push_train(100.0, 0.2, 4.0, 1.5, 30.5, fwd, seed=7)
    assert len(train) == 7
    for k, p in enumerate(train):
        assert 1.5 + 4.0 * k <= p.start <= 1.5 + 4.0 * (k + 1) - 0.2 and p.duration == 0.2
        assert p.segment == "pelvis" and p.force[0] == 0.0 and p.force[2] == 0.0
        assert abs(p.force[1]) == pytest.approx(100.0)
    assert push_train(100.0, 0.2, 4.0, 1.5, 30.5, fwd, seed=7) == train
    assert push_train(100.0, 0.2, 4.0, 1.5, 30.5, fwd, seed=8) != train
    signs = {np.sign(p.force[1]) for s in range(5) for p in push_train(100.0, 0.2, 4.0, 1.5, 30.5, fwd, seed=s)}
    assert signs == {-1.0, 1.0}


def test_fit_pushes_reach_every_walk_and_change_its_terms(monkeypatch):
    """An episode's ``pushes`` push every walk of an evaluation (seeded as its start noise) and
    change what it walks; bad values are one-line errors, kept in run.json's round trip."""
    from codesign.optimize import evaluate as ev
    from codesign.optimize.config import EpisodeConfig, RunConfig
    spec = dataclasses.asdict(SetupSpec(human="myolegs", device=None, task="walk", human_controller="reflex",
                                        task_options={"trials": 1}))
    ep = {"duration": 1.5, "warmup": 0.0, "t0": 0.0, "trials": 1, "objective": "gait", "repeats": 2,
          "start_noise": 0.01, "all_trials": True}
    seen, real = [], ev.run_job
    monkeypatch.setattr(ev, "run_job", lambda s, job: (seen.append(job.pushes), real(s, job))[1])
    pushes = {"force_n": 400.0, "duration_s": 0.2, "every_s": 0.25}
    pushed = ev.evaluate(spec, {}, {**ep, "pushes": pushes})
    assert len(seen) == 2 and all(len(t) == 2 for t in seen) and seen[0] != seen[1]
    plain = ev.evaluate(spec, {}, ep)
    assert seen[2:] == [(), ()]
    assert pushed["terms"]["speed"] != pytest.approx(plain["terms"]["speed"], rel=1e-6)
    for bad, msg in (({**pushes, "force_n": 0.0}, "--pushes"), ({**pushes, "duration_s": 2.0}, "--push-duration"),
                     ({**pushes, "every_s": 0.1}, "--push-every"), ({"force_n": 100.0}, "pushes")):
        with pytest.raises(CodesignError, match=msg):
            EpisodeConfig(pushes=bad).check()
    cfg = RunConfig.from_dict({"spec": spec, "strategy": "human", "episode": {"duration": 1.0, "pushes": pushes}})
    assert RunConfig.from_dict(cfg.to_dict()).episode.pushes == pushes
    assert "pushes" not in RunConfig.from_dict({"spec": spec, "strategy": "human"}).to_dict()["episode"]


def test_fit_human_push_flags_are_checked(capsys, tmp_path):
    assert "--pushes" in refused(capsys, "fit-human", "--pushes", "-5", "--out", str(tmp_path / "a"))
    assert "--pushes only" in refused(capsys, "fit-human", "--push-every", "3", "--out", str(tmp_path / "b"))
    assert "--push-every" in refused(capsys, "fit-human", "--pushes", "100", "--push-every", "0.1",
                                     "--out", str(tmp_path / "c"))


def test_every_joint_strategy_stands_for_a_device_strategy():
    """The report labels a joint fit by the device strategy it splits the design as (runfiles.JOINT_AS)."""
    from codesign.optimize.strategies import JOINT, STRATEGIES
    from codesign.runfiles import JOINT_AS
    assert set(JOINT_AS) == set(JOINT) and set(JOINT_AS.values()) <= set(STRATEGIES)


def test_compare_runs_summarizes_existing_runs_and_labels_joint_fits(tmp_path, capsys):
    """``compare --runs DIR`` runs nothing: it reads DIR's <strategy>_seed<k> runs (a study's joint
    fits count as the strategy they split the design as), over the evaluations every run has."""
    d = tmp_path / "study"
    for strategy, name, totals in (("joint", "co", [(2.0, 1.5, 1.0), (2.0, 1.9, 1.2)]),
                                   ("joint_control", "control", [(2.0, 1.8, 1.8, 1.0), (2.0, 2.0, 1.6)])):
        for k, tot in enumerate(totals):
            run = d / f"{name}_seed{k}"
            run.mkdir(parents=True)
            (run / "run.json").write_text(json.dumps({"spec": {}, "strategy": strategy}))
            (run / "evaluations.jsonl").write_text("".join(json.dumps({"id": i, "total": t, "status": "ok"}) + "\n"
                                                           for i, t in enumerate(tot)))
    out = tmp_path / "cmp"
    assert cli.main(["compare", "--runs", str(d), "--out", str(out)]) == 0
    res = json.loads((out / "compare.json").read_text())
    assert res["budget"] == 3 and set(res["strategies"]) == {"co", "control"}
    assert res["strategies"]["co"]["curves"]["seed0"] == pytest.approx([1.0, 0.75, 0.5])
    assert res["strategies"]["control"]["final"] == pytest.approx([0.9, 0.8])
    assert (out / "compare.png").stat().st_size > 10_000
    assert "no <strategy>_seed<k>" in refused(capsys, "compare", "--runs", str(tmp_path / "cmp"), "--out", str(out))
