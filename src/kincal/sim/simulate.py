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
  frame at its foot, z up. Regions (:class:`Region`) and gravity are expressed in it.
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

from dataclasses import asdict, dataclass, field, replace
from typing import Sequence

import numpy as np

from ..io.measurements import Measurements
from ..kinematics.convert import convert
from ..kinematics.models import KinematicModel, ZRMModel
from ..kinematics.transforms import exp_so3, inv_T, is_rigid, make_T, matrix_to_quat, rotz, rpy_to_matrix

__all__ = [
    "GeometricErrors",
    "perturb_model",
    "Compliance",
    "gravity_torques",
    "gravity_deflection",
    "Transmission",
    "Rig",
    "random_rig",
    "Region",
    "paper_cube",
    "paper_regions",
    "sample_poses",
    "travel_centre",
    "measure",
    "Truth",
    "simulate",
    "simulate_sets",
    "truth_to_dict",
    "truth_from_dict",
    "STANDARD_GRAVITY",
    "CHARACTERISTIC_LENGTH_MM",
    "frozen_transform",
    "jacobian_min_singular_value",
    "seed_sequence",
]

#: Standard acceleration of gravity, m/s² (ISO 80000-3).
STANDARD_GRAVITY = 9.80665
#: Length (mm) that makes the joint Jacobian's position rows commensurate with its rotation rows
#: in the singularity test of :func:`sample_poses`: a 1 m lever, the size of a small arm's reach.
CHARACTERISTIC_LENGTH_MM = 1000.0

_TRUTH_FORMAT = "kincal-truth/1"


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


# ============================================================================================
# Geometric errors of the true arm
# ============================================================================================


@dataclass(frozen=True)
class GeometricErrors:
    """Standard deviations of the geometric errors of a simulated "true" arm.

    The defaults are of the size the seed paper identified on a real Staubli TX60 (its Table 3:
    axis-direction errors 1e-4 … 2e-3, axis-position errors 0.01 … 0.27 mm; Table 5: MDH angle
    errors up to 3.7 mrad), i.e. a typical uncalibrated small industrial arm whose nominal-model
    position error is a few tenths of a millimetre to about 1 mm.

    Attributes
    ----------
    axis_direction_rad : float, default 5e-4
        σ of each of the two tangent-plane rotations of every joint axis direction (ZRM error
        coordinates ``u{i}.w1``, ``u{i}.w2``), rad. 0.5 mrad ≈ 0.03°, mid-range of Table 3.
    axis_position_mm : float, default 0.15
        σ of each component of the vectors ``b_1 … b_n`` between consecutive joint points (ZRM
        coordinates ``b{i}.x/y/z``), mm: axis positions and link lengths. 0.15 mm is the middle of
        the paper's 0.01 … 0.27 mm.
    joint_offset_rad : float, default 5e-4
        σ of the zero offset of every revolute joint, rad (encoder zero / mastering error; 0.5 mrad
        ≈ 0.03°, a usual mastering accuracy).
    joint_offset_mm : float, default 0.15
        σ of the zero offset of every prismatic joint, mm (same size as the axis positions).
    flange_mm : float, default 0.15
        σ of each component of the last vector ``b_{n+1}`` (last joint point → flange), mm.
    """

    axis_direction_rad: float = 5e-4
    axis_position_mm: float = 0.15
    joint_offset_rad: float = 5e-4
    joint_offset_mm: float = 0.15
    flange_mm: float = 0.15

    def __post_init__(self):
        for k, v in asdict(self).items():
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"GeometricErrors.{k} must be a finite number ≥ 0, got {v!r}")


