"""Identification: residuals, identifiability, Levenberg–Marquardt, the calibration pipeline."""

# The built-in joint-error terms register themselves (joint_errors.JOINT_ERROR_REGISTRY), in this order.
from . import compliance, transmission  # noqa: F401
