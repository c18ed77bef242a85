"""Periodic references, the OpenSim loader, the normative gait and the walk task (codesign_walk)."""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from codesign import registry
from codesign.interfaces import MAJOR_JOINTS, PELVIS_COORDS, CodesignError, Human, Pose
from codesign_walk import opensim
from codesign_walk.normative import normative_curves, normative_reference
from codesign_walk.reference import PeriodicReference, design_matrix
from codesign_walk.task import (WalkTask, fit_ground_contact, fit_pelvis_height, fit_speed, foot_heights,
                                stance_speeds)

SHARED_TRIAL = Path(__file__).resolve().parents[1].parent / "shared/data/gait/opensim_gait10dof18musc_walk_ik.mot"
DEG = math.pi / 180


# ----------------------------------------------------------------------------- Fourier reference
def test_fourier_fit_reproduces_samples():
    rng = np.random.default_rng(0)
    T, H = 1.2, 6
    coef = rng.normal(size=2 * H + 1)
    t = np.linspace(0, 2.0, 150)
    y = design_matrix(t, T, H) @ coef
    ref = PeriodicReference.fit(t, {"hip_flexion_r": y, "pelvis_ty": 0.9 + 0.01 * y}, T, harmonics=H)
    assert np.allclose(ref.coeffs["hip_flexion_r"], coef, atol=1e-10)
    assert ref.fit_rms["hip_flexion_r"] < 1e-10
    assert np.allclose(ref.evaluate(t)[:, 0], y, atol=1e-10)
    # with more harmonics than the signal has, the extra ones stay zero
    ref8 = PeriodicReference.fit(t, {"hip_flexion_r": y}, T, harmonics=8)
    assert np.allclose(ref8.coeffs["hip_flexion_r"][2 * H + 1:], 0, atol=1e-9)


def test_analytic_derivatives_match_finite_differences():
    ref = normative_reference(0).replace(phase=0.3, pelvis_height_offset=-0.05)
    h = 1e-5
    for t in (0.0, 0.37, 0.81, 2.9):
        p, a, b = ref.pose(t), ref.pose(t + h), ref.pose(t - h)
        for k in p.joints:
            assert p.joint_velocities[k] == pytest.approx((a.joints[k] - b.joints[k]) / (2 * h), abs=1e-6)
        for k in p.pelvis:
            assert p.pelvis_velocities[k] == pytest.approx((a.pelvis[k] - b.pelvis[k]) / (2 * h), abs=1e-6)
        acc, pacc = ref.accelerations(t), ref.pelvis_accelerations(t)
        assert set(acc) == set(p.joints) and set(pacc) == set(p.pelvis)
        for k in acc:
            fd = (a.joint_velocities[k] - b.joint_velocities[k]) / (2 * h)
            assert acc[k] == pytest.approx(fd, abs=1e-4)


def test_periodic_with_forward_speed():
    ref = normative_reference(0)
    T = ref.period
    for t in (0.0, 0.2, 0.77):
        p, q = ref.pose(t), ref.pose(t + 3 * T)
        for k in p.joints:
            assert q.joints[k] == pytest.approx(p.joints[k], abs=1e-9)
        for k in PELVIS_COORDS:
            shift = 3 * T * ref.speed if k == "pelvis_tx" else 0.0
            assert q.pelvis[k] == pytest.approx(p.pelvis[k] + shift, abs=1e-9)
    # mean forward velocity over a cycle is the belt/walking speed
    t = np.linspace(0, T, 400, endpoint=False)
    vx = ref.evaluate(t, 1)[:, ref.coordinates.index("pelvis_tx")]
    assert vx.mean() == pytest.approx(ref.speed, rel=1e-6)


def test_phase_offset_height_offset_and_sample():
    ref = normative_reference(0)
    T = ref.period
    shifted = ref.replace(phase=0.25, pelvis_height_offset=-0.08)
    p0, p1 = ref.pose(0.25 * T), shifted.pose(0.0)
    assert p1.joints["knee_angle_r"] == pytest.approx(p0.joints["knee_angle_r"])
    assert p1.pelvis["pelvis_ty"] == pytest.approx(p0.pelvis["pelvis_ty"] - 0.08)
    assert p1.pelvis["pelvis_tx"] == pytest.approx(p0.pelvis["pelvis_tx"] - ref.speed * 0.25 * T)
    t, vals = ref.sample(50)
    assert t.shape == (50,) and t[-1] == pytest.approx(T)
    assert set(vals) == set(ref.coordinates) and vals["hip_flexion_r"].shape == (50,)
    assert set(ref.joints) == set(MAJOR_JOINTS)
    assert isinstance(ref.pose(0.1), Pose)


