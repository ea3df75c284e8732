"""Tests of kincal.kinematics.convert: exact conversion between conventions and the paper's lossy CPA."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from kincal.kinematics.convert import PARALLEL_THRESHOLD_RAD, convert, fk_discrepancy, paper_cpa, to_dh
from kincal.kinematics.models import CONVENTIONS, CraigMDHModel, DHModel, HayatiMDHModel, ZRMModel, frame_from_xyz_rpy
from kincal.kinematics.transforms import exp_so3, rotx
from kincal.robots import builtin_names, load_robot

TARGETS = ("hayati-mdh", "zrm", "poe", "dh", "craig-mdh")
COMPLETE_TARGETS = ("hayati-mdh", "zrm", "poe")
ROBOTS = builtin_names()
N_CONFIGS = 500
POS_TOL, ROT_TOL = 1e-9, 1e-12  # mm, rad


def _length_params(model):
    return np.array([v for _, v, unit in model.table() if unit == "mm"])


def _disc(a, b, robot, seed=0):
    return fk_discrepancy(a, b, n=N_CONFIGS, seed=seed, limits=robot.limits)


def _convert_quietly(model, to, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return convert(model, to, **kw)


def perturbed(robot, rng, angle=5e-3, length=2.0):
    """The robot's arm with random geometry errors (≤ angle rad, ≤ length mm) and random rig frames."""
    z = convert(robot.model, "zrm")
    delta = np.zeros(len(z.error_names))
    for k, (name, unit) in enumerate(zip(z.error_names, z.error_units)):
        if not name.startswith(("base.", "tool.")):
            delta[k] = rng.uniform(-1, 1) * (length if unit == "mm" else angle)
    base = frame_from_xyz_rpy(rng.uniform(-2000, 2000, 3), rng.uniform(-np.pi, np.pi, 3) * [1, 0.45, 1])
    tool = frame_from_xyz_rpy(rng.uniform(-150, 150, 3), rng.uniform(-np.pi, np.pi, 3) * [1, 0.45, 1])
    return z.retract(delta).with_frames(base=base, tool=tool)


# --------------------------------------------------------------------------------------------
# nominal built-in arms, every target
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("to", TARGETS)
@pytest.mark.parametrize("name", ROBOTS)
def test_nominal_conversion_is_exact(name, to):
    robot = load_robot(name)
    out = convert(robot.model, to)
    assert out.convention == to and out.joint_types == robot.model.joint_types
    dp, dr = _disc(robot.model, out, robot)
    assert dp <= POS_TOL and dr <= ROT_TOL, (dp, dr)
    # the same from a different source convention (never the identity short cut)
    src = convert(robot.model, "poe" if to != "poe" else "hayati-mdh")
    out2 = convert(src, to)
    assert out2 is not src
    dp, dr = _disc(robot.model, out2, robot, seed=1)
    assert dp <= POS_TOL and dr <= ROT_TOL, (dp, dr)


def test_fk_discrepancy_detects_a_difference():
    robot = load_robot("staubli-tx60")
    m = robot.model
    b = m.b.copy()
    b[3, 0] += 0.5
    dp, dr = _disc(m, dataclasses.replace(m, b=b), robot)
    assert dp == pytest.approx(0.5, rel=1e-9) and dr == 0.0
    u = m.u.copy()
    u[5] = exp_so3(np.array([1e-3, 0, 0])) @ u[5]
    dp, dr = _disc(m, dataclasses.replace(m, u=u), robot)
    # Rot(u', q) Rot(u, q)ᵀ turns by up to 2·1e-3 rad (at q6 = ±π), never less than 0
    assert 1.9e-3 < dr <= 2e-3 + 1e-12


def test_convert_rejects_unknown_convention():
    with pytest.raises(ValueError, match="unknown convention"):
        convert(load_robot("ur5e").model, "urdf")


