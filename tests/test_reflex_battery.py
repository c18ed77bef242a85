"""studies/reflex_battery.py: the held-out battery reads back each validate run (falls, walked
seconds, aid, gait) into one file, and a missing parameter file is a one-line error, exit 2."""
import json
import sys

from conftest import ROOT, load_study

sys.path.insert(0, str(ROOT / "studies"))           # the studies import their shared helpers


def test_a_missing_parameter_file_is_one_line_exit_2(tmp_path, capsys):
    mod = load_study("reflex_battery")
    assert mod.main(["--params", str(tmp_path / "none.json"), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no such file" in err


def test_one_check_of_the_shipped_file_is_read_back(tmp_path):
    mod = load_study("reflex_battery")
    shipped = ROOT / "plugins" / "codesign_reflex" / "data" / "myolegs_walk.json"
    out = tmp_path / "b"
    assert mod.main(["--params", str(shipped), "--out", str(out), "--quick", "--only", "body_tall",
                     "--workers", "1"]) == 0
    r = json.loads((out / "battery.json").read_text())
    v = r["validations"]["body_tall"]
    assert v["trials"] == 3 and len(v["walked_s"]) == 3 and 0 <= v["fell"] <= 3
    assert v["aid_force_rms_n"] == 0.0 and v["aid_moment_rms_nm"] == 0.0   # the reflex human walks unaided
    # the shipped walker walks this body (10 of 10 in its battery): 11 cycles, about 10 s each
    assert v["fell"] == 0 and all(w > 9.0 for w in v["walked_s"])
    assert r["push"] is None and set(r["validations"]) == {"body_tall"}
