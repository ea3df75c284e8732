"""Gravity compliance of the twin: point masses on rigid links, linear springs in the joints.

Lengths in mm, angles in rad, masses in kg, torques in N·m (N for prismatic joints); gravity in the
robot's base frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.models import KinematicModel

__all__ = ["STANDARD_GRAVITY", "DEFAULT_MASS_PER_PAYLOAD", "DEFAULT_STIFFNESS_NM_PER_RAD", "Compliance",
           "gravity_torques", "gravity_deflection"]

#: Standard acceleration of gravity, m/s² (ISO 80000-3).
STANDARD_GRAVITY = 9.80665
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
    * The payload is a point mass at the model's tool point (in :func:`~kincal.sim.simulate.simulate`: at the probe,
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
