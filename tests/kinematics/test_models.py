"""Tests of kincal.kinematics.models and kincal.kinematics.transforms.

Forward kinematics of every convention is compared with an independent reference written here:
plain per-joint 4×4 products built from the convention formulas of the models.py docstring,
with their own elementary rotations and Rodrigues formula (nothing from kincal.kinematics.transforms).
Jacobians are compared with central finite differences of ``retract`` / of the joint values.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from kincal.kinematics import transforms as tf
from kincal.kinematics.models import (
    CONVENTIONS,
    CraigMDHModel,
    DHModel,
    HayatiMDHModel,
    POEModel,
    ZRMModel,
    frame_from_xyz_rpy,
    model_class,
)

JOINT_TYPES = ("R", "P", "R", "R", "P", "R")


# --------------------------------------------------------------------------------------------
# independent reference: naive 4×4 products
# --------------------------------------------------------------------------------------------


def _I():
    return [[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]


def _mul(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def _Rx(a):
    c, s = math.cos(a), math.sin(a)
    return [[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]]


def _Ry(a):
    c, s = math.cos(a), math.sin(a)
    return [[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]]


def _Rz(a):
    c, s = math.cos(a), math.sin(a)
    return [[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]


def _Tr(x, y, z):
    return [[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]]


def _Tx(a):
    return _Tr(a, 0, 0)


def _Tz(d):
    return _Tr(0, 0, d)


def _rot_axis(u, q):
    """Rotation about unit axis u through the origin (Rodrigues, written out)."""
    x, y, z = u
    c, s, v = math.cos(q), math.sin(q), 1 - math.cos(q)
    return [[c + x * x * v, x * y * v - z * s, x * z * v + y * s, 0],
            [y * x * v + z * s, c + y * y * v, y * z * v - x * s, 0],
            [z * x * v - y * s, z * y * v + x * s, c + z * z * v, 0],
            [0, 0, 0, 1]]


def _screw(axis, point, q, jt):
    """exp([S] q) for a line through ``point`` along ``axis``: R about the line, or a slide."""
    if jt == "P":
        return _Tr(*(q * a for a in axis))
    R = _rot_axis(axis, q)
    # T = Tr(p) R Tr(-p)
    return _mul(_mul(_Tr(*point), R), _Tr(*(-p for p in point)))


def _lst(T):
    return [list(map(float, r)) for r in np.asarray(T)]


def reference_fk(model, q):
    """world_T_tool of one configuration by plain loops over the convention's formula."""
    T = _lst(model.base)
    n = model.n_joints
    conv = model.convention
    for i in range(n):
        jt = model.joint_types[i]
        qi = float(q[i])
        if conv in ("dh", "hayati-mdh", "craig-mdh"):
            th = float(model.theta[i]) + (qi if jt == "R" else 0.0)
            d = float(model.d[i]) + (qi if jt == "P" else 0.0)
            a, al = float(model.a[i]), float(model.alpha[i])
        if conv == "dh":
            for M in (_Rz(th), _Tz(d), _Tx(a), _Rx(al)):
                T = _mul(T, M)
        elif conv == "hayati-mdh":
            for M in (_Rz(th), _Tz(d), _Tx(a), _Rx(al), _Ry(float(model.beta[i]))):
                T = _mul(T, M)
        elif conv == "craig-mdh":
            for M in (_Tx(a), _Rx(al), _Rz(th), _Tz(d)):
                T = _mul(T, M)
        elif conv == "zrm":
            if i == 0:
                T = _mul(T, _Tr(*map(float, model.b[0])))
            u = list(map(float, model.u[i]))
            J = _rot_axis(u, qi) if jt == "R" else _Tr(*(qi * c for c in u))
            T = _mul(_mul(T, J), _Tr(*map(float, model.b[i + 1])))
    if conv == "poe":
        P = _I()
        for i in range(n):
            P = _mul(P, _screw(list(map(float, model.axis[i])), list(map(float, model.point[i])),
                               float(q[i]), model.joint_types[i]))
        T = _mul(_mul(T, P), _lst(model.M))
    return np.array(_mul(T, _lst(model.tool)))


