"""Tests of kincal.sim.simulate: true arm, gravity compliance, rig noise, pose sampling, ground truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kincal.kinematics.models import ZRMModel
from kincal.kinematics.transforms import log_so3, make_T, quat_to_matrix, rpy_to_matrix
from kincal.robots import load_robot
from kincal.robots.workspace import Region, paper_cube, paper_regions, sample_poses
from kincal.sim.errors import GeometricErrors, perturb_model
from kincal.sim.gravity import Compliance, gravity_deflection, gravity_torques
from kincal.sim.rig import Rig, random_rig
from kincal.sim.simulate import simulate, simulate_sets
from kincal.sim.truth import truth_from_dict


@pytest.fixture(scope="module")
def tx60():
    return load_robot("staubli-tx60")


def _arrays(meas):
    return [meas.q, meas.position, meas.quaternion, meas.sigma_p, meas.sigma_r]


# ---------------------------------------------------------------------------------------------
# Reproducibility
# ---------------------------------------------------------------------------------------------


def test_same_seed_same_everything(tx60):
    a, ta = simulate(tx60, 30, seed=7, region=paper_cube(), compliance=True)
    b, tb = simulate(tx60, 30, seed=7, region=paper_cube(), compliance=True)
    for x, y in zip(_arrays(a), _arrays(b)):
        np.testing.assert_array_equal(x, y)
    assert json.dumps(ta.to_dict()) == json.dumps(tb.to_dict())
    c, tc = simulate(tx60, 30, seed=8, region=paper_cube(), compliance=True)
    assert not np.array_equal(a.q, c.q)
    assert not np.array_equal(ta.joint_offsets, tc.joint_offsets)


def test_simulate_is_first_set_and_sets_share_arm(tx60):
    one, t1 = simulate(tx60, 20, seed=3)
    (cal, test), t2 = simulate_sets(tx60, (20, 15), seed=3)
    for x, y in zip(_arrays(one), _arrays(cal)):
        np.testing.assert_array_equal(x, y)
    assert json.dumps(t1.to_dict()) == json.dumps(t2.to_dict())
    assert test.n_poses == 15 and not np.isin(test.q[:, 0], cal.q[:, 0]).any()  # different poses
    # Measurements of the second set come from the same true arm and rig.
    resid = test.position - t2.true_poses(test.q)[:, :3, 3]
    assert np.all(np.abs(resid) < 6 * test.sigma_p[:, None])


def test_seed_none_is_recorded_and_reproducible(tx60):
    a, ta = simulate(tx60, 5, seed=None)
    b, _ = simulate(tx60, 5, seed=ta.seed)
    np.testing.assert_array_equal(a.position, b.position)


def test_orientation_flag_keeps_positions(tx60):
    a, _ = simulate(tx60, 25, seed=11, orientation=True)
    b, _ = simulate(tx60, 25, seed=11, orientation=False)
    np.testing.assert_array_equal(a.position, b.position)
    assert b.quaternion is None and b.sigma_r is None and a.full_pose


# ---------------------------------------------------------------------------------------------
# Noise statistics
# ---------------------------------------------------------------------------------------------


def test_noise_matches_sigma(tx60):
    n = 2000
    meas, truth = simulate(tx60, n, seed=2024)
    T = truth.true_poses(meas.q)
    rig = truth.rig
    assert rig.repeatability_mm == tx60.metadata["repeatability_mm"]
    rng_mm = np.linalg.norm(T[:, :3, 3], axis=1)
    assert 1000 < rng_mm.min() and rng_mm.max() < 5500  # tracker 2-4 m away
    expected = np.sqrt(((0.015 + 0.006 * rng_mm / 1000) / 2) ** 2 + (0.02 / 3) ** 2)
    np.testing.assert_allclose(meas.sigma_p, expected, rtol=1e-12)
    np.testing.assert_allclose(meas.sigma_r, np.deg2rad(0.01) / 2, rtol=1e-12)
    z = (meas.position - T[:, :3, 3]) / meas.sigma_p[:, None]
    tol = 4 / np.sqrt(2 * n)  # 4 σ of a sample standard deviation
    np.testing.assert_allclose(z.std(axis=0), 1.0, atol=tol)
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=4 / np.sqrt(n))
    w = log_so3(quat_to_matrix(meas.quaternion) @ np.swapaxes(T[:, :3, :3], -1, -2)) / meas.sigma_r[:, None]
    np.testing.assert_allclose(w.std(axis=0), 1.0, atol=tol)
    np.testing.assert_allclose(w.mean(axis=0), 0.0, atol=4 / np.sqrt(n))
    # Coordinates are uncorrelated.
    assert np.abs(np.corrcoef(z.T)[np.triu_indices(3, 1)]).max() < 4 / np.sqrt(n)


def test_noise_free_rig_measures_truth(tx60):
    rig = Rig(tracker_T_base=make_T(rpy_to_matrix([0.01, -0.02, 2.0]), [3000.0, -500.0, -800.0]),
              flange_T_target=make_T(None, [0, 0, 100.0]), mpe_const_mm=0, mpe_per_m_mm=0,
              orientation_mpe_rad=0, repeatability_mm=0)
    meas, truth = simulate(tx60, 10, seed=5, rig=rig)
    T = truth.true_poses(meas.q)
    np.testing.assert_allclose(meas.position, T[:, :3, 3], atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(meas.quaternion), T[:, :3, :3], atol=1e-12)
    assert meas.sigma_p is None and meas.sigma_r is None


def test_random_rig_geometry():
    for seed in range(50):
        rig = random_rig(seed)
        base_T_tracker = np.linalg.inv(rig.tracker_T_base)
        horiz = np.hypot(*base_T_tracker[:2, 3])
        assert 2000 <= horiz <= 4000 and 0 <= base_T_tracker[2, 3] <= 1000
        tilt = np.degrees(np.arccos(np.clip(base_T_tracker[2, 2], -1, 1)))
        assert tilt < 6  # N(0, 1°) about x and y
        off = rig.flange_T_target[:3, 3]
        assert 50 < off[2] < 150 and np.hypot(*off[:2]) < 50
        assert np.degrees(np.arccos(np.clip(rig.flange_T_target[2, 2], -1, 1))) < 20


# ---------------------------------------------------------------------------------------------
# Pose sampling
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper", *paper_regions()])
def test_targets_inside_region_and_limits(tx60, name):
    region = paper_cube() if name == "paper" else paper_regions()[name]
    target = make_T(rpy_to_matrix([0.03, -0.02, 0.01]), [5.0, -3.0, 100.0])
    q, stats = sample_poses(tx60, 60, np.random.default_rng(1), region=region, target=target, return_stats=True)
    assert q.shape == (60, 6)
    assert stats["acceptance"] > 0.02
    assert tx60.within_limits(q).all()
    p = tx60.model.with_frames(tool=target).fk(q)[:, :3, 3]
    assert region.contains(p).all()
    assert np.all(np.abs(np.sin(q[:, 4])) >= 0.1)


def test_simulated_poses_are_in_region(tx60):
    region = paper_regions()["left"]
    meas, truth = simulate(tx60, 40, seed=9, region=region)
    assert tx60.within_limits(meas.q).all()
    p = tx60.model.with_frames(tool=truth.rig.flange_T_target).fk(meas.q)[:, :3, 3]
    assert region.contains(p).all()


def test_limit_margin_and_singularity_thresholds(tx60):
    q = sample_poses(tx60, 300, 4, limit_margin=0.2, min_wrist_sin=0.5)
    assert np.all(q >= tx60.limits[:, 0] + 0.2) and np.all(q <= tx60.limits[:, 1] - 0.2)
    assert np.all(np.abs(np.sin(q[:, 4])) >= 0.5)
    J = tx60.model.joint_jacobian(q)
    J[:, :3] /= 1000.0
    assert np.linalg.svd(J, compute_uv=False)[:, -1].min() >= 0.005


def test_unreachable_region_raises(tx60):
    with pytest.raises(ValueError, match="out of reach"):
        sample_poses(tx60, 10, 0, region=Region((5000.0, 0.0, 0.0), 200.0), max_tries=20000)
    with pytest.raises(ValueError, match="out of reach"):
        simulate(tx60, 10, seed=0, region=Region((0.0, 0.0, -2000.0), 500.0), max_tries=20000)


# ---------------------------------------------------------------------------------------------
# Gravity compliance
# ---------------------------------------------------------------------------------------------


def _potential(model, q, comp):
    """V = −Σ m g·r in N·mm (r in mm): the independent reference for τ = −∂V/∂q."""
    points, masses = comp.mass_points(model, q)
    return -np.einsum("k,nkc,c->n", masses, points, comp.gravity_vector(model))


def _fd_torques(model, q, comp, h=1e-6):
    """−∂V/∂q by central differences: N·m (N·mm / 1000) per rad, N per mm of a prismatic joint."""
    tau = np.empty_like(q)
    for j in range(q.shape[1]):
        e = np.zeros(q.shape[1])
        e[j] = h
        dV = (_potential(model, q + e, comp) - _potential(model, q - e, comp)) / (2 * h)
        tau[:, j] = -dV / (1000.0 if model.joint_types[j] == "R" else 1.0)
    return tau


def test_gravity_torque_is_minus_potential_gradient(tx60):
    rng = np.random.default_rng(0)
    true_model, _ = perturb_model(tx60.model, GeometricErrors(), rng)
    q = sample_poses(tx60, 25, rng)
    comp = Compliance.for_robot(tx60)
    tau = gravity_torques(true_model, q, comp)
    np.testing.assert_allclose(tau, _fd_torques(true_model, q, comp), rtol=1e-6, atol=1e-6)
    assert np.abs(tau[:, 0]).max() < 1e-1  # vertical J1 axis carries (almost) no gravity torque
    assert 20 < np.abs(tau[:, 1]).max() < 300  # J2 holds the arm: N·m of a 3 kg-class arm
    # Gravity is given in the base frame: moving the base in the world changes nothing.
    tilted = true_model.with_frames(base=make_T(rpy_to_matrix([0.4, -0.3, 0.2]), [10.0, 20.0, 30.0]))
    np.testing.assert_allclose(gravity_torques(tilted, q, comp), tau, rtol=1e-9, atol=1e-9)
    # A wall-mounted arm (gravity along -x of its base): the check still holds, J1 now loaded.
    wall = Compliance.for_robot(tx60, gravity_direction=(-1.0, 0.0, 0.0))
    tau_w = gravity_torques(tilted, q, wall)
    np.testing.assert_allclose(tau_w, _fd_torques(tilted, q, wall), rtol=1e-6, atol=1e-6)
    assert np.abs(tau_w[:, 0]).max() > 10.0


def test_gravity_torque_prismatic_and_other_joint_count():
    model = ZRMModel(("R", "P", "R"), u=np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 1.0, 0]]),
                     b=np.array([[0, 0, 300.0], [200, 0, 0], [0, 0, 0], [150, 0, 0]]))
    comp = Compliance(stiffness=(1e5, 50.0, 1e4), link_masses_kg=(5.0, 3.0, 2.0), payload_kg=1.0)
    q = np.random.default_rng(1).uniform([-3, -100, -3], [3, 100, 3], size=(10, 3))
    tau = gravity_torques(model, q, comp)
    np.testing.assert_allclose(tau, _fd_torques(model, q, comp), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(tau[:, 1], -(3 + 2 + 1) * 9.80665)  # vertical slide: the weight, in N
    dq = gravity_deflection(model, q, comp)
    np.testing.assert_allclose(dq, tau / [1e5, 50.0, 1e4])
    with pytest.raises(ValueError, match="6-joint"):
        gravity_torques(model, q, Compliance())


def test_deflection_off_is_exactly_zero(tx60):
    rigid, t0 = simulate(tx60, 30, seed=21, compliance=None)
    zero_g, tz = simulate(tx60, 30, seed=21, compliance=Compliance(gravity=0.0))
    soft, ts = simulate(tx60, 30, seed=21, compliance=True)
    np.testing.assert_array_equal(rigid.q, soft.q)
    np.testing.assert_array_equal(rigid.position, zero_g.position)
    np.testing.assert_array_equal(rigid.quaternion, zero_g.quaternion)
    assert not t0.compliant and tz.compliant
    assert np.all(t0.deflection(rigid.q) == 0.0) and np.all(tz.deflection(rigid.q) == 0.0)
    np.testing.assert_array_equal(t0.true_joints(rigid.q), rigid.q + t0.joint_offsets)
    np.testing.assert_array_equal(tz.true_joints(rigid.q), rigid.q + t0.joint_offsets)
    expected = t0.rig.tracker_T_base @ t0.true_model.fk(rigid.q + t0.joint_offsets) @ t0.rig.flange_T_target
    np.testing.assert_allclose(t0.true_poses(rigid.q), expected, rtol=0, atol=1e-9)
    # Switched on, gravity sags the arm by some hundredths to tenths of a millimetre.
    sag = np.linalg.norm(ts.true_poses(soft.q)[:, :3, 3] - t0.true_poses(rigid.q)[:, :3, 3], axis=1)
    assert 0.005 < sag.max() < 2.0
    assert ts.compliance.payload_kg == tx60.metadata["payload_kg"]


# ---------------------------------------------------------------------------------------------
# Geometric perturbation
# ---------------------------------------------------------------------------------------------


def test_perturbation_magnitudes(tx60):
    err = GeometricErrors(axis_direction_rad=4e-4, axis_position_mm=0.1, joint_offset_rad=7e-4, flange_mm=0.3)
    rng = np.random.default_rng(123)
    nominal = tx60.model
    angles, db, dflange, offsets = [], [], [], []
    for _ in range(300):
        true, off = perturb_model(nominal, err, rng)
        assert isinstance(true, ZRMModel)
        np.testing.assert_array_equal(true.base, nominal.base)
        np.testing.assert_array_equal(true.tool, nominal.tool)
        np.testing.assert_allclose(np.linalg.norm(true.u, axis=1), 1.0, atol=1e-12)
        angles.append(np.arccos(np.clip(np.sum(true.u * nominal.u, axis=1), -1, 1)))
        db.append(true.b[:-1] - nominal.b[:-1])
        dflange.append(true.b[-1] - nominal.b[-1])
        offsets.append(off)
    angles, db, dflange, offsets = map(np.array, (angles, db, dflange, offsets))
    # Two tangent components of σ each: RMS turning angle σ√2.
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(4e-4 * np.sqrt(2), rel=0.06)
    assert db.std() == pytest.approx(0.1, rel=0.06)
    assert dflange.std() == pytest.approx(0.3, rel=0.1)
    assert offsets.std() == pytest.approx(7e-4, rel=0.1)
    assert abs(offsets.mean()) < 4 * 7e-4 / np.sqrt(offsets.size)


def test_perturbation_of_dh_robot_is_exact_at_zero_error():
    ur = load_robot("ur5e")
    true, off = perturb_model(ur.model, GeometricErrors(0, 0, 0, 0, 0), 0)
    q = np.random.default_rng(0).uniform(-3, 3, size=(50, 6))
    np.testing.assert_allclose(true.fk(q), ur.model.fk(q), atol=1e-9)
    assert np.all(off == 0)
    true, _ = perturb_model(ur.model, GeometricErrors(), 0)
    d = np.linalg.norm(true.fk(q)[:, :3, 3] - ur.model.fk(q)[:, :3, 3], axis=1)
    assert 0.05 < d.mean() < 5.0  # default errors: tenths of a millimetre to about 1 mm


def test_default_errors_are_of_the_papers_size(tx60):
    (test,), truth = simulate_sets(tx60, (40,), seed=1, region=paper_cube())
    nominal = tx60.model.with_frames(tool=truth.rig.flange_T_target).fk(test.q)[:, :3, 3]
    true = (np.linalg.inv(truth.rig.tracker_T_base) @ truth.true_poses(test.q))[:, :3, 3]
    err = np.linalg.norm(true - nominal, axis=1).mean()
    assert 0.1 < err < 3.0  # the paper: ~0.5 mm before calibration, arms are "about 1 mm" accurate


# ---------------------------------------------------------------------------------------------
# Ground truth serialisation
# ---------------------------------------------------------------------------------------------


def test_truth_json_round_trip(tx60):
    (cal, test), truth = simulate_sets(tx60, (10, 10), seed=42, compliance=True)
    text = json.dumps(truth.to_dict())
    back = truth_from_dict(json.loads(text))
    np.testing.assert_allclose(back.true_poses(test.q), truth.true_poses(test.q), atol=1e-9)
    np.testing.assert_array_equal(back.joint_offsets, truth.joint_offsets)
    assert back.compliance == truth.compliance and back.seed == truth.seed
    assert back.errors == truth.errors and back.robot.name == tx60.name
    d = json.loads(text)
    assert d["robot"]["convention"] == "zrm" and len(d["rig"]["tracker_T_base"]) == 4
    with pytest.raises(ValueError, match="truth"):
        truth_from_dict({"format": "something else"})
