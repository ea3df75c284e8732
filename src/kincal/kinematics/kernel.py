"""Optional compiled kernels (numba, ``pip install 'kincal[fast]'``): batched FK, joint and parameter Jacobians.

:class:`kincal.kinematics.chain.Chain` computes its forward kinematics and pose Jacobians with a
pure-numpy product of factors; that path is the reference every kernel here is tested against
(``tests/test_kernel.py``, to ~1e-13 relative). With numba installed, :func:`use_kernel` is the
one dispatch point that decides whether a call goes here instead (large batches, or any batch
once the kernels are loaded in the process), so every user of ``Chain`` — identification, the
simulator, pose planning, IK — takes the kernel without a line of its own.

How the kernels are written, and why:

* **Structure of arrays over poses, poses in the innermost loop.** The chain is walked for a
  block of :data:`BLOCK` poses at a time; the 3×4 frame of every pose of the block lives in a
  (12, BLOCK) scratch array that stays in the L1 cache, and every joint's step is one loop over
  the block's poses with the joint's constants (the 12 numbers of ``C_i``) hoisted out of it. That
  loop has no branches and no per-pose 4×4 temporaries, so LLVM turns it into SIMD code.
* **Sines and cosines in the kernel.** libm's ``sin``/``cos`` are opaque calls that stop the
  loop from vectorising (and were most of the old kernel's time); :func:`_sincos` is a
  branch-free Cody–Waite reduction to [−π/4, π/4] (π/2 in three parts, so the reduction is exact
  for any angle a robot reaches) and Taylor polynomials through x¹⁷ / x¹⁶, whose truncation
  error (< 1e-19) is far below rounding. Accuracy is tested against numpy's ``sin``/``cos``.
* **fastmath without reassociation.** ``contract`` (fused multiply-add), ``nsz`` and ``arcp`` are
  allowed; ``reassoc`` is not, because it would let the compiler fold the three-part reduction
  back into one rounded constant. No loop here is a reduction over poses, so vectorisation does
  not need it.
* **Jacobians from the frames that carry generators.** A twist (v, ω) at frame i moves the tool
  point by ``R_i v + (p_i − p_tool) × R_i ω`` and turns it by ``R_i ω``; the kernel keeps the
  frames that carry generators while it walks a block, then adds these terms for only the
  (frame, column) pairs whose generators are non-zero, pose by pose into the contiguous rows of
  the output. The joint Jacobian is the same kernel with the joint generators.

The machine code is cached on disk (``cache=True``), so only the first use on a machine compiles
it; numba itself is imported only on the first call that takes a kernel (never by ``kincal``'s
start-up, nor by a command whose batches stay below :data:`MIN_POSES`). ``KINCAL_KERNEL=numpy``
turns the kernels off, ``KINCAL_KERNEL=always`` uses them for every batch (the test suite runs
both ways).
"""

from __future__ import annotations

import functools
import importlib.util
import math
import os
import sys

import numpy as np

__all__ = ["MIN_POSES", "BLOCK", "ENV_VAR", "available", "loaded", "use_kernel", "fk", "frames",
           "jacobian_rows", "sincos"]

#: Smallest batch (poses) that loads the kernels; once loaded they serve batches of any size.
MIN_POSES = 20_000
#: Poses per block of the structure-of-arrays walk (the scratch frames stay in L1).
BLOCK = 128
#: ``numpy`` here keeps every call on the numpy path, ``always`` sends every batch to the kernels.
ENV_VAR = "KINCAL_KERNEL"

# fastmath flags: fused multiply-add and sign-of-zero / reciprocal freedoms, no reassociation.
_FASTMATH = {"contract", "nsz", "arcp"}

