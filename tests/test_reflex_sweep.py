"""studies/reflex_sweep.py: each hand change is walked against the file as it is from the same
starts, a change that leaves the values as they are walks the same walk, and a malformed list or an
unknown parameter is a one-line error, exit 2."""
import json
import sys

import pytest

from conftest import ROOT, load_study

sys.path.insert(0, str(ROOT / "studies"))


@pytest.mark.parametrize("bad, says", [("{\"K_TA\": 1}", "JSON list"), ("[{\"no_such\": 1}]", "unknown reflex parameter"),
                                       ("[{\"K_TA\": 99}]", "K_TA")])
def test_bad_changes_are_one_line_exit_2(tmp_path, capsys, bad, says):
    mod = load_study("reflex_sweep")
    assert mod.main(["--set", bad, "--trials", "1", "--seconds", "1.5", "--workers", "1",
                     "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and says in err


def test_an_unchanged_value_walks_the_same_walk(tmp_path):
    from codesign_reflex import params as P
    from codesign_reflex.controller import SHIPPED
    mod = load_study("reflex_sweep")
    same = {"K_TA": P.load(SHIPPED)[0]["K_TA"]}
    out = tmp_path / "s"
    assert mod.main(["--set", json.dumps([same, {"K_TA": 0.5}]), "--trials", "1", "--seconds", "3",
                     "--warmup", "1", "--workers", "1", "--out", str(out)]) == 0
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert [r["change"] for r in rows] == [{}, same, {"K_TA": 0.5}]
    assert rows[1]["net_w_kg"] == pytest.approx(rows[0]["net_w_kg"], rel=1e-9)
    assert rows[2]["net_w_kg"] != pytest.approx(rows[0]["net_w_kg"], rel=1e-6) or rows[2]["falls"]
    assert "| as it is | 0 of 1 |" in (out / "table.md").read_text()
