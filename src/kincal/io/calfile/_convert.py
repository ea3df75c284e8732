"""Converting a calibration exactly to another convention, as a CAL.json or a robot file."""

from __future__ import annotations

import json
from pathlib import Path

from ...errors import KincalInputError
from ...fileio import atomic_write_text
from ...kinematics.convert import convert, fk_discrepancy
from ...kinematics.models import KinematicModel
from ...robots import robot_to_dict, save_robot
from ._model import Calibration
from ._read import calibration_from_dict
from ._write import _dumps, _frames, _model_block, calibration_to_dict

__all__ = ["convert_calibration", "save_converted_calibration"]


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
    robot = cal.require_robot("be converted exactly to another convention")
    new_robot_model = convert(robot.model, to)
    new_model = new_robot_model.with_frames(base=cal.tracker_T_base @ new_robot_model.base)
    limits = robot.limits
    step = fk_discrepancy(cal.measurement_model, new_model, n=samples, limits=limits)
    # A deep, JSON-plain copy of the file (or of what saving a fresh calibration would write): keeps every
    # key, "warnings" included.
    d = json.loads(_dumps(calibration_to_dict(cal)))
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
