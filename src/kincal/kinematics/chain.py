"""The compiled kinematic chain shared by every model convention.

Every model (DH, Craig-MDH, Hayati-MDH, ZRM, POE) writes itself as a product of factors::

    world_T_tool(q) = C_0 · J_1(q_1) · C_1 · J_2(q_2) · … · J_n(q_n) · C_n

where each ``C_i`` is a constant transform (base frame, link geometry, tool frame) and
``J_i`` is a rotation about (revolute) or a translation along (prismatic) the local z axis.

Small changes of a model's parameters ("error coordinates") are described by *generators*:
a twist ``(v, ω)`` expressed in the local frame right after some factor, with a coefficient.
A generator placed inside ``C_i`` is carried to the frame right after joint ``i`` by a
constant adjoint, so the whole parameter Jacobian is ``Σ_i Ad(T_i(q)) Ξ_i`` with constant
6×m matrices ``Ξ_i`` — one batched matrix product per joint, for any convention.

The pose Jacobian rows are ``(δp, δθ)``: the change of the tool point position (mm) and the
rotation vector of the orientation change ``δR Rᵀ`` (rad), both in the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import kernel as _kernel
from .transforms import adjoint

__all__ = ["Factor", "const", "joint", "marker", "Chain", "compile_chain", "joint_generators"]


@dataclass(frozen=True)
class Factor:
    """One factor of a chain: a constant transform or a joint.

    ``gens`` are ``(error_index, coefficient, twist)`` with the twist (v, ω) expressed in the
    local frame right after this factor.
    """

    matrix: np.ndarray | None = None
    joint_type: str | None = None  # "R" or "P" for a joint factor
    gens: tuple = ()


def const(matrix: np.ndarray, gens=()) -> Factor:
    """A constant factor (4×4) with optional derivative generators."""
    return Factor(matrix=np.asarray(matrix, dtype=float), gens=tuple(gens))


def joint(joint_type: str, gens=()) -> Factor:
    """A joint factor: revolute ``"R"`` (about local z) or prismatic ``"P"`` (along local z)."""
    if joint_type not in ("R", "P"):
        raise ValueError(f"joint type must be 'R' or 'P', got {joint_type!r}")
    return Factor(joint_type=joint_type, gens=tuple(gens))


def marker(gens) -> Factor:
    """An identity factor that only carries generators (a place in the chain)."""
    return Factor(matrix=np.eye(4), gens=tuple(gens))


_JOINT_TWIST = {"R": np.array([0, 0, 0, 0, 0, 1.0]), "P": np.array([0, 0, 1.0, 0, 0, 0])}


@dataclass(frozen=True, eq=False)
class Chain:
    """A compiled chain: constants ``C_0..C_n``, joint types and generator matrices ``Ξ_0..Ξ_n``."""

    consts: np.ndarray  # (n+1, 4, 4)
    joint_types: tuple[str, ...]
    xi: np.ndarray  # (n+1, 6, m)
    _joint_xi: np.ndarray = field(repr=False, default=None)  # (n+1, 6, n)

    @property
    def n_joints(self) -> int:
        return len(self.joint_types)

    def _frames(self, q: np.ndarray) -> np.ndarray:
        """Top three rows of the tool pose (N, 3, 4)."""
        q = np.asarray(q, dtype=float)
        N = q.shape[0]
        C = self.consts
        A = np.broadcast_to(C[0][:3], (N, 3, 4)).copy()
        cs = np.cos(q), np.sin(q)
        for j, jt in enumerate(self.joint_types):
            _move(A, q, cs, j, jt)
            A = (A.reshape(3 * N, 4) @ C[j + 1]).reshape(N, 3, 4)
        return A

    def _frame_stack(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Top three rows of every frame (n+1, N, 3, 4): frame 0 the world (``[I | 0]``), frame
        i ≥ 1 right after joint i; and of the tool pose (N, 3, 4)."""
        q = np.asarray(q, dtype=float)
        N, n = q.shape[0], self.n_joints
        C = self.consts
        F = np.empty((n + 1, N, 3, 4))
        F[0] = np.eye(3, 4)
        if n == 0:
            return F, np.broadcast_to(C[0][:3], (N, 3, 4)).copy()
        F[1] = C[0][:3]
        cs = np.cos(q), np.sin(q)
        for j, jt in enumerate(self.joint_types):
            _move(F[j + 1], q, cs, j, jt)
            if j + 1 < n:  # frames are contiguous (N, 3, 4) blocks: the product goes straight in
                np.matmul(F[j + 1].reshape(3 * N, 4), C[j + 1], out=F[j + 2].reshape(3 * N, 4))
        return F, (F[n].reshape(3 * N, 4) @ C[n]).reshape(N, 3, 4)

    def _check_q(self, q):
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            q = q[None, :]
        if q.ndim != 2 or q.shape[1] != self.n_joints:
            raise ValueError(f"expected joint array of shape (N, {self.n_joints}), got {np.shape(q)}")
        return q

    def fk(self, q: np.ndarray) -> np.ndarray:
        """World-to-tool transforms (N×4×4, mm) for joint values ``q`` (N×n; rad / mm).

        Runs in the compiled kernel when :func:`kincal.kinematics.kernel.use_kernel` says so
        (numba installed, ``kincal[fast]``); this numpy product is the reference.
        """
        q = self._check_q(q)
        if _kernel.use_kernel(q):
            return _kernel.fk(self.consts, self.joint_types, q)
        return _to_homogeneous(self._frames(q))

    def joint_frames(self, q: np.ndarray) -> np.ndarray:
        """World poses of each joint's frame just before its motion ((N, n, 4, 4)).

        The joint's axis is the frame's z axis and passes through its origin.
        """
        q = self._check_q(q)
        if _kernel.use_kernel(q):
            return _to_homogeneous(_kernel.frames(self.consts, self.joint_types, q))
        F, _ = self._frame_stack(q)
        N = q.shape[0]
        out = np.empty((N, self.n_joints, 4, 4))
        prev = np.broadcast_to(self.consts[0][:3], (N, 3, 4))
        for j in range(self.n_joints):
            out[:, j] = _to_homogeneous(prev)
            if j + 1 < self.n_joints:
                prev = (F[j + 1].reshape(3 * N, 4) @ self.consts[j + 1]).reshape(N, 3, 4)
        return out

    def _jacobian_rows(self, q, xi_all):
        """Position rows (N, 3, m) and rotation rows (N, 3, m) of the pose Jacobian for the
        generator matrices ``xi_all`` (n+1, 6, m): the compiled kernel's when
        :func:`kincal.kinematics.kernel.use_kernel` says so, else the numpy reference below."""
        q = self._check_q(q)
        if _kernel.use_kernel(q):
            return _kernel.jacobian_rows(self.consts, self.joint_types, xi_all, q)
        F, A = self._frame_stack(q)
        p_tool = A[:, :, 3]
        N, K, m = q.shape[0], xi_all.shape[0], xi_all.shape[-1]
        used = np.flatnonzero(xi_all.reshape(K, -1).any(axis=1))
        nu = len(used)
        # A twist (v, ω) at frame i (rotation R_i, origin p_i; frame 0 is the world) moves the tool
        # point by R_i v + (p_i − p_tool) × R_i ω and turns the tool by R_i ω. Summed over the
        # frames that carry generators, as two GEMMs over the stacks S = [R_i … | [p_i − p_tool]× R_i …]
        # (3N × 6·nu) and its left half, built for all those frames at once.
        # S is built frame-major, (block, frame, column; pose, component), so that every fill streams
        # through whole frames of F; the GEMMs take its transpose as it is (BLAS reads either order).
        Fu = F if nu == K else F[used]  # (nu, N, 3, 4)
        R = Fu[..., :3]
        r = Fu[..., 3] - p_tool  # (nu, N, 3)
        St = np.empty((2, nu, 3, N, 3))
        St[0] = R.transpose(0, 3, 1, 2)
        for i in range(3):  # component i of r × (column c of R): r_a R_bc − r_b R_ac, (i, a, b) cyclic
            a, b = (i + 1) % 3, (i + 2) % 3
            St[1, :, :, :, i] = (r[..., a, None] * R[:, :, b] - r[..., b, None] * R[:, :, a]).transpose(0, 2, 1)
        V = xi_all[used, :3].reshape(3 * nu, m)
        W = xi_all[used, 3:].reshape(3 * nu, m)
        S2 = St.reshape(6 * nu, 3 * N).T  # (3N, 6·nu), Fortran order
        Jp = (S2 @ np.concatenate([V, W])).reshape(N, 3, m)
        Jr = (S2[:, :3 * nu] @ W).reshape(N, 3, m)
        return Jp, Jr

    def jacobian_rows(self, q: np.ndarray, columns=None) -> tuple[np.ndarray, np.ndarray]:
        """The pose Jacobian of :meth:`jacobian` as its position rows and rotation rows.

        Parameters
        ----------
        q : (N, n) joint values, rad / mm.
        columns : sequence of int, optional
            Error coordinates to differentiate by, in this order (default all): only these
            columns are computed, and only the frames that carry them take part.

        Returns
        -------
        (Jp, Jr) : (N, 3, m') each — δp of the tool point (mm) and the rotation vector of
            ``δR Rᵀ`` (rad), world frame. ``np.concatenate([Jp, Jr], axis=1)`` is :meth:`jacobian`.
        """
        xi = self.xi if columns is None else self.xi[:, :, np.asarray(columns, dtype=int)]
        return self._jacobian_rows(q, xi)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Pose Jacobian w.r.t. the error coordinates: (N, 6, m); rows δp (mm), δθ (rad), world frame."""
        return np.concatenate(self._jacobian_rows(q, self.xi), axis=1)

    def joint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Pose Jacobian w.r.t. the joint values: (N, 6, n), same rows as :meth:`jacobian`."""
        return np.concatenate(self._jacobian_rows(q, self._joint_xi), axis=1)