# π/2 in three parts: _PIO2_1 has 30 significant bits and _PIO2_2 the next 23, so k·_PIO2_1 and
# k·_PIO2_2 are exact for |k| < 2^23 (angles up to ~13 million rad); _PIO2_3 is the rest of π/2.
_PIO2 = math.pi / 2
_PIO2_1 = math.ldexp(float(round(math.ldexp(_PIO2, 29))), -29)
_PIO2_2 = _PIO2 - _PIO2_1
_PIO2_3 = 6.123233995736766e-17  # π/2 − fl(π/2)
_TWO_OVER_PI = 2.0 / math.pi
# Taylor coefficients (−1)^k / (2k+1)! and (−1)^k / (2k)!, k = 1..8.
_S = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 9))
_C = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(1, 9))


def _mode() -> str:
    return os.environ.get(ENV_VAR, "").strip().lower()


def available() -> bool:
    """Whether the compiled kernels can be used: numba importable and not turned off by ``KINCAL_KERNEL``."""
    if _mode() == "numpy":
        return False
    return _numba_installed()


@functools.cache
def _numba_installed() -> bool:
    return importlib.util.find_spec("numba") is not None


def loaded() -> bool:
    """Whether the kernels are already loaded (compiled or read from numba's cache) in this process."""
    return _compiled.cache_info().currsize > 0


def use_kernel(n_poses: int) -> bool:
    """The dispatch rule of :class:`~kincal.kinematics.chain.Chain`: take the kernel for a batch of
    ``n_poses``? Yes when the kernels are available and either the batch has :data:`MIN_POSES`
    poses or more (worth importing numba for) or they are loaded already (then any size gains).
    ``KINCAL_KERNEL=always`` takes them for every batch (``numpy``: never)."""
    return available() and (n_poses >= MIN_POSES or loaded() or _mode() == "always")


