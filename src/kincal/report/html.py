"""Temporary alias: the names ``kincal.report.html`` had; import them from :mod:`kincal.report`.

Kept only while ``kincal.cli.iso9283`` imports ``build_iso9283_report`` from here; delete this
module when that import reads ``from ..report import build_iso9283_report``.
"""

from .calibration import write_calibration_report
from .experiment import write_experiment_report
from .iso9283 import build_iso9283_report, iso9283_section

__all__ = ["build_iso9283_report", "iso9283_section", "write_calibration_report", "write_experiment_report"]
