"""A sensor on one link measuring a target on another (kincal.instruments.relative_pose): a camera on a
tree's head link seeing a board on its hand. Derivatives by both frames agree with finite differences
(also far from the solution), the block sees no world, the QR keeps exactly the chain between the two
frames (the shared torso drops out with the base), and a twin's fit recovers the truth to the noise."""

from __future__ import annotations

import numpy as np
import pytest

from kincal.calibration import calibrate_tree, tree_of
from kincal.calibration.stack import WORLD_GAUGES, Stack, _jacobian, gauge_directions, predicted_frames
from kincal.instruments import INSTRUMENT_NAMES, RelativePoses
from kincal.instruments.relative_pose import right_jacobian_inverse
from kincal.io.urdf import tree_robots
from kincal.kinematics.transforms import exp_so3, log_so3
from kincal.sim.tree import measure_relative, perturb_mounts, perturb_tree
from tests.instruments.derivatives import assert_block_derivatives
from tests.paths import REFERENCE

URDF = REFERENCE / "two_arm_torso.urdf"
FRAMES = ("head_2_link", "hand_left_link")  # the camera's link, the board's link


def joints(tree, n, rng):
    lo, hi = -np.ones(tree.n_joints), np.ones(tree.n_joints)
    lo[1], hi[1] = -0.15, 0.7  # torso_2's limits
    return rng.uniform(lo, hi, (n, tree.n_joints))


@pytest.fixture(scope="module")
def twin():
    robots = tree_robots(URDF, FRAMES)
    tree = tree_of(robots, FRAMES)
    rng = np.random.default_rng(3)
    truth = perturb_mounts(perturb_tree(tree, rng), FRAMES, rng, mm=80.0, rad=0.5)
    return robots, tree, truth, rng


def test_registered_and_its_rotation_jacobian_is_exact():
    assert "relative-pose" in INSTRUMENT_NAMES
    rng = np.random.default_rng(0)
    e, d = rng.normal(0, 0.8, (20, 3)), rng.normal(0, 1e-6, (20, 3))
    lhs = log_so3(exp_so3(e) @ exp_so3(d)) - e
    assert np.allclose(lhs, np.einsum("nij,nj->ni", right_jacobian_inverse(e), d), atol=1e-11)


@pytest.mark.parametrize("position_only", [False, True])
def test_derivatives_by_both_frames_match_finite_differences(twin, position_only):
    """At the nominal tree (the mounts tens of degrees off: large residuals), every other global coordinate."""
    _, tree, truth, _ = twin
    rng = np.random.default_rng(1)
    block = measure_relative(truth, *FRAMES, joints(tree, 8, rng), rng, 0.05, 1e-4, position_only)
    r, J, _ = assert_block_derivatives(tree, block, block.nuisance(None), every=2, h=1e-6, model_rtol=1e-5)
    assert np.abs(r).max() > 100  # far from the solution
    assert J.shape == (8 * block.rows, len(tree.error_names))


def test_it_sees_no_world(twin):
    _, tree, truth, _ = twin
    rng = np.random.default_rng(2)
    block = measure_relative(truth, *FRAMES, joints(tree, 20, rng), rng, 0.0, 0.0)
    assert not block.sees_world and block.sees_scale
    stack = Stack((block,), (block.nuisance(None),))
    _, J = _jacobian(truth, stack, None)
    names, G = gauge_directions(truth, stack, J)
    assert names == WORLD_GAUGES
    for g in G.T:  # a rigid motion of the whole robot (its base) changes no relative pose
        assert np.linalg.norm(J @ g) <= 1e-9 * np.abs(J).max() * np.linalg.norm(g)


def test_the_target_mount_is_registered_in_closed_form(twin):
    _, tree, truth, _ = twin
    rng = np.random.default_rng(4)
    block = measure_relative(truth, *FRAMES, joints(tree, 20, rng), rng, 0.0, 0.0)
    c = tree.frame_index(FRAMES[1])
    C = block.target_registration(predicted_frames(truth, block))  # at the truth: nothing to correct
    assert np.allclose(C, np.eye(4), atol=1e-9)
    moved = truth.with_chains([m.with_frames(tool=m.tool @ exp_so3_T([0.4, -1.0, 0.3], [60, 0, -30])) if i == c
                               else m for i, m in enumerate(truth.chains)])
    C = block.target_registration(predicted_frames(moved, block))
    back = moved.chains[c].tool @ C
    assert np.allclose(back, truth.chains[c].tool, atol=1e-8)


