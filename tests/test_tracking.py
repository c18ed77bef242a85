"""The ``tracking`` human controller: box-QP solver, walking on myolegs, the balance aid's bookkeeping,
and use with an exoskeleton in the model."""
import mujoco
import numpy as np
import pytest
from scipy.optimize import lsq_linear

from codesign import registry
from codesign.sim.compose import Composition
from codesign.interfaces import MAJOR_JOINTS, CodesignError
from codesign.humankit import fallen as fell
from codesign_tracking.controller import TrackingController
from codesign_tracking.qp import solve_box_lsq, solve_box_lsq_dual, solve_box_qp

# Measured (myolegs, built-in normative gait, defaults, 0.6 s from t0 = 0): mean major-joint RMS
# 1.07 deg (0.8 s: 1.3 deg); the bound leaves margin for platform differences and reference edits.
WALK_RMS_BOUND_DEG = 3.0


def _random_problem(rng, m, n):
    A = rng.normal(size=(m, n)) * rng.uniform(1, 100)
    b = rng.normal(size=m) * 100
    d = np.full(n, rng.uniform(0.01, 10))
    lo, hi = np.zeros(n), np.ones(n)
    lo[-6:], hi[-6:] = -40.0, 40.0            # like the 6 capped root residuals
    return A, b, d, lo, hi


def _reference_solution(A, b, d, lo, hi):
    aug = np.vstack([A, np.diag(np.sqrt(d))])
    return lsq_linear(aug, np.r_[b, np.zeros(len(d))], bounds=(lo, hi), method="bvls", tol=1e-12).x


def test_box_qp_matches_scipy_bounded_least_squares():
    rng = np.random.default_rng(0)
    for trial in range(30):
        m = int(rng.integers(3, 25))
        A, b, d, lo, hi = _random_problem(rng, m, int(rng.integers(m + 6, 70)))
        ref = _reference_solution(A, b, d, lo, hi)
        H, f = A.T @ A + np.diag(d), -A.T @ b

        def value(x):
            return 0.5 * x @ H @ x + f @ x

        for res in (solve_box_lsq(A, b, d, lo, hi, max_iter=500), solve_box_qp(H, f, lo, hi, max_iter=500),
                    solve_box_lsq_dual(A, b, d, lo, hi, max_iter=500)):
            assert res.converged
            assert np.all(res.x >= lo) and np.all(res.x <= hi)
            # same optimum (the objective is strictly convex, so the minimiser is unique)
            assert value(res.x) <= value(ref) + 1e-9 * abs(value(ref))
            assert np.abs(res.x - ref).max() < 1e-6 * (1 + np.abs(ref).max())


def test_box_qp_warm_start_reuses_the_active_set():
    rng = np.random.default_rng(1)
    A, b, d, lo, hi = _random_problem(rng, 30, 120)
    cold = solve_box_lsq(A, b, d, lo, hi, max_iter=500)
    b2 = b + rng.normal(size=b.size)                # the next control step: a nearby problem
    warm = solve_box_lsq(A, b2, d, lo, hi, x0=cold.x, warm=cold.warm, max_iter=500)
    again = solve_box_lsq(A, b2, d, lo, hi, max_iter=500)
    assert warm.converged and np.allclose(warm.x, again.x, atol=1e-8)
    assert warm.iterations < again.iterations
    # the dual solver warm-starts from the previous multiplier
    cold_d = solve_box_lsq_dual(A, b, d, lo, hi)
    warm_d = solve_box_lsq_dual(A, b2, d, lo, hi, warm=cold_d.warm)
    again_d = solve_box_lsq_dual(A, b2, d, lo, hi)
    assert cold_d.dual.shape == (30,) and warm_d.converged and np.allclose(warm_d.x, again.x, atol=1e-7)
    assert warm_d.iterations < again_d.iterations


@pytest.fixture(scope="module")
def legs():
    human = registry.create("humans", "myolegs")
    ref = registry.create("tasks", "walk").references(human)[0]
    return Composition(human, reference=ref)


