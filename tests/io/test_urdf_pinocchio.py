"""URDF in, against Pinocchio (``pin`` from PyPI): kincal's FK of every reference URDF chain, and of a tree
with several frames, equals Pinocchio's to 1e-9 mm. Skipped where ``pinocchio`` is not importable (it is
no dev dependency: the wheels and their cmeel libraries take ~380 MB; docs/trees.md says how to run it).

Pinocchio is a second URDF library, independent of yourdfpy (tests/io/test_urdf.py) and of kincal: its
own parser (urdfdom) and its own spatial algebra."""

from __future__ import annotations

import numpy as np
import pytest

from kincal.calibration import tree_of
from kincal.io.robot_spec import robot_from_spec
from kincal.io.urdf import tree_robots
from tests.io.test_urdf import REFERENCE_URDFS, _samples
from tests.paths import REFERENCE

pin = pytest.importorskip("pinocchio")


def _model(path, tmp_path):
    """Pinocchio's model of a URDF (a xacro expanded by the xacro package first), in metres."""
    path = str(path)
    if path.endswith(".xacro"):
        import xacro

        expanded = tmp_path / "expanded.urdf"
        expanded.write_text(xacro.process_file(path).toxml())
        path = str(expanded)
    model = pin.buildModelFromUrdf(path)
    return model, model.createData()


def _pin_fk(model, data, names, types, q, base, tip) -> np.ndarray:
    """``base_T_tip`` (mm) of Pinocchio for joint values ``q`` (N, n; rad / mm) of the joints ``names``;
    every other joint at its neutral configuration (a continuous joint's (cos, sin) set from its angle)."""
    out = []
    for qi in q:
        x = pin.neutral(model)
        for n, v, t in zip(names, qi, types):
            j = model.joints[model.getJointId(n)]
            if j.nq == 2:  # continuous: (cos θ, sin θ)
                x[j.idx_q:j.idx_q + 2] = np.cos(v), np.sin(v)
            else:
                x[j.idx_q] = v / 1000.0 if t == "P" else v
        pin.framesForwardKinematics(model, data, x)
        T = (data.oMf[model.getFrameId(base)].inverse() * data.oMf[model.getFrameId(tip)]).homogeneous
        T = np.array(T, dtype=float)
        T[:3, 3] *= 1000.0
        out.append(T)
    return np.array(out)


@pytest.mark.parametrize("spec,n,base,tip", REFERENCE_URDFS, ids=[r[0] for r in REFERENCE_URDFS])
def test_fk_equals_pinocchio(spec, n, base, tip, tmp_path):
    robot = robot_from_spec(str(REFERENCE / spec))
    q = _samples(robot, n=100, seed=1)
    model, data = _model(REFERENCE / spec.partition("#")[0], tmp_path)
    ref = _pin_fk(model, data, robot.joint_names, robot.model.joint_types, q, base, tip)
    T = robot.model.fk(q)
    assert np.abs(T[:, :3, 3] - ref[:, :3, 3]).max() < 1e-9
    assert np.abs(T[:, :3, :3] - ref[:, :3, :3]).max() < 1e-12


def test_a_tree_with_several_frames_equals_pinocchio(tmp_path):
    """Both hands and the head of the two-arm torso, one configuration of the whole robot per row: each
    frame's pose from the tree (its chain, the shared torso) against Pinocchio's model of the whole URDF."""
    frames = ("hand_left_link", "hand_right_link", "head_2_link")
    robots = tree_robots(REFERENCE / "two_arm_torso.urdf", frames)
    tree = tree_of(robots, frames)
    rng = np.random.default_rng(2)
    types = dict(zip(tree.tree_joints, tree.joint_types))
    lo = np.concatenate([r.limits[:, 0] for r in robots])
    hi = np.concatenate([r.limits[:, 1] for r in robots])
    names = [j for r in robots for j in r.joint_names]
    bounds = {j: (a, b) for j, a, b in zip(names, lo, hi)}
    Q = np.column_stack([rng.uniform(*bounds[j], 60) for j in tree.tree_joints])
    model, data = _model(REFERENCE / "two_arm_torso.urdf", tmp_path)
    root = robots[0].metadata["urdf_chain"].partition(":")[0]
    for f in frames:
        got = tree.fk(tree.frame_rows(f, Q))
        ref = _pin_fk(model, data, tree.tree_joints, [types[j] for j in tree.tree_joints], Q, root, f)
        assert np.abs(got[:, :3, 3] - ref[:, :3, 3]).max() < 1e-9, f
        assert np.abs(got[:, :3, :3] - ref[:, :3, :3]).max() < 1e-12, f