def exp_so3_T(w, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = exp_so3(np.asarray(w, dtype=float)), p
    return T


@pytest.mark.parametrize("position_only", [False, True])
def test_a_camera_on_the_head_calibrates_the_chain_to_the_hand(twin, position_only):
    """Perturbed truth (axis lines 0.5 mrad / 0.15 mm, mounts 80 mm / 0.5 rad off), 60 noisy relative poses:
    rank = the chain between the frames (4 · 9 revolute joints + 6, 3 fewer by position), the torso and the
    base held; held-out relative poses (noise-free) within the noise floor."""
    robots, tree, truth, _ = twin
    rng = np.random.default_rng(5)
    sp, sr = 0.05, 1e-4
    cal = measure_relative(truth, *FRAMES, joints(tree, 60, rng), rng, sp, sr, position_only)
    val = measure_relative(truth, *FRAMES, joints(tree, 200, rng), rng, 0.0, 0.0, position_only)
    res = calibrate_tree(robots, FRAMES, [cal], [None], validation=[val], validation_frames=[None])
    count = 4 * 9 + 6 - 3 * position_only
    assert res.complete_count == tree.relative_count(*FRAMES, position_only) == count
    assert res.model_rank == count
    assert set(res.analysis.gauges) == {f"world.{a}" for a in ("tx", "ty", "tz", "rx", "ry", "rz")}
    held = set(res.analysis.redundant)
    assert {"S1.r1", "S1.t1", "S2.r1", "S2.t2"} <= held and all(f"base.{a}" in held for a in ("tx", "rz"))
    assert 0.8 < res.fit.sigma0 < 1.2
    v = res.validation[0]
    assert v["frame"] == "+".join(FRAMES)
    assert v["error_before"]["mm"] > 10 * v["error_after"]["mm"]
    assert v["error_after"]["mm"] < np.sqrt(3) * sp, v  # below one measured position's noise (3 coordinates)
    if not position_only:
        assert v["error_after"]["rad"] < 2 * sr, v


def test_bad_observations_are_refused():
    q = np.zeros((3, 2, 4))
    with pytest.raises(ValueError, match="disagree"):
        RelativePoses(q, np.zeros((2, 3)), None, 1.0)
    with pytest.raises(ValueError, match="sigma_rad"):
        RelativePoses(q, np.zeros((3, 3)), np.tile(np.eye(3), (3, 1, 1)), 1.0)
    with pytest.raises(ValueError, match="positive"):
        RelativePoses(q, np.zeros((3, 3)), None, 0.0)


def test_with_a_tracker_on_the_hand_the_camera_is_placed_in_the_world(twin):
    """Relative poses and a tracker's positions of the hand: the world is seen, rank = the tree's complete
    count (4 · 11 + 6 · 2: the torso too), and the camera — which no tracker sees — is located in the world."""
    from kincal.sim.tree import measure_frame, sample_joints, tracker_block

    robots, tree, truth, _ = twin
    rng = np.random.default_rng(6)
    cam = measure_relative(truth, *FRAMES, joints(tree, 60, rng), rng, 0.05, 1e-4)
    hand = tracker_block(measure_frame(truth, FRAMES[1], sample_joints(robots[1], 40, rng), rng, 0.05))
    res = calibrate_tree(robots, FRAMES, [hand, cam], [FRAMES[1], None])
    assert res.model_rank == res.complete_count == tree.complete_count() == 4 * 11 + 6 * 2
    assert res.analysis.gauges == ()
    held = measure_frame(truth, FRAMES[0], sample_joints(robots[0], 100, rng), rng, 0.0)
    err = {k: np.sqrt(np.mean(np.sum((m.chain(FRAMES[0]).fk(held.q)[:, :3, 3] - held.position) ** 2, axis=1)))
           for k, m in (("before", res.before), ("after", res.tree))}
    assert err["before"] > 0.3 and err["after"] < 0.05, err
