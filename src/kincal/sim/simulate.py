"""Simulated calibration experiments: a perturbed "true" arm measured by a noisy laser tracker.

The simulation reproduces the experiment of the seed paper (Qiao et al. 2021, §5: Staubli TX60,
Leica AT960 laser tracker with a T-MAC probe, 50 calibration and 40 test poses in a 1000 mm cube,
five 500 mm cubes for the stability test) with a known ground truth, so an identification method
can be checked against the arm it should recover.

Frames and units
----------------
Lengths in mm, angles in rad, masses in kg, torques in N·m (N for prismatic joints).

* **base** – the frame the robot model's :meth:`~kincal.kinematics.models.KinematicModel.fk` reports in
  (its *world* frame). For the built-in robots (``base`` = identity) this is the robot's base
  frame at its foot, z up. Regions (:class:`~kincal.robots.workspace.Region`) and gravity are expressed in it.
* **tracker** – the laser tracker's measurement frame; ``tracker_T_base`` maps base
  coordinates to tracker coordinates.
* **target** – the measured probe (T-MAC / SMR) frame; ``flange_T_target`` is its pose in the
  frame at the end of the model (the model's tool frame, which is the flange for the built-ins).

A simulated measurement of pose ``j`` is::

    q_true   = C · q_commanded + c + joint_offsets (+ transmission error, + gravity deflection, if enabled)
    T_true   = tracker_T_base · true_model.fk(q_true) · flange_T_target
    position = T_true.p + e_repeat + e_tracker,   orientation = exp(ω) · T_true.R

with ``q_commanded`` the controller's joint values (what the measurement files hold), ``C``, ``c``
the robot's controller map (``Robot.to_model_joints``; the identity for most arms),
``e_repeat`` the robot's positioning scatter, ``e_tracker`` the tracker's coordinate noise
and ``ω`` the probe's orientation noise (a rotation vector in the tracker frame).

Randomness
----------
Everything is drawn from :class:`numpy.random.Generator` objects derived from one seed through
:class:`numpy.random.SeedSequence`: one stream for the arm's geometric errors, one for the rig,
one per measured set (poses, then noise). The same seed therefore gives identical outputs, the
true arm does not depend on how many poses are drawn, and :func:`simulate` with a seed gives
the first set of :func:`simulate_sets` with the same seed.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from ..measurements import Measurements
from ..robots.workspace import Region, sample_poses, travel_centre
from .errors import GeometricErrors, perturb_model
from .gravity import Compliance
from .rig import Rig, random_rig
from .transmission import Transmission
from .truth import Truth, measure

__all__ = ["simulate_sets", "simulate", "seed_sequence"]


def seed_sequence(seed) -> np.random.SeedSequence:
    """The :class:`numpy.random.SeedSequence` a simulation draws from.

    Parameters
    ----------
    seed : int, numpy.random.SeedSequence or None
        None draws fresh entropy.

    Raises
    ------
    TypeError
        For a Generator: the truth records the seed, which a Generator does not give.
    """
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, np.random.Generator):
        raise TypeError("seed must be an int (or None / SeedSequence), not a Generator: the truth records it")
    return np.random.SeedSequence(seed)


def simulate_sets(robot, sizes: Sequence[int] = (50, 40), seed=None,
                  region: Region | Sequence[Region | None] | None = None, orientation: bool = True,
                  compliance: Compliance | bool | None = None, errors: GeometricErrors = GeometricErrors(),
                  rig: Rig | None = None, transmission: Transmission | bool | None = None,
                  **sampling) -> tuple[list[Measurements], Truth]:
    """Several measured pose sets of ONE simulated arm and rig (e.g. calibration and test sets).

    The true arm (:func:`~kincal.sim.errors.perturb_model`) and, unless given, the rig
    (:func:`~kincal.sim.rig.random_rig`) are drawn once; then each set gets its own random poses
    (:func:`~kincal.robots.workspace.sample_poses`, target = the probe) and noise. The paper's experiment
    is ``sizes=(50, 40)`` in :func:`~kincal.robots.workspace.paper_cube`; its stability test is
    ``sizes=(50,) * 5`` with ``region=list(paper_regions().values())``.

    Parameters
    ----------
    robot : kincal.robots.Robot
        Nominal robot (model, joint limits; ``metadata["repeatability_mm"]`` and ``["payload_kg"]``
        are used when the rig / compliance leave them open).
    sizes : sequence of int
        Number of poses of each set.
    seed : int, numpy.random.SeedSequence or None
        None draws fresh entropy, recorded in ``Truth.seed``.
    region : Region, sequence of Region (one per set) or None
        Where the (nominal) targets must lie, base frame; None: anywhere.
    orientation : bool
        Include probe orientations (quaternions, ``sigma_r``); False gives position-only data with
        exactly the same positions.
    compliance : Compliance, True or None
        Gravity deflection; True means :meth:`~kincal.sim.gravity.Compliance.for_robot` (robot's
        payload); None: rigid.
    errors : GeometricErrors
        σ of the true arm's geometric errors.
    transmission : Transmission, True or None
        Joint transmission error; True means the defaults of
        :class:`~kincal.sim.transmission.Transmission`; None: none. It draws no random numbers, so the
        same seed gives the same arm, poses and noise with and without it.
    rig : Rig, optional
        Measurement set-up; default a :func:`~kincal.sim.rig.random_rig` around the
        :func:`~kincal.robots.workspace.travel_centre`. Its ``repeatability_mm=None`` is resolved from
        the robot's metadata (0 if absent).
    **sampling
        Passed to :func:`~kincal.robots.workspace.sample_poses` (``min_wrist_sin``,
        ``min_singular_value``, ``limit_margin``, ``max_tries``).

    Returns
    -------
    sets : list of Measurements
        ``q`` = commanded joint values (rad / mm), what the controller reports; ``position`` (mm) and
        ``quaternion`` of the probe in the tracker frame; ``sigma_p`` = the total per-coordinate σ
        (tracker and repeatability combined in quadrature), ``sigma_r`` = the probe's σ_r.
    truth : Truth
    """
    ss = seed_sequence(seed)
    arm_ss, rig_ss, sets_ss = ss.spawn(3)
    true_model, offsets = perturb_model(robot.model, errors, np.random.default_rng(arm_ss))
    if rig is None:
        rig = random_rig(np.random.default_rng(rig_ss), centre_mm=travel_centre(robot))
    if rig.repeatability_mm is None:
        rig = replace(rig, repeatability_mm=float(robot.metadata.get("repeatability_mm", 0.0)))
    if compliance is True:
        compliance = Compliance.for_robot(robot)
    elif compliance is False:
        compliance = None
    if transmission is True:
        transmission = Transmission()
    elif transmission is False:
        transmission = None
    if transmission is not None:
        transmission.harmonics(robot.n_joints)  # a wrong count fails before any work
    truth = Truth(robot=robot, true_model=true_model, joint_offsets=offsets, rig=rig, compliance=compliance,
                  seed=ss.entropy, errors=errors, transmission=transmission)
    sizes = [int(s) for s in sizes]
    regions = list(region) if isinstance(region, (list, tuple)) else [region] * len(sizes)
    if len(regions) != len(sizes):
        raise ValueError(f"{len(regions)} regions given for {len(sizes)} sets")
    out = []
    for size, reg, child in zip(sizes, regions, sets_ss.spawn(len(sizes))):
        rng = np.random.default_rng(child)
        q = sample_poses(robot, size, rng, region=reg, target=rig.flange_T_target, **sampling)
        out.append(measure(truth, q, rng, orientation))
    return out, truth


def simulate(robot, n_poses: int, seed=None, region: Region | None = None, orientation: bool = True,
             compliance: Compliance | bool | None = None, errors: GeometricErrors = GeometricErrors(),
             rig: Rig | None = None, transmission: Transmission | bool | None = None,
             **sampling) -> tuple[Measurements, Truth]:
    """One simulated measured pose set of a perturbed arm, and its ground truth.

    Equivalent to the first set of :func:`simulate_sets` with the same arguments, so the same seed
    gives the same arm, rig, poses and noise. See :func:`simulate_sets` for the parameters and the
    content of the returned :class:`~kincal.io.measurements.Measurements`.
    """
    sets, truth = simulate_sets(robot, [n_poses], seed, region=region, orientation=orientation,
                                compliance=compliance, errors=errors, rig=rig, transmission=transmission,
                                **sampling)
    return sets[0], truth
