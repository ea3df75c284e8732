"""The format's constants; :class:`Calibration` is the calibration layer's own result type, re-imported here.

File formats depend on the domain, never the reverse: a CAL.json is read into, and written from,
:class:`kincal.calibration.result.Calibration`.
"""

from __future__ import annotations

from ...calibration.result import Calibration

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