def test_registered_as_human_controller():
    c = registry.create("controllers", "tracking")
    assert isinstance(c, TrackingController) and c.role == "human" and c.name == "tracking"
    with pytest.raises(CodesignError, match="unknown option"):
        TrackingController(kpp=1.0)
    with pytest.raises(CodesignError, match="qp must be"):
        TrackingController(qp="osqp")
    with pytest.raises(CodesignError, match="wa_weighting must be"):
        TrackingController(wa_weighting="mass")


@pytest.mark.slow
def test_volume_weighted_effort_is_proportional_to_muscle_volume(legs):
    """wa_weighting 'volume': each muscle's activation penalty is wa x F0 L0 / mean(F0 L0), with
    F0 and L0 as the metabolic model reads them (its muscle mass is F0 L0 x density / sigma)."""
    from codesign.analysis.metabolics import muscle_parameters
    from codesign.sim.rollout import muscle_meta
    m, ctx = legs.model, legs.ctx
    d = mujoco.MjData(m)
    legs.reset(d)
    c = TrackingController(wa=20.0, wa_weighting="volume")
    c.reset(ctx, d, 0.0)
    a = np.asarray(ctx.human_actuators)
    mass = muscle_parameters(muscle_meta(m, a))["mass"]
    w = c.reg[:len(a)]
    assert w.mean() == pytest.approx(20.0) and np.allclose(w, 20.0 * mass / mass.mean())
    assert w.max() / w.min() > 10                    # the muscles differ: the weighting does something
    u = TrackingController(wa=20.0)
    u.reset(ctx, d, 0.0)
    assert np.all(u.reg[:len(a)] == 20.0)


@pytest.mark.slow
def test_fell_helper(legs):
    m, ctx = legs.model, legs.ctx
    d = mujoco.MjData(m)
    legs.reset(d)
    assert not fell(ctx, d)
    d.qpos[2] -= 0.5                                # drop the root half a metre
    mujoco.mj_kinematics(m, d)
    assert fell(ctx, d)


@pytest.mark.slow
def test_walks_myolegs_with_bounded_aid(legs):
    m, ctx = legs.model, legs.ctx
    ctrl = TrackingController()
    d = mujoco.MjData(m)
    legs.reset(d, ctx.reference.pose(0.0))
    ctrl.reset(ctx, d, 0.0)
    root = m.joint(ctx.human.root_joint)
    da = root.dofadr[0]
    root_body = m.jnt_bodyid[root.id]
    caps = np.r_[np.full(3, ctrl.options["force_cap"]), np.full(3, ctrl.options["moment_cap"])]
    scratch = mujoco.MjData(m)
    majors = [c for c in MAJOR_JOINTS if c in ctx.human_joints]
    qadr = np.array([m.jnt_qposadr[ctx.human_joints[c]] for c in majors])
    err, aids = [], []
    steps = int(round(0.6 / m.opt.timestep))
    for k in range(steps):
        t = k * m.opt.timestep
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[6:] = 0.25                   # someone else's entries: must survive
        ctrl(ctx, d, t)
        u = d.ctrl[ctx.human_actuators]
        assert np.all((u >= 0.0) & (u <= 1.0))
        aid = ctrl.aid()
        assert np.all(np.abs(aid) <= caps + 1e-9)
        # the reported world wrench is exactly what went into qfrc_applied on the root DoFs
        R = d.xmat[root_body].reshape(3, 3)
        np.testing.assert_allclose(d.qfrc_applied[da:da + 3], aid[:3], atol=1e-12)
        np.testing.assert_allclose(R @ d.qfrc_applied[da + 3:da + 6], aid[3:], atol=1e-9)
        assert np.all(d.qfrc_applied[6:] == 0.25)
        d.qfrc_applied[6:] = 0.0
        aids.append(aid)
        mujoco.mj_step(m, d)
        assert np.isfinite(d.qacc).all()
        assert not fell(ctx, d), f"fell at t = {t:.3f} s"
        if k % 10 == 9:
            ctx.human.set_pose(m, scratch, ctx.reference.pose(t + m.opt.timestep))
            err.append(d.qpos[qadr] - scratch.qpos[qadr])
    rms = np.sqrt(np.mean(np.square(err), axis=0))
    assert np.degrees(rms.mean()) < WALK_RMS_BOUND_DEG, dict(zip(majors, np.degrees(rms).round(2)))
    aids = np.array(aids)
    assert np.abs(aids).max() > 0.0                 # the aid exists and is used ...
    assert np.sqrt(np.mean(np.sum(aids[:, :3] ** 2, 1))) < np.linalg.norm(caps[:3])   # ... within caps
    assert 1 <= ctrl.extras()["qp_iterations"] <= ctrl.options["qp_iterations"]   # it solved, within its cap


