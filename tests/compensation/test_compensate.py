"""Compensation (compensation/targets.py) verified on the simulator's true arm."""

from __future__ import annotations

import numpy as np
import pytest

from kincal.calibration.calibrate import calibrate
from kincal.compensation.targets import compensate, compensate_joints, flange_alignment, tcp_models
from kincal.errors import KincalInputError
from kincal.io.calfile import load_calibration, save_calibration
from kincal.kinematics.models import frame_from_xyz_rpy
from kincal.kinematics.transforms import inv_T
from kincal.robots import load_robot
from kincal.sim.compensation import compensation_trial, edge_joints
from kincal.sim.simulate import simulate_sets


@pytest.mark.parametrize("name", ["staubli-tx60", "abb-irb1600", "ur5e", "fanuc-r2000ic-165f"])
@pytest.mark.parametrize("orientation", [True, False], ids=["pose", "position"])
def test_true_arm_reaches_compensated_targets(name, orientation):
    """Mean true error after compensation ≤ 1.2 × the calibration's own validation error, over targets
    spread over the whole joint ranges including the first and last 10 % of each."""
    r = compensation_trial(load_robot(name), seed=3, orientation=orientation, n_targets=150)
    assert r["ok_fraction"] >= 0.97, r
    assert r["after"] <= 1.2 * r["validation_after"], r
    assert r["before"] > 10 * r["after"], r


def test_branch_finder_mode_reaches_targets_too():
    r = compensation_trial(load_robot("staubli-tx60"), seed=4, n_targets=60, use_program=False)
    assert r["ok_fraction"] >= 0.95, r
    assert r["after"] <= 1.2 * r["validation_after"], r


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    robot = load_robot("staubli-tx60")
    sets, truth = simulate_sets(robot, (60, 30), seed=8)
    res = calibrate(robot, sets[0], method="zrm-mdh", validation=sets[1])
    path = tmp_path_factory.mktemp("cal") / "cal.json"
    save_calibration(res, path)
    return robot, truth, load_calibration(path)


def test_compensate_joints_reaches_where_the_nominal_model_puts_the_program(twin):
    robot, truth, cal = twin
    q_prog = edge_joints(robot, 40, np.random.default_rng(1))
    comp = compensate_joints(cal, q_prog)
    assert comp.ok.all()
    np.testing.assert_allclose(comp.dq, comp.q - q_prog, atol=1e-12)
    # The nominal model's pose of the program, in the tracker frame, is where the true arm now goes.
    _, nominal = tcp_models(cal)
    wanted = cal.tracker_T_base @ nominal.fk(q_prog)
    before = np.linalg.norm(truth.true_poses(q_prog)[:, :3, 3] - wanted[:, :3, 3], axis=1)
    after = np.linalg.norm(truth.true_poses(comp.q)[:, :3, 3] - wanted[:, :3, 3], axis=1)
    assert after.mean() <= 1.2 * cal.data["validation"]["after"]["pos_mean"]
    assert before.mean() > 10 * after.mean()
    # nominal_T_commanded is the nominal FK of the compensated joints.
    np.testing.assert_allclose(comp.nominal_T_commanded, nominal.fk(comp.q), atol=1e-9)


def test_user_tcp_is_put_on_both_chains(twin):
    robot, truth, cal = twin
    flange_T_tool = frame_from_xyz_rpy([10.0, -20.0, 150.0], np.deg2rad([0.0, 30.0, 0.0]))
    cal_model, nom_model = tcp_models(cal, flange_T_tool)
    # The nominal chain carries exactly the user's TCP on its own flange.
    np.testing.assert_allclose(nom_model.tool, flange_T_tool, atol=1e-12)
    # The calibrated chain carries it on the aligned flange. Its TCP differs from the true arm's TCP
    # (true flange · flange_T_tool) by a nearly constant offset in the flange frame — the true flange's own error, which no
    # measurement of the target can see — while the configuration-dependent part is compensated.
    q = edge_joints(robot, 50, np.random.default_rng(2))
    true_flange = truth.rig.tracker_T_base @ truth.true_model.fk(truth.true_joints(q))
    true_tcp = true_flange @ flange_T_tool
    pred = (cal.tracker_T_base @ cal_model.fk(q))[:, :3, 3]
    nominal = (cal.tracker_T_base @ nom_model.fk(q))[:, :3, 3]
    R = true_flange[:, :3, :3]  # errors in the flange's axes, where a flange offset is constant
    e_cal = np.einsum("kji,kj->ki", R, pred - true_tcp[:, :3, 3])
    e_nom = np.einsum("kji,kj->ki", R, nominal - true_tcp[:, :3, 3])
    scatter_cal = np.linalg.norm(e_cal - e_cal.mean(0), axis=1).mean()
    scatter_nom = np.linalg.norm(e_nom - e_nom.mean(0), axis=1).mean()
    assert scatter_cal < 0.1 * scatter_nom
    assert np.linalg.norm(e_cal, axis=1).mean() < 0.5 * np.linalg.norm(e_nom, axis=1).mean()
    comp = compensate(cal, inv_T(cal.tracker_T_base) @ true_tcp, q, flange_T_tool=flange_T_tool)
    assert comp.ok.mean() >= 0.95
    np.testing.assert_allclose(comp.nominal_T_commanded, nom_model.fk(comp.q), atol=1e-9)


