"""Exact conversion between model conventions, and the seed paper's lossy CPA variant.

Any serial chain is determined by its joint axis lines at the zero configuration, the base
frame and the tool pose at ``q = 0`` (the product-of-exponentials theorem). kincal therefore
converts through those lines: it reads them off the source model (:meth:`joint_axes`) and builds
the target convention's frames from them, so the target reproduces the source's forward
kinematics to floating-point precision for any axis layout.

For the DH family the frames are built joint by joint. Between axes that are far from parallel
the DH rule is used (x along the common normal); between (nearly) parallel axes the Hayati rule
(x in the plane through the previous origin normal to the previous axis, ``d = 0``, β free), so
no parameter grows without bound as the axes approach parallel.
"""

from __future__ import annotations

import warnings

import numpy as np

from .models import (
    CONVENTIONS,
    CraigMDHModel,
    DHModel,
    HayatiMDHModel,
    KinematicModel,
    POEModel,
    ZRMModel,
    _elem,
)
from .transforms import inv_T, make_T, rotation_error, rotz

__all__ = [
    "convert",
    "to_poe",
    "to_zrm",
    "to_hayati_mdh",
    "to_dh",
    "to_craig_mdh",
    "paper_cpa",
    "fk_discrepancy",
    "PARALLEL_THRESHOLD_RAD",
]

#: Axes closer to parallel than this (rad) get the Hayati form in :func:`to_hayati_mdh`.
PARALLEL_THRESHOLD_RAD = np.deg2rad(10.0)


def _lines_in_base(model: KinematicModel, base: np.ndarray | None = None):
    """Joint points and directions in the frame ``base`` (world_T_base; default the source's base
    frame), plus base_T_flange at q = 0."""
    p_w, u_w = model.joint_axes()
    Binv = inv_T(model.base if base is None else base)
    p = p_w @ Binv[:3, :3].T + Binv[:3, 3]
    u = u_w @ Binv[:3, :3].T
    return p, u / np.linalg.norm(u, axis=1, keepdims=True), Binv @ model.flange_zero()


def to_poe(model: KinematicModel, base: np.ndarray | None = None) -> POEModel:
    """Exact POE model: the source's joint lines, base frame, flange at q = 0 and tool.

    ``base`` (world_T_base, 4 × 4), optional: the frame to express the lines in instead of the
    source's base frame (e.g. the identity, the world frame of the robot file, for a DH-family
    source, whose base is its frame 0 with z along axis 1).
    """
    B = model.base if base is None else np.asarray(base, dtype=float)
    p, u, base_T_flange = _lines_in_base(model, B)
    return POEModel(model.joint_types, B, model.tool, axis=u, point=p, M=base_T_flange)


def to_zrm(model: KinematicModel, base: np.ndarray | None = None) -> ZRMModel:
    """Exact ZRM: ``b`` vectors between the source's joint points; the flange rotation moves to the tool.

    ``base``: the frame to express ``u`` and ``b`` in, as for :func:`to_poe`.
    """
    B = model.base if base is None else np.asarray(base, dtype=float)
    p, u, base_T_flange = _lines_in_base(model, B)
    pts = np.vstack([np.zeros(3), p, base_T_flange[:3, 3]])
    tool = make_T(base_T_flange[:3, :3]) @ model.tool
    return ZRMModel(model.joint_types, B, tool, u=u, b=np.diff(pts, axis=0))


def _closest_angle(candidates, ref):
    """Index of the candidate angle closest to ``ref`` modulo 2π."""
    d = [abs(np.angle(np.exp(1j * (c - ref)))) for c in candidates]
    return int(np.argmin(d))


def _dh_rule(p, u, theta_ref):
    """DH link (θ, d, a, α) from a frame with z = this axis to the line (p, u), local coords."""
    s = np.hypot(u[0], u[1])
    c = u[2]
    if s < 1e-12:  # exactly parallel: take the common normal through the local origin (d = 0)
        g = np.array([p[0], p[1], 0.0])
        if np.linalg.norm(g) < 1e-12:
            theta, a = theta_ref, 0.0
        else:
            theta, a = np.arctan2(g[1], g[0]), np.linalg.norm(g)
        alpha, d = (0.0 if c > 0 else np.pi), 0.0
    else:
        x = np.array([-u[1], u[0], 0.0]) / s
        t = (p[2] - c * (p @ u)) / (1.0 - c * c)
        g = p + (t * c - p @ u) * u
        theta, d, a, alpha = np.arctan2(x[1], x[0]), t, g @ x, np.arctan2(s, c)
    # The normal's sign is free: (θ, a, α) ~ (θ + π, −a, −α). Stay near the reference θ.
    cands = [(theta, a, alpha), (theta + np.pi, -a, -alpha)]
    theta, a, alpha = cands[_closest_angle([k[0] for k in cands], theta_ref)]
    return np.angle(np.exp(1j * theta)), d, a, alpha


