"""A tracker run in a frame of its own (StationObservations): its derivatives agree with finite
differences, it declares the world gauge it cannot see, and stacked with a run in the world frame
it recovers the station's pose and the arm's geometry as if both runs shared one frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kincal.calibration.identify import Weights, get_error_model
from kincal.calibration.stack import WORLD_GAUGES, analyze_stack, fit_stack
from kincal.instruments import TrackerObservations
from kincal.instruments.station import StationObservations, rigid_fit
from kincal.kinematics.convert import convert
from kincal.kinematics.transforms import exp_so3, make_T, matrix_to_quat
from kincal.measurements import Measurements
from kincal.robots import load_robot
from kincal.robots.workspace import sample_poses
from kincal.sim.errors import perturb_model
from tests.instruments.derivatives import assert_block_derivatives, assert_declared_gauges

#: The second run's frame in the first's: a tracker moved by 0.4 m and turned by ~0.3 rad.
STATION = make_T(exp_so3(np.array([0.1, -0.25, 0.15])), [400.0, -150.0, 80.0])


def _block(cls, true, q, frame, error_model, rng, sigma=0.0, **kw):
    T = frame @ true.fk(q)
    p = T[:, :3, 3] + rng.normal(0.0, sigma, (len(q), 3)) if sigma else T[:, :3, 3]
    quat = matrix_to_quat(T[:, :3, :3]) if error_model != "position" else None
    m = Measurements(q=q, position=p, quaternion=quat, sigma_p=np.full(len(q), 0.01),
                     sigma_r=None if quat is None else np.full(len(q), 1e-5))
    w = Weights.from_measurements(m)
    return cls(m, w.sigma_p, w.sigma_r, get_error_model(error_model), **kw)


@pytest.fixture(scope="module")
def arm():
    robot = load_robot("staubli-tx60")
    rng = np.random.default_rng(3)
    nominal = convert(robot.model, "poe").with_frames(tool=make_T(None, [10.0, -5.0, 80.0]))
    true, _ = perturb_model(nominal, rng=rng)
    return robot, nominal, true, rng


def test_rigid_fit_is_exact_without_noise():
    P = np.random.default_rng(0).normal(0, 300, (8, 3))
    Q = P @ STATION[:3, :3].T + STATION[:3, 3]
    assert np.allclose(rigid_fit(P, Q), STATION, atol=1e-9)


def test_station_derivatives_match_finite_differences(arm):
    robot, nominal, true, rng = arm
    q = sample_poses(robot, 12, rng)
    block = _block(StationObservations, true, q, STATION, "position", rng, station="run2")
    nu = block.nuisance(nominal.fk(q))
    assert nu.names == tuple(f"run2.{a}" for a in ("tx", "ty", "tz", "rx", "ry", "rz"))
    nu = nu.with_values(nu.values + rng.normal(0.0, [1.0] * 3 + [0.01] * 3))  # away from the closed form
    assert_block_derivatives(nominal, block, nu, every=2)


def test_station_pose_rows_derivatives_at_the_truth(arm):
    # the tracker's pose rows take the rotation residual's derivative as the identity, exact where the
    # residual vanishes: checked there (the true arm, the station's closed form on noise-free data)
    robot, nominal, true, rng = arm
    q = sample_poses(robot, 12, rng)
    block = _block(StationObservations, true, q, STATION, "pose", rng)
    nu = block.nuisance(true.fk(q))
    r, _, _ = assert_block_derivatives(true, block, nu, every=2, model_rtol=1e-4, nuisance_rtol=1e-5)
    assert np.abs(r).max() < 1e-6


def test_station_declares_the_world_gauge(arm):
    robot, nominal, true, rng = arm
    q = sample_poses(robot, 15, rng)
    block = _block(StationObservations, true, q, STATION, "position", rng)
    assert block.measured_frames() is None and not block.sees_world
    nu = block.nuisance(true.fk(q))
    assert np.allclose(nu.values[:3], STATION[:3, 3], atol=1e-6)  # the closed form, noise-free
    assert assert_declared_gauges(true, block, nu) == WORLD_GAUGES


def test_a_second_run_in_its_own_frame_gives_the_shared_frame_fit(arm):
    robot, nominal, true, rng = arm
    q1, q2 = sample_poses(robot, 40, rng), sample_poses(robot, 40, rng)
    world = _block(TrackerObservations, true, q1, np.eye(4), "position", rng, sigma=0.01)
    moved = _block(StationObservations, true, q2, STATION, "position", rng, sigma=0.01, station="run2")
    start = nominal.with_frames(base=true.base, tool=true.tool)
    an = analyze_stack(start, [world, moved])
    assert {f"#2.run2.{a}" for a in ("tx", "ty", "tz", "rx", "ry", "rz")} <= set(an.kept)  # block 2's
    sf = fit_stack(start, [world, moved])
    pose = sf.stack.nuisances[1].values
    assert np.allclose(pose[:3], STATION[:3, 3], atol=0.05)
    assert np.allclose(exp_so3(pose[3:]), STATION[:3, :3], atol=1e-4)
    # the same rows with the second run in the world frame: the same geometry
    back = (moved.meas.position - STATION[:3, 3]) @ STATION[:3, :3]  # station → world, row by row
    same = TrackerObservations(Measurements(q=q2, position=back, sigma_p=moved.sigma_p), moved.sigma_p,
                               moved.sigma_r, moved.error_model)
    ref = fit_stack(start, [world, same])
    qv = sample_poses(robot, 30, rng)
    d = sf.model.fk(qv)[:, :3, 3] - ref.model.fk(qv)[:, :3, 3]
    assert np.abs(d).max() < 0.02  # mm: the two fits differ by the station's noise-sized misfit only
    err = np.linalg.norm(sf.model.fk(qv)[:, :3, 3] - true.fk(qv)[:, :3, 3], axis=1)
    assert err.max() < 0.05


def test_a_tree_with_one_run_in_its_own_frame_shares_only_the_torso():
    # the two-arm torso fixture: the left hand's run in the world, the right hand's in a moved frame
    from kincal.calibration.tree import calibrate_tree, tree_of
    from kincal.io.urdf import tree_robots
    from kincal.sim.tree import measure_frame, perturb_tree, sample_joints, tracker_block

    frames = ["hand_left_link", "hand_right_link"]
    robots = tree_robots(Path(__file__).resolve().parents[1] / "reference" / "two_arm_torso.urdf", frames)
    rng = np.random.default_rng(11)
    truth = perturb_tree(tree_of(robots, frames), rng)
    left = measure_frame(truth, frames[0], sample_joints(robots[0], 40, rng), rng, 0.01)
    right = measure_frame(truth, frames[1], sample_joints(robots[1], 40, rng), rng, 0.01)
    moved = Measurements(q=right.q, position=right.position @ STATION[:3, :3].T + STATION[:3, 3],
                         sigma_p=right.sigma_p)
    b = tracker_block(moved)
    station = StationObservations(b.meas, b.sigma_p, b.sigma_r, b.error_model, station="rig2")
    res = calibrate_tree(robots, frames, [tracker_block(left), station], frames)
    assert res.model_rank == res.complete_count == 70
    assert {f"#2.rig2.{a}" for a in ("tx", "ty", "tz", "rx", "ry", "rz")} <= set(res.analysis.kept)
    for c, frame in enumerate(frames):  # both hands in the world (the left run's frame), as the truth
        qv = sample_joints(robots[c], 50, rng)
        err = np.linalg.norm(res.tree.chain(c).fk(qv)[:, :3, 3] - truth.chain(frame).fk(qv)[:, :3, 3], axis=1)
        assert err.max() < 0.05, frame
