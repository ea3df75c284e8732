"""Simulated ISO 9283 runs: the digital twin executes a test plan cycle by cycle.

The arm and the rig are those of :func:`kincal.sim.simulate.simulate_sets` with the same seed, so a
calibration simulated with that seed calibrates the very arm this run measures. Per step ``k`` of
the plan (commanded controller joints ``q_k``)::

    attained_k = true tracker_T_target(q_k + lag_k).p + e_robot,k + drift · k / (N − 1)
    measured_k = attained_k + e_tracker,k,      orientation = exp(ω_k) · true R(q_k + lag_k)

``e_robot`` is the robot's return scatter, isotropic Gaussian with σ = RP / 3.616 per coordinate
(:func:`kincal.iso9283.metrics.repeatability_factor`: the σ whose expected ISO RP_l is the stated
RP); ``e_tracker`` is the tracker's short-term noise when it measures a point again seconds later
(σ ``tracker_sigma_mm``), far below its volumetric MPE, which is mostly systematic and would bias AP,
not RP; ``ω`` is the probe's orientation noise (the rig's σ_r). ``lag`` is the joints' backlash
along the commanded sequence (:class:`kincal.sim.backlash.Backlash`, an option, none by default):
the term a multi-directional test's vAP finds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compensation.targets import compensate_joints
from ..iso9283.evaluate import IsoRun, evaluate_with_calibration
from ..iso9283.metrics import repeatability_factor
from ..iso9283.path import make_path_plan
from ..iso9283.plan import largest_cube, make_plan
from ..kinematics.transforms import exp_so3, matrix_to_quat
from ..measurements import Measurements
from .backlash import Backlash
from .simulate import seed_sequence, simulate_sets
from .truth import Truth

__all__ = ["IsoSimulation", "measure_iso9283", "simulate_iso9283", "simulate_path", "simulated_evaluation",
           "DEFAULT_REPEATABILITY_MM", "PATH_SAMPLES", "TRACKER_SHORT_TERM_SIGMA_MM"]

#: RP used when the robot states none (``metadata.repeatability_mm``): a mid-size arm's catalogue
#: figure (an assumption, not a measured value).
DEFAULT_REPEATABILITY_MM = 0.05
#: Tracker noise σ per coordinate for repeated measurements of one point (mm): 2 µm, an assumption
#: for a laser tracker measuring a static target within seconds.
TRACKER_SHORT_TERM_SIGMA_MM = 0.002


@dataclass(frozen=True, eq=False)
class IsoSimulation:
    """A simulated run.

    Attributes
    ----------
    meas : Measurements
        Commanded controller joints and measured target poses (tracker frame, mm).
    truth : Truth
        The simulated arm and rig.
    attained : (N, 3) ndarray
        Attained target positions before the tracker's noise (tracker frame, mm).
    attained_R : (N, 3, 3) ndarray
        Attained target orientations before the probe's noise.
    repeatability_mm : float
        The RP the robot's scatter was drawn for.
    robot_sigma_mm, tracker_sigma_mm : float
        σ per coordinate of the robot scatter and of the tracker noise, mm.
    """

    meas: Measurements
    truth: Truth
    attained: np.ndarray
    attained_R: np.ndarray
    repeatability_mm: float
    robot_sigma_mm: float
    tracker_sigma_mm: float


def simulate_iso9283(robot, q, seed=None, *, repeatability_mm: float | None = None,
                     tracker_sigma_mm: float = TRACKER_SHORT_TERM_SIGMA_MM, drift_mm=(0.0, 0.0, 0.0),
                     orientation: bool = True, rig=None, errors=None, compliance=None, run: int = 0,
                     transmission=None, backlash: Backlash | None = None) -> IsoSimulation:
    """Measure the commanded steps ``q`` ((N, n) controller joints, rad / mm) on the twin of ``robot``.

    Parameters
    ----------
    repeatability_mm : float, optional
        The robot's ISO RP; default ``robot.metadata["repeatability_mm"]``, else
        :data:`DEFAULT_REPEATABILITY_MM`.
    tracker_sigma_mm : float
        Tracker short-term noise σ per coordinate, mm.
    drift_mm : (3,) array
        Total drift of the attained position over the run (tracker frame, mm), linear in the step.
    orientation : bool
        Include probe orientations.
    run : int
        Index of the run on this twin (≥ 0): each run draws its own scatter and noise.
    rig, errors, compliance, transmission
        As for :func:`kincal.sim.simulate.simulate_sets` (default: its random rig and errors, rigid arm).
    backlash : Backlash, optional
        The joints' lost motion along the sequence ``q`` (:mod:`kincal.sim.backlash`); None: none.
    """
    kw = {} if errors is None else {"errors": errors}
    _, truth = simulate_sets(robot, [0], seed, rig=rig, orientation=orientation, compliance=compliance,
                             transmission=transmission, **kw)
    return measure_iso9283(truth, robot, q, repeatability_mm=repeatability_mm, tracker_sigma_mm=tracker_sigma_mm,
                           drift_mm=drift_mm, orientation=orientation, run=run, backlash=backlash)


def measure_iso9283(truth, robot, q, *, repeatability_mm: float | None = None,
                    tracker_sigma_mm: float = TRACKER_SHORT_TERM_SIGMA_MM, drift_mm=(0.0, 0.0, 0.0),
                    orientation: bool = True, run: int = 0, backlash: Backlash | None = None) -> IsoSimulation:
    """Measure the commanded steps ``q`` on an already built twin ``truth`` of ``robot`` (a
    :class:`~kincal.sim.truth.Truth`); parameters as :func:`simulate_iso9283`. Runs of one twin
    share it: each ``run`` draws its own scatter and noise from the twin's seed."""
    q = np.atleast_2d(np.asarray(q, float))
    rep = repeatability_mm if repeatability_mm is not None else robot.metadata.get("repeatability_mm")
    rep = DEFAULT_REPEATABILITY_MM if rep is None else float(rep)
    if not (np.isfinite(rep) and rep >= 0 and np.isfinite(tracker_sigma_mm) and tracker_sigma_mm >= 0):
        raise ValueError("repeatability_mm and tracker_sigma_mm must be finite and ≥ 0")
    # Children 3, 4, … of the seed: the arm, rig and sets of simulate_sets are the first three.
    if run < 0:
        raise ValueError("run must be ≥ 0")
    rng = np.random.default_rng(np.random.SeedSequence(seed_sequence(truth.seed).entropy).spawn(4 + run)[3 + run])
    N = len(q)
    lag = None if backlash is None else backlash.lag(robot.model.joint_types, robot.to_model_joints(q))
    T = truth.true_poses(q, lag)
    sigma_r = rep / repeatability_factor()
    ramp = np.arange(N) / max(N - 1, 1)
    attained = T[:, :3, 3] + sigma_r * rng.standard_normal((N, 3)) + ramp[:, None] * np.asarray(drift_mm, float)
    position = attained + tracker_sigma_mm * rng.standard_normal((N, 3))
    w = truth.rig.orientation_sigma * rng.standard_normal((N, 3))
    quat = matrix_to_quat(exp_so3(w) @ T[:, :3, :3]) if orientation else None
    s_p = float(np.hypot(sigma_r, tracker_sigma_mm))
    s_r = truth.rig.orientation_sigma
    meas = Measurements(q=q, position=position, quaternion=quat, sigma_p=np.full(N, s_p) if s_p > 0 else None,
                        sigma_r=np.full(N, s_r) if orientation and s_r > 0 else None,
                        joint_types=robot.model.joint_types)
    return IsoSimulation(meas=meas, truth=truth, attained=attained, attained_R=T[:, :3, :3], repeatability_mm=rep,
                         robot_sigma_mm=sigma_r, tracker_sigma_mm=float(tracker_sigma_mm))


