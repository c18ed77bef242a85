"""Platform core: plugin registry, composition, design vector, straps, CLI errors."""
import json

import mujoco
import numpy as np
import pytest

from codesign import registry
from codesign.sim.compose import Composition
from codesign.design import DesignSpace
from codesign.interfaces import CodesignError
from codesign.analysis.metrics import line_distance_angle
from conftest import run_cli


def test_plugins_json_lists_builtins():
    out = json.loads(run_cli("plugins", "--json").stdout)
    assert {"myofullbody", "myolegs"} <= set(out["humans"])
    assert "openexo" in out["devices"]
    assert {"straps", "weld"} <= set(out["interfaces"])
    assert "pd" in out["controllers"] and "walk" in out["tasks"]
    assert out["devices"]["openexo"]["distribution"].startswith("codesign ")


def test_unknown_device_exits_2_listing_known():
    p = run_cli("simulate", "--device", "nosuch", "--out", "/tmp/never", check=False)
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0, p.stderr
    assert "openexo" in p.stderr and "nosuch" in p.stderr


@pytest.mark.slow
def test_myolegs_counts_and_floor():
    h = registry.create("humans", "myolegs")
    m = h.build_spec().compile()
    assert m.nu == 80 and m.na == 80
    floor = m.geom("floor").id
    assert m.geom_type[floor] == mujoco.mjtGeom.mjGEOM_PLANE and m.geom_pos[floor][2] == 0
    d = mujoco.MjData(m)
    h.set_pose(m, d, h.default_pose())
    mujoco.mj_forward(m, d)
    assert d.ncon >= 4   # both feet on the floor


@pytest.mark.slow
def test_set_pose_satisfies_couplings_and_signs():
    from codesign.interfaces import Pose
    h = registry.create("humans", "myofullbody")
    m = h.build_spec().compile()
    assert m.nu == 416
    d = mujoco.MjData(m)
    h.set_pose(m, d, Pose({"knee_angle_r": 0.8, "hip_flexion_r": 0.4, "shoulder_elevation_l": 0.3},
                          {"pelvis_ty": 0.95, "pelvis_tilt": 0.1}))
    mujoco.mj_forward(m, d)
    eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert np.abs(d.efc_pos[eq]).max() < 1e-9          # coupled joints on their polynomials
    knee, hip = m.body("tibia_r").id, m.body("femur_r").id
    # hip flexion moves the knee forward; the model faces -y
    assert d.xpos[knee][1] < d.xpos[hip][1] - 0.1


@pytest.fixture(scope="module")
def legs_exo_ideal():
    """myolegs + openexo in its ideal fit (hinges built on the wearer's joint axes) + straps."""
    h = registry.create("humans", "myolegs")
    return Composition(h, registry.create("devices", "openexo", fit="ideal"), registry.create("interfaces", "straps"))


@pytest.mark.slow
def test_default_design_is_aligned(legs_exo_ideal):
    m, d = legs_exo_ideal.model, mujoco.MjData(legs_exo_ideal.model)
    legs_exo_ideal.reset(d)
    for p in legs_exo_ideal.ctx.pairs:
        if "adduction" in p.canonical:
            continue  # the passive adduction hinge sits on the lateral module by design
        hj, dj = legs_exo_ideal.ctx.human_joints[p.canonical], m.joint(p.device_joint).id
        dist, ang = line_distance_angle(d.xanchor[hj], d.xaxis[hj], d.xanchor[dj], d.xaxis[dj])
        assert dist < 1e-6 and ang < 1e-6, p


