"""Tests of kincal.calibration.identify and kincal.calibration.calibrate: identifiability counts and parameter recovery.

The simulation here is written in the test (not kincal.sim.simulate): a perturbed TX60 seen by a
tracker 2–4 m away at an arbitrary yaw, a target ~100 mm off the flange, Gaussian noise.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pytest

from kincal.calibration.calibrate import METHODS, calibrate
from kincal.calibration.identify import (
    Weights,
    analyze,
    error_statistics,
    levenberg_marquardt,
    register_rig,
    residuals,
)
from kincal.errors import KincalInputError
from kincal.kinematics.convert import convert
from kincal.kinematics.models import frame_from_xyz_rpy
from kincal.kinematics.transforms import exp_so3, log_so3, matrix_to_quat
from kincal.measurements import Measurements
from kincal.robots import builtin_names, load_robot

ROBOTS = builtin_names()
TOOL_OFFSET = frame_from_xyz_rpy([40, 30, 100], [0.1, 0.05, 0])
ON_AXIS_TOOL = frame_from_xyz_rpy([0, 0, 100], [0, 0, 0])  # target on the flange (J6) axis
TRACKER = frame_from_xyz_rpy([2500, 300, -200], [0.01, 0.02, 1.0])
SIGMA_P, SIGMA_R = 0.01, 1e-4


def _quiet_convert(model, to, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # to_dh warns for nearly parallel axes
        return convert(model, to, **kw)


def _poses(model, q, *, orientation=True, rng=None, sigma_p=SIGMA_P, sigma_r=SIGMA_R, rows=None):
    """Measurements of ``model`` at ``q``; Gaussian noise if ``rng`` is given."""
    T = model.fk(q)
    p, R = T[:, :3, 3].copy(), T[:, :3, :3]
    if rng is not None:
        p += rng.normal(size=p.shape) * sigma_p
        R = exp_so3(rng.normal(size=(len(q), 3)) * sigma_r) @ R
    n = len(q)
    return Measurements(q=q, position=p, quaternion=matrix_to_quat(R) if orientation else None,
                        sigma_p=np.full(n, sigma_p), sigma_r=np.full(n, sigma_r) if orientation else None,
                        rows=rows)


def _random_q(robot, n, rng, shrink=1.0):
    lim = robot.limits * shrink
    return rng.uniform(lim[:, 0], lim[:, 1], (n, robot.n_joints))


def _parallel_pairs(model) -> int:
    _, u = model.joint_axes()
    return int(sum(abs(abs(u[i] @ u[i + 1]) - 1.0) < 1e-9 for i in range(len(u) - 1)))


def _rig_model(robot, convention, tool=TOOL_OFFSET):
    m = _quiet_convert(robot.model, convention)
    return m.with_frames(base=TRACKER @ m.base, tool=m.tool @ tool)


# --------------------------------------------------------------------------------------------
# identifiability counts
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("convention", ["zrm", "hayati-mdh", "poe"])
@pytest.mark.parametrize("name", ROBOTS)
def test_complete_models_have_full_rank(name, convention):
    """N = 4R + 2P + 6 (full pose) and N − 3 (positions only) — the complete-model count."""
    robot = load_robot(name)
    rng = np.random.default_rng(ROBOTS.index(name))
    q = _random_q(robot, 60, rng)
    m = _rig_model(robot, convention)
    nR, nP = m.joint_types.count("R"), m.joint_types.count("P")
    N = 4 * nR + 2 * nP + 6
    assert N == {"franka-panda": 34, "staubli-tx60-track": 32, "adept-cobra600": 20}.get(name, 30)
    if (name, convention) == ("adept-cobra600", "hayati-mdh"):
        # no β for the prismatic quill, parallel to J4: one coordinate short (see the DH test below)
        N_expected, N_pos = N - 1, N - 4
    else:
        N_expected, N_pos = N, N - 3
    full = analyze(m, _poses(m, q))
    pos = analyze(m, _poses(m, q, orientation=False), error_model="position")
    assert full.rank == N_expected and len(full.kept) == N_expected
    assert pos.rank == N_pos and len(pos.kept) == N_pos
    for a in (full, pos):
        assert set(a.kept) | set(a.redundant) == set(m.error_names)
        assert not set(a.kept) & set(a.redundant)
        assert np.isfinite(a.condition) and a.condition >= 1.0
        assert a.singular_values.shape == (len(a.kept),)
    # without orientation the target's rotation in the flange is invisible
    assert {"tool.rx", "tool.ry", "tool.rz"} <= set(pos.redundant)
    assert {"tool.rx", "tool.ry", "tool.rz"} <= set(full.kept)
    # the paper's 12-row residuals carry the same information as the 6-row ones
    assert analyze(m, _poses(m, q), error_model="paper12").rank == N_expected


@pytest.mark.parametrize("convention", ["zrm", "hayati-mdh", "poe"])
def test_target_on_flange_axis_hides_joint_6_from_positions(convention):
    """A target on the J6 axis does not move when J6 turns: J6's axis line drops out of the
    position-only Jacobian (its direction and offset, 2 coordinates), full pose still sees it."""
    robot = load_robot("staubli-tx60")
    rng = np.random.default_rng(7)
    q = _random_q(robot, 60, rng)
    m = _rig_model(robot, convention, tool=ON_AXIS_TOOL)
    pos = analyze(m, _poses(m, q, orientation=False), error_model="position")
    full = analyze(m, _poses(m, q))
    assert pos.rank < 27
    assert pos.rank == 25
    assert full.rank == 30
    off = _rig_model(robot, convention)
    assert analyze(off, _poses(off, q, orientation=False), error_model="position").rank == 27


@pytest.mark.parametrize("convention", ["dh", "craig-mdh"])
@pytest.mark.parametrize("name", ROBOTS)
def test_dh_family_is_incomplete_for_parallel_axes(name, convention):
    """Standard and Craig DH report 30 minus the number of parallel consecutive axis pairs.

    DH is not a complete model for parallel axes: the common normal of two parallel lines is not
    unique, so DH fixes d = 0 there, and no DH parameter can tilt axis i+1 about the normal
    (the β rotation of Hayati's form). Of the two errors a small tilt of a parallel axis
    introduces, DH can express only one; each parallel pair loses one identifiable coordinate.
    TX60 (J2 ∥ J3), IRB 1600, KR 6, Puma 560, TX60 on its track: one pair; UR5e (J2 ∥ J3 ∥ J4):
    two; Panda: none (DH is complete for it); Cobra 600 SCARA (J1 ∥ J2 ∥ quill J3 ∥ J4): three.
    """
    robot = load_robot(name)
    k = _parallel_pairs(robot.model)
    assert k == {"ur5e": 2, "franka-panda": 0, "adept-cobra600": 3}.get(name, 1)
    rng = np.random.default_rng(100 + ROBOTS.index(name))
    q = _random_q(robot, 60, rng)
    m = _rig_model(robot, convention)
    N = 4 * m.joint_types.count("R") + 2 * m.joint_types.count("P") + 6
    assert analyze(m, _poses(m, q)).rank == N - k
    assert analyze(m, _poses(m, q, orientation=False), error_model="position").rank == N - 3 - k


def test_analyze_respects_the_free_set_and_priority():
    robot = load_robot("staubli-tx60")
    rng = np.random.default_rng(3)
    m = _rig_model(robot, "zrm")
    meas = _poses(m, _random_q(robot, 40, rng))
    a = analyze(m, meas)
    # rig frames come first in the priority order, so they are never the redundant ones
    assert all(n in a.kept for n in m.error_names if n.startswith(("base.", "tool.")))
    assert a.names[:12] == tuple(n for n in m.error_names if n.startswith(("base.", "tool.")))
    assert {"b1.x", "b1.y", "b1.z"} <= set(a.redundant)  # absorbed by the tracker frame
    # a free set restricts the analysis: the rig frames alone are 12 independent coordinates
    rig = {n for n in m.error_names if n.startswith(("base.", "tool."))}
    b = analyze(m, meas, free=rig)
    assert b.rank == 12 and set(b.kept) == rig
    assert b.redundant == () and set(b.names) == rig  # coordinates outside the free set are not analysed
    # fixing coordinates never raises the rank, and fixed ones are never kept
    fixed = {"b4.z", "u3.w1", "u6.w2", "b7.y"}
    c = analyze(m, meas, free=set(m.error_names) - fixed)
    assert not fixed & set(c.kept) and c.rank <= a.rank
    assert a.summary().startswith(f"{len(m.error_names)} error coordinates, rank 30")


# --------------------------------------------------------------------------------------------
# recovery of a perturbed TX60
# --------------------------------------------------------------------------------------------


@dataclass
class Sim:
    robot: object
    truth: object  # ZRM: base = tracker_T_base, tool = flange_T_target
    meas: Measurements
    val: Measurements  # noise-free held-out poses


@pytest.fixture(scope="module")
def sim() -> Sim:
    rng = np.random.default_rng(2024)
    robot = load_robot("staubli-tx60")
    z = robot.model
    delta = np.zeros(len(z.error_names))
    for k, (n, u) in enumerate(zip(z.error_names, z.error_units)):
        if not n.startswith(("base.", "tool.")):
            delta[k] = rng.normal() * (0.15 if u == "mm" else 5e-4)
    dist, bearing = rng.uniform(2000, 4000), rng.uniform(-np.pi, np.pi)
    tracker = frame_from_xyz_rpy([dist * np.cos(bearing), dist * np.sin(bearing), rng.uniform(-300, 300)],
                                 [rng.normal() * 0.02, rng.normal() * 0.02, rng.uniform(-np.pi, np.pi)])
    target = frame_from_xyz_rpy([30.0, -20.0, 100.0], [0.2, -0.1, 0.5])
    truth = z.retract(delta).with_frames(base=tracker, tool=target)
    meas = _poses(truth, _random_q(robot, 50, rng, 0.85), rng=rng, rows=np.arange(50) + 3)
    val = _poses(truth, _random_q(robot, 200, rng, 0.85))
    return Sim(robot, truth, meas, val)


def _truth_in(sim, convention):
    if convention == "hayati-mdh":  # same Hayati/DH form per joint as the calibration uses
        return convert(sim.truth, "hayati-mdh", reference=convert(sim.robot.model, "hayati-mdh"))
    return convert(sim.truth, convention)


@pytest.fixture(scope="module")
def results(sim):
    out = {}
    for method in ("zrm", "hayati-mdh", "zrm-mdh", "poe", "paper-zrm", "paper-mdh", "paper-zrm-mdh"):
        out[method] = calibrate(sim.robot, sim.meas, method, validation=sim.val)
    return out


def test_simulation_is_sane(sim):
    # the perturbation matters (the nominal arm with the best rig frames is off by ~0.1–1 mm) ...
    nominal = register_rig(sim.robot.model, sim.meas)
    assert error_statistics(nominal, sim.val)["pos_rms"] > 0.1
    # ... the data are consistent with the truth at the noise level ...
    r = residuals(sim.truth, sim.meas, Weights.from_measurements(sim.meas))
    assert 0.7 < np.sqrt(np.mean(r * r)) < 1.3
    # ... and the held-out poses are noise-free
    assert error_statistics(sim.truth, sim.val)["pos_max"] < 1e-9
    assert METHODS[:4] == ("zrm", "hayati-mdh", "zrm-mdh", "poe")


def test_register_rig_finds_the_tracker_from_any_placement(sim):
    reg = register_rig(sim.robot.model, sim.meas)
    # nominal geometry: the registration is within the geometry error (mm, mrad), not metres
    assert np.linalg.norm(reg.base[:3, 3] - sim.truth.base[:3, 3]) < 5.0
    assert np.linalg.norm(log_so3(reg.base[:3, :3] @ sim.truth.base[:3, :3].T)) < 5e-3
    assert np.linalg.norm(reg.tool[:3, 3] - sim.truth.tool[:3, 3]) < 5.0
    assert np.linalg.norm(log_so3(reg.tool[:3, :3] @ sim.truth.tool[:3, :3].T)) < 5e-3


@pytest.mark.parametrize("method", ["zrm", "hayati-mdh", "zrm-mdh", "poe"])
def test_complete_methods_reach_the_noise_floor(sim, results, method):
    res = results[method]
    assert res.fit.converged, res.fit.message
    assert res.analysis.rank == 30 and len(res.fit.free) == 30
    after = res.validation["after"]
    before = res.validation["before"]
    assert before["pos_rms"] > 0.1
    # the noise floor: LM started at the true parameters, same convention, same free set
    conv = res.identified_model.convention
    start = _truth_in(sim, conv)
    assert start.error_names == res.identified_model.error_names
    floor_fit = levenberg_marquardt(start, sim.meas, res.fit.free)
    floor = error_statistics(floor_fit.model, sim.val)
    assert floor["pos_rms"] < 0.02  # noise σ_p = 0.01 mm on 50 poses
    assert after["pos_rms"] <= 1.2 * floor["pos_rms"], (after["pos_rms"], floor["pos_rms"])
    assert after["rot_rms"] <= 1.2 * floor["rot_rms"], (after["rot_rms"], floor["rot_rms"])
    assert after["pos_rms"] < before["pos_rms"] / 20
    # the calibrated model is the predicting model: check it directly on the held-out poses
    direct = error_statistics(res.model, sim.val)
    assert direct["pos_rms"] == pytest.approx(after["pos_rms"], rel=1e-9)
    # the controller model is the same chain with the tracker frame removed
    T_robot = res.robot_model.fk(sim.val.q)
    np.testing.assert_allclose(res.tracker_T_base @ T_robot, res.model.fk(sim.val.q), atol=1e-9)
    R = res.tracker_T_base[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_zrm_mdh_equals_zrm(results):
    z, zm = results["zrm"], results["zrm-mdh"]
    assert zm.model.convention == "hayati-mdh" and zm.identified_model.convention == "zrm"
    assert zm.conversion_discrepancy[0] < 1e-9
    ez = np.array(z.validation["after"]["pos_norm"])
    em = np.array(zm.validation["after"]["pos_norm"])
    assert np.abs(ez - em).max() < 1e-3  # 1 µm, pose by pose
    assert abs(z.validation["after"]["pos_rms"] - zm.validation["after"]["pos_rms"]) < 1e-3


@pytest.mark.parametrize("paper", ["paper-zrm", "paper-mdh", "paper-zrm-mdh"])
def test_paper_variants_do_worse(results, paper):
    best = max(results[m].validation["after"]["pos_rms"] for m in ("zrm", "hayati-mdh", "zrm-mdh", "poe"))
    p = results[paper].validation["after"]
    assert p["pos_rms"] > 2 * best, (p["pos_rms"], best)
    # but they still improve on the uncalibrated arm
    assert p["pos_rms"] < results[paper].validation["before"]["pos_rms"]
    assert results[paper].analysis.rank < 30  # rig frames frozen: fewer coordinates


def test_position_only_calibration(sim):
    pm = Measurements(q=sim.meas.q, position=sim.meas.position, sigma_p=sim.meas.sigma_p)
    val = Measurements(q=sim.val.q, position=sim.val.position)
    res = calibrate(sim.robot, pm, "zrm", validation=val)
    assert res.options["error_model"] == "position"
    assert res.analysis.rank == 27
    assert res.fit.converged
    after, before = res.validation["after"], res.validation["before"]
    assert "rot_rms" not in after
    floor = levenberg_marquardt(convert(sim.truth, "zrm"), pm, res.fit.free, error_model="position").model
    floor_rms = error_statistics(floor, val)["pos_rms"]
    assert after["pos_rms"] <= 1.2 * floor_rms
    assert after["pos_rms"] < before["pos_rms"] / 20
    # and the result is not sensitive to the error model's name being explicit
    res2 = calibrate(sim.robot, pm, "hayati-mdh", error_model="position", validation=val)
    assert res2.validation["after"]["pos_rms"] == pytest.approx(after["pos_rms"], rel=0.05)


def test_noise_free_data_recover_the_truth_exactly(sim):
    q = _random_q(sim.robot, 40, np.random.default_rng(4), 0.85)
    res = calibrate(sim.robot, _poses(sim.truth, q), "zrm", validation=sim.val)
    assert res.validation["after"]["pos_max"] < 1e-6
    assert res.validation["after"]["rot_max"] < 1e-9


def test_too_few_poses_raise(sim):
    with pytest.raises(KincalInputError, match="equations for"):
        calibrate(sim.robot, sim.meas.subset(range(3)), "zrm")
    with pytest.raises(KincalInputError, match="equations for"):
        calibrate(sim.robot, Measurements(q=sim.meas.q[:3], position=sim.meas.position[:3]), "zrm")


def test_too_few_position_poses_raise(sim):
    """4 position-only poses: 12 equations, rank 12 — exactly determined, so calibrate must refuse."""
    few = Measurements(q=sim.meas.q[:4], position=sim.meas.position[:4])
    with pytest.raises(KincalInputError, match="equations for"):
        calibrate(sim.robot, few, "zrm")


@pytest.mark.parametrize(("n", "orientation"), [(6, True), (10, False)])
def test_analyze_keeps_as_many_coordinates_as_the_rank(sim, n, orientation):
    """6 full poses (36 rows) or 10 positions (30 rows) determine all 30 / 27 coordinates of the
    complete ZRM; the QR selection must keep as many coordinates as the SVD rank."""
    m = sim.truth
    meas = _poses(m, sim.val.q[:n], orientation=orientation)
    a = analyze(m, meas, error_model="pose" if orientation else "position")
    assert a.rank == (30 if orientation else 27)
    assert len(a.kept) == a.rank


def test_identical_poses_raise(sim):
    n = 30
    same = Measurements(q=np.tile(sim.meas.q[0], (n, 1)), position=np.tile(sim.meas.position[0], (n, 1)),
                        quaternion=np.tile(sim.meas.quaternion[0], (n, 1)))
    with pytest.raises(KincalInputError, match="nearly identical"):
        calibrate(sim.robot, same, "zrm")


def test_bad_calibration_inputs_raise(sim):
    with pytest.raises(KincalInputError, match="unknown method"):
        calibrate(sim.robot, sim.meas, "magic")
    with pytest.raises(KincalInputError, match="joint columns"):
        calibrate(sim.robot, Measurements(q=sim.meas.q[:, :5], position=sim.meas.position), "zrm")
    with pytest.raises(KincalInputError, match="cannot fix"):
        calibrate(sim.robot, sim.meas, "zrm", fixed={"d3"})
    with pytest.raises(KincalInputError, match="orientation"):
        calibrate(sim.robot, Measurements(q=sim.meas.q, position=sim.meas.position), "zrm", error_model="pose")


@pytest.mark.parametrize("loss", ["huber", "soft_l1", "cauchy"])
def test_robust_loss_flags_an_outlier_by_row(sim, loss):
    pos = np.array(sim.meas.position)
    k = 17
    v = np.random.default_rng(1).normal(size=3)
    pos[k] += 2.0 * v / np.linalg.norm(v)  # a 2 mm blunder
    m = Measurements(q=sim.meas.q, position=pos, quaternion=sim.meas.quaternion, sigma_p=sim.meas.sigma_p,
                     sigma_r=sim.meas.sigma_r, rows=sim.meas.rows, source="meas.csv")
    assert m.rows[k] == k + 3
    res = calibrate(sim.robot, m, "zrm", loss=loss, validation=sim.val)
    assert res.fit.outlier_rows == (k + 3,)
    assert res.fit.pose_weights[k] < 0.5 * np.median(res.fit.pose_weights)
    # the robust fit is barely disturbed by the blunder; a least-squares fit is
    lin = calibrate(sim.robot, m, "zrm", loss="linear", validation=sim.val)
    assert res.validation["after"]["pos_rms"] < 0.5 * lin.validation["after"]["pos_rms"]
    assert res.validation["after"]["pos_rms"] < 0.02


def test_error_statistics_on_a_known_offset(sim):
    shifted = sim.truth.with_frames(base=sim.truth.base @ frame_from_xyz_rpy([0.3, 0, 0.4], [0, 0, 0]))
    s = error_statistics(shifted, sim.val)
    # the model is offset by 0.5 mm along fixed base axes: every pose is 0.5 mm off
    np.testing.assert_allclose(s["pos_norm"], 0.5, atol=1e-9)
    np.testing.assert_allclose(s["pos_mean_abs"], [0.3, 0.0, 0.4], atol=1e-9)
    assert s["n"] == sim.val.n_poses and s["rot_max"] < 1e-12