def simulated_evaluation(robot, seed, calibration, cube=None, cycles: int = 30, compliance=None, rig=None,
                         transmission=None) -> dict:
    """ISO 9283 before / after calibration on the twin of ``seed``, as the RESULT.json mapping.

    "before": the plan's nominal joints are commanded and the attained poses are compared with the
    nominal arm's command poses. "after": the same targets are commanded with joints compensated by
    ``calibration`` (:func:`kincal.compensation.targets.compensate_joints`) in a second run,
    compared with the calibrated arm's command poses. Both in the calibration's frames.

    ``calibration`` is a :class:`kincal.calibration.result.Calibration` (``calibrate``'s result or a
    CAL.json read back) of a calibration of the same twin (same seed); ``cube`` defaults to a quick largest-cube search;
    ``rig`` is that calibration's rig when it was not the seed's default (``Truth.rig``).
    """
    if cube is None:
        cube = largest_cube(robot, candidates=12, steps=9)  # a quick search: the demo budget is < 2 s
    plan = make_plan(robot, cube, cycles)
    # Fewer than six joints (a SCARA) cannot meet the nominal orientations: compensate positions.
    comp = compensate_joints(calibration, plan.q, position_only=robot.n_joints < 6)
    if not comp.ok.all():
        raise ValueError(f"compensation failed for {int((~comp.ok).sum())} of the plan's commands")
    _, truth = simulate_sets(robot, [0], seed, rig=rig, orientation=True, compliance=compliance,
                             transmission=transmission)
    runs = [measure_iso9283(truth, robot, q, run=k) for k, q in enumerate((plan.q, comp.q))]
    res = [evaluate_with_calibration(IsoRun(meas=s.meas, pose_id=plan.pose_id, cycle=plan.cycle,
                                            approach_from=plan.approach_from), calibration, robot, min_cycles=cycles)
           for s in runs]
    out = res[0]
    out["after"] = res[1]["after"]
    out["source"] = f"simulated twin of seed {seed}"
    out["after_commands"] = "compensated (kincal.compensation.targets.compensate_joints), a second run"
    out["cube"] = {"centre_mm": np.asarray(cube.centre, float).tolist(), "side_mm": float(cube.side)}
    return out