# ----------------------------------------------------------------------------- normative gait
def _deg(ref, name, n=400):
    return np.degrees(ref.sample(n)[1][name])


def test_normative_ranges_are_physiological():
    ref = normative_reference(0, adaptation={})      # the textbook tables
    assert 1.0 <= ref.period <= 1.2 and 1.2 <= ref.speed <= 1.3
    for side in "rl":
        knee, hip, ankle = (_deg(ref, f"{j}_{side}") for j in ("knee_angle", "hip_flexion", "ankle_angle"))
        assert 55 <= knee.max() <= 70 and knee.min() >= 0.5 - 1e-9
        assert -20 <= hip.min() <= -5 and 20 <= hip.max() <= 35
        assert -20 <= ankle.min() <= -10 and 5 <= ankle.max() <= 15
    t, v = ref.sample(400)
    i = int(np.argmax(v["knee_angle_r"]))
    assert 0.65 <= t[i] / ref.period <= 0.8            # peak knee flexion in early/mid swing
    ty = v["pelvis_ty"]
    assert ty.mean() == pytest.approx(0.93, abs=0.005) and 0.02 <= np.ptp(ty) <= 0.03
    # left = right shifted by half a cycle; arm swings against the ipsilateral hip
    s, c = normative_curves(200)
    assert np.allclose(np.roll(c["knee_angle_r"], 100), c["knee_angle_l"], atol=1e-9)
    assert np.corrcoef(c["hip_flexion_r"], c["shoulder_elevation_r"])[0, 1] < -0.5
    assert max(r for k, r in ref.fit_rms.items() if k not in opensim.TRANSLATIONS) < 0.5 * DEG


def test_ten_distinct_deterministic_variants():
    refs = [normative_reference(i) for i in range(10)]
    periods = [r.period for r in refs]
    assert len(set(np.round(periods, 6))) == 10
    base = refs[0].period
    assert all(base / 1.05 <= T <= base / 0.95 * 1.001 for T in periods)
    again = normative_reference(7)
    assert again.period == refs[7].period
    assert np.array_equal(again.coeffs["knee_angle_r"], refs[7].coeffs["knee_angle_r"])
    for r in refs[1:]:   # still a sane gait
        assert 52 <= _deg(r, "knee_angle_r").max() <= 75


# ----------------------------------------------------------------------------- OpenSim files
def _mot_text(duration=2.4, rate=100.0, period=1.1, degrees=True, overground=False, labels=None,
              header_extra=""):
    t = np.arange(0, duration + 1e-9, 1 / rate)
    w = 2 * np.pi / period
    cols = {
        "pelvis_tx": 1.3 * t if overground else 0.6 + 0.01 * np.sin(2 * w * t),
        "pelvis_ty": 0.95 + 0.01 * np.cos(2 * w * t),
        "hip_flexion_r": 20 * np.cos(w * t) + 5,
        "hip_flexion_l": 20 * np.cos(w * (t + period / 2)) + 5,
        "knee_angle_r": -(33 - 28 * np.cos(w * t - 2.0) + 3 * np.sin(2 * w * t)),
        "knee_angle_l": -(33 - 28 * np.cos(w * (t + period / 2) - 2.0) + 3 * np.sin(2 * w * (t + period / 2))),
        "ankle_angle_r": 10 * np.sin(w * t),
    }
    if not degrees:
        cols = {k: (v if k.startswith("pelvis_t") else np.radians(v)) for k, v in cols.items()}
    names = labels or list(cols)
    lines = ["Coordinates", "version=1", f"nRows={t.size}", f"nColumns={len(cols) + 1}",
             f"inDegrees={'yes' if degrees else 'no'}", header_extra, "endheader",
             "\t".join(["time"] + names)]
    for i in range(t.size):
        lines.append("\t".join(f"{x:.8f}" for x in [t[i]] + [cols[k][i] for k in cols]))
    return "\n".join(lines) + "\n"


def test_synthetic_file_period_sign_and_treadmill(tmp_path):
    f = tmp_path / "synthetic.mot"
    f.write_text(_mot_text())
    t, q = opensim.load_coordinates(f)
    assert q["knee_angle_r"].min() >= 0.5 * DEG - 1e-12 and q["knee_angle_r"].max() > 50 * DEG
    ref = opensim.fit_file(f)
    assert ref.period == pytest.approx(1.1, abs=2e-3)
    assert ref.speed == 1.0                                  # treadmill default belt speed
    assert max(ref.fit_rms[k] for k in ("hip_flexion_r", "knee_angle_r")) < 0.05 * DEG
    assert ref.pose(0.0).pelvis["pelvis_tx"] == pytest.approx(0.0, abs=0.02)   # lab offset removed
    assert opensim.fit_file(f, belt_speed=1.4).speed == 1.4


