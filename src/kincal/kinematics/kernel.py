"""Optional compiled kernels (numba, ``pip install 'kincal[fast]'``): batched FK, joint and parameter Jacobians.

:class:`kincal.kinematics.chain.Chain` computes its forward kinematics and pose Jacobians with a
pure-numpy product of factors; that path is the reference every kernel here is tested against
(``tests/kinematics/test_kernel.py``, to ~1e-13 relative). With numba installed, :func:`use_kernel` is the
one dispatch point that decides whether a call goes here instead (large batches, or any batch
once the kernels are loaded in the process), so every user of ``Chain`` — identification, the
simulator, pose planning, IK — takes the kernel without a line of its own.

How the kernels are written, and why:

* **Structure of arrays over poses, poses in the innermost loop.** The chain is walked for a
  block of ``kernel_numba.BLOCK`` (128) poses at a time; the 3×4 frame of every pose of the block
  lives in a (12, BLOCK) scratch array that stays in the L1 cache, and every joint's step is one loop over
  the block's poses with the joint's constants (the 12 numbers of ``C_i``) hoisted out of it. That
  loop has no branches and no per-pose 4×4 temporaries, so LLVM turns it into SIMD code.
* **Sines and cosines in the kernel.** libm's ``sin``/``cos`` are opaque calls that stop the
  loop from vectorising (and were most of the old kernel's time); ``kernel_numba.sincos_one`` is a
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
import os

import numpy as np

__all__ = ["MIN_POSES", "MAX_ABS_Q", "ENV_VAR", "available", "loaded", "use_kernel", "fk", "frames",
           "jacobian_rows", "sincos"]

#: Smallest batch (poses) that loads the kernels; once loaded they serve batches of any size.
MIN_POSES = 20_000
#: Largest joint value magnitude (rad / mm) the kernels take: their sine/cosine reduction is exact
#: to |q| < 1.3e7 rad. Batches beyond it, or with NaN / inf, take the numpy path (as before).
MAX_ABS_Q = 1.0e6
#: ``numpy`` here keeps every call on the numpy path, ``always`` sends every batch to the kernels.
ENV_VAR = "KINCAL_KERNEL"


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


def use_kernel(q: np.ndarray) -> bool:
    """The dispatch rule of :class:`~kincal.kinematics.chain.Chain` for joint values ``q`` (N, n):
    take the kernels? Yes when they are available, every value is finite and within
    :data:`MAX_ABS_Q`, and either the batch has :data:`MIN_POSES` poses or more (worth importing
    numba for) or the kernels are loaded already (then any size gains).
    ``KINCAL_KERNEL=always`` takes them for every such batch (``numpy``: never)."""
    if not available() or not (q.shape[0] >= MIN_POSES or loaded() or _mode() == "always"):
        return False
    # two reductions, no temporary; NaN fails both comparisons
    return q.size == 0 or bool(q.max() <= MAX_ABS_Q and q.min() >= -MAX_ABS_Q)


@functools.cache
def _compiled():
    from . import kernel_numba as k  # imports numba: a few tenths of a second, once per process

    return k.fk_kernel, k.frames_kernel, k.jacobian_kernel, k.sincos_array


def _prepare(consts, joint_types, q):
    q = np.ascontiguousarray(q, dtype=float)
    prismatic = np.array([jt == "P" for jt in joint_types], dtype=np.bool_)
    return np.ascontiguousarray(consts, dtype=float), prismatic, q


def fk(consts: np.ndarray, joint_types: tuple[str, ...], q: np.ndarray) -> np.ndarray:
    """``C_0 · J_1(q_1) · C_1 · … · J_n(q_n) · C_n`` for every row of ``q`` (N, n; rad / mm) → (N, 4, 4).

    ``consts`` (n+1, 4, 4) are the chain's constant factors (affine, last row 0 0 0 1), ``joint_types``
    ``"R"`` (about local z) or ``"P"`` (along local z). Same result as the numpy path of
    :meth:`Chain.fk` to rounding, for finite ``|q| ≤`` :data:`MAX_ABS_Q` (:func:`use_kernel` checks).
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
    Jp, Jr = np.empty((N, 3, m)), np.empty((N, 3, m))
    _compiled()[2](consts, prismatic, q, slot, ptr, cols, V, W, Jp, Jr)
    return Jp, Jr


def sincos(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' own sine and cosine of ``x`` (rad), elementwise (for testing their accuracy)."""
    x = np.ascontiguousarray(x, dtype=float).ravel()
    s, c = np.empty_like(x), np.empty_like(x)
    _compiled()[3](x, s, c)
    return s, c
