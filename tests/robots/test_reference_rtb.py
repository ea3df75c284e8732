"""Forward kinematics against an independent reference: Peter Corke's Robotics Toolbox (RTB).

Three parts:

(a) Stored fixture ``tests/reference/rtb_fk.npz``, made by ``tests/reference/make_rtb_fixtures.py``
    (which uses RTB only, never kincal): RTB's own zoo models ``models.DH.Puma560`` and
    ``models.DH.UR5``, ``fkine`` at 200 seeded random configurations within each zoo model's
    qlim, translations in mm. kincal must reproduce every pose to 1e-9 mm and 1e-12 rad.

    * Puma560: kincal's *built-in* ``puma560`` file is compared as it is (both have identity
      base and tool, so world_T_tool = world_T_flange on both sides). Its kinematic constants are
      RTB's exactly: d1 = 26.45 in = 0.67183 m (the pedestal), d3 = 0.15005 m, d4 = a2 = 0.4318 m,
      a3 = 0.0203 m. Its *joint limits* are not those of the RTB release the fixture was made with:
      see :func:`test_puma560_joint_limits_vs_rtb`, which documents the difference.
    * UR5: RTB's zoo has no UR5e, only the CB-series UR5 (d1 = 89.459 mm, a2 = -425 mm,
      a3 = -392.25 mm, d4 = 109.15 mm, d5 = 94.65 mm, d6 = 82.3 mm), a different arm from
      kincal's built-in ``ur5e`` (d1 = 162.5 mm, ...). So the UR5 check builds a kincal
      ``DHModel`` from the DH table stored in the fixture and compares that; kincal's ``ur5e``
      file is only checked for having the same DH structure (theta, alpha, signs of a and d).
    * No zoo model matches kincal's TX60, IRB 1600 or KR 6 R900.

(b) A live comparison on fresh random configurations (including angles beyond ±π), run only
    when ``roboticstoolbox`` is importable.

(c) Hand checks of the seed paper's TX60 (Qiao et al. 2021, Table 1, ZRM) at configurations
    whose flange pose follows from the geometry alone.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from kincal.kinematics.models import DHModel
from kincal.robots import load_robot
from tests.paths import REFERENCE

FIXTURE = REFERENCE / "rtb_fk.npz"
POS_TOL = 1e-9  # mm
ROT_TOL = 1e-12  # rad
DEG = np.pi / 180.0


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def rotation_error(R1: np.ndarray, R2: np.ndarray) -> np.ndarray:
    """Angle (rad) of the relative rotation R1ᵀR2, batched; accurate for small angles."""
    E = np.swapaxes(R1, -1, -2) @ R2
    w = np.stack([E[..., 2, 1] - E[..., 1, 2], E[..., 0, 2] - E[..., 2, 0], E[..., 1, 0] - E[..., 0, 1]], -1)
    s = np.linalg.norm(w, axis=-1) / 2.0
    c = (np.trace(E, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arctan2(s, c)


def assert_poses_close(T: np.ndarray, T_ref: np.ndarray, what: str) -> None:
    assert T.shape == T_ref.shape, what
    dp = np.linalg.norm(T[:, :3, 3] - T_ref[:, :3, 3], axis=1)
    dr = rotation_error(T[:, :3, :3], T_ref[:, :3, :3])
    assert dp.max() <= POS_TOL, f"{what}: position differs by up to {dp.max():.3g} mm (sample {dp.argmax()})"
    assert dr.max() <= ROT_TOL, f"{what}: orientation differs by up to {dr.max():.3g} rad (sample {dr.argmax()})"
    # the bottom row must be exactly (0, 0, 0, 1) on both sides
    np.testing.assert_array_equal(T[:, 3], np.broadcast_to([0, 0, 0, 1.0], T[:, 3].shape))
    np.testing.assert_array_equal(T_ref[:, 3], T[:, 3])


def dh_from_table(tab: dict) -> DHModel:
    """A kincal standard-DH model from an RTB DH table (mm, rad; RTB's offset folded into theta)."""
    n = len(tab["d"])
    return DHModel(("R",) * n, tab["base"], tab["tool"], theta=np.asarray(tab["theta"]) + np.asarray(tab["offset"]),
                   d=tab["d"], a=tab["a"], alpha=tab["alpha"])


@pytest.fixture(scope="module")
def fixture():
    z = np.load(FIXTURE, allow_pickle=False)
    meta = json.loads(str(z["meta"]))
    robots = {}
    for name in meta["robots"]:
        robots[name] = {k.split(".", 1)[1]: z[k] for k in z.files if k.startswith(name + ".")}
    return meta, robots


# --------------------------------------------------------------------------------------------
# (a) stored fixture
# --------------------------------------------------------------------------------------------


def test_fixture_is_what_the_generator_documents(fixture):
    meta, robots = fixture
    assert set(robots) == {"Puma560", "UR5"}
    assert meta["roboticstoolbox-python"]
    for name, tab in robots.items():
        m = meta["robots"][name]
        assert m["mdh"] is False, f"{name}: RTB model is not standard DH"
        N, n = tab["q"].shape
        assert (N, n) == (m["N"], m["n"]) == (200, 6)
        assert tab["T"].shape == (N, 4, 4)
        # q was drawn within the zoo model's qlim
        assert np.all(tab["q"] >= tab["qlim"][0]) and np.all(tab["q"] <= tab["qlim"][1])
        np.testing.assert_array_equal(tab["base"], np.eye(4))
        np.testing.assert_array_equal(tab["tool"], np.eye(4))
    assert FIXTURE.stat().st_size < 1_000_000


def test_puma560_dh_table_is_rtbs(fixture):
    """kincal's built-in puma560 has RTB's DH constants (mm), zero offsets, identity base/tool."""
    _, robots = fixture
    tab = robots["Puma560"]
    m = load_robot("puma560").model
    assert m.convention == "dh" and m.joint_types == ("R",) * 6
    np.testing.assert_allclose(m.d, tab["d"], rtol=0, atol=POS_TOL)
    np.testing.assert_allclose(m.a, tab["a"], rtol=0, atol=POS_TOL)
    np.testing.assert_allclose(m.alpha, tab["alpha"], rtol=0, atol=ROT_TOL)
    np.testing.assert_allclose(m.theta, tab["theta"] + tab["offset"], rtol=0, atol=ROT_TOL)
    # The pedestal: RTB's d1 = 26.45 in (mounting surface to shoulder axis) = 671.83 mm.
    assert tab["d"][0] == pytest.approx(26.45 * 25.4, abs=1e-9)
    assert m.d[0] == pytest.approx(671.83, abs=1e-9)
    np.testing.assert_array_equal(m.base, np.eye(4))
    np.testing.assert_array_equal(m.tool, np.eye(4))


def test_puma560_fk_matches_rtb(fixture):
    """The built-in file as it is, against RTB's Puma560.fkine (no base/tool on either side).

    The fixture's q lie within RTB's qlim, which for J2–J4 reach outside kincal's limits for
    this file (see test_puma560_joint_limits_vs_rtb); forward kinematics does not care.
    """
    _, robots = fixture
    tab = robots["Puma560"]
    T = load_robot("puma560").model.fk(tab["q"])
    assert_poses_close(T, tab["T"], "kincal puma560 vs RTB Puma560")


# RTB's Puma560 qlim (deg) in two releases: 1.1.1 (the one kincal's file cites) and 1.5.0
# (the one the fixture was generated with, which went back to the limits that 1.1.1 had in
# comments: J2 [-45, 225], J3 [-225, 45], J4 [-110, 170]).
PUMA_QLIM_RTB_1_1 = np.array([[-160, 160], [-110, 110], [-135, 135], [-266, 266], [-100, 100], [-266, 266]])
PUMA_QLIM_RTB_1_5 = np.array([[-160, 160], [-45, 225], [-225, 45], [-110, 170], [-100, 100], [-266, 266]])


def test_puma560_joint_limits_vs_rtb(fixture):
    """Documents a known difference, it does not hide it.

    kincal's puma560 limits are RTB 1.1.1's (±110, ±135, ±266 deg for J2–J4). The RTB release
    that made the fixture may use the other set (J2 [-45, 225], J3 [-225, 45], J4 [-110, 170]);
    J1, J5, J6 agree in both. Either table is accepted on each side, anything else fails.
    """
    meta, robots = fixture
    kin = np.rad2deg(load_robot("puma560").limits)
    rtb_q = np.rad2deg(robots["Puma560"]["qlim"].T)
    known = (PUMA_QLIM_RTB_1_1, PUMA_QLIM_RTB_1_5)
    assert any(np.allclose(kin, k, atol=1e-9) for k in known), f"kincal puma560 limits changed: {kin.tolist()}"
    assert any(np.allclose(rtb_q, k, atol=1e-9) for k in known), (
        f"RTB {meta['roboticstoolbox-python']} Puma560 qlim is new: {rtb_q.tolist()}")
    np.testing.assert_allclose(kin[[0, 4, 5]], rtb_q[[0, 4, 5]], atol=1e-9)


def test_ur5_table_in_kincal_dh_matches_rtb(fixture):
    """RTB has UR5, not UR5e: a kincal DHModel built from RTB's UR5 table vs RTB's UR5.fkine."""
    _, robots = fixture
    tab = robots["UR5"]
    assert tab["d"][0] == pytest.approx(89.459, abs=1e-9)  # a UR5 (CB3), not a UR5e (162.5 mm)
    T = dh_from_table(tab).fk(tab["q"])
    assert_poses_close(T, tab["T"], "kincal DHModel(RTB UR5 table) vs RTB UR5")


def test_kincal_ur5e_has_the_ur_dh_structure(fixture):
    """kincal's ur5e is another arm than RTB's UR5, but the same DH layout and sign conventions."""
    _, robots = fixture
    tab = robots["UR5"]
    m = load_robot("ur5e").model
    np.testing.assert_allclose(m.alpha, tab["alpha"], atol=ROT_TOL)
    np.testing.assert_allclose(m.theta, tab["theta"] + tab["offset"], atol=ROT_TOL)
    np.testing.assert_array_equal(np.sign(m.a), np.sign(tab["a"]))
    np.testing.assert_array_equal(np.sign(m.d), np.sign(tab["d"]))


# --------------------------------------------------------------------------------------------
# (b) live comparison when RTB is importable
# --------------------------------------------------------------------------------------------


def _frame_mm(X) -> np.ndarray:
    A = np.array(X.A, dtype=float)
    A[:3, 3] *= 1000.0
    return A


def _rtb_table(robot) -> dict:
    return {
        "theta": np.array([float(L.theta) for L in robot.links]),
        "offset": np.array([float(L.offset) for L in robot.links]),
        "d": np.array([float(L.d) for L in robot.links]) * 1000.0,
        "a": np.array([float(L.a) for L in robot.links]) * 1000.0,
        "alpha": np.array([float(L.alpha) for L in robot.links]),
        "base": _frame_mm(robot.base),
        "tool": _frame_mm(robot.tool),
    }


def _rtb_fk_mm(robot, q) -> np.ndarray:
    T = np.array([np.asarray(X, dtype=float) for X in robot.fkine(q).A]).reshape(len(q), 4, 4)
    T[:, :3, 3] *= 1000.0
    return T


@pytest.mark.parametrize("cls_name", ["Puma560", "UR5"])
def test_live_rtb(cls_name):
    rtb = pytest.importorskip("roboticstoolbox")
    robot = getattr(rtb.models.DH, cls_name)()
    rng = np.random.default_rng()  # fresh configurations each run
    q = np.vstack([rng.uniform(-np.pi, np.pi, size=(300, 6)), rng.uniform(-2 * np.pi, 2 * np.pi, size=(100, 6))])
    if cls_name == "Puma560":
        model, what = load_robot("puma560").model, "kincal puma560 vs live RTB Puma560"
    else:
        model, what = dh_from_table(_rtb_table(robot)), "kincal DHModel(live RTB UR5 table) vs live RTB UR5"
    try:
        assert_poses_close(model.fk(q), _rtb_fk_mm(robot, q), what)
    except AssertionError as e:  # pragma: no cover - show the failing configurations
        raise AssertionError(f"{e}\nq = {q.tolist()}") from None


def test_live_rtb_fixture_still_reproducible(fixture):
    """The installed RTB still gives the stored poses (else the fixture should be regenerated)."""
    rtb = pytest.importorskip("roboticstoolbox")
    _, robots = fixture
    for name, tab in robots.items():
        robot = getattr(rtb.models.DH, name)()
        assert_poses_close(_rtb_fk_mm(robot, tab["q"]), tab["T"], f"installed RTB {name} vs fixture")


# --------------------------------------------------------------------------------------------
# (c) TX60 hand checks (seed paper, Table 1, ZRM)
# --------------------------------------------------------------------------------------------
#
# Geometry at q = 0 (base frame at the robot's foot, mm): axes u1..u6 = z, y, y, z, y, z;
# joint points p1 = p2 = (0, 0, 375) (shoulder), p3 = p2 + (0, 20, 290) = (0, 20, 665) (elbow),
# p4 = p5 = p6 = p3 + (0, 0, 310) = (0, 20, 975) (wrist centre), flange = p6 + (0, 0, 70)
# = (0, 20, 1045); the flange axes are parallel to the base's at q = 0.
# A joint rotation by q about axis u through point p maps x ↦ p + Rot(u, q)(x − p), with
# Ry(90°): (x, y, z) ↦ (z, y, −x) and Rz(90°): (x, y, z) ↦ (−y, x, z).

I3 = np.eye(3)
RY90 = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0.0]])
RZ90 = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])

