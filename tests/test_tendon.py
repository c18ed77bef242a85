"""The series-elastic re-decomposition of a rigid-tendon record (codesign.analysis.tendon): an
isometric unit whose tension rises and falls makes its fibre shorten then lengthen by exactly the
tendon's stretch, the fibre's positive work is the energy the tendon stores, a periodic cycle returns
what it stores, zero strain is the rigid record, and bad input is a one-line error."""
import numpy as np
import pytest

from codesign.analysis import metabolics as mb
from codesign.analysis import tendon
from codesign.errors import CodesignError

# one muscle as in test_metabolics: L0 0.2 m, LT 0.1 m, F0 1000 N
GAIN = [0.75, 1.05, 1000.0, 1.0, 0.5, 1.6, 10.0, 1.3, 1.2]
META = {"muscles": ["soleus_r"], "muscle_gainprm": [GAIN], "muscle_lengthrange": [[0.25, 0.31]],
        "muscle_acc0": [1.0], "body_weight_n": 70 * 9.81}
LT, F0 = 0.1, 1000.0


def isometric_pulse(n=2001, peak=800.0, length=0.3):
    """One muscle held at a fixed unit length while its tension rises to ``peak`` and falls (1 s)."""
    t = np.linspace(0.0, 1.0, n)
    force = peak * np.sin(np.pi * t) ** 2
    rec = {"t": t, "act": np.full((n, 1), 0.5), "excitation": np.full((n, 1), 0.5),
           "muscle_length": np.full((n, 1), length), "muscle_velocity": np.zeros((n, 1)),
           "muscle_force": force[:, None]}
    return rec, t, force


def test_an_isometric_unit_lets_its_fibre_shorten_by_the_tendon_stretch():
    rec, t, force = isometric_pulse()
    out = tendon.series_elastic_record(rec, META, strain_at_f0=0.05)
    length = np.asarray(out["muscle_length"]).ravel()
    vel = np.asarray(out["muscle_velocity"]).ravel()
    stretch = 0.05 * LT * force / F0
    assert np.allclose(length, 0.3 - stretch)
    assert length.min() == pytest.approx(0.3 - 0.05 * LT * 0.8, rel=1e-6)   # 4 mm at 0.8 F0
    # the fibre shortens while the tension rises, lengthens while it falls
    assert vel[t < 0.45].max() <= 1e-9 and vel[t > 0.55].min() >= -1e-9
    # its positive work is the tendon's stored energy, 1/2 k x^2 with k = F0 / (strain LT)
    pos_work = np.trapezoid(np.clip(-force * vel, 0, None), t)
    k = F0 / (0.05 * LT)
    assert pos_work == pytest.approx(0.5 * k * (0.05 * LT * 0.8) ** 2, rel=1e-3)
    # over the cycle the tendon returns what it stored (mean power over 1 s = energy)
    tw = tendon.tendon_work(rec, META, 0.05)
    assert tw["stored_w"] == pytest.approx(tw["returned_w"], rel=1e-3)
    assert tw["stored_w"] == pytest.approx(pos_work, rel=1e-3)


def test_the_rigid_unit_does_no_work_and_the_compliant_one_pays_for_it():
    """At fixed tension the rigid record's fibre does no work; re-decomposed, its positive work term
    (Umberger 2010 counts shortening work only) rises by the stored energy's rate."""
    rec, t, _ = isometric_pulse()
    rigid = mb.metabolic_rate(rec, META)["mean_w"]["mechanical_work"]
    soft = mb.metabolic_rate(tendon.series_elastic_record(rec, META, 0.05), META)["mean_w"]["mechanical_work"]
    assert rigid == pytest.approx(0.0, abs=1e-9)
    assert soft > 0.1


def test_zero_strain_is_the_rigid_record_and_bad_input_is_one_line():
    rec, _, _ = isometric_pulse(n=101)
    out = tendon.series_elastic_record(rec, META, 0.0)
    assert np.allclose(out["muscle_length"], np.asarray(rec["muscle_length"]).ravel())
    assert np.allclose(out["muscle_velocity"], 0.0)
    with pytest.raises(CodesignError, match="strain"):
        tendon.series_elastic_record(rec, META, 0.5)
    with pytest.raises(CodesignError, match="muscle_force"):
        tendon.series_elastic_record({k: v for k, v in rec.items() if k != "muscle_force"}, META)


def test_the_study_walks_the_shipped_walker_and_rejects_bad_strains(tmp_path, capsys):
    import json
    import sys
    from conftest import ROOT, load_study
    sys.path.insert(0, str(ROOT / "studies"))
    mod = load_study("tendon_elasticity")
    assert mod.main(["--strains", "soft", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--strains" in err
    out = tmp_path / "t"
    assert mod.main(["--trials", "1", "--seconds", "3", "--warmup", "1", "--strains", "0,0.05",
                     "--workers", "1", "--out", str(out)]) == 0
    r = json.loads((out / "summary.json").read_text())
    rigid, zero, soft = r["conditions"]
    assert r["walked"] == 1 and zero["strain_at_f0"] == 0.0
    assert zero["net_w_kg"] == pytest.approx(rigid["net_w_kg"], rel=1e-9)   # no stretch: the rigid record
    assert zero["stored_w"] == 0.0 and soft["stored_w"] > 0.1               # W/kg the tendons take up
    assert (out / "tendon_elasticity.png").stat().st_size > 0
