"""Inverse kinematics (kinematics/ik.py): convergence, limits, statuses, branch selection."""

from __future__ import annotations

import numpy as np
import pytest

from kincal.kinematics.ik import branch_seeds, ik_nearest, pose_error, reach_bound, solve_ik
from kincal.kinematics.transforms import rotation_error
from kincal.robots import builtin_names, load_robot

ROBOTS = builtin_names()


def _random_q(robot, n, rng, margin=0.0):
    lo, hi = robot.limits.T
    return rng.uniform(lo + margin, hi - margin, (n, robot.n_joints))


def _well_conditioned(robot, q, floor=0.02):
    """Rows away from singularities (smallest singular value of the scaled joint Jacobian)."""
    J = robot.model.joint_jacobian(q).copy()
    J[:, :3] /= 1000.0
    J[:, :, [t == "P" for t in robot.model.joint_types]] *= 1000.0  # a prismatic column per metre of travel
    return np.linalg.svd(J, compute_uv=False)[:, -1] > floor


@pytest.mark.parametrize("name", ROBOTS)
def test_converges_on_random_reachable_poses(name):
    robot = load_robot(name)
    rng = np.random.default_rng(11)
    q_true = _random_q(robot, 200, rng, margin=0.05)
    q_true = q_true[_well_conditioned(robot, q_true)][:120]
    T = robot.model.fk(q_true)
    seed = np.clip(q_true + rng.normal(0.0, 0.15, q_true.shape), *robot.limits.T)
    res = solve_ik(robot.model, T, seed, limits=robot.limits)
    assert res.ok.mean() >= 0.97
    # Independent check with forward kinematics: the reported errors are the real ones, within 1e-6.
    Tq = robot.model.fk(res.q[res.ok])
    dp = np.linalg.norm(Tq[:, :3, 3] - T[res.ok, :3, 3], axis=1)
    dr = np.linalg.norm(rotation_error(T[res.ok, :3, :3], Tq[:, :3, :3]), axis=1)
    assert dp.max() <= 1e-6 and dr.max() <= 1e-6
    np.testing.assert_allclose(dp, res.position_error_mm[res.ok], atol=1e-12)
    assert robot.within_limits(res.q).all()


def test_newton_step_matches_finite_differences_of_fk():
    """The solver's linearisation (joint Jacobian rows vs pose_error) agrees with FK differences."""
    robot = load_robot("staubli-tx60")
    rng = np.random.default_rng(2)
    q = _random_q(robot, 5, rng, margin=0.2)
    T_ref = robot.model.fk(q)
    J = robot.model.joint_jacobian(q)
    h = 1e-6
    for j in range(robot.n_joints):
        dq = np.zeros_like(q)
        dq[:, j] = h
        # pose_error(target=T(q+h), at q) ≈ J h: the error the solver sees for a small joint change.
        e = pose_error(robot.model, robot.model.fk(q + dq), q)
        np.testing.assert_allclose(e / h, J[:, :, j], atol=1e-5 * np.abs(J).max())
    assert np.allclose(pose_error(robot.model, T_ref, q), 0.0, atol=1e-9)


def test_limits_respected_and_flagged():
    robot = load_robot("staubli-tx60")
    rng = np.random.default_rng(3)
    q_true = _random_q(robot, 40, rng, margin=0.3)
    # Targets that need joint 3 beyond a tightened limit: the solver ends on the limit, flagged.
    limits = robot.limits.copy()
    limits[2] = [q_true[:, 2].min() + 0.2, q_true[:, 2].max() - 0.2]
    outside = (q_true[:, 2] < limits[2, 0] - 0.05) | (q_true[:, 2] > limits[2, 1] + 0.05)
    T = robot.model.fk(q_true)
    res = solve_ik(robot.model, T, np.clip(q_true, *limits.T), limits=limits)
    lo, hi = limits.T
    assert np.all(res.q >= lo - 1e-12) and np.all(res.q <= hi + 1e-12)
    assert outside.any()
    assert set(res.status[outside]) <= {"limit"}
    # Targets inside the limits near a bound (last 10 %) are solved exactly.
    near = ~outside & ((q_true[:, 2] - lo[2] < 0.1 * (hi[2] - lo[2])) | (hi[2] - q_true[:, 2] < 0.1 * (hi[2] - lo[2])))
    if near.any():
        assert res.ok[near].all()


def test_unreachable_target_is_flagged():
    robot = load_robot("ur5e")
    q_ok = np.full((1, 6), 0.4)
    T = robot.model.fk(np.vstack([np.zeros((2, 6)), q_ok]))
    T[:2, 0, 3] += np.array([5000.0, 20000.0])  # 5 m and 20 m off: outside an 850 mm reach
    res = solve_ik(robot.model, T, np.full((3, 6), 0.3), limits=robot.limits)
    assert list(res.status) == ["unreachable", "unreachable", "ok"]
    assert res.position_error_mm[:2].min() > 1000.0


def test_position_only_mode_solves_three_equations_near_the_seed():
    robot = load_robot("kuka-kr6-r900")
    rng = np.random.default_rng(4)
    q_true = _random_q(robot, 50, rng, margin=0.3)
    q_true = q_true[_well_conditioned(robot, q_true)]
    T = robot.model.fk(q_true)
    seed = q_true + rng.normal(0, 0.05, q_true.shape)
    res = solve_ik(robot.model, T, seed, limits=robot.limits, position_only=True)
    assert res.ok.all()
    Tq = robot.model.fk(res.q)
    assert np.linalg.norm(Tq[:, :3, 3] - T[:, :3, 3], axis=1).max() <= 1e-6
    # Minimum-norm steps: the redundant solution stays near its seed.
    assert np.abs(res.q - seed).max() < 0.5


