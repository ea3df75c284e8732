"""Geometric errors of the twin's true arm: their standard deviations and the perturbed arm (mm, rad)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..kinematics.convert import convert
from ..kinematics.models import KinematicModel, ZRMModel

__all__ = ["GeometricErrors", "perturb_model"]


@dataclass(frozen=True)
class GeometricErrors:
    """Standard deviations of the geometric errors of a simulated "true" arm.

    The defaults are of the size the seed paper identified on a real Staubli TX60 (its Table 3:
    axis-direction errors 1e-4 … 2e-3, axis-position errors 0.01 … 0.27 mm; Table 5: MDH angle
    errors up to 3.7 mrad), i.e. a typical uncalibrated small industrial arm whose nominal-model
    position error is a few tenths of a millimetre to about 1 mm.

    Attributes
    ----------
    axis_direction_rad : float, default 5e-4
        σ of each of the two tangent-plane rotations of every joint axis direction (ZRM error
        coordinates ``u{i}.w1``, ``u{i}.w2``), rad. 0.5 mrad ≈ 0.03°, mid-range of Table 3.
    axis_position_mm : float, default 0.15
        σ of each component of the vectors ``b_1 … b_n`` between consecutive joint points (ZRM
        coordinates ``b{i}.x/y/z``), mm: axis positions and link lengths. 0.15 mm is the middle of
        the paper's 0.01 … 0.27 mm.
    joint_offset_rad : float, default 5e-4
        σ of the zero offset of every revolute joint, rad (encoder zero / mastering error; 0.5 mrad
        ≈ 0.03°, a usual mastering accuracy).
    joint_offset_mm : float, default 0.15
        σ of the zero offset of every prismatic joint, mm (same size as the axis positions).
    flange_mm : float, default 0.15
        σ of each component of the last vector ``b_{n+1}`` (last joint point → flange), mm.
    """

    axis_direction_rad: float = 5e-4
    axis_position_mm: float = 0.15
    joint_offset_rad: float = 5e-4
    joint_offset_mm: float = 0.15
    flange_mm: float = 0.15

    def __post_init__(self):
        for k, v in asdict(self).items():
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"GeometricErrors.{k} must be a finite number ≥ 0, got {v!r}")


def perturb_model(model: KinematicModel, errors: GeometricErrors = GeometricErrors(), rng=None
                  ) -> tuple[ZRMModel, np.ndarray]:
    """A random "true" arm near ``model``, and its joint zero offsets.

    The nominal model is converted to ZRM exactly (:func:`kincal.kinematics.convert.convert`), then every ZRM
    error coordinate gets an independent normal step (:meth:`~kincal.kinematics.models.KinematicModel.retract`):
    ``u{i}.w1/w2`` with σ = ``errors.axis_direction_rad`` (the unit axis turns on its tangent plane
    about its joint point, so it stays unit), ``b1 … bn`` with σ = ``errors.axis_position_mm``,
    ``b{n+1}`` (the flange) with σ = ``errors.flange_mm``. The base and tool frames are left
    untouched: in a simulated experiment the base-to-tracker and flange-to-target transforms are
    the rig's (:class:`~kincal.sim.rig.Rig`), drawn separately.

    Parameters
    ----------
    model : KinematicModel
        Nominal model, any convention (mm, rad).
    errors : GeometricErrors
        Standard deviations.
    rng : numpy.random.Generator, int or None
        Random source (an int seeds a new Generator).

    Returns
    -------
    true_model : ZRMModel
        The perturbed arm; same base and tool frames as ``convert(model, "zrm")``.
    joint_offsets : (n,) ndarray
        Joint zero offsets, rad (revolute) / mm (prismatic), σ = ``errors.joint_offset_rad`` /
        ``errors.joint_offset_mm``. The arm moves to ``q_true = q_commanded + joint_offsets``.
    """
    rng = np.random.default_rng(rng)
    zrm = convert(model, "zrm")
    n = zrm.n_joints
    sig = np.zeros(len(zrm.error_names))
    for k, name in enumerate(zrm.error_names):
        head = name.split(".")[0]
        if head in ("base", "tool"):
            continue  # rig frames, not the arm's: σ = 0
        if head.startswith("u"):
            sig[k] = errors.axis_direction_rad
        elif head.startswith("b"):
            sig[k] = errors.flange_mm if int(head[1:]) == n + 1 else errors.axis_position_mm
    delta = rng.standard_normal(sig.size) * sig
    true_model = zrm.retract(delta)
    jsig = np.where(np.array(zrm.joint_types) == "R", errors.joint_offset_rad, errors.joint_offset_mm)
    offsets = rng.standard_normal(n) * jsig
    return true_model, offsets
