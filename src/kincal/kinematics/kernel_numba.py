"""The compiled code of :mod:`kincal.kinematics.kernel` (imports numba; loaded on the kernels' first use).

Module-level functions, so that numba's on-disk cache (``cache=True``) finds them again in the
next process. Every constant they use is a module global, frozen into the machine code. Read
:mod:`kincal.kinematics.kernel` for what the kernels compute and how they are written.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

#: Poses per block of the structure-of-arrays walk (the scratch frames stay in L1).
BLOCK = 128
# fastmath flags: fused multiply-add and sign-of-zero / reciprocal freedoms, no reassociation.
FASTMATH = {"contract", "nsz", "arcp"}

# π/2 in three parts: PIO2_1 has 30 significant bits and PIO2_2 the next 23, so k·PIO2_1 and
# k·PIO2_2 are exact for |k| < 2^23 (angles up to ~13 million rad); PIO2_3 is the rest of π/2.
_PIO2 = math.pi / 2
PIO2_1 = math.ldexp(float(round(math.ldexp(_PIO2, 29))), -29)
PIO2_2 = _PIO2 - PIO2_1
PIO2_3 = 6.123233995736766e-17  # π/2 − fl(π/2)
TWO_OVER_PI = 2.0 / math.pi
# Taylor coefficients (−1)^k / (2k+1)! and (−1)^k / (2k)!, k = 1..8.
SIN_COEFFS = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 9))
COS_COEFFS = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(1, 9))

njit = functools.partial(numba.njit, cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")

# One signature per kernel, inputs typed read-only: a writable array converts to it, so frozen
# models' constants, read-only measurement arrays and fresh arrays all reach the same (cached)
# machine code instead of each combination compiling its own.
_f8 = numba.types.float64
_IN = {d: numba.types.Array(_f8, d, "C", readonly=True) for d in (1, 2, 3)}
_OUT = {d: numba.types.Array(_f8, d, "C") for d in (1, 3, 4)}
_FLAGS = numba.types.Array(numba.types.boolean, 1, "C", readonly=True)
_INDEX = numba.types.Array(numba.types.int64, 1, "C", readonly=True)
s1, s2, s3, s4, s5, s6, s7, s8 = SIN_COEFFS
c1, c2, c3, c4, c5, c6, c7, c8 = COS_COEFFS
pio2_1, pio2_2, pio2_3, two_over_pi = PIO2_1, PIO2_2, PIO2_3, TWO_OVER_PI


@njit(inline="always")
def sincos_one(x):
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


@njit(numba.void(_IN[1], _OUT[1], _OUT[1]))
def sincos_array(x, s_out, c_out):
    for i in range(x.shape[0]):
        s_out[i], c_out[i] = sincos_one(x[i])


@njit(inline="always")
def start_block(C0, F, m):
    for r in range(3):
        for c in range(4):
            v = C0[r, c]
            for p in range(m):
                F[4 * r + c, p] = v


@njit(inline="always")
def load_block(q, start, m, prismatic, qb, sb, cb):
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
def joint_step(F, qj, sj, cj, m, prismatic, M):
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
def motion_step(F, qj, sj, cj, m, prismatic):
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
def const_step(F, M, m):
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


@njit(numba.void(_IN[3], _FLAGS, _IN[2], _OUT[3]))
def fk_kernel(consts, prismatic, q, out):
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


@njit(numba.void(_IN[3], _FLAGS, _IN[2], _OUT[4]))
def frames_kernel(consts, prismatic, q, out):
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


@njit(numba.void(_IN[3], _FLAGS, _IN[2], _INDEX, _INDEX, _INDEX, _IN[3], _IN[3], _OUT[3], _OUT[3]))
def jacobian_kernel(consts, prismatic, q, slot, ptr, cols, V, W, Jp, Jr):
    """Jp, Jr (N, 3, m), overwritten. Frame i (0: world, i ≥ 1: after joint i) carries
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
            P[:, :] = 0.0  # here, while the rows are in cache, not in a separate pass over all of them
            Q[:, :] = 0.0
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


