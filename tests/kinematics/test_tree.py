"""Kinematic trees (kincal.kinematics.tree): chains from one base, shared joints one set of coordinates."""

from __future__ import annotations

import numpy as np
import pytest

from kincal.io.urdf import tree_robots
from kincal.kinematics import TreeModel, to_zrm
from tests.paths import REFERENCE

URDF = REFERENCE / "two_arm_torso.urdf"
FRAMES = ("hand_left_link", "hand_right_link", "head_2_link")


@pytest.fixture(scope="module")
def robots():
    return tree_robots(URDF, FRAMES)


@pytest.fixture(scope="module")
def tree(robots):
    return TreeModel(tuple(r.model for r in robots), FRAMES, tuple(r.joint_names for r in robots))


def test_shared_coordinates_are_the_base_and_the_torso(tree):
    # base 6 + torso 2 joints × 4 line coordinates, shared by all three chains
    assert set(tree.shared) == {f"base.{c}" for c in ("tx", "ty", "tz", "rx", "ry", "rz")} | {
        f"S{k}.{t}" for k in (1, 2) for t in ("r1", "r2", "t1", "t2")}
    assert all(tree.holders(n) == FRAMES for n in tree.shared)
    # each chain's own joints, M and tool carry its frame
    assert tree.holders("S3.r1@hand_left_link") == ("hand_left_link",)
    assert tree.holders("M.tx@head_2_link") == ("head_2_link",)
    # 16 + 2 joints in all: 4·18 line coordinates, base 6, three M and three tools
    assert len(tree.error_names) == 4 * 18 + 6 + 3 * 12
    assert tree.n_joints == 18
    assert tree.complete_count() == 4 * 18 + 6 * 3
    assert tree.complete_count([True, True, False]) == 4 * 18 + 6 * 3 - 6


def test_rows_name_their_frame_and_match_each_chain(tree, robots):
    rng = np.random.default_rng(0)
    rows, want = [], []
    for c, r in enumerate(robots):
        q = rng.uniform(-1, 1, (7, r.n_joints))
        rows.append(tree.tree_q(c, q))
        want.append(r.model.fk(q))
    got = tree.fk(np.concatenate(rows))
    assert np.abs(got - np.concatenate(want)).max() < 1e-9


def test_jacobian_columns_are_the_global_steps(tree, robots):
    """A global column is the derivative of every chain that holds it (finite differences), zero elsewhere."""
    rng = np.random.default_rng(1)
    q = np.concatenate([tree.tree_q(c, rng.uniform(-1, 1, (4, r.n_joints))) for c, r in enumerate(robots)])
    names = ["S2.r1", "S1.t2", "base.rz", "S4.t1@hand_right_link", "M.tx@head_2_link"]
    cols = [tree.error_names.index(n) for n in names]
    Jp, Jr = tree.jacobian_rows(q, cols)
    h = 1e-6
    for j, g in enumerate(cols):
        d = np.zeros(len(tree.error_names))
        d[g] = h
        fd = (tree.retract(d).fk(q)[:, :3, 3] - tree.retract(-d).fk(q)[:, :3, 3]) / (2 * h)
        assert np.abs(fd - Jp[:, :, j]).max() < 1e-6 * max(np.abs(Jp[:, :, j]).max(), 1.0)
    chain = q[:, -1]
    right_only = names.index("S4.t1@hand_right_link")
    assert np.all(Jp[chain != 1, :, right_only] == 0) and np.abs(Jp[chain == 1, :, right_only]).max() > 0.1


def test_a_step_keeps_the_shared_joints_one_geometry(tree):
    rng = np.random.default_rng(2)
    moved = tree.retract(1e-3 * rng.standard_normal(len(tree.error_names)))
    for m in moved.chains[1:]:
        assert np.abs(m.axis[:2] - moved.chains[0].axis[:2]).max() < 1e-15
        assert np.abs(m.point[:2] - moved.chains[0].point[:2]).max() < 1e-12
        assert np.abs(m.base - moved.chains[0].base).max() < 1e-12
    assert np.abs(moved.chains[0].axis[2] - tree.chains[0].axis[2]).max() > 0  # a chain's own joint moved


