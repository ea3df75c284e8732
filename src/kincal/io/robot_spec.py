"""What ``--robot`` names: a built-in arm, a robot file, or the calibrated arm of a CAL.json.

The robot layer (:mod:`kincal.robots`) reads robot files only; a CAL.json is a file format of the
layer above it, so the one function that takes either lives here.
"""

from __future__ import annotations

from pathlib import Path

from ..robots.robot import Robot
from ..robots.robotfile import is_calibration_document, read_robot_document, robot_from_document
from .calfile import calibration_from_dict, calibration_if_file

__all__ = ["robot_from_spec"]


def robot_from_spec(spec: str | Path) -> Robot:
    """A built-in robot by name, a robot file (YAML or JSON) or a CAL.json by path.

    A CAL.json gives the calibrated arm in the robot's base frame, tool = ``flange_T_target``
    (:attr:`kincal.calibration.result.Calibration.robot`).

    Raises
    ------
    KincalInputError
        Unknown name; unreadable, malformed or implausible file; a calibration without a rigid base
        (the message names the file and the key).
    """
    cal = calibration_if_file(spec)
    if cal is not None:
        return cal.require_robot("stand in for a robot")
    data, label, lines = read_robot_document(spec)
    if is_calibration_document(data):  # e.g. a CAL.json whose 'format' was lost
        return calibration_from_dict(data, label).require_robot("stand in for a robot")
    return robot_from_document(data, label, lines)