@pytest.mark.slow
def test_dual_qp_plans_converge_and_match_the_active_set(legs):
    """qp="dual": every plan of a myolegs walk converges, and at the first plan (same state, same
    problem) both solvers land on the same activations and aid."""
    m, ctx = legs.model, legs.ctx
    plans = {}
    for solver in ("active_set", "dual"):
        ctrl = TrackingController(qp=solver, init_activation=False, qp_iterations=2000)
        d = mujoco.MjData(m)
        legs.reset(d, ctx.reference.pose(0.0))
        ctrl.reset(ctx, d, 0.0)
        converged = []
        for k in range(int(round(0.2 / m.opt.timestep))):
            d.qfrc_applied[:] = 0.0
            ctrl(ctx, d, k * m.opt.timestep)
            if k == 0:
                plans[solver] = ctrl._u.copy()
            converged.append(bool(ctrl.extras()["qp_converged"]))
            mujoco.mj_step(m, d)
            assert not fell(ctx, d)
        assert all(converged), solver
    np.testing.assert_allclose(plans["dual"], plans["active_set"], atol=1e-6)


@pytest.mark.slow
def test_staged_prediction_is_bit_identical_to_copy_and_step(legs):
    """The one-step prediction reuses the last plan's position/velocity stages when the physics
    reached the same qpos/qvel; the walk must be bit for bit the one a full mj_copyData + mj_step
    prediction gives."""
    m, ctx = legs.model, legs.ctx
    runs = {}
    for staged in (True, False):
        ctrl = TrackingController()
        d = mujoco.MjData(m)
        legs.reset(d, ctx.reference.pose(0.0))
        ctrl.reset(ctx, d, 0.0)
        ctrl._euler = staged
        qs = []
        for k in range(int(round(0.1 / m.opt.timestep))):
            d.qfrc_applied[:] = 0.0
            ctrl(ctx, d, k * m.opt.timestep)
            mujoco.mj_step(m, d)
            qs.append(np.r_[d.qpos, d.qvel, d.act])
        runs[staged] = np.array(qs), ctrl.timing["staged_predictions"], ctrl.timing["calls"]
    (q_fast, n_fast, calls), (q_full, n_full, _) = runs[True], runs[False]
    assert n_full == 0 and n_fast == calls        # every step after reset took the staged path
    assert np.array_equal(q_fast, q_full)


@pytest.mark.slow
def test_with_exoskeleton_writes_only_human_actuators():
    human = registry.create("humans", "myolegs")
    ref = registry.create("tasks", "walk").references(human)[0]
    comp = Composition(human, registry.create("devices", "openexo"), registry.create("interfaces", "straps"),
                       reference=ref)
    m, ctx = comp.model, comp.ctx
    assert ctx.device_actuators.size and ctx.device_dofs.size
    d = mujoco.MjData(m)
    comp.reset(d, ctx.reference.pose(0.0))
    ctrl = TrackingController(control_every=2)
    ctrl.reset(ctx, d, 0.0)
    sentinel = np.linspace(-0.5, 0.5, ctx.device_actuators.size)
    for k in range(100):
        d.ctrl[ctx.device_actuators] = sentinel
        ctrl(ctx, d, k * m.opt.timestep)
        assert np.array_equal(d.ctrl[ctx.device_actuators], sentinel)
        assert np.all(d.qfrc_applied[ctx.device_dofs] == 0.0)
        d.ctrl[ctx.device_actuators] = 0.0          # unpowered exo while it walks
        mujoco.mj_step(m, d)
        assert np.isfinite(d.qacc).all()
    assert not fell(ctx, d)