def perturb_model(model: KinematicModel, errors: GeometricErrors = GeometricErrors(), rng=None
                  ) -> tuple[ZRMModel, np.ndarray]:
    """A random "true" arm near ``model``, and its joint zero offsets.

    The nominal model is converted to ZRM exactly (:func:`kincal.kinematics.convert.convert`), then every ZRM
    error coordinate gets an independent normal step (:meth:`~kincal.kinematics.models.KinematicModel.retract`):
    ``u{i}.w1/w2`` with σ = ``errors.axis_direction_rad`` (the unit axis turns on its tangent plane
    about its joint point, so it stays unit), ``b1 … bn`` with σ = ``errors.axis_position_mm``,
    ``b{n+1}`` (the flange) with σ = ``errors.flange_mm``. The base and tool frames are left
    untouched: in a simulated experiment the base-to-tracker and flange-to-target transforms are
    the rig's (:class:`Rig`), drawn separately.

    Parameters
    ----------
    model : KinematicModel
        Nominal model, any convention (mm, rad).
    errors : GeometricErrors
        Standard deviations.
    rng : numpy.random.Generator, int or None
        Random source (an int seeds a new Generator).

    Returns
    -------
    true_model : ZRMModel
        The perturbed arm; same base and tool frames as ``convert(model, "zrm")``.
    joint_offsets : (n,) ndarray
        Joint zero offsets, rad (revolute) / mm (prismatic), σ = ``errors.joint_offset_rad`` /
        ``errors.joint_offset_mm``. The arm moves to ``q_true = q_commanded + joint_offsets``.
    """
    rng = np.random.default_rng(rng)
    zrm = convert(model, "zrm")
    n = zrm.n_joints
    sig = np.zeros(len(zrm.error_names))
    for k, name in enumerate(zrm.error_names):
        head = name.split(".")[0]
        if head in ("base", "tool"):
            continue  # rig frames, not the arm's: σ = 0
        if head.startswith("u"):
            sig[k] = errors.axis_direction_rad
        elif head.startswith("b"):
            sig[k] = errors.flange_mm if int(head[1:]) == n + 1 else errors.axis_position_mm
    delta = rng.standard_normal(sig.size) * sig
    true_model = zrm.retract(delta)
    jsig = np.where(np.array(zrm.joint_types) == "R", errors.joint_offset_rad, errors.joint_offset_mm)
    offsets = rng.standard_normal(n) * jsig
    return true_model, offsets


# ============================================================================================
# Gravity compliance
# ============================================================================================

#: Default link masses of a 6-axis arm as multiples of its rated payload (kg per kg): links 1…6.
#: A rough rule of thumb, not manufacturer data: for a 3 kg arm it gives 12, 12, 7.5, 3, 1.5,
#: 0.6 kg = 36.6 kg of moving mass, which with a fixed base of ~15 kg is a plausible total of
#: ~50 kg for a 3–5 kg-class arm (not checked against a data sheet).
DEFAULT_MASS_PER_PAYLOAD = (4.0, 4.0, 2.5, 1.0, 0.5, 0.2)
#: Default joint stiffness of a 6-axis 3–5 kg-class arm, N·m/rad, joints 1…6: assumed values of
#: the usual order for small arms (stiff main axes ~1e5 N·m/rad, wrist ~1e4), not manufacturer
#: data. With the default masses they sag a TX60 by up to ~0.6 mm at the probe.
DEFAULT_STIFFNESS_NM_PER_RAD = (2e5, 2e5, 1e5, 2e4, 2e4, 1e4)