# --------------------------------------------------------------------------------------------
# random models
# --------------------------------------------------------------------------------------------


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _rand_frame(rng, scale=300.0):
    return frame_from_xyz_rpy(rng.uniform(-scale, scale, 3), rng.uniform(-np.pi, np.pi, 3) * [1, 0.45, 1])


def random_model(convention, rng, joint_types=JOINT_TYPES):
    n = len(joint_types)
    base, tool = _rand_frame(rng, 500.0), _rand_frame(rng, 150.0)
    ang = lambda: rng.uniform(-np.pi, np.pi, n)  # noqa: E731
    ln = lambda: rng.uniform(-400.0, 400.0, n)  # noqa: E731
    if convention == "dh":
        return DHModel(joint_types, base, tool, theta=ang(), d=ln(), a=ln(), alpha=ang())
    if convention == "craig-mdh":
        return CraigMDHModel(joint_types, base, tool, a=ln(), alpha=ang(), theta=ang(), d=ln())
    if convention == "hayati-mdh":
        hay = tuple(bool(jt == "R" and rng.random() < 0.5) for jt in joint_types)
        hay = (True,) + hay[1:] if joint_types[0] == "R" else hay  # at least one Hayati joint
        d, beta = ln(), rng.uniform(-0.3, 0.3, n)
        d[np.array(hay)] = 0.0
        beta[~np.array(hay)] = 0.0
        return HayatiMDHModel(joint_types, base, tool, theta=ang(), d=d, a=ln(), alpha=ang(), beta=beta,
                              hayati=hay)
    if convention == "zrm":
        u = np.array([_unit(rng.normal(size=3)) for _ in range(n)])
        return ZRMModel(joint_types, base, tool, u=u, b=rng.uniform(-300, 300, (n + 1, 3)))
    if convention == "poe":
        axis = np.array([_unit(rng.normal(size=3)) for _ in range(n)])
        return POEModel(joint_types, base, tool, axis=axis, point=rng.uniform(-500, 500, (n, 3)),
                        M=_rand_frame(rng, 800.0))
    raise AssertionError(convention)


def random_q(rng, joint_types, N):
    return np.column_stack([rng.uniform(-np.pi, np.pi, N) if t == "R" else rng.uniform(-300, 300, N)
                            for t in joint_types])


ALL = sorted(CONVENTIONS)


def _pose_diff(Ta, Tb):
    """(position difference (mm), rotation vector of Ra Rbᵀ (rad))."""
    dp = Ta[..., :3, 3] - Tb[..., :3, 3]
    return dp, tf.log_so3(Ta[..., :3, :3] @ np.swapaxes(Tb[..., :3, :3], -1, -2))


# --------------------------------------------------------------------------------------------
# forward kinematics
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("convention", ALL)
@pytest.mark.parametrize("joint_types", [JOINT_TYPES, ("R",) * 6, ("P", "R", "P")])
def test_fk_matches_naive_reference(convention, joint_types):
    rng = np.random.default_rng(zlib.crc32(repr((convention, joint_types)).encode()))
    for _ in range(3):
        model = random_model(convention, rng, joint_types)
        assert not np.allclose(model.base, np.eye(4)) and not np.allclose(model.tool, np.eye(4))
        q = random_q(rng, joint_types, 20)
        T = model.fk(q)
        assert T.shape == (20, 4, 4)
        for k in range(len(q)):
            ref = reference_fk(model, q[k])
            np.testing.assert_allclose(T[k, :3, 3], ref[:3, 3], rtol=0, atol=1e-9)
            np.testing.assert_allclose(T[k, :3, :3], ref[:3, :3], rtol=0, atol=1e-12)
            np.testing.assert_array_equal(T[k, 3], [0, 0, 0, 1])
        # a single configuration as a 1-D array is accepted as a batch of one
        np.testing.assert_allclose(model.fk(q[0]), T[:1], atol=1e-12)


