"""The faster paths give what the reference paths give.

* ``Chain.jacobian_rows(q, columns)``: the selected columns of the full pose Jacobian, which
  tests/kinematics/test_models.py checks against finite differences;
* the identification's normal equations from row groups equal ``JᵀJ`` / ``Jᵀr`` of the whole
  weighted Jacobian (``identification_jacobian``);
* the Cholesky solve without scipy equals a general solve, and refuses what is not positive definite;
* robot files parsed with libyaml's event source equal PyYAML's pure-Python reading, line map included.
"""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
import yaml

from kincal.calibration import identify
from kincal.calibration.identify import Weights, identification_jacobian, residuals
from kincal.robots import builtin_names, load_robot
from kincal.sim.simulate import simulate_sets


@pytest.mark.parametrize("name", ["staubli-tx60", "puma560", "ur5e"])
def test_jacobian_rows_are_the_selected_columns(name):
    model = load_robot(name).model
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, (7, model.n_joints))
    J = model.jacobian(q)
    m = J.shape[-1]
    for cols in (None, [0, 1, 2, 3, 4, 5], [m - 1, m - 2], list(rng.permutation(m)[:9]), [7]):
        Jp, Jr = model.chain.jacobian_rows(q, cols)
        ref = J if cols is None else J[:, :, cols]
        np.testing.assert_allclose(Jp, ref[:, :3], rtol=0, atol=1e-12 * np.abs(J).max())
        np.testing.assert_allclose(Jr, ref[:, 3:], rtol=0, atol=1e-12)


@pytest.mark.parametrize("error_model", ["pose", "position", "paper12"])
def test_normal_equations_from_row_groups(error_model):
    robot = load_robot("staubli-tx60")
    (meas,), _ = simulate_sets(robot, [30], seed=2)
    model = identify.register_rig(robot.model, meas)  # the frames of a real identification
    w = Weights.from_measurements(meas)
    k = {"pose": 6, "position": 3, "paper12": 12}[error_model]
    cols = np.array([0, 3, 8, 13, 21, 40, 44])
    pose_w = np.random.default_rng(1).uniform(0.2, 1.0, meas.n_poses)
    r = residuals(model, meas, w, error_model)
    JtJ, g = identify._normal_equations(model, meas, w, k, cols, pose_w, r)
    A = identification_jacobian(model, meas, w, error_model)[:, :, cols]  # (N, k, m), prediction
    Aw = (A * np.sqrt(pose_w)[:, None, None]).reshape(-1, len(cols))
    np.testing.assert_allclose(JtJ, Aw.T @ Aw, rtol=1e-12, atol=1e-12 * np.abs(Aw.T @ Aw).max())
    g_ref = -Aw.T @ (r * np.sqrt(pose_w)[:, None]).reshape(-1)
    np.testing.assert_allclose(g, g_ref, rtol=1e-11, atol=1e-12 * np.abs(g_ref).max())


def test_cholesky_solve():
    rng = np.random.default_rng(0)
    B = rng.normal(size=(40, 12))
    A = B.T @ B + 1e-3 * np.eye(12)
    b = rng.normal(size=12)
    np.testing.assert_allclose(identify._cholesky_solve(A, b), np.linalg.solve(A, b), rtol=1e-10)
    with pytest.raises(np.linalg.LinAlgError):
        identify._cholesky_solve(A - 2 * np.abs(np.linalg.eigvalsh(A)).max() * np.eye(12), b)
    with pytest.raises(np.linalg.LinAlgError):
        identify._cholesky_solve(np.full((3, 3), np.nan), b[:3])


@pytest.mark.parametrize("name", builtin_names())
def test_robot_files_parse_as_with_pure_python_yaml(name):
    from kincal.robots import safe_load

    text = (resources.files("kincal.robots") / "data" / f"{name}.yaml").read_text(encoding="utf-8")
    lines: dict = {}
    data = safe_load.parse_yaml(text, name, lines)
    assert data == yaml.load(text, Loader=yaml.SafeLoader)
    assert lines == safe_load._key_lines(yaml.compose(text, Loader=yaml.SafeLoader)) and len(lines) > 20


def test_is_rigid_agrees_with_allclose_reference():
    # is_rigid writes np.allclose's test out for speed; it must decide exactly as allclose does,
    # near the tolerance, with flipped rotations and with non-finite entries.
    from kincal.kinematics.transforms import exp_so3, is_rigid

    def reference(T, atol=1e-9):
        R = T[:3, :3]
        return bool(np.allclose(R.T @ R, np.eye(3), atol=atol) and np.linalg.det(R) > 0
                    and np.allclose(T[3], [0, 0, 0, 1]))

    rng = np.random.default_rng(5)
    decided = []
    for _ in range(600):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = exp_so3(rng.normal(size=3)), 100 * rng.normal(size=3)
        T += rng.choice([0.0, 1e-12, 1e-10, 1e-9, 1e-8, 1e-6]) * rng.normal(size=(4, 4))
        if rng.random() < 0.1:
            T[rng.integers(4), rng.integers(4)] = rng.choice([np.nan, np.inf, -np.inf])
        if rng.random() < 0.1:
            T[:3, :3] *= -1
        assert is_rigid(T) == reference(T) and is_rigid(T, atol=1e-6) == reference(T, atol=1e-6)
        decided.append(is_rigid(T))
    assert 0.2 < np.mean(decided) < 0.8  # both answers are exercised
