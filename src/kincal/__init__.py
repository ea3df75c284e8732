"""kincal — kinematic calibration of serial industrial robots.

Models (DH, Craig-MDH, Hayati-MDH, ZRM, POE) with batched forward kinematics and analytic
Jacobians, exact conversion between them, identifiability analysis, Levenberg–Marquardt
identification from laser-tracker data, and a digital twin of the seed paper's rig.
Lengths are in mm and angles in rad throughout; degrees appear only at the edges.
"""

from ._version import __version__  # noqa: F401  (no __all__: the API reference lists every public subpackage)