def test_sto_radians_and_overground(tmp_path):
    labels = ["/jointset/ground_pelvis/pelvis_tx/value", "/jointset/ground_pelvis/pelvis_ty/value",
              "/jointset/hip_r/hip_flexion_r/value", "/jointset/hip_l/hip_flexion_l/value",
              "/jointset/knee_r/knee_angle_r/value", "/jointset/knee_l/knee_angle_l/value",
              "/jointset/ankle_r/ankle_angle_r/speed"]
    f = tmp_path / "states.sto"
    f.write_text(_mot_text(degrees=False, overground=True, labels=labels))
    ref = opensim.fit_file(f)
    assert ref.speed == pytest.approx(1.3, abs=1e-3)
    assert "ankle_angle_r" not in ref.joints               # speeds are not coordinates
    assert ref.pose(0.0).joints["hip_flexion_r"] == pytest.approx(math.radians(25), abs=0.5 * DEG)


def _corrupt(kind: str) -> str:
    good = _mot_text()
    lines = good.splitlines()
    hdr = lines.index("endheader")
    if kind == "no_endheader":
        return "\n".join(lines[:hdr] + lines[hdr + 1:])
    if kind == "no_time":
        return good.replace("time\t", "frame\t", 1)
    if kind == "missing_columns":
        return good.replace("knee_angle_l", "subtalar_angle_l").replace("pelvis_ty", "pelvis_tz")
    if kind == "nan":
        lines[hdr + 30] = lines[hdr + 30].rsplit("\t", 1)[0] + "\tnan"
    elif kind == "inf":
        lines[hdr + 30] = lines[hdr + 30].rsplit("\t", 1)[0] + "\t-inf"
    elif kind == "too_short":
        lines = lines[:hdr + 2 + 50]                         # 0.5 s
    elif kind == "too_few_frames":
        lines = lines[:hdr + 2] + lines[hdr + 2::15]        # 17 frames over 2.4 s
    elif kind == "non_monotonic":
        lines[hdr + 40], lines[hdr + 41] = lines[hdr + 41], lines[hdr + 40]
    elif kind == "garbage":
        fields = lines[hdr + 20].split("\t")
        fields[2] = "1.2.3x"
        lines[hdr + 20] = "\t".join(fields)
    elif kind == "ragged":
        lines[hdr + 20] = lines[hdr + 20] + "\t0.5"
    elif kind == "empty":
        lines = lines[:hdr + 1]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("kind,words", [
    ("no_endheader", "endheader"), ("no_time", "time"), ("missing_columns", "knee_angle_l, pelvis_ty"),
    ("nan", "non-finite"), ("inf", "non-finite"), ("too_short", "too short"), ("too_few_frames", "too short"),
    ("non_monotonic", "increasing"), ("garbage", "unparseable"), ("ragged", "values, expected"),
    ("empty", "column labels"),
])
def test_corrupt_files_raise_one_line(tmp_path, kind, words):
    f = tmp_path / f"bad_{kind}.mot"
    f.write_text(_corrupt(kind))
    with pytest.raises(CodesignError) as exc:
        opensim.file_references(f)
    msg = str(exc.value)
    assert "\n" not in msg and f.name in msg and words in msg


def test_missing_file_is_one_line(tmp_path):
    with pytest.raises(CodesignError, match="cannot read"):
        opensim.load_coordinates(tmp_path / "nope.mot")


def test_shared_opensim_trial():
    if not SHARED_TRIAL.is_file():
        pytest.skip(f"shared data absent ({SHARED_TRIAL})")
    t, q = opensim.load_coordinates(SHARED_TRIAL)
    # OpenSim knee is negative in flexion: canonical knee is positive, clipped at 0.5 deg
    assert np.degrees(q["knee_angle_r"]).max() > 60 and q["knee_angle_r"].min() == pytest.approx(0.5 * DEG)
    refs = opensim.file_references(SHARED_TRIAL, trials=10)
    assert len(refs) == 10 and len({(r.name, r.phase) for r in refs}) == 10
    full = refs[0]
    assert 1.1 <= full.period <= 1.35 and full.speed == 1.0
    angles = [k for k in full.fit_rms if k not in opensim.TRANSLATIONS]
    pooled = np.sqrt(np.mean([full.fit_rms[k] ** 2 for k in angles]))
    assert pooled < 1.0 * DEG                                   # whole 2.5 s (two strides)
    for r in refs[1:3]:                                         # one fit per stride
        assert "cycle" in r.name and max(r.fit_rms[k] for k in angles) < 1.0 * DEG
    assert 0.8 <= opensim.fit_file(SHARED_TRIAL, belt_speed="auto").speed <= 1.3
    assert set(full.joints) >= {"hip_flexion_r", "knee_angle_l", "lumbar_extension"}


