"""ISO 9283 path characteristics: AT/RT on hand-made paths with a known answer, the planned path on
the arm, a twin's path before and after calibration, and the command line."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from kincal.cli import main
from kincal.iso9283.path import (
    MAX_PATH_STEP_DEG,
    evaluate_path,
    make_path_plan,
    path_characteristics,
    plane_crossing,
)
from kincal.iso9283.path import test_path as iso_test_path
from kincal.iso9283.plan import Cube, largest_cube
from kincal.robots import load_robot
from tests.iso9283.cubes import TX60_CUBE

CUBE = Cube(centre=np.array([500.0, 0.0, 500.0]), side=200.0, rotation=np.eye(3))


def _streams(kind, offset, sigma, n=10, k=1500, seed=0):
    """n cycles of the path sampled k times, moved by ``offset`` (mm) normal to it, with noise σ."""
    rng = np.random.default_rng(seed)
    path = iso_test_path(CUBE, kind)
    dense, tangent = path.sample(k)
    if kind == "circle":
        normal = (dense - CUBE.centre) / np.linalg.norm(dense - CUBE.centre, axis=1, keepdims=True)
        dense = np.vstack([dense, dense[:1]])
        normal = np.vstack([normal, normal[:1]])
    else:
        normal = np.repeat(np.cross(tangent[:1], [0.0, 1.0, 0.0]), k, axis=0)
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return [dense + offset * normal + sigma * rng.standard_normal(dense.shape) for _ in range(n)]


@pytest.mark.parametrize("kind", ["line", "circle"])
def test_a_path_moved_off_its_command_has_that_accuracy(kind):
    command, tangent = iso_test_path(CUBE, kind).sample(100)
    exact = path_characteristics(_streams(kind, 0.05, 0.0), command, tangent)
    assert exact.AT_p == pytest.approx(0.05, abs=1e-9) and exact.RT_p < 1e-9
    assert np.allclose(exact.at, 0.05, atol=1e-9)
    noisy = path_characteristics(_streams(kind, 0.05, 0.005), command, tangent)
    assert noisy.AT_p == pytest.approx(0.05, abs=0.01)
    assert 0.005 < noisy.RT_p < 0.05  # l̄ + 3·S_l of in-plane scatter σ = 5 µm: ~0.015–0.03 mm
    assert noisy.missed <= 2  # at most a line's two ends


def test_the_far_side_of_a_circle_is_not_its_crossing():
    circle = iso_test_path(CUBE, "circle")
    dense, tangent = circle.sample(1000)
    gap = dense[5:]  # a stream that starts late: no sample near the point, only the far side 2R away
    assert np.isnan(plane_crossing(gap, dense[2], tangent[2])).all()
    np.testing.assert_allclose(plane_crossing(dense, dense[2], tangent[2]), dense[2], atol=1e-6)


@pytest.mark.parametrize("kind", ["line", "circle"])
def test_the_planned_path_is_followed_on_one_branch(kind):
    tx60 = load_robot("staubli-tx60")
    cube = largest_cube(tx60, candidates=12, steps=6)
    plan = make_path_plan(tx60, cube, kind)
    T = tx60.model.fk(tx60.to_model_joints(plan.q))
    np.testing.assert_allclose(T[:, :3, 3], iso_test_path(cube, kind).sample(len(plan.q))[0], atol=1e-6)
    assert tx60.within_limits(plan.q).all()
    assert np.rad2deg(np.abs(np.diff(plan.q, axis=0))).max() < MAX_PATH_STEP_DEG


@pytest.mark.slow
def test_a_twins_path_before_and_after_compensation(simulated):
    from kincal.calibration.calibrate import calibrate
    from kincal.compensation.targets import tcp_models
    from kincal.sim.iso9283 import simulate_path

    robot, meas, _ = simulated("staubli-tx60", seed=1)
    cal = calibrate(robot, meas)
    cube = largest_cube(robot, candidates=12, steps=6)
    plan = make_path_plan(robot, cube, "line")
    _, nominal = tcp_models(cal)
    command = (nominal.fk(robot.to_model_joints(plan.q)))[:, :3, 3]  # the intended path of the target
    runs = {k: simulate_path(robot, cube, "line", 5, 1, calibration=c) for k, c in (("before", None), ("after", cal))}
    res = {k: evaluate_path(s.meas.position, cyc, command, "line", cal.tracker_T_base) for k, (s, cyc) in runs.items()}
    floor = 0.05  # the calibration's own validation error on this twin is ~0.03 mm
    assert res["after"]["AT_p_mm"] < floor < res["before"]["AT_p_mm"] / 10
    # RT is the arm's scatter whatever the commands: the same order before and after.
    assert 0.5 < res["after"]["RT_p_mm"] / res["before"]["RT_p_mm"] < 2.0


@pytest.mark.slow
def test_cli_plan_simulate_evaluate_path(tmp_path, simulated, capsys):
    from kincal.calibration.calibrate import calibrate
    from kincal.io.calfile import save_calibration

    robot, meas, _ = simulated("staubli-tx60", seed=1)
    save_calibration(calibrate(robot, meas), tmp_path / "cal.json")
    plan, stream, out = tmp_path / "path.csv", tmp_path / "stream.csv", tmp_path / "r.json"
    assert main(["iso9283", "plan", "staubli-tx60", "--path", "circle", "--cube", TX60_CUBE, "-o", str(plan)]) == 0
    assert (pd.read_csv(plan)["pose_id"] == "circle").all()
    assert main(["simulate", "--robot", "staubli-tx60", "--seed", "1", "--iso9283", "--path", "circle", "--cycles",
                 "4", "--region", f"cube:{TX60_CUBE}", "-o", str(stream)]) == 0
    assert sorted(pd.read_csv(stream)["cycle"].unique()) == [1, 2, 3, 4]
    assert main(["iso9283", "evaluate-path", str(stream), "--plan", str(plan), "--cal", str(tmp_path / "cal.json"),
                 "-o", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["path"] == "circle" and res["n"] == 4 and len(res["AT_mm"]) == res["calculation_points"]
    assert 0.1 < res["AT_p_mm"] < 5.0  # uncompensated: the nominal arm's error, a millimetre or so
    # Bad input: a stream without its cycle column, a plan that is not a path plan.
    pd.read_csv(stream).drop(columns="cycle").to_csv(tmp_path / "nocycle.csv", index=False)
    for argv, text in (((str(tmp_path / "nocycle.csv"), "--plan", str(plan)), "missing required column cycle"),
                       ((str(stream), "--plan", str(stream)), "not a path plan")):
        bad = tmp_path / "bad.json"
        capsys.readouterr()
        assert main(["iso9283", "evaluate-path", *argv, "--cal", str(tmp_path / "cal.json"), "-o", str(bad)]) == 2
        assert text in capsys.readouterr().err and not bad.exists()
