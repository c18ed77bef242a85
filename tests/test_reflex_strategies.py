"""studies/reflex_strategies.py: bad input is one line, seeds pair only where both walked, the walker's
own free parameters are searched, and (slow) a tiny comparison runs end to end."""
import json
import math

import pytest

from conftest import load_study


def _study():
    return load_study("reflex_strategies")


def test_bad_input_is_a_one_line_error(tmp_path, capsys):
    mod = _study()
    init = tmp_path / "w.json"
    init.write_text("{}")
    for argv, words in ((["--strategies", "co,nope"], "--strategies"), (["--strategies", "co,co"], "each once"),
                        (["--seeds", "0"], "--seeds >= 1"), (["--budget", "3"], "--budget >= --popsize"),
                        (["--init", str(tmp_path / "none.json")], "no such file"),
                        (["--human-options", "[1]"], "--human-options"), (["--objective-options", "{"], "--objective-options")):
        full = ["--init", str(init), "--out", str(tmp_path / "x"), *argv]
        assert mod.main(full) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)


def test_seeds_pair_only_where_both_walked():
    mod = _study()
    nan = math.nan
    out = mod.paired_by_seed({"co": [1.0, 2.0, nan, 4.0], "control": [2.0, nan, 3.0, 5.0], "structure": [0.5, 1.5, 2.5, 3.5]})
    assert out["paired"]["co_vs_control"]["n"] == 2 and out["paired"]["co_vs_control"]["diffs"] == [-1.0, -1.0]
    assert out["paired"]["co_vs_structure"]["n"] == 3 and out["paired"]["co_vs_structure"]["n_a_better"] == 0
    assert out["strategies"]["control"]["n"] == 3


def test_instances_claim_runs_one_at_a_time(tmp_path):
    """A run held by a live process is not claimed; a dead holder's lock is taken over."""
    import os
    import subprocess
    import sys
    mod = _study()
    run = tmp_path / "co_seed0"
    assert mod._lock(run) and mod._lock(run)                     # this process holds it (again)
    (run / "study.lock").unlink()
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (run / "study.lock").write_text(str(other.pid))
        assert not mod._lock(run)                                  # a live holder
    finally:
        other.kill()
        other.wait()
    assert mod._lock(run) and (run / "study.lock").read_text() == str(os.getpid())   # the dead one's


def test_the_walkers_own_free_parameters_are_searched(tmp_path):
    mod = _study()
    from codesign_reflex.controller import SHIPPED
    f = tmp_path / "w.json"
    doc = json.loads(SHIPPED.read_text())
    doc["provenance"] = {"command": 'codesign fit-human --human-controller-options {"free": ["alpha0", "c_v"]} --budget 3'}
    f.write_text(json.dumps(doc))
    assert mod.free_of(str(f)) == ["alpha0", "c_v"]
    doc["provenance"] = {"command": "codesign fit-human --budget 3"}
    f.write_text(json.dumps(doc))
    assert mod.free_of(str(f)) == list(doc["parameters"])
    doc["provenance"] = {"command": "codesign fit-human --budget 3", "free": ["c_d"]}
    f.write_text(json.dumps(doc))
    assert mod.free_of(str(f)) == ["c_d"]


@pytest.mark.slow
def test_a_tiny_comparison_runs_and_co_searches_what_the_others_split(tmp_path):
    mod = _study()
    from pathlib import Path
    # the walker re-fitted wearing OpenExo (the shipped one falls within seconds wearing it)
    SHIPPED = Path(__file__).resolve().parents[1] / "bench" / "results" / "reflex_refit_X0_g40_params.json"
    out = tmp_path / "s"
    assert mod.main(["--init", str(SHIPPED), "--seeds", "1", "--budget", "5", "--popsize", "4", "--duration", "0.3",
                     "--heldout-trials", "2", "--heldout-seconds", "0.5", "--workers", "1", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    optimized = {lab: set(json.loads((out / f"{lab}_seed0" / "run.json").read_text())["optimized"]) for lab in s["runs"]}
    assert optimized["control"] | optimized["structure"] == optimized["co"]
    assert "torque_Nm_kg" in optimized["control"] and "torque_Nm_kg" not in optimized["structure"]
    assert "shank_cuff_distance" in optimized["structure"] and "alpha0" in optimized["structure"]
    assert set(s["paired"]["cot_j_kg_m_mean"]["paired"]) == {"co_vs_control", "co_vs_structure"}
    # a finished run is reused, not re-fitted, and its held-out walks with it
    before = (out / "co_seed0" / "evaluations.jsonl").read_text()
    kept = json.loads((out / "co_seed0" / "heldout.json").read_text())
    assert kept["key"] == {"evaluations": 5, "trials": 2, "seconds": 0.5}
    assert mod.main(["--init", str(SHIPPED), "--seeds", "1", "--budget", "5", "--popsize", "4", "--duration", "0.3",
                     "--heldout-trials", "2", "--heldout-seconds", "0.5", "--workers", "1", "--strategies", "co",
                     "--out", str(out)]) == 0
    assert (out / "co_seed0" / "evaluations.jsonl").read_text() == before
    again = json.loads((out / "summary.json").read_text())["runs"]["co"][0]
    assert again["heldout"] == s["runs"]["co"][0]["heldout"]


def test_the_body_and_the_objective_options_reach_every_fit():
    """--human-options (the body) and --objective-options (over fall_pays effort, w_cycle 0) are the
    fit's, so a study on another body or with the interaction priced fits on them."""
    import argparse
    mod = _study()
    args = argparse.Namespace(human="myolegs", human_options={"height_m": 1.55, "mass_kg": 50.0}, device="openexo",
                              device_controller="zhang_collins", device_step=0.1, init="w.json", budget=161,
                              duration=8.0, step=0.01, trials=2, popsize=16, objective_options={"w_interaction": 10})
    cmd = mod.fit_command(args, "all", 0, mod.Path("out"), ["alpha0"])
    assert json.loads(cmd[cmd.index("--human-options") + 1]) == {"height_m": 1.55, "mass_kg": 50.0}
    assert json.loads(cmd[cmd.index("--objective-options") + 1]) == {"fall_pays": "effort", "w_cycle": 0,
                                                                      "w_interaction": 10}