# --------------------------------------------------------------------------------------------
# perturbed arms (identified geometry is never exactly nominal)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("to", COMPLETE_TARGETS)
@pytest.mark.parametrize("name", ROBOTS)
def test_perturbed_conversion_is_exact(name, to):
    robot = load_robot(name)
    rng = np.random.default_rng(ROBOTS.index(name) * 7 + COMPLETE_TARGETS.index(to))
    for _ in range(3):
        arm = perturbed(robot, rng)
        assert _disc(arm, convert(robot.model, "zrm"), robot)[0] > 0.1  # it is really perturbed
        src = convert(arm, "poe") if to == "zrm" else arm
        out = convert(src, to)
        dp, dr = _disc(arm, out, robot)
        assert dp <= POS_TOL and dr <= ROT_TOL, (dp, dr)
        assert np.abs(_length_params(out)).max() < 1e4


def test_dh_warns_when_axes_are_nearly_parallel():
    robot = load_robot("staubli-tx60")
    m = robot.model
    u = m.u.copy()
    u[2] = rotx(1e-4) @ u[2]  # J3 1e-4 rad from parallel to J2
    arm = dataclasses.replace(m, u=u)
    with pytest.warns(UserWarning, match=r"axes 2 and 3 are 1\.00e-04 rad from parallel"):
        dh = to_dh(arm)
    assert np.abs(dh.d).max() > 1e6  # d of the common normal: ~290 mm / 1e-4
    with pytest.warns(UserWarning, match="from parallel"):
        convert(arm, "craig-mdh")
    # exactly parallel (nominal) or far from parallel: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        to_dh(m)
        h = convert(arm, "hayati-mdh")
    assert h.hayati[1]


# --------------------------------------------------------------------------------------------
# parallel, nearly parallel and perpendicular consecutive axes
# --------------------------------------------------------------------------------------------


def _tilted(model: ZRMModel, joint: int, axis, angle):
    u = model.u.copy()
    u[joint] = exp_so3(np.asarray(axis, float) / np.linalg.norm(axis) * angle) @ u[joint]
    return dataclasses.replace(model, u=u)


@pytest.mark.parametrize("angle", [0.0, 1e-6, 1e-4, 1e-2, np.pi / 2])
@pytest.mark.parametrize("tilt_axis", [(1, 0, 0), (0, 0, 1), (1, 0, 1)])
@pytest.mark.parametrize("name", ["staubli-tx60", "ur5e"])
def test_hayati_is_exact_and_bounded_near_parallel_axes(name, tilt_axis, angle):
    robot = load_robot(name)
    zrm = convert(robot.model, "zrm")
    # J2 ∥ J3 on both arms (along base ±y); tilt J3 by `angle` about a direction normal to y
    arm = _tilted(zrm, 2, tilt_axis, angle)
    u2, u3 = arm.u[1], arm.u[2]
    assert abs(abs(u2[1]) - 1.0) < 1e-12
    assert np.arccos(min(1.0, abs(u2 @ u3))) == pytest.approx(angle, abs=1e-7)
    for src in (arm, convert(arm, "poe")):
        h = convert(src, "hayati-mdh")
        dp, dr = _disc(arm, h, robot)
        assert dp <= POS_TOL and dr <= ROT_TOL, (dp, dr)
        lengths = np.abs(_length_params(h))
        assert lengths.max() < 1e4, lengths.max()
        ang = np.arccos(min(1.0, abs(u2 @ u3)))
        assert h.hayati[1] == (ang < PARALLEL_THRESHOLD_RAD)
    for to in ("zrm", "poe"):
        out = convert(convert(arm, "hayati-mdh"), to)
        assert _disc(arm, out, robot)[0] <= POS_TOL
        assert np.abs(_length_params(out)).max() < 1e4