@dataclass(frozen=True)
class Compliance:
    """Joint compliance under gravity: link masses, centres of mass and joint stiffness.

    A deliberately simple model of the arm's static sag: rigid links, linear torsional springs
    in the joints, point masses.

    * Link ``i`` (the body moved by joint ``i`` and not by joint ``i+1``) is a point mass at the
      midpoint between joint point ``i`` and joint point ``i+1`` (the origins of the model's joint
      frames, on the joint axes; a prismatic joint's point slides with the joint, so the mass
      point is fixed in its link); the last link's mass sits midway between the last joint point
      and the tool point.
    * The payload is a point mass at the model's tool point (in :func:`simulate`: at the probe,
      since the truth appends ``flange_T_target`` to the true model's tool frame).
    * Gravity acts along ``gravity_direction`` in the robot's base frame (default −z: a
      floor-mounted arm).

    Attributes
    ----------
    stiffness : tuple of float, optional
        Joint stiffness, N·m/rad (revolute) or N/mm (prismatic), one per joint. Default for a
        6-joint arm: :data:`DEFAULT_STIFFNESS_NM_PER_RAD` = (2e5, 2e5, 1e5, 2e4, 2e4, 1e4), typical
        of a 3–5 kg industrial arm (stiff main axes, softer wrist). Required for other joint counts.
    link_masses_kg : tuple of float, optional
        Point mass of each link, kg. Default for a 6-joint arm: ``payload_kg`` ×
        :data:`DEFAULT_MASS_PER_PAYLOAD` (= 4, 4, 2.5, 1, 0.5, 0.2). Required for other joint counts.
    payload_kg : float, default 3.0
        Mass at the tool point, kg, which also sets the default link masses. 3 kg is the TX60's
        rated payload (taking the rated payload is conservative: a T-MAC probe with its adapter
        is lighter). :meth:`for_robot` takes it from the robot's ``metadata["payload_kg"]``.
    gravity : float, default 9.80665
        Acceleration of gravity, m/s². 0 switches the deflection off (exactly zero).
    gravity_direction : tuple of 3 float, default (0, 0, -1)
        Unit direction of gravity in the robot base frame (``model.base`` maps it to the frame
        the model's forward kinematics reports in).
    """

    stiffness: tuple[float, ...] | None = None
    link_masses_kg: tuple[float, ...] | None = None
    payload_kg: float = 3.0
    gravity: float = STANDARD_GRAVITY
    gravity_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)

    def __post_init__(self):
        for name in ("stiffness", "link_masses_kg"):
            v = getattr(self, name)
            if v is not None:
                v = tuple(float(x) for x in np.atleast_1d(v))
                object.__setattr__(self, name, v)
        if self.stiffness is not None and not all(np.isfinite(k) and k > 0 for k in self.stiffness):
            raise ValueError("Compliance.stiffness must be finite and > 0 (N·m/rad)")
        if self.link_masses_kg is not None and not all(np.isfinite(m) and m >= 0 for m in self.link_masses_kg):
            raise ValueError("Compliance.link_masses_kg must be finite and ≥ 0 (kg)")
        if not (np.isfinite(self.payload_kg) and self.payload_kg >= 0):
            raise ValueError("Compliance.payload_kg must be finite and ≥ 0 (kg)")
        if not np.isfinite(self.gravity):
            raise ValueError("Compliance.gravity must be finite (m/s²)")
        g = np.asarray(self.gravity_direction, float)
        if g.shape != (3,) or not np.isfinite(np.linalg.norm(g)) or np.linalg.norm(g) == 0:
            raise ValueError("Compliance.gravity_direction must be a non-zero 3-vector")
        object.__setattr__(self, "gravity_direction", tuple(float(x) for x in g / np.linalg.norm(g)))

    @classmethod
    def for_robot(cls, robot, **overrides) -> "Compliance":
        """Defaults for ``robot``: its ``metadata["payload_kg"]`` (3 kg if absent) and the 6-axis rules.

        Raises ``ValueError`` (naming the robot) at once when the defaults do not fit its joint
        count and ``overrides`` do not give ``stiffness`` and ``link_masses_kg``.
        """
        kw = {"payload_kg": float(robot.metadata.get("payload_kg", 3.0))}
        kw.update(overrides)
        c = cls(**kw)
        try:  # here, not deep inside a simulation
            c.stiffness_for(robot.n_joints)
            c.masses_for(robot.n_joints)
        except ValueError as exc:
            raise ValueError(f"{robot.name} has {robot.n_joints} joints: {exc}") from None
        return c

    def stiffness_for(self, n: int) -> np.ndarray:
        """Joint stiffness (n,), N·m/rad or N/mm."""
        if self.stiffness is None:
            if n != len(DEFAULT_STIFFNESS_NM_PER_RAD):
                raise ValueError(f"default joint stiffness is defined for 6-joint arms; give Compliance(stiffness=...) "
                                 f"with {n} values (N·m/rad)")
            return np.array(DEFAULT_STIFFNESS_NM_PER_RAD)
        if len(self.stiffness) != n:
            raise ValueError(f"Compliance.stiffness has {len(self.stiffness)} values, the arm has {n} joints")
        return np.array(self.stiffness)

    def masses_for(self, n: int) -> np.ndarray:
        """Point masses (n+1,), kg: links 1…n, then the payload."""
        if self.link_masses_kg is None:
            if n != len(DEFAULT_MASS_PER_PAYLOAD):
                raise ValueError(f"default link masses are defined for 6-joint arms; give "
                                 f"Compliance(link_masses_kg=...) with {n} values (kg)")
            links = self.payload_kg * np.array(DEFAULT_MASS_PER_PAYLOAD)
        elif len(self.link_masses_kg) != n:
            raise ValueError(f"Compliance.link_masses_kg has {len(self.link_masses_kg)} values, the arm has {n} joints")
        else:
            links = np.array(self.link_masses_kg)
        return np.append(links, self.payload_kg)

    def gravity_vector(self, model: KinematicModel) -> np.ndarray:
        """Acceleration of gravity (3,), m/s², in the frame of ``model.fk`` (rotated by ``model.base``)."""
        return self.gravity * (model.base[:3, :3] @ np.asarray(self.gravity_direction))

    def mass_points(self, model: KinematicModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and masses of the point masses at joint values ``q``.

        Parameters
        ----------
        model : KinematicModel
        q : (N, n) array
            Joint values, rad / mm.

        Returns
        -------
        points : (N, n+1, 3) ndarray
            Centres of mass of links 1…n and of the payload, mm, in the frame of ``model.fk``.
            Point ``k`` moves with joints ``1 … k+1`` (the payload with all joints).
        masses : (n+1,) ndarray
            kg.
        """
        q = np.atleast_2d(np.asarray(q, float))
        n = model.n_joints
        frames = model.chain.joint_frames(q)
        origins = frames[:, :, :3, 3]  # (N, n, 3): a point on each axis, fixed in the link before it
        # Link k starts at its joint point carried along by joint k: for a revolute joint the point
        # is on the axis and does not move; a prismatic joint slides it by q_k along its axis. So
        # every mass point is fixed in its own link.
        prismatic = np.array(model.joint_types) == "P"
        starts = origins + np.where(prismatic[:, None], q[:, :, None] * frames[:, :, :3, 2], 0.0)
        tip = model.fk(q)[:, :3, 3]
        ends = np.concatenate([origins[:, 1:], tip[:, None]], axis=1)
        points = np.concatenate([0.5 * (starts + ends), tip[:, None]], axis=1)
        return points, self.masses_for(n)


def gravity_torques(model: KinematicModel, q: np.ndarray, compliance: Compliance) -> np.ndarray:
    """Static joint torques exerted by gravity on the arm's joints.

    ``τ_j = Σ_{k moved by j} m_k g · (u_j × (r_k − p_j))`` for revolute joints (axis ``u_j``
    through ``p_j``, mass ``m_k`` at ``r_k``, gravity ``g``), ``Σ m_k g · u_j`` for prismatic
    ones. This is the generalised gravity force ``−∂V/∂q_j`` of the potential energy
    ``V = −Σ m_k g · r_k``; a positive ``τ_j`` pushes joint ``j`` towards positive values.

    Parameters
    ----------
    model : KinematicModel
        Arm geometry (mm, rad); the point masses follow :meth:`Compliance.mass_points`.
    q : (N, n) array
        Joint values, rad / mm.
    compliance : Compliance

    Returns
    -------
    (N, n) ndarray
        N·m for revolute joints, N for prismatic joints (lever arms in mm are divided by 1000).
    """
    q = np.atleast_2d(np.asarray(q, float))
    points, masses = compliance.mass_points(model, q)
    F = masses[:, None] * compliance.gravity_vector(model)  # (n+1, 3) N
    frames = model.chain.joint_frames(q)
    n = model.n_joints
    tau = np.empty((q.shape[0], n))
    for j in range(n):
        u = frames[:, j, :3, 2]
        down = slice(j, n + 1)  # link j … n and the payload
        if model.joint_types[j] == "R":
            lever = points[:, down] - frames[:, j, None, :3, 3]  # mm
            moment = np.cross(lever, F[None, down])  # N·mm, (N, k, 3)
            tau[:, j] = np.einsum("nkc,nc->n", moment, u) / 1000.0
        else:
            tau[:, j] = u @ F[down].sum(axis=0)  # N
    return tau


def gravity_deflection(model: KinematicModel, q: np.ndarray, compliance: Compliance) -> np.ndarray:
    """Joint deflection under gravity, ``dq = τ / k`` (linear springs, evaluated once at ``q``).

    The true joint value is ``q + dq``. Evaluating the torques at ``q`` rather than at the
    deflected ``q + dq`` is a first-order approximation; for the default stiffness the neglected
    term is ~1e-3 of ``dq`` (a fraction of a micrometre at the tool).

    Parameters
    ----------
    model : KinematicModel
    q : (N, n) array
        Joint values, rad / mm.
    compliance : Compliance

    Returns
    -------
    (N, n) ndarray
        rad (revolute) / mm (prismatic). Exactly zero when ``compliance.gravity`` is 0.
    """
    q = np.atleast_2d(np.asarray(q, float))
    return gravity_torques(model, q, compliance) / compliance.stiffness_for(model.n_joints)


# ============================================================================================
# Transmission error (gear eccentricity)
# ============================================================================================

#: Default first-harmonic transmission error of a 6-axis arm, µrad, joints 1…6: assumed values of
#: the order an eccentric output stage gives (tens of µrad: 20–30 arc-seconds on the main axes),
#: not manufacturer data. At a 0.7 m lever 80 µrad is 0.056 mm.
DEFAULT_TRANSMISSION_URAD = (60.0, 80.0, 70.0, 40.0, 40.0, 30.0)
#: Their phases, degrees: arbitrary, spread so no two joints are alike.
DEFAULT_TRANSMISSION_PHASE_DEG = (30.0, 110.0, 200.0, 290.0, 60.0, 150.0)


@dataclass(frozen=True)
class Transmission:
    """Joint transmission error of the twin: each revolute joint's actual angle differs from the
    commanded one by

        ``Δq_i = 1e-6 · (A1_i sin(q_i + φ1_i) + A2_i sin(2 q_i + φ2_i))`` rad,

    ``q_i`` the true joint angle before the error (controller map and zero offset applied). The
    second harmonic (default none) is a part the identification's first-harmonic model does not
    have. Prismatic joints get none (the amplitudes there must be 0).

    Attributes
    ----------
    amplitude_urad, phase_deg : tuple of float, optional
        First harmonic per joint, µrad and degrees. Default for a 6-joint arm:
        :data:`DEFAULT_TRANSMISSION_URAD`, :data:`DEFAULT_TRANSMISSION_PHASE_DEG`.
    second_urad, second_phase_deg : tuple of float, optional
        Second harmonic per joint (default 0 µrad, 0°).
    """

    amplitude_urad: tuple[float, ...] | None = None
    phase_deg: tuple[float, ...] | None = None
    second_urad: tuple[float, ...] | None = None
    second_phase_deg: tuple[float, ...] | None = None

    def __post_init__(self):
        for name in ("amplitude_urad", "phase_deg", "second_urad", "second_phase_deg"):
            v = getattr(self, name)
            if v is not None:
                v = tuple(float(x) for x in np.atleast_1d(v))
                if not all(np.isfinite(v)):
                    raise ValueError(f"Transmission.{name} must be finite")
                object.__setattr__(self, name, v)

    @classmethod
    def for_robot(cls, robot, second: bool = True) -> "Transmission":
        """Typical errors for any arm: the 6-axis defaults repeated along the revolute joints (none on
        prismatic ones) and, with ``second``, a second harmonic of 10 µrad on the first three joints
        and 5 µrad on the others (phases 0°, 45°, 90°, …), which a first-harmonic model cannot fit."""
        rev = np.array([t == "R" for t in robot.model.joint_types], float)
        k = np.arange(robot.n_joints)
        a1 = rev * np.take(DEFAULT_TRANSMISSION_URAD, k % 6)
        p1 = np.take(DEFAULT_TRANSMISSION_PHASE_DEG, k % 6)
        a2 = rev * np.where(k < 3, 10.0, 5.0) * float(second)
        return cls(tuple(a1), tuple(p1), tuple(a2), tuple(45.0 * k))

    def harmonics(self, n: int) -> np.ndarray:
        """(4, n): first amplitude (rad), first phase (rad), second amplitude (rad), second phase (rad)."""
        defaults = {"amplitude_urad": DEFAULT_TRANSMISSION_URAD, "phase_deg": DEFAULT_TRANSMISSION_PHASE_DEG,
                    "second_urad": (0.0,) * n, "second_phase_deg": (0.0,) * n}
        out = []
        for name, scale in (("amplitude_urad", 1e-6), ("phase_deg", np.pi / 180), ("second_urad", 1e-6),
                            ("second_phase_deg", np.pi / 180)):
            v = getattr(self, name)
            if v is None:
                v = defaults[name]
                if len(v) != n:
                    raise ValueError(f"default transmission errors are defined for 6-joint arms; give "
                                     f"Transmission({name}=...) with {n} values")
            if len(v) != n:
                raise ValueError(f"Transmission.{name} has {len(v)} values, the arm has {n} joints")
            out.append(np.asarray(v, float) * scale)
        return np.array(out)

    def error(self, joint_types: Sequence[str], q: np.ndarray) -> np.ndarray:
        """``Δq`` (N, n), rad (0 for prismatic joints), at true joint angles ``q`` (N, n)."""
        q = np.atleast_2d(np.asarray(q, float))
        a1, p1, a2, p2 = self.harmonics(q.shape[1])
        prismatic = np.array([t != "R" for t in joint_types])
        if np.any((a1 != 0) & prismatic) or np.any((a2 != 0) & prismatic):
            raise ValueError("Transmission: a prismatic joint has no harmonic transmission error (give it 0)")
        return a1 * np.sin(q + p1) + a2 * np.sin(2.0 * q + p2)


# ============================================================================================
# The measurement rig: tracker placement, probe on the flange, noise
# ============================================================================================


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
      ``metadata["repeatability_mm"]``" (0 if absent), resolved by :func:`simulate`. Orientation
      repeatability is not modelled (it is far below the probe's orientation noise).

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

    Tracker: stands at a horizontal distance ``U(distance_mm)`` (default 2–4 m, the usual range
    for a small arm) from ``centre_mm`` (default the base origin; :func:`simulate_sets` passes the
    middle of the arm's prismatic travel, :func:`travel_centre`, so a tracker watching a robot on
    a 3 m track stands opposite the middle of the track, not its end), at an azimuth ``U(−π, π)``
    (any side; occlusion is not modelled), its head ``U(height_mm)`` above that point (default 0–1 m: a tripod
    head at 1–1.8 m with the robot on a 0.5–0.8 m pedestal, roughly). Its frame has a heading
    (yaw) ``U(−π, π)``, independent of the azimuth (a tracker's horizontal zero is arbitrary), and
    is levelled to within a tilt of ``N(0, tilt_deg)`` about its x and y axes (1°: levelled by
    eye, not with the tracker's level).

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
        Passed to :class:`Rig` (``None``: from the robot's metadata in :func:`simulate`).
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


# ============================================================================================
# Pose sampling
# ============================================================================================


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


# ============================================================================================
# Simulation and ground truth
# ============================================================================================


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

    def true_joints(self, q: np.ndarray) -> np.ndarray:
        """Actual model joint values (N, n) for commanded controller values ``q`` (N, n): the
        controller map, the zero offsets, the transmission error (if any), plus deflection if
        compliant (at the angles the gears give)."""
        q = np.atleast_2d(np.asarray(q, float))
        qt = self.robot.to_model_joints(q) + self.joint_offsets
        if self.transmission is not None:
            qt = qt + self.transmission.error(self.true_model.joint_types, qt)
        if self.compliance is not None:
            qt = qt + gravity_deflection(self.target_model(), qt, self.compliance)
        return qt

    def true_poses(self, q: np.ndarray) -> np.ndarray:
        """Noise-free ``tracker_T_target`` (N, 4, 4), mm, for commanded controller values ``q`` (N, n)."""
        return self.rig.tracker_T_base @ self.target_model().fk(self.true_joints(q))

    def to_dict(self) -> dict:
        """JSON-friendly mapping; see :func:`truth_to_dict`."""
        return truth_to_dict(self)


def truth_to_dict(truth: Truth) -> dict:
    """The ground truth as a JSON-friendly mapping (lists, floats, strings).

    ``robot`` is the true arm in the robot-file format (``kincal.robots.robot_to_dict``: mm and
    degrees, convention ``zrm``); ``joint_offsets`` are in rad (mm for prismatic joints); the rig's
    matrices are nested lists (mm).
    """
    from ..robots import robot_to_dict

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
    from ..robots import robot_from_dict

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
        The simulated arm and rig (from :func:`simulate_sets`).
    q : (N, n) array
        Commanded (controller) joint values, rad / mm.
    rng : numpy.random.Generator, int or None
        Noise source; all noise terms are always drawn, so ``orientation`` does not change positions.
    orientation : bool
        Include probe orientations.

    Returns
    -------
    Measurements
        As in :func:`simulate_sets`: positions in the tracker frame (mm), ``sigma_p`` / ``sigma_r``.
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

    The true arm (:func:`perturb_model`) and, unless given, the rig (:func:`random_rig`) are drawn
    once; then each set gets its own random poses (:func:`sample_poses`, target = the probe) and
    noise. The paper's experiment is ``sizes=(50, 40)`` in :func:`paper_cube`; its stability test
    is ``sizes=(50,) * 5`` with ``region=list(paper_regions().values())``.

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
        Gravity deflection; True means :meth:`Compliance.for_robot` (robot's payload); None: rigid.
    errors : GeometricErrors
        σ of the true arm's geometric errors.
    transmission : Transmission, True or None
        Joint transmission error; True means the defaults of :class:`Transmission`; None: none.
        It draws no random numbers, so the same seed gives the same arm, poses and noise with and
        without it.
    rig : Rig, optional
        Measurement set-up; default a :func:`random_rig` around the :func:`travel_centre`. Its
        ``repeatability_mm=None`` is resolved from the robot's metadata (0 if absent).
    **sampling
        Passed to :func:`sample_poses` (``min_wrist_sin``, ``min_singular_value``, ``limit_margin``,
        ``max_tries``).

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