def _hayati_rule(p, u, theta_ref, alpha_ref):
    """Hayati link (θ, a, α, β), d = 0, from a frame with z = this axis to the line (p, u)."""
    g = p - (p[2] / u[2]) * u
    r = np.hypot(g[0], g[1])
    theta = theta_ref if r < 1e-12 else np.arctan2(g[1], g[0])
    cands = [(theta, r), (theta + np.pi, -r)]
    theta, a = cands[_closest_angle([k[0] for k in cands], theta_ref)]
    up = rotz(-theta) @ u
    beta = np.arctan2(up[0], np.hypot(up[1], up[2]))
    alpha = np.arctan2(-up[1], up[2])
    cands = [(alpha, beta), (alpha + np.pi, np.pi - beta)]
    alpha, beta = cands[_closest_angle([k[0] for k in cands], alpha_ref)]
    return np.angle(np.exp(1j * theta)), a, np.angle(np.exp(1j * alpha)), np.angle(np.exp(1j * beta))


def _warn_prismatic_parallel(model: KinematicModel, u_w, threshold_rad: float) -> None:
    """Warn where a prismatic axis is nearly (not exactly) parallel to the next joint's axis.

    The DH family cannot say in which direction such a pair is tilted without θ_i and θ_{i+1}
    jumping, and the Hayati form that fixes this for revolute joints does not exist for a prismatic
    one (its ``d`` is the joint variable), so the table is exact but ill-conditioned there and one
    error of the pair cannot be identified in dh, craig-mdh or hayati-mdh (a SCARA's quill and
    its last joint).
    """
    for i in range(model.n_joints - 1):
        if model.joint_types[i] != "P":
            continue
        ang = np.arccos(min(1.0, abs(u_w[i] @ u_w[i + 1]) / (np.linalg.norm(u_w[i]) * np.linalg.norm(u_w[i + 1]))))
        if 1e-12 < ang < threshold_rad:
            warnings.warn(f"joint {i + 1} is prismatic and {ang:.2e} rad from parallel to joint {i + 2}'s axis: "
                          f"the DH family (dh, craig-mdh, hayati-mdh) has no parameter for the direction of that "
                          f"tilt (no Hayati form for a prismatic joint), so theta{i + 1}, d{i + 1} and theta{i + 2} "
                          f"are ill-conditioned and one error of this pair cannot be identified in these "
                          f"conventions; the table is still exact — identify and keep the model in zrm or poe",
                          stacklevel=3)


def _link_T(theta, d, a, alpha, beta):
    return _elem("Rz", theta) @ _elem("Tz", d) @ _elem("Tx", a) @ _elem("Rx", alpha) @ _elem("Ry", beta)


