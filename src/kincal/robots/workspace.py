"""Workspace sampling: random joint configurations of an arm, its target in a box, away from singularities.

Frames: boxes (:class:`Region`) and target positions are in the robot's base frame, the frame the
nominal model's :meth:`~kincal.kinematics.models.KinematicModel.fk` reports in (for the built-in
robots its foot, z up); lengths in mm, angles in rad. Joint values are controller values (what a
robot program commands); ``robot.to_model_joints`` maps them to the model's. The paper's
calibration cube and stability cubes (:func:`paper_cube`, :func:`paper_regions`) are placed for the
Stäubli TX60.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.models import KinematicModel
from ..kinematics.transforms import is_rigid

__all__ = [
    "CHARACTERISTIC_LENGTH_MM",
    "Region",
    "paper_cube",
    "paper_regions",
    "travel_centre",
    "sample_poses",
    "jacobian_min_singular_value",
    "frozen_transform",
]

#: Length (mm) that makes the joint Jacobian's position rows commensurate with its rotation rows
#: in the singularity test of :func:`sample_poses`: a 1 m lever, the size of a small arm's reach.
CHARACTERISTIC_LENGTH_MM = 1000.0


def frozen_transform(T, name: str) -> np.ndarray:
    """A checked, read-only float copy of a rigid transform.

    Parameters
    ----------
    T : (4, 4) array_like
        Homogeneous transform, mm.
    name : str
        What ``T`` is, for the error message.

    Returns
    -------
    (4, 4) ndarray
        Not writeable.

    Raises
    ------
    ValueError
        If ``T`` is not a finite 4×4 array or its rotation block is not orthonormal.
    """
    a = np.array(T, dtype=float)
    if a.shape != (4, 4) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite 4×4 transform, got shape {a.shape}")
    if not is_rigid(a):
        raise ValueError(f"{name} is not a rigid transform (rotation block not orthonormal or last row not 0 0 0 1)")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Region:
    """An axis-aligned box in the robot base frame (the frame of the nominal model's ``fk``).

    Attributes
    ----------
    centre : tuple of 3 float
        Centre, mm.
    side : float or tuple of 3 float
        Edge length(s), mm (one number: a cube).
    name : str
        Label for reports.
    """

    centre: tuple[float, float, float]
    side: float | tuple[float, float, float]
    name: str = ""

    def __post_init__(self):
        c = np.asarray(self.centre, float)
        s = np.broadcast_to(np.asarray(self.side, float), (3,))
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"Region.centre must be 3 finite numbers (mm), got {self.centre!r}")
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ValueError(f"Region.side must be > 0 (mm), got {self.side!r}")
        object.__setattr__(self, "centre", tuple(float(x) for x in c))
        side = float(s[0]) if np.ndim(self.side) == 0 else tuple(float(x) for x in s)
        object.__setattr__(self, "side", side)

    @property
    def lower(self) -> np.ndarray:
        """Lower corner (3,), mm."""
        return np.asarray(self.centre) - 0.5 * np.broadcast_to(np.asarray(self.side, float), (3,))

    @property
    def upper(self) -> np.ndarray:
        """Upper corner (3,), mm."""
        return np.asarray(self.centre) + 0.5 * np.broadcast_to(np.asarray(self.side, float), (3,))

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean (N,): which points (N, 3), mm, lie inside the box (boundary included)."""
        p = np.asarray(points, float)
        return np.all((p >= self.lower) & (p <= self.upper), axis=-1)

    def describe(self) -> str:
        """One-line description for messages, e.g. ``"up box centred at (500, 0, 800) mm, side 500 mm"``."""
        c = ", ".join(f"{x:g}" for x in self.centre)
        s = f"{self.side:g}" if np.ndim(self.side) == 0 else " × ".join(f"{x:g}" for x in self.side)
        return f"{self.name + ' ' if self.name else ''}box centred at ({c}) mm, side {s} mm"


def paper_cube() -> Region:
    """The paper's calibration region: a 1000 mm cube centred at (550, 0, 550) mm, base frame.

    With the TX60's base frame at its foot (shoulder 375 mm up, 670 mm shoulder-to-flange reach),
    only part of the cube is reachable; poses are drawn in that part.
    """
    return Region((550.0, 0.0, 550.0), 1000.0, "paper-cube")


def paper_regions() -> dict[str, Region]:
    """The paper's five 500 mm stability cubes in the front workspace (base frame, mm).

    The paper gives no centres; these are chosen for the TX60 (base frame at the foot, shoulder
    at z = 375 mm, 670 mm shoulder-to-flange reach, ~100 mm probe): ``centre`` (500, 0, 550),
    ``up`` (500, 0, 800), ``down`` (500, 0, 300), ``left`` (500, 250, 550), ``right``
    (500, −250, 550), each neighbour shifted by half a side from the centre cube. No 500 mm cube
    this far out is entirely reachable, so x = 500 mm rather than the paper cube's 550 mm keeps
    most of every cube within reach. Measured with uniform joint-space sampling, a 100 mm probe
    along the flange axis and the default singularity thresholds of :func:`sample_poses`
    (acceptance rate; share of the cube's 50 mm cells that received targets): centre 5.6 %, 95 %;
    up 4.8 %, 74 % (its far upper edge is out of reach); down 4.5 %, 99 %; left and right 4.7 %,
    87 %. For another robot build :class:`Region` boxes of its own.
    """
    side = 500.0
    return {
        "centre": Region((500.0, 0.0, 550.0), side, "centre"),
        "up": Region((500.0, 0.0, 800.0), side, "up"),
        "down": Region((500.0, 0.0, 300.0), side, "down"),
        "left": Region((500.0, 250.0, 550.0), side, "left"),
        "right": Region((500.0, -250.0, 550.0), side, "right"),
    }


def travel_centre(robot) -> np.ndarray:
    """Where the arm's prismatic joints put it in the middle of their travel, base frame, mm (3,).

    The flange's displacement when every prismatic joint goes from controller value 0 to the
    middle of its limits, the revolute joints at controller 0: on a track along x from 0 to
    3000 mm, (1500, 0, 0); zeros for an arm without prismatic joints.
    """
    n = robot.n_joints
    prismatic = np.array([t == "P" for t in robot.model.joint_types])
    q_mid = np.zeros((1, n))
    q_mid[0, prismatic] = np.asarray(robot.limits, float)[prismatic].mean(axis=1)
    p = robot.model.with_frames(tool=np.eye(4)).fk(robot.to_model_joints(np.vstack([np.zeros((1, n)), q_mid])))
    return p[1, :3, 3] - p[0, :3, 3]


def _wrist_measure(frames: np.ndarray, joint_types) -> np.ndarray | None:
    """``|z_{n-2} × z_n|`` (sine of the angle between the first and last wrist axes), or None."""
    n = len(joint_types)
    if n < 5 or any(t != "R" for t in joint_types[-3:]):
        return None
    return np.linalg.norm(np.cross(frames[:, n - 3, :3, 2], frames[:, n - 1, :3, 2]), axis=-1)


def jacobian_min_singular_value(model: KinematicModel, q: np.ndarray, length_mm: float) -> np.ndarray:
    """Smallest singular value of the target's dimensionless joint Jacobian, the conditioning test of
    :func:`sample_poses`.

    Parameters
    ----------
    model : KinematicModel
    q : (N, n) array
        Model joint values, rad / mm.
    length_mm : float
        Characteristic length, mm (:data:`CHARACTERISTIC_LENGTH_MM`).

    Returns
    -------
    (N,) ndarray
        Dimensionless.
    """
    # Dimensionless: position rows per length_mm, and a prismatic joint's column per length_mm of
    # travel (a revolute column is already per radian), so a track or a SCARA quill counts as much
    # as a joint turning a 1 m lever.
    J = model.joint_jacobian(q).copy()
    J[:, :3] /= length_mm
    prismatic = np.array([t == "P" for t in model.joint_types])
    J[:, :, prismatic] *= length_mm
    return np.linalg.svd(J, compute_uv=False)[:, -1]


def sample_poses(robot, n: int, rng=None, region: Region | None = None, true_model: KinematicModel | None = None,
                 min_wrist_sin: float = 0.1, min_singular_value: float = 0.005, limit_margin: float = 0.0,
                 target: np.ndarray | None = None, max_tries: int = 1_000_000, batch: int = 4096,
                 return_stats: bool = False, accept=None):
    """Random joint configurations inside the limits, with the target in a region, away from singularities.

    Controller joint values are drawn uniformly within the joint limits (which are controller
    values) shrunk by ``limit_margin`` at each end, in batches, and kept in draw order if, at the
    model joint values they command (``robot.to_model_joints``),

    * the target point — the model's tool point, followed by ``target`` (e.g. the rig's
      ``flange_T_target``) if given — lies inside ``region`` (base frame; any position if None);
    * the wrist is away from its singularity: when the last three joints are revolute,
      ``|z_{n-2} × z_n| ≥ min_wrist_sin`` (the sine of the angle between the first and last
      wrist axes, i.e. ``|sin q5|`` for a spherical wrist such as the TX60's; 0.1 ≈ 5.7°);
    * the arm as a whole is well-conditioned: the smallest singular value of the target's joint
      Jacobian (6 × n), with its position rows divided by :data:`CHARACTERISTIC_LENGTH_MM`
      (1000 mm) so both row blocks are dimensionless, is ≥ ``min_singular_value``. The default
      0.005 rejects about 5 % of uniformly drawn TX60 configurations, 99 % of them within 50 mm
      of the shoulder singularity (wrist centre near the J1 axis) or within a sine of 0.1 of the
      elbow (stretched or folded arm) or wrist singularity.

    Self-collisions and collisions with the floor or cell are not checked.

    Parameters
    ----------
    robot : kincal.robots.Robot
        Gives the nominal model and the joint limits (rad / mm).
    n : int
        Number of configurations wanted.
    rng : numpy.random.Generator, int or None
    region : Region, optional
    true_model : KinematicModel, optional
        If given, the region and singularity tests use this model instead of ``robot.model``
        (e.g. to guarantee the *true* targets lie in the box); by default the nominal model is
        used, as a real experiment plans its poses with the controller's model.
    min_wrist_sin, min_singular_value : float
        Singularity thresholds (0 disables a test).
    limit_margin : float
        Distance kept from each joint limit, rad (revolute) / mm (prismatic).
    target : (4, 4) array, optional
        Transform from the model's tool frame to the target whose position is tested.
    max_tries : int
        Largest number of configurations drawn before giving up.
    batch : int
        Configurations drawn per batch (changes the random stream, not the distribution).
    return_stats : bool
        Also return ``{"tries": …, "accepted": …, "acceptance": …}`` (accepted counts every
        configuration that passed, which can exceed ``n`` in the last batch).
    accept : callable, optional
        A further test ``accept(q_model, base_T_target) -> (N,) bool`` on the configurations that
        passed the others (model joint values; ``base_T_target``: (N, 4, 4), mm, of the model used for
        the region),
        e.g. the laser tracker's line of sight (:class:`kincal.calibration.plan.Tracker`).

    Returns
    -------
    q : (n, n_joints) ndarray
        Controller joint values (what a robot program commands and the controller reports), rad /
        mm; the model's joint values are ``robot.to_model_joints(q)``.
    stats : dict
        Only with ``return_stats``.

    Raises
    ------
    ValueError
        If fewer than ``n`` configurations pass after ``max_tries`` draws (region out of reach,
        thresholds too strict), or the limits shrunk by the margin are empty.
    """
    rng = np.random.default_rng(rng)
    model = robot.model if true_model is None else true_model
    if target is not None:
        model = model.with_frames(tool=model.tool @ frozen_transform(target, "target"))
    lim = np.asarray(robot.limits, float)
    lo, hi = lim[:, 0] + limit_margin, lim[:, 1] - limit_margin
    if np.any(lo >= hi):
        raise ValueError(f"limit_margin {limit_margin} leaves no room between the joint limits of {robot.name}")
    if n < 0 or max_tries < 1 or batch < 1:
        raise ValueError("n must be ≥ 0, max_tries and batch ≥ 1")
    kept, count, tries, accepted = [], 0, 0, 0
    while count < n and tries < max_tries:
        m = min(batch, max_tries - tries)
        q = rng.uniform(lo, hi, size=(m, len(lo)))  # controller values: the limits are theirs
        qm = robot.to_model_joints(q)
        tries += m
        if region is not None:
            keep = region.contains(model.fk(qm)[:, :3, 3])
            q, qm = q[keep], qm[keep]
        if len(q) and min_wrist_sin > 0:
            w = _wrist_measure(model.chain.joint_frames(qm), model.joint_types)
            if w is not None:
                q, qm = q[w >= min_wrist_sin], qm[w >= min_wrist_sin]
        if len(q) and min_singular_value > 0:
            keep = jacobian_min_singular_value(model, qm, CHARACTERISTIC_LENGTH_MM) >= min_singular_value
            q, qm = q[keep], qm[keep]
        if len(q) and accept is not None:
            keep = np.asarray(accept(qm, model.fk(qm)), dtype=bool)
            q, qm = q[keep], qm[keep]
        accepted += len(q)
        kept.append(q)
        count += len(q)
    if count < n:
        where = region.describe() if region is not None else "anywhere in the workspace"
        raise ValueError(
            f"sample_poses: only {count} of {n} configurations of {robot.name} accepted after {tries} random draws "
            f"(target {where}, |wrist sin| ≥ {min_wrist_sin}, Jacobian σ_min ≥ {min_singular_value}"
            f"{', and the given acceptance test' if accept is not None else ''}); the region "
            f"is probably (mostly) out of reach: move it closer to the robot, enlarge it, relax the thresholds or "
            f"raise max_tries")
    q = np.concatenate(kept, axis=0)[:n] if kept else np.empty((0, len(lo)))
    if return_stats:
        return q, {"tries": tries, "accepted": accepted, "acceptance": accepted / tries}
    return q
