"""studies/reflex_adaptation.py: conditions paired by trial, the muscles named, bad input one line."""
import json

import pytest

from conftest import load_study


def _study():
    return load_study("reflex_adaptation")


def test_bad_input_is_a_one_line_error(tmp_path, capsys):
    mod = _study()
    for argv, words in ((["--doses", "0.1,x"], "comma-separated"), (["--doses", "1.5"], "[0, 1]"),
                        (["--refit", "0.25"], "DOSE=FILE"), (["--refit", f"0.25={tmp_path / 'none.json'}"], "no such file"),
                        (["--trials", "1"], "--trials >= 2"),
                        (["--wear-refit", str(tmp_path)], "needs --wear"), (["--wear", "nope"], "unknown device"),
                        (["--joint", str(tmp_path / "none.json")], "no device_design")):
        assert mod.main(["--out", str(tmp_path / "x"), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)


def test_compare_pairs_walked_trials_and_names_the_muscles():
    mod = _study()
    def trial(net, fell, sol, ta, vas):
        return {"net_w_kg": net, "cot_j_kg_m": net / 1.25, "fell": fell,
                "per_muscle_w": {"soleus_r": sol, "tibant_r": ta, "vaslat_r": vas}}
    base = {"trials": [trial(10.0, False, 30, 5, 12), trial(20.0, False, 0, 0, 0), trial(10.0, False, 30, 5, 12)]}
    # the fallen trial's muscles (1000 W) must not count: pairs are the trials both walked
    cond = {"trials": [trial(9.0, False, 20, 5.5, 14), trial(5.0, True, 1000, 1000, 1000), trial(9.5, False, 20, 5.5, 14)]}
    out = mod.compare(cond, base)
    pc = out["paired_net_metabolic"]
    assert pc["n"] == 2 and pc["n_lower"] == 2 and pc["pct"] == pytest.approx([-10.0, -5.0])
    assert out["paired_cost_of_transport"]["pct"] == pytest.approx([-10.0, -5.0])
    assert list(out["muscles_changed_w"]) == ["soleus_r", "vaslat_r", "tibant_r"]     # by |change|
    assert out["muscles_total_change_w"] == pytest.approx(-7.5)
    assert mod.compare({**cond, "trials": cond["trials"][:2]}, base) is None             # one pair: none
    assert mod.parse_doses("0.4,0.1") == [0.0, 0.1, 0.4]                               # 0 always walked


def test_a_short_run_walks_the_doses_on_the_same_starts(tmp_path):
    mod = _study()
    out = tmp_path / "a"
    from codesign_reflex.controller import SHIPPED
    joint = tmp_path / "joint.json"         # a joint fit's file: the shipped gait and the generic profile at 0.25
    joint.write_text(json.dumps({**json.loads(SHIPPED.read_text()), "device_design": {
        "torque_Nm_kg": 0.25, "peak_time": 53.0, "rise_time": 25.0, "fall_time": 10.0}}))
    worn_joint = tmp_path / "worn_joint.json"   # a joint fit through the device: a later, weaker peak
    worn_joint.write_text(json.dumps({**json.loads(SHIPPED.read_text()), "device_design": {
        "torque_Nm_kg": 0.1, "peak_time": 58.0, "rise_time": 25.0, "fall_time": 10.0, "shank_cuff_distance": 0.3}}))
    assert mod.main(["--doses", "0.25", "--trials", "2", "--seconds", "2", "--warmup", "0.5", "--workers", "1",
                     "--refit", f"0={SHIPPED}", "--refit", f"0.25={SHIPPED}", "--joint", str(joint),
                     "--wear", "openexo", "--wear-refit", str(SHIPPED), "--wear-generic", str(SHIPPED),
                     "--wear-joint", str(worn_joint), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    # the joint file walks its own profile: here the generic one, so exactly as re-fit 0.25
    assert [t["net_w_kg"] for t in s["conditions"]["joint"]["trials"]] == \
        [t["net_w_kg"] for t in s["conditions"]["re-fit 0.25"]["trials"]]
    assert s["comparisons"]["joint"]["vs"] == "re-fit 0"
    # worn at zero torque: the device's mass on the body, the same walker as its unworn self otherwise
    worn = s["conditions"]["worn frozen 0"]
    assert worn["device"] == "openexo" and worn["torque_power_positive_w_mean"] == 0.0
    assert 5.0 < s["protocol"]["wear"]["added_mass_kg"] < 9.0          # belt, hip and ankle modules: 7.07 kg
    assert [t["net_w_kg"] for t in worn["trials"]] != [t["net_w_kg"] for t in s["conditions"]["frozen 0"]["trials"]]
    assert s["comparisons"]["worn frozen 0"]["vs"] == "frozen 0" and s["comparisons"]["worn re-fit 0"]["vs"] == "re-fit 0"
    # through the device's firmware profile: the motors work, the joint fit's weaker peak does less
    gen, jt = (s["conditions"][k]["trials"][0] for k in ("worn generic", "worn joint"))   # walked or not
    assert gen["torque_power_positive_w"] > jt["torque_power_positive_w"] > 0.0
    assert s["protocol"]["wear_joint_profile"] == {"torque_Nm_kg": 0.1, "peak_time": 58.0, "rise_time": 25.0,
                                                   "fall_time": 10.0}
    assert s["comparisons"]["worn generic"]["vs"] == s["comparisons"]["worn joint"]["vs"] == "worn re-fit 0"
    # a "re-fit" that is the same file walks the same starts exactly as the frozen condition does
    for d in ("0", "0.25"):
        assert [t["net_w_kg"] for t in s["conditions"][f"re-fit {d}"]["trials"]] == \
            [t["net_w_kg"] for t in s["conditions"][f"frozen {d}"]["trials"]]
    assert s["comparisons"]["re-fit 0.25"]["vs"] == "re-fit 0" and "vs_frozen_0" in s["comparisons"]["re-fit 0.25"]
    assert "re-fit 0" in s["comparisons"] and s["comparisons"]["re-fit 0"]["vs"] == "frozen 0"
    zero, dose = s["conditions"]["frozen 0"], s["conditions"]["frozen 0.25"]
    assert zero["torque_power_positive_w_mean"] == 0.0
    assert dose["torque_power_positive_w_mean"] > 1.0            # the torque did positive work
    assert s["comparisons"]["frozen 0.25"]["vs"] == "frozen 0"
    assert sum(l.startswith("| frozen") for l in (out / "table.md").read_text().splitlines()) == 2
    assert sum(l.startswith("| re-fit") for l in (out / "table.md").read_text().splitlines()) == 2 and (out / "dose_response.png").stat().st_size > 0
