"""IK on redundant arms keeps the program's redundancy (kinematics/ik.py: reference / weights)."""

from __future__ import annotations

import numpy as np
import pytest

from kincal.kinematics.ik import RELEASED_WEIGHT, redundancy_weights, solve_ik
from kincal.robots import load_robot
from kincal.sim.errors import perturb_model

SCALE = {"R": 1.0, "P": 1e-3}


def _dist(robot, q, ref, w):
    s = np.array([SCALE[t] for t in robot.model.joint_types])
    return np.einsum("kn,n->k", ((q - ref) * s) ** 2, w)


def _self_motion_is_a_local_minimum(robot, model, T, q, ref, w, eps=0.02):
    """Independent check by finite steps along the self-motion: from q ± eps·(null vector), solved
    back onto the target without any reference, the weighted distance is not smaller."""
    J = model.joint_jacobian(q)
    s = np.array([SCALE[t] for t in robot.model.joint_types])
    for k in range(len(q)):
        n = np.linalg.svd(J[k] / s[None, :])[2][-1]  # null direction in scaled joints
        d0 = _dist(robot, q[k:k + 1], ref[k:k + 1], w)[0]
        for sign in (1.0, -1.0):
            back = solve_ik(model, T[k:k + 1], q[k] + sign * eps * n / s, limits=robot.limits)
            if back.ok[0]:
                assert _dist(robot, back.q, ref[k:k + 1], w)[0] >= d0 - 1e-9


def test_panda_keeps_the_programs_joints_when_the_target_is_the_programs_pose():
    robot = load_robot("franka-panda")
    rng = np.random.default_rng(4)
    lo, hi = robot.limits.T
    qp = rng.uniform(lo + 0.2, hi - 0.2, (40, 7))
    T = robot.model.fk(qp)
    seed = np.clip(qp + rng.normal(0, 0.05, qp.shape), lo, hi)
    free = solve_ik(robot.model, T, seed, limits=robot.limits)
    kept = solve_ik(robot.model, T, seed, limits=robot.limits, reference=qp)
    assert free.ok.all() and kept.ok.all()
    # without a reference the self-motion drifts; with it, the program's own joints come back
    assert np.abs(free.q - qp).max() > 1e-3
    near = np.abs(kept.q - qp).max(axis=1) < 1e-6
    assert near.mean() >= 0.9


def test_panda_compensated_joints_are_the_nearest_on_the_self_motion():
    robot = load_robot("franka-panda")
    true, _ = perturb_model(robot.model, rng=np.random.default_rng(5))
    rng = np.random.default_rng(6)
    lo, hi = robot.limits.T
    qp = rng.uniform(lo + 0.3, hi - 0.3, (15, 7))
    T = robot.model.fk(qp)  # the nominal pose of the program, reached on the "true" arm
    w = redundancy_weights(true, qp)
    np.testing.assert_array_equal(w, np.ones((15, 7)))  # a 7R arm: no prismatic joint to hold
    w = w[0]
    free = solve_ik(true, T, qp + 0.05, limits=robot.limits)
    res = solve_ik(true, T, qp, limits=robot.limits, reference=qp, weights=w)
    assert res.ok.all()
    assert np.all(_dist(robot, res.q, qp, w) <= _dist(robot, free.q, qp, w)[free.ok.nonzero()[0]].max() + 1e-12)
    assert np.abs(res.q - qp).max() < 0.05  # a compensation is a small correction of the program
    _self_motion_is_a_local_minimum(robot, true, T, res.q, qp, w)


def test_track_is_held_unless_the_target_needs_it():
    robot = load_robot("staubli-tx60-track")
    rng = np.random.default_rng(7)
    lo, hi = robot.limits.T
    m = np.r_[300.0, np.full(6, 0.3)]
    qp = rng.uniform(lo + m, hi - m, (40, 7))
    wr = redundancy_weights(robot.model, qp)
    held_rows = np.isinf(wr[:, 0])
    assert held_rows.mean() > 0.9 and np.all(wr[:, 1:] == 1.0)  # the 6R arm spans the pose: track held
    qp = qp[held_rows]
    w = wr[0]
    # a SCARA's quill alone moves the tool up and down: never held, even for positions only
    cobra = load_robot("adept-cobra600")
    assert np.all(redundancy_weights(cobra.model, np.array([[0.3, 0.5, 50.0, 0.1]]), position_only=True) == 1.0)
    T = robot.model.fk(qp)
    near = T.copy()
    near[:, :3, 3] += rng.normal(0, 1.0, (len(qp), 3))  # 1 mm corrections: the arm alone reaches them
    held = solve_ik(robot.model, near, qp, limits=robot.limits, reference=qp, weights=w)
    assert held.ok.all()
    np.testing.assert_array_equal(held.q[:, 0], qp[:, 0])  # the track stays exactly where the program put it
    unweighted = solve_ik(robot.model, near, qp, limits=robot.limits)
    assert np.abs(unweighted.q[:, 0] - qp[:, 0]).max() > 1e-3  # (a plain solve moves it)
    qp[:, 0] = rng.uniform(300.0, 1700.0, len(qp))
    far = robot.model.fk(qp)
    far[:, 0, 3] += 1200.0  # 1.2 m along the track: beyond the arm's reach from where it stands
    moved = solve_ik(robot.model, far, qp, limits=robot.limits, reference=qp, weights=w)
    ok = moved.ok
    assert ok.mean() > 0.8
    assert np.all(np.abs(moved.q[ok, 0] - qp[ok, 0]) > 100.0)  # released, it moved
    assert np.all(moved.q[:, 0] >= lo[0]) and np.all(moved.q[:, 0] <= hi[0])
    w_rel = np.r_[RELEASED_WEIGHT, np.ones(6)]
    _self_motion_is_a_local_minimum(robot, robot.model, far[ok][:8], moved.q[ok][:8], qp[ok][:8], w_rel)


def test_reference_shape_and_weights_are_checked():
    robot = load_robot("franka-panda")
    q = np.full((2, 7), -0.5)
    T = robot.model.fk(q)
    with pytest.raises(ValueError, match="reference"):
        solve_ik(robot.model, T, q, reference=np.zeros(6))
    with pytest.raises(ValueError, match="weights"):
        solve_ik(robot.model, T, q, reference=q, weights=np.r_[-1.0, np.ones(6)])
    with pytest.raises(ValueError, match="weights"):
        solve_ik(robot.model, T, q, reference=q, weights=np.ones((3, 7)))