def to_hayati_mdh(model: KinematicModel, hayati=None, reference: HayatiMDHModel | DHModel | None = None,
                  threshold_rad: float = PARALLEL_THRESHOLD_RAD) -> HayatiMDHModel:
    """Exact Hayati MDH model of any chain.

    Parameters
    ----------
    model : KinematicModel
        Source chain.
    hayati : sequence of bool, optional
        Per joint, whether to use the Hayati form. Default: the reference's choice if given,
        else the Hayati form wherever axis ``i`` and axis ``i+1`` are within ``threshold_rad``
        of parallel (the last joint always takes the DH form).
    reference : HayatiMDHModel or DHModel, optional
        A nominal table; free sign choices are resolved to stay closest to its θ and α.
    threshold_rad : float
        Parallelism threshold (rad) for the automatic choice.

    Returns
    -------
    HayatiMDHModel
        ``base`` is the new frame 0 (z along axis 1) in the source's world frame; ``tool`` is
        the source tool expressed in the last frame.
    """
    n = model.n_joints
    p_w, u_w = model.joint_axes()
    _warn_prismatic_parallel(model, u_w, threshold_rad)
    T0 = model.fk(np.zeros((1, n)))[0]
    ref_theta = np.zeros(n) if reference is None else np.asarray(reference.theta)
    ref_alpha = np.zeros(n) if reference is None else np.asarray(reference.alpha)
    if hayati is None and isinstance(reference, HayatiMDHModel):
        hayati = reference.hayati
    if hayati is None:
        ang = [np.arccos(min(1.0, abs(u_w[i] @ u_w[i + 1]))) for i in range(n - 1)]
        hayati = [a < threshold_rad and model.joint_types[i] == "R" for i, a in enumerate(ang)] + [False]
    hayati = [bool(h) for h in hayati]
    hayati[-1] = False

    # Frame 0: z along axis 1 through the point of axis 1 nearest the base origin; x from base x.
    z = u_w[0]
    o = p_w[0] + ((model.base[:3, 3] - p_w[0]) @ z) * z
    x = model.base[:3, 0] - (model.base[:3, 0] @ z) * z
    # Base x along axis 1 (a track along x): take base y instead, and already when x is merely
    # close to the axis, so an identified track tilted by a few µrad gets the nominal's frame 0
    # rather than the direction of its tiny tilt.
    if np.linalg.norm(x) < 0.5:
        x = model.base[:3, 1] - (model.base[:3, 1] @ z) * z
    x /= np.linalg.norm(x)
    F = make_T(np.column_stack([x, np.cross(z, x), z]), o)
    base = F.copy()
    cols = {k: np.zeros(n) for k in ("theta", "d", "a", "alpha", "beta")}
    for i in range(n):
        Finv = inv_T(F)
        if i < n - 1:
            p = Finv[:3, :3] @ p_w[i + 1] + Finv[:3, 3]
            u = Finv[:3, :3] @ u_w[i + 1]
            if hayati[i]:
                th, a, al, be = _hayati_rule(p, u, ref_theta[i], ref_alpha[i])
                vals = (th, 0.0, a, al, be)
            else:
                th, d, a, al = _dh_rule(p, u, ref_theta[i])
                vals = (th, d, a, al, 0.0)
        else:  # last frame: on the last axis, at the flange's height, x toward the flange's x
            Tf = Finv @ T0 @ inv_T(model.tool)
            xf = Tf[:3, 0] if np.hypot(*Tf[:2, 0]) > 1e-6 else Tf[:3, 1]
            th = np.arctan2(xf[1], xf[0]) if np.hypot(*xf[:2]) > 1e-9 else ref_theta[i]
            vals = (th, Tf[2, 3], 0.0, 0.0, 0.0)
        for k, v in zip(("theta", "d", "a", "alpha", "beta"), vals):
            cols[k][i] = v
        F = F @ _link_T(*vals)
    tool = inv_T(F) @ T0
    return HayatiMDHModel(model.joint_types, base, tool, hayati=tuple(hayati), **cols)


def to_dh(model: KinematicModel, reference: DHModel | None = None) -> DHModel:
    """Exact standard-DH model (common normals); warns where consecutive axes are nearly parallel."""
    h = to_hayati_mdh(model, hayati=[False] * model.n_joints, reference=reference)
    _, u_w = model.joint_axes()
    for i in range(model.n_joints - 1):
        ang = np.arccos(min(1.0, abs(u_w[i] @ u_w[i + 1])))
        if 0.0 < ang < 1e-3:
            warnings.warn(f"axes {i + 1} and {i + 2} are {ang:.2e} rad from parallel: standard DH is "
                          f"ill-conditioned there (d{i + 1} = {h.d[i]:.4g} mm); prefer hayati-mdh",
                          stacklevel=2)
    return DHModel(model.joint_types, h.base, h.tool, theta=h.theta, d=h.d, a=h.a, alpha=h.alpha)


def _dh_to_craig(m: DHModel) -> CraigMDHModel:
    a = np.r_[0.0, m.a[:-1]]
    alpha = np.r_[0.0, m.alpha[:-1]]
    tool = _elem("Tx", m.a[-1]) @ _elem("Rx", m.alpha[-1]) @ m.tool
    return CraigMDHModel(m.joint_types, m.base, tool, a=a, alpha=alpha, theta=m.theta, d=m.d)


def _craig_to_dh(m: CraigMDHModel) -> DHModel:
    base = m.base @ _elem("Tx", m.a[0]) @ _elem("Rx", m.alpha[0])
    return DHModel(m.joint_types, base, m.tool, theta=m.theta, d=m.d, a=np.r_[m.a[1:], 0.0],
                   alpha=np.r_[m.alpha[1:], 0.0])


