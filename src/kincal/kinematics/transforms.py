"""Rigid-body transforms, batched over leading axes.

Conventions used throughout kincal
----------------------------------
* Lengths in mm, angles in rad. Degrees appear only at the edges (files, CLI), named ``*_deg``.
* A homogeneous transform ``a_T_b`` (4×4) maps coordinates in frame *b* to frame *a*:
  ``p_a = a_T_b @ p_b``.
* A twist is a 6-vector ``(v, ω)``: linear part first (mm), angular part second (rad).
  ``exp(twist)`` is the matrix exponential of its se(3) matrix.
* Roll-pitch-yaw (``rpy``) angles are about the fixed x, y, z axes: ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
* Quaternions are scalar first, ``(qw, qx, qy, qz)``.

Every function accepts arrays with arbitrary leading (batch) dimensions.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "skew",
    "rotx",
    "roty",
    "rotz",
    "transl",
    "make_T",
    "inv_T",
    "adjoint",
    "exp_so3",
    "log_so3",
    "exp_se3",
    "log_se3",
    "rpy_to_matrix",
    "matrix_to_rpy",
    "quat_to_matrix",
    "matrix_to_quat",
    "rotation_error",
    "is_rigid",
    "perpendicular_basis",
    "cross",
    "rotation_aligning_z",
    "triangle_min_angle",
    "frame_from_three_points",
]


def skew(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix ``[w]×`` of 3-vectors ``w`` (…×3 → …×3×3)."""
    w = np.asarray(w, dtype=float)
    K = np.zeros(w.shape[:-1] + (3, 3))
    K[..., 0, 1] = -w[..., 2]
    K[..., 0, 2] = w[..., 1]
    K[..., 1, 0] = w[..., 2]
    K[..., 1, 2] = -w[..., 0]
    K[..., 2, 0] = -w[..., 1]
    K[..., 2, 1] = w[..., 0]
    return K


def _elementary_rotation(angle, i: int, j: int) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    k = 3 - i - j
    R[..., k, k] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rotx(angle) -> np.ndarray:
    """Rotation matrices about x by ``angle`` rad (…→…×3×3)."""
    return _elementary_rotation(angle, 1, 2)


def roty(angle) -> np.ndarray:
    """Rotation matrices about y by ``angle`` rad (…→…×3×3)."""
    return _elementary_rotation(angle, 2, 0)


def rotz(angle) -> np.ndarray:
    """Rotation matrices about z by ``angle`` rad (…→…×3×3)."""
    return _elementary_rotation(angle, 0, 1)