def test_reference_itself_on_a_hand_case():
    """The naive reference agrees with a configuration computed by hand (planar 2R arm)."""
    m = DHModel(("R", "R"), theta=np.zeros(2), d=np.zeros(2), a=np.array([100.0, 50.0]), alpha=np.zeros(2))
    q = np.array([np.pi / 2, -np.pi / 2])
    ref = reference_fk(m, q)
    np.testing.assert_allclose(ref[:3, 3], [50.0, 100.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(m.fk(q)[0, :3, 3], [50.0, 100.0, 0.0], atol=1e-12)
    z = ZRMModel(("R", "P"), u=np.array([[0, 0, 1.0], [1.0, 0, 0]]), b=np.array([[0, 0, 10.0], [100, 0, 0], [0, 0, 5]]))
    # J1 turns 90°, then J2 slides 20 mm along the (turned) x axis → along world y
    np.testing.assert_allclose(z.fk(np.array([np.pi / 2, 20.0]))[0, :3, 3], [0, 120, 15], atol=1e-12)
    np.testing.assert_allclose(reference_fk(z, [np.pi / 2, 20.0])[:3, 3], [0, 120, 15], atol=1e-12)


def test_zero_configuration_frames_of_axis_models():
    """ZRM: joint points are cumulative b's; POE: at q = 0 the pose is base · M · tool."""
    rng = np.random.default_rng(3)
    z = random_model("zrm", rng)
    pts, dirs = z.with_frames(base=np.eye(4)).joint_axes()
    np.testing.assert_allclose(pts, z.joint_points(), atol=1e-9)
    np.testing.assert_allclose(dirs, z.u, atol=1e-12)
    p = random_model("poe", rng)
    np.testing.assert_allclose(p.fk(np.zeros((1, 6)))[0], p.base @ p.M @ p.tool, atol=1e-9)


# --------------------------------------------------------------------------------------------
# Jacobians
# --------------------------------------------------------------------------------------------


def _fd_param_jacobian(model, q):
    m = len(model.error_names)
    units = model.error_units
    J = np.zeros((len(q), 6, m))
    for k in range(m):
        h = 1e-3 if units[k] == "mm" else 1e-5
        e = np.zeros(m)
        e[k] = h
        Tp, Tm = model.retract(e).fk(q), model.retract(-e).fk(q)
        dp, dr = _pose_diff(Tp, Tm)
        J[:, :3, k] = dp / (2 * h)
        J[:, 3:, k] = dr / (2 * h)
    return J


@pytest.mark.parametrize("convention", ALL)
def test_parameter_jacobian_vs_finite_differences(convention):
    rng = np.random.default_rng(11 + ALL.index(convention))
    model = random_model(convention, rng)
    q = random_q(rng, model.joint_types, 8)
    J = model.jacobian(q)
    assert J.shape == (8, 6, len(model.error_names))
    assert len(model.error_units) == len(model.error_names)
    Jfd = _fd_param_jacobian(model, q)
    for k, name in enumerate(model.error_names):
        col, colfd = J[:, :, k], Jfd[:, :, k]
        err = np.linalg.norm(col - colfd) / max(np.linalg.norm(colfd), 1.0)
        assert err < 1e-6, f"{convention}: column {name} relative error {err:.2e}"
    # error coordinate units: mm columns move the position only
    for k, u in enumerate(model.error_units):
        if u == "mm":
            assert np.abs(J[:, 3:, k]).max() < 1e-12, model.error_names[k]


@pytest.mark.parametrize("convention", ALL)
def test_parameter_jacobian_predicts_a_small_step(convention):
    """A random small step: fk(retract(δ)) − fk ≈ J δ to second order."""
    rng = np.random.default_rng(5)
    model = random_model(convention, rng)
    q = random_q(rng, model.joint_types, 10)
    scale = np.array([1e-2 if u == "mm" else 1e-5 for u in model.error_units])
    delta = rng.normal(size=len(scale)) * scale
    dp, dr = _pose_diff(model.retract(delta).fk(q), model.fk(q))
    pred = model.jacobian(q) @ delta
    lin = np.linalg.norm(pred)
    assert lin > 1e-3
    assert np.linalg.norm(np.concatenate([dp, dr], 1) - pred) < 1e-3 * lin


@pytest.mark.parametrize("convention", ALL)
def test_joint_jacobian_vs_finite_differences(convention):
    rng = np.random.default_rng(21 + ALL.index(convention))
    model = random_model(convention, rng)
    q = random_q(rng, model.joint_types, 8)
    Jq = model.joint_jacobian(q)
    assert Jq.shape == (8, 6, model.n_joints)
    for j, jt in enumerate(model.joint_types):
        h = 1e-3 if jt == "P" else 1e-5
        e = np.zeros(model.n_joints)
        e[j] = h
        dp, dr = _pose_diff(model.fk(q + e), model.fk(q - e))
        fd = np.concatenate([dp, dr], 1) / (2 * h)
        err = np.linalg.norm(Jq[:, :, j] - fd) / max(np.linalg.norm(fd), 1.0)
        assert err < 1e-6, f"{convention}: joint {j + 1} relative error {err:.2e}"
        if jt == "P":  # a prismatic joint does not change the orientation; its column is a unit axis
            assert np.abs(Jq[:, 3:, j]).max() < 1e-12
            np.testing.assert_allclose(np.linalg.norm(Jq[:, :3, j], axis=1), 1.0, atol=1e-12)


# --------------------------------------------------------------------------------------------
# parameter vector, retract
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("convention", ALL)
def test_with_params_round_trip(convention):
    rng = np.random.default_rng(31)
    model = random_model(convention, rng)
    p = model.params
    names = model.param_names
    assert len(p) == len(names) == len(model.param_units) == len(set(names))
    assert names[:6] == tuple(f"base.{s}" for s in ("x", "y", "z", "roll", "pitch", "yaw"))
    assert names[-6:] == tuple(f"tool.{s}" for s in ("x", "y", "z", "roll", "pitch", "yaw"))
    m2 = model.with_params(p)
    assert type(m2) is type(model) and m2.joint_types == model.joint_types
    np.testing.assert_allclose(m2.params, p, rtol=0, atol=1e-12)
    q = random_q(rng, model.joint_types, 30)
    T1, T2 = model.fk(q), m2.fk(q)
    np.testing.assert_allclose(T2[:, :3, 3], T1[:, :3, 3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(T2[:, :3, :3], T1[:, :3, :3], rtol=0, atol=1e-12)
    # changing one parameter changes the model (the vector is actually used)
    p2 = p.copy()
    p2[6] += 1.0
    assert not np.allclose(model.with_params(p2).fk(q), T1)


@pytest.mark.parametrize("convention", ALL)
def test_params_are_immutable(convention):
    model = random_model(convention, np.random.default_rng(2))
    with pytest.raises(ValueError):
        model.base[0, 3] = 5.0


@pytest.mark.parametrize("convention", ALL)
def test_retract_keeps_axes_unit_and_frames_rigid(convention):
    rng = np.random.default_rng(41)
    model = random_model(convention, rng)
    m = model
    for _ in range(5):  # large steps, repeated
        m = m.retract(rng.normal(size=len(model.error_names)) * 0.4)
    mats = [m.base, m.tool] + ([m.M] if convention == "poe" else [])
    for T in mats:
        R = T[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert abs(np.linalg.det(R) - 1.0) < 1e-12
        np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    for axes in ([m.u] if convention == "zrm" else [m.axis] if convention == "poe" else []):
        np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0, atol=1e-12)
        assert not np.allclose(axes, model.u if convention == "zrm" else model.axis)
    if convention == "hayati-mdh":  # the form of each joint is kept: d stays 0 where β is free
        assert m.hayati == model.hayati
        assert np.all(m.d[np.array(m.hayati)] == 0.0) and np.all(m.beta[~np.array(m.hayati)] == 0.0)
    T = m.fk(random_q(rng, m.joint_types, 10))
    np.testing.assert_allclose(T[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2), np.broadcast_to(np.eye(3), (10, 3, 3)),
                               atol=1e-12)
    # zero step is the identity
    z = model.retract(np.zeros(len(model.error_names)))
    np.testing.assert_allclose(z.params, model.params, atol=1e-12)


def test_retract_of_length_coordinates_is_additive():
    rng = np.random.default_rng(8)
    m = random_model("dh", rng)
    delta = np.zeros(len(m.error_names))
    delta[m.error_names.index("d3")] = 2.5
    delta[m.error_names.index("alpha2")] = 0.01
    r = m.retract(delta)
    assert r.d[2] == pytest.approx(m.d[2] + 2.5) and r.alpha[1] == pytest.approx(m.alpha[1] + 0.01)
    z = random_model("zrm", rng)
    delta = np.zeros(len(z.error_names))
    delta[z.error_names.index("b3.y")] = -1.5
    np.testing.assert_allclose(z.retract(delta).b[2], z.b[2] + [0, -1.5, 0], atol=1e-12)


# --------------------------------------------------------------------------------------------
# bad inputs
# --------------------------------------------------------------------------------------------


def test_bad_inputs_raise_value_error_with_a_message():
    z3 = np.zeros(3)
    with pytest.raises(ValueError, match="column 'd' needs 3 values"):
        DHModel(("R",) * 3, theta=z3, d=np.zeros(2), a=z3, alpha=z3)
    with pytest.raises(ValueError, match="non-finite"):
        CraigMDHModel(("R",) * 3, a=z3, alpha=z3, theta=np.array([0, np.nan, 0]), d=z3)
    with pytest.raises(ValueError, match=r"joint 2 is not a unit vector"):
        ZRMModel(("R", "R"), u=np.array([[0, 0, 1.0], [0, 1.1, 0]]), b=np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"shape"):
        ZRMModel(("R", "R"), u=np.array([[0, 0, 1.0], [0, 1, 0]]), b=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="not a unit vector"):
        POEModel(("R",), axis=np.array([[0.0, 0.0, 0.5]]), point=np.zeros((1, 3)))
    with pytest.raises(ValueError, match="shape"):
        POEModel(("R", "R"), axis=np.array([[0.0, 0.0, 1.0]]), point=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="d2 must be 0"):
        HayatiMDHModel(("R",) * 3, theta=z3, d=np.array([0, 5.0, 0]), a=z3, alpha=z3, beta=z3,
                       hayati=(False, True, False))
    with pytest.raises(ValueError, match="beta1 must be 0"):
        HayatiMDHModel(("R",) * 3, theta=z3, d=z3, a=z3, alpha=z3, beta=np.array([0.1, 0, 0]),
                       hayati=(False, False, False))
    with pytest.raises(ValueError, match="prismatic"):
        HayatiMDHModel(("P", "R", "R"), theta=z3, d=z3, a=z3, alpha=z3, beta=z3, hayati=(True, False, False))
    with pytest.raises(ValueError, match="one flag per joint"):
        HayatiMDHModel(("R",) * 3, theta=z3, d=z3, a=z3, alpha=z3, beta=z3, hayati=(False,))
    m = DHModel(("R",) * 3, theta=z3, d=z3, a=np.ones(3), alpha=z3)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        m.fk(np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        m.jacobian(np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match="expected 24 parameters"):
        m.with_params(np.zeros(5))
    with pytest.raises(ValueError, match=f"expected {len(m.error_names)} error coordinates"):
        m.retract(np.zeros(3))
    with pytest.raises(ValueError, match="unknown convention"):
        model_class("urdf")
    with pytest.raises(ValueError, match="joint type"):
        DHModel(("R", "X", "R"), theta=z3, d=z3, a=z3, alpha=z3).fk(np.zeros((1, 3)))


# --------------------------------------------------------------------------------------------
# transforms
# --------------------------------------------------------------------------------------------


def _rand_axis(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-8, 1e-5, 0.3, 2.0, np.pi - 1e-3, np.pi - 1e-6, np.pi - 1e-9])
def test_so3_exp_log_round_trip(angle):
    rng = np.random.default_rng(1)
    w = _rand_axis(rng, 50) * angle
    R = tf.exp_so3(w)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    # angle of R from the trace (independent) agrees
    tr = np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)
    if 1e-3 < angle < np.pi - 1e-3:
        np.testing.assert_allclose(np.arccos(tr), angle, atol=1e-12)
    w2 = tf.log_so3(R)
    np.testing.assert_allclose(w2, w, rtol=0, atol=1e-9 if angle > 3 else 1e-14)
    np.testing.assert_allclose(tf.exp_so3(w2), R, atol=1e-14)


def test_so3_exp_matches_rodrigues_and_log_at_exactly_pi():
    rng = np.random.default_rng(2)
    for u in _rand_axis(rng, 20):
        q = 1.234
        ref = np.array(_rot_axis(u, q))[:3, :3]
        np.testing.assert_allclose(tf.exp_so3(u * q), ref, atol=1e-15)
        R = tf.exp_so3(u * np.pi)
        w = tf.log_so3(R)
        assert np.linalg.norm(w) == pytest.approx(np.pi, abs=1e-9)
        assert abs(abs(w @ u) - np.pi) < 1e-7  # ±u π: both are the same rotation
        np.testing.assert_allclose(tf.exp_so3(w), R, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-4, 1.0, np.pi - 1e-6])
def test_se3_exp_log_round_trip(angle):
    rng = np.random.default_rng(3)
    xi = np.concatenate([rng.uniform(-500, 500, (40, 3)), _rand_axis(rng, 40) * angle], axis=1)
    T = tf.exp_se3(xi)
    xi2 = tf.log_se3(T)
    np.testing.assert_allclose(tf.exp_se3(xi2), T, atol=1e-9)
    if angle < 3:
        np.testing.assert_allclose(xi2, xi, atol=1e-9)
    # exp of a pure rotation twist about a line through p: fixed point p
    if angle > 0.5:
        p = rng.uniform(-100, 100, 3)
        w = _rand_axis(rng, 1)[0] * angle
        T1 = tf.exp_se3(np.r_[-np.cross(w, p), w])
        np.testing.assert_allclose(T1[:3, :3] @ p + T1[:3, 3], p, atol=1e-10)


def test_se3_exp_of_translation_and_inverse_adjoint():
    T = tf.exp_se3(np.array([1.0, 2.0, 3.0, 0, 0, 0]))
    np.testing.assert_allclose(T, tf.transl([1.0, 2.0, 3.0]), atol=0)
    rng = np.random.default_rng(4)
    A = tf.exp_se3(np.r_[rng.normal(size=3) * 100, rng.normal(size=3)])
    np.testing.assert_allclose(tf.inv_T(A) @ A, np.eye(4), atol=1e-12)
    # Ad_A xi is the twist of A exp(xi) A⁻¹
    xi = np.r_[rng.normal(size=3), rng.normal(size=3) * 0.1]
    np.testing.assert_allclose(tf.exp_se3(tf.adjoint(A) @ xi), A @ tf.exp_se3(xi) @ tf.inv_T(A), atol=1e-10)


def test_quaternion_matrix_round_trip():
    rng = np.random.default_rng(5)
    qs = rng.normal(size=(500, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    # include the hard cases: near identity, 180° turns about each axis and diagonals
    special = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1e-9, 1, 0, 0],
                        [0, 1, 1, 0], [0, 1, 1, 1], [1, 1e-9, 0, 0]], float)
    special /= np.linalg.norm(special, axis=1, keepdims=True)
    qs = np.vstack([qs, special])
    R = tf.quat_to_matrix(qs)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    q2 = tf.matrix_to_quat(R)
    assert np.all(q2[:, 0] >= 0)
    sign = np.where(qs[:, :1] < 0, -1.0, 1.0)
    same = np.minimum(np.abs(q2 - qs * sign).max(1), np.abs(q2 + qs * sign).max(1))  # ±q at qw = 0
    assert same.max() < 1e-12
    np.testing.assert_allclose(tf.quat_to_matrix(q2), R, atol=1e-14)
    # matrix of the quaternion agrees with Rodrigues: q = (cos θ/2, sin θ/2 u)
    u, th = _rand_axis(rng, 1)[0], 0.7
    np.testing.assert_allclose(tf.quat_to_matrix(np.r_[np.cos(th / 2), np.sin(th / 2) * u]),
                               np.array(_rot_axis(u, th))[:3, :3], atol=1e-15)


def test_rpy_round_trip_and_convention():
    rng = np.random.default_rng(6)
    rpy = np.column_stack([rng.uniform(-np.pi, np.pi, 300), rng.uniform(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3, 300),
                           rng.uniform(-np.pi, np.pi, 300)])
    R = tf.rpy_to_matrix(rpy)
    np.testing.assert_allclose(tf.matrix_to_rpy(R), rpy, atol=1e-10)
    r, p, y = 0.3, -0.2, 1.1
    ref = np.array(_mul(_mul(_Rz(y), _Ry(p)), _Rx(r)))[:3, :3]
    np.testing.assert_allclose(tf.rpy_to_matrix([r, p, y]), ref, atol=1e-15)
    # at gimbal lock the matrix is still reproduced
    R = tf.rpy_to_matrix([0.4, np.pi / 2, -0.3])
    np.testing.assert_allclose(tf.rpy_to_matrix(tf.matrix_to_rpy(R)), R, atol=1e-8)
    # frames from xyz/rpy
    T = frame_from_xyz_rpy([1, 2, 3], [r, p, y])
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])
    np.testing.assert_allclose(T[:3, :3], ref, atol=1e-15)