# ----------------------------------------------------------------------------- pelvis height on a human
class FakeHuman(Human):
    """Pelvis free body with two 2 x 0.35 m capsule legs and box feet, facing +x (left is +y)."""
    name = "fake"
    builds = 0

    def build_spec(self):
        import mujoco
        FakeHuman.builds += 1
        spec = mujoco.MjSpec()
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
        pelvis = spec.worldbody.add_body(name="pelvis", pos=[0, 0, 1])
        pelvis.add_freejoint(name="root")
        pelvis.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0], contype=0, conaffinity=0)
        for s, y in (("r", -0.09), ("l", 0.09)):
            femur = pelvis.add_body(name=f"femur_{s}", pos=[0, y, -0.07])
            femur.add_joint(name=f"hip_{s}", axis=[0, -1, 0])
            femur.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.05, 0, 0], fromto=[0, 0, 0, 0, 0, -0.35])
            tibia = femur.add_body(name=f"tibia_{s}", pos=[0, 0, -0.35])
            tibia.add_joint(name=f"knee_{s}", axis=[0, 1, 0])
            tibia.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.04, 0, 0], fromto=[0, 0, 0, 0, 0, -0.35])
            calcn = tibia.add_body(name=f"calcn_{s}", pos=[0, 0, -0.35])
            calcn.add_joint(name=f"ankle_{s}", axis=[0, -1, 0])
            calcn.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.04, 0.02], pos=[0.05, 0, -0.04])
            toes = calcn.add_body(name=f"toes_{s}", pos=[0.15, 0, -0.04])
            toes.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.02, 0, 0])
            calcn.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.3, 0, 0], pos=[0, 0, -0.3],
                           contype=0, conaffinity=0)        # visual only: must be ignored
        return spec

    @property
    def joint_map(self):
        return {f"{c}_{s}": f"{m}_{s}" for s in "rl" for c, m in
                (("hip_flexion", "hip"), ("knee_angle", "knee"), ("ankle_angle", "ankle"))}

    @property
    def segment_map(self):
        return {f"{c}_{s}": f"{c}_{s}" for s in "rl" for c in ("femur", "tibia", "calcn")} | {"pelvis": "pelvis"}

    def set_pose(self, model, data, pose):
        import mujoco
        p = pose.pelvis
        data.qpos[:7] = [p.get("pelvis_tx", 0), -p.get("pelvis_tz", 0), p.get("pelvis_ty", 1), 1, 0, 0, 0]
        for c, j in self.joint_map.items():
            data.qpos[model.jnt_qposadr[model.joint(j).id]] = pose.joints.get(c, 0.0)
        mujoco.mj_forward(model, data)

    def default_pose(self):
        return Pose(joints={}, pelvis={"pelvis_ty": 0.87})


def test_fit_pelvis_height_on_fake_human():
    ref = normative_reference(0)
    builds = FakeHuman.builds
    fitted = fit_pelvis_height(ref, FakeHuman())
    low = foot_heights(fitted, FakeHuman())
    assert FakeHuman.builds - builds <= 1                       # compiled once per human
    assert low.mean() == pytest.approx(-0.01, abs=1e-9)
    # 0.93 m reference pelvis on 0.07 + 0.7 + 0.06 m legs with flexed knees: pelvis must go down
    assert -0.2 < fitted.pelvis_height_offset < -0.05
    assert np.ptp(low) < 0.06
    # refitting a fitted reference keeps it
    assert fit_pelvis_height(fitted, FakeHuman()).pelvis_height_offset == pytest.approx(fitted.pelvis_height_offset)


@pytest.mark.slow
def test_walk_task_builtin_and_file(tmp_path):
    task = WalkTask()
    refs = task.references(FakeHuman(), {"trials": 3, "seed": 1})
    assert len(refs) == 3 and all(isinstance(r, PeriodicReference) for r in refs)
    assert len({round(r.period, 6) for r in refs}) == 3
    # default belt_speed "auto": per-frame ground contact, the lowest foot point 1 cm in the floor
    low = foot_heights(refs[0], FakeHuman())
    assert np.abs(low + 0.01).max() < 0.005, np.round(low, 4)
    assert task.default_duration() == pytest.approx(2 * normative_reference(0).period)
    f = tmp_path / "walk.mot"
    f.write_text(_mot_text())
    ftask = WalkTask(reference=str(f), trials=4, belt_speed=1.2)
    frefs = ftask.references(FakeHuman(), {})
    assert len(frefs) == 4 and all(r.speed == 1.2 for r in frefs)
    assert ftask.default_duration() == pytest.approx(2 * 1.1, abs=0.01)


