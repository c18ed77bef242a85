"""studies/alignment_sensitivity.py: its aligned slots put the hinges on the joints of bodies of any
size, each design moves one hinge by the offset asked, the slopes are least squares, bad input is a
one-line error."""
import pytest

from conftest import load_study


def _study():
    return load_study("alignment_sensitivity")


def test_bad_input_is_a_one_line_error(tmp_path, capsys):
    mod = _study()
    for argv, words in ((["--offsets-mm", "0"], "at least two"), (["--offsets-mm", "0,x"], "comma-separated"),
                        (["--offsets-mm", "0,90"], "between 0 and 60"), (["--trials", "0"], "--trials"),
                        (["--interface-options", "[1]"], "JSON object"),
                        (["--cycles", "0"], "--cycles"), (["--human-controller-options", "[1]"], "JSON object")):
        assert mod.main(["--out", str(tmp_path / "x"), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)


def test_slopes_are_least_squares_over_the_hinges_designs():
    mod = _study()

    def row(hinge, dist, thigh, foot, net=3.0, falls=0):
        # two trials: the first walked at ``net``; the second walked at 10x, or fell in the design that falls
        trials = [{"net_w_kg": net, "fell": False}, {"net_w_kg": 10 * net, "fell": bool(falls)}]
        return {"hinge": hinge, "net_w_kg": net, "falls": falls, "trials": trials, "alignment": {"hip_flexion_r": {"distance_mm": dist}, "ankle_angle_r": {"distance_mm": dist}},
                "per_cuff": {c: {"peak_n": v, "mean_n": v / 2} for c, v in
                             (("belt", 1.0), ("thigh_r", thigh), ("shank_r", 1.0), ("foot_r", foot))},
                "per_cuff_trial_spread_n": {"belt": 0.0, "thigh_r": 3.0, "shank_r": 0.0, "foot_r": 1.0}}
    s = mod.summarize([row("hip", 0.0, 10.0, 5.0, 4.0), row("hip", 10.0, 12.0, 5.0, 4.1), row("hip", 20.0, 14.0, 5.0, 4.2),
                       row("hip", 30.0, 16.0, 5.0, 4.3, 1),
                       row("ankle", 0.0, 10.0, 20.0), row("ankle", 5.0, 10.0, 19.0)])
    assert s["hip/thigh_r"]["peak_slope_n_per_mm"] == pytest.approx(0.2)
    assert s["hip/thigh_r"]["mean_slope_n_per_mm"] == pytest.approx(0.1)
    assert s["ankle/foot_r"]["peak_slope_n_per_mm"] == pytest.approx(-0.2)
    assert s["hip/thigh_r"]["trial_spread_n"] == 3.0 and "hip/foot_r" not in s
    # the metabolic price, paired over the trial every hip design walked (the first): 0.01 W/kg per mm,
    # 0.25 % per mm of the aligned design's 4 W/kg; the ankle's designs walked both trials
    assert s["hip/metabolic"]["paired_trials"] == [0] and s["ankle/metabolic"]["paired_trials"] == [0, 1]
    assert s["hip/metabolic"]["slope_w_kg_per_mm"] == pytest.approx(0.01)
    assert s["hip/metabolic"]["slope_pct_per_mm"] == pytest.approx(0.25) and s["hip/metabolic"]["falls"][-1] == 1
    assert s["ankle/metabolic"]["slope_w_kg_per_mm"] == pytest.approx(0.0)


@pytest.mark.slow
@pytest.mark.parametrize("height, mass", [(1.55, 50.0), (1.90, 95.0)])
def test_aligned_slots_put_the_hinges_on_the_joints(height, mass):
    from codesign.sim.setup import Setup, SetupSpec
    mod = _study()
    setup = Setup(SetupSpec(human="myolegs", human_options={"height_m": height, "mass_kg": mass}, device="openexo",
                            task_options={"trials": 1}))
    aligned = mod.aligned_structure(setup)
    default = setup.device.neutral_alignment(setup.comp.geometry)
    for label, hinge, structure in mod.designs(aligned, [0.0, 20.0]):
        al = setup.device.neutral_alignment(setup.comp.geometry, structure)
        joint = "hip_flexion_r" if hinge == "hip" else "ankle_angle_r"
        other = "ankle_angle_r" if hinge == "hip" else "hip_flexion_r"
        if label.endswith("+0 mm"):
            assert al[joint][0] < 0.5e-3, (label, al[joint])
        else:
            assert al[joint][0] > 5e-3, (label, al[joint])      # 20 mm along a skew axis: at least 5 mm off
        assert al[other][0] == pytest.approx(default[other][0], abs=1e-9)     # the other hinge stays
        assert al[joint][1] == pytest.approx(default[joint][1], abs=1e-9)     # slots move, axes keep their angle