def to_craig_mdh(model: KinematicModel, reference: CraigMDHModel | None = None) -> CraigMDHModel:
    """Exact Craig modified-DH model. From DH this is the index shift of a, α (no refitting)."""
    if isinstance(model, CraigMDHModel):
        return model
    if not isinstance(model, DHModel):
        model = to_dh(model, reference=None if reference is None else _craig_to_dh(reference))
    return _dh_to_craig(model)


def convert(model: KinematicModel, to: str, reference: KinematicModel | None = None) -> KinematicModel:
    """Convert ``model`` to the convention named ``to``, exactly.

    ``reference`` (a model in the target convention, e.g. the nominal table) resolves the free
    choices of the DH family (signs, which joints take the Hayati form).
    """
    if to not in CONVENTIONS:
        raise ValueError(f"unknown convention {to!r}; choose one of {', '.join(CONVENTIONS)}")
    if model.convention == to and reference is None:
        return model
    if to == "poe":
        return to_poe(model)
    if to == "zrm":
        return to_zrm(model)
    if to == "hayati-mdh":
        return to_hayati_mdh(model, reference=reference)
    if to == "dh":
        if isinstance(model, CraigMDHModel):
            return _craig_to_dh(model)
        return to_dh(model, reference=reference)
    return to_craig_mdh(model, reference=reference)


_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89, 97)