def test_gait_adaptation_changes_what_it_names():
    """Each adaptation key does what it says on the textbook curves; the shipped adaptation stays
    inside the search box (a nearby gait, not a different one)."""
    from codesign_walk.adapt import BOUNDS
    from codesign_walk.normative import ADAPTATION, IDENTITY, adapted_curves
    T0, base = adapted_curves({})
    assert T0 == pytest.approx(1.10)
    T, c = adapted_curves({"knee_off": 5, "hip_amp": 0.8, "ankle_shift": 0.05, "arm_amp": 0, "period_scale": 1.05})
    assert T == pytest.approx(1.155)
    knee = np.degrees(c["knee_angle_r"] - base["knee_angle_r"])
    assert np.median(knee) == pytest.approx(5, abs=1e-6)     # (clipped at 0.5 deg where it would go below)
    h0, h = base["hip_flexion_l"], c["hip_flexion_l"]
    assert np.ptp(h) == pytest.approx(0.8 * np.ptp(h0)) and h.mean() == pytest.approx(h0.mean())
    assert np.allclose(c["ankle_angle_r"], np.roll(base["ankle_angle_r"], 10), atol=2e-3)   # 5 % of 200
    assert np.ptp(c["shoulder_elevation_r"]) == 0 and np.ptp(c["elbow_flexion_l"]) == 0
    assert np.array_equal(c["pelvis_list"], base["pelvis_list"])
    with pytest.raises(ValueError, match="kne"):
        adapted_curves({"kne": 1})
    assert set(BOUNDS) == set(IDENTITY) and set(ADAPTATION) <= set(IDENTITY)
    for k, v in ADAPTATION.items():
        assert BOUNDS[k][0] <= v <= BOUNDS[k][1], k
    # the task offers both
    assert WalkTask(reference="textbook")._base(WalkTask(reference="textbook").options)[0].name == "textbook#0"
    assert WalkTask()._base(WalkTask().options)[0].name == "normative#0"


@pytest.mark.parametrize("opts,words", [
    ({"reference": "/no/such/file.mot"}, "not found"), ({"trials": 0}, "trials"),
    ({"belt_speed": "fast"}, "belt_speed"), ({"speed": 1}, "unknown option"),
    ({"adaptation": {"knee": 3}}, "adaptation"), ({"adaptation": {"knee_off": "x"}}, "adaptation"),
])
def test_walk_task_bad_options(opts, words):
    with pytest.raises(CodesignError, match=words):
        WalkTask(**opts)


def test_walk_task_and_its_option_come_from_the_plugin():
    """The registry resolves "walk" to WalkTask only when asked, and the plugin's --reference option
    lands in the task's options of the SetupSpec."""
    from codesign import registry
    from codesign.cli.main import build_parser
    from codesign.cli.options import spec_from
    assert registry.resolve(registry.catalogue()["tasks"]["walk"]["factory"]) is WalkTask
    args = build_parser().parse_args(["simulate", "--reference", "x.mot", "--out", "o"])
    assert spec_from(args).task_options["reference"] == "x.mot"
    args = build_parser().parse_args(["simulate", "--out", "o"])
    assert "reference" not in spec_from(args).task_options


def test_myolegs_feet_touch_floor():
    """With the real default human (when its plugin is importable): feet within 2 cm of the floor."""
    from codesign_myosim import plugin as myo          # a required, built-in plugin: no skip
    human = registry.resolve(myo.codesign_humans()["myolegs"])()
    refs = [normative_reference(0)]
    if SHARED_TRIAL.is_file():
        refs.append(opensim.fit_file(SHARED_TRIAL))
    for ref in refs:
        ref = fit_pelvis_height(ref, human)
        low = foot_heights(ref, human)
        assert low.mean() == pytest.approx(-0.01, abs=1e-6)
        assert np.all(np.abs(low + 0.01) < 0.02), (ref.name, np.round(low, 3))
    if SHARED_TRIAL.is_file():   # the notes found a 1.0 m/s belt keeps this trial's feet in place
        assert 0.9 < fit_speed(refs[1], human).speed < 1.1


def test_fit_speed_matches_stance_foot():
    """On the fake human's legs the fitted speed makes the stance foot stand still (median)."""
    human = FakeHuman()
    ref = fit_speed(normative_reference(0), human)
    assert 0.6 < ref.speed < 1.6
    v = stance_speeds(ref, human)
    assert np.median(v) == pytest.approx(ref.speed)
    auto = WalkTask(trials=2, belt_speed="auto").references(human, {})
    assert auto[0].speed == pytest.approx(fit_ground_contact(normative_reference(0), human).speed)
    fixed = WalkTask(trials=2, belt_speed=1.1).references(human, {})
    assert all(r.speed == 1.1 for r in fixed)


