"""studies/reflex_energy.py: the groups' metabolic powers add up to the walker's net rate (every
myolegs muscle is in a group), each group's positive fibre work bounds its net work, activations
lie in [0, 1], and a missing parameter file is a one-line error, exit 2."""
import json
import sys

import pytest

from conftest import ROOT, load_study

sys.path.insert(0, str(ROOT / "studies"))


def test_the_groups_add_up_to_the_walkers_rate(tmp_path):
    mod = load_study("reflex_energy")
    out = tmp_path / "e"
    assert mod.main(["--trials", "1", "--seconds", "3", "--warmup", "1", "--workers", "1", "--out", str(out)]) == 0
    r = json.loads((out / "summary.json").read_text())
    assert r["walked"] == 1
    groups = r["groups"]
    assert set(groups) == {"HAB", "HAD", "HFL", "GLU", "HAM", "RF", "VAS", "BFSH", "GAS", "SOL", "TA"}
    total = sum(g["metabolic_w"] for g in groups.values())
    assert r["body_mass_kg"] == pytest.approx(75.0, abs=0.5)     # myolegs
    assert total / r["body_mass_kg"] == pytest.approx(r["net_w_kg"], rel=0.02)
    for g in groups.values():
        assert g["positive_work_w"] >= g["net_work_w"] - 1e-9
        assert 0.0 <= g["stance_act"] <= 1.0 and 0.0 <= g["swing_act"] <= 1.0
    assert 0.4 < r["stance_share"] < 0.8
    assert (out / "energy_by_group.png").stat().st_size > 0


def test_a_missing_parameter_file_is_one_line_exit_2(tmp_path, capsys):
    mod = load_study("reflex_energy")
    assert mod.main(["--params", str(tmp_path / "none.json"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no such file" in err
