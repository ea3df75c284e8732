"""CAL.json: the file a calibration is kept in, and the :class:`Calibration` read back from it.

A calibration is a robot: :attr:`Calibration.robot` is the calibrated arm in the robot's own base
frame (tool = ``flange_T_target``, the measured target), usable wherever a robot is, and
:attr:`Calibration.measurement_model` is the same chain seen from the tracker
(``tracker_T_base · robot``), which predicts measurements.

Each quantity has one source of truth in the file; everything else is derived from it and checked
on load, so a hand edit is either used or refused, never silently ignored (``docs/calibration-file.md``):

* sources: ``method``, ``convention`` + ``model`` (the measurement model, tracker frame, rad / mm),
  ``tracker_T_base``, ``nominal_robot_file``, ``identified_model`` (when a conversion followed the
  identification), ``options``;
* derived and verified: ``robot``, ``position_only``, ``robot_file``, ``frames``, the identified values
  of ``parameters``, ``conversion_discrepancy``;
* summaries, type-checked only: ``analysis``, ``fit``, ``fit_stats``, ``validation``, ``provenance``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import KincalInputError
from ..kinematics.models import CONVENTIONS, HayatiMDHModel, KinematicModel, frame_to_xyz_rpy, model_class
from ..kinematics.transforms import inv_T, is_rigid, rotation_error
from ..robots import Robot, robot_from_dict, robot_to_dict
from ..fileio import atomic_write_text, json_loads, read_input

__all__ = [
    "FORMAT", "Calibration", "as_calibration", "calibration_from_dict", "calibration_to_dict", "convert_calibration",
    "calibration_if_file", "is_calibration_file", "load_calibration", "looks_like_calibration", "save_calibration",
    "save_converted_calibration", "summarize_statistics",
]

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
                from ..errors import KincalInputError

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
            from ..errors import KincalInputError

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


# ----------------------------------------------------------------------------------------------
# writing
# ----------------------------------------------------------------------------------------------


def _T(T: np.ndarray) -> list:
    return np.asarray(T, dtype=float).tolist()


def _model_block(model: KinematicModel, with_convention: bool = False) -> dict:
    """A model as stored: geometry parameters by name (rad / mm) and the two frames as matrices."""
    names, units = model.param_names[6:-6], model.param_units[6:-6]
    out = {"convention": model.convention} if with_convention else {}
    out.update({"joint_types": list(model.joint_types), "params": dict(zip(names, model.params[6:-6].tolist())),
                "param_units": dict(zip(names, units))})
    if isinstance(model, HayatiMDHModel):
        out["hayati"] = list(model.hayati)
    out.update({"base_matrix": _T(model.base), "tool_matrix": _T(model.tool)})
    return out


def _frame_summary(T: np.ndarray, orientation_known: bool = True) -> dict:
    v = frame_to_xyz_rpy(T)
    return {"xyz_mm": v[:3].tolist(), "rpy_deg": np.rad2deg(v[3:]).tolist() if orientation_known else None,
            "orientation_determined": orientation_known}


def _frames(tracker_T_base, flange_T_target, position_only: bool) -> dict:
    return {"tracker_T_base": _frame_summary(tracker_T_base),
            "flange_T_target": _frame_summary(flange_T_target, not position_only)}


def summarize_statistics(stats: dict) -> dict:
    """Summary of :func:`~kincal.calibration.identify.error_statistics` without per-pose arrays.

    Keeps ``n`` and, for position (mm) and orientation (rad), the mean / RMS / max / std of the error
    norm and per axis (robot base axes) the mean |e|, RMS and max |e|.
    """
    out = {"n": int(stats["n"])}
    for k in _STAT_SCALARS + ("pos_mean_abs", "rot_mean_abs"):
        if k in stats:
            out[k] = stats[k]
    for kind in ("pos", "rot"):
        e = stats.get(f"{kind}_error")
        if e is not None and len(e):
            e = np.asarray(e, dtype=float)
            out[f"{kind}_rms_xyz"] = np.sqrt((e * e).mean(0)).tolist()
            out[f"{kind}_max_abs"] = np.abs(e).max(0).tolist()
    if "rot_norm" in stats and "rot_std" not in out:
        out["rot_std"] = float(np.std(stats["rot_norm"]))
    return out


def _clean_row(row: dict) -> dict:
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in row.items()}


def _joint_error_block(res, kind: str) -> dict | None:
    """``compliance`` / ``transmission``: the identified joint-error term, convention-free, in the
    robot's base frame (see :meth:`~kincal.calibration.joint_errors.JointErrorModel.zero_pose_terms`),
    with the model-choice figures."""
    from ..calibration.joint_errors import JointErrorModel

    if not isinstance(res.model, JointErrorModel) or kind not in res.model.kinds:
        return None
    out = res.model.zero_pose_terms(inv_T(res.tracker_T_base))[kind]
    if kind == "compliance":
        out["payload_kg"] = res.model.bodies.payload_kg
        out["model_choice"] = res.options.get("model_choice")
        el = getattr(res, "elimination", None)
        out["elimination"] = None if el is None else el.to_dict()
    else:
        out["model_choice"] = res.options.get(f"{kind}_choice")
    return out


def calibration_to_dict(res) -> dict:
    """JSON-ready mapping of a :class:`~kincal.calibration.calibrate.CalibrationResult` (the CAL.json format)."""
    position_only = res.analysis.error_model == "position"
    compliance = _joint_error_block(res, "compliance")
    transmission = _joint_error_block(res, "transmission")
    rows = res.parameter_rows()
    if compliance is not None or transmission is not None:
        # The model blocks hold the rigid geometry; each joint error is its own block.
        from dataclasses import replace

        res = replace(res, model=res.model.geometry, identified_model=res.identified_model.geometry)
    robot_model = res.robot_model
    robot_file = None
    # A non-rigid base (the paper's fitted T0) has no robot-file form; the model block still holds it.
    if is_rigid(robot_model.base):
        robot_file = robot_to_dict(res.robot.with_model(robot_model))  # names, limits, controller map kept
    converted = res.identified_model is not res.model
    outliers = [int(r) for r in res.fit.outlier_rows]
    return {
        "format": FORMAT,
        "method": res.method,
        "robot": res.robot.name,
        "convention": res.model.convention,
        "position_only": position_only,
        "model": _model_block(res.model),
        "tracker_T_base": _T(res.tracker_T_base),
        "robot_file": robot_file,
        "nominal_robot_file": robot_to_dict(res.robot),
        "identified_model": _model_block(res.identified_model, with_convention=True) if converted else None,
        "frames": _frames(res.tracker_T_base, res.model.tool, position_only),
        "parameters": [_clean_row(r) for r in rows],
        "analysis": {"rank": res.analysis.rank, "kept": list(res.analysis.kept),
                     "redundant": list(res.analysis.redundant), "condition": _finite_or_none(res.analysis.condition),
                     "observability": {k: _finite_or_none(v) for k, v in res.analysis.observability.items()},
                     "error_model": res.analysis.error_model},
        "fit": {"converged": bool(res.fit.converged), "message": res.fit.message, "iterations": res.fit.iterations,
                "cost_initial": res.fit.cost_initial, "cost": res.fit.cost, "sigma0": res.fit.sigma0,
                "n_outliers": len(outliers), "outlier_lines": outliers[:MAX_OUTLIER_LINES],
                "high_correlations": [list(c) for c in res.fit.high_correlations()]},
        "conversion_discrepancy": None if res.conversion_discrepancy is None else
        {"position_mm": res.conversion_discrepancy[0], "rotation_rad": res.conversion_discrepancy[1]},
        "fit_stats": {k: summarize_statistics(v) for k, v in res.fit_stats.items()},
        "validation": {k: summarize_statistics(v) for k, v in res.validation.items()},
        # The model choices are in their joint-error blocks.
        "options": {k: v for k, v in res.options.items() if k not in ("model_choice", "transmission_choice")},
        "provenance": res.provenance,
        "warnings": [w.to_dict() for w in res.warnings],
        **_uncertainty_blocks(res),
        "compliance": compliance,
        "transmission": transmission,
    }


def _uncertainty_blocks(res) -> dict:
    """``covariance`` (of the identified model's free coordinates; null if not finite) and
    ``cross_validation`` (null unless ``calibrate --cv``) — see :mod:`kincal.calibration.uncertainty`."""
    from ..calibration.uncertainty import ParameterCovariance, covariance_to_dict

    cov = ParameterCovariance.from_fit(res.fit)
    return {"covariance": None if cov is None else covariance_to_dict(cov),
            "cross_validation": getattr(res, "cross_validation", None) or None}


def _finite_or_none(v):
    return float(v) if v is not None and np.isfinite(v) else None


def _dumps(d: dict) -> str:
    return json.dumps(d, indent=2, allow_nan=False, default=float) + "\n"


def save_calibration(res, path: str | Path) -> None:
    """Write ``CAL.json`` atomically."""
    atomic_write_text(path, _dumps(calibration_to_dict(res)))


def as_calibration(calibration) -> Calibration:
    """A :class:`Calibration` for a ``CalibrationResult`` — exactly what saving it as CAL.json and
    loading that back gives (the same JSON text, validated), without the file — or the
    :class:`Calibration` itself."""
    if isinstance(calibration, Calibration):
        return calibration
    return calibration_from_dict(json.loads(_dumps(calibration_to_dict(calibration))))


# ----------------------------------------------------------------------------------------------
# reading and validation
# ----------------------------------------------------------------------------------------------


_REQUIRED = ("format", "method", "robot", "convention", "position_only", "model", "tracker_T_base", "robot_file",
             "nominal_robot_file", "identified_model", "frames", "parameters", "analysis", "fit",
             "conversion_discrepancy", "fit_stats", "validation", "options", "provenance", "warnings",
             "covariance", "cross_validation", "compliance")
# Optional keys: written by ``convert``; ``transmission`` since kincal wrote it (older files lack it).
_OPTIONAL = ("converted_from", "converged", "transmission")


class _Check:
    """Typed access to a parsed CAL.json: every failure names the file and the key."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, key: str | None, msg: str, hint: str | None = None):
        raise KincalInputError(msg, file=self.file, key=key or None,
                               hint=hint or "restore the file kincal wrote, or re-run kincal calibrate")

    def get(self, d: dict, key: str, where: str = ""):
        full = f"{where}.{key}" if where else key
        if not isinstance(d, dict) or key not in d:
            self.fail(full, "missing (the file is truncated or was edited)")
        return d[key], full

    def mapping(self, v, key):
        if not isinstance(v, dict):
            self.fail(key, f"expected a mapping, got {_kind(v)}")
        return v

    def listof(self, v, key, n: int | None = None):
        if not isinstance(v, list) or (n is not None and len(v) != n):
            self.fail(key, f"expected a list{'' if n is None else f' of {n}'}, got {_kind(v)}"
                           + (f" of length {len(v)}" if isinstance(v, list) else ""))
        return v

    def string(self, v, key, choices=None):
        if not isinstance(v, str):
            self.fail(key, f"expected a string, got {_kind(v)}")
        if choices is not None and v not in choices:
            self.fail(key, f"unknown value {v!r}", hint=f"use one of {', '.join(choices)}")
        return v

    def boolean(self, v, key):
        if not isinstance(v, bool):
            self.fail(key, f"expected true or false, got {_kind(v)}")
        return v

    def integer(self, v, key):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            self.fail(key, f"expected a non-negative integer, got {_kind(v)}")
        return v

    def number(self, v, key, allow_none: bool = False, limit: float | None = None):
        if v is None and allow_none:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            self.fail(key, f"expected a finite number, got {_kind(v)}")
        if limit is not None and abs(v) > limit:
            self.fail(key, f"{v:g} is beyond ±{limit:g}, larger than any robot's geometry",
                      hint="restore the value kincal wrote (mm, rad)")
        return float(v)

    def vector(self, v, key, n: int):
        self.listof(v, key, n)
        return np.array([self.number(x, f"{key}[{i}]") for i, x in enumerate(v)])

    def matrix(self, v, key, rigid: bool = True) -> np.ndarray:
        if not (isinstance(v, list) and len(v) == 4 and all(isinstance(r, list) and len(r) == 4 for r in v)):
            self.fail(key, f"expected a 4×4 matrix (4 rows of 4 numbers), got {_shape(v)}")
        T = np.array([[self.number(x, f"{key}[{i}][{j}]", limit=GEOMETRY_LIMIT) for j, x in enumerate(r)]
                      for i, r in enumerate(v)])
        if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-12):
            self.fail(key, f"last row must be [0, 0, 0, 1], got {T[3].tolist()}")
        if rigid and not is_rigid(T):
            R = T[:3, :3]
            self.fail(key, f"not a rigid transform (|RᵀR − I| = {np.abs(R.T @ R - np.eye(3)).max():.3g}, "
                           f"det R = {np.linalg.det(R):.6g})",
                      hint="its rotation part must be orthonormal with determinant +1")
        return T