def make_T(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    """Homogeneous transform(s) from rotation ``R`` (…×3×3) and translation ``p`` (…×3, mm)."""
    if R is None and p is None:
        return np.eye(4)
    shape = (np.asarray(R).shape[:-2] if R is not None else np.asarray(p).shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = np.eye(3) if R is None else R
    if p is not None:
        T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def transl(p) -> np.ndarray:
    """Pure translation transform(s) by ``p`` (…×3, mm)."""
    return make_T(None, np.asarray(p, dtype=float))


def inv_T(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms (…×4×4)."""
    R = T[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    return make_T(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def adjoint(T: np.ndarray) -> np.ndarray:
    """6×6 adjoint of ``T`` acting on twists ``(v, ω)``: ``Ad_T = [[R, [p]R], [0, R]]``."""
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    Ad = np.zeros(T.shape[:-2] + (6, 6))
    Ad[..., :3, :3] = R
    Ad[..., 3:, 3:] = R
    Ad[..., :3, 3:] = skew(p) @ R
    return Ad


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rotation matrix ``exp([w]×)`` of rotation vectors ``w`` (…×3, rad), Rodrigues' formula."""
    w = np.asarray(w, dtype=float)
    th2 = np.sum(w * w, axis=-1)[..., None, None]
    th = np.sqrt(th2)
    small = th2 < 1e-16
    safe = np.where(small, 1.0, th)
    A = np.where(small, 1.0 - th2 / 6.0, np.sin(safe) / safe)
    B = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    K = skew(w)
    return np.eye(3) + A * K + B * (K @ K)


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector (…×3, rad) of rotation matrices ``R``; accurate near 0 and near π."""
    R = np.asarray(R, dtype=float)
    # Via the quaternion: stable over the whole range, including angles close to pi.
    q = matrix_to_quat(R)
    vn = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(vn, q[..., 0])
    small = vn < 1e-12
    scale = np.where(small, 2.0 / np.where(q[..., 0] == 0, 1.0, q[..., 0]), angle / np.where(small, 1.0, vn))
    return q[..., 1:] * scale[..., None]


def _so3_left_jacobian_terms(w):
    th2 = np.sum(w * w, axis=-1)[..., None, None]
    th = np.sqrt(th2)
    small = th2 < 1e-12
    safe = np.where(small, 1.0, th)
    B = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    C = np.where(small, 1.0 / 6.0 - th2 / 120.0, (safe - np.sin(safe)) / (safe**3))
    return B, C


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """Transform ``exp(xi^)`` of twists ``xi = (v, ω)`` (…×6; mm, rad)."""
    xi = np.asarray(xi, dtype=float)
    v, w = xi[..., :3], xi[..., 3:]
    K = skew(w)
    B, C = _so3_left_jacobian_terms(w)
    V = np.eye(3) + B * K + C * (K @ K)
    return make_T(exp_so3(w), np.einsum("...ij,...j->...i", V, v))


def log_se3(T: np.ndarray) -> np.ndarray:
    """Twist ``(v, ω)`` (…×6) with ``exp_se3(xi) == T``."""
    w = log_so3(T[..., :3, :3])
    K = skew(w)
    th2 = np.sum(w * w, axis=-1)[..., None, None]
    th = np.sqrt(th2)
    small = th2 < 1e-12
    safe = np.where(small, 1.0, th)
    # V^{-1} = I - K/2 + D K^2
    D = np.where(small, 1.0 / 12.0 + th2 / 720.0,
                 (1.0 - safe * np.sin(safe) / (2.0 * (1.0 - np.cos(safe)))) / (safe * safe))
    Vinv = np.eye(3) - 0.5 * K + D * (K @ K)
    v = np.einsum("...ij,...j->...i", Vinv, T[..., :3, 3])
    return np.concatenate([v, w], axis=-1)


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation from roll, pitch, yaw (…×3, rad) about fixed x, y, z: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    rpy = np.asarray(rpy, dtype=float)
    return rotz(rpy[..., 2]) @ roty(rpy[..., 1]) @ rotx(rpy[..., 0])


#: Below this |cos(pitch)| the pitch is ±90° to float precision (gimbal lock).
_GIMBAL_COS = 1e-14


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (…×3, rad) of rotation matrices; inverse of :func:`rpy_to_matrix`.

    At pitch ±90° (gimbal lock) only roll ∓ yaw is determined; yaw is then 0 and roll carries the
    rotation, so a frame such as ``Ry(90°)·Rx(30°)`` reads ``(30°, 90°, 0)`` rather than an
    arbitrary split that float noise would pick.
    """
    R = np.asarray(R, dtype=float)
    cos_p = np.hypot(R[..., 0, 0], R[..., 1, 0])
    pitch = np.arctan2(-R[..., 2, 0], cos_p)
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    lock = cos_p < _GIMBAL_COS
    if np.any(lock):
        # Rz(0) Ry(±90°) Rx(r) has R[0,1] = ±sin r and R[1,1] = cos r.
        s = np.sign(-R[..., 2, 0])
        pitch = np.where(lock, s * (np.pi / 2), pitch)
        roll = np.where(lock, np.arctan2(s * R[..., 0, 1], R[..., 1, 1]), roll)
        yaw = np.where(lock, 0.0, yaw)
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_to_matrix(quaternion: np.ndarray) -> np.ndarray:
    """Convert quaternions to rotation matrices.

    Parameters
    ----------
    quaternion : array_like, shape (..., 4)
        Quaternions ``(qw, qx, qy, qz)``, scalar first.  They are normalized
        before conversion, so any non-zero scale is accepted.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        Rotation matrices.  ``R @ v`` rotates a vector by the quaternion, i.e.
        maps coordinates in the rotated (target) frame to the reference frame.

    Raises
    ------
    ValueError
        If the last axis does not have length 4 or a quaternion is zero.
    """
    quat = np.asarray(quaternion, dtype=float)
    if quat.shape[-1:] != (4,):
        raise ValueError(f"quaternions must have shape (..., 4), got {quat.shape}")
    norm = np.linalg.norm(quat, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("cannot convert a zero quaternion to a rotation matrix")
    w, x, y, z = np.moveaxis(quat / norm, -1, 0)
    rot = np.empty(quat.shape[:-1] + (3, 3))
    rot[..., 0, 0] = 1 - 2 * (y * y + z * z)
    rot[..., 0, 1] = 2 * (x * y - w * z)
    rot[..., 0, 2] = 2 * (x * z + w * y)
    rot[..., 1, 0] = 2 * (x * y + w * z)
    rot[..., 1, 1] = 1 - 2 * (x * x + z * z)
    rot[..., 1, 2] = 2 * (y * z - w * x)
    rot[..., 2, 0] = 2 * (x * z - w * y)
    rot[..., 2, 1] = 2 * (y * z + w * x)
    rot[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return rot


def matrix_to_quat(rotation: np.ndarray) -> np.ndarray:
    """Convert rotation matrices to unit quaternions (Shepperd's method).

    The quaternion component with the largest magnitude is computed from the
    diagonal and the others from off-diagonal sums and differences divided by
    it, which keeps the conversion accurate for every rotation, including
    rotations by (nearly) 180°.

    Parameters
    ----------
    rotation : array_like, shape (..., 3, 3)
        Rotation matrices (orthonormality is assumed, not checked).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Unit quaternions ``(qw, qx, qy, qz)``, scalar first, sign-canonical:
        ``qw >= 0``; if ``qw == 0`` the first non-zero of ``qx, qy, qz`` is
        positive.

    Raises
    ------
    ValueError
        If the last two axes are not 3 × 3.
    """
    rot = np.asarray(rotation, dtype=float)
    if rot.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices must have shape (..., 3, 3), got {rot.shape}")
    flat = rot.reshape(-1, 3, 3)
    m = {(i, j): flat[:, i, j] for i in range(3) for j in range(3)}
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    case = np.argmax(np.stack([trace, m[0, 0], m[1, 1], m[2, 2]], axis=-1), axis=-1)
    quat = np.empty((flat.shape[0], 4))

    sel = case == 0  # |qw| largest
    s = 2.0 * np.sqrt(1.0 + trace[sel])
    quat[sel] = np.stack(
        [0.25 * s, (m[2, 1] - m[1, 2])[sel] / s, (m[0, 2] - m[2, 0])[sel] / s, (m[1, 0] - m[0, 1])[sel] / s],
        axis=-1,
    )
    sel = case == 1  # |qx| largest
    s = 2.0 * np.sqrt(1.0 + m[0, 0][sel] - m[1, 1][sel] - m[2, 2][sel])
    quat[sel] = np.stack(
        [(m[2, 1] - m[1, 2])[sel] / s, 0.25 * s, (m[0, 1] + m[1, 0])[sel] / s, (m[0, 2] + m[2, 0])[sel] / s],
        axis=-1,
    )
    sel = case == 2  # |qy| largest
    s = 2.0 * np.sqrt(1.0 + m[1, 1][sel] - m[0, 0][sel] - m[2, 2][sel])
    quat[sel] = np.stack(
        [(m[0, 2] - m[2, 0])[sel] / s, (m[0, 1] + m[1, 0])[sel] / s, 0.25 * s, (m[1, 2] + m[2, 1])[sel] / s],
        axis=-1,
    )
    sel = case == 3  # |qz| largest
    s = 2.0 * np.sqrt(1.0 + m[2, 2][sel] - m[0, 0][sel] - m[1, 1][sel])
    quat[sel] = np.stack(
        [(m[1, 0] - m[0, 1])[sel] / s, (m[0, 2] + m[2, 0])[sel] / s, (m[1, 2] + m[2, 1])[sel] / s, 0.25 * s],
        axis=-1,
    )

    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    w, x, y, z = quat.T
    leading = np.where(w != 0, w, np.where(x != 0, x, np.where(y != 0, y, z)))
    quat[leading < 0] *= -1.0
    return quat.reshape(rot.shape[:-2] + (4,))


def is_rigid(T: np.ndarray, atol: float = 1e-9) -> bool:
    """Whether the 4×4 ``T`` is a proper rigid transform (orthonormal, det +1, last row 0 0 0 1)."""
    T = np.asarray(T, dtype=float)
    R = T[:3, :3]
    # np.allclose's test (rtol 1e-5; atol 1e-8 on the last row), written out: allclose costs ~25 µs
    # a call, and CAL.json writing alone checks a few dozen frames.
    return bool((np.abs(R.T @ R - _EYE3) <= atol + 1e-5 * _EYE3).all() and np.linalg.det(R) > 0
                and (np.abs(T[3] - _LAST_ROW) <= 1e-8 + 1e-5 * _LAST_ROW).all())


_EYE3 = np.eye(3)
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def rotation_error(R_measured: np.ndarray, R_model: np.ndarray) -> np.ndarray:
    """Rotation vector ``log(R_measured R_modelᵀ)`` (…×3, rad), expressed in the common (world) frame."""
    return log_so3(R_measured @ np.swapaxes(R_model, -1, -2))


def perpendicular_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``w1, w2`` with ``(w1, w2, u)`` right-handed orthonormal, smooth in ``u``.

    Deterministic: ``w1`` is the component of the coordinate axis least aligned with ``u``
    orthogonal to ``u``; used to perturb a unit axis on its tangent plane. ``u`` may be a batch
    (…×3); ``w1``, ``w2`` then have its shape.
    """
    u = np.asarray(u, dtype=float)
    shape = u.shape
    u = u.reshape(-1, 3)
    u = u / np.sqrt(np.sum(u * u, axis=1, keepdims=True))
    rows, k = np.arange(len(u)), np.argmin(np.abs(u), axis=1)
    w1 = -u[rows, k, None] * u
    w1[rows, k] += 1.0
    w1 /= np.sqrt(np.sum(w1 * w1, axis=1, keepdims=True))
    return w1.reshape(shape), cross(u, w1).reshape(shape)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` of 3-vectors (…×3), broadcast; ``numpy.cross`` without its per-call overhead
    (it dominates for the few vectors of one chain)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def rotation_aligning_z(u: np.ndarray) -> np.ndarray:
    """A rotation matrix whose third column is the unit vector ``u`` (columns ``w1, w2, u``);
    batched over leading axes of ``u`` (…×3 → …×3×3)."""
    u = np.asarray(u, dtype=float)
    w1, w2 = perpendicular_basis(u)
    return np.stack([w1, w2, u / np.sqrt(np.sum(u * u, axis=-1, keepdims=True))], axis=-1)


def triangle_min_angle(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> np.ndarray:
    """Smallest interior angle (rad) of the triangles ``p1 p2 p3`` (…×3 each → …).

    0 where two corners coincide; near 0 for (nearly) collinear points, where
    :func:`frame_from_three_points` is ill-defined.
    """
    return np.minimum(np.minimum(_angle(p2 - p1, p3 - p1), _angle(p1 - p2, p3 - p2)), _angle(p1 - p3, p2 - p3))


def frame_from_three_points(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> np.ndarray:
    """Orientation of the frame three points span (…×3 each → …×3×3).

    The frame has its origin at ``p1``, its x axis from ``p1`` toward ``p2``, its z axis along
    the normal ``(p2 − p1) × (p3 − p1)`` and ``y = z × x``. The columns of the result are these
    axes in the points' frame, so it maps frame coordinates to the points' frame (with ``p1`` as
    translation). Collinear points give NaN; check :func:`triangle_min_angle` first.
    """
    x_axis = _unit(p2 - p1)
    z_axis = _unit(np.cross(p2 - p1, p3 - p1))
    y_axis = np.cross(z_axis, x_axis)
    return np.stack([x_axis, y_axis, z_axis], axis=-1)


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    # atan2 form: accurate near 0 and 180 degrees; 0 if either vector is zero.
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.einsum("...i,...i->...", u, v))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
