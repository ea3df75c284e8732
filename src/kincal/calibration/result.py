"""The result of a calibration (:class:`CalibrationResult`) and the values of its error coordinates."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..kinematics.convert import convert
from ..kinematics.models import KinematicModel
from ..kinematics.transforms import inv_T, is_rigid, log_se3, perpendicular_basis
from ..robots import Robot
from .identify import FitResult, Identifiability, get_error_model
from .joint_errors import JointErrorModel
from .quality import QualityWarning
from .selection import Elimination

__all__ = ["UNDETERMINED_BY_POSITIONS", "CalibrationResult", "coordinate_values"]


@dataclass
class CalibrationResult:
    """Everything a calibration produced.

    ``model`` predicts measurements: its ``base`` is ``tracker_T_base`` (times the model's own
    base frame) and its ``tool`` is ``flange_T_target``. ``robot_model`` is the same chain with
    the robot's own base frame (``tracker_T_base`` removed): what a controller takes.
    """

    method: str
    robot: Robot
    nominal: KinematicModel  # nominal geometry with the registered rig frames
    before: KinematicModel  # nominal geometry with least-squares rig frames (the fair "before")
    model: KinematicModel
    tracker_T_base: np.ndarray
    analysis: Identifiability
    fit: FitResult
    identified_model: KinematicModel  # the model actually identified (before any conversion)
    conversion_discrepancy: tuple[float, float] | None = None
    fit_stats: dict = field(default_factory=dict)
    validation: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    warnings: list[QualityWarning] = field(default_factory=list)  # from quality.check_fit
    cross_validation: dict = field(default_factory=dict)  # cross_validate's result, when asked for
    elimination: Elimination | None = None  # insignificant coordinates dropped after the QR (lumped compliance)

    @property
    def robot_model(self) -> KinematicModel:
        return self.model.with_frames(base=inv_T(self.tracker_T_base) @ self.model.base)

    def parameter_rows(self) -> list[dict]:
        """One row per error coordinate of the identified model (what ``--fix`` and the fit name).

        Keys: ``name``, ``unit`` (``mm`` / ``rad``), ``value_of`` (what ``nominal`` / ``identified``
        measure, see :func:`coordinate_values`), ``nominal``, ``identified``, ``change``, ``std`` (one
        standard deviation from the fit covariance; ``None`` when not free) and ``status``:
        ``identified``, ``redundant`` (fixed at nominal by the QR), ``insignificant`` (kept by the
        QR, then fixed at nominal by the backward elimination, :attr:`elimination`), ``fixed`` (by
        the user) or ``undetermined`` (the data cannot determine it at all: the target's
        orientation in the flange from position-only data).
        """
        ident = self.identified_model
        nom = convert(self.nominal, ident.convention) if self.nominal.convention != ident.convention else self.nominal
        std = dict(zip(self.fit.free, self.fit.std))
        position_only = not get_error_model(self.analysis.error_model).orientation
        insignificant = set(self.elimination.dropped_names) if self.elimination is not None else set()
        rows = []
        for name, unit, (kind, v0, v1) in zip(ident.error_names, ident.error_units, coordinate_values(nom, ident)):
            if name in std:
                status = "identified"
            elif position_only and name in UNDETERMINED_BY_POSITIONS:
                status = "undetermined"
            elif name in insignificant:
                status = "insignificant"
            else:
                status = "redundant" if name in self.analysis.redundant else "fixed"
            change = v1 - v0
            if unit == "rad":
                change = (change + np.pi) % (2 * np.pi) - np.pi
            rows.append({"name": name, "unit": unit, "value_of": kind, "nominal": float(v0), "identified": float(v1),
                         "change": float(change), "std": None if name not in std else float(std[name]),
                         "status": status})
        return rows


#: Error coordinates that position-only data cannot determine: the target's orientation in the flange.
UNDETERMINED_BY_POSITIONS = ("tool.rx", "tool.ry", "tool.rz")

_FRAME_ERR = ("tx", "ty", "tz", "rx", "ry", "rz")


def coordinate_values(nominal: KinematicModel, model: KinematicModel) -> list[tuple[str, float, float]]:
    """``(value_of, nominal value, value)`` of each error coordinate of ``model``, measured against ``nominal``.

    ``value_of`` says what the numbers are:

    * ``"parameter"``: the coordinate is an additive change of the parameter of the same name
      (``d3``, ``b2.x``); the values are that parameter (mm / rad).
    * ``"tilt"``: a tangent turn of a unit axis (``u3.w1``, ``S3.r1``): the angle (rad) the axis is
      turned about ``w_k`` of the nominal axis's perpendicular basis; 0 for the nominal.
    * ``"shift"``: ``S3.t1``: the perpendicular shift (mm) of the axis line along ``w_k``, from the
      nominal joint point to the nearest point of the line; 0 for the nominal.
    * ``"twist"``: a frame coordinate (``base.tx`` … ``tool.rz``, ``M.tx`` …): the component of
      ``log(F_nominal⁻¹ · F)`` in the frame's own axes (mm / rad), exactly the step that
      :meth:`~kincal.kinematics.models.KinematicModel.retract` applies; 0 for the nominal.

    * ``"compliance"``, ``"transmission"``: a joint-error coordinate of a
      :class:`~kincal.calibration.joint_errors.JointErrorModel` (gravity compliance, transmission
      harmonic; its own unit); 0 for the rigid nominal.

    Both models must be in the same convention with the same structure.
    """
    if isinstance(model, JointErrorModel):
        return coordinate_values(nominal, model.geometry) + [
            (kind, 0.0, float(v)) for kind, v in zip(model.joint_error_kinds, model.theta)]
    p0, p1 = dict(zip(nominal.param_names, nominal.params)), dict(zip(model.param_names, model.params))
    frames = {"base": (nominal.base, model.base), "tool": (nominal.tool, model.tool)}
    if model.convention == "poe":
        frames["M"] = (nominal.M, model.M)
    twists = {}  # one log per frame, not per coordinate
    out = []
    for name in model.error_names:
        head, _, tail = name.partition(".")
        if head in frames:
            if head not in twists:
                F0, F1 = frames[head]
                twists[head] = log_se3(inv_T(F0) @ F1) if is_rigid(F0) and is_rigid(F1) else np.full(6, np.nan)
            out.append(("twist", 0.0, float(twists[head][_FRAME_ERR.index(tail)])))
        elif name in p1:
            out.append(("parameter", float(p0[name]), float(p1[name])))
        else:  # unit axis of a ZRM (u3.w1) or POE (S3.r1, S3.t1) joint
            i = int(head[1:]) - 1
            if model.convention == "zrm":
                a0, a1 = nominal.u[i], model.u[i]
            else:
                a0, a1 = nominal.axis[i], model.axis[i]
            w = perpendicular_basis(a0)[int(tail[-1]) - 1]
            if tail[0] in "wr":
                c = np.cross(a0, a1)
                s = np.linalg.norm(c)
                omega = c / s * np.arctan2(s, float(a0 @ a1)) if s > 0 else np.zeros(3)
                out.append(("tilt", 0.0, float(omega @ w)))
            else:
                q0, q1 = nominal.point[i], model.point[i]
                nearest = q1 + ((q0 - q1) @ a1) * a1
                out.append(("shift", 0.0, float((nearest - q0) @ w)))
    return out