@pytest.mark.slow
def test_structure_moves_both_sides_by_expected_amount(legs_exo_ideal):
    comp = legs_exo_ideal
    m = comp.model
    d = mujoco.MjData(m)
    before = {s: m.body_pos[m.body(f"openexo_hip_{s}").id].copy() for s in "rl"}
    cuff0 = {s: m.body_pos[m.body(f"openexo_thigh_cuff_{s}").id].copy() for s in "rl"}
    assert comp.apply_structure({"hip_module_forward": 0.03, "thigh_cuff_distance": 0.25}) == "in-place"
    g = comp.geometry
    for s in "rl":
        moved = comp.geometry.segment_rot["pelvis"] @ (m.body_pos[m.body(f"openexo_hip_{s}").id] - before[s])
        np.testing.assert_allclose(moved, 0.03 * g.forward, atol=1e-12)
        # the cuff slides 5 cm along the thigh (expressed in the hip module frame)
        np.testing.assert_allclose(np.linalg.norm(m.body_pos[m.body(f"openexo_thigh_cuff_{s}").id] - cuff0[s]),
                                   0.05, atol=1e-9)
    comp.reset(d)
    # the hip hinge now sits 3 cm in front of the human hip axis, both sides
    for s in "rl":
        hj, dj = comp.ctx.human_joints[f"hip_flexion_{s}"], m.joint(f"openexo_hip_flex_{s}").id
        dist, _ = line_distance_angle(d.xanchor[hj], d.xaxis[hj], d.xanchor[dj], d.xaxis[dj])
        assert dist == pytest.approx(0.03, abs=2e-3)
    comp.apply_structure({"hip_module_forward": 0.0, "thigh_cuff_distance": 0.20})


@pytest.mark.slow
def test_in_place_structure_equals_recompile(legs_exo):
    from codesign import registry
    values = {"ankle_module_rotation": 0.2, "shank_cuff_distance": 0.15, "hip_module_up": -0.02}
    fresh = Composition(legs_exo.human, registry.create("devices", "openexo"),
                        registry.create("interfaces", "straps"), structure=values)
    legs_exo.apply_structure(values)
    a, b = legs_exo.model, fresh.model
    np.testing.assert_allclose(a.body_pos, b.body_pos, atol=1e-12)
    np.testing.assert_allclose(a.body_quat, b.body_quat, atol=1e-12)
    da, db = mujoco.MjData(a), mujoco.MjData(b)
    legs_exo.reset(da)
    fresh.reset(db)
    for _ in range(50):
        mujoco.mj_step(a, da)
        mujoco.mj_step(b, db)
    np.testing.assert_allclose(da.qpos, db.qpos, atol=1e-9)
    legs_exo.apply_structure({k: d.default for k in values for d in legs_exo.device.structure_space() if d.name == k})


def test_straps_start_taut_and_tension_only(legs_exo):
    m, d = legs_exo.model, mujoco.MjData(legs_exo.model)
    legs_exo.reset(d)
    ten = legs_exo.interface.tensions(m, d)
    assert (ten > 0).all() and ten.max() < 20           # pretension only
    groups = set(legs_exo.interface.groups())
    assert {"belt", "thigh_r", "thigh_l", "shank_r", "foot_l"} <= groups


def test_out_of_bounds_vector_refused_naming_dimension():
    from codesign_openexo.device import STRUCTURE
    space = DesignSpace(STRUCTURE)
    with pytest.raises(CodesignError) as e:
        space.validate({"thigh_cuff_distance": 0.9})
    msg = str(e.value)
    assert "thigh_cuff_distance" in msg and "[0.1, 0.3]" in msg and "\n" not in msg


@pytest.mark.slow
def test_out_of_bounds_params_cli(tmp_path):
    (tmp_path / "p.json").write_text(json.dumps({"hip_Kpr": 1e6}))
    p = run_cli("simulate", "--human", "myolegs", "--human-controller", "support", "--params",
                tmp_path / "p.json", "--out", tmp_path / "o", check=False)
    assert p.returncode == 2 and "hip_Kpr" in p.stderr and p.stderr.count("\n") == 1


@pytest.mark.slow
def test_weld_interface_holds_at_reset(legs_exo):
    from codesign import registry
    comp = Composition(legs_exo.human, registry.create("devices", "openexo"), registry.create("interfaces", "weld"))
    d = mujoco.MjData(comp.model)
    comp.reset(d)
    eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    weld_rows = np.isin(d.efc_id, [comp.model.equality(f"weld_{g}").id for g in comp.interface.groups()])
    assert np.abs(d.efc_pos[eq & weld_rows]).max() < 1e-9


@pytest.mark.slow
def test_set_pose_resets_unlisted_joints():
    from codesign.interfaces import Pose
    h = registry.create("humans", "myolegs")
    m = h.build_spec().compile()
    d = mujoco.MjData(m)
    h.set_pose(m, d, Pose({"knee_angle_r": 0.8}, {"pelvis_ty": 0.95}))
    h.set_pose(m, d, Pose({}, {"pelvis_ty": 0.95}))
    assert d.qpos[m.joint("knee_angle_r").qposadr[0]] == 0.0