@pytest.mark.slow
def test_per_axis_aid_caps(legs):
    """force_cap / moment_cap may be given per world axis; each axis stays within its own cap."""
    m, ctx = legs.model, legs.ctx
    caps = np.array([10.0, 30.0, 5.0, 5.0, 2.0, 8.0])
    ctrl = TrackingController(force_cap=list(caps[:3]), moment_cap=list(caps[3:]))
    d = mujoco.MjData(m)
    legs.reset(d, ctx.reference.pose(0.0))
    ctrl.reset(ctx, d, 0.0)
    peak = np.zeros(6)
    for k in range(50):
        d.qfrc_applied[:] = 0.0
        ctrl(ctx, d, k * m.opt.timestep)
        peak = np.maximum(peak, np.abs(ctrl.aid()))
        mujoco.mj_step(m, d)
    assert np.all(peak <= caps + 1e-9), peak
    assert np.any(np.isclose(peak, caps)), peak      # the walk needs the aid: some axis saturates
    with pytest.raises(CodesignError, match="force_cap must be one number or three"):
        TrackingController(force_cap=[1.0, 2.0]).reset(ctx, d, 0.0)
    with pytest.raises(CodesignError, match="moment_cap must be finite and >= 0"):
        TrackingController(moment_cap=-1.0).reset(ctx, d, 0.0)


@pytest.mark.slow
def test_gait_adaptation_search_runs_and_logs(tmp_path):
    """The adaptation search end to end on a tiny budget (myolegs, short episodes): the textbook gait
    is candidate 1, every candidate is logged with what its cost is made of, best.json is the minimum."""
    import json
    from codesign_walk import adapt
    from codesign_walk.normative import IDENTITY
    assert adapt.main(["--out", str(tmp_path), "--budget", "3", "--starts", "1", "--cycles", "0.15",
                       "--workers", "1", "--human", "myolegs"]) == 0
    rows = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert [r["n"] for r in rows] == [1, 2, 3]
    assert rows[0]["adaptation"] == pytest.approx(IDENTITY)
    assert rows[1]["adaptation"] != rows[0]["adaptation"]
    for r in rows:
        assert r["cost"] == pytest.approx(-np.mean(r["walked"]) + 0.5 * r["aid_force_rms_bw"] + 2 * r["joint_rms_rad"])
    best = json.loads((tmp_path / "best.json").read_text())
    assert best["cost"] == min(r["cost"] for r in rows)
    assert (tmp_path / "adapt.png").stat().st_size > 0


@pytest.mark.slow
def test_reused_buffers_leave_no_trace_across_resets(legs):
    """The controller keeps its affine-model buffers (B, K, R) across plans and resets: a controller
    that already ran an episode, reset on the same start, must walk bit for bit like a fresh one."""
    m, ctx = legs.model, legs.ctx

    def walk(ctrl, steps=25):
        d = mujoco.MjData(m)
        legs.reset(d, ctx.reference.pose(0.0))
        ctrl.reset(ctx, d, 0.0)
        out = []
        for k in range(steps):
            d.qfrc_applied[:] = 0.0
            ctrl(ctx, d, k * m.opt.timestep)
            mujoco.mj_step(m, d)
            out.append(np.r_[d.qpos, d.qvel, d.act, ctrl.aid()])
        return np.array(out)

    used = TrackingController()
    walk(used, 40)
    assert np.array_equal(walk(used), walk(TrackingController()))


def test_compiled_least_squares_loop_takes_the_dense_loops_path():
    """The compiled loop (``qp_lsq``) is the same algorithm as the dense active set in numpy: on
    random problems, capped short of convergence or not, the same iteration count and the same x."""
    rng = np.random.default_rng(3)
    for _ in range(60):
        m = int(rng.integers(3, 40))
        A, b, d, lo, hi = _random_problem(rng, m, int(rng.integers(m + 6, 160)))
        cap = int(rng.integers(3, 60))
        lsq = solve_box_lsq(A, b, d, lo, hi, max_iter=cap)
        dense = solve_box_qp(A.T @ A + np.diag(d), -A.T @ b, lo, hi, max_iter=cap)
        assert (lsq.iterations, lsq.converged) == (dense.iterations, dense.converged)
        assert np.abs(lsq.x - dense.x).max() < 1e-7 * (1 + np.abs(dense.x).max())
        assert np.array_equal(lsq.at_lower, dense.at_lower) and np.array_equal(lsq.at_upper, dense.at_upper)
