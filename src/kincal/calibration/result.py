"""The one result type of a calibration (:class:`Calibration`) and the values of its error coordinates.

:func:`kincal.calibration.calibrate.calibrate` returns a :class:`Calibration`, and
:func:`kincal.io.calfile.load_calibration` reads one back from a CAL.json: the same type, with the
same consumer-facing attributes (``robot``, ``nominal_robot``, ``tracker_T_base``,
``measurement_model``, ``position_only``, ``identified_model``, ``joint_errors``, ``compliance``),
so compensation, program filtering, exports and ISO 9283 take either. The fit details (``analysis``,
``fit``, the full statistics, …) exist only after :func:`~kincal.calibration.calibrate.calibrate`;
a calibration read from a file has their summaries in ``data``, the file's mapping.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import KincalInputError
from ..kinematics.convert import convert
from ..kinematics.models import KinematicModel
from ..kinematics.transforms import inv_T, is_rigid, log_se3, perpendicular_basis
from ..robots import Robot, robot_from_dict, robot_to_dict
from .identify import FitResult, Identifiability, get_error_model
from .joint_errors import JointErrorModel
from .quality import QualityWarning
from .selection import Elimination
from .world import WorldRegistration

__all__ = ["UNDETERMINED_BY_POSITIONS", "UNDETERMINED_BY_BASE", "Calibration", "CalibrationResult", "coordinate_values"]


@dataclass(eq=False)
class Calibration:
    """A calibration: what :func:`~kincal.calibration.calibrate.calibrate` returns and what a CAL.json holds.

    Attributes
    ----------
    method : str
        The calibration method (see :mod:`kincal.calibration.calibrate`).
    robot : Robot or None
        The calibrated arm in its own base frame (mm, rad), tool = ``flange_T_target``; ``None`` when
        the method produced no rigid base (the paper's fitted T0). Names, limits, controller map and
        metadata are the nominal robot's.
    nominal_robot : Robot
        The robot the calibration started from.
    tracker_T_base : ndarray, shape (4, 4)
        The robot base frame in the tracker (measurement) frame, mm.
    measurement_model : KinematicModel
        The rigid calibrated chain as the tracker sees it: predicts measurements,
        tracker_T_target(q), mm. Its ``tool`` is ``flange_T_target``.
    position_only : bool
        True when the data had no orientation (error model ``position``): the target's orientation
        in the flange (hence every predicted orientation) is then not determined.
    data : dict or None
        Read from a CAL.json: the file's raw mapping (its summaries of the fit included); ``None``
        for a calibration :func:`~kincal.calibration.calibrate.calibrate` just made.
    source : str
        The file it was read from (``"<calibration>"`` when made in memory); named in errors.
    identified_model : KinematicModel
        The model the identification produced (tracker frame), before any conversion; with
        joint errors, a :class:`~kincal.calibration.joint_errors.JointErrorModel` on it.
    compliance : JointErrorModel or None
        :attr:`joint_errors` when they include the gravity deflection of the joints
        (``calibrate --compliance``); ``None`` otherwise.
    joint_errors : JointErrorModel or None
        ``measurement_model`` with every identified joint error (tracker frame): gravity
        compliance and / or the transmission harmonics (``calibrate --transmission``); ``None``
        for a rigid calibration. Use :meth:`deflecting_model` (or :attr:`model`) rather than picking one.
    base_determined : bool
        False when the data cannot determine the robot's base frame in the measurement world
        (instruments that see distances, contacts or pixels only:
        :func:`~kincal.calibration.observe.calibrate_observations`): ``tracker_T_base`` is then
        the identity by convention, the base coordinates are ``undetermined`` and whatever needs
        the measurement world (``compensate --frame tracker``) is refused; the arm's own frame is
        determined. True for tracker data.
    stack_fits : (StackFit, StackFit) or None
        A calibration from instruments made in memory: the stacked fits before (the nominal arm, the
        instruments' unknowns fitted) and after, with the identified unknowns; None read from a CAL.json.
    instrument_validation : list of dict
        Each held-out instrument file's scores (:func:`kincal.calibration.observe.validate_block`).
    world : WorldRegistration or None
        ``world_T_tracker`` fitted to reference nests (``calibrate --world-points``,
        :mod:`kincal.calibration.world`): the cell's world frame; ``None`` without one.
    instruments : list of dict
        Each instrument block's contribution to a calibration from instruments
        (:func:`~kincal.calibration.observe.block_contribution`: its rows, residual RMS before and
        after in its own units, σ0, identified unknowns); empty for a tracker calibration.

    nominal, before, analysis, fit, conversion_discrepancy, fit_stats, validation, provenance, options, \
warnings, cross_validation, elimination
        The fit details, set by :func:`~kincal.calibration.calibrate.calibrate` (``None`` / empty
        when read from a CAL.json, whose ``data`` keeps their summaries): ``nominal`` the nominal
        geometry with the registered rig frames, ``before`` the nominal geometry with least-squares
        rig frames (the fair "before"), the identifiability ``analysis``, the ``fit``, the FK loss of
        the conversion (mm, rad), the full error statistics of the calibration (``fit_stats``) and
        validation sets, ``provenance``, the ``options`` the calibration ran with, the fit-quality
        ``warnings`` (:func:`kincal.calibration.quality.check_fit`), ``cross_validation``
        (:func:`~kincal.calibration.calibrate.cross_validate`'s result, when asked for) and the
        backward ``elimination`` of insignificant coordinates (lumped compliance).
    validation_sets : list of dict
        With several held-out sets (``calibrate --validate A.csv --validate B.csv``), each on its
        own: ``file``, ``n`` and its ``before`` / ``after`` statistics, in the order given
        (``validation`` is the first's); empty with one set or none.
    """

    method: str
    robot: Robot | None
    nominal_robot: Robot
    tracker_T_base: np.ndarray
    measurement_model: KinematicModel
    position_only: bool
    data: dict | None = None
    source: str = "<calibration>"
    identified_model: KinematicModel | None = None
    compliance: JointErrorModel | None = None
    joint_errors: JointErrorModel | None = None
    base_determined: bool = True
    world: WorldRegistration | None = None
    instruments: list = field(default_factory=list)
    instrument_validation: list = field(default_factory=list)
    # The fit details: present after calibrate(), None / empty when read from a CAL.json.
    nominal: KinematicModel | None = None
    before: KinematicModel | None = None
    analysis: Identifiability | None = None
    fit: FitResult | None = None
    conversion_discrepancy: tuple[float, float] | None = None
    fit_stats: dict = field(default_factory=dict)
    validation: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    warnings: list[QualityWarning] = field(default_factory=list)
    cross_validation: dict = field(default_factory=dict)
    elimination: Elimination | None = None
    validation_sets: list = field(default_factory=list)
    stack_fits: tuple | None = None

    def __post_init__(self):
        if self.joint_errors is None and self.compliance is not None:
            self.joint_errors = self.compliance

    @classmethod
    def from_models(cls, method: str, nominal_robot: Robot, model: KinematicModel, tracker_T_base: np.ndarray,
                    identified_model: KinematicModel, error_model: str, **details) -> "Calibration":
        """A calibration from the models an identification produced (what ``calibrate`` returns).

        ``model`` predicts measurements (tracker frame; a
        :class:`~kincal.calibration.joint_errors.JointErrorModel` when joint errors were
        identified); ``identified_model`` is the model before any conversion; ``details`` are the
        fit details (``nominal``, ``analysis``, ``fit``, …). The calibrated ``robot`` is
        ``nominal_robot`` with the rigid chain in its base frame (``tracker_T_base`` removed), in the
        values of its robot file (those of CAL.json's ``robot_file``), or ``None`` when that base is
        not rigid (the paper's fitted T0).
        """
        joint_errors = model if isinstance(model, JointErrorModel) else None
        geometry = model.geometry if joint_errors is not None else model
        robot_model = geometry.with_frames(base=inv_T(tracker_T_base) @ geometry.base)
        robot = None
        if is_rigid(robot_model.base):
            # The robot-file form (mm / deg, round-off below 1e-12 cleaned): what CAL.json's robot_file and an
            # exported robot file hold, so this robot is bit for bit the one load_calibration reads back.
            robot = robot_from_dict(robot_to_dict(nominal_robot.with_model(robot_model)), "<calibration>")
        compliance = joint_errors if joint_errors is not None and "compliance" in joint_errors.kinds else None
        return cls(method=method, robot=robot, nominal_robot=nominal_robot, tracker_T_base=tracker_T_base,
                   measurement_model=geometry, position_only=error_model == "position",
                   identified_model=identified_model, compliance=compliance, joint_errors=joint_errors, **details)

    @property
    def model(self) -> KinematicModel:
        """The model that predicts measurements (tracker frame), with the identified joint errors
        when there are any: :attr:`joint_errors`, else :attr:`measurement_model`."""
        return self.measurement_model if self.joint_errors is None else self.joint_errors

    @property
    def world_T_base(self) -> np.ndarray | None:
        """The robot base frame in the cell's world frame (4, 4), mm: ``world_T_tracker · tracker_T_base``;
        ``None`` without a world registration."""
        return None if self.world is None else self.world.world_T_tracker @ self.tracker_T_base

    def require_world(self, what: str) -> np.ndarray:
        """``world_T_base``, or the input error saying that without reference nests this calibration
        cannot ``what`` (e.g. "compensate in the world frame")."""
        if self.world is None:
            raise KincalInputError(f"--frame world: this calibration has no world frame, so it cannot {what}",
                                   file=self.source, key="world_T_tracker",
                                   hint="calibrate with --world-points REF.csv (the nests' world coordinates; "
                                        "docs/world-frame.md)")
        return self.world_T_base

    def frame_T_base(self, frame: str, what: str) -> np.ndarray:
        """The robot base frame in ``frame`` (4, 4), mm: the one conversion every ``--frame`` uses.

        ``frame`` is ``"base"`` (the identity), ``"tracker"`` (``tracker_T_base``) or ``"world"``
        (``world_T_base = world_T_tracker · tracker_T_base``). A pose ``base_T_x`` is
        ``frame_T_base · base_T_x`` in that frame; a pose given in it is ``inv(frame_T_base) ·
        frame_T_x`` in the base frame. ``what`` names what the command cannot do without the frame
        ("compensate", "give poses"): a tracker frame the instruments do not determine, or a world
        frame without reference nests, is the input error saying so.
        """
        if frame == "base":
            return np.eye(4)
        if frame == "tracker":
            if not self.base_determined:
                raise KincalInputError("--frame tracker: this calibration's instruments do not determine the robot's "
                                       f"base frame, so there is no tracker frame to {what} in", file=self.source,
                                       hint="use --frame base (the arm's own frame is determined), or calibrate "
                                            "with a tracker file in the mix")
            return np.asarray(self.tracker_T_base, float)
        if frame == "world":
            return self.require_world(f"{what} in the world frame")
        raise ValueError(f"unknown frame {frame!r}: base, tracker or world")

    @property
    def flange_T_target(self) -> np.ndarray:
        """The measured target in the flange frame (4, 4), mm (orientation undetermined if position-only)."""
        return self.measurement_model.tool

    @property
    def robot_model(self) -> KinematicModel:
        """The rigid calibrated chain in the robot's base frame (``tracker_T_base`` removed); may be
        non-rigid (the paper's fitted T0). With joint errors: ``deflecting_model(frame="base")``."""
        return self.measurement_model.with_frames(base=inv_T(self.tracker_T_base) @ self.measurement_model.base)

    def deflecting_model(self, payload_kg: float | None = None, frame: str = "tracker"):
        """The model that predicts the arm: with the identified joint errors (gravity deflection,
        transmission harmonics) when there are any.

        ``frame`` ``"tracker"`` (measurements) or ``"base"`` (the robot's base frame);
        ``payload_kg`` replaces the calibration payload (``dynamics`` form only).
        """
        model = self.model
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

    def parameter_rows(self) -> list[dict]:
        """One row per error coordinate of the identified model (what ``--fix`` and the fit name).

        Keys: ``name``, ``unit`` (``mm`` / ``rad``), ``value_of`` (what ``nominal`` / ``identified``
        measure, see :func:`coordinate_values`), ``nominal``, ``identified``, ``change``, ``std`` (one
        standard deviation from the fit covariance; ``None`` when not free) and ``status``:
        ``identified``, ``redundant`` (fixed at nominal by the QR), ``insignificant`` (kept by the
        QR, then fixed at nominal by the backward elimination, :attr:`elimination`), ``fixed`` (by
        the user) or ``undetermined`` (the data cannot determine it at all: the target's
        orientation in the flange from position-only data; the base frame when
        :attr:`base_determined` is False). Read from a CAL.json: the file's rows
        (a value that was not finite is ``None`` there).
        """
        if self.fit is None:
            return [dict(r) for r in (self.data or {}).get("parameters", [])]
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
            elif not self.base_determined and name in UNDETERMINED_BY_BASE:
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


#: The former name of :class:`Calibration` (``calibrate``'s result before the two result types were one).
CalibrationResult = Calibration


#: Error coordinates that position-only data cannot determine: the target's orientation in the flange.
UNDETERMINED_BY_POSITIONS = ("tool.rx", "tool.ry", "tool.rz")

_FRAME_ERR = ("tx", "ty", "tz", "rx", "ry", "rz")

#: Error coordinates of the base frame: undetermined when no instrument determines it
#: (:attr:`Calibration.base_determined`).
UNDETERMINED_BY_BASE = tuple(f"base.{c}" for c in _FRAME_ERR)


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
