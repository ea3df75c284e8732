"""TCP (pivot) calibration: the tool translation from the tip seated at fixed points.

With the arm held at its model, the tool tip ``p_f + R_f t`` (flange pose ``R_f, p_f``,
``t = flange_T_tool`` translation) seated at a point ``c`` in many orientations gives
``R_f t − c = −p_f``: linear in ``(t, c)``. :func:`tcp_from_fixed_points` solves it as a stack
fit (:func:`kincal.calibration.stack.fit_stack`) of a
:class:`~kincal.instruments.fixed_point.FixedPoints` block with only ``tool.tx/ty/tz`` free (and
the points' centres), so its covariance is the stack's; the problem being linear, the fit is the
closed-form least-squares solution.
"""

from __future__ import annotations

import numpy as np

from ..instruments.fixed_point import FixedPoints
from ..kinematics.models import KinematicModel
from .stack import StackFit, fit_stack

__all__ = ["TCP_COORDINATES", "tcp_from_fixed_points", "tcp_fit"]

#: The tool's translation coordinates (flange_T_tool, mm) a TCP calibration frees.
TCP_COORDINATES = ("tool.tx", "tool.ty", "tool.tz")


def tcp_fit(model: KinematicModel, observations: FixedPoints) -> StackFit:
    """The stack fit of :func:`tcp_from_fixed_points` (the tool translation and the points' centres)."""
    return fit_stack(model, [observations], free=set(TCP_COORDINATES), tol=1e-15)


def tcp_from_fixed_points(model: KinematicModel, observations: FixedPoints) -> tuple[np.ndarray, np.ndarray]:
    """The tool centre point from the tip seated at fixed points, the arm held at ``model``.

    Parameters
    ----------
    model : KinematicModel
        The arm (its ``tool`` is the start; only its translation moves).
    observations : FixedPoints
        The seated poses; their orientations must spread (:class:`FixedPoints` refuses a batch
        that cannot determine the tool point).

    Returns
    -------
    t : ndarray, shape (3,)
        ``flange_T_tool`` translation, mm, in the flange frame.
    covariance : ndarray, shape (3, 3)
        Its covariance, mm², flange frame: ``σ0² (JᵀWJ)⁻¹`` of the fit (scaled by the
        a-posteriori σ0, so it reflects the residuals' scatter, not only the stated σ).
    """
    sf = tcp_fit(model, observations)
    fit = sf.fit
    k = [fit.free.index(n) for n in TCP_COORDINATES]
    std = fit.std[k]
    cov_tool = fit.correlation[np.ix_(k, k)] * np.outer(std, std)
    # tool.t* step along the tool frame's axes (tool @ exp(δ)): turn the covariance into the flange frame
    R = sf.model.tool[:3, :3]
    return sf.model.tool[:3, 3].copy(), R @ cov_tool @ R.T
