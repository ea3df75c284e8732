"""Where a simulated experiment puts its poses and its tracker, for any arm.

The seed paper's experiment (:mod:`kincal.sim.experiment`) calibrates in a 1000 mm cube and tests
stability in five 500 mm cubes placed for the Stäubli TX60 (:func:`~kincal.robots.workspace.paper_cube`,
:func:`~kincal.robots.workspace.paper_regions`). Those boxes miss most of a SCARA's flat workspace and
only see one end of an arm on a track, so other arms get boxes of their own, measured from their
reachable workspace:

* the arm's well-conditioned target positions (:func:`~kincal.robots.workspace.sample_poses` with the
  rig's nominal probe, 100 mm along the flange z axis), with any *carrier* (the prismatic joints
  before the first revolute one: a track, a lift) held at the middle of its travel;
* the targets within ±45° of a working direction about the base z axis: +x, or, on a carrier,
  across its travel (a robot works beside its rail, not off its end);
* the calibration box spans the 10th–90th percentile of those targets on each base axis, and is
  then stretched by the carrier's whole travel (on a 3 m track: 3 m longer along the rail, so the
  poses spread along all of it);
* the five stability boxes (the paper's ``centre``, ``up``, ``down``, ``left``, ``right``) are half
  the calibration box on every axis, shifted by a quarter of its side up, down, left and right of
  the working direction (on the paper's layout: the same 250 mm shifts of 500 mm cubes in a
  1000 mm cube). On a track, left and right lie along the rail.

The tracker (:func:`experiment_rig`) stands 1.5–3.5 m beyond the calibration box's horizontal
extent, so every pose is at least 1.5 m (above the instrument's minimum range) and at most the
instrument's maximum range from its head.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robots.workspace import Region, paper_cube, paper_regions, sample_poses
from .rig import Rig, random_rig

__all__ = ["PAPER_ROBOT", "ExperimentRegions", "carrier_joints", "experiment_regions", "experiment_rig", "twin_rig"]

#: The arm the paper's boxes were placed for; it keeps them (and the simulator's default rig).
PAPER_ROBOT = "staubli-tx60"
#: Nominal probe offset along the flange z axis, mm (that of :func:`~kincal.sim.rig.random_rig`).
PROBE_OFFSET_MM = 100.0
#: Half-width of the working sector about the base z axis, rad.
SECTOR_HALF_WIDTH = np.pi / 4
#: Percentiles of the sector's targets that bound the calibration box on each axis.
BOX_PERCENTILES = (10.0, 90.0)
#: Box centres and sides are rounded to this, mm (readable figures; far below any box size).
ROUND_MM = 10.0


@dataclass(frozen=True, eq=False)
class ExperimentRegions:
    """The sampling boxes of one arm's experiment, base frame, mm.

    Attributes
    ----------
    cube : Region
        Calibration and test poses (the paper's 1000 mm cube on its arm; a box, not always a cube).
    regions : dict of str to Region
        The five stability boxes by the paper's names.
    heading : (3,) ndarray
        Unit working direction in the base xy plane (the box lies in front of the arm along it).
    travel_mm : (3,) ndarray
        Displacement of the flange over the carrier's whole travel, base frame, mm (zeros: no carrier).
    derived : bool
        False for the paper's own boxes, True when measured from this arm's workspace.
    """

    cube: Region
    regions: dict
    heading: np.ndarray
    travel_mm: np.ndarray
    derived: bool

    def to_dict(self) -> dict:
        """JSON-ready ``{name: {"centre": [x, y, z], "side": s or [sx, sy, sz]}}``, the cube as ``"cube"``."""
        boxes = self.regions | {"cube": self.cube}
        return {n: {"centre": list(b.centre), "side": list(b.side) if np.ndim(b.side) else b.side}
                for n, b in boxes.items()}


def carrier_joints(robot) -> np.ndarray:
    """Boolean (n,): the prismatic joints before the first revolute one (a track or lift carrying the arm).

    A SCARA's quill comes after revolute joints and is part of the arm, not a carrier.
    """
    types = robot.model.joint_types
    first_r = next((i for i, t in enumerate(types) if t == "R"), len(types))
    return np.array([i < first_r and t == "P" for i, t in enumerate(types)], dtype=bool)


def _target_points(robot, q: np.ndarray) -> np.ndarray:
    model = robot.model.with_frames(tool=robot.model.tool @ _probe())
    return model.fk(robot.to_model_joints(q))[:, :3, 3]


def _probe() -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = PROBE_OFFSET_MM
    return T


def _round(x) -> np.ndarray:
    return np.round(np.asarray(x, float) / ROUND_MM) * ROUND_MM + 0.0  # + 0.0: no "-0" in a report


def experiment_regions(robot, seed: int = 0, n_samples: int = 8000) -> ExperimentRegions:
    """The calibration box and the five stability boxes of ``robot``'s simulated experiment.

    The paper's arm (:data:`PAPER_ROBOT`) gets the paper's boxes; any other arm boxes measured from
    its own reachable workspace as the module describes (seeded, so repeatable).

    Parameters
    ----------
    robot : kincal.robots.Robot
    seed : int
        Seed of the workspace sample.
    n_samples : int
        Well-conditioned configurations sampled.

    Returns
    -------
    ExperimentRegions
    """
    if robot.name == PAPER_ROBOT:
        return ExperimentRegions(cube=paper_cube(), regions=paper_regions(), heading=np.array([1.0, 0.0, 0.0]),
                                 travel_mm=np.zeros(3), derived=False)
    carrier = carrier_joints(robot)
    lim = np.asarray(robot.limits, float)
    q = sample_poses(robot, n_samples, np.random.default_rng(seed), target=_probe())
    q_lo, q_hi = q.copy(), q.copy()
    q[:, carrier] = lim[carrier].mean(axis=1)  # the arm at mid-travel: the carrier only translates it
    q_lo[:, carrier], q_hi[:, carrier] = lim[carrier, 0], lim[carrier, 1]
    pts = _target_points(robot, q)
    travel = (_target_points(robot, q_hi[:1]) - _target_points(robot, q_lo[:1]))[0] if carrier.any() else np.zeros(3)
    # The arm's column: where the first revolute joint's axis meets the base plane at mid-travel.
    first_r = int(np.argmin(carrier)) if not carrier.all() else 0
    frames = robot.model.chain.joint_frames(robot.to_model_joints(q[:1]))[0]
    column = frames[first_r, :3, 3]
    heading = np.array([1.0, 0.0, 0.0])
    if np.hypot(*travel[:2]) > 1e-9:
        across = np.cross([0.0, 0.0, 1.0], travel)
        heading = across / np.linalg.norm(across)
    rel = pts[:, :2] - column[:2]
    cosang = (rel @ heading[:2]) / np.maximum(np.linalg.norm(rel, axis=1), 1e-12)
    front = pts[cosang >= np.cos(SECTOR_HALF_WIDTH)]
    if len(front) < 100:  # a working range that does not face the heading: take the whole workspace
        front = pts
    lo, hi = np.percentile(front, BOX_PERCENTILES, axis=0)
    centre = _round(0.5 * (lo + hi))
    # Sides in whole multiples of 4 × ROUND_MM: the half-size boxes shifted by a quarter side stay round and inside.
    side = np.maximum(np.ceil((hi - lo + np.abs(travel)) / (4 * ROUND_MM)), 1.0) * 4 * ROUND_MM
    cube = Region(tuple(centre), tuple(side), "calibration-box")
    lateral = np.cross([0.0, 0.0, 1.0], heading)
    half, quarter = side / 2.0, side / 4.0
    shifts = {"centre": np.zeros(3), "up": np.array([0.0, 0.0, quarter[2]]), "down": np.array([0.0, 0.0, -quarter[2]]),
              "left": lateral * quarter, "right": -lateral * quarter}
    regions = {n: Region(tuple(_round(centre + s)), tuple(half), n) for n, s in shifts.items()}
    return ExperimentRegions(cube=cube, regions=regions, heading=heading, travel_mm=travel, derived=True)


def experiment_rig(boxes: ExperimentRegions, rng, *, clearance_mm=(1500.0, 3500.0), height_mm=(0.0, 1000.0),
                   max_range_mm: float = 20000.0) -> Rig | None:
    """A random rig whose tracker sees every box of ``boxes`` within its range; None for the paper's boxes.

    The tracker head stands ``U(clearance_mm)`` (1.5–3.5 m) beyond the horizontal half-diagonal of
    the calibration box, from its centre, at any azimuth, ``U(height_mm)`` above it
    (:func:`~kincal.sim.rig.random_rig` otherwise). The paper's boxes keep the simulator's
    default rig (``None``), so the paper's arm is simulated as before.

    Parameters
    ----------
    boxes : ExperimentRegions
    rng : numpy.random.Generator or int
    clearance_mm, height_mm : (low, high)
        Uniform ranges, mm.
    max_range_mm : float
        The instrument's largest tracker-to-target distance, mm (20 m: a Leica AT960 with a T-MAC).

    Raises
    ------
    ValueError
        If the farthest box corner could be beyond ``max_range_mm``.
    """
    if not boxes.derived:
        return None
    cube = boxes.cube
    half = 0.5 * np.broadcast_to(np.asarray(cube.side, float), (3,))
    reach = float(np.hypot(half[0], half[1]))
    farthest = float(np.linalg.norm([2 * reach + clearance_mm[1], 0.0, half[2] + height_mm[1]]))
    if farthest > max_range_mm:
        raise ValueError(f"the {cube.describe()} is too large for a tracker of {max_range_mm / 1000:g} m range: "
                         f"its far corner could be {farthest / 1000:.1f} m from the tracker")
    return random_rig(rng, distance_mm=(reach + clearance_mm[0], reach + clearance_mm[1]), height_mm=height_mm,
                      centre_mm=cube.centre)


def twin_rig(robot, seed: int, boxes: ExperimentRegions | None = None) -> Rig | None:
    """The rig of ``robot``'s twin of ``seed``: :func:`experiment_rig` of its boxes, drawn from the
    seed's rig stream (the one :func:`~kincal.sim.simulate.simulate_sets` uses for its default).

    ``None`` (the simulator's default rig) on the paper's arm. ``kincal simulate``, ``simulate
    --iso9283`` and ``demo`` all take it, so one seed is one arm and one rig in each of them.
    ``boxes``: the robot's :func:`experiment_regions`, if already at hand.
    """
    boxes = experiment_regions(robot) if boxes is None else boxes
    if not boxes.derived:
        return None
    return experiment_rig(boxes, np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[1]))
