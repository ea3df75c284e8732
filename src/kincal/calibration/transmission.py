"""Joint transmission errors: the first harmonic of each revolute joint's angle (gear eccentricity).

An eccentric output gear (or a bent output shaft, a strain-wave generator's wobble) makes the
joint's actual angle differ from the encoder's by a term periodic in the joint's own angle. Its
first harmonic is

    ``Δq_i = 1e-6 · (s_i sin q_i + c_i cos q_i)``  (rad; ``s_i``, ``c_i`` in µrad)

with ``q_i`` the model joint value (the robot's controller map applied to the controller
reading). The constant term of the series is the joint zero offset the geometry already has;
``s_i sin q_i + c_i cos q_i = A_i sin(q_i + φ_i)`` with amplitude ``A_i = hypot(s_i, c_i)`` and
phase ``φ_i = atan2(c_i, s_i)``. The term is a
:class:`~kincal.calibration.joint_errors.JointErrorModel` term (``kind = "transmission"``):
linear in ``(s_i, c_i)``, so its Jacobian columns are ``J_q · B`` like any joint error.

Which joints
------------
* Prismatic joints get no term: a ball screw's lead error is periodic in the *motor's* turns,
  not in the slide's travel, and is not a first harmonic of the joint value.
* A revolute joint whose travel is short cannot tell ``cos q_i`` from its zero offset (over
  ±20° ``cos`` varies by 6 %). The identifiability analysis (QR,
  :func:`~kincal.calibration.identify.analyze`) fixes a coordinate at 0 and lists it as
  redundant when its column depends on the others; one that is independent but so weakly
  determined that its predicted standard deviation exceeds :data:`SUPPORT_LIMIT_URAD` (200 µrad,
  more than a gear's eccentricity) is fixed the same way (:func:`unsupported_harmonics`).
  With position-only data, a target on (or near) the last axis hides that joint's harmonic.
  Both are decided per data set; the calibration's model-choice guard (BIC, cross-validation)
  then says whether the harmonics left pay for themselves.

The coordinates do not depend on the kinematic convention: every convention kincal converts
between keeps the joint variable, so the block stored in CAL.json is the same for the ZRM and
the converted MDH table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..kinematics.models import KinematicModel
from .identify import _scaled_r_factor, get_error_model
from .joint_errors import JOINT_ERROR_REGISTRY, JointErrorKind
from .quality import QualityWarning, Thresholds

__all__ = ["TransmissionTerm", "transmission_term", "harmonic_names", "amplitude_phase", "harmonic_table",
           "unsupported_harmonics", "SUPPORT_LIMIT_URAD"]

_MICRO = 1e-6


def harmonic_names(joint: int) -> tuple[str, str]:
    """Error-coordinate names of joint ``joint`` (0-based): ``tr{j}.sin``, ``tr{j}.cos``."""
    return f"tr{joint + 1}.sin", f"tr{joint + 1}.cos"


def amplitude_phase(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A µrad, φ rad)`` per joint from interleaved ``(s, c)`` µrad: ``s sin q + c cos q = A sin(q + φ)``."""
    v = np.asarray(values, float).reshape(-1, 2)
    return np.hypot(v[:, 0], v[:, 1]), np.arctan2(v[:, 1], v[:, 0])