@functools.cache
def _compiled():
    if "numba" not in sys.modules:
        import numba  # noqa: F401  (imported here only: a few tenths of a second)
    import numba

    njit = functools.partial(numba.njit, cache=True, nogil=True, fastmath=_FASTMATH, error_model="numpy")
    s1, s2, s3, s4, s5, s6, s7, s8 = _S
    c1, c2, c3, c4, c5, c6, c7, c8 = _C
    pio2_1, pio2_2, pio2_3, two_over_pi = _PIO2_1, _PIO2_2, _PIO2_3, _TWO_OVER_PI

    @njit(inline="always")
    def sincos_one(x):  # pragma: no cover - compiled
        k = math.floor(x * two_over_pi + 0.5)
        r = ((x - k * pio2_1) - k * pio2_2) - k * pio2_3
        z = r * r
        sr = r + r * z * (s1 + z * (s2 + z * (s3 + z * (s4 + z * (s5 + z * (s6 + z * (s7 + z * s8)))))))
        cr = 1.0 + z * (c1 + z * (c2 + z * (c3 + z * (c4 + z * (c5 + z * (c6 + z * (c7 + z * c8)))))))
        quadrant = int(k) & 3
        s = cr if quadrant & 1 else sr
        c = sr if quadrant & 1 else cr
        if quadrant == 1 or quadrant == 2:
            c = -c
        if quadrant >= 2:
            s = -s
        return s, c

    @njit
    def sincos_array(x, s_out, c_out):  # pragma: no cover - compiled
        for i in range(x.shape[0]):
            s_out[i], c_out[i] = sincos_one(x[i])

    @njit(inline="always")
    def start_block(C0, F, m):  # pragma: no cover - compiled
        for r in range(3):
            for c in range(4):
                v = C0[r, c]
                for p in range(m):
                    F[4 * r + c, p] = v

    @njit(inline="always")
    def load_block(q, start, m, prismatic, qb, sb, cb):  # pragma: no cover - compiled
        """The block's joint values transposed into qb (n, BLOCK) (poses innermost), and the
        sines and cosines of its revolute ones into sb, cb: one vectorised pass per joint, apart
        from the frame products (which then vectorise as well)."""
        n = q.shape[1]
        for p in range(m):
            for j in range(n):
                qb[j, p] = q[start + p, j]
        for j in range(n):
            if not prismatic[j]:
                qj, sj, cj = qb[j], sb[j], cb[j]
                for p in range(m):
                    sj[p], cj[p] = sincos_one(qj[p])

    @njit(inline="always")
    def joint_step(F, qj, sj, cj, m, prismatic, M):  # pragma: no cover - compiled
        """F ← F · J(q_j) · M on every pose of the block: the joint's motion (about / along the
        local z axis) and then the constant factor M (affine, its last row 0 0 0 1), in one pass."""
        m00, m01, m02, m03 = M[0, 0], M[0, 1], M[0, 2], M[0, 3]
        m10, m11, m12, m13 = M[1, 0], M[1, 1], M[1, 2], M[1, 3]
        m20, m21, m22, m23 = M[2, 0], M[2, 1], M[2, 2], M[2, 3]
        if prismatic:
            for p in range(m):
                x = qj[p]
                a0, a1, a2 = F[0, p], F[1, p], F[2, p]
                a3 = F[3, p] + x * a2
                F[0, p] = a0 * m00 + a1 * m10 + a2 * m20
                F[1, p] = a0 * m01 + a1 * m11 + a2 * m21
                F[2, p] = a0 * m02 + a1 * m12 + a2 * m22
                F[3, p] = a0 * m03 + a1 * m13 + a2 * m23 + a3
                a0, a1, a2 = F[4, p], F[5, p], F[6, p]
                a3 = F[7, p] + x * a2
                F[4, p] = a0 * m00 + a1 * m10 + a2 * m20
                F[5, p] = a0 * m01 + a1 * m11 + a2 * m21
                F[6, p] = a0 * m02 + a1 * m12 + a2 * m22
                F[7, p] = a0 * m03 + a1 * m13 + a2 * m23 + a3
                a0, a1, a2 = F[8, p], F[9, p], F[10, p]
                a3 = F[11, p] + x * a2
                F[8, p] = a0 * m00 + a1 * m10 + a2 * m20
                F[9, p] = a0 * m01 + a1 * m11 + a2 * m21
                F[10, p] = a0 * m02 + a1 * m12 + a2 * m22
                F[11, p] = a0 * m03 + a1 * m13 + a2 * m23 + a3
        else:
            for p in range(m):
                s, c = sj[p], cj[p]
                b0, b1, a2, a3 = F[0, p], F[1, p], F[2, p], F[3, p]
                a0 = c * b0 + s * b1
                a1 = c * b1 - s * b0
                F[0, p] = a0 * m00 + a1 * m10 + a2 * m20
                F[1, p] = a0 * m01 + a1 * m11 + a2 * m21
                F[2, p] = a0 * m02 + a1 * m12 + a2 * m22
                F[3, p] = a0 * m03 + a1 * m13 + a2 * m23 + a3
                b0, b1, a2, a3 = F[4, p], F[5, p], F[6, p], F[7, p]
                a0 = c * b0 + s * b1
                a1 = c * b1 - s * b0
                F[4, p] = a0 * m00 + a1 * m10 + a2 * m20
                F[5, p] = a0 * m01 + a1 * m11 + a2 * m21
                F[6, p] = a0 * m02 + a1 * m12 + a2 * m22
                F[7, p] = a0 * m03 + a1 * m13 + a2 * m23 + a3
                b0, b1, a2, a3 = F[8, p], F[9, p], F[10, p], F[11, p]
                a0 = c * b0 + s * b1
                a1 = c * b1 - s * b0
                F[8, p] = a0 * m00 + a1 * m10 + a2 * m20
                F[9, p] = a0 * m01 + a1 * m11 + a2 * m21
                F[10, p] = a0 * m02 + a1 * m12 + a2 * m22
                F[11, p] = a0 * m03 + a1 * m13 + a2 * m23 + a3

    @njit(inline="always")
    def motion_step(F, qj, sj, cj, m, prismatic):  # pragma: no cover - compiled
        """F ← F · J(q_j) alone (the Jacobian needs the frame right after the joint's motion)."""
        if prismatic:
            for p in range(m):
                x = qj[p]
                F[3, p] += x * F[2, p]
                F[7, p] += x * F[6, p]
                F[11, p] += x * F[10, p]
        else:
            for p in range(m):
                s, c = sj[p], cj[p]
                b0, b1 = F[0, p], F[1, p]
                F[0, p] = c * b0 + s * b1
                F[1, p] = c * b1 - s * b0
                b0, b1 = F[4, p], F[5, p]
                F[4, p] = c * b0 + s * b1
                F[5, p] = c * b1 - s * b0
                b0, b1 = F[8, p], F[9, p]
                F[8, p] = c * b0 + s * b1
                F[9, p] = c * b1 - s * b0

    @njit(inline="always")
    def const_step(F, M, m):  # pragma: no cover - compiled
        """F ← F · M (M affine, its last row 0 0 0 1) on every pose of the block."""
        m00, m01, m02, m03 = M[0, 0], M[0, 1], M[0, 2], M[0, 3]
        m10, m11, m12, m13 = M[1, 0], M[1, 1], M[1, 2], M[1, 3]
        m20, m21, m22, m23 = M[2, 0], M[2, 1], M[2, 2], M[2, 3]
        for p in range(m):
            a0, a1, a2, a3 = F[0, p], F[1, p], F[2, p], F[3, p]
            F[0, p] = a0 * m00 + a1 * m10 + a2 * m20
            F[1, p] = a0 * m01 + a1 * m11 + a2 * m21
            F[2, p] = a0 * m02 + a1 * m12 + a2 * m22
            F[3, p] = a0 * m03 + a1 * m13 + a2 * m23 + a3
            a0, a1, a2, a3 = F[4, p], F[5, p], F[6, p], F[7, p]
            F[4, p] = a0 * m00 + a1 * m10 + a2 * m20
            F[5, p] = a0 * m01 + a1 * m11 + a2 * m21
            F[6, p] = a0 * m02 + a1 * m12 + a2 * m22
            F[7, p] = a0 * m03 + a1 * m13 + a2 * m23 + a3
            a0, a1, a2, a3 = F[8, p], F[9, p], F[10, p], F[11, p]
            F[8, p] = a0 * m00 + a1 * m10 + a2 * m20
            F[9, p] = a0 * m01 + a1 * m11 + a2 * m21
            F[10, p] = a0 * m02 + a1 * m12 + a2 * m22
            F[11, p] = a0 * m03 + a1 * m13 + a2 * m23 + a3

    @njit
    def fk_kernel(consts, prismatic, q, out):  # pragma: no cover - compiled
        N, n = q.shape
        flat = out.reshape(N, 16)
        F = np.empty((12, BLOCK))
        qb, sb, cb = np.empty((n, BLOCK)), np.empty((n, BLOCK)), np.empty((n, BLOCK))
        for start in range(0, N, BLOCK):
            m = min(BLOCK, N - start)
            load_block(q, start, m, prismatic, qb, sb, cb)
            start_block(consts[0], F, m)
            for j in range(n):
                joint_step(F, qb[j], sb[j], cb[j], m, prismatic[j], consts[j + 1])
            for p in range(m):
                T = flat[start + p]
                T[0], T[1], T[2], T[3] = F[0, p], F[1, p], F[2, p], F[3, p]
                T[4], T[5], T[6], T[7] = F[4, p], F[5, p], F[6, p], F[7, p]
                T[8], T[9], T[10], T[11] = F[8, p], F[9, p], F[10, p], F[11, p]
                T[12], T[13], T[14], T[15] = 0.0, 0.0, 0.0, 1.0

    @njit
    def frames_kernel(consts, prismatic, q, out):  # pragma: no cover - compiled
        """out (N, n, 3, 4): each joint's frame just before its motion."""
        N, n = q.shape
        F = np.empty((12, BLOCK))
        qb, sb, cb = np.empty((n, BLOCK)), np.empty((n, BLOCK)), np.empty((n, BLOCK))
        for start in range(0, N, BLOCK):
            m = min(BLOCK, N - start)
            load_block(q, start, m, prismatic, qb, sb, cb)
            start_block(consts[0], F, m)
            for j in range(n):
                for p in range(m):
                    T = out[start + p, j]
                    for e in range(12):
                        T[e // 4, e % 4] = F[e, p]
                joint_step(F, qb[j], sb[j], cb[j], m, prismatic[j], consts[j + 1])

    @njit
    def jacobian_kernel(consts, prismatic, q, slot, ptr, cols, V, W, Jp, Jr):  # pragma: no cover - compiled
        """Jp, Jr (N, 3, m), zeroed by the caller. Frame i (0: world, i ≥ 1: after joint i) carries
        generators when slot[i] ≥ 0; its columns are cols[ptr[slot]:ptr[slot + 1]], with the
        generator parts V, W (n_used, 3, m)."""
        N, n = q.shape
        F = np.empty((12, BLOCK))
        qb, sb, cb = np.empty((n, BLOCK)), np.empty((n, BLOCK)), np.empty((n, BLOCK))
        used = ptr.shape[0] - 1
        Fs = np.empty((max(used, 1), 12, BLOCK))
        for start in range(0, N, BLOCK):
            m = min(BLOCK, N - start)
            load_block(q, start, m, prismatic, qb, sb, cb)
            start_block(consts[0], F, m)
            if slot[0] >= 0:  # the world frame: R = I, p = 0
                Fs[slot[0]] = 0.0
                for p in range(m):
                    Fs[slot[0], 0, p] = 1.0
                    Fs[slot[0], 5, p] = 1.0
                    Fs[slot[0], 10, p] = 1.0
            for j in range(n):
                k = slot[j + 1]
                if k < 0:
                    joint_step(F, qb[j], sb[j], cb[j], m, prismatic[j], consts[j + 1])
                    continue
                motion_step(F, qb[j], sb[j], cb[j], m, prismatic[j])
                for e in range(12):
                    for p in range(m):
                        Fs[k, e, p] = F[e, p]
                const_step(F, consts[j + 1], m)
            for p in range(m):
                P = Jp[start + p]
                Q = Jr[start + p]
                t0, t1, t2 = F[3, p], F[7, p], F[11, p]  # the tool point
                for k in range(used):
                    r00, r01, r02 = Fs[k, 0, p], Fs[k, 1, p], Fs[k, 2, p]
                    r10, r11, r12 = Fs[k, 4, p], Fs[k, 5, p], Fs[k, 6, p]
                    r20, r21, r22 = Fs[k, 8, p], Fs[k, 9, p], Fs[k, 10, p]
                    d0, d1, d2 = Fs[k, 3, p] - t0, Fs[k, 7, p] - t1, Fs[k, 11, p] - t2
                    for ii in range(ptr[k], ptr[k + 1]):
                        c = cols[ii]
                        v0, v1, v2 = V[k, 0, c], V[k, 1, c], V[k, 2, c]
                        w0, w1, w2 = W[k, 0, c], W[k, 1, c], W[k, 2, c]
                        x0 = r00 * w0 + r01 * w1 + r02 * w2
                        x1 = r10 * w0 + r11 * w1 + r12 * w2
                        x2 = r20 * w0 + r21 * w1 + r22 * w2
                        Q[0, c] += x0
                        Q[1, c] += x1
                        Q[2, c] += x2
                        P[0, c] += r00 * v0 + r01 * v1 + r02 * v2 + (d1 * x2 - d2 * x1)
                        P[1, c] += r10 * v0 + r11 * v1 + r12 * v2 + (d2 * x0 - d0 * x2)
                        P[2, c] += r20 * v0 + r21 * v1 + r22 * v2 + (d0 * x1 - d1 * x0)

    return fk_kernel, frames_kernel, jacobian_kernel, sincos_array


def _prepare(consts, joint_types, q):
    q = np.ascontiguousarray(q, dtype=float)
    prismatic = np.array([jt == "P" for jt in joint_types], dtype=np.bool_)
    return np.ascontiguousarray(consts, dtype=float), prismatic, q


def fk(consts: np.ndarray, joint_types: tuple[str, ...], q: np.ndarray) -> np.ndarray:
    """``C_0 · J_1(q_1) · C_1 · … · J_n(q_n) · C_n`` for every row of ``q`` (N, n; rad / mm) → (N, 4, 4).

    ``consts`` (n+1, 4, 4) are the chain's constant factors (affine, last row 0 0 0 1), ``joint_types``
    ``"R"`` (about local z) or ``"P"`` (along local z). Same result as the numpy path of
    :meth:`Chain.fk` to rounding.
    """
    consts, prismatic, q = _prepare(consts, joint_types, q)
    out = np.empty((q.shape[0], 4, 4))
    _compiled()[0](consts, prismatic, q, out)
    return out


def frames(consts: np.ndarray, joint_types: tuple[str, ...], q: np.ndarray) -> np.ndarray:
    """Top three rows (N, n, 3, 4) of each joint's world frame just before its motion (as
    :meth:`Chain.joint_frames`), for joint values ``q`` (N, n; rad / mm)."""
    consts, prismatic, q = _prepare(consts, joint_types, q)
    out = np.empty((q.shape[0], len(joint_types), 3, 4))
    _compiled()[1](consts, prismatic, q, out)
    return out


def jacobian_rows(consts: np.ndarray, joint_types: tuple[str, ...], xi: np.ndarray,
                  q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and rotation rows (N, 3, m) each of the pose Jacobian ``Σ_i Ad(T_i(q)) Ξ_i``.

    ``xi`` (n+1, 6, m) are the generator matrices of the chain's frames (frame 0 the world, frame
    i ≥ 1 right after joint i), twists (v, ω) in mm / rad. Rows: δp of the tool point (mm) and the
    rotation vector of ``δR Rᵀ`` (rad), world frame — as :meth:`Chain.jacobian_rows`.
    """
    consts, prismatic, q = _prepare(consts, joint_types, q)
    xi = np.asarray(xi, dtype=float)
    nz = xi != 0.0
    used = [i for i in range(xi.shape[0]) if nz[i].any()]
    slot = np.full(xi.shape[0], -1, dtype=np.int64)
    slot[used] = np.arange(len(used))
    cols = [np.flatnonzero(nz[i].any(axis=0)) for i in used]
    ptr = np.concatenate([[0], np.cumsum([len(c) for c in cols])]).astype(np.int64)
    cols = np.concatenate(cols).astype(np.int64) if cols else np.zeros(0, dtype=np.int64)
    V = np.ascontiguousarray(xi[used, :3]) if used else np.zeros((0, 3, xi.shape[-1]))
    W = np.ascontiguousarray(xi[used, 3:]) if used else np.zeros((0, 3, xi.shape[-1]))
    N, m = q.shape[0], xi.shape[-1]
    Jp, Jr = np.zeros((N, 3, m)), np.zeros((N, 3, m))
    _compiled()[2](consts, prismatic, q, slot, ptr, cols, V, W, Jp, Jr)
    return Jp, Jr


def sincos(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' own sine and cosine of ``x`` (rad), elementwise (for testing their accuracy)."""
    x = np.ascontiguousarray(x, dtype=float).ravel()
    s, c = np.empty_like(x), np.empty_like(x)
    _compiled()[3](x, s, c)
    return s, c