def test_hayati_parameters_vary_smoothly_through_parallel():
    """Through exactly parallel J2/J3 the Hayati table changes by O(tilt): no jump, no blow-up.

    The nominal table is the reference that fixes the free sign choices (θ + π, −a).
    """
    robot = load_robot("staubli-tx60")
    zrm = robot.model
    ref = convert(zrm, "hayati-mdh")
    angles = [-1e-2, -1e-4, -1e-6, 0.0, 1e-6, 1e-4, 1e-2]
    for tilt_axis, col in (((1, 0, 0), "beta2"), ((0, 0, 1), "alpha2")):
        P = np.array([convert(_tilted(zrm, 2, tilt_axis, a), "hayati-mdh", reference=ref).params for a in angles])
        names = ref.param_names
        spread = P.max(0) - P.min(0)
        # every parameter moves by at most tilt · arm length: ≤ 1e-2 rad · 1000 mm
        assert spread.max() < 10.0, dict(zip(names, spread))
        np.testing.assert_allclose(P[3], ref.params, atol=1e-9)
        x = P[:, names.index(col)]
        # the tilt shows up in one angle, linearly
        np.testing.assert_allclose(np.abs(x - x[3]), np.abs(angles), rtol=1e-3, atol=1e-12)
        assert np.all(np.diff(x) * np.sign(x[-1] - x[0]) > 0)


# --------------------------------------------------------------------------------------------
# round trips
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("a", "b"), [(a, b) for a in TARGETS for b in TARGETS if a != b])
def test_round_trip_reproduces_fk(a, b):
    robot = load_robot("ur5e")
    A = convert(robot.model, a)
    back = convert(convert(A, b), a)
    assert back.convention == a
    dp, dr = _disc(A, back, robot)
    assert dp <= POS_TOL and dr <= ROT_TOL


@pytest.mark.parametrize("name", ["ur5e", "puma560", "abb-irb1600"])
@pytest.mark.parametrize("via", ["craig-mdh", "hayati-mdh", "poe"])
def test_dh_round_trip_returns_the_same_table(name, via):
    """DH → via → DH with the nominal as reference gives back the nominal table itself."""
    dh = load_robot(name).model
    back = convert(convert(dh, via), "dh", reference=dh)
    for col in ("theta", "alpha"):
        diff = np.angle(np.exp(1j * (getattr(back, col) - getattr(dh, col))))
        np.testing.assert_allclose(diff, 0.0, atol=1e-12)
    np.testing.assert_allclose(back.d, dh.d, atol=1e-9)
    np.testing.assert_allclose(back.a, dh.a, atol=1e-9)
    np.testing.assert_allclose(back.base, dh.base, atol=1e-12)
    np.testing.assert_allclose(back.tool, dh.tool, atol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_zrm_poe_zrm_keeps_the_zrm_parameters(name):
    robot = load_robot(name)
    z = convert(robot.model, "zrm")
    back = convert(convert(z, "poe"), "zrm")
    np.testing.assert_allclose(back.u, z.u, atol=1e-12)
    np.testing.assert_allclose(back.b, z.b, atol=1e-9)
    np.testing.assert_allclose(back.base, z.base, atol=1e-12)
    np.testing.assert_allclose(back.tool, z.tool, atol=1e-12)


def test_perturbed_round_trips():
    robot = load_robot("staubli-tx60")
    rng = np.random.default_rng(99)
    arm = perturbed(robot, rng)
    for a in COMPLETE_TARGETS:
        A = convert(arm, a)
        for b in COMPLETE_TARGETS:
            back = convert(convert(A, b), a)
            dp, dr = _disc(arm, back, robot)
            assert dp <= POS_TOL and dr <= ROT_TOL, (a, b, dp, dr)


# --------------------------------------------------------------------------------------------
# DH ↔ Craig: the index shift
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["ur5e", "puma560", "abb-irb1600"])
def test_dh_to_craig_is_the_index_shift(name):
    robot = load_robot(name)
    dh = robot.model
    assert isinstance(dh, DHModel)
    c = convert(dh, "craig-mdh")
    assert isinstance(c, CraigMDHModel)
    np.testing.assert_array_equal(c.a, np.r_[0.0, dh.a[:-1]])
    np.testing.assert_array_equal(c.alpha, np.r_[0.0, dh.alpha[:-1]])
    np.testing.assert_array_equal(c.theta, dh.theta)
    np.testing.assert_array_equal(c.d, dh.d)
    np.testing.assert_array_equal(c.base, dh.base)
    dp, dr = _disc(dh, c, robot)
    assert dp <= POS_TOL and dr <= ROT_TOL
    back = convert(c, "dh")
    np.testing.assert_allclose(back.a, dh.a, atol=1e-12)
    np.testing.assert_allclose(back.alpha, dh.alpha, atol=1e-12)
    np.testing.assert_allclose(back.tool @ np.eye(4), back.tool)  # rigid, finite
    assert _disc(dh, back, robot)[0] <= POS_TOL