TX60_CASES = [
    # (q in deg, flange position mm, flange orientation, reasoning)
    ((0, 0, 0, 0, 0, 0), (0, 20, 1045), I3, "zero: arm vertical, 375 + 290 + 310 + 70 = 1045, 20 mm J3 offset"),
    ((0, 90, 0, 0, 0, 0), (670, 20, 375), RY90,
     "J2 90°: the whole arm (0, 20, 670) above the shoulder swings to +x: shoulder + (670, 20, 0)"),
    ((90, 0, 0, 0, 0, 0), (-20, 0, 1045), RZ90, "J1 90°: (x, y) → (−y, x) about the vertical base axis"),
    ((0, 0, 90, 0, 0, 0), (380, 20, 665), RY90,
     "J3 90°: forearm + flange (0, 0, 310 + 70) about the elbow (0, 20, 665) → elbow + (380, 0, 0)"),
    ((0, 90, -90, 0, 0, 0), (290, 20, 755), I3,
     "J2 90°, J3 −90°: upper arm horizontal, elbow at (290, 20, 375); forearm back to vertical: +380 in z"),
    ((0, 0, 0, 0, 90, 0), (70, 20, 975), RY90, "J5 90°: flange (0, 0, 70) about the wrist centre → (70, 0, 0)"),
    ((0, 0, 0, 90, 90, 0), (0, 90, 975), RZ90 @ RY90,
     "J4 90°, J5 90°: the wrist offset (70, 0, 0) after J5, turned by J4 about z → (0, 70, 0)"),
    ((0, 0, 0, 0, 0, 90), (0, 20, 1045), RZ90, "J6 90°: flange spins about its own axis, position unchanged"),
    ((90, 90, 0, 0, 0, 0), (-20, 670, 375), RZ90 @ RY90, "J1 90° applied to the J2 90° pose (670, 20, 375)"),
]


@pytest.mark.parametrize("q_deg, p, R, why", TX60_CASES, ids=[str(c[0]) for c in TX60_CASES])
def test_tx60_hand_checks(q_deg, p, R, why):
    robot = load_robot("staubli-tx60")
    assert robot.model.convention == "zrm"
    T = robot.model.fk(np.array(q_deg, dtype=float)[None] * DEG)[0]
    np.testing.assert_allclose(T[:3, 3], p, rtol=0, atol=POS_TOL, err_msg=why)
    np.testing.assert_allclose(T[:3, :3], R, rtol=0, atol=ROT_TOL, err_msg=why)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1.0])


def test_tx60_within_paper_table1():
    """The ZRM columns themselves (Table 1): u = z, y, y, z, y, z; b3, b4, b7 as in the paper."""
    m = load_robot("staubli-tx60").model
    np.testing.assert_array_equal(m.u, [[0, 0, 1], [0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 1, 0], [0, 0, 1]])
    np.testing.assert_array_equal(m.b[[2, 3, 6]], [[0, 20, 290], [0, 0, 310], [0, 0, 70]])
    np.testing.assert_array_equal(m.b[[1, 4, 5]], np.zeros((3, 3)))