#: Commanded points per cycle of a simulated path (the controller's interpolation the twin follows).
PATH_SAMPLES = 400


def simulate_path(robot, cube, kind: str, cycles: int, seed=None, *, calibration=None, samples: int = PATH_SAMPLES,
                  rig=None, compliance=None, transmission=None, orientation: bool = False, run: int = 0,
                  backlash: Backlash | None = None):
    """The twin runs the ISO 9283 test path ``kind`` (:func:`kincal.iso9283.path.test_path`)
    ``cycles`` times and the tracker streams it.

    The controller interpolates the Cartesian path on its nominal model (``samples`` points per
    cycle, :func:`kincal.iso9283.path.make_path_plan`), or, with ``calibration``, commands those
    points' compensated joints; the arm's scatter and the tracker's noise are as in
    :func:`measure_iso9283`, and so is ``backlash``. A circle's stream closes its loop (its first point
    again). Returns
    (:class:`IsoSimulation`, cycle of each sample (N,)).
    """
    q = make_path_plan(robot, cube, kind, points=samples).q
    if calibration is not None:
        comp = compensate_joints(calibration, q, position_only=robot.n_joints < 6)
        if not comp.ok.all():
            raise ValueError(f"compensation failed for {int((~comp.ok).sum())} of the path's points")
        q = comp.q
    if kind == "circle":
        q = np.vstack([q, q[:1]])
    _, truth = simulate_sets(robot, [0], seed, rig=rig, orientation=orientation, compliance=compliance,
                             transmission=transmission)
    sim = measure_iso9283(truth, robot, np.tile(q, (cycles, 1)), orientation=orientation, run=run,
                          backlash=backlash)
    return sim, np.repeat(np.arange(1, cycles + 1), len(q))
