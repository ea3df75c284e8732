"""Kinematic model conventions: standard DH, Craig's modified DH, Hayati MDH, ZRM and POE.

Each model is a small immutable object describing ``world_T_tool(q) = base · chain(q) · tool``
with ``base = world_T_base`` and ``tool = flange_T_tool`` (4×4, mm). It offers

* a flat vector of named parameters (:attr:`param_names`, :attr:`params`, :attr:`param_units`),
  base and tool frames included as ``base.x … base.yaw`` / ``tool.x … tool.yaw`` (mm, rad, rpy);
* batched forward kinematics :meth:`fk` (N×n → N×4×4) and the analytic pose Jacobian
  :meth:`jacobian` with respect to its *error coordinates* (:attr:`error_names`): additive
  changes of the geometric parameters, tangent-plane changes of unit axes, and right-multiplied
  twists ``F · exp(δ)`` of the base and tool frames (δ in the frame's own axes);
* :meth:`retract` applying an error-coordinate step, which the Jacobian linearises exactly.

Conventions (per joint ``i``; ``q`` is added to θ for revolute joints, to d for prismatic ones):

=============  ==============================================================
``dh``         ``Rz(θ+q) Tz(d) Tx(a) Rx(α)``
``craig-mdh``  ``Tx(a_{i-1}) Rx(α_{i-1}) Rz(θ+q) Tz(d)`` (a, α stored on the joint they precede)
``hayati-mdh`` ``Rz(θ+q) Tz(d) Tx(a) Rx(α) Ry(β)``; per joint either DH form (β ≡ 0) or Hayati
               form (d ≡ 0), the latter for (nearly) parallel consecutive axes
``zrm``        ``Trans(b_1) Π_i [Rot(u_i, q_i) Trans(b_{i+1})]`` (Gupta's zero reference model)
``poe``        ``Π_i exp([S_i] q_i) · M``, screw axes through ``point_i`` along ``axis_i``
=============  ==============================================================
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from typing import ClassVar

import numpy as np

from ..registry import Registry
from .chain import Chain, compile_chain, const, joint, joint_generators, marker
from .transforms import (
    adjoint,
    cross,
    exp_se3,
    exp_so3,
    make_T,
    matrix_to_rpy,
    perpendicular_basis,
    rotation_aligning_z,
    rotx,
    roty,
    rotz,
    rpy_to_matrix,
)

__all__ = [
    "KinematicModel",
    "DHModel",
    "CraigMDHModel",
    "HayatiMDHModel",
    "ZRMModel",
    "POEModel",
    "CONVENTIONS",
    "register_convention",
    "model_class",
    "frame_from_xyz_rpy",
    "frame_to_xyz_rpy",
]

_E = np.eye(6)
_ZERO3 = np.zeros(3)
_TW = {"Tx": _E[0], "Ty": _E[1], "Tz": _E[2], "Rx": _E[3], "Ry": _E[4], "Rz": _E[5]}
_FRAME_ERR = ("tx", "ty", "tz", "rx", "ry", "rz")
_FRAME_PAR = ("x", "y", "z", "roll", "pitch", "yaw")
_FRAME_UNITS = ("mm", "mm", "mm", "rad", "rad", "rad")


#: Consecutive axes within this angle (rad) of parallel are parallel by design for
#: :meth:`KinematicModel.with_exact_parallels` (0.57°: a calibration moves an axis by ~0.5 mrad).
EXACT_PARALLEL_RAD = 1e-2


def frame_from_xyz_rpy(xyz, rpy) -> np.ndarray:
    """Transform from a translation (mm) and roll-pitch-yaw angles (rad, ``Rz Ry Rx``)."""
    return make_T(rpy_to_matrix(np.asarray(rpy, float)), np.asarray(xyz, float))


def frame_to_xyz_rpy(T: np.ndarray) -> np.ndarray:
    """``(x, y, z, roll, pitch, yaw)`` (mm, rad) of a transform; inverse of :func:`frame_from_xyz_rpy`."""
    return np.concatenate([T[:3, 3], matrix_to_rpy(T[:3, :3])])


def _elem(kind: str, value: float) -> np.ndarray:
    if kind[0] == "T":
        p = np.zeros(3)
        p["xyz".index(kind[1])] = value
        return make_T(None, p)
    return make_T({"Rx": rotx, "Ry": roty, "Rz": rotz}[kind](value))


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class KinematicModel(ABC):
    """Interface shared by every convention. Subclasses are frozen dataclasses.

    Attributes
    ----------
    joint_types : tuple of {"R", "P"}
        Revolute or prismatic, base to flange.
    base : (4, 4) ndarray
        ``world_T_base`` (mm).
    tool : (4, 4) ndarray
        ``flange_T_tool`` (mm).
    """

    convention: ClassVar[str]
    joint_types: tuple[str, ...]
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (np.ndarray, list)) and f.name not in ("joint_types", "hayati"):
                object.__setattr__(self, f.name, _frozen(v))
        object.__setattr__(self, "joint_types", tuple(self.joint_types))
        self._validate()

    # -- subclass hooks --------------------------------------------------------------------
    def _validate(self) -> None:  # noqa: B027 - optional hook, most conventions override it
        """Check shapes and constraints; raise ``ValueError`` with a clear message."""

    @abstractmethod
    def _geometry(self) -> tuple[list[str], list[str], np.ndarray]:
        """Names, units and values of the convention's own (non-frame) parameters."""

    @abstractmethod
    def _with_geometry(self, values: np.ndarray, **fields) -> "KinematicModel":
        """A copy with the convention's own parameters replaced (same order as _geometry), and
        the dataclass ``fields`` given (``base``, ``tool``) in the same copy."""

    @abstractmethod
    def _factors(self, e0: int) -> tuple[list, list[str]]:
        """Chain factors between base and tool, and error names, error indices from ``e0``."""

    @abstractmethod
    def _retract_geometry(self, delta: np.ndarray, **fields) -> "KinematicModel":
        """Apply the geometry error step ``delta``; set the dataclass ``fields`` in the same copy."""

    # -- common API --------------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joint_types)

    @property
    def param_names(self) -> tuple[str, ...]:
        """Flat parameter names: ``base.*``, the convention's own parameters, ``tool.*``."""
        names, _, _ = self._geometry()
        return tuple([f"base.{s}" for s in _FRAME_PAR] + names + [f"tool.{s}" for s in _FRAME_PAR])

    @property
    def param_units(self) -> tuple[str, ...]:
        """Units of :attr:`param_names` (``mm``, ``rad`` or ``1`` for unit-vector components)."""
        _, units, _ = self._geometry()
        return tuple(list(_FRAME_UNITS) + units + list(_FRAME_UNITS))

    @property
    def params(self) -> np.ndarray:
        """Flat parameter vector in the order of :attr:`param_names` (mm, rad)."""
        _, _, values = self._geometry()
        return np.concatenate([frame_to_xyz_rpy(self.base), values, frame_to_xyz_rpy(self.tool)])

    def with_params(self, values) -> "KinematicModel":
        """A copy with the flat parameter vector replaced (inverse of :attr:`params`)."""
        values = np.asarray(values, dtype=float)
        if values.shape != (len(self.param_names),):
            raise ValueError(f"{self.convention}: expected {len(self.param_names)} parameters, got {values.shape}")
        return self._with_geometry(values[6:-6], base=frame_from_xyz_rpy(values[:3], values[3:6]),
                                   tool=frame_from_xyz_rpy(values[-6:-3], values[-3:]))

    def with_frames(self, base: np.ndarray | None = None, tool: np.ndarray | None = None) -> "KinematicModel":
        """A copy with ``world_T_base`` and/or ``flange_T_tool`` replaced."""
        return replace(self, base=self.base if base is None else base, tool=self.tool if tool is None else tool)

    @cached_property
    def _compiled(self) -> tuple[Chain, tuple[str, ...]]:
        return self._compile()

    def _compile(self) -> tuple[Chain, tuple[str, ...]]:
        """The compiled chain and the error names, from :meth:`_factors` (the reference; a
        convention may override it with a closed form that gives the same chain)."""
        base_gens = [(k, 1.0, _E[k]) for k in range(6)]
        inner, names = self._factors(6)
        m = 6 + len(names) + 6
        tool_gens = [(m - 6 + k, 1.0, _E[k]) for k in range(6)]
        factors = [const(self.base, base_gens), *inner, const(self.tool, tool_gens)]
        all_names = tuple([f"base.{s}" for s in _FRAME_ERR] + names + [f"tool.{s}" for s in _FRAME_ERR])
        return compile_chain(factors, m), all_names

    @property
    def chain(self) -> Chain:
        """The compiled chain (constants, joints, generator matrices)."""
        return self._compiled[0]

    @property
    def error_names(self) -> tuple[str, ...]:
        """Names of the error coordinates, the columns of :meth:`jacobian`."""
        return self._compiled[1]

    @property
    def error_units(self) -> tuple[str, ...]:
        """Units of :attr:`error_names` (``mm`` or ``rad``)."""
        return tuple(_error_unit(n) for n in self.error_names)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """``world_T_tool`` for joint values ``q`` (N×n, rad / mm) → (N, 4, 4), mm."""
        return self.chain.fk(q)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Pose Jacobian w.r.t. :attr:`error_names`, (N, 6, m).

        Rows are the tool-point position change (mm) and the rotation vector of ``δR Rᵀ``
        (rad), both in the world frame.
        """
        return self.chain.jacobian(q)

    def jacobian_rows(self, q: np.ndarray, columns=None) -> tuple[np.ndarray, np.ndarray]:
        """Position and rotation rows of :meth:`jacobian`, ``(Jp, Jr)`` each (N, 3, m'), for the error
        coordinates ``columns`` (indices into :attr:`error_names`, in that order; default all).

        Only those columns are computed: what identification uses on its free parameters.
        """
        return self.chain.jacobian_rows(q, columns)

    def joint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Pose Jacobian w.r.t. the joint values (N, 6, n); same rows as :meth:`jacobian`."""
        return self.chain.joint_jacobian(q)

    def retract(self, delta: np.ndarray) -> "KinematicModel":
        """Apply an error-coordinate step ``delta`` (same order as :attr:`error_names`)."""
        delta = np.asarray(delta, dtype=float)
        if delta.shape != (len(self.error_names),):
            raise ValueError(f"expected {len(self.error_names)} error coordinates, got {delta.shape}")
        step = exp_se3(np.stack([delta[:6], delta[-6:]]))  # one batched call: LM retracts every trial
        return self._retract_geometry(delta[6:-6], base=self.base @ step[0], tool=self.tool @ step[1])

    def joint_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint axis lines at the zero configuration in the world frame: (points (n,3), directions (n,3))."""
        F = self.chain.joint_frames(np.zeros((1, self.n_joints)))[0]
        return F[:, :3, 3].copy(), F[:, :3, 2].copy()

    def flange_zero(self) -> np.ndarray:
        """``world_T_flange`` at the zero configuration (the tool pose without ``flange_T_tool``)."""
        return self.fk(np.zeros((1, self.n_joints)))[0] @ np.linalg.inv(self.tool)

    def table(self) -> list[tuple[str, float, str]]:
        """``(name, value, unit)`` rows of the flat parameter vector."""
        return list(zip(self.param_names, self.params.tolist(), self.param_units))

    def with_exact_parallels(self, tol_rad: float | None = None) -> "KinematicModel":
        """This model with the joint axes that are parallel by design made exactly parallel.

        A convention with a parameter that degenerates at parallel axes (the DH family's ``d``
        and ``θ`` beside a DH-form link, ``α`` within ``tol_rad`` — default
        :data:`EXACT_PARALLEL_RAD` — of 0 or ±π) is identified with those axes treated as
        parallel: a calibrated arm, whose axes are a few µrad to mrad off, then has the nominal's
        identifiable set rather than a coordinate that only the tilt makes visible (condition
        number ~1e7). The axis-line conventions (ZRM, POE) have no such parameter: the model
        itself.
        """
        return self


def _error_unit(name: str) -> str:
    """Unit of an error coordinate, from its name (lengths: d, a, b*, *.t*; the rest angles)."""
    head, _, tail = name.partition(".")
    if tail:
        if head[0] == "u":
            return "rad"
        return "mm" if tail[0] == "t" or (head[0] == "b" and head[1:].isdigit()) else "rad"
    return "mm" if head[0] in "da" and not head.startswith("alpha") else "rad"


# --------------------------------------------------------------------------------------------
# DH family: standard DH and Hayati MDH share one link builder; Craig-MDH its own order.
# --------------------------------------------------------------------------------------------


def _dh_link_factors(jt, theta, d, a, alpha, beta, idx):
    """Factors of ``Rz(θ+q) Tz(d) Tx(a) Rx(α) [Ry(β)]``; ``idx`` maps names → error index."""
    fs = [joint(jt)]
    for kind, val, key in (("Rz", theta, "theta"), ("Tz", d, "d"), ("Tx", a, "a"),
                           ("Rx", alpha, "alpha"), ("Ry", beta, "beta")):
        if key in idx:
            fs.append(const(_elem(kind, val), [(idx[key], 1.0, _TW[kind])]))
        elif val != 0.0:
            fs.append(const(_elem(kind, val)))
    return fs


@dataclass(frozen=True, eq=False)
class _LinkTableModel(KinematicModel):
    """Models whose geometry is a per-joint table of scalar columns."""

    _columns: ClassVar[tuple[str, ...]]

    def _validate(self):
        n = self.n_joints
        for c in self._columns:
            v = getattr(self, c)
            if v.shape != (n,):
                raise ValueError(f"{self.convention}: column {c!r} needs {n} values, got shape {v.shape}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"{self.convention}: column {c!r} has non-finite values")

    def _free(self, i: int) -> tuple[str, ...]:
        return self._columns

    def _geometry(self):
        names, units, vals = [], [], []
        for i in range(self.n_joints):
            for c in self._free(i):
                names.append(f"{c}{i + 1}")
                units.append("rad" if c in ("theta", "alpha", "beta") else "mm")
                vals.append(getattr(self, c)[i])
        return names, units, np.array(vals)

    def _with_geometry(self, values, **fields):
        cols = {c: np.array(getattr(self, c)) for c in self._columns}
        k = 0
        for i in range(self.n_joints):
            for c in self._free(i):
                cols[c][i] = values[k]
                k += 1
        return replace(self, **cols, **fields)

    def _retract_geometry(self, delta, **fields):
        return self._with_geometry(self._geometry()[2] + delta, **fields)

    def with_exact_parallels(self, tol_rad: float | None = None) -> "KinematicModel":
        tol = EXACT_PARALLEL_RAD if tol_rad is None else tol_rad
        alpha = np.array(self.alpha, dtype=float)
        hayati = getattr(self, "hayati", ()) or (False,) * self.n_joints
        for i in range(self.n_joints):
            k = np.round(alpha[i] / np.pi)
            if not hayati[i] and 0.0 < abs(alpha[i] - k * np.pi) < tol:  # the Hayati form does not degenerate
                alpha[i] = k * np.pi
        return self if np.array_equal(alpha, self.alpha) else replace(self, alpha=alpha)

    def _indexed(self, e0):
        """Per joint: {column: error index}, and the flat error names."""
        idx, names, k = [], [], e0
        for i in range(self.n_joints):
            d = {}
            for c in self._free(i):
                d[c] = k
                names.append(f"{c}{i + 1}")
                k += 1
            idx.append(d)
        return idx, names


@dataclass(frozen=True, eq=False)
class DHModel(_LinkTableModel):
    """Standard Denavit–Hartenberg: ``A_i = Rz(θ_i + q_i) Tz(d_i) Tx(a_i) Rx(α_i)``.

    ``theta``, ``alpha`` in rad; ``d``, ``a`` in mm; prismatic joints add ``q`` (mm) to ``d``.
    """

    convention: ClassVar[str] = "dh"
    _columns: ClassVar[tuple[str, ...]] = ("theta", "d", "a", "alpha")
    theta: np.ndarray = None
    d: np.ndarray = None
    a: np.ndarray = None
    alpha: np.ndarray = None

    def _factors(self, e0):
        idx, names = self._indexed(e0)
        fs = []
        for i, jt in enumerate(self.joint_types):
            fs += _dh_link_factors(jt, self.theta[i], self.d[i], self.a[i], self.alpha[i], 0.0, idx[i])
        return fs, names


@dataclass(frozen=True, eq=False)
class HayatiMDHModel(_LinkTableModel):
    """Hayati's modified DH: ``A_i = Rz(θ_i + q_i) Tz(d_i) Tx(a_i) Rx(α_i) Ry(β_i)``.

    ``hayati[i]`` selects the Hayati form for joint ``i`` (β free, d ≡ 0), used where axis
    ``i`` and axis ``i+1`` are (nearly) parallel; otherwise the DH form (d free, β ≡ 0).
    """

    convention: ClassVar[str] = "hayati-mdh"
    _columns: ClassVar[tuple[str, ...]] = ("theta", "d", "a", "alpha", "beta")
    theta: np.ndarray = None
    d: np.ndarray = None
    a: np.ndarray = None
    alpha: np.ndarray = None
    beta: np.ndarray = None
    hayati: tuple[bool, ...] = ()

    def _validate(self):
        super()._validate()
        object.__setattr__(self, "hayati", tuple(bool(h) for h in self.hayati))
        if len(self.hayati) != self.n_joints:
            raise ValueError(f"hayati-mdh: 'hayati' needs one flag per joint ({self.n_joints})")
        for i, h in enumerate(self.hayati):
            if h and self.d[i] != 0.0:
                raise ValueError(f"hayati-mdh: joint {i + 1} uses the Hayati form, so d{i + 1} must be 0")
            if h and self.joint_types[i] == "P":
                raise ValueError(f"hayati-mdh: joint {i + 1} is prismatic; use the DH form (no beta)")
            if not h and self.beta[i] != 0.0:
                raise ValueError(f"hayati-mdh: joint {i + 1} uses the DH form, so beta{i + 1} must be 0")

    def _free(self, i):
        return ("theta", "a", "alpha", "beta") if self.hayati[i] else ("theta", "d", "a", "alpha")

    def _factors(self, e0):
        idx, names = self._indexed(e0)
        fs = []
        for i, jt in enumerate(self.joint_types):
            fs += _dh_link_factors(jt, self.theta[i], self.d[i], self.a[i], self.alpha[i], self.beta[i], idx[i])
        return fs, names


@dataclass(frozen=True, eq=False)
class CraigMDHModel(_LinkTableModel):
    """Craig's modified DH: ``A_i = Tx(a_{i-1}) Rx(α_{i-1}) Rz(θ_i + q_i) Tz(d_i)``.

    ``a[i]``, ``alpha[i]`` hold ``a_{i-1}``, ``α_{i-1}``: the common normal *preceding* joint ``i``.
    """

    convention: ClassVar[str] = "craig-mdh"
    _columns: ClassVar[tuple[str, ...]] = ("a", "alpha", "theta", "d")
    a: np.ndarray = None
    alpha: np.ndarray = None
    theta: np.ndarray = None
    d: np.ndarray = None

    def _factors(self, e0):
        idx, names = self._indexed(e0)
        fs = []
        for i, jt in enumerate(self.joint_types):
            for kind, val, key in (("Tx", self.a[i], "a"), ("Rx", self.alpha[i], "alpha"),
                                   ("Rz", self.theta[i], "theta"), ("Tz", self.d[i], "d")):
                fs.append(const(_elem(kind, val), [(idx[i][key], 1.0, _TW[kind])]))
            fs.append(joint(jt))
        return fs, names


# --------------------------------------------------------------------------------------------
# Axis-line models: ZRM and POE. Unit directions are perturbed on their tangent plane.
# --------------------------------------------------------------------------------------------


def _check_units(name, u):
    n = np.linalg.norm(u, axis=1)
    bad = np.flatnonzero(np.abs(n - 1.0) > 1e-9)
    if bad.size:
        raise ValueError(f"{name} of joint {bad[0] + 1} is not a unit vector (norm {n[bad[0]]:.6g})")


def _turn_axes(u, delta2):
    """Rotate unit axes ``u`` (n,3) by tangent steps ``delta2`` (n,2) on their planes."""
    w1, w2 = perpendicular_basis(u)
    v = np.einsum("nij,nj->ni", exp_so3(delta2[:, :1] * w1 + delta2[:, 1:] * w2), u)
    return v / np.sqrt(np.sum(v * v, axis=1, keepdims=True))


@dataclass(frozen=True, eq=False)
class ZRMModel(KinematicModel):
    """Zero reference model (Gupta 1986), as in the seed paper, eqs (1)–(3).

    ``T = base · Trans(b_1) · Π_i [Rot(u_i, q_i) · Trans(b_{i+1})] · tool``, where at the zero
    configuration ``u_i`` (unit) is joint ``i``'s axis direction and ``b_i`` (mm) the vector from
    joint ``i-1``'s point (``b_1``: from the base origin) to joint ``i``'s point, all in the base
    frame; ``b_{n+1}`` ends at the flange, whose axes are parallel to the base's at ``q = 0``.
    Prismatic joints translate along ``u_i``. Error coordinates: two tangent angles per axis
    (``u1.w1``, ``u1.w2``; rad) and the three components of each ``b`` (mm).
    """

    convention: ClassVar[str] = "zrm"
    u: np.ndarray = None  # (n, 3)
    b: np.ndarray = None  # (n+1, 3)

    def _validate(self):
        n = self.n_joints
        if self.u.shape != (n, 3) or self.b.shape != (n + 1, 3):
            raise ValueError(f"zrm: need u of shape ({n}, 3) and b of shape ({n + 1}, 3)")
        _check_units("zrm: u", self.u)

    def _geometry(self):
        names, units, vals = [], [], []
        for i in range(self.n_joints):
            names += [f"u{i + 1}.{c}" for c in "xyz"]
            units += ["1"] * 3
            vals += list(self.u[i])
        for i in range(self.n_joints + 1):
            names += [f"b{i + 1}.{c}" for c in "xyz"]
            units += ["mm"] * 3
            vals += list(self.b[i])
        return names, units, np.array(vals)

    def _with_geometry(self, values, **fields):
        n = self.n_joints
        u = values[: 3 * n].reshape(n, 3)
        return replace(self, u=u / np.linalg.norm(u, axis=1, keepdims=True), b=values[3 * n:].reshape(n + 1, 3),
                       **fields)

    def _factors(self, e0):
        n = self.n_joints
        bidx = {i: e0 + 2 * n + 3 * i for i in range(n + 1)}
        fs = [const(make_T(None, self.b[0]), [(bidx[0] + k, 1.0, _E[k]) for k in range(3)])]
        Q = rotation_aligning_z(self.u)
        w1, w2 = Q[:, :, 0], Q[:, :, 1]
        for i in range(n):
            # Turning the axis by G about the joint point is the conjugation G·Rot(u, q)·Gᵀ.
            tw = [np.concatenate((_ZERO3, w)) for w in (w1[i], w2[i])]
            k0 = e0 + 2 * i
            Qi = make_T(Q[i])
            fs += [marker([(k0, 1.0, tw[0]), (k0 + 1, 1.0, tw[1])]), const(Qi), joint(self.joint_types[i]),
                   const(Qi.T), marker([(k0, -1.0, tw[0]), (k0 + 1, -1.0, tw[1])]),
                   const(make_T(None, self.b[i + 1]), [(bidx[i + 1] + k, 1.0, _E[k]) for k in range(3)])]
        return fs, self._error_names()

    def _error_names(self) -> list[str]:
        n = self.n_joints
        return [f"u{i + 1}.w{k}" for i in range(n) for k in (1, 2)] + [f"b{i + 1}.{c}" for i in range(n + 1)
                                                                       for c in "xyz"]

    def _compile(self) -> tuple[Chain, tuple[str, ...]]:
        """:func:`compile_chain` of :meth:`_factors` in closed form, batched over the joints.

        Identification compiles a chain for every trial step, and at tens of poses the generic
        fold of ~6 factors per joint costs more than the kinematics (0.56 ms of a 1.3 ms LM
        iteration, TX60, 50 poses); this builds the same constants and generators from a few
        array operations. ``tests/kinematics/test_models.py`` checks it against the generic fold.

        With ``Q_i = [w1 w2 u_i]`` (joint i's frame, z along its axis), the frame the chain has
        reached just before joint ``i``'s axis markers is ``L_0 = base·Trans(b_1)`` and
        ``L_i = Q_{i-1}ᵀ·Trans(b_{i+1})`` (local to the frame after joint ``i-1``); the constants are
        ``C_i = L_i·Q_i`` (``C_n = L_n·tool``), and the generators in frame ``i`` are the ``b``
        translations ``(R_{L_i} e_k, 0)``, the axis turns ``(p_{L_i} × R_{L_i} w, R_{L_i} w)`` and,
        after joint ``i``, their undoing ``(0, −Q_iᵀ w)``; base and tool twists map by ``Ad``.
        """
        n = self.n_joints
        u_col, b_col = 6, 6 + 2 * n
        m = b_col + 3 * (n + 1) + 6
        Q = rotation_aligning_z(self.u)  # (n, 3, 3)
        QT = Q.transpose(0, 2, 1)
        RL = np.concatenate([self.base[None, :3, :3], QT])  # (n+1, 3, 3): rotation of L_i
        pL = np.concatenate([(self.base[:3, :3] @ self.b[0] + self.base[:3, 3])[None],
                             np.einsum("nij,nj->ni", QT, self.b[1:])])  # (n+1, 3): origin of L_i
        consts = np.zeros((n + 1, 4, 4))
        consts[:, 3, 3] = 1.0
        consts[:n, :3, :3] = RL[:n] @ Q
        consts[:n, :3, 3] = pL[:n]
        L_n = make_T(RL[n], pL[n])
        consts[n] = L_n @ self.tool
        xi = np.zeros((n + 1, 6, m))
        xi[0, :, :6] = adjoint(self.base)
        f = np.arange(n + 1)[:, None]  # frame i carries the translations of b_{i+1}: (R_{L_i} e_k, 0)
        xi[f, :3, b_col + 3 * f + np.arange(3)] = RL.transpose(0, 2, 1)
        j = f[:n]
        cols = u_col + 2 * j + np.arange(2)  # (n, 2): u_i.w1, u_i.w2
        W = Q[:, :, :2]  # (n, 3, 2): w1, w2 of each axis
        RW = (RL[:n] @ W).transpose(0, 2, 1)  # (n, 2, 3): the turn axes in frame i
        xi[j, 3:, cols] = RW
        xi[j, :3, cols] = cross(pL[:n, None, :], RW)
        xi[j + 1, 3:, cols] = -(QT @ W).transpose(0, 2, 1)  # undone right after joint i
        xi[n, :, m - 6:] = adjoint(consts[n])
        names = tuple([f"base.{s}" for s in _FRAME_ERR] + self._error_names() + [f"tool.{s}" for s in _FRAME_ERR])
        return Chain(consts, tuple(self.joint_types), xi, joint_generators(self.joint_types)), names

    def _retract_geometry(self, delta, **fields):
        n = self.n_joints
        return replace(self, **fields, u=_turn_axes(self.u, delta[: 2 * n].reshape(n, 2)),
                       b=self.b + delta[2 * n:].reshape(n + 1, 3))

    def joint_points(self) -> np.ndarray:
        """Joint points ``p_i = b_1 + … + b_i`` in the base frame (n, 3), mm."""
        return np.cumsum(self.b, axis=0)[: self.n_joints]


@dataclass(frozen=True, eq=False)
class POEModel(KinematicModel):
    """Product of exponentials: ``T = base · Π_i exp([S_i] q_i) · M · tool``.

    Screw ``S_i`` is the line through ``point[i]`` (mm) along unit ``axis[i]`` in the base frame
    at the zero configuration (pure translation along ``axis[i]`` for prismatic joints); ``M`` is
    ``base_T_flange`` at ``q = 0``. Error coordinates per revolute axis: two tangent rotations
    and two perpendicular shifts of the line (``S1.r1``, ``S1.r2`` rad; ``S1.t1``, ``S1.t2`` mm);
    prismatic axes have the two rotations only; ``M`` has a right-multiplied twist.
    """

    convention: ClassVar[str] = "poe"
    axis: np.ndarray = None  # (n, 3)
    point: np.ndarray = None  # (n, 3)
    M: np.ndarray = field(default_factory=lambda: np.eye(4))

    def _validate(self):
        n = self.n_joints
        if self.axis.shape != (n, 3) or self.point.shape != (n, 3) or self.M.shape != (4, 4):
            raise ValueError(f"poe: need axis and point of shape ({n}, 3) and M of shape (4, 4)")
        _check_units("poe: axis", self.axis)

    def _geometry(self):
        names, units, vals = [], [], []
        for i in range(self.n_joints):
            names += [f"axis{i + 1}.{c}" for c in "xyz"] + [f"point{i + 1}.{c}" for c in "xyz"]
            units += ["1"] * 3 + ["mm"] * 3
            vals += list(self.axis[i]) + list(self.point[i])
        names += [f"M.{s}" for s in _FRAME_PAR]
        units += list(_FRAME_UNITS)
        vals += list(frame_to_xyz_rpy(self.M))
        return names, units, np.array(vals)

    def _with_geometry(self, values, **fields):
        n = self.n_joints
        ap = values[: 6 * n].reshape(n, 6)
        axis = ap[:, :3] / np.linalg.norm(ap[:, :3], axis=1, keepdims=True)
        return replace(self, axis=axis, point=ap[:, 3:], M=frame_from_xyz_rpy(values[-6:-3], values[-3:]), **fields)

    def _line_twists(self) -> list[list[np.ndarray]]:
        """Per joint, the twists that move its line: rotations about ``w1``, ``w2`` through its point,
        and (revolute) shifts along them; ``w1``, ``w2`` the perpendicular basis of its axis."""
        W = perpendicular_basis(self.axis)
        P = [cross(self.point, w) for w in W]
        out = []
        for i, jt in enumerate(self.joint_types):
            rot = [np.concatenate([P[k][i], W[k][i]]) for k in (0, 1)]  # rotation about w through p
            out.append(rot if jt == "P" else rot + [np.concatenate([W[k][i], _ZERO3]) for k in (0, 1)])
        return out

    def _factors(self, e0):
        fs, names, k = [], [], e0
        Q = rotation_aligning_z(self.axis)
        for i, tws in enumerate(self._line_twists()):
            tags = ["r1", "r2", "t1", "t2"][: len(tws)]
            names += [f"S{i + 1}.{t}" for t in tags]
            gens = [(k + j, 1.0, tw) for j, tw in enumerate(tws)]
            X = make_T(Q[i], self.point[i])
            fs += [marker(gens), const(X), joint(self.joint_types[i]), const(np.linalg.inv(X)),
                   marker([(g, -c, tw) for g, c, tw in gens])]
            k += len(tws)
        names += [f"M.{s}" for s in _FRAME_ERR]
        fs.append(const(self.M, [(k + j, 1.0, _E[j]) for j in range(6)]))
        return fs, names

    def _retract_geometry(self, delta, **fields):
        axis, point, k = self.axis.copy(), self.point.copy(), 0
        for i, tws in enumerate(self._line_twists()):
            g = exp_se3(sum(delta[k + j] * tw for j, tw in enumerate(tws)))
            axis[i] = g[:3, :3] @ self.axis[i]
            point[i] = g[:3, :3] @ self.point[i] + g[:3, 3]
            k += len(tws)
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        return replace(self, axis=axis, point=point, M=self.M @ exp_se3(delta[k:k + 6]), **fields)


#: The model classes by convention name: the registry of conventions (:func:`register_convention`).
CONVENTIONS: Registry[type[KinematicModel]] = Registry("convention", key="convention")


def register_convention(cls: type[KinematicModel]) -> type[KinematicModel]:
    """Add the model class ``cls`` to :data:`CONVENTIONS` under its ``convention``; returns it.

    Raises
    ------
    ValueError
        A class is registered under that name already.
    """
    return CONVENTIONS.register(cls)


for _cls in (DHModel, CraigMDHModel, HayatiMDHModel, ZRMModel, POEModel):
    register_convention(_cls)
del _cls


def model_class(convention: str) -> type[KinematicModel]:
    """The model class of a convention name (``dh``, ``craig-mdh``, ``hayati-mdh``, ``zrm``, ``poe``)."""
    try:
        return CONVENTIONS[convention]
    except KeyError:
        raise ValueError(f"unknown convention {convention!r}; choose one of {', '.join(CONVENTIONS)}") from None
