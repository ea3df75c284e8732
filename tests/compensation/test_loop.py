"""Close-the-loop consistency: one --tool meaning for compensate and filter, singular joint targets,
2π wraps toward the seed, and the branch finder's batched multi-start."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from kincal.calibration.calibrate import calibrate
from kincal.cli import main
from kincal.cli.filter import _default_tool
from kincal.compensation.targets import parse_tool, tcp_models
from kincal.errors import KincalInputError
from kincal.io.calfile import load_calibration, save_calibration
from kincal.io.programs import parse_program
from kincal.io.programs.compensation import CalibrationCompensator
from kincal.robots import load_robot
from kincal.sim.simulate import simulate_sets

Q = [f"q{i}" for i in range(1, 7)]
# A joint target and a tool the program does not define, per dialect (the --tool TCP is used).
PROGRAMS = {
    "kuka-kr6-r900": ("krl", "t.src", "DEF t( )\n  PTP {A1 10, A2 -80, A3 100, A4 20, A5 35, A6 -20}\nEND\n"),
    "abb-irb1600": ("rapid", "t.mod", "MODULE M\n  PROC main()\n    MoveAbsJ [[10,-20,30,20,45,-90],[9E9,9E9,9E9,9E9,9E9,9E9]],"
                             " v500, fine, tTool;\n  ENDPROC\nENDMODULE\n"),
    "ur5e": ("urscript", "t.script", "def p():\n  movej([0.5, -1.2, 1.4, -1.7, -1.0, 0.25], a=1.4, v=1.05)\nend\n"),
}
TOOL = "40,-25,180,10,-20,30"


@pytest.fixture(scope="module")
def cals(tmp_path_factory):
    d = tmp_path_factory.mktemp("loop")
    out = {}
    for name in ("kuka-kr6-r900", "abb-irb1600", "ur5e", "staubli-tx60"):
        robot = load_robot(name)
        sets, _ = simulate_sets(robot, (50, 10), seed=5)
        save_calibration(calibrate(robot, sets[0], method="zrm"), d / f"{name}.json")
        out[name] = (d / f"{name}.json", load_calibration(d / f"{name}.json"))
    return out


@pytest.mark.parametrize("name", list(PROGRAMS))
@pytest.mark.parametrize("spec", [TOOL, "flange", "target"])
def test_one_tool_means_the_same_tcp_in_compensate_and_filter(cals, name, spec):
    path, cal = cals[name]
    dialect, file, text = PROGRAMS[name]
    parsed = parse_program(text, dialect, cal.nominal_robot, file, default_tool=_default_tool(spec, cal))
    (target,) = parsed.targets
    flange_T_tool = parse_tool(cal, spec)
    # The TCP the filter compensates the program's target with is the one compensate uses.
    np.testing.assert_allclose(target.flange_T_tool, flange_T_tool, atol=1e-9)
    if spec == "target":
        np.testing.assert_allclose(flange_T_tool, tcp_models(cal)[1].tool, atol=1e-12)
    # End to end: kincal compensate on the same joint target gives the filter's compensated joints.
    q = np.atleast_2d(target.joints)
    via_filter = CalibrationCompensator(cal).joints(q, flange_T_tool[None])
    csv = path.parent / f"{name}-prog.csv"
    pd.DataFrame(np.rad2deg(q), columns=Q).to_csv(csv, index=False)
    assert main(["compensate", str(path), str(csv), "-o", str(path.parent / "j.csv"), "--tool", spec]) == 0
    np.testing.assert_allclose(np.deg2rad(pd.read_csv(path.parent / "j.csv")[Q].to_numpy()), via_filter.q,
                               atol=1e-11)


def test_kuka_tool_is_in_flange_frame_at_home(cals):
    """KUKA $FLANGE at HOME: origin (525, 0, 890), z along base +x, x along base −z (tool data in it)."""
    cal = cals["kuka-kr6-r900"][1]
    home = np.deg2rad([[0, -90, 90, 0, 0, 0]])
    for spec, expect in (("0,0,100,0,0,0", [625, 0, 890]), ("100,0,0,0,0,0", [525, 0, 790]),
                         ("0,100,0,0,0,0", [525, 100, 890])):
        _, nominal = tcp_models(cal, parse_tool(cal, spec))
        np.testing.assert_allclose(nominal.fk(cal.nominal_robot.to_model_joints(home))[0, :3, 3], expect, atol=1e-6)


@pytest.mark.parametrize("spec, fragment", [("1,2,3", "6 values"), ("a,b,c,d,e,f", "numbers"),
                                            ("0,0,nan,0,0,0", "finite")])
def test_bad_tool_specs(cals, spec, fragment):
    with pytest.raises(KincalInputError, match=fragment):
        parse_tool(cals["ur5e"][1], spec)


# -- joint targets at a wrist singularity -------------------------------------------------------------

SINGULAR = {"kuka-kr6-r900": [0, -90, 90, 0, 0, 0],  # KUKA HOME: A5 = 0
            "ur5e": [10, -100, 80, -60, 0, 30], "staubli-tx60": [0, 30, 90, 0, 0, 0]}


@pytest.mark.parametrize("name", list(SINGULAR))
def test_wrist_singular_joint_target_stays_next_to_the_program(cals, name):
    from kincal.compensation.targets import compensate_joints
    from kincal.kinematics.ik import pose_error

    cal = cals[name][1]
    q_prog = np.deg2rad([SINGULAR[name]])
    comp = compensate_joints(cal, q_prog)
    calibrated, nominal = tcp_models(cal)
    to_model = cal.robot.to_model_joints
    target = nominal.fk(to_model(q_prog))
    before = pose_error(calibrated, target, to_model(q_prog))[0]
    after = pose_error(calibrated, target, to_model(comp.q))[0]
    # A4 and A6 stay put: the correction is the calibration's size (well under a degree), not a 30° swing.
    assert np.abs(np.rad2deg(comp.dq)).max() < 0.3, np.rad2deg(comp.dq)
    # The position is corrected fully; the orientation error only about the axis the wrist has lost.
    assert np.linalg.norm(before[:3]) > 0.05 and np.linalg.norm(after[:3]) < 1e-6
    assert comp.position_residual_mm[0] < 1e-6
    assert np.linalg.norm(after[3:]) <= np.linalg.norm(before[3:])
    # A joint target there has a well-defined compensation (issue 21: KUKA HOME must not be flagged):
    # ok, with the orientation left about the lost axis reported, never more than before.
    assert comp.status[0] == "ok"
    assert comp.rotation_residual_rad[0] <= np.linalg.norm(before[3:]) + 1e-12
    # That axis: the joint Jacobian (A4 / A6 aligned) produces no rotation about it.
    J = calibrated.joint_jacobian(to_model(comp.q))[0]
    axis = after[3:] / np.linalg.norm(after[3:])
    wrist = J[3:, 3:]  # rotation from the wrist joints
    assert np.abs(axis @ wrist).max() < 0.05 * np.abs(wrist).max()


def test_wrist_singular_position_target_is_ok(tmp_path):
    """Position-only compensation at KUKA HOME: the position is the requirement, met with A4 / A6 kept."""
    from kincal.compensation.targets import compensate

    robot = load_robot("kuka-kr6-r900")
    sets, _ = simulate_sets(robot, (50, 10), seed=5, orientation=False)
    save_calibration(calibrate(robot, sets[0], method="zrm"), tmp_path / "cal.json")
    cal = load_calibration(tmp_path / "cal.json")
    q_prog = np.deg2rad([SINGULAR["kuka-kr6-r900"]])
    target = tcp_models(cal)[1].fk(robot.to_model_joints(q_prog))
    comp = compensate(cal, target, q_prog, position_only=True)
    assert cal.position_only and comp.status[0] == "ok" and comp.position_residual_mm[0] < 1e-6
    # No swing of A4 against A6 (without the rule the plain solve swings them ±67° on this twin).
    assert np.abs(np.rad2deg(comp.dq)).max() < 0.3, np.rad2deg(comp.dq)


# -- revolute wrap toward the seed (±360° joints) -----------------------------------------------------

def test_branch_finder_returns_the_turn_nearest_the_seed():
    from kincal.kinematics.ik import ik_nearest

    robot = load_robot("ur5e")  # every joint ±360°: each solution has two or three turns inside the limits
    rng = np.random.default_rng(4)
    q_true = rng.uniform(-np.pi, np.pi, (40, 6))
    q_true[:, 4] = np.where(np.abs(q_true[:, 4]) < 0.2, 0.6, q_true[:, 4])  # off the wrist singularity
    T = robot.model.fk(q_true)
    turns = -np.sign(q_true) * rng.integers(0, 2, (40, 6)) * 2 * np.pi  # stays inside ±360°
    seed = q_true + turns + rng.normal(0, 0.05, (40, 6))  # the same branch, on other turns
    res = ik_nearest(robot.model, T, seed, limits=robot.limits)
    assert res.ok.all()
    np.testing.assert_allclose(robot.model.fk(res.q), T, atol=1e-6)
    assert np.abs(res.q - seed).max() < 0.5  # the turn of each joint is the seed's, not ±2π away
    np.testing.assert_allclose(res.q, q_true + turns, atol=1e-5)  # row 4: elbow nearly stretched


def test_program_joints_keep_their_turn_and_foreign_joints_get_the_nearest_branch(cals):
    from kincal.compensation.targets import compensate

    cal = cals["ur5e"][1]
    # Joints a turn away from their ±180° equivalents, inside the ±360° limits.
    q_prog = np.deg2rad([[-330, -100, 80, 300, 50, 30], [340, -70, 110, 260, -60, 200]])
    target = tcp_models(cal)[1].fk(cal.robot.to_model_joints(q_prog))
    comp = compensate(cal, target, q_prog)
    assert comp.ok.all() and np.abs(np.rad2deg(comp.q - q_prog)).max() < 0.5
    # Program joints 40° off their targets (another arm's program): the nominal solution nearest them.
    off = q_prog + np.deg2rad([40, 0, 0, 0, 0, 0])
    comp2 = compensate(cal, target, off)
    assert comp2.ok.all()
    np.testing.assert_allclose(comp2.q, comp.q, atol=1e-8)  # the program's branch and turn, not a far one


def test_refine_ik_converges_and_moves_least():
    from kincal.kinematics.ik import refine_ik

    robot = load_robot("ur5e")
    rng = np.random.default_rng(9)
    q_true = rng.uniform(-2.5, 2.5, (30, 6))
    for j in (2, 4):  # away from the elbow (stretched) and wrist singularities
        q_true[:, j] = np.where(np.abs(q_true[:, j]) < 0.3, 0.8, q_true[:, j])
    T = robot.model.fk(q_true)
    seed = q_true + rng.normal(0, 2e-3, q_true.shape)
    res = refine_ik(robot.model, T, seed, limits=robot.limits)
    assert res.ok.all() and res.iterations.max() <= 6  # Gauss–Newton: quadratic convergence
    np.testing.assert_allclose(res.q, q_true, atol=1e-8)
    # Position only (3 equations, 6 joints): the least motion, i.e. the move has no component in
    # the null space of the position Jacobian at the seed (to first order in the 2e-3 rad offset).
    pos = refine_ik(robot.model, T, seed, limits=robot.limits, position_only=True)
    assert pos.ok.all()
    dq = pos.q - seed
    Jp = robot.model.joint_jacobian(seed)[:, :3]
    null = np.linalg.svd(Jp)[2][:, 3:]  # (N, 3, 6): rows spanning the null space
    assert np.abs(np.einsum("kij,kj->ki", null, dq)).max() < 2e-2 * np.abs(dq).max()