def spread_samples(low: np.ndarray, high: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """``n`` deterministic, evenly spread points in the box ``[low, high]`` (per column, e.g. joint
    limits, rad / mm), shape ``(n, len(low))``.

    A Halton sequence (radical inverses in the first primes, one per column), so a check over the
    points covers the box more evenly than as many random draws, with no random generator (the
    conversion check runs in every calibrate). ``seed`` picks a disjoint stretch of the sequence;
    its first 20 points are skipped (the large bases' leading points line up).
    """
    low, high = np.asarray(low, float), np.asarray(high, float)
    d = low.size
    if d > len(_PRIMES):
        raise ValueError(f"spread_samples: at most {len(_PRIMES)} columns, got {d}")
    index = np.arange(20 + seed * n, 20 + (seed + 1) * n, dtype=np.int64)
    u = np.empty((n, d))
    for k, base in enumerate(_PRIMES[:d]):
        i, f, v = index.copy(), 1.0, np.zeros(n)
        while i.any():
            f /= base
            i, digit = np.divmod(i, base)
            v += f * digit
        u[:, k] = v
    return low + (high - low) * u


def fk_discrepancy(a: KinematicModel, b: KinematicModel, q: np.ndarray | None = None, n: int = 2000,
                   seed: int = 0, limits: np.ndarray | None = None) -> tuple[float, float]:
    """Largest tool position (mm) and rotation (rad) difference between two models.

    Evaluated on ``q`` if given, else on ``n`` evenly spread configurations (:func:`spread_samples`) inside ``limits``
    ((n_joints, 2), rad / mm; default ±π for revolute joints, ±500 mm for prismatic ones).
    """
    if q is None:
        if limits is None:
            limits = np.array([[-np.pi, np.pi] if t == "R" else [-500.0, 500.0] for t in a.joint_types])
        q = spread_samples(limits[:, 0], limits[:, 1], n, seed)
    Ta, Tb = a.fk(q), b.fk(q)
    dp = np.linalg.norm(Ta[:, :3, 3] - Tb[:, :3, 3], axis=1).max()
    dr = np.linalg.norm(rotation_error(Ta[:, :3, :3], Tb[:, :3, :3]), axis=1).max()
    return float(dp), float(dr)


# --------------------------------------------------------------------------------------------
# The seed paper's construction (Table 4, eqs 10–17) and its fitted base correction (eq 18).
# --------------------------------------------------------------------------------------------


def _unit(v):
    return v / np.linalg.norm(v)


def paper_cpa(zrm: ZRMModel, q_fit: np.ndarray, weight_mm_per_rad: float = 100.0) -> CraigMDHModel:
    """The seed paper's ZRM → MDH conversion (CPA, Table 4 and eqs 10–18), lossy as written.

    Frames follow Table 4: frame ``i`` has its origin at the ZRM joint point
    ``O_i = b_2 + … + b_i`` and z axis ``Z_i = u_i``. Read literally, Table 4's x axes
    (``Z_{i-1} × Z_i``) and origins do not form a consistent DH chain, so kincal takes the one
    reading that reproduces the nominal TX60 exactly: Craig's MDH order, with ``X_i`` along
    ``Z_i × Z_{i+1}`` (for axes within :data:`PARALLEL_THRESHOLD_RAD` of parallel, along the part
    of ``O_{i+1} − O_i`` normal to ``Z_i``, as eqs 14–17 do — the paper's own test,
    ``|Z_i − Z_{i+1}| ≤ 1e-4``, would send identified J2/J3 axes, 1e-3 apart, down the DH branch
    and lose the whole upper arm), and a, α, θ, d read off consecutive frames by projection (eqs 10–13).
    Whatever the MDH form cannot express — the parts of ``O_i − O_{i-1}`` off the common normal,
    present as soon as identified ZRM points leave the common-normal feet — is dropped; that is
    the construction's loss. Eq (18)'s base correction ``T0``, a general 3×4 matrix not
    constrained to a rotation, is then fitted by linear least squares to the ZRM's poses at
    ``q_fit`` (orientation rows weighted by ``weight_mm_per_rad``); T0 enters linearly, so this is
    the optimum the paper's LM fit seeks. The model's ``base`` (``zrm.base @ T0``) may not be rigid.
    """
    n = zrm.n_joints
    Z = [np.asarray(u) for u in zrm.u]
    O = [np.sum(zrm.b[1:i + 1], axis=0) for i in range(n)]
    X = []
    for i in range(n):
        c = np.cross(Z[i], Z[i + 1]) if i + 1 < n else np.zeros(3)
        if np.linalg.norm(c) > np.sin(PARALLEL_THRESHOLD_RAD):
            X.append(_unit(c))
            continue
        dO = (O[i + 1] - O[i]) if i + 1 < n else np.zeros(3)
        perp = dO - (dO @ Z[i]) * Z[i]
        prev = X[i - 1] if i else np.array([1.0, 0.0, 0.0])
        X.append(_unit(perp) if np.linalg.norm(perp) > 1e-9 else _unit(prev - (prev @ Z[i]) * Z[i]))
    F = [np.eye(4)] + [make_T(np.column_stack([X[i], np.cross(Z[i], X[i]), Z[i]]), O[i]) for i in range(n)]
    cols = {k: np.zeros(n) for k in ("a", "alpha", "theta", "d")}
    for i in range(1, n + 1):
        G = inv_T(F[i - 1]) @ F[i]  # frame 0 is the ZRM reference frame; T0 absorbs it
        R, t = G[:3, :3], G[:3, 3]
        cols["alpha"][i - 1] = np.arctan2(-R[1, 2], R[2, 2])
        cols["theta"][i - 1] = np.arctan2(-R[0, 1], R[0, 0])
        cols["a"][i - 1] = t[0]
        cols["d"][i - 1] = t @ R[:, 2]
    flange = make_T(None, np.sum(zrm.b[1:], axis=0))  # ZRM flange: parallel to the base at q = 0
    chain = CraigMDHModel(zrm.joint_types, np.eye(4), inv_T(F[n]) @ flange @ zrm.tool, **cols)
    # eq (18): T0 with 12 free entries, fitted to the ZRM poses in the ZRM's base frame.
    target = inv_T(zrm.base) @ zrm.fk(q_fit)
    src = chain.fk(q_fit)
    N = len(q_fit)
    A = np.zeros((N, 12, 12))
    rhs = np.zeros((N, 12))
    for r in range(3):  # position rows: T0[r, :3]·p_src + T0[r, 3] = p_target[r]
        A[:, r, 4 * r:4 * r + 3] = src[:, :3, 3]
        A[:, r, 4 * r + 3] = 1.0
        rhs[:, r] = target[:, r, 3]
        for c in range(3):  # orientation rows: T0[r, :3]·R_src[:, c] = R_target[r, c]
            A[:, 3 + 3 * r + c, 4 * r:4 * r + 3] = weight_mm_per_rad * src[:, :3, c]
            rhs[:, 3 + 3 * r + c] = weight_mm_per_rad * target[:, r, c]
    sol = np.linalg.lstsq(A.reshape(-1, 12), rhs.reshape(-1), rcond=None)[0]
    T0 = np.eye(4)
    T0[:3, :] = sol.reshape(3, 4)
    return chain.with_frames(base=zrm.base @ T0)