@dataclass(frozen=True, eq=False)
class TransmissionTerm:
    """First-harmonic transmission error of the revolute joints ``joints`` (0-based, ascending).

    Coordinates per joint ``j``: ``tr{j}.sin``, ``tr{j}.cos`` in µrad (see the module docstring).
    """

    joints: tuple[int, ...]
    kind: ClassVar[str] = "transmission"

    def __post_init__(self):
        j = tuple(int(k) for k in self.joints)
        if list(j) != sorted(set(j)) or any(k < 0 for k in j):
            raise ValueError(f"transmission joints {j}: expected distinct ascending 0-based indices")
        object.__setattr__(self, "joints", j)

    def _check(self, geometry: KinematicModel) -> None:
        for k in self.joints:
            if k >= geometry.n_joints or geometry.joint_types[k] != "R":
                raise ValueError(f"transmission term on joint {k + 1}: not a revolute joint of the arm")

    def names(self, geometry: KinematicModel) -> tuple[str, ...]:
        self._check(geometry)
        return tuple(n for k in self.joints for n in harmonic_names(k))

    def units(self, geometry: KinematicModel) -> tuple[str, ...]:
        return ("urad",) * (2 * len(self.joints))

    def basis(self, geometry: KinematicModel, q: np.ndarray) -> np.ndarray:
        """Joint error per µrad of each coordinate, (N, 2·len(joints), n) rad."""
        q = np.atleast_2d(np.asarray(q, float))
        B = np.zeros((q.shape[0], 2 * len(self.joints), geometry.n_joints))
        for r, k in enumerate(self.joints):
            B[:, 2 * r, k] = np.sin(q[:, k]) * _MICRO
            B[:, 2 * r + 1, k] = np.cos(q[:, k]) * _MICRO
        return B

    def zero_pose_terms(self, geometry: KinematicModel, theta: np.ndarray,
                        frame_T_fk: np.ndarray | None = None) -> dict:
        """The CAL.json ``transmission`` block: ``joints`` (1-based), ``names``, ``units``, ``values``
        (µrad), and, derived from them, ``amplitude_urad`` and ``phase_deg`` per joint.

        Frame-free (a joint angle), so ``frame_T_fk`` is not used.
        """
        theta = np.asarray(theta, float)
        A, phi = amplitude_phase(theta)
        return {"joints": [k + 1 for k in self.joints], "names": list(self.names(geometry)),
                "units": list(self.units(geometry)), "values": theta.tolist(),
                "amplitude_urad": A.tolist(), "phase_deg": np.rad2deg(phi).tolist()}

    @classmethod
    def from_zero_pose_terms(cls, geometry: KinematicModel, block: dict,
                             fk_T_frame: np.ndarray | None = None) -> tuple["TransmissionTerm", np.ndarray]:
        """Inverse of :meth:`zero_pose_terms`: ``(term, theta)``."""
        return cls(tuple(int(j) - 1 for j in block["joints"])), np.asarray(block["values"], float)


def transmission_term(model: KinematicModel) -> TransmissionTerm:
    """The term on every revolute joint of ``model`` (prismatic joints have none)."""
    return TransmissionTerm(tuple(k for k, t in enumerate(model.joint_types) if t == "R"))


def harmonic_table(model, fit) -> list[dict]:
    """Per joint of ``model``'s transmission term: the identified first harmonic as a human reads it.

    Parameters
    ----------
    model : JointErrorModel
        With a ``transmission`` term (e.g. ``Calibration.model``).
    fit : FitResult
        The identification (its free coordinates, standard deviations and correlations).

    Returns
    -------
    list of dict
        ``joint`` (1-based), ``amplitude_urad``, ``amplitude_std_urad`` (first order, from the
        covariance of ``(s, c)``; None when a coordinate was not free), ``phase_deg`` and
        ``status``: ``identified`` (both coordinates free), ``partly identified`` (the QR fixed
        one) or ``not identifiable`` (the QR fixed both at 0).
    """
    t = model.term("transmission")
    if t is None:
        return []
    term, theta = t
    A, phi = amplitude_phase(theta)
    free = list(fit.free)
    std = np.asarray(fit.std, float)
    corr = np.asarray(fit.correlation, float)
    rows = []
    for k, j in enumerate(term.joints):
        idx = [free.index(n) if n in free else None for n in harmonic_names(j)]
        kept = [i for i in idx if i is not None]
        sig = None
        if len(kept) == 2 and A[k] > 0:
            g = theta[2 * k: 2 * k + 2] / A[k]  # ∂A/∂(s, c)
            C = corr[np.ix_(kept, kept)] * np.outer(std[kept], std[kept])
            sig = float(np.sqrt(max(g @ C @ g, 0.0)))
        status = {2: "identified", 1: "partly identified", 0: "not identifiable"}[len(kept)]
        rows.append({"joint": j + 1, "amplitude_urad": float(A[k]), "amplitude_std_urad": sig,
                     "phase_deg": float(np.rad2deg(phi[k])), "status": status})
    return rows


#: A harmonic coordinate that the poses determine no better than this (predicted one-σ, µrad) is
#: not supported by them: 200 µrad is more than a gear's whole eccentricity, so its estimate would
#: be mostly noise (and would move the geometry coordinates it correlates with).
SUPPORT_LIMIT_URAD = 200.0


