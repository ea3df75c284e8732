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

from ._check import GEOMETRY_LIMIT
from ._convert import convert_calibration, save_converted_calibration
from ._model import FORMAT, MAX_OUTLIER_LINES, Calibration  # noqa: F401  (the calibration layer's type, importable here as before)
from ._read import (
    MAX_BYTES,
    as_calibration,
    calibration_from_dict,
    calibration_if_file,
    is_calibration_file,
    load_calibration,
    load_tree_summary,
    looks_like_calibration,
    tree_summary_if_file,
)
from ._tree import TREE_KIND
from ._write import calibration_to_dict, save_calibration, summarize_statistics

__all__ = [
    "FORMAT", "GEOMETRY_LIMIT", "MAX_BYTES", "MAX_OUTLIER_LINES",
    "as_calibration", "calibration_from_dict", "calibration_to_dict", "convert_calibration",
    "calibration_if_file", "is_calibration_file", "load_calibration", "load_tree_summary", "looks_like_calibration",
    "save_calibration", "save_converted_calibration", "summarize_statistics", "tree_summary_if_file", "TREE_KIND",
]