def test_flange_alignment_is_the_convention_rotation_for_the_nominal_itself():
    """Nominal vs its own exact ZRM conversion: the alignment is the conversion's flange frame."""
    from kincal.kinematics.convert import convert

    robot = load_robot("abb-irb1600")
    zrm = convert(robot.model, "zrm")
    C = flange_alignment(zrm, robot.model, robot.limits)
    np.testing.assert_allclose(C, zrm.tool, atol=1e-9)


def test_seed_picks_the_branch(twin):
    robot, truth, cal = twin
    q_a = np.deg2rad([[20.0, 30.0, 60.0, 40.0, 50.0, 10.0]])
    q_b = q_a.copy()
    q_b[0, 3:] = q_b[0, 3:] + np.deg2rad([180.0, 0.0, 180.0])
    q_b[0, 4] = -q_a[0, 4]  # the wrist flip: same pose
    cal_model, _ = tcp_models(cal)
    T = cal_model.fk(q_a)
    ca = compensate(cal, T, seed_joints=q_a[0])
    cb = compensate(cal, T, seed_joints=q_b[0])
    assert ca.ok.all() and cb.ok.all()
    np.testing.assert_allclose(ca.q, q_a, atol=1e-6)
    # the flipped wrist (not exactly −q5 on the calibrated geometry, whose axes are not ideal)
    assert cb.q[0, 4] < 0 and np.abs(cb.q[0, 4] + ca.q[0, 4]) < 0.01


def test_bad_inputs(twin):
    robot, truth, cal = twin
    with pytest.raises(KincalInputError, match="joint values per row"):
        compensate_joints(cal, np.zeros((3, 5)))
    with pytest.raises(ValueError, match="non-finite"):
        compensate(cal, np.full((1, 4, 4), np.nan))
    far = np.eye(4)[None].copy()
    far[0, 0, 3] = 5e3  # 7.5 reaches: out of reach (100 reaches and more reads as micrometres, refused)
    comp = compensate(cal, far)
    assert comp.status[0] == "unreachable"
    far[0, 0, 3] = 1e5
    with pytest.raises(KincalInputError, match="micrometres"):
        compensate(cal, far)


def test_user_tcp_must_be_rigid(twin):
    _, _, cal = twin
    with pytest.raises(ValueError, match="rigid"):
        tcp_models(cal, np.diag([2.0, 1.0, 1.0, 1.0]))


def test_position_only_keeps_the_real_orientation(twin):
    """Position targets: the true arm's orientation at the compensated joints is the one it had at the
    nominal solution (what the program would have done), to the calibration's orientation accuracy."""
    from kincal.kinematics.transforms import rotation_error

    robot, truth, cal = twin
    q = edge_joints(robot, 60, np.random.default_rng(4))
    T = inv_T(cal.tracker_T_base) @ truth.true_poses(q)
    comp = compensate(cal, T, q, position_only=True)
    ok = comp.ok
    assert ok.mean() >= 0.95
    R_after = truth.true_poses(comp.q[ok])[:, :3, :3]
    R_before = truth.true_poses((comp.q - comp.dq)[ok])[:, :3, :3]
    turn = np.linalg.norm(rotation_error(R_after, R_before), axis=1)
    # The joints did move (the position is corrected), yet the orientation stays.
    assert np.abs(comp.dq[ok]).max() > 1e-4
    # (median ~4e-8 rad; a free position-only solve turns the tool by ~4e-5 rad)
    assert np.median(turn) < 1e-6