def unsupported_harmonics(model, meas, weights, error_model: str, kept, limit_urad: float = SUPPORT_LIMIT_URAD
                          ) -> list[str]:
    """Transmission coordinates among ``kept`` the data cannot support, worst first.

    The QR keeps every column that is not numerically dependent; a harmonic over a short joint
    travel (``cos q`` over ±10° differs from a constant by 1.5 %) passes it and is still
    undetermined in practice. This predicts each free coordinate's standard deviation from the
    weighted Jacobian at ``model`` (σ of unit weight 1, i.e. the stated measurement noise) with
    the ``kept`` columns free, removes the transmission coordinate with the largest σ above
    ``limit_urad`` and repeats until none is left above it.

    Parameters
    ----------
    model : JointErrorModel
        With a ``transmission`` term; the identification's starting model.
    meas, weights, error_model
        As for :func:`~kincal.calibration.identify.analyze`.
    kept : sequence of str
        The free coordinates the QR kept.
    """
    names = list(model.error_names)
    harmonic = set(model.names_of("transmission"))
    cols = [n for n in kept]
    R = _scaled_r_factor(model, meas, weights, get_error_model(error_model, meas), [names.index(n) for n in cols])
    dropped = []
    while True:
        live = [i for i, n in enumerate(cols) if n not in dropped]
        Rl = R[:, live]
        # σ_i² = [(RᵀR)⁻¹]_ii through the pseudo-inverse of the (upper-triangular, well-scaled) R.
        sig = np.sqrt(np.maximum(np.sum(np.linalg.pinv(Rl) ** 2, axis=1), 0.0))
        cand = [(s, cols[i]) for s, i in zip(sig, live) if cols[i] in harmonic and s > limit_urad]
        if not cand:
            return dropped
        dropped.append(max(cand)[1])


def _transmission_warnings(choice: dict) -> list[QualityWarning]:
    out = []
    if choice["bic"] >= choice["bic_without"]:
        out.append(QualityWarning(
            "transmission-not-supported",
            f"the {choice['n_parameters']} identifiable transmission harmonics do not pay for themselves on these "
            f"data: BIC {choice['bic']:.1f} with them, {choice['bic_without']:.1f} without (lower is better) — the "
            "gear eccentricity is below the noise here; calibrate without --transmission"))
    cv, cv0 = choice.get("cv_pos_mean"), choice.get("cv_pos_mean_without")
    if cv is not None and cv0 is not None and cv >= cv0:
        out.append(QualityWarning(
            "transmission-cv",
            f"cross-validation: {cv:.4f} mm mean held-out error with the transmission harmonics, {cv0:.4f} mm "
            "without — the extra parameters do not predict new poses better; calibrate without --transmission"))
    return out


def _transmission_checks(res, th: Thresholds) -> list[QualityWarning]:
    """An identified transmission harmonic larger than any gear's: the term is absorbing something else."""
    model = res.identified_model
    t = model.term("transmission") if hasattr(model, "term") else None
    if t is None:
        return []
    A, _ = amplitude_phase(t[1])
    big = [(j + 1, a) for j, a in zip(t[0].joints, A) if a * 1e-6 > th.transmission_rad]
    if not big:
        return []
    text = ", ".join(f"joint {j}: {a:.0f} µrad" for j, a in big)
    return [QualityWarning("transmission-implausible",
                           f"identified transmission harmonics larger than a gear's eccentricity ({text}; limit "
                           f"{th.transmission_rad * 1e6:.0f} µrad) — they absorb another error (units, a wrong "
                           "--robot or controller map, an outlier); check those, or --fix that joint's tr*.sin / "
                           "tr*.cos")]


def _build(robot, model: KinematicModel, tracker_T_world: np.ndarray, options) -> TransmissionTerm | None:
    return transmission_term(model) if options.get("transmission") else None


JOINT_ERROR_REGISTRY.register(JointErrorKind(
    kind=TransmissionTerm.kind, term_type=TransmissionTerm, option="transmission", off={"transmission": False},
    build=_build, recorded=lambda term: term is not None, warnings=_transmission_warnings,
    unsupported=unsupported_harmonics, checks=_transmission_checks))