def _kind(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return repr(v) if len(v) < 40 else "a string"
    return {"list": "a list", "dict": "a mapping"}.get(type(v).__name__, type(v).__name__)


def _shape(v) -> str:
    if isinstance(v, list):
        inner = {len(r) if isinstance(r, list) else "x" for r in v}
        return f"{len(v)} rows" + (f" of {'/'.join(map(str, sorted(inner, key=str)))}" if inner else "")
    return _kind(v)


def _robot_in(c: _Check, data, key: str) -> Robot:
    """A robot file embedded at ``key``; its errors name ``key.…``."""
    c.mapping(data, key)
    try:
        return robot_from_dict(data, c.file)
    except KincalInputError as exc:
        raise KincalInputError(exc.message, file=c.file, key=f"{key}.{exc.key}" if exc.key else key,
                               hint=exc.hint) from None


def _model_from_block(c: _Check, block, key: str, convention: str, joint_types, rigid_base: bool) -> KinematicModel:
    c.mapping(block, key)
    jt, jkey = c.get(block, "joint_types", key)
    c.listof(jt, jkey)
    for i, t in enumerate(jt):
        c.string(t, f"{jkey}[{i}]", ("R", "P"))
    if tuple(jt) != tuple(joint_types):
        c.fail(jkey, f"joint types {''.join(jt)} differ from the nominal robot's {''.join(joint_types)}")
    hayati = ()
    if convention == "hayati-mdh":
        h, hkey = c.get(block, "hayati", key)
        c.listof(h, hkey, len(jt))
        hayati = tuple(c.boolean(x, f"{hkey}[{i}]") for i, x in enumerate(h))
    elif "hayati" in block:
        c.fail(f"{key}.hayati", f"only a hayati-mdh model has Hayati flags (this one is {convention})")
    proto = _prototype(model_class(convention), tuple(jt), hayati)
    names, units = proto.param_names[6:-6], proto.param_units[6:-6]
    params, pkey = c.get(block, "params", key)
    c.mapping(params, pkey)
    for n in names:
        c.get(params, n, pkey)
    extra = sorted(set(params) - set(names))
    if extra:
        c.fail(f"{pkey}.{extra[0]}", f"not a parameter of this {convention} model",
               hint=f"its parameters are {', '.join(names)}")
    vals = np.array([c.number(params[n], f"{pkey}.{n}", limit=GEOMETRY_LIMIT) for n in names])
    pu, ukey = c.get(block, "param_units", key)
    c.mapping(pu, ukey)
    for n, u in zip(names, units):
        got, k = c.get(pu, n, ukey)
        if got != u:
            c.fail(k, f"unit {got!r}, but kincal stores {n} in {u}",
                   hint=f"write the value in {u} and the unit as {u!r}")
    if set(pu) - set(names):
        c.fail(f"{ukey}.{sorted(set(pu) - set(names))[0]}", "not a parameter of this model")
    _check_unit_axes(c, convention, names, vals, pkey)
    base = c.matrix(*c.get(block, "base_matrix", key), rigid=rigid_base)
    tool = c.matrix(*c.get(block, "tool_matrix", key))
    allv = np.concatenate([np.zeros(6), vals, np.zeros(6)])
    try:
        return proto.with_params(allv).with_frames(base=base, tool=tool)
    except ValueError as exc:  # a structural constraint of the convention (e.g. Hayati d = 0)
        c.fail(pkey, str(exc))


def _check_unit_axes(c: _Check, convention, names, vals, pkey):
    """ZRM / POE axis directions must stay unit vectors: kincal does not rescale an edited axis."""
    prefix = {"zrm": "u", "poe": "axis"}.get(convention)
    if prefix is None:
        return
    v = dict(zip(names, vals))
    i = 1
    while f"{prefix}{i}.x" in v:
        a = np.array([v[f"{prefix}{i}.{s}"] for s in "xyz"])
        if abs(np.linalg.norm(a) - 1.0) > 1e-9:
            c.fail(f"{pkey}.{prefix}{i}.x", f"axis {prefix}{i} is not a unit vector (norm {np.linalg.norm(a):.9g})",
                   hint="edit all three components together so that the axis stays a unit vector")
        i += 1


def _sample_q(robot: Robot, n: int = 16) -> np.ndarray:
    from ..kinematics.convert import spread_samples

    return spread_samples(robot.limits[:, 0], robot.limits[:, 1], n)


def _fk_gap(a: KinematicModel, b: KinematicModel, q: np.ndarray) -> tuple[float, float]:
    Ta, Tb = a.fk(q), b.fk(q)
    dp = float(np.linalg.norm(Ta[:, :3, 3] - Tb[:, :3, 3], axis=1).max())
    if not (is_rigid(a.base) and is_rigid(b.base)):
        return dp, 0.0  # a non-rigid base (the paper's T0) has no rotation to compare: positions only
    return dp, float(np.linalg.norm(rotation_error(Ta[:, :3, :3], Tb[:, :3, :3]), axis=1).max())


def _stats(c: _Check, v, key):
    c.mapping(v, key)
    for part in v:
        if part not in ("before", "after"):
            c.fail(f"{key}.{part}", "unknown key", hint="expected 'before' and 'after'")
    for part in ("before", "after"):
        if v and part not in v:
            c.fail(f"{key}.{part}", "missing (give both 'before' and 'after', or neither)")
    for part, s in v.items():
        k = f"{key}.{part}"
        c.mapping(s, k)
        c.integer(*c.get(s, "n", k))
        for name, x in s.items():
            if name == "n":
                continue
            if name in _STAT_SCALARS:
                c.number(x, f"{k}.{name}")
            elif name in _STAT_AXES:
                c.vector(x, f"{k}.{name}", 3)
            else:
                c.fail(f"{k}.{name}", "unknown key (CAL.json keeps summaries only; per-pose errors go to the "
                                      "--residuals CSV)")
        # Position summaries always; orientation ones all or none (full-pose data only).
        groups = [[n for n in _STAT_SCALARS + _STAT_AXES if n.startswith(kind)] for kind in ("pos", "rot")]
        for name in groups[0]:
            c.get(s, name, k)
        if any(n in s for n in groups[1]):
            for name in groups[1]:
                c.get(s, name, k)


def calibration_from_dict(d, source: str = "<CAL.json>") -> Calibration:
    """Check a parsed CAL.json mapping completely and build its :class:`Calibration`.

    Raises
    ------
    KincalInputError
        Naming ``source`` and the key: a missing key, a wrong type or shape, a non-finite number, a
        non-rigid frame, or a derived value that disagrees with its source.
    """
    from ..calibration.calibrate import METHODS

    c = _Check(source)
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        c.fail("format" if isinstance(d, dict) else None, f"not a kincal calibration file (format {FORMAT})",
               hint="pass a CAL.json written by kincal calibrate")
    unknown = sorted(set(d) - set(_REQUIRED) - set(_OPTIONAL))
    if unknown:
        import difflib

        close = difflib.get_close_matches(unknown[0], _REQUIRED + _OPTIONAL, n=1, cutoff=0.6)
        c.fail(unknown[0], "unknown key (kincal would ignore it)",
               hint=f"did you mean '{close[0]}'?" if close else "remove it")
    for k in _REQUIRED:
        c.get(d, k)
    method = c.string(d["method"], "method", METHODS)
    convention = c.string(d["convention"], "convention", tuple(CONVENTIONS))
    nominal = _robot_in(c, d["nominal_robot_file"], "nominal_robot_file")
    if c.string(d["robot"], "robot") != nominal.name:
        c.fail("robot", f"says {d['robot']!r} but nominal_robot_file is {nominal.name!r}",
               hint="'robot' is derived from nominal_robot_file.name; edit that instead")
    options = c.mapping(d["options"], "options")
    error_model = c.string(*c.get(options, "error_model", "options"), ("pose", "position", "paper12"))
    if c.string(*c.get(options, "method", "options")) != method:
        c.fail("options.method", f"is {options['method']!r} but method is {method!r}")
    fixed, fkey = c.get(options, "fixed", "options")
    for i, x in enumerate(c.listof(fixed, fkey)):
        c.string(x, f"{fkey}[{i}]")
    c.integer(*c.get(options, "n_poses", "options"))
    c.string(*c.get(options, "loss", "options"), ("linear", "huber", "soft_l1", "cauchy"))
    c.number(*c.get(options, "rank_tol", "options"))
    position_only = c.boolean(d["position_only"], "position_only")
    if position_only != (error_model == "position"):
        c.fail("position_only", f"is {str(position_only).lower()} but options.error_model is {error_model!r}",
               hint="position_only is derived from the error model the calibration used")

    tracker_T_base = c.matrix(d["tracker_T_base"], "tracker_T_base")
    # Only the paper's CPA conversion (eq 18) leaves a fitted, non-rigid base.
    model = _model_from_block(c, d["model"], "model", convention, nominal.model.joint_types,
                              rigid_base=method != "paper-zrm-mdh")
    robot_model = model.with_frames(base=inv_T(tracker_T_base) @ model.base)
    q = _sample_q(nominal)

    robot = None
    rigid = is_rigid(robot_model.base)
    if d["robot_file"] is None:
        if rigid:
            c.fail("robot_file", "is null although the calibrated base is rigid",
                   hint="restore the file kincal wrote (robot_file is derived from model and tracker_T_base)")
    else:
        if not rigid:
            c.fail("robot_file", "present although the model's base is not rigid (the paper's fitted T0)")
        robot = _robot_in(c, d["robot_file"], "robot_file")
        if robot.model.convention != convention:
            c.fail("robot_file.convention", f"is {robot.model.convention!r} but the calibration's model is "
                                            f"{convention!r}", hint="use kincal convert to change the convention")
        if robot.model.joint_types != model.joint_types:
            c.fail("robot_file.joints", "joint types differ from the model's")
        dp, dr = _fk_gap(robot.model, robot_model, q)
        if dp > _TOL_MM or dr > _TOL_RAD:
            c.fail("robot_file", f"disagrees with model and tracker_T_base by {dp:.3g} mm, {dr:.3g} rad",
                   hint="robot_file is derived from model.params, model.base_matrix/tool_matrix and tracker_T_base; "
                        "edit those, not robot_file")

    identified = model
    if d["identified_model"] is not None:
        im = c.mapping(d["identified_model"], "identified_model")
        iconv = c.string(*c.get(im, "convention", "identified_model"), tuple(CONVENTIONS))
        identified = _model_from_block(c, {k: v for k, v in im.items() if k != "convention"}, "identified_model",
                                       iconv, nominal.model.joint_types, rigid_base=True)
    _check_discrepancy(c, d, identified, model, nominal)
    compliance = None
    form, fkey = c.get(options, "compliance", "options")
    if form is not None:
        c.string(form, fkey, ("dynamics", "lumped"))
    block_form = d["compliance"].get("form") if isinstance(d["compliance"], dict) else None
    if form != block_form:
        c.fail(fkey, f"is {form!r} but the compliance block's form is {block_form!r}",
               hint="options.compliance names the form of the compliance block (null for a rigid calibration)")
    blocks = {}
    if d["compliance"] is not None:
        blocks["compliance"] = _compliance_from_block(c, d["compliance"], model)
    tflag, tkey = options.get("transmission", False), "options.transmission"
    c.boolean(tflag, tkey)
    tblock = d.get("transmission")
    if tflag != (tblock is not None):
        state = "absent" if tblock is None else "present"
        c.fail(tkey, f"is {str(tflag).lower()} but the transmission block is {state}",
               hint="options.transmission says whether the transmission block exists")
    if tblock is not None:
        blocks["transmission"] = _transmission_from_block(c, tblock, model)
    joint_errors = None
    if blocks:
        from ..calibration.joint_errors import JointErrorModel

        joint_errors = JointErrorModel.from_zero_pose_terms(model, blocks, fk_T_frame=tracker_T_base)
        identified = joint_errors.with_geometry(identified)
        if "compliance" in blocks:
            compliance = joint_errors
    _check_frames(c, d["frames"], tracker_T_base, model.tool, position_only)
    _check_parameters(c, d["parameters"], identified, position_only, nominal)
    _check_elimination(c, d)
    _check_summaries(c, d, identified)
    if "converted_from" in d:
        c.string(d["converted_from"], "converted_from", tuple(CONVENTIONS))
    if "converged" in d:
        c.boolean(d["converged"], "converged")
    for i, w in enumerate(c.listof(d["warnings"], "warnings")):
        if not isinstance(w, dict) or set(w) != {"code", "message"} or not all(isinstance(v, str) for v in w.values()):
            c.fail(f"warnings[{i}]", f"expected {{\"code\": text, \"message\": text}}, got {_kind(w)}")
    if d["covariance"] is not None:
        _check_covariance(c, d["covariance"], identified)
    if d["cross_validation"] is not None:
        _check_cross_validation(c, d["cross_validation"], position_only)
    return Calibration(method=method, robot=robot, nominal_robot=nominal, tracker_T_base=tracker_T_base,
                       measurement_model=model, position_only=position_only, data=d, source=source,
                       identified_model=identified, compliance=compliance, joint_errors=joint_errors)


def _transmission_from_block(c: _Check, block, model: KinematicModel) -> dict:
    """The ``transmission`` block checked key by key; returns it in the form
    :meth:`~kincal.calibration.transmission.TransmissionTerm.from_zero_pose_terms` takes."""
    from ..calibration.transmission import TransmissionTerm, amplitude_phase

    c.mapping(block, "transmission")
    joints, jkey = c.get(block, "joints", "transmission")
    c.listof(joints, jkey)
    n = model.n_joints
    for i, j in enumerate(joints):
        if isinstance(j, bool) or not isinstance(j, int) or not 1 <= j <= n or model.joint_types[j - 1] != "R":
            c.fail(f"{jkey}[{i}]", f"{j!r} is not a revolute joint of the arm (1 … {n})",
                   hint="a transmission harmonic belongs to a revolute joint; restore the file kincal wrote")
    if joints != sorted(set(joints)):
        c.fail(jkey, "expected distinct joint numbers in ascending order")
    term = TransmissionTerm(tuple(j - 1 for j in joints))
    expected = list(term.names(model))
    names, nkey = c.get(block, "names", "transmission")
    if c.listof(names, nkey) != expected:
        c.fail(nkey, f"expected the {len(expected)} coordinates {', '.join(expected)}" if expected else "expected []",
               hint="the names are fixed by the joints; restore the file kincal wrote")
    units, ukey = c.get(block, "units", "transmission")
    if c.listof(units, ukey, len(expected)) != list(term.units(model)):
        c.fail(ukey, "expected urad for every coordinate")
    values = c.vector(*c.get(block, "values", "transmission"), len(expected))
    if np.any(np.abs(values) > 1e5):
        c.fail("transmission.values", f"{np.abs(values).max():g} µrad is beyond ±1e5 µrad (5.7°), not a gear's "
                                      "eccentricity", hint="restore the values kincal wrote (µrad)")
    A, phi = amplitude_phase(values)
    amp = c.vector(*c.get(block, "amplitude_urad", "transmission"), len(joints))
    ph = c.vector(*c.get(block, "phase_deg", "transmission"), len(joints))
    gap = np.abs((ph - np.rad2deg(phi) + 180.0) % 360.0 - 180.0)
    if np.any(np.abs(amp - A) > 1e-6 * np.maximum(1.0, A)) or np.any((gap > 1e-6) & (A > 1e-9)):
        c.fail("transmission.amplitude_urad", "amplitude / phase disagree with the values",
               hint="amplitude_urad and phase_deg are derived from values; edit values instead")
    mc, mkey = c.get(block, "model_choice", "transmission")
    if mc is not None:
        c.mapping(mc, mkey)
    return {"joints": list(joints), "values": values.tolist()}


def _compliance_from_block(c: _Check, block, model: KinematicModel) -> dict:
    """The ``compliance`` block checked key by key; returns it in the form
    :meth:`~kincal.calibration.compliance.GravityTerm.from_zero_pose_terms` takes."""
    from ..calibration.compliance import FORMS, ComplianceModel, lumped_bodies

    c.mapping(block, "compliance")
    form = c.string(*c.get(block, "form", "compliance"), FORMS)
    g = c.vector(*c.get(block, "gravity_mps2", "compliance"), 3)
    if not 0.0 < np.linalg.norm(g) <= 100.0:
        c.fail("compliance.gravity_mps2", f"|g| = {np.linalg.norm(g):.4g} m/s², expected 0 < |g| ≤ 100")
    n = model.n_joints
    # The names a form has, in the robot-frame (zero-pose) description the block stores.
    probe = ComplianceModel(model, lumped_bodies()) if form == "lumped" else None
    expected = (probe.zero_pose_terms()["compliance"]["names"] if probe is not None
                else [f"c{i + 1}" for i in range(n)])
    names, nkey = c.get(block, "names", "compliance")
    if c.listof(names, nkey) != expected:
        c.fail(nkey, f"expected the {len(expected)} {form} coordinates {expected[0]} … {expected[-1]}",
               hint="the names are fixed by the form and the joint count; restore the file kincal wrote")
    units, ukey = c.get(block, "units", "compliance")
    exp_units = (probe.zero_pose_terms()["compliance"]["units"] if probe is not None else ["urad/Nm"] * n)
    if c.listof(units, ukey, len(expected)) != exp_units:
        c.fail(ukey, f"expected {exp_units[0]} … for the {form} form")
    values = c.vector(*c.get(block, "values", "compliance"), len(expected))
    terms = {"form": form, "gravity_mps2": g.tolist(), "values": values.tolist()}
    if form == "dynamics":
        bd, bkey = c.get(block, "bodies", "compliance")
        c.mapping(bd, bkey)
        link, lkey = c.get(bd, "link", bkey)
        c.listof(link, lkey)
        nb = len(link)
        for i, k in enumerate(link):
            if not 0 <= c.integer(k, f"{lkey}[{i}]") < n:
                c.fail(f"{lkey}[{i}]", f"link {k} is not one of 0 … {n - 1}")
        mass = c.vector(*c.get(bd, "mass_kg", bkey), nb)
        if np.any(mass < 0):
            c.fail(f"{bkey}.mass_kg", "masses must be ≥ 0 kg")
        com, ckey = c.get(bd, "com_mm", bkey)
        c.listof(com, ckey, nb)
        pts = [c.vector(p, f"{ckey}[{i}]", 3).tolist() for i, p in enumerate(com)]
        pi, pkey = c.get(block, "payload_index", "compliance")
        if pi is not None and not 0 <= c.integer(pi, pkey) < nb:
            c.fail(pkey, f"{pi} is not the index of a body (0 … {nb - 1})")
        terms.update(bodies={"link": link, "mass_kg": mass.tolist(), "com_mm": pts}, payload_index=pi)
    c.number(*c.get(block, "payload_kg", "compliance"), allow_none=True)
    mc, mkey = c.get(block, "model_choice", "compliance")
    if mc is not None:
        c.mapping(mc, mkey)
    return terms


def _check_elimination(c: _Check, d: dict) -> None:
    """``compliance.elimination`` (optional: older files lack it) lists exactly the rows of status
    ``insignificant``, each with its estimate, standard deviation and t-value."""
    block = d["compliance"] if isinstance(d["compliance"], dict) else {}
    el = block.get("elimination")
    insignificant = [r["name"] for r in d["parameters"] if r["status"] == "insignificant"]
    if el is None:
        if insignificant:
            c.fail("compliance.elimination", f"missing, but {insignificant[0]} has status 'insignificant'")
        return
    key = "compliance.elimination"
    c.mapping(el, key)
    for k in ("alpha", "t_critical"):
        c.number(*c.get(el, k, key))
    c.integer(*c.get(el, "rounds", key))
    dropped, dkey = c.get(el, "dropped", key)
    names = []
    for i, row in enumerate(c.listof(dropped, dkey)):
        c.mapping(row, f"{dkey}[{i}]")
        names.append(c.string(*c.get(row, "name", f"{dkey}[{i}]")))
        for k in ("value", "std", "t"):
            c.number(*c.get(row, k, f"{dkey}[{i}]"))
    if sorted(names) != sorted(insignificant):
        c.fail(dkey, f"lists {len(names)} coordinates, the parameter rows have {len(insignificant)} of status "
                     "'insignificant'", hint="the two are written together; restore the file kincal wrote")


def _check_covariance(c: _Check, block, identified: KinematicModel) -> None:
    """The covariance belongs to the identified model: its names, a finite symmetric PSD matrix."""
    from ..calibration.uncertainty import FORMAT as COV_FORMAT

    c.mapping(block, "covariance")
    c.string(*c.get(block, "format", "covariance"), (COV_FORMAT,))
    conv, ckey = c.get(block, "convention", "covariance")
    if c.string(conv, ckey) != identified.convention:
        c.fail(ckey, f"is {conv!r} but the identified model is {identified.convention!r}")
    free, fkey = c.get(block, "free", "covariance")
    for i, n in enumerate(c.listof(free, fkey)):
        c.string(n, f"{fkey}[{i}]", identified.error_names)
    rows, mkey = c.get(block, "matrix", "covariance")
    c.listof(rows, mkey, len(free))
    C = np.array([c.vector(r, f"{mkey}[{i}]", len(free)) for i, r in enumerate(rows)]).reshape(len(free), len(free))
    if not np.allclose(C, C.T, rtol=1e-9, atol=0) or (len(free) and np.linalg.eigvalsh(C).min() < 0):
        c.fail(mkey, "not a symmetric positive semi-definite matrix")
    units, ukey = c.get(block, "units", "covariance")
    c.listof(units, ukey, len(free))
    for i, (n, u) in enumerate(zip(free, units)):
        expected = identified.error_units[identified.error_names.index(n)]
        if u != expected:
            c.fail(f"{ukey}[{i}]", f"unit {u!r}, but {n} is in {expected}")
    c.number(*c.get(block, "sigma0", "covariance"))


def _check_cross_validation(c: _Check, cv, position_only: bool) -> None:
    c.mapping(cv, "cross_validation")
    k = c.integer(*c.get(cv, "k", "cross_validation"))
    c.integer(*c.get(cv, "seed", "cross_validation"))
    folds, fkey = c.get(cv, "folds", "cross_validation")
    c.listof(folds, fkey, k)
    stats = ("pos_mean", "pos_rms", "pos_max") + (() if position_only else ("rot_mean", "rot_rms"))
    for i, f in enumerate(folds):
        c.mapping(f, f"{fkey}[{i}]")
        for key in ("fold", "n_train", "n_test"):
            c.integer(*c.get(f, key, f"{fkey}[{i}]"))
        c.listof(*c.get(f, "rows", f"{fkey}[{i}]"))
        for key in stats:
            c.number(*c.get(f, key, f"{fkey}[{i}]"))
    total, tkey = c.get(cv, "total", "cross_validation")
    c.mapping(total, tkey)
    c.integer(*c.get(total, "n", tkey))
    for key in stats:
        c.number(*c.get(total, key, tkey))


def _check_discrepancy(c: _Check, d, identified, model, nominal):
    cd = d["conversion_discrepancy"]
    if identified is model:
        if cd is not None:
            c.fail("conversion_discrepancy", "present although no conversion followed the identification "
                                             "(identified_model is null)")
        return
    if cd is None:
        c.fail("conversion_discrepancy", "is null although identified_model says a conversion took place")
    c.mapping(cd, "conversion_discrepancy")
    dp = c.number(*c.get(cd, "position_mm", "conversion_discrepancy"))
    c.number(*c.get(cd, "rotation_rad", "conversion_discrepancy"))
    got, _ = _fk_gap(identified, model, _sample_q(nominal, 64))
    if got > dp * 1.5 + _TOL_MM:
        c.fail("conversion_discrepancy.position_mm", f"says {dp:.3g} mm, but model and identified_model differ by "
                                                     f"{got:.3g} mm", hint="edit model, not the recorded figures")


_FRAME_SOURCE = {"tracker_T_base": "tracker_T_base", "flange_T_target": "model.tool_matrix"}


def _check_frames(c: _Check, frames, tracker_T_base, flange_T_target, position_only):
    c.mapping(frames, "frames")
    want = _frames(tracker_T_base, flange_T_target, position_only)
    if set(frames) != set(want):
        extra = sorted(set(frames) ^ set(want))[0]
        c.fail(f"frames.{extra}", "missing" if extra in want else "unknown key")
    for name, w in want.items():
        k = f"frames.{name}"
        f = c.mapping(frames[name], k)
        got = c.vector(*c.get(f, "xyz_mm", k), 3)
        if np.abs(got - w["xyz_mm"]).max() > 1e-6:
            c.fail(f"{k}.xyz_mm", "disagrees with the frame's matrix",
                   hint=f"frames are derived (from {_FRAME_SOURCE[name]}); edit the matrix instead")
        if c.boolean(*c.get(f, "orientation_determined", k)) != w["orientation_determined"]:
            c.fail(f"{k}.orientation_determined", "disagrees with position_only")
        rpy, rk = c.get(f, "rpy_deg", k)
        if w["rpy_deg"] is None:
            if rpy is not None:
                c.fail(rk, "must be null: position-only data do not determine the target's orientation")
        else:
            got = c.vector(rpy, rk, 3)
            gap = np.abs((got - np.asarray(w["rpy_deg"]) + 180.0) % 360.0 - 180.0).max()
            if gap > 1e-6:
                c.fail(rk, "disagrees with the frame's matrix", hint="frames are derived; edit the matrix instead")


def _check_parameters(c: _Check, rows, identified: KinematicModel, position_only: bool, nominal: Robot):
    from ..calibration.calibrate import UNDETERMINED_BY_POSITIONS, starting_model

    c.listof(rows, "parameters")
    names, units = identified.error_names, identified.error_units
    joint_errors = dict(zip(getattr(identified, "joint_error_names", ()),
                            zip(getattr(identified, "joint_error_kinds", ()), getattr(identified, "theta", ()))))
    identified = getattr(identified, "geometry", identified)
    if len(rows) != len(names):
        c.fail("parameters", f"has {len(rows)} rows; the identified {identified.convention} model has {len(names)} "
                             "error coordinates")
    pvals = dict(zip(identified.param_names, identified.params))
    # The nominal of a parameter row is the nominal robot's geometry in the identified convention.
    start = starting_model(nominal.model, identified.convention)
    nvals = dict(zip(start.param_names, start.params))
    for i, (row, name, unit) in enumerate(zip(rows, names, units)):
        k = f"parameters[{i}]"
        c.mapping(row, k)
        if c.string(*c.get(row, "name", k)) != name:
            c.fail(f"{k}.name", f"is {row['name']!r}; row {i} of the identified model is {name!r}")
        if c.string(*c.get(row, "unit", k)) != unit:
            c.fail(f"{k}.unit", f"is {row['unit']!r}; {name} is stored in {unit}")
        kind = c.string(*c.get(row, "value_of", k), _VALUE_OF)
        v0 = c.number(*c.get(row, "nominal", k))
        v1 = c.number(*c.get(row, "identified", k))
        ch = c.number(*c.get(row, "change", k))
        c.number(*c.get(row, "std", k), allow_none=True)
        status = c.string(*c.get(row, "status", k), _STATUSES)
        if kind == "parameter":
            if name not in pvals:
                c.fail(f"{k}.value_of", f"{name} is not a parameter of the identified model")
            if abs(v1 - pvals[name]) > 1e-9 * max(1.0, abs(v1)):
                c.fail(f"{k}.identified", f"{name} = {v1!r} disagrees with the identified model ({pvals[name]!r})",
                       hint="parameter rows are derived from the model; edit model.params instead")
            if name in nvals and abs(v0 - nvals[name]) > 1e-9 * max(1.0, abs(v0)):
                c.fail(f"{k}.nominal", f"{name} = {v0!r} disagrees with nominal_robot_file ({nvals[name]!r})",
                       hint="the nominal values are derived from nominal_robot_file")
        elif name in pvals:
            c.fail(f"{k}.value_of", f"{name} is a parameter of the model, so value_of must be 'parameter'")
        elif name in joint_errors and kind != joint_errors[name][0]:
            c.fail(f"{k}.value_of", f"{name}: value_of must be {joint_errors[name][0]!r}")
        elif name not in joint_errors and kind in ("compliance", "transmission"):
            c.fail(f"{k}.value_of", f"{name}: value_of {kind!r} is for the {kind} coordinates only")
        elif name in joint_errors and abs(v1 - joint_errors[name][1]) > 1e-6 * max(1.0, abs(v1)):
            c.fail(f"{k}.identified", f"{name} = {v1!r} disagrees with the {kind} block ({joint_errors[name][1]!r})",
                   hint=f"{kind} rows are derived from the {kind} block; edit that instead")
        d = v1 - v0
        if unit == "rad":
            d = (d + np.pi) % (2 * np.pi) - np.pi
        if abs(d - ch) > 1e-9 * max(1.0, abs(v1), abs(v0)):
            c.fail(f"{k}.change", "is not identified − nominal", hint="rows are derived; edit the model instead")
        if (status == "undetermined") != (position_only and name in UNDETERMINED_BY_POSITIONS):
            c.fail(f"{k}.status", f"{status!r} disagrees with position_only")
        if status == "identified" and row["std"] is None:
            c.fail(f"{k}.std", "an identified coordinate needs its standard deviation")


def _check_summaries(c: _Check, d, identified: KinematicModel):
    names = set(identified.error_names)
    for i, n in enumerate(d["options"]["fixed"]):
        if n not in names:
            c.fail(f"options.fixed[{i}]", f"{n!r} is not an error coordinate of the identified model")
    a = c.mapping(d["analysis"], "analysis")
    c.integer(*c.get(a, "rank", "analysis"))
    for part in ("kept", "redundant"):
        v, k = c.get(a, part, "analysis")
        for i, n in enumerate(c.listof(v, k)):
            if c.string(n, f"{k}[{i}]") not in names:
                c.fail(f"{k}[{i}]", f"{n!r} is not an error coordinate of the identified model")
    c.number(*c.get(a, "condition", "analysis"), allow_none=True)
    obs, ok = c.get(a, "observability", "analysis")
    c.mapping(obs, ok)
    for n in _OBSERVABILITY:
        c.number(*c.get(obs, n, ok), allow_none=True)
    if set(obs) - set(_OBSERVABILITY):
        c.fail(f"{ok}.{sorted(set(obs) - set(_OBSERVABILITY))[0]}", "unknown observability index",
               hint=f"kincal writes {', '.join(_OBSERVABILITY)}")
    if c.string(*c.get(a, "error_model", "analysis")) != d["options"]["error_model"]:
        c.fail("analysis.error_model", "disagrees with options.error_model")
    f = c.mapping(d["fit"], "fit")
    c.boolean(*c.get(f, "converged", "fit"))
    c.string(*c.get(f, "message", "fit"))
    c.integer(*c.get(f, "iterations", "fit"))
    for k in ("cost_initial", "cost", "sigma0"):
        c.number(*c.get(f, k, "fit"))
    n_out = c.integer(*c.get(f, "n_outliers", "fit"))
    lines, lk = c.get(f, "outlier_lines", "fit")
    for i, x in enumerate(c.listof(lines, lk)):
        c.integer(x, f"{lk}[{i}]")
    if len(lines) != min(n_out, MAX_OUTLIER_LINES):
        c.fail(lk, f"lists {len(lines)} lines for {n_out} outliers")
    hc, hk = c.get(f, "high_correlations", "fit")
    for i, row in enumerate(c.listof(hc, hk)):
        c.listof(row, f"{hk}[{i}]", 3)
        c.string(row[0], f"{hk}[{i}][0]")
        c.string(row[1], f"{hk}[{i}][1]")
        c.number(row[2], f"{hk}[{i}][2]")
    _stats(c, d["fit_stats"], "fit_stats")
    if not d["fit_stats"]:
        c.fail("fit_stats", "needs 'before' and 'after'")
    _stats(c, d["validation"], "validation")
    c.mapping(d["provenance"], "provenance")


#: Largest CAL.json read: kincal writes summaries only (about 30 kB), so anything near this is not one.
MAX_BYTES = 10_000_000
#: Largest model parameter or frame entry accepted (mm or rad): 1000 km, as for measurement CSVs. A
#: hand-edited 1e308 is finite but overflows in the kinematics (numpy warnings, then a misleading line).
GEOMETRY_LIMIT = 1e9


def _duplicate_key(label: str, key: str) -> KincalInputError:
    return KincalInputError("appears twice in the same object (the second would silently win)", file=label,
                            key=key, hint="keep one")


def _parse(p: Path, label: str):
    """Parse a CAL.json, refusing oversized, deeply nested or duplicate-key documents in one line."""
    try:
        size = p.stat().st_size
    except OSError:
        size = 0  # missing or unreadable: read_input names the problem
    if size > MAX_BYTES:
        raise KincalInputError(f"file is {size} bytes, larger than the {MAX_BYTES} bytes a CAL.json has",
                               file=label, hint="CAL.json holds summaries only; re-run kincal calibrate "
                                                "(per-pose errors go to --residuals)")
    # Bounded: a device or pipe reports size 0 and could be read forever.
    raw = read_input(p, MAX_BYTES, "a CAL.json", label=label)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise KincalInputError(f"not UTF-8 text (byte {exc.start})", file=label) from None
    try:
        d, twice = json_loads(text)
    except RecursionError:
        raise KincalInputError("nested far too deeply to be a CAL.json", file=label) from None
    except json.JSONDecodeError as exc:
        raise KincalInputError(f"not valid JSON: {exc.msg}", file=label, row=exc.lineno,
                               hint="the file is truncated or was edited; restore it or re-run kincal "
                                    "calibrate") from None
    if twice is not None:
        raise _duplicate_key(label, twice)
    return d


def load_calibration(path: str | Path) -> Calibration:
    """Read and check a ``CAL.json`` (see :func:`calibration_from_dict`).

    Everything needed is embedded in the file: no robot file or built-in name it mentions is read.

    Raises
    ------
    KincalInputError
        The file is missing, not JSON, not a kincal calibration, or fails a check (the key is named).
    """
    return calibration_from_dict(_parse(Path(path), str(path)), str(path))


def looks_like_calibration(data) -> bool:
    """Whether a parsed file is meant as a CAL.json (its format, or its signature keys if the format was lost)."""
    return isinstance(data, dict) and (str(data.get("format", "")).startswith("kincal-calibration/")
                                       or "nominal_robot_file" in data or "tracker_T_base" in data)


def calibration_if_file(path: str | Path) -> Calibration | None:
    """The calibration in ``path`` when it is a CAL.json (an existing ``.json`` with the CAL.json
    ``format`` key), else ``None`` — one read and one parse for both the test and the load.

    Raises
    ------
    KincalInputError
        It is a CAL.json but fails a check (a duplicate key included).
    """
    found = _sniff(path)
    if found is None:
        return None
    d, twice = found
    if twice is not None:
        raise _duplicate_key(str(path), twice)
    return calibration_from_dict(d, str(path))


def is_calibration_file(path: str | Path) -> bool:
    """Whether ``path`` is an existing ``.json`` file in the CAL.json format (its ``format`` key).

    Never raises: anything unreadable is "not a calibration" (the robot-file reader then says why).
    """
    return _sniff(path) is not None


def _sniff(path: str | Path):
    """``(mapping, first duplicate key or None)`` of ``path`` when it is an existing ``.json`` with
    the CAL.json ``format`` key, else None; never raises (one read, one parse)."""
    p = Path(path)
    try:
        if p.suffix.lower() != ".json" or not p.is_file() or p.stat().st_size > MAX_BYTES:
            return None
        d, twice = json_loads(p.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    return (d, twice) if isinstance(d, dict) and d.get("format") == FORMAT else None


def _prototype(cls, jt: tuple[str, ...], hayati: tuple[bool, ...] = ()):
    """A model of class ``cls`` with the right joint count and structure, values to be replaced."""
    n = len(jt)
    z = np.zeros(n)
    if cls.convention == "zrm":
        return cls(jt, u=np.tile([0, 0, 1.0], (n, 1)), b=np.zeros((n + 1, 3)))
    if cls.convention == "poe":
        return cls(jt, axis=np.tile([0, 0, 1.0], (n, 1)), point=np.zeros((n, 3)))
    if cls.convention == "hayati-mdh":
        return cls(jt, theta=z, d=z, a=z, alpha=z, beta=z, hayati=hayati)
    return cls(jt, theta=z, d=z, a=z, alpha=z)


# ----------------------------------------------------------------------------------------------
# converting a calibration
# ----------------------------------------------------------------------------------------------


def convert_calibration(cal: Calibration, to: str, samples: int = 5000) -> tuple[dict, tuple[float, float]]:
    """The CAL.json mapping of ``cal`` with its model converted exactly to convention ``to``.

    Every part follows: ``convention``, ``model``, ``robot_file`` (same joint names, limits and
    metadata), ``frames``; the identification (``identified_model``, ``parameters``, statistics) is
    unchanged, and ``conversion_discrepancy`` is the largest FK difference between the identified
    model and the new one. Returns the mapping and the (mm, rad) FK discrepancy of this conversion
    over ``samples`` seeded configurations inside the joint limits.

    Raises
    ------
    KincalInputError
        The calibration has no rigid base (the paper's fitted T0) and hence no exact equivalent.
    """
    from ..kinematics.convert import convert, fk_discrepancy

    robot = cal.require_robot("be converted exactly to another convention")
    new_robot_model = convert(robot.model, to)
    new_model = new_robot_model.with_frames(base=cal.tracker_T_base @ new_robot_model.base)
    limits = robot.limits
    step = fk_discrepancy(cal.measurement_model, new_model, n=samples, limits=limits)
    d = json.loads(json.dumps(cal.data))  # a deep copy; keeps every key, "warnings" included
    identified = cal.identified_model if cal.identified_model is not None else cal.measurement_model
    identified = getattr(identified, "geometry", identified)  # the joint errors keep their own blocks
    d["convention"] = new_model.convention
    d["model"] = _model_block(new_model)
    d["robot_file"] = robot_to_dict(robot.with_model(new_robot_model))
    d["frames"] = _frames(cal.tracker_T_base, new_model.tool, cal.position_only)
    if d.get("identified_model") is None:
        d["identified_model"] = _model_block(identified, with_convention=True)
    dp, dr = fk_discrepancy(identified, new_model, limits=limits)
    d["conversion_discrepancy"] = {"position_mm": dp, "rotation_rad": dr}
    d["converted_from"] = cal.measurement_model.convention
    try:
        calibration_from_dict(d, cal.source)  # what we write must read back
    except KincalInputError as exc:  # e.g. standard DH of (nearly) parallel axes: offsets of ~1e6 mm
        where = f" (at {exc.key})" if exc.key else ""
        raise KincalInputError(f"the {to} form of this calibration cannot be written: {exc.message}{where}",
                               file=cal.source, hint="hayati-mdh and zrm / poe handle (nearly) parallel axes; "
                                                     "convert to one of those") from None
    return d, step



def save_converted_calibration(cal: Calibration, to: str, path: str | Path,
                               samples: int = 5000) -> tuple[KinematicModel, tuple[float, float]]:
    """Convert ``cal`` to convention ``to`` and write it; the extension of ``path`` decides the form.

    ``.json``: a converted CAL.json (:func:`convert_calibration`); ``.yaml`` / ``.yml``: a robot file
    of the calibrated arm in its base frame (tool = ``flange_T_target``). Returns the converted robot
    model (base frame) and the conversion's FK discrepancy (mm, rad).

    Raises
    ------
    KincalInputError
        Any other extension, or a calibration without a rigid base.
    """
    from ..robots import save_robot

    ext = Path(path).suffix.lower()
    if ext not in (".json", ".yaml", ".yml"):
        raise KincalInputError(f"unknown output type {ext or '(no extension)'!r}", file=str(path),
                               hint="use .json for a converted CAL.json or .yaml for a robot file")
    d, step = convert_calibration(cal, to, samples)
    out = calibration_from_dict(d, str(path))
    if ext == ".json":
        atomic_write_text(path, _dumps(d))
    else:
        save_robot(out.robot, path)
    return out.robot.model, step