def test_craig_to_dh_is_the_index_shift():
    robot = load_robot("kuka-kr6-r900")
    c = robot.model
    assert isinstance(c, CraigMDHModel)
    dh = convert(c, "dh")
    np.testing.assert_array_equal(dh.a, np.r_[c.a[1:], 0.0])
    np.testing.assert_array_equal(dh.alpha, np.r_[c.alpha[1:], 0.0])
    np.testing.assert_array_equal(dh.theta, c.theta)
    np.testing.assert_array_equal(dh.d, c.d)
    # a_0, α_0 (Craig's first common normal, here α0 = 180°) move into the base frame
    np.testing.assert_allclose(dh.base[:3, :3], rotx(c.alpha[0]), atol=1e-15)
    dp, dr = _disc(c, dh, robot)
    assert dp <= POS_TOL and dr <= ROT_TOL
    c2 = convert(dh, "craig-mdh")
    np.testing.assert_array_equal(c2.a[1:], c.a[1:])
    np.testing.assert_array_equal(c2.alpha[1:], c.alpha[1:])
    assert _disc(c, c2, robot)[0] <= POS_TOL


# --------------------------------------------------------------------------------------------
# the paper's CPA variant
# --------------------------------------------------------------------------------------------


def _q_fit(robot, n, seed):
    return np.random.default_rng(seed).uniform(robot.limits[:, 0], robot.limits[:, 1], (n, robot.n_joints))


def test_paper_cpa_exact_on_nominal_tx60():
    robot = load_robot("staubli-tx60")
    zrm = robot.model
    mdh = paper_cpa(zrm, _q_fit(robot, 60, 1))
    assert isinstance(mdh, CraigMDHModel)
    dp, dr = _disc(zrm, mdh, robot)
    assert dp <= 1e-6 and dr <= 1e-9, (dp, dr)
    # with a base frame the fitted T0 sits behind it
    arm = zrm.with_frames(base=frame_from_xyz_rpy([2500, -300, 100], [0.01, -0.02, 2.0]))
    dp, dr = _disc(arm, paper_cpa(arm, _q_fit(robot, 60, 2)), robot)
    assert dp <= 1e-6 and dr <= 1e-9, (dp, dr)


def test_paper_cpa_not_exact_on_perturbed_tx60():
    robot = load_robot("staubli-tx60")
    rng = np.random.default_rng(5)
    arm = perturbed(robot, rng)
    assert isinstance(arm, ZRMModel)
    mdh = paper_cpa(arm, _q_fit(robot, 60, 3))
    dp, _ = _disc(arm, mdh, robot)
    assert dp > 1e-3, dp
    # while the exact route on the same arm is exact
    assert _disc(arm, convert(arm, "hayati-mdh"), robot)[0] <= POS_TOL
    # and even a small perturbation (0.1 mrad / 0.05 mm) is already lost by CPA
    small = perturbed(robot, rng, angle=1e-4, length=0.05)
    assert _disc(small, paper_cpa(small, _q_fit(robot, 60, 4)), robot)[0] > 1e-3


def test_conventions_registry_is_complete():
    assert set(CONVENTIONS) == set(TARGETS)
    assert isinstance(convert(load_robot("ur5e").model, "hayati-mdh"), HayatiMDHModel)
