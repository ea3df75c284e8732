"""Tests of the frame of three points and the triangle angle (kincal.kinematics.transforms)."""

import numpy as np

from kincal.kinematics.transforms import frame_from_three_points, triangle_min_angle


def test_frame_of_three_points_is_right_handed_and_batched():
    rng = np.random.default_rng(5)
    p1 = rng.normal(0, 500, (2, 4, 3))
    p2 = p1 + [100, 0, 0] + rng.normal(0, 10, (2, 4, 3))
    p3 = p1 + [0, 100, 0] + rng.normal(0, 10, (2, 4, 3))
    R = frame_from_three_points(p1, p2, p3)
    assert R.shape == (2, 4, 3, 3)
    assert np.allclose(np.swapaxes(R, -1, -2) @ R, np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    x = (p2 - p1) / np.linalg.norm(p2 - p1, axis=-1, keepdims=True)
    assert np.allclose(R[..., 0], x)
    # p3 lies in the frame's x-y plane, on the side of +y
    local = np.einsum("...ji,...j->...i", R, p3 - p1)
    assert np.allclose(local[..., 2], 0.0, atol=1e-9) and np.all(local[..., 1] > 0)
    # the batch gives what each triangle gives alone
    flat = frame_from_three_points(p1.reshape(-1, 3), p2.reshape(-1, 3), p3.reshape(-1, 3))
    assert np.array_equal(flat.reshape(R.shape), R)


def test_triangle_min_angle():
    p1, p2 = np.zeros((1, 3)), np.array([[1.0, 0, 0]])
    assert np.allclose(triangle_min_angle(p1, p2, np.array([[0.0, 1, 0]])), np.pi / 4)
    assert np.allclose(triangle_min_angle(p1, p2, np.array([[0.5, np.sqrt(3) / 2, 0]])), np.pi / 3)
    assert triangle_min_angle(p1, p2, np.array([[2.0, 0, 0]]))[0] == 0.0  # collinear
    assert triangle_min_angle(p1, p1, np.array([[0.0, 1, 0]]))[0] == 0.0  # two corners coincide
    assert triangle_min_angle(np.zeros(3), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])).shape == ()