def test_perpendicular_basis_is_right_handed_orthonormal():
    rng = np.random.default_rng(7)
    for u in np.vstack([_rand_axis(rng, 50), np.eye(3), -np.eye(3)]):
        w1, w2 = tf.perpendicular_basis(u)
        B = np.column_stack([w1, w2, u])
        np.testing.assert_allclose(B.T @ B, np.eye(3), atol=1e-14)
        assert np.linalg.det(B) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(tf.rotation_aligning_z(u)[:, 2], u, atol=1e-15)


def test_perpendicular_basis_batched_equals_one_by_one():
    rng = np.random.default_rng(8)
    U = np.vstack([_rand_axis(rng, 30), np.eye(3), -np.eye(3)]).reshape(4, 9, 3)
    W1, W2 = tf.perpendicular_basis(U)
    Q = tf.rotation_aligning_z(U)
    for i, j in np.ndindex(4, 9):
        w1, w2 = tf.perpendicular_basis(U[i, j])
        np.testing.assert_array_equal(W1[i, j], w1)
        np.testing.assert_array_equal(W2[i, j], w2)
        np.testing.assert_array_equal(Q[i, j], tf.rotation_aligning_z(U[i, j]))
        np.testing.assert_allclose(w2, np.cross(U[i, j], w1), atol=1e-15)


