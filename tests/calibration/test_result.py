"""One result type: ``calibrate()`` and ``load_calibration()`` of its CAL.json give the same :class:`Calibration`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kincal.calibration.calibrate import calibrate
from kincal.calibration.result import Calibration, CalibrationResult
from kincal.calibration.uncertainty import from_calibration
from kincal.io import calfile
from kincal.io.calfile import as_calibration, calibration_to_dict, load_calibration, save_calibration
from kincal.measurements import Measurements
from kincal.robots import load_robot
from kincal.sim.simulate import simulate_sets


@pytest.fixture(scope="module")
def sets():
    robot = load_robot("staubli-tx60")
    s, _ = simulate_sets(robot, (60, 30), seed=12)
    return robot, s


def _position_only(m):
    return Measurements(q=m.q, position=m.position)


CASES = {
    "zrm-mdh+validation": lambda r, s: calibrate(r, s[0], "zrm-mdh", validation=s[1]),
    "position-only": lambda r, s: calibrate(r, _position_only(s[0]), "zrm", validation=_position_only(s[1])),
    "compliance": lambda r, s: calibrate(r, s[0], "zrm-mdh", compliance="lumped"),
    "transmission": lambda r, s: calibrate(r, s[0], "zrm", transmission=True),
    "paper-zrm-mdh": lambda r, s: calibrate(r, s[0], "paper-zrm-mdh"),
}


def _q(robot, n=25):
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    return lo + (hi - lo) * np.random.default_rng(5).uniform(0.1, 0.9, (n, robot.n_joints))


@pytest.mark.parametrize("case", list(CASES))
def test_calibrate_and_load_give_the_same_calibration(sets, tmp_path, case):
    robot, s = sets
    res = CASES[case](robot, s)
    save_calibration(res, tmp_path / "cal.json")
    back = load_calibration(tmp_path / "cal.json")
    assert type(res) is type(back) is Calibration and CalibrationResult is Calibration
    assert as_calibration(res) is res and calfile.Calibration is Calibration  # no JSON bridge left
    assert res.method == back.method and res.position_only == back.position_only
    assert res.position_only == (case == "position-only")
    np.testing.assert_array_equal(res.tracker_T_base, back.tracker_T_base)
    q = _q(robot)
    np.testing.assert_allclose(res.measurement_model.fk(q), back.measurement_model.fk(q), rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.identified_model.fk(q), back.identified_model.fk(q), rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.robot_model.fk(q), back.robot_model.fk(q), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(res.flange_T_target, back.flange_T_target)
    assert res.nominal_robot.name == back.nominal_robot.name
    np.testing.assert_allclose(res.nominal_robot.model.fk(q), back.nominal_robot.model.fk(q), rtol=0, atol=1e-9)
    if case == "paper-zrm-mdh":  # the paper's fitted T0: no rigid base, no robot
        assert res.robot is None and back.robot is None
    else:
        # The calibrated robot is its robot-file form: bit for bit what the file reads back.
        assert res.robot.name == back.robot.name and res.robot.joint_names == back.robot.joint_names
        np.testing.assert_array_equal(res.robot.model.params, back.robot.model.params)
        np.testing.assert_array_equal(res.robot.limits, back.robot.limits)
        np.testing.assert_allclose(res.robot.model.fk(q), res.robot_model.fk(q), rtol=0, atol=1e-9)
    # Joint errors: the same kinds, coordinates and predictions, rigid when there are none.
    for a, b in ((res.joint_errors, back.joint_errors), (res.compliance, back.compliance)):
        assert (a is None) == (b is None)
        if a is not None:
            assert a.kinds == b.kinds and a.joint_error_names == b.joint_error_names
            np.testing.assert_allclose(a.theta, b.theta, rtol=1e-12, atol=1e-15)
    assert (res.joint_errors is not None) == (case in ("compliance", "transmission"))
    assert (res.compliance is not None) == (case == "compliance")
    for frame in ("tracker", "base"):
        np.testing.assert_allclose(res.deflecting_model(frame=frame).fk(q), back.deflecting_model(frame=frame).fk(q),
                                   rtol=0, atol=1e-9)
    # The fit details exist after calibrate(); the file keeps their summaries in data.
    assert res.fit is not None and res.data is None and back.fit is None and back.data is not None
    assert back.parameter_rows() == json.loads(json.dumps(calibration_to_dict(res)))["parameters"]
    assert calibration_to_dict(back) == back.data
    cov_res, cov_back = from_calibration(res), from_calibration(back)
    assert cov_res.free == cov_back.free
    np.testing.assert_array_equal(cov_res.matrix, cov_back.matrix)


def test_saving_a_loaded_calibration_writes_the_same_file(sets, tmp_path):
    robot, s = sets
    save_calibration(CASES["zrm-mdh+validation"](robot, s), tmp_path / "a.json")
    save_calibration(load_calibration(tmp_path / "a.json"), tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


def test_as_calibration_refuses_anything_else():
    with pytest.raises(TypeError, match="expected a Calibration"):
        as_calibration({"method": "zrm"})