def test_reference_pickles():
    """Evaluation may run in worker processes (Dask/multiprocessing): references must pickle."""
    import pickle
    ref = normative_reference(3).replace(phase=0.4, pelvis_height_offset=-0.02)
    back = pickle.loads(pickle.dumps(ref))
    assert back.pose(0.3) == ref.pose(0.3) and back.period == ref.period


def test_ground_contact_fit_stance_foot_does_not_slip():
    """After fit_ground_contact the stance foot's lowest material point stands still in the world
    (away from the instants the stance foot changes) and sits 1 cm in the floor on every frame."""
    import mujoco

    from codesign.humankit import lowest_point
    human = FakeHuman()
    ref = fit_ground_contact(normative_reference(0, adaptation={}), human)
    m = human.build_spec().compile()
    d = mujoco.MjData(m)
    from codesign.humankit import foot_geoms
    feet = {}
    for g in foot_geoms(m, human.segment_map):
        feet.setdefault(m.body(m.geom_bodyid[g]).name, []).append(g)
    slips, h = [], 1e-4
    for t in np.linspace(0, ref.period, 60, endpoint=False):
        human.set_pose(m, d, ref.pose(t))
        foot = min(feet, key=lambda k: lowest_point(m, d, feet[k]))
        z0 = lowest_point(m, d, feet[foot])
        g = min(feet[foot], key=lambda k: lowest_point(m, d, [k]))
        b = m.geom_bodyid[g]
        p = d.geom_xpos[g].copy()
        p[2] = z0
        local = d.xmat[b].reshape(3, 3).T @ (p - d.xpos[b])
        human.set_pose(m, d, ref.pose(t + h))
        other = min(feet, key=lambda k: lowest_point(m, d, feet[k]))
        if other != foot:
            continue
        v = (d.xpos[b] + d.xmat[b].reshape(3, 3) @ local - p) / h
        slips.append(np.linalg.norm(v[:2]))
        assert z0 == pytest.approx(-0.01, abs=5e-3)   # the pelvis's 4 harmonics smooth the kinks at foot changes
    assert np.median(slips) < 0.1, np.round(slips, 3)


def test_ground_contact_fit_keeps_the_pelvis_smooth():
    """The no-slip pelvis keeps PELVIS_HARMONICS harmonics: less peak acceleration than a fit with the
    joints' 8 (whose ringing asked muscles for ~5 m/s^2 they cannot give), and the profile it came
    from is exposed for diagnosis."""
    from codesign_walk.task import PELVIS_HARMONICS, no_slip_profile
    human = FakeHuman()
    smooth = fit_ground_contact(normative_reference(0), human)
    rough = fit_ground_contact(normative_reference(0), human, harmonics=8)
    assert len(smooth.coeffs["pelvis_tx"]) == 2 * PELVIS_HARMONICS + 1 < len(rough.coeffs["pelvis_tx"])
    t = np.linspace(0, smooth.period, 400, endpoint=False)
    i = smooth.coordinates.index("pelvis_tx")
    assert np.abs(smooth.evaluate(t, 2)[:, i]).max() < np.abs(rough.evaluate(t, 2)[:, i]).max()
    ts, vel, low, swing = no_slip_profile(normative_reference(0), human, samples=40)
    assert len(ts) == len(vel) == len(low) == len(swing) == 40
    assert smooth.speed == pytest.approx(np.mean(no_slip_profile(normative_reference(0), human)[1]))
    assert np.all(swing >= 0) and swing.max() > 0.02          # the other foot swings clear


