"""Measurements: the data set a calibration is identified from (joint values and measured target poses)."""

from .container import Measurements, as_joint_types

__all__ = ["Measurements", "as_joint_types"]
