"""A sensor on one link of the robot measuring the pose of a target on another link.

A camera on a robot's head sees a chessboard held by its hand; a probe on one arm measures a
marker on the other; a wrist camera sees a marker on the torso. Each observation is one
configuration of the whole robot and gives the target frame's pose in the sensor frame,

    ``sensor_T_target = inv(world_T_sensor(q)) @ world_T_target(q)``,

both frames predicted by the model — on a kinematic tree (:class:`~kincal.kinematics.tree.TreeModel`)
each on its own chain. It is an observation of two frames (``frames_per_observation = 2``, as
:mod:`kincal.instruments.pair_distance`): frame 0 is the sensor, frame 1 the target, and the
stack sums both chains' Jacobians in one row block. The sensor's mount on its link and the
target's mount on its link are the two chains' tool frames, already unknowns of the tree: the
instrument has no nuisance of its own.

Residual rows (6 per observation; 3 with ``position_only``)
-----------------------------------------------------------
Position ``(p_meas − p_pred) / σ_p`` (mm, sensor frame), then rotation
``log(R_meas R_predᵀ) / σ_r`` (rad, sensor frame), with ``p_pred = R_sᵀ (p_t − p_s)`` and
``R_pred = R_sᵀ R_t``. By a world-frame step ``(δp, δθ)`` of the target,
``δp_pred = R_sᵀ δp_t`` and ``R_pred`` turns by ``φ = R_sᵀ δθ_t``; by one of the sensor,
``δp_pred = −R_sᵀ δp_s + R_sᵀ [p_t − p_s]× δθ_s`` and ``φ = −R_sᵀ δθ_s``. The rotation rows
change by ``−J_r⁻¹(e) φ`` (``e`` the current rotation residual, ``J_r`` SO(3)'s right Jacobian),
exact to first order at any residual, so the Jacobian equals finite differences also far from
the solution (a camera's board mount starts tens of degrees off).

What it sees
------------
No world: a rigid motion of everything leaves every relative pose as it is (``sees_world``
False), so the base frame is a gauge, held by the stack. Neither does it see what moves the
sensor and the target together: the joints both chains share (a TIAGo's torso lift, between the
base and the fork to head and arm) drop out with the base. What remains is one serial chain
from the sensor through the fork to the target — its joints' axis lines (4 per revolute, 2 per
prismatic joint), the sensor mount and the target mount (6 + 6, less the 6 that the chain's
first and last joint lines absorb): ``4 R + 2 P + 6`` over the joints not shared, 3 fewer with
``position_only`` (:meth:`~kincal.kinematics.tree.TreeModel.relative_count`). Lengths are
measured (``sees_scale``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..kinematics.transforms import log_so3, quat_to_matrix, skew
from .base import Nuisance, Observations, register_instrument

__all__ = ["RelativePoses", "right_jacobian_inverse"]


def right_jacobian_inverse(e: np.ndarray) -> np.ndarray:
    """``J_r⁻¹(e)`` (N, 3, 3) of rotation vectors ``e`` (N, 3): ``log(exp(e) exp(δ)) ≈ e + J_r⁻¹(e) δ``."""
    e = np.asarray(e, dtype=float)
    th = np.linalg.norm(e, axis=-1)
    K = skew(e)
    small = th < 1e-6
    ts = np.where(small, 1.0, th)
    c = np.where(small, 1.0 / 12.0, (1.0 / ts**2) - (1.0 + np.cos(ts)) / (2.0 * ts * np.sin(ts)))
    return np.eye(3) + 0.5 * K + c[:, None, None] * (K @ K)


@register_instrument
@dataclass(frozen=True, eq=False)
class RelativePoses(Observations):
    """Poses (or positions) of a target frame measured in a sensor frame, both on the robot.

    Parameters
    ----------
    q : ndarray, shape (N, 2, n)
        Joint values of each observation for the sensor frame (``[:, 0]``) and the target frame
        (``[:, 1]``): on a tree, :meth:`~kincal.kinematics.tree.TreeModel.frame_rows` of the whole
        robot's joint values, once per frame.
    position_mm : ndarray, shape (N, 3)
        Measured target origin in the sensor frame, mm.
    rotation : ndarray, shape (N, 3, 3), optional
        Measured target orientation in the sensor frame; None: positions only.
    sigma_mm : ndarray, shape (N,)
        σ of each position coordinate, mm.
    sigma_rad : ndarray, shape (N,), optional
        σ of each rotation coordinate, rad (needed with ``rotation``).
    """

    instrument: ClassVar[str] = "relative-pose"
    orientation: ClassVar[bool] = True  # the position rows turn with the sensor frame
    frames_per_observation: ClassVar[int] = 2
    sees_world: ClassVar[bool] = False  # a pose between two frames of the robot is the same in any world

    q: np.ndarray
    position_mm: np.ndarray
    rotation: np.ndarray | None
    sigma_mm: np.ndarray
    sigma_rad: np.ndarray | None = None

    def __post_init__(self):
        q = np.array(self.q, dtype=float)
        p = np.array(self.position_mm, dtype=float)
        if q.ndim != 3 or q.shape[1] != 2 or p.shape != (len(q), 3):
            raise ValueError(f"q {q.shape} (observations, 2, joints) and position_mm {p.shape} (observations, 3) "
                             "disagree")
        s = np.broadcast_to(np.array(self.sigma_mm, dtype=float), (len(q),)).copy()
        R = None
        sr = None
        if self.rotation is not None:
            R = np.array(self.rotation, dtype=float)
            if R.shape != (len(q), 3, 3):
                raise ValueError(f"rotation {R.shape}: expected ({len(q)}, 3, 3)")
            if self.sigma_rad is None:
                raise ValueError("measured rotations need their σ (sigma_rad)")
            sr = np.broadcast_to(np.array(self.sigma_rad, dtype=float), (len(q),)).copy()
            if not np.all(sr > 0):
                raise ValueError("σ of the rotations must be positive")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(p)) and np.all(s > 0)):
            raise ValueError("joint values and positions must be finite, σ positive")
        for a in (q, p, s, R, sr):
            if a is not None:
                a.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "position_mm", p)
        object.__setattr__(self, "rotation", R)
        object.__setattr__(self, "sigma_mm", s)
        object.__setattr__(self, "sigma_rad", sr)

    @classmethod
    def from_quaternions(cls, q, position_mm, quaternion, sigma_mm, sigma_rad=None) -> RelativePoses:
        """Observations with the measured orientations as unit quaternions ``(qw, qx, qy, qz)`` (N, 4),
        or None for positions only."""
        R = None if quaternion is None else quat_to_matrix(np.asarray(quaternion, dtype=float))
        return cls(q, position_mm, R, sigma_mm, None if quaternion is None else sigma_rad)

    @property
    def position_only(self) -> bool:
        """Whether only the target's origin is measured."""
        return self.rotation is None

    @property
    def rows(self) -> int:
        """3 position rows, then 3 rotation rows unless :attr:`position_only`."""
        return 3 if self.position_only else 6

    def row_units(self) -> tuple[str, ...]:
        return ("mm",) * 3 + ("rad",) * (self.rows - 3)

    def row_sigma(self) -> np.ndarray:
        cols = [np.repeat(self.sigma_mm[:, None], 3, axis=1)]
        if not self.position_only:
            cols.append(np.repeat(self.sigma_rad[:, None], 3, axis=1))
        return np.concatenate(cols, axis=1)

    def settings(self) -> dict:
        return {"measures": "position" if self.position_only else "pose", "frames": ["sensor", "target"]}

    def relative(self, T: np.ndarray) -> np.ndarray:
        """The predicted ``sensor_T_target`` (N, 4, 4) of the frames ``T`` (N, 2, 4, 4)."""
        Rs_t = np.swapaxes(T[:, 0, :3, :3], 1, 2)
        out = np.zeros((len(T), 4, 4))
        out[:, :3, :3] = Rs_t @ T[:, 1, :3, :3]
        out[:, :3, 3] = np.einsum("nij,nj->ni", Rs_t, T[:, 1, :3, 3] - T[:, 0, :3, 3])
        out[:, 3, 3] = 1.0
        return out

    def _rotation_error(self, P: np.ndarray) -> np.ndarray:
        return log_so3(self.rotation @ np.swapaxes(P[:, :3, :3], 1, 2))

    def residuals(self, T: np.ndarray, nuisance: Nuisance | None = None) -> np.ndarray:
        P = self.relative(T)
        rp = (self.position_mm - P[:, :3, 3]) / self.sigma_mm[:, None]
        if self.position_only:
            return rp
        return np.concatenate([rp, self._rotation_error(P) / self.sigma_rad[:, None]], axis=1)

    def frame_jacobian(self, T: np.ndarray, nuisance: Nuisance | None = None):
        n, k = len(T), self.rows
        Rs_t = np.swapaxes(T[:, 0, :3, :3], 1, 2)
        d = T[:, 1, :3, 3] - T[:, 0, :3, 3]
        sp = self.sigma_mm[:, None, None]
        A_p = np.zeros((n, 2, k, 3))
        A_r = np.zeros((n, 2, k, 3))
        A_p[:, 0, :3] = Rs_t / sp
        A_r[:, 0, :3] = -(Rs_t @ skew(d)) / sp
        A_p[:, 1, :3] = -Rs_t / sp
        if not self.position_only:
            Ji = right_jacobian_inverse(self._rotation_error(self.relative(T))) @ Rs_t / self.sigma_rad[:, None, None]
            A_r[:, 0, 3:] = Ji
            A_r[:, 1, 3:] = -Ji
        return A_p, A_r

    def target_registration(self, T: np.ndarray) -> np.ndarray:
        """The correction ``C`` (4, 4) of the target's mount that fits the measurements best at the
        predicted frames ``T`` (N, 2, 4, 4) in closed form: ``target_T_target' = C`` from the mean of
        ``inv(world_T_target) world_T_sensor sensor_T_measured`` (the chordal mean of the rotations;
        the translation alone with :attr:`position_only`). A fit's starting mount: a board held by a
        hand starts anywhere."""
        Tt_inv = np.linalg.inv(T[:, 1])
        M = np.tile(np.eye(4), (self.n, 1, 1))
        M[:, :3, 3] = self.position_mm
        if not self.position_only:
            M[:, :3, :3] = self.rotation
        C = Tt_inv @ T[:, 0] @ M
        out = np.eye(4)
        out[:3, 3] = C[:, :3, 3].mean(axis=0)
        if not self.position_only:
            u, _, vt = np.linalg.svd(C[:, :3, :3].sum(axis=0))
            out[:3, :3] = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
        return out
