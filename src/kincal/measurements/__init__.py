"""Measurements: the data set a calibration is identified from (joint values and measured target poses)."""

from .container import Measurements

__all__ = ["Measurements"]
