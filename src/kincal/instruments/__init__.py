"""Instruments: what each kind of measurement observes, behind one observation protocol.

* :mod:`kincal.instruments.base` — :class:`Observations` (weighted residual rows, their
  derivatives by the observed frame and by the instrument's own unknowns) and the registry;
* :mod:`kincal.instruments.tracker` — a laser tracker's pose or position of a target, by error
  model (``pose``, ``position``, ``paper12``);
* :mod:`kincal.instruments.ballbar` — distances to pivots whose centres are identified;
* :mod:`kincal.instruments.pair_distance` — distances between two poses (a length bar, an
  interferometer on a rail), optionally with an unknown offset per bar;
* :mod:`kincal.instruments.camera` — pixels of markers seen by a fixed camera or one on the flange;
* :mod:`kincal.instruments.plane` — contacts with planes (touch probe, dial, laser distance),
  known or identified;
* :mod:`kincal.instruments.fixed_point` — the tool tip seated at fixed points whose centres are
  identified (TCP calibration);
* :mod:`kincal.instruments.relative_pose` — a sensor on one link of the robot measuring the pose
  (or position) of a target on another (a head camera seeing the hand).
"""

from .ballbar import PivotDistances, sphere_centre
from .base import INSTRUMENT_NAMES, INSTRUMENTS, Nuisance, Observations, register_instrument
from .camera import Camera, CameraObservations, project, project_jacobian
from .fixed_point import FixedPoints
from .pair_distance import PairDistances
from .plane import PlaneContacts, PlaneNuisance
from .relative_pose import RelativePoses
from .tracker import ERROR_MODEL_REGISTRY, ERROR_MODELS, ErrorModel, TrackerObservations

__all__ = ["Observations", "Nuisance", "INSTRUMENTS", "INSTRUMENT_NAMES", "register_instrument",
           "TrackerObservations", "ErrorModel", "ERROR_MODEL_REGISTRY", "ERROR_MODELS",
           "PivotDistances", "sphere_centre", "PairDistances", "PlaneContacts", "PlaneNuisance",
           "FixedPoints", "RelativePoses", "Camera", "CameraObservations", "project", "project_jacobian"]