def _move(A: np.ndarray, q: np.ndarray, cs: tuple[np.ndarray, np.ndarray], j: int, joint_type: str) -> None:
    """Apply joint ``j``'s motion in place to frames ``A`` (N, 3, 4): rotate about (``"R"``, rad) or
    translate along (``"P"``, mm) each frame's local z axis by ``q[:, j]``; ``cs`` are ``cos(q)``,
    ``sin(q)`` (N, n), taken once for all joints."""
    if joint_type == "R":
        c, s = cs[0][:, j, None], cs[1][:, j, None]
        a0 = A[:, :, 0].copy()
        A[:, :, 0] = c * a0 + s * A[:, :, 1]
        A[:, :, 1] = c * A[:, :, 1] - s * a0
    else:
        A[:, :, 3] += q[:, j, None] * A[:, :, 2]


def _to_homogeneous(A: np.ndarray) -> np.ndarray:
    T = np.zeros(A.shape[:-2] + (4, 4))
    T[..., :3, :] = A
    T[..., 3, 3] = 1.0
    return T


def compile_chain(factors: list[Factor], n_errors: int) -> Chain:
    """Fold constant factors between joints and carry every generator to its joint frame."""
    consts = []
    joint_types = []
    P = np.eye(4)
    blocks = [np.zeros((6, n_errors))]
    for f in factors:
        if f.joint_type is not None:
            consts.append(P)
            joint_types.append(f.joint_type)
            P = np.eye(4)
            blocks.append(np.zeros((6, n_errors)))
        else:
            P = P @ f.matrix
        if f.gens:
            Ad = adjoint(P)
            for idx, coef, twist in f.gens:
                blocks[-1][:, idx] += coef * (Ad @ np.asarray(twist, dtype=float))
    consts.append(P)
    return Chain(np.array(consts), tuple(joint_types), np.array(blocks), joint_generators(joint_types))


def joint_generators(joint_types) -> np.ndarray:
    """Generator matrices (n+1, 6, n) of the joint values: joint j's unit twist at frame j+1."""
    n = len(joint_types)
    joint_xi = np.zeros((n + 1, 6, n))
    for j, jt in enumerate(joint_types):
        joint_xi[j + 1, :, j] = _JOINT_TWIST[jt]
    return joint_xi