def test_branch_seeds_cover_shoulder_elbow_wrist():
    robot = load_robot("puma560")
    s = np.deg2rad([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
    S = branch_seeds(s, robot.model.joint_types, robot.limits)
    assert S.shape == (8, 6)
    np.testing.assert_allclose(S[0], s)
    assert robot.within_limits(S).all()
    # the wrist flip of the seed: q4 + π (wrapped into ±266°), −q5, q6 + π
    flip = s.copy()
    flip[3] += np.pi
    flip[4] = -flip[4]
    flip[5] += np.pi
    assert np.any(np.all(np.isclose(S, flip), axis=1))


@pytest.mark.parametrize("name", ["staubli-tx60", "puma560", "abb-irb1600"])
def test_branch_finder_returns_the_solution_nearest_the_seed(name):
    robot = load_robot(name)
    rng = np.random.default_rng(5)
    q_true = _random_q(robot, 60, rng, margin=0.2)
    q_true = q_true[_well_conditioned(robot, q_true, 0.05)][:20]
    T = robot.model.fk(q_true)
    # Seeded next to the true configuration: that branch wins, whatever the others are.
    near = ik_nearest(robot.model, T, q_true + 0.02, limits=robot.limits)
    assert near.ok.all()
    np.testing.assert_allclose(near.q, q_true, atol=1e-6)
    # Seeded at its wrist flip: the flipped solution (same pose) is returned, nearer that seed.
    flip = q_true.copy()
    flip[:, 3] += np.pi
    flip[:, 4] *= -1
    flip[:, 5] += np.pi
    res = ik_nearest(robot.model, T, flip, limits=robot.limits)
    ok = res.ok
    assert ok.mean() > 0.9
    d_res = np.linalg.norm(res.q[ok] - flip[ok], axis=1)
    d_true = np.linalg.norm(q_true[ok] - flip[ok], axis=1)
    assert np.all(d_res <= d_true + 1e-9)
    e = pose_error(robot.model, T[ok], res.q[ok])
    assert np.abs(e).max() <= 1e-6


def test_singular_and_beyond_reach_statuses():
    """TX60 stretched upright (q = 0) is its highest point: 0.2 mm above it the solver stalls close by
    at the singular stretched arm ('singular'); 5 mm above it the target is beyond the reach bound."""
    robot = load_robot("staubli-tx60")
    T = robot.model.fk(np.zeros((3, 6)))
    T[0, 2, 3] += 0.2
    T[1, 2, 3] += 5.0
    T[2, 2, 3] -= 5.0  # reachable: bend a little
    res = solve_ik(robot.model, T, np.full((3, 6), 0.1), limits=robot.limits)
    assert list(res.status) == ["singular", "unreachable", "ok"]
    assert 0.1 < res.position_error_mm[0] <= 0.2 + 1e-9


@pytest.mark.parametrize("name", ROBOTS)
def test_reach_bound_is_an_upper_bound(name):
    robot = load_robot(name)
    q = _random_q(robot, 5000, np.random.default_rng(6))
    p = robot.model.fk(q)[:, :3, 3] - robot.model.chain.consts[0][:3, 3]
    reach = np.linalg.norm(p, axis=1).max()
    bound = reach_bound(robot.model, *robot.limits.T)
    # a prismatic travel is added whole, whatever its direction (the SCARA's quill is vertical, its reach horizontal)
    assert reach <= bound < (1.25 if "P" not in robot.model.joint_types else 1.5) * reach


def test_controller_joints_with_coupling():
    """FANUC's J2/J3 coupling: solved in controller joints, the limits hold there, FK agrees in model joints."""
    robot = load_robot("fanuc-r2000ic-165f")
    assert not robot.controller.is_identity
    rng = np.random.default_rng(9)
    lo, hi = robot.limits.T
    q_ctrl = rng.uniform(lo + 0.05, hi - 0.05, (300, 6))
    q_ctrl = q_ctrl[_well_conditioned(robot, robot.to_model_joints(q_ctrl))][:60]
    T = robot.model.fk(robot.to_model_joints(q_ctrl))
    seed = np.clip(q_ctrl + rng.normal(0, 0.1, q_ctrl.shape), lo, hi)
    res = solve_ik(robot.model, T, seed, limits=robot.limits, joint_map=robot.controller)
    assert res.ok.mean() >= 0.95
    assert robot.within_limits(res.q).all()
    e = pose_error(robot.model, T[res.ok], robot.to_model_joints(res.q[res.ok]))
    assert np.abs(e).max() <= 1e-6
    # A tightened controller limit on J3 binds in controller joints, not in model joints.
    lim = robot.limits.copy()
    lim[2] = [q_ctrl[:, 2].min() + 0.3, q_ctrl[:, 2].max() - 0.3]
    res = solve_ik(robot.model, T, np.clip(q_ctrl, *lim.T), limits=lim, joint_map=robot.controller)
    assert np.all(res.q[:, 2] >= lim[2, 0] - 1e-12) and np.all(res.q[:, 2] <= lim[2, 1] + 1e-12)
    outside = (q_ctrl[:, 2] < lim[2, 0] - 0.05) | (q_ctrl[:, 2] > lim[2, 1] + 0.05)
    assert outside.any() and set(res.status[outside]) <= {"limit"}
