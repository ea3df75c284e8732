"""Compensation: the joint commands that put the real (calibrated) arm on its targets.

Sits above :mod:`kincal.calibration` (it takes a calibration) and below :mod:`kincal.io` (program
filters use it). :mod:`kincal.compensation.targets` holds the solver; ``docs/compensation.md``
gives the frames.
"""

from .targets import (
                      Compensation,
                      CompensationWarning,
                      compensate,
                      compensate_joints,
                      compensation_robots,
                      flange_alignment,
                      parse_tool,
                      tcp_models,
)

__all__ = ["Compensation", "CompensationWarning", "compensate", "compensate_joints", "compensation_robots",
           "flange_alignment", "parse_tool", "tcp_models"]