@pytest.mark.slow
def test_set_pose_holds_clipped_coordinates_still():
    """A coordinate beyond its joint range is held at the limit with zero velocity: a reference velocity
    there drove the tracking controller into the limit (the built-in arm swing is half clipped at
    shoulder_elv = 0; fixing this took the built-in gait's 3-cycle screen from 4/4 to 2/4 falls)."""
    from codesign.interfaces import Pose
    h = registry.create("humans", "myolegs")
    m = h.build_spec().compile()
    d = mujoco.MjData(m)
    knee = m.joint("knee_angle_r")
    lo, hi = m.jnt_range[knee.id]
    h.set_pose(m, d, Pose({"knee_angle_r": hi + 0.3, "hip_flexion_r": 0.2}, {"pelvis_ty": 0.95},
                          joint_velocities={"knee_angle_r": 2.0, "hip_flexion_r": 1.5}))
    assert d.qpos[knee.qposadr[0]] == pytest.approx(hi)
    assert d.qvel[knee.dofadr[0]] == 0.0
    assert d.qvel[m.joint("hip_flexion_r").dofadr[0]] == pytest.approx(1.5)   # in range: moves


@pytest.mark.slow
def test_hanging_arm_is_not_pushed_off_the_thorax():
    """myo_sim's thorax-humerus capsules overlap at every swing angle; their explicit pairs are dropped
    (the arm was held 4-5 deg out and could not follow the reference), the forearm pairs are kept."""
    from codesign.interfaces import Pose
    h = registry.create("humans", "myofullbody")
    m = h.build_spec().compile()
    names = [{m.geom(m.pair_geom1[i]).name, m.geom(m.pair_geom2[i]).name} for i in range(m.npair)]
    assert not [n for n in names if any(x.startswith("thorax") for x in n) and any(x.startswith("humerus") for x in n)]
    assert [n for n in names if any(x.startswith("thorax") for x in n) and any(x.startswith("radius") for x in n)]
    d = mujoco.MjData(m)
    h.set_pose(m, d, Pose({"shoulder_elevation_l": 0.0, "shoulder_elevation_r": 0.0}, {"pelvis_ty": 1.2}))
    mujoco.mj_forward(m, d)
    arm = {m.body("humerus_l").id, m.body("humerus_r").id}
    touching = [{m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]} for c in d.contact[:d.ncon]]
    assert not [b for b in touching if b & arm]


@pytest.mark.slow
def test_lumbar_angles_are_torso_relative_to_pelvis():
    """A canonical lumbar angle turns the torso by that angle relative to the pelvis (OpenSim's one
    lumbar joint), although myofullbody spreads it over five coupled vertebrae; the recorder reads the
    canonical angle back."""
    from codesign.interfaces import Pose
    h = registry.create("humans", "myofullbody")
    m = h.build_spec().compile()
    d = mujoco.MjData(m)
    pelvis, torso = m.body("pelvis").id, m.body("torso").id
    for name in ("lumbar_extension", "lumbar_bending", "lumbar_rotation"):
        h.set_pose(m, d, Pose({}, {"pelvis_ty": 1.0}))
        r0 = d.xmat[pelvis].reshape(3, 3).T @ d.xmat[torso].reshape(3, 3)
        h.set_pose(m, d, Pose({name: 0.3}, {"pelvis_ty": 1.0}))
        r = r0.T @ d.xmat[pelvis].reshape(3, 3).T @ d.xmat[torso].reshape(3, 3)
        assert np.degrees(np.arccos((np.trace(r) - 1) / 2)) == pytest.approx(np.degrees(0.3), abs=0.3), name
        j = m.joint(h.joint_map[name])
        assert d.qpos[j.qposadr[0]] / h.joint_sign(name) == pytest.approx(0.3)
        assert 1.1 < 1 / h.joint_sign(name) < 1.9
    assert h.joint_sign("hip_flexion_r") == 1.0


