"""Joint compliance under gravity, identified together with the geometry.

A joint with torsional stiffness ``k_i`` loaded by the gravity torque ``τ_i(q)`` deflects by
``Δq_i = c_i · τ_i(q)`` (``c_i = 1 / k_i``), so the arm stands at ``q + Δq(q)`` while the
controller reports ``q``. :class:`GravityTerm` is that deflection as a term of the generic joint-error
wrapper :class:`~kincal.calibration.joint_errors.JointErrorModel` (:class:`ComplianceModel` is that
wrapper with the gravity term alone): its ``fk(q) = geometry.fk(q + Δq(q))``, and its error
coordinates are the geometry's followed by the compliance coordinates ``θ``. The deflection is linear in ``θ``,
``Δq(q) = Σ_p θ_p B_p(q)``, so the Jacobian column of ``θ_p`` is exactly
``J_q(q + Δq) · B_p(q)`` (joint Jacobian times basis); the dependence of ``B`` on the geometry
(lever arms change by the geometric errors, ~1e-3 relative) is left out of the Jacobian.

Two forms of the basis ``B``:

``dynamics``
    Link masses and centres of mass and the payload are known (the robot file's ``dynamics``
    section, see docs/robot-format.md). ``τ_i(q)`` is computed from them and the coordinates
    are the joint compliances ``c1 … cn`` in µrad/(N·m) (1 / stiffness). A joint whose gravity
    torque does not change over the poses (joint 1 of a floor-mounted arm: vertical axis, zero
    torque) has a zero or constant column — its compliance is unidentifiable (or the same as a
    joint zero offset) and the QR fixes it.

``lumped``
    Nothing is known about the masses. The gravity torque on joint ``i`` is the sum over the
    bodies ``k ≥ i`` it carries (link ``k`` with whatever is fixed to it; the payload belongs to
    the last link) of ``g · (u_i × m_k (r_k − p_i))``. With ``r_k = o_k + R_k s_k`` (``(R_k, o_k)``
    the motion of link ``k`` applied to the base frame, ``s_k`` the centre of mass in base
    coordinates with the arm at zero joints) this is linear in the four unknown products per pair
    ``(i, k)``: ``θ = c_i m_k |g|`` (coordinate ``c{i}.m{k}``, µrad/mm) and ``c_i m_k |g| s_k``
    (``c{i}.s{k}x/y/z``, µrad: the mass moment). Identifiable are only the combinations whose
    torque varies over the poses independently of the geometry: the QR drops a vertical joint 1
    entirely (``g × u_1 = 0``), the mass moment along a joint's own axis, the masses (a point mass
    at the base origin carried by a link is a mass moment of the same link, so ``c{i}.m{k}``
    duplicates the ``s`` columns), and whatever a joint zero offset or the other columns already
    explain; it keeps the rest. Those are mass·lever products times compliance: they predict the sag at
    the calibration payload, not at another one (use the ``dynamics`` form for that).

The gravity vector is fixed in the robot's base frame (it turns with ``model.base`` when the fit
moves the base) and the mass points are fixed in the links, so the wrapper stays valid whatever
the identification does to the frames.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from ..errors import KincalInputError
from ..kinematics.models import KinematicModel
from ..kinematics.transforms import inv_T
from .identify import FitResult, Weights
from .joint_errors import JOINT_ERROR_REGISTRY, JointErrorKind, JointErrorModel
from .quality import QualityWarning
from .selection import Elimination, backward_elimination

__all__ = ["FORMS", "FORM_CHOICES", "STANDARD_GRAVITY", "GravityBodies", "GravityTerm", "ComplianceModel",
           "bodies_from_dynamics", "lumped_bodies", "parse_mass", "information_criteria"]

FORMS = ("dynamics", "lumped")
#: What ``compliance=`` / ``--compliance-form`` take: a form, or ``auto`` (see :func:`resolve_form`).
FORM_CHOICES = ("auto", *FORMS)

#: Standard acceleration of gravity, m/s².
STANDARD_GRAVITY = 9.80665

_MICRO = 1e-6


def _joint_motion_frames(model: KinematicModel, q: np.ndarray) -> np.ndarray:
    """Frames (N, n, 4, 4) fixed in each link: joint ``k``'s frame just before its motion, moved by it
    (a turn about / a slide along its z axis), in the frame of ``model.fk``."""
    F = model.chain.joint_frames(q)
    n = model.n_joints
    M = np.broadcast_to(np.eye(4), (q.shape[0], n, 4, 4)).copy()
    for k, t in enumerate(model.joint_types):
        if t == "R":
            c, s = np.cos(q[:, k]), np.sin(q[:, k])
            M[:, k, 0, 0], M[:, k, 0, 1], M[:, k, 1, 0], M[:, k, 1, 1] = c, -s, s, c
        else:
            M[:, k, 2, 3] = q[:, k]
    return F @ M


def _link_frames(model: KinematicModel, q: np.ndarray) -> np.ndarray:
    """Where each link has moved the base frame: ``L_k(q) = J_k(q) · J_k(0)⁻¹ · base`` (N, n, 4, 4).

    ``J_k`` is any frame fixed in link ``k`` (:func:`_joint_motion_frames`); the product does not
    depend on which, so coordinates in ``L_k`` are the point's coordinates in the *base frame with
    the arm at zero joints* — free of the convention's choice of link frames (a ZRM's frame about
    a joint axis follows its perpendicular basis, which can turn by 90° when the axis tilts a
    little during a fit). ``L_k(0) = base`` for every link.
    """
    J = _joint_motion_frames(model, q)
    J0 = _joint_motion_frames(model, np.zeros((1, model.n_joints)))[0]
    return J @ (np.linalg.inv(J0) @ model.base)


@dataclass(frozen=True, eq=False)
class GravityBodies:
    """The mass model behind a deflection basis; points in base coordinates at zero joints.

    Attributes
    ----------
    form : {"dynamics", "lumped"}
    gravity_base : (3,) ndarray
        Acceleration of gravity, m/s², in the axes of the wrapped model's ``base`` frame.
    link : (B,) int ndarray
        For each point mass, the link (0-based) it is fixed to.
    mass_kg : (B,) ndarray
        Its mass (``dynamics``; unused by ``lumped``).
    com_mm : (B, 3) ndarray
        Its position in the base frame with the arm at zero joints, mm (``dynamics``); it moves
        with its link (:func:`_link_frames`).
    payload : int or None
        Index of the payload point (``dynamics``), so :meth:`ComplianceModel.with_payload` can
        change its mass.
    """

    form: str
    gravity_base: np.ndarray
    link: np.ndarray
    mass_kg: np.ndarray
    com_mm: np.ndarray
    payload: int | None = None

    @property
    def payload_kg(self) -> float | None:
        return None if self.payload is None else float(self.mass_kg[self.payload])


def lumped_bodies(gravity_base=(0.0, 0.0, -STANDARD_GRAVITY)) -> GravityBodies:
    """The ``lumped`` form: no masses known, gravity along ``gravity_base`` (m/s², base axes)."""
    return GravityBodies("lumped", np.asarray(gravity_base, float), np.zeros(0, int), np.zeros(0),
                         np.zeros((0, 3)))


def parse_mass(text: str, option: str = "--payload") -> float:
    """A mass with its unit (``3kg``, ``3 kg``, ``2500 g``, ``6.6 lb``) → kg.

    Raises
    ------
    KincalInputError
        No unit, an unknown unit, a negative or non-finite value.
    """
    s = str(text).strip().lower().replace(" ", "")
    for unit, factor in (("kg", 1.0), ("lbs", 0.45359237), ("lb", 0.45359237), ("g", 1e-3)):
        if s.endswith(unit):
            num, scale = s[: -len(unit)], factor
            break
    else:
        raise KincalInputError(f"{option} {text!r}: a mass needs its unit", key=option,
                               hint=f"write e.g. {option} {text}kg (kg, g or lb)")
    try:
        v = float(num) * scale
    except ValueError:
        raise KincalInputError(f"{option} {text!r}: not a number", key=option,
                               hint=f"write e.g. {option} 1.5kg") from None
    if not np.isfinite(v) or v < 0:
        raise KincalInputError(f"{option} {text!r}: a mass must be finite and ≥ 0", key=option)
    return v


def bodies_from_dynamics(dynamics: dict | None, world_model: KinematicModel, model: KinematicModel,
                         world_T_model_world: np.ndarray | None = None, payload_kg: float | None = None,
                         file: str | None = None) -> GravityBodies:
    """The ``dynamics`` form from a robot file's parsed ``dynamics`` section.

    Parameters
    ----------
    dynamics : dict or None
        ``Robot.dynamics``: ``gravity`` (3,) m/s² in the robot's world frame, ``links`` (list of
        ``{"mass_kg", "com_mm"}``, the centre of mass in the world frame at the zero
        configuration) and ``payload`` (``{"mass_kg", "com_mm"}``, centre in the flange frame).
    world_model : KinematicModel
        The robot file's model (its ``fk`` frame is the world frame of the centres of mass).
    model : KinematicModel
        The model to wrap (any convention of the same arm).
    world_T_model_world : (4, 4), optional
        ``model``'s ``fk`` frame ← the world frame, e.g. ``tracker_T_base`` (default identity).
    payload_kg : float, optional
        Payload of the moment; replaces the section's ``payload.mass_kg``.

    Raises
    ------
    KincalInputError
        The section or its link masses are missing, or no payload mass is known.
    """
    if not dynamics or not dynamics.get("links"):
        raise KincalInputError("the dynamics form needs link masses and centres of mass, the robot file has none",
                               file=file, key="dynamics.links",
                               hint="add a dynamics section (docs/robot-format.md) or use --compliance-form lumped")
    links = dynamics["links"]
    n = model.n_joints
    if len(links) != n:
        raise KincalInputError(f"dynamics.links has {len(links)} entries, the arm has {n} joints", file=file,
                               key="dynamics.links", hint="one entry per joint, base to flange")
    pay = dynamics.get("payload") or {}
    mass_p = payload_kg if payload_kg is not None else pay.get("mass_kg")
    if mass_p is None:
        raise KincalInputError("the dynamics form needs the payload's mass", file=file, key="dynamics.payload.mass_kg",
                               hint="add dynamics.payload.mass_kg to the robot file or give --payload (e.g. 1.2kg)")
    A = np.eye(4) if world_T_model_world is None else np.asarray(world_T_model_world, float)
    q0 = np.zeros((1, n))
    L0 = _link_frames(model, q0)[0]
    pts_world = np.array([lk["com_mm"] for lk in links], float)
    pts = pts_world @ A[:3, :3].T + A[:3, 3]
    com = np.einsum("kij,kj->ki", np.linalg.inv(L0)[:, :3, :3], pts - L0[:, :3, 3])
    # Payload: flange frame → last link frame (the flange is rigid on the last link).
    flange0 = world_model.fk(q0)[0] @ inv_T(world_model.tool)
    p_flange = np.asarray(pay.get("com_mm", (0.0, 0.0, 0.0)), float)
    p = A[:3, :3] @ (flange0[:3, :3] @ p_flange + flange0[:3, 3]) + A[:3, 3]
    p_link = inv_T(L0[-1]) @ np.append(p, 1.0)
    g_world = np.asarray(dynamics.get("gravity", (0.0, 0.0, -STANDARD_GRAVITY)), float)
    g_base = (A[:3, :3] @ g_world) @ model.base[:3, :3]  # model.base axes ← fk axes
    return GravityBodies("dynamics", g_base, np.append(np.arange(n), n - 1),
                         np.append([float(lk["mass_kg"]) for lk in links], float(mass_p)),
                         np.vstack([com, p_link[:3]]), payload=n)


def _lever_terms(model: KinematicModel, q: np.ndarray):
    """Per joint ``i``: axis ``u_i`` (N, n, 3), point ``p_i`` (N, n, 3); link frames (N, n, 4, 4)."""
    F = model.chain.joint_frames(q)
    return F[:, :, :3, 2], F[:, :, :3, 3], _link_frames(model, q)


@dataclass(frozen=True, eq=False)
class GravityTerm:
    """The gravity-deflection term of a :class:`~kincal.calibration.joint_errors.JointErrorModel`
    (``kind = "compliance"``; see the module docstring).

    Attributes
    ----------
    bodies : GravityBodies
        The mass model and gravity.
    """

    bodies: GravityBodies
    kind: ClassVar[str] = "compliance"

    # -- names -------------------------------------------------------------------------------
    def names(self, geometry: KinematicModel) -> tuple[str, ...]:
        n = geometry.n_joints
        if self.bodies.form == "dynamics":
            return tuple(f"c{i + 1}" for i in range(n))
        return tuple(f"c{i + 1}.{x}{k + 1}{s}" for i in range(n) for k in range(i, n)
                     for x, s in (("m", ""), ("s", "x"), ("s", "y"), ("s", "z")))

    def units(self, geometry: KinematicModel) -> tuple[str, ...]:
        names = self.names(geometry)
        if self.bodies.form == "dynamics":
            return ("urad/Nm",) * len(names)
        return tuple("urad/mm" if ".m" in nm else "urad" for nm in names)

    def zero_pose_terms(self, geometry: KinematicModel, theta: np.ndarray,
                        frame_T_fk: np.ndarray | None = None) -> dict:
        """Convention-free description: gravity, mass points / mass moments at zero joints.

        Everything is expressed in the frame ``frame_T_fk · (fk frame)`` (default the fk frame),
        e.g. ``inv(tracker_T_base)`` for the robot's base frame. Keys: ``form``, ``gravity_mps2``
        (3,), ``names``, ``units``, ``values`` (``dynamics``: ``c1…cn`` µrad/(N·m); ``lumped``:
        ``c{i}.m{k}`` µrad/mm and ``c{i}.w{k}x/y/z`` µrad, the compliance-weighted first mass moment
        of body ``k`` at zero joints, ``θm·o_k + R_k θs``), and for ``dynamics`` ``bodies``
        (``link``, ``mass_kg``, ``com_mm`` at zero joints) and ``payload_index``.
        """
        A = np.eye(4) if frame_T_fk is None else np.asarray(frame_T_fk, float)
        theta = np.asarray(theta, float)
        n = geometry.n_joints
        L0 = _link_frames(geometry, np.zeros((1, n)))[0]
        b = self.bodies
        out = {"form": b.form, "gravity_mps2": (A[:3, :3] @ geometry.base[:3, :3] @ b.gravity_base).tolist()}
        if b.form == "dynamics":
            Lb = L0[b.link]
            pts = np.einsum("bij,bj->bi", Lb[:, :3, :3], b.com_mm) + Lb[:, :3, 3]
            out.update(names=list(self.names(geometry)), units=list(self.units(geometry)),
                       values=theta.tolist(),
                       bodies={"link": [int(k) for k in b.link], "mass_kg": b.mass_kg.tolist(),
                               "com_mm": (pts @ A[:3, :3].T + A[:3, 3]).tolist()},
                       payload_index=b.payload)
            return out
        names, units, values = [], [], []
        th = theta.reshape(-1, 4)
        pairs = [(i, k) for i in range(n) for k in range(i, n)]
        for (i, k), t in zip(pairs, th):
            w = t[0] * L0[k, :3, 3] + L0[k, :3, :3] @ t[1:]
            w = A[:3, :3] @ w + t[0] * A[:3, 3]
            names += [f"c{i + 1}.m{k + 1}"] + [f"c{i + 1}.w{k + 1}{a}" for a in "xyz"]
            units += ["urad/mm", "urad", "urad", "urad"]
            values += [float(t[0]), *map(float, w)]
        out.update(names=names, units=units, values=values)
        return out

    @classmethod
    def from_zero_pose_terms(cls, geometry: KinematicModel, terms: dict,
                             fk_T_frame: np.ndarray | None = None) -> tuple["GravityTerm", np.ndarray]:
        """Inverse of :meth:`zero_pose_terms` on ``geometry``: ``(term, theta)``; ``fk_T_frame`` maps
        the terms' frame to ``geometry``'s fk frame (default identity)."""
        A = np.eye(4) if fk_T_frame is None else np.asarray(fk_T_frame, float)
        n = geometry.n_joints
        L0 = _link_frames(geometry, np.zeros((1, n)))[0]
        g_base = (A[:3, :3] @ np.asarray(terms["gravity_mps2"], float)) @ geometry.base[:3, :3]
        values = np.asarray(terms["values"], float)
        if terms["form"] == "dynamics":
            bd = terms["bodies"]
            link = np.asarray(bd["link"], int)
            pts = np.asarray(bd["com_mm"], float) @ A[:3, :3].T + A[:3, 3]
            com = np.einsum("bji,bj->bi", L0[link, :3, :3], pts - L0[link, :3, 3])
            bodies = GravityBodies("dynamics", g_base, link, np.asarray(bd["mass_kg"], float), com,
                                   terms.get("payload_index"))
            return cls(bodies), values
        th = values.reshape(-1, 4).copy()
        pairs = [(i, k) for i in range(n) for k in range(i, n)]
        for row, (_, k) in zip(th, pairs):
            w = A[:3, :3] @ row[1:] + row[0] * A[:3, 3]  # first moment in the fk frame
            row[1:] = L0[k, :3, :3].T @ (w - row[0] * L0[k, :3, 3])
        return cls(lumped_bodies(g_base)), th.reshape(-1)

    def with_payload(self, payload_kg: float) -> "GravityTerm":
        """The ``dynamics`` form with another payload mass (kg) at the same centre of mass."""
        b = self.bodies
        if b.payload is None:
            raise KincalInputError("this compliance model is lumped: its mass·lever products hold for the "
                                   "calibration payload only", key="--payload",
                                   hint="calibrate with --compliance-form dynamics to change the payload")
        m = b.mass_kg.copy()
        m[b.payload] = float(payload_kg)
        return replace(self, bodies=replace(b, mass_kg=m))

    # -- deflection ----------------------------------------------------------------------------
    def gravity_torques(self, geometry: KinematicModel, q: np.ndarray) -> np.ndarray:
        """Gravity torque (N, n) on each joint, N·m (N for prismatic joints); ``dynamics`` form only."""
        if self.bodies.form != "dynamics":
            raise ValueError("gravity torques need the dynamics form (known masses)")
        q = np.atleast_2d(np.asarray(q, float))
        b = self.bodies
        g = geometry.base[:3, :3] @ b.gravity_base
        u, p, L = _lever_terms(geometry, q)
        Lb = L[:, b.link]  # (N, B, 4, 4): the frame each point is fixed in
        r = np.einsum("nbij,bj->nbi", Lb[..., :3, :3], b.com_mm) + Lb[..., :3, 3]  # (N, B, 3) mm
        F = b.mass_kg[:, None] * g  # (B, 3) N
        n = geometry.n_joints
        tau = np.zeros((q.shape[0], n))
        for i in range(n):
            on = b.link >= i  # the bodies joint i carries
            if geometry.joint_types[i] == "R":
                lever = r[:, on] - p[:, i, None]
                tau[:, i] = np.einsum("nbc,nc->n", np.cross(lever, F[on]), u[:, i]) / 1000.0
            else:
                tau[:, i] = u[:, i] @ F[on].sum(axis=0)
        return tau

    def basis(self, geometry: KinematicModel, q: np.ndarray) -> np.ndarray:
        """Deflection per unit compliance coordinate, (N, m, n) rad (mm) per coordinate unit."""
        q = np.atleast_2d(np.asarray(q, float))
        n, N = geometry.n_joints, q.shape[0]
        if self.bodies.form == "dynamics":
            B = np.zeros((N, n, n))
            idx = np.arange(n)
            B[:, idx, idx] = self.gravity_torques(geometry, q) * _MICRO
            return B
        g = geometry.base[:3, :3] @ self.bodies.gravity_base
        ghat = g / max(np.linalg.norm(g), 1e-300)
        u, p, L = _lever_terms(geometry, q)
        cols = []
        for i in range(n):
            for k in range(i, n):
                if geometry.joint_types[i] == "R":
                    phi_m = np.einsum("c,nc->n", ghat,
                                      np.cross(u[:, i], L[:, k, :3, 3] - p[:, i]))  # mm
                    phi_s = np.einsum("nji,nj->ni", L[:, k, :3, :3], np.cross(ghat[None], u[:, i]))  # 1
                else:
                    # A slide: τ = m|g|(u·ĝ) N. With c in mm/N, Δq = c m |g| (u·ĝ) mm = 1e-6 θ · 1000 (u·ĝ).
                    phi_m = np.einsum("nc,c->n", u[:, i], ghat) * 1000.0
                    phi_s = np.zeros((N, 3))
                block = np.zeros((N, 4, n))
                block[:, 0, i] = phi_m * _MICRO
                block[:, 1:, i] = phi_s * _MICRO
                cols.append(block)
        return np.concatenate(cols, axis=1)

    def stiffness(self, theta: np.ndarray) -> np.ndarray | None:
        """Joint stiffness 1/c, N·m/rad (``dynamics`` form; inf where c ≤ 0), else None."""
        if self.bodies.form != "dynamics":
            return None
        c = np.asarray(theta, float) * _MICRO
        return np.where(c > 0, 1.0 / np.where(c > 0, c, 1.0), np.inf)


class ComplianceModel(JointErrorModel):
    """A geometric model with gravity deflection of the joints: a
    :class:`~kincal.calibration.joint_errors.JointErrorModel` with one :class:`GravityTerm`.

    ``ComplianceModel(geometry, bodies, theta)``; everything it returns (``retract``,
    ``with_frames``, …) is a plain ``JointErrorModel``, which has the same surface (``bodies``,
    ``compliance_names``, ``with_payload``, ``stiffness``, ``gravity_torques``).
    """

    def __init__(self, geometry: KinematicModel, bodies: GravityBodies, theta: np.ndarray | None = None):
        super().__init__(geometry, (GravityTerm(bodies),), theta)

    @classmethod
    def from_zero_pose_terms(cls, geometry: KinematicModel, terms: dict,
                             fk_T_frame: np.ndarray | None = None) -> JointErrorModel:
        """Inverse of :meth:`zero_pose_terms`; also takes a single compliance block (it has ``form``)."""
        blocks = {"compliance": terms} if "form" in terms else terms
        return JointErrorModel.from_zero_pose_terms(geometry, blocks, fk_T_frame)


def information_criteria(cost: float, n_equations: int, n_parameters: int) -> dict:
    """AIC and BIC of a weighted least-squares fit with an unknown σ0.

    ``cost`` is the sum of squared weighted residuals; with Gaussian errors of unknown common
    scale the log-likelihood is ``−L/2 · ln(cost / L)`` up to a constant, so
    ``AIC = L ln(cost/L) + 2p`` and ``BIC = L ln(cost/L) + p ln L`` (lower is better; only
    differences between fits on the same data mean anything).
    """
    L = max(int(n_equations), 1)
    base = L * np.log(max(cost, 1e-300) / L)
    return {"aic": float(base + 2 * n_parameters), "bic": float(base + n_parameters * np.log(L)),
            "n_equations": L, "n_parameters": int(n_parameters)}


def resolve_form(form: str, robot) -> str:
    """``auto`` → ``dynamics`` when the robot file has link masses, else ``lumped``."""
    if form not in FORM_CHOICES:
        raise KincalInputError(f"unknown compliance form {form!r}", key="--compliance-form",
                               hint=f"use one of {', '.join(FORM_CHOICES)}")
    if form == "auto":
        dyn = getattr(robot, "dynamics", None) or {}
        return "dynamics" if dyn.get("links") else "lumped"
    return form


def gravity_term(robot, form: str, model: KinematicModel, tracker_T_world: np.ndarray,
                 payload_kg: float | None = None) -> GravityTerm:
    """The gravity term of ``form`` for ``robot`` on ``model`` (fk in the tracker frame).

    ``tracker_T_world`` maps the robot file's world frame (where its ``dynamics`` section is
    given) to ``model``'s frame; gravity defaults to −z of that world frame, 9.80665 m/s².
    """
    form = resolve_form(form, robot)
    dyn = getattr(robot, "dynamics", None) or {}
    src = getattr(robot, "source", None) or None
    if form == "dynamics":
        return GravityTerm(bodies_from_dynamics(dyn, robot.model, model, tracker_T_world, payload_kg, file=src))
    g_world = np.asarray(dyn.get("gravity", (0.0, 0.0, -STANDARD_GRAVITY)), float)
    return GravityTerm(lumped_bodies((tracker_T_world[:3, :3] @ g_world) @ model.base[:3, :3]))


def wrap_for_identification(robot, form: str, model: KinematicModel, tracker_T_world: np.ndarray,
                            payload_kg: float | None = None) -> ComplianceModel:
    """``model`` (fk in the tracker frame) with a zero-compliance deflection of ``form`` for ``robot``
    (see :func:`gravity_term`)."""
    return ComplianceModel(model, gravity_term(robot, form, model, tracker_T_world, payload_kg).bodies)


def _eliminate_lumped(model, meas, fit: FitResult, weights: Weights, error_model: str, max_iter: int,
                      loss: str, alpha: float) -> tuple[FitResult, Elimination]:
    """The lumped form's mass·lever products that are not significant go back to zero (:mod:`.selection`).

    Its ~30 coefficients a 6R arm keeps after the QR are a family most of whose members are zero
    or below the noise on a real arm; left free, their noise over-fits the geometry (+6 … +19 %
    validation error on a rigid twin). The ``dynamics`` form's few physical compliances are kept.
    """
    return backward_elimination(model, meas, fit, model.compliance_names, weights, error_model, alpha=alpha,
                                max_iter=max_iter, loss=loss)


def _compliance_choice(res, choice: dict) -> dict:
    """The compliance model choice under its CAL.json names (``…_rigid``: without compliance)."""
    el = res.elimination
    return {"form": res.options["compliance"], "n_compliance": choice["n_parameters"],
            "compliance_kept": choice["kept"],
            "compliance_dropped": list(el.dropped_names) if el is not None else [],
            "compliance_alpha": el.alpha if el is not None else None,
            "bic": choice["bic"], "bic_rigid": choice["bic_without"], "aic": choice["aic"],
            "aic_rigid": choice["aic_without"], "cost": choice["cost"], "cost_rigid": choice["cost_without"]}


def _compliance_warnings(choice: dict) -> list[QualityWarning]:
    out = []
    dropped = choice.get("compliance_dropped") or []
    if choice["n_compliance"] == 0 and dropped:
        out.append(QualityWarning(
            "compliance-not-supported",
            f"none of the {len(dropped)} compliance parameters ({choice['form']} form) is significant on these data "
            f"(backward elimination, Bonferroni-corrected t-test at {choice.get('compliance_alpha') or 0.05:.0%}): "
            "all were dropped and the model is the rigid one — the arm's sag is below the noise here; calibrate "
            "without --compliance"))
    elif choice["bic"] >= choice["bic_rigid"]:
        out.append(QualityWarning(
            "compliance-not-supported",
            f"the {choice['n_compliance']} compliance parameters ({choice['form']} form) do not pay for themselves "
            f"on these data: BIC {choice['bic']:.1f} with them, {choice['bic_rigid']:.1f} without (lower is better) — "
            "the arm's sag is below the noise here; calibrate without --compliance"))
    cv, cv0 = choice.get("cv_pos_mean"), choice.get("cv_pos_mean_rigid")
    # Equal within rounding (every fold dropped every coefficient: the same rigid fits) is not better.
    if cv is not None and cv0 is not None and cv >= cv0 * (1.0 - 1e-9):
        out.append(QualityWarning(
            "compliance-cv",
            f"cross-validation: {cv:.4f} mm mean held-out error with compliance, {cv0:.4f} mm without — the extra "
            "parameters do not predict new poses better; calibrate without --compliance"))
    return out


def _check_options(options: Mapping) -> None:
    alpha = options.get("compliance_alpha")
    if alpha is not None and not 0.0 < alpha < 1.0:
        raise KincalInputError(f"compliance_alpha {alpha!r}: a significance level must lie in (0, 1)",
                               key="compliance_alpha", hint="use e.g. 0.05, or None to keep every coefficient")


def _build(robot, model: KinematicModel, tracker_T_world: np.ndarray, options: Mapping) -> GravityTerm | None:
    form = options.get("compliance")
    return gravity_term(robot, form, model, tracker_T_world, options.get("payload_kg")) if form else None


def _refine(model, meas, fit: FitResult, weights: Weights, error_model: str, max_iter: int, loss: str,
            options: Mapping) -> tuple[FitResult, Elimination] | None:
    alpha = options.get("compliance_alpha")
    if model.bodies.form != "lumped" or alpha is None:
        return None
    return _eliminate_lumped(model, meas, fit, weights, error_model, max_iter, loss, alpha)


JOINT_ERROR_REGISTRY.register(JointErrorKind(
    kind=GravityTerm.kind, term_type=GravityTerm, option="compliance",
    off={"compliance": None, "payload_kg": None, "compliance_alpha": None},
    build=_build, recorded=lambda term: None if term is None else term.bodies.form,
    warnings=_compliance_warnings, choice_key="model_choice", choice_record=_compliance_choice,
    cv_without_key="cv_pos_mean_rigid", check_options=_check_options, refine=_refine))
