"""The :class:`Calibration` read back from a CAL.json, and the format's constants."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import KincalInputError
from ...kinematics.models import KinematicModel
from ...kinematics.transforms import inv_T
from ...robots import Robot

__all__ = ["FORMAT", "MAX_OUTLIER_LINES", "Calibration"]

FORMAT = "kincal-calibration/1"

#: Stored per set (``fit_stats``, ``validation``): summaries only, never per-pose arrays.
_STAT_SCALARS = ("pos_mean", "pos_rms", "pos_max", "pos_std", "rot_mean", "rot_rms", "rot_max", "rot_std")
_STAT_AXES = ("pos_mean_abs", "pos_rms_xyz", "pos_max_abs", "rot_mean_abs", "rot_rms_xyz", "rot_max_abs")
#: Outlier lines kept in the file; the full per-pose list is in the ``--residuals`` CSV.
MAX_OUTLIER_LINES = 100
_OBSERVABILITY = ("O1", "O2", "O3", "O4", "O5")
_STATUSES = ("identified", "redundant", "insignificant", "fixed", "undetermined")
_VALUE_OF = ("parameter", "tilt", "shift", "twist", "compliance", "transmission")
# FK agreement a derived section must have with its source (written at full precision, so far below).
_TOL_MM, _TOL_RAD = 1e-6, 1e-9


@dataclass(frozen=True, eq=False)
class Calibration:
    """A calibration read back from CAL.json.

    Attributes
    ----------
    method : str
        The calibration method (see :mod:`kincal.calibration.calibrate`).
    robot : Robot or None
        The calibrated arm in its own base frame (mm, rad), tool = ``flange_T_target``; ``None`` when
        the method produced no rigid base (the paper's fitted T0).
    nominal_robot : Robot
        The robot the calibration started from, as embedded in the file.
    tracker_T_base : ndarray, shape (4, 4)
        The robot base frame in the tracker (measurement) frame, mm.
    measurement_model : KinematicModel
        Predicts measurements: tracker_T_target(q), mm.
    position_only : bool
        True when the data had no orientation: the target's orientation in the flange (hence every
        predicted orientation) is then not determined.
    data : dict
        The raw mapping read from the file.
    source : str
        The file it was read from.
    identified_model : KinematicModel
        The model the identification produced (tracker frame), before any conversion; with
        joint errors, a :class:`~kincal.calibration.joint_errors.JointErrorModel` on it.
    compliance : JointErrorModel or None
        :attr:`joint_errors` when they include the gravity deflection of the joints
        (``calibrate --compliance``); ``None`` otherwise.
    joint_errors : JointErrorModel or None
        ``measurement_model`` with every identified joint error (tracker frame): gravity
        compliance and / or the transmission harmonics (``calibrate --transmission``); ``None``
        for a rigid calibration. Use :meth:`deflecting_model` rather than picking one.
    """

    method: str
    robot: Robot | None
    nominal_robot: Robot
    tracker_T_base: np.ndarray
    measurement_model: KinematicModel
    position_only: bool
    data: dict
    source: str
    identified_model: KinematicModel | None = None
    compliance: object | None = None
    joint_errors: object | None = None

    def __post_init__(self):
        if self.joint_errors is None and self.compliance is not None:
            self.joint_errors = self.compliance

    def deflecting_model(self, payload_kg: float | None = None, frame: str = "tracker"):
        """The model that predicts the arm: with the identified joint errors (gravity deflection,
        transmission harmonics) when there are any.

        ``frame`` ``"tracker"`` (measurements) or ``"base"`` (the robot's base frame);
        ``payload_kg`` replaces the calibration payload (``dynamics`` form only).
        """
        model = self.measurement_model if self.joint_errors is None else self.joint_errors
        if payload_kg is not None:
            if self.compliance is None:
                raise KincalInputError("--payload: this calibration has no compliance parameters", file=self.source,
                                       key="compliance", hint="calibrate with --compliance, or drop --payload")
            model = model.with_payload(payload_kg)
        if frame == "base":
            model = model.with_frames(base=inv_T(self.tracker_T_base) @ model.base)
        return model

    def require_robot(self, what: str) -> Robot:
        """The calibrated robot (base frame), or the input error saying that without a rigid base
        (the paper's fitted T0) this calibration cannot ``what`` (e.g. "be compensated")."""
        if self.robot is None:
            raise KincalInputError(f"this calibration ({self.method}) has no rigid robot base (the paper's fitted "
                                   f"T0), so it cannot {what}", file=self.source,
                                   hint="calibrate with --method zrm-mdh (or zrm, hayati-mdh, poe) for a rigid "
                                        "base a controller can take")
        return self.robot

    @property
    def flange_T_target(self) -> np.ndarray:
        """The measured target in the flange frame (4, 4), mm (orientation undetermined if position-only)."""
        return self.measurement_model.tool

    @property
    def robot_model(self) -> KinematicModel:
        """The calibrated chain in the robot's base frame (``tracker_T_base`` removed); may be non-rigid."""
        return self.measurement_model.with_frames(base=inv_T(self.tracker_T_base) @ self.measurement_model.base)