def test_adapt_reference_is_exact_on_the_fourier_series():
    """``adapt_reference`` (any reference, a loaded file included): offsets add, amplitude scales act
    about the mean, a delay shifts the curve in time, period_scale stretches the cycle at the same
    stride length; curves it does not name are untouched; unknown keys are refused."""
    from codesign_walk.retarget import adapt_reference
    ref = normative_reference(3, adaptation={})
    ad = {"knee_off": 4.0, "hip_amp": 0.7, "ankle_shift": 0.1, "frontal_amp": 0.5, "lumbar_off": -3.0,
          "period_scale": 1.1}
    new = adapt_reference(ref, ad)
    assert new.period == pytest.approx(1.1 * ref.period) and new.speed == pytest.approx(ref.speed / 1.1)
    t = np.linspace(0, ref.period, 57, endpoint=False)
    s = 1.1
    old = {n: ref.evaluate(t)[:, i] for i, n in enumerate(ref.coordinates)}
    got = {n: new.evaluate(s * t)[:, i] for i, n in enumerate(new.coordinates)}
    mean = {n: ref.coeffs[n][0] for n in ref.coordinates}
    assert np.allclose(got["knee_angle_l"] - old["knee_angle_l"], math.radians(4.0), atol=1e-9)
    hip = "hip_flexion_r"
    assert np.allclose(got[hip] - mean[hip], 0.7 * (old[hip] - mean[hip]))
    delayed = ref.evaluate(t - 0.1 * ref.period)[:, ref.coordinates.index("ankle_angle_r")]
    assert np.allclose(got["ankle_angle_r"], delayed, atol=1e-9)
    assert np.allclose(got["pelvis_list"], 0.5 * old["pelvis_list"] + 0.5 * mean["pelvis_list"])
    assert np.allclose(got["lumbar_extension"] - old["lumbar_extension"], math.radians(-3.0))
    assert np.allclose(got["shoulder_elevation_r"], old["shoulder_elevation_r"])
    assert adapt_reference(ref, {}).coeffs["knee_angle_r"] == pytest.approx(ref.coeffs["knee_angle_r"])
    with pytest.raises(ValueError, match="kne"):
        adapt_reference(ref, {"kne": 1})


def test_file_references_get_the_posture_offsets_by_default(tmp_path):
    """A loaded file gets ``normative.FILE_ADAPTATION`` (constant joint and pelvis-tilt offsets) unless
    the task is told otherwise; ``adaptation={}`` takes it as recorded."""
    from codesign_walk.normative import FILE_ADAPTATION
    f = tmp_path / "walk.mot"
    f.write_text(_mot_text())
    as_is = WalkTask(reference=str(f), trials=2, adaptation={})
    default = WalkTask(reference=str(f), trials=2)
    r0, r1 = (task._base(task.options)[0] for task in (as_is, default))
    for key, joint in (("knee_off", "knee_angle_r"), ("hip_off", "hip_flexion_l"), ("ankle_off", "ankle_angle_r")):
        assert r1.coeffs[joint][0] - r0.coeffs[joint][0] == pytest.approx(math.radians(FILE_ADAPTATION[key]))
        assert r1.coeffs[joint][1:] == pytest.approx(r0.coeffs[joint][1:])
    assert r1.period == r0.period
    other = WalkTask(reference=str(f), trials=2, adaptation={"knee_off": 1.0})._base(
        WalkTask(reference=str(f), trials=2, adaptation={"knee_off": 1.0}).options)[0]
    assert other.coeffs["hip_flexion_l"] == pytest.approx(r0.coeffs["hip_flexion_l"])


def test_tab_padded_file_loads_like_the_plain_one(tmp_path):
    """Spreadsheet exports (OpenSim's tutorial normal.mot) pad every line with tabs and end with rows
    of tabs: the same numbers as the plain file.  An empty label between real ones is an error."""
    plain = _mot_text()
    lines = plain.splitlines()
    padded = "\n".join(ln + "\t\t\t" for ln in lines) + "\n" + "\t\t\t\t\n" * 3
    a, b = tmp_path / "plain.mot", tmp_path / "padded.mot"
    a.write_text(plain)
    b.write_text(padded)
    (ta, qa), (tb, qb) = opensim.load_coordinates(a), opensim.load_coordinates(b)
    assert np.array_equal(ta, tb) and qa.keys() == qb.keys()
    assert all(np.array_equal(qa[k], qb[k]) for k in qa)
    hdr = lines.index("endheader")
    lines[hdr + 1] = lines[hdr + 1].replace("\t", "\t\t", 1)
    c = tmp_path / "gap.mot"
    c.write_text("\n".join(lines) + "\n")
    with pytest.raises(CodesignError, match="empty column label"):
        opensim.load_coordinates(c)


def test_knee_flexion_sign_is_read_from_the_data(tmp_path):
    """gait2392-family files count knee flexion negative, Rajagopal-model files (Moco's 3-D walking
    example) positive: both load to the same canonical (positive) flexion."""
    neg, pos = tmp_path / "gait2392.mot", tmp_path / "rajagopal.mot"
    neg.write_text(_mot_text())
    lines = _mot_text().splitlines()
    hdr = lines.index("endheader")
    labels = lines[hdr + 1].split("\t")
    knees = [labels.index("knee_angle_r"), labels.index("knee_angle_l")]
    for i in range(hdr + 2, len(lines)):
        row = lines[i].split("\t")
        for k in knees:
            row[k] = f"{-float(row[k]):.8f}"
        lines[i] = "\t".join(row)
    pos.write_text("\n".join(lines) + "\n")
    (_, qn), (_, qp) = opensim.load_coordinates(neg), opensim.load_coordinates(pos)
    for k in qn:
        np.testing.assert_allclose(qp[k], qn[k], atol=1e-12)
    assert qp["knee_angle_r"].max() > 50 * DEG