@pytest.mark.parametrize("joint_types", [JOINT_TYPES, ("R",) * 6, ("P", "R"), ("R",)])
def test_zrm_closed_form_chain_equals_generic_fold(joint_types):
    # ZRM's _compile is a closed form of compile_chain(_factors): same constants, generators and
    # names as the generic fold (the reference), including prismatic joints and after retracts.
    rng = np.random.default_rng(len(joint_types))
    from kincal.kinematics.models import KinematicModel

    for _ in range(5):
        z = random_model("zrm", rng, joint_types)
        z = z.retract(rng.normal(size=len(z.error_names)) * 0.05)
        fast, names = z._compile()
        ref, ref_names = KinematicModel._compile(z)
        assert names == ref_names
        assert fast.joint_types == ref.joint_types
        scale = max(1.0, np.abs(ref.consts).max())
        np.testing.assert_allclose(fast.consts, ref.consts, rtol=0, atol=1e-14 * scale)
        np.testing.assert_allclose(fast.xi, ref.xi, rtol=0, atol=1e-14 * max(1.0, np.abs(ref.xi).max()))
        np.testing.assert_array_equal(fast._joint_xi, ref._joint_xi)


def test_rpy_at_gimbal_lock_is_canonical():
    rng = np.random.default_rng(11)
    for sign in (1.0, -1.0):
        for r, y in rng.uniform(-np.pi, np.pi, (50, 2)):
            R = tf.rpy_to_matrix([r, sign * np.pi / 2, y]) @ tf.exp_so3(rng.normal(size=3) * 1e-16)
            rpy = tf.matrix_to_rpy(R)
            assert rpy[1] == sign * np.pi / 2 and rpy[2] == 0.0
            np.testing.assert_allclose(tf.rpy_to_matrix(rpy), R, atol=1e-14)
    # Ry(90°)·Rx(30°): the whole rotation about x shows as roll
    R = np.array(_mul(_Ry(np.pi / 2), _Rx(np.pi / 6)))[:3, :3]
    np.testing.assert_allclose(tf.matrix_to_rpy(R), [np.pi / 6, np.pi / 2, 0.0], atol=1e-15)
    # batched, mixed with ordinary rotations
    Rs = np.stack([R, tf.rpy_to_matrix([0.1, 0.2, 0.3])])
    np.testing.assert_allclose(tf.matrix_to_rpy(Rs), [[np.pi / 6, np.pi / 2, 0.0], [0.1, 0.2, 0.3]], atol=1e-14)