def test_cuff_stiffness_is_the_straps_stiffness_matrix(legs_exo):
    """Moving a cuff by 0.5 mm against its segment changes its straps' net force by -K delta, with
    K = sum_i k u_i u_i^T + (T_i / L_i)(I - u_i u_i^T) over its straps (spring along each strap,
    tension turning with it).  Measured 2026-12-17 on myolegs: 1.9 N/mm along the shank, 11-13 N/mm
    across it (docs/openexo-hardware.md compares them with measured interfaces)."""
    m, d = legs_exo.model, mujoco.MjData(legs_exo.model)
    legs_exo.reset(d)
    straps = legs_exo.interface
    ids = straps._ids(m)
    rows = [i for i, g in enumerate(straps.groups()) if g == "shank_r"]
    tension = straps.tensions(m, d)
    K = np.zeros((3, 3))
    for i in rows:
        _, _, cs, hs, *_ = straps._straps[i]
        v = d.site_xpos[m.site(hs).id] - d.site_xpos[m.site(cs).id]
        L, u = np.linalg.norm(v), v / np.linalg.norm(v)
        T = tension[i]
        K += m.tendon_stiffness[ids[i]] * np.outer(u, u) + T / L * (np.eye(3) - np.outer(u, u))
    root = m.body(legs_exo.prefix + "ankle_r").id
    qa = m.jnt_qposadr[m.body_jntadr[root]]
    tibia = m.body(legs_exo.human.segment_map["tibia_r"]).id
    R = d.xmat[tibia].reshape(3, 3).copy()
    q0, h = d.qpos.copy(), 5e-4
    measured = np.zeros((3, 3))
    for j in range(3):
        f = []
        for sgn in (-1.0, 1.0):
            d.qpos[:] = q0
            d.qpos[qa:qa + 3] += sgn * h * R[:, j]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_tendon(m, d)
            f.append(straps.cuff_forces(m, d)["shank_r"])
        measured[:, j] = -(f[1] - f[0]) / (2 * h)
    np.testing.assert_allclose(measured, K @ R, rtol=0.02, atol=20.0)     # N/m
    local = np.diag(R.T @ K @ R) / 1000.0                                # N/mm in the tibia frame
    axial = int(np.argmax(np.abs(R.T @ (d.xpos[tibia] - d.xpos[m.body(legs_exo.human.segment_map["calcn_r"]).id]))))
    assert 1.0 < local[axial] < 4.0 and all(8.0 < local[k] < 16.0 for k in range(3) if k != axial), local


def test_arm_dimensions_are_left_out_on_a_human_without_arms():
    """On myolegs the OpenExo has no arm modules: their 3 structure dimensions and the PD's 4 elbow
    gains change nothing, so the setup leaves them out of the design space (at their defaults); a
    design file that sets them (written for a body with arms) is accepted and ignored; a name no
    plugin knows is still refused."""
    from codesign import registry
    from codesign.sim.setup import Setup, SetupSpec
    s = Setup(registry.apply_spec_defaults(SetupSpec(human="myolegs", device="openexo", task_options={"trials": 1})))
    arm = {"upperarm_cuff_distance", "forearm_cuff_distance", "arm_module_rotation",
           "elbow_Kpr", "elbow_Kpy", "elbow_Kdr", "elbow_Kdy"}
    assert set(s.inactive) == arm and not arm & set(s.space.names)
    assert len(s.space.subset("structure")) == 6 and len(s.space.subset("control")) == 8
    canon = {p.canonical for p in s.comp.ctx.pairs}
    assert not any(c.startswith("elbow") for c in canon)
    full = s.design({"upperarm_cuff_distance": 0.2, "hip_Kpr": 5.0})
    assert "upperarm_cuff_distance" not in full and full["hip_Kpr"] == 5.0
    with pytest.raises(CodesignError, match="unknown design dimension 'no_such'"):
        s.design({"no_such": 1.0})


@pytest.mark.slow
def test_a_human_with_arms_keeps_every_dimension():
    from codesign import registry
    from codesign.sim.setup import Setup, SetupSpec
    s = Setup(registry.apply_spec_defaults(SetupSpec(human="myofullbody", device="openexo", task_options={"trials": 1})))
    assert not s.inactive and len(s.space) == 21
    assert {"upperarm_cuff_distance", "elbow_Kpr"} <= set(s.space.names)
