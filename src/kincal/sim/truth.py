"""Ground truth of a simulated experiment, its JSON mapping, and its noisy tracker measurements.

The measurement model (frames, units, noise terms) is described in :mod:`kincal.sim.simulate`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from ..kinematics.models import KinematicModel, ZRMModel
from ..kinematics.transforms import exp_so3, matrix_to_quat
from ..measurements import Measurements
from ..robots import robot_from_dict, robot_to_dict
from .errors import GeometricErrors
from .gravity import Compliance, gravity_deflection
from .rig import Rig
from .transmission import Transmission

__all__ = ["Truth", "measure", "truth_to_dict", "truth_from_dict"]

_TRUTH_FORMAT = "kincal-truth/1"


@dataclass(frozen=True, eq=False)
class Truth:
    """Ground truth of a simulated experiment.

    Attributes
    ----------
    robot : kincal.robots.Robot
        The nominal robot (model, limits, metadata) the experiment was simulated for.
    true_model : ZRMModel
        The perturbed arm, base frame = the nominal model's world frame (mm, rad).
    joint_offsets : (n,) ndarray
        Joint zero offsets of the model's joint variables, rad / mm: the arm is at
        ``robot.to_model_joints(q_commanded) + joint_offsets`` (+ deflection), ``q_commanded``
        being controller values.
    rig : Rig
        Tracker and probe placement and noise levels (repeatability resolved to a number).
    compliance : Compliance or None
        Gravity compliance used, None if the arm was rigid.
    seed : int or None
        Entropy of the :class:`numpy.random.SeedSequence` everything was drawn from; passing it
        as ``seed`` again reproduces the experiment.
    errors : GeometricErrors
        Standard deviations the true arm was drawn with.
    transmission : Transmission or None
        Joint transmission error used, None if the gears were perfect.
    """

    robot: object
    true_model: ZRMModel
    joint_offsets: np.ndarray
    rig: Rig
    compliance: Compliance | None
    seed: int | None
    errors: GeometricErrors = GeometricErrors()
    transmission: Transmission | None = None

    def __post_init__(self):
        o = np.array(self.joint_offsets, float)
        o.setflags(write=False)
        object.__setattr__(self, "joint_offsets", o)

    def drifted(self, strain: float = 0.0, jumps: dict[int, float] | None = None) -> Truth:
        """The same twin after a drift: every link vector of the true arm × (1 + ``strain``) (thermal
        growth: 23e-6 / K for aluminium) and the zero of each joint ``i`` (0-based) of ``jumps`` moved by
        its value (rad / mm: a re-mastering jump); rig, compliance and transmission as they are."""
        offsets = self.joint_offsets.copy()
        for i, jump in (jumps or {}).items():
            offsets[i] += jump
        return replace(self, true_model=replace(self.true_model, b=self.true_model.b * (1.0 + strain)),
                       joint_offsets=offsets)

    def noise_free(self) -> Truth:
        """The same twin measured without noise (tracker MPE, orientation noise and repeatability 0)."""
        return replace(self, rig=replace(self.rig, mpe_const_mm=0.0, mpe_per_m_mm=0.0, orientation_mpe_rad=0.0,
                                         repeatability_mm=0.0))

    @property
    def compliant(self) -> bool:
        """True if gravity deflection is simulated."""
        return self.compliance is not None

    def target_model(self) -> KinematicModel:
        """The true arm with the probe appended: its ``fk`` gives ``base_T_target`` (mm)."""
        m = self.true_model
        return m.with_frames(tool=m.tool @ self.rig.flange_T_target)

    _target_model = target_model  # kept for callers of the earlier private name

    def deflection(self, q: np.ndarray) -> np.ndarray:
        """Gravity deflection (N, n) of the model's joints, rad / mm, at commanded controller values
        ``q`` (zero if rigid).

        Computed on the true arm at ``robot.to_model_joints(q) + joint_offsets`` with the payload
        at the probe.
        """
        q = np.atleast_2d(np.asarray(q, float))
        if self.compliance is None:
            return np.zeros_like(q)
        return gravity_deflection(self.target_model(), self.robot.to_model_joints(q) + self.joint_offsets,
                                  self.compliance)

    def true_joints(self, q: np.ndarray, lag: np.ndarray | None = None) -> np.ndarray:
        """Actual model joint values (N, n) for commanded controller values ``q`` (N, n): the
        controller map, the zero offsets, a gear's lag behind the command (``lag`` (N, n), rad / mm,
        e.g. :meth:`kincal.sim.backlash.Backlash.lag` of a commanded sequence; None: none), the
        transmission error (if any), plus deflection if compliant (at the angles the gears give)."""
        q = np.atleast_2d(np.asarray(q, float))
        qt = self.robot.to_model_joints(q) + self.joint_offsets
        if lag is not None:
            qt = qt + lag
        if self.transmission is not None:
            qt = qt + self.transmission.error(self.true_model.joint_types, qt)
        if self.compliance is not None:
            qt = qt + gravity_deflection(self.target_model(), qt, self.compliance)
        return qt

    def true_poses(self, q: np.ndarray, lag: np.ndarray | None = None) -> np.ndarray:
        """Noise-free ``tracker_T_target`` (N, 4, 4), mm, for commanded controller values ``q`` (N, n)
        (``lag`` as for :meth:`true_joints`)."""
        return self.rig.tracker_T_base @ self.target_model().fk(self.true_joints(q, lag))

    def to_dict(self) -> dict:
        """JSON-friendly mapping; see :func:`truth_to_dict`."""
        return truth_to_dict(self)


def truth_to_dict(truth: Truth) -> dict:
    """The ground truth as a JSON-friendly mapping (lists, floats, strings).

    ``robot`` is the true arm in the robot-file format (``kincal.robots.robot_to_dict``: mm and
    degrees, convention ``zrm``); ``joint_offsets`` are in rad (mm for prismatic joints); the rig's
    matrices are nested lists (mm).
    """
    comp = None if truth.compliance is None else asdict(truth.compliance)
    return {
        "format": _TRUTH_FORMAT,
        "nominal_robot": truth.robot.name,
        "seed": truth.seed,
        "robot": robot_to_dict(truth.robot.with_model(truth.true_model)),
        "nominal": robot_to_dict(truth.robot),
        "joint_offsets": [float(x) for x in truth.joint_offsets],
        "joint_offsets_units": ["rad" if t == "R" else "mm" for t in truth.true_model.joint_types],
        "rig": truth.rig.to_dict(),
        "compliance": comp,
        "transmission": None if truth.transmission is None else asdict(truth.transmission),
        "errors": asdict(truth.errors),
    }


def truth_from_dict(d: dict) -> Truth:
    """Inverse of :func:`truth_to_dict` (also accepts the mapping after a JSON round trip)."""
    if d.get("format") != _TRUTH_FORMAT:
        raise ValueError(f"not a kincal truth mapping (format {d.get('format')!r}, expected {_TRUTH_FORMAT!r})")
    true_robot = robot_from_dict(d["robot"], "<truth>")
    nominal = robot_from_dict(d["nominal"], "<truth nominal>")
    comp = d.get("compliance")
    if comp is not None:
        comp = Compliance(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in comp.items()})
    tr = d.get("transmission")
    if tr is not None:
        tr = Transmission(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in tr.items()})
    return Truth(robot=nominal, true_model=true_robot.model, joint_offsets=np.array(d["joint_offsets"]),
                 rig=Rig.from_dict(d["rig"]), compliance=comp, seed=d.get("seed"),
                 errors=GeometricErrors(**d.get("errors", {})), transmission=tr)


def measure(truth: Truth, q: np.ndarray, rng=None, orientation: bool = True) -> Measurements:
    """Simulated tracker measurements of given commanded configurations (e.g. a planned pose set).

    Parameters
    ----------
    truth : Truth
        The simulated arm and rig (from :func:`~kincal.sim.simulate.simulate_sets`).
    q : (N, n) array
        Commanded (controller) joint values, rad / mm.
    rng : numpy.random.Generator, int or None
        Noise source; all noise terms are always drawn, so ``orientation`` does not change positions.
    orientation : bool
        Include probe orientations.

    Returns
    -------
    Measurements
        As in :func:`~kincal.sim.simulate.simulate_sets`: positions in the tracker frame (mm),
        ``sigma_p`` / ``sigma_r``.
    """
    q = np.atleast_2d(np.asarray(q, float))
    rng = np.random.default_rng(rng)
    N = len(q)
    T = truth.true_poses(q)
    p_true = T[:, :3, 3]
    rig = truth.rig
    e_rep = rig.repeatability_sigma * rng.standard_normal((N, 3))
    e_trk = rng.standard_normal((N, 3))
    w = rig.orientation_sigma * rng.standard_normal((N, 3))
    s_trk = rig.tracker_sigma(np.linalg.norm(p_true, axis=1))
    position = p_true + e_rep + s_trk[:, None] * e_trk
    sigma_p = np.sqrt(s_trk**2 + rig.repeatability_sigma**2)
    quat = sigma_r = None
    if orientation:
        quat = matrix_to_quat(exp_so3(w) @ T[:, :3, :3])
        sigma_r = np.full(N, rig.orientation_sigma) if rig.orientation_sigma > 0 else None
    return Measurements(q=q, position=position, quaternion=quat,
                        sigma_p=sigma_p if np.all(sigma_p > 0) else None, sigma_r=sigma_r,
                        joint_types=truth.true_model.joint_types)