@pytest.mark.slow
def test_file_default_falls_back_where_the_stance_is_inconsistent(tmp_path, monkeypatch):
    """backward_travel: 0 for the built-in gait (its stance foot always moves backwards under the
    pelvis), large for joint angles this body cannot put in double support; a file whose posture
    retarget travels more than MAX_BACKWARD_TRAVEL gets FILE_ADAPTATION_FULL, and says so."""
    from codesign_walk import task as walk_task
    from codesign_walk.normative import FILE_ADAPTATION, FILE_ADAPTATION_FULL
    human = registry.create("humans", "myolegs")          # a required, built-in plugin: no skip
    builtin = WalkTask(trials=1).references(human)[0]
    assert walk_task.backward_travel(builtin, human) == 0.0
    f = tmp_path / "walk.mot"
    f.write_text(_mot_text())
    leaning = WalkTask(reference=str(f), trials=1, adaptation={"tilt_off": -10.0})._base(
        WalkTask(reference=str(f), trials=1, adaptation={"tilt_off": -10.0}).options)[0]
    assert walk_task.backward_travel(leaning, human) > 0.05
    task = WalkTask(reference=str(f), trials=2)
    posture = task._base(task.options, FILE_ADAPTATION)
    travel = walk_task.backward_travel(posture[0], human)
    for limit, expect in ((travel + 1.0, FILE_ADAPTATION), (travel - 1e-6, FILE_ADAPTATION_FULL)):
        monkeypatch.setattr(walk_task, "MAX_BACKWARD_TRAVEL", limit)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            refs = WalkTask(reference=str(f), trials=2)._file_default(
                task.options, human, lambda r: walk_task.no_slip_profile(r, human))
        want = task._base(task.options, expect)
        assert all(np.array_equal(r.coeffs[k], w.coeffs[k]) for r, w in zip(refs, want) for k in w.coeffs)
        assert [r.period for r in refs] == [w.period for w in want]
        full = expect is FILE_ADAPTATION_FULL
        assert ("FILE_ADAPTATION_FULL" in refs[0].name) == full
        assert any("FILE_ADAPTATION_FULL" in str(c.message) for c in caught) == full


def test_trunk_lean_replaces_the_lumbar_offset_of_the_applied_adaptation():
    """trunk_lean_deg on the built-in gait is the adapted gait with lumbar_off = -lean, nothing else."""
    from codesign_walk.normative import ADAPTATION
    from codesign_walk.task import WalkTask
    lean = WalkTask(trials=1, trunk_lean_deg=24)._base(WalkTask(trials=1, trunk_lean_deg=24).options)[0]
    same = WalkTask(trials=1, adaptation={**ADAPTATION, "lumbar_off": -24.0})
    ref = same._base(same.options)[0]
    plain = WalkTask(trials=1)
    base = plain._base(plain.options)[0]
    for t in np.linspace(0, lean.period, 7):
        a, b, c = lean.pose(t).joints, ref.pose(t).joints, base.pose(t).joints
        assert a == pytest.approx(b)
        assert a["lumbar_extension"] == pytest.approx(c["lumbar_extension"] - np.deg2rad(24 - 6.868), abs=1e-6)
        assert a["knee_angle_r"] == pytest.approx(c["knee_angle_r"])
    for bad in (True, "24", 90, float("nan")):
        with pytest.raises(CodesignError, match="trunk_lean_deg"):
            WalkTask(trunk_lean_deg=bad)


# ----------------------------------------------------------------------------- the default start
def test_mid_stance_time_is_where_the_pelvis_is_highest():
    from codesign.interfaces import Reference

    class Bob(Reference):
        period = 1.0

        def __init__(self, peak, with_height=True):
            self.peak, self.with_height = peak, with_height

        def pose(self, t):
            h = {"pelvis_ty": 0.9 + 0.02 * math.cos(2 * math.pi * (t - self.peak))} if self.with_height else {}
            return Pose(joints={}, pelvis=h)

    assert Bob(0.37).mid_stance_time() == pytest.approx(0.37, abs=0.011)
    assert Bob(0.9).mid_stance_time() == pytest.approx(0.9, abs=0.011)
    assert Bob(0.5, with_height=False).mid_stance_time() == 0.0
    # the built-in gait: its highest pelvis is in single support, a fifth to a third into the cycle
    # (or half a cycle later, on the other leg)
    ref = normative_reference(0)
    frac = (ref.mid_stance_time() / ref.period) % 0.5
    assert 0.2 < frac < 0.4, frac
