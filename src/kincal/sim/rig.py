"""The measurement rig: where the laser tracker and the probe are, and how noisy tracker, probe and robot are.

Frames and units as in :mod:`kincal.sim.simulate`: mm, rad; ``tracker_T_base`` maps the robot's
base frame to the tracker's, ``flange_T_target`` is the probe in the model's tool frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..kinematics.transforms import inv_T, make_T, rotz, rpy_to_matrix
from ..robots.workspace import frozen_transform

__all__ = ["Rig", "random_rig"]


@dataclass(frozen=True, eq=False)
class Rig:
    """The measurement set-up: where the tracker and the probe are, and how noisy they are.

    Noise model (defaults: Leica AT960 with a T-MAC probe on a Staubli TX60, as in the paper):

    * Tracker position noise, per coordinate, isotropic:
      ``σ_p = (mpe_const_mm + mpe_per_m_mm · range_m) / mpe_coverage`` with the range the
      tracker-to-target distance. The AT960's MPE ±(15 µm + 6 µm/m) is read as a ~2σ bound
      (``mpe_coverage`` = 2), i.e. σ = 7.5 µm + 3 µm/m; at 3 m, 16.5 µm. (Treating the MPE of
      the 3D point as a per-coordinate σ overstates the noise a little; deliberately so.)
    * Probe orientation noise: a rotation vector with independent components of
      σ_r = ``orientation_mpe_rad / mpe_coverage``: the T-MAC's ±0.01° taken as a 2σ bound,
      σ_r = 0.005° ≈ 87 µrad per axis, applied on the left (tracker frame).
    * Robot repeatability: an isotropic scatter of the target position with
      σ = ``repeatability_mm / repeatability_coverage``, the ISO 9283 repeatability (TX60:
      ±0.02 mm) taken as a ±3σ bound, σ ≈ 6.7 µm. ``None`` means "the robot's
      ``metadata["repeatability_mm"]``" (0 if absent), resolved by
      :func:`~kincal.sim.simulate.simulate`. Orientation repeatability is not modelled (it is far
      below the probe's orientation noise).

    Attributes
    ----------
    tracker_T_base : (4, 4) ndarray
        Maps base-frame coordinates (mm) to tracker coordinates.
    flange_T_target : (4, 4) ndarray
        Pose of the probe (target) frame in the model's tool frame (the flange for the built-in
        robots), mm.
    mpe_const_mm, mpe_per_m_mm : float
        Tracker MPE ``±(a + b·range)``: a = 0.015 mm, b = 0.006 mm per m of range (AT960 data sheet
        as quoted by the paper).
    orientation_mpe_rad : float
        Probe orientation MPE, rad (T-MAC: 0.01°).
    mpe_coverage : float
        Number of σ an MPE bound stands for (2).
    repeatability_mm : float or None
        Robot position repeatability (±, mm), see above.
    repeatability_coverage : float
        Number of σ the repeatability bound stands for (3).
    """

    tracker_T_base: np.ndarray = field(default_factory=lambda: np.eye(4))
    flange_T_target: np.ndarray = field(default_factory=lambda: np.eye(4))
    mpe_const_mm: float = 0.015
    mpe_per_m_mm: float = 0.006
    orientation_mpe_rad: float = float(np.deg2rad(0.01))
    mpe_coverage: float = 2.0
    repeatability_mm: float | None = None
    repeatability_coverage: float = 3.0

    def __post_init__(self):
        object.__setattr__(self, "tracker_T_base", frozen_transform(self.tracker_T_base, "Rig.tracker_T_base"))
        object.__setattr__(self, "flange_T_target", frozen_transform(self.flange_T_target, "Rig.flange_T_target"))
        for name in ("mpe_const_mm", "mpe_per_m_mm", "orientation_mpe_rad"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"Rig.{name} must be finite and ≥ 0, got {v!r}")
        for name in ("mpe_coverage", "repeatability_coverage"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"Rig.{name} must be finite and > 0, got {v!r}")
        rep = self.repeatability_mm
        if rep is not None and not (np.isfinite(rep) and rep >= 0):
            raise ValueError(f"Rig.repeatability_mm must be finite and ≥ 0, got {self.repeatability_mm!r}")

    def tracker_sigma(self, range_mm) -> np.ndarray:
        """Tracker σ per coordinate (mm) at tracker-to-target distances ``range_mm`` (mm)."""
        return (self.mpe_const_mm + self.mpe_per_m_mm * np.asarray(range_mm, float) / 1000.0) / self.mpe_coverage

    @property
    def orientation_sigma(self) -> float:
        """Probe orientation σ per rotation-vector component, rad."""
        return self.orientation_mpe_rad / self.mpe_coverage

    @property
    def repeatability_sigma(self) -> float:
        """Robot scatter σ per coordinate, mm (0 while ``repeatability_mm`` is unresolved ``None``)."""
        return 0.0 if self.repeatability_mm is None else self.repeatability_mm / self.repeatability_coverage

    def to_dict(self) -> dict:
        """JSON-friendly mapping (matrices as nested lists, mm and rad)."""
        d = {k: getattr(self, k) for k in ("mpe_const_mm", "mpe_per_m_mm", "orientation_mpe_rad", "mpe_coverage",
                                           "repeatability_mm", "repeatability_coverage")}
        return {"tracker_T_base": self.tracker_T_base.tolist(), "flange_T_target": self.flange_T_target.tolist(), **d}

    @classmethod
    def from_dict(cls, d: dict) -> "Rig":
        """Inverse of :meth:`to_dict`."""
        matrices = ("tracker_T_base", "flange_T_target")
        return cls(**{k: (np.array(v, float) if k in matrices else v) for k, v in d.items()})


def random_rig(rng=None, *, distance_mm=(2000.0, 4000.0), height_mm=(0.0, 1000.0), tilt_deg=1.0,
               target_offset_mm=100.0, target_scatter_mm=10.0, target_tilt_deg=3.0,
               repeatability_mm: float | None = None, centre_mm=(0.0, 0.0, 0.0), **noise) -> Rig:
    """A random but plausible tracker and probe placement.

    Tracker: stands at a horizontal distance ``U(distance_mm)`` (default 2–4 m, the usual range for
    a small arm) from ``centre_mm`` (default the base origin;
    :func:`~kincal.sim.simulate.simulate_sets` passes the middle of the arm's prismatic travel,
    :func:`~kincal.robots.workspace.travel_centre`, so a tracker watching a robot on a 3 m track
    stands opposite the middle of the track, not its end), at an azimuth ``U(−π, π)`` (any side;
    occlusion is not modelled), its head ``U(height_mm)`` above that point (default 0–1 m: a tripod
    head at 1–1.8 m with the robot on a 0.5–0.8 m pedestal, roughly). Its frame has a heading (yaw)
    ``U(−π, π)``, independent of the azimuth (a tracker's horizontal zero is arbitrary), and is
    levelled to within a tilt of ``N(0, tilt_deg)`` about its x and y axes (1°: levelled by eye, not
    with the tracker's level).

    Probe: ``flange_T_target`` translates ``target_offset_mm`` (100 mm) along the flange z axis
    with a ``N(0, target_scatter_mm)`` (10 mm) scatter on every axis, and is tilted by
    ``N(0, target_tilt_deg)`` (3°) roll, pitch and yaw: an adapter plate that is "about" aligned.

    Parameters
    ----------
    rng : numpy.random.Generator, int or None
    distance_mm, height_mm : (low, high)
        Uniform ranges, mm.
    tilt_deg, target_tilt_deg : float
        Standard deviations, degrees.
    target_offset_mm, target_scatter_mm : float
        Nominal probe offset along the flange z axis and its per-axis σ, mm.
    centre_mm : 3 floats
        Point of the base frame the tracker's distance and height are measured from, mm.
    repeatability_mm : float or None
        Passed to :class:`Rig` (``None``: from the robot's metadata in :func:`~kincal.sim.simulate.simulate`).
    **noise
        Other :class:`Rig` noise fields (e.g. ``mpe_const_mm``).

    Returns
    -------
    Rig
    """
    rng = np.random.default_rng(rng)
    d = rng.uniform(*distance_mm)
    az = rng.uniform(-np.pi, np.pi)
    h = rng.uniform(*height_mm)
    heading = rng.uniform(-np.pi, np.pi)
    tilt = np.deg2rad(tilt_deg) * rng.standard_normal(2)
    R = rotz(heading) @ rpy_to_matrix(np.array([tilt[0], tilt[1], 0.0]))
    centre = np.asarray(centre_mm, float)
    if centre.shape != (3,) or not np.all(np.isfinite(centre)):
        raise ValueError(f"random_rig: centre_mm must be 3 finite numbers (mm), got {centre_mm!r}")
    base_T_tracker = make_T(R, centre + np.array([d * np.cos(az), d * np.sin(az), h]))
    t = np.array([0.0, 0.0, target_offset_mm]) + target_scatter_mm * rng.standard_normal(3)
    rpy = np.deg2rad(target_tilt_deg) * rng.standard_normal(3)
    return Rig(tracker_T_base=inv_T(base_T_tracker), flange_T_target=make_T(rpy_to_matrix(rpy), t),
               repeatability_mm=repeatability_mm, **noise)
