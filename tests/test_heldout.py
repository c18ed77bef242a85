"""Paired held-out comparisons: fallen trials left out of pairs, percentages per trial."""
import pytest

from codesign.runners.heldout import compare_conditions


def rows(values, fell=()):
    return [{"C_metabolic": v, "fell": i in fell} for i, v in enumerate(values)]


def test_pairs_skip_trials_either_side_fell():
    res = compare_conditions({"a": rows([9.0, 10.0, 11.0, 1.0]), "b": rows([10.0, 10.0, 10.0, 10.0], fell=(3,))},
                             ["C_metabolic"], [("a", "b")])
    c = res["pairs"]["a vs b"]["C_metabolic"]
    assert c["n"] == 3 and c["mean_diff"] == pytest.approx(0.0)
    assert c["mean_pct"] == pytest.approx(0.0) and c["n_lower"] == 1
    assert res["conditions"]["b"]["falls"] == 1 and res["conditions"]["a"]["falls"] == 0
    assert res["conditions"]["b"]["terms"]["C_metabolic"]["mean"] == pytest.approx(10.0)   # walked trials only


def test_percent_change_is_relative_to_the_second_condition_per_trial():
    res = compare_conditions({"a": rows([9.0, 18.0, 27.0]), "b": rows([10.0, 20.0, 30.0])}, ["C_metabolic"], [("a", "b")])
    c = res["pairs"]["a vs b"]["C_metabolic"]
    assert c["mean_pct"] == pytest.approx(-10.0) and c["median_pct"] == pytest.approx(-10.0)
    assert c["mean_diff"] == pytest.approx(-2.0) and c["n_lower"] == 3