def test_chains_that_are_not_one_tree_are_refused(tree, robots):
    bent = tree.chains[1].retract(np.r_[np.zeros(6), 1e-3, np.zeros(len(tree.chains[1].error_names) - 7)])
    with pytest.raises(ValueError, match="share the joint 'torso_1_joint'"):
        tree.with_chains([tree.chains[0], bent, tree.chains[2]])
    with pytest.raises(ValueError, match="POE"):
        TreeModel((to_zrm(robots[0].model),), FRAMES[:1], (robots[0].joint_names,))
    with pytest.raises(ValueError, match="unique"):
        TreeModel(tree.chains[:2], (FRAMES[0], FRAMES[0]), tree.joints[:2])
    with pytest.raises(ValueError, match="last column"):
        tree.fk(np.c_[np.zeros((1, tree.n_joints)), [3.0]])


def test_joint_zeros_are_shared_and_fold_into_the_lines_exactly(tree, robots):
    """``zero.<joint>``: one per tree joint, held by the chains through it; the arm stands at q + zeros, and
    :meth:`TreeModel.folded` moves the later lines and M so that every chain stands there without zeros."""
    rng = np.random.default_rng(3)
    zeros = rng.normal(0, 0.02, tree.n_joints)
    z = tree.with_zeros(zeros)
    assert z.error_names[:len(tree.error_names)] == tree.error_names
    assert z.error_names[len(tree.error_names):] == tuple(f"zero.{j}" for j in tree.tree_joints)
    assert z.holders("zero.torso_2_joint") == FRAMES and z.holders("zero.arm_left_3_joint") == ("hand_left_link",)
    assert "zero.torso_1_joint" in z.shared and "zero.arm_left_3_joint" not in z.shared
    folded = z.folded()
    assert folded.zeros is None and folded.error_names == tree.error_names
    for c, r in enumerate(robots):
        q = rng.uniform(-1, 1, (10, r.n_joints))
        rows = tree.tree_q(c, q)
        shifted = r.model.fk(q + zeros[[tree.tree_joints.index(j) for j in r.joint_names]])
        assert np.abs(z.fk(rows) - shifted).max() < 1e-9  # the arm at q + zeros
        assert np.abs(folded.fk(rows) - shifted).max() < 1e-9  # folded: the same, exactly
    for m in folded.chains[1:]:  # the torso stays one geometry
        assert np.abs(m.axis[:2] - folded.chains[0].axis[:2]).max() < 1e-15


def test_joint_zero_columns_are_the_global_steps(tree, robots):
    rng = np.random.default_rng(4)
    z = tree.with_zeros(rng.normal(0, 0.01, tree.n_joints))
    q = np.concatenate([tree.tree_q(c, rng.uniform(-1, 1, (4, r.n_joints))) for c, r in enumerate(robots)])
    names = ["zero.torso_1_joint", "zero.arm_right_4_joint", "zero.head_2_joint", "S2.r1"]
    cols = [z.error_names.index(n) for n in names]
    Jp, Jr = z.jacobian_rows(q, cols)
    h = 1e-6
    for j, g in enumerate(cols):
        d = np.zeros(len(z.error_names))
        d[g] = h
        fd = (z.retract(d).fk(q)[:, :3, 3] - z.retract(-d).fk(q)[:, :3, 3]) / (2 * h)
        assert np.abs(fd - Jp[:, :, j]).max() < 1e-6 * max(np.abs(Jp[:, :, j]).max(), 1.0), names[j]
    right = names.index("zero.arm_right_4_joint")
    assert np.all(Jp[q[:, -1] != 1, :, right] == 0) and np.abs(Jp[q[:, -1] == 1, :, right]).max() > 1.0
