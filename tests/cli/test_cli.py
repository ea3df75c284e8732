"""Tests of the command-line interface through ``kincal.cli.main([...])``."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from kincal.cli import main
from kincal.io.calfile import load_calibration
from kincal.io.measurements import read_measurements, write_measurements
from kincal.kinematics.convert import convert, fk_discrepancy
from kincal.kinematics.models import frame_from_xyz_rpy
from kincal.kinematics.transforms import exp_so3, matrix_to_quat, quat_to_matrix
from kincal.measurements import Measurements
from kincal.robots import builtin_names, load_robot
from tests.paths import EXAMPLES

DEG = np.pi / 180.0


def _text(s: str) -> str:
    """Console output with table borders and line wrapping flattened to single spaces."""
    return " ".join(s.split())


def _csv_rows(path):
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#")]
    return list(csv.reader(lines))


def _assert_input_error(capsys, code, *paths, fragment=None):
    out, err = capsys.readouterr()
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("kincal: error:")
    assert "Traceback" not in err + out
    if fragment:
        assert fragment in lines[0]
    for p in paths:
        assert not p.exists(), f"{p} was created"
    return lines[0]


# --------------------------------------------------------------------------------------------
# robots, show, fk
# --------------------------------------------------------------------------------------------


def test_robots_lists_builtins(capsys):
    assert main(["robots"]) == 0
    out = _text(capsys.readouterr().out)
    for name in builtin_names():
        assert name in out
    assert "zrm" in out and "dh" in out and "craig-mdh" in out


def test_show_ur5e(capsys):
    assert main(["show", "ur5e"]) == 0
    out = capsys.readouterr().out
    flat = _text(out)
    assert "ur5e" in flat and "convention: dh" in flat
    assert re.search(r"\bd1\b\s*│?\s*162\.500000\s*│?\s*mm", out)
    assert re.search(r"\ba2\b\s*│?\s*-425\.000000", out)
    assert re.search(r"\balpha1\b\s*│?\s*90\.000000\s*│?\s*deg", out)
    assert "-360.000" in flat and "360.000" in flat


def test_show_robot_file(tmp_path, capsys):
    from kincal.robots import save_robot

    r = load_robot("staubli-tx60")
    p = tmp_path / "tx.yaml"
    save_robot(r.with_model(convert(r.model, "poe")), p)
    assert main(["show", str(p)]) == 0
    out = _text(capsys.readouterr().out)
    assert "convention: poe" in out and "point3.z" in out


def test_fk_writes_columns_and_values(tmp_path, capsys):
    q_deg = np.array([[0, 0, 0, 0, 0, 0], [10, -20, 30, 40, 50, 60], [-90.5, 45.25, -120, 170, -30, 359]])
    joints = tmp_path / "joints.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n" + "\n".join(",".join(map(str, r)) for r in q_deg) + "\n")
    out = tmp_path / "poses.csv"
    assert main(["fk", "ur5e", str(joints), "-o", str(out)]) == 0
    assert "wrote 3 poses" in _text(capsys.readouterr().out)
    rows = _csv_rows(out)
    assert rows[0] == ["q1", "q2", "q3", "q4", "q5", "q6", "x", "y", "z", "qw", "qx", "qy", "qz"]
    vals = np.array(rows[1:], dtype=float)
    assert vals.shape == (3, 13)
    np.testing.assert_allclose(vals[:, :6], q_deg, atol=1e-12)
    np.testing.assert_allclose(vals[0, 6:9], [-817.2, -232.9, 62.8], atol=1e-9)
    T = load_robot("ur5e").model.fk(q_deg * DEG)
    np.testing.assert_allclose(vals[:, 6:9], T[:, :3, 3], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(vals[:, 9:], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(vals[:, 9:]), T[:, :3, :3], atol=1e-12)
    # the file is a valid measurement file
    m = read_measurements(out)
    np.testing.assert_allclose(m.q, q_deg * DEG, atol=1e-14)


# --------------------------------------------------------------------------------------------
# convert
# --------------------------------------------------------------------------------------------


def test_convert_builtin_to_hayati(tmp_path, capsys):
    out = tmp_path / "x.yaml"
    assert main(["convert", "staubli-tx60", "--to", "hayati-mdh", "-o", str(out), "--samples", "500"]) == 0
    text = _text(capsys.readouterr().out)
    m = re.search(r"largest FK discrepancy over 500 random configurations: (\S+) mm, (\S+) rad", text)
    assert m, text
    assert float(m.group(1)) < 1e-9 and float(m.group(2)) < 1e-12
    assert "zrm → hayati-mdh" in text
    back = load_robot(str(out))
    assert back.model.convention == "hayati-mdh" and back.name == "staubli-tx60"
    tx = load_robot("staubli-tx60")
    dp, dr = fk_discrepancy(tx.model, back.model, n=500, limits=tx.limits)
    assert dp < 1e-9 and dr < 1e-12
    np.testing.assert_allclose(back.limits, tx.limits, atol=1e-15)
    # identical FK to the in-memory conversion
    ref = convert(tx.model, "hayati-mdh")
    q = np.random.default_rng(0).uniform(tx.limits[:, 0], tx.limits[:, 1], (50, 6))
    np.testing.assert_allclose(back.model.fk(q), ref.fk(q), atol=1e-10)


@pytest.mark.parametrize("to", ["zrm", "poe", "dh", "craig-mdh"])
def test_convert_json_output(tmp_path, capsys, to):
    out = tmp_path / "x.json"
    assert main(["convert", "ur5e", "--to", to, "-o", str(out), "--samples", "200"]) == 0
    capsys.readouterr()
    assert json.loads(out.read_text())["convention"] == to
    ur = load_robot("ur5e")
    assert fk_discrepancy(ur.model, load_robot(str(out)).model, n=200, limits=ur.limits)[0] < 1e-9


# --------------------------------------------------------------------------------------------
# calibrate, predict, convert CAL.json
# --------------------------------------------------------------------------------------------


def _simulate(rng, robot, truth, n, noise):
    lim = robot.limits * 0.8
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, 6))
    T = truth.fk(q)
    p, R = T[:, :3, 3].copy(), T[:, :3, :3]
    if noise:
        p += rng.normal(size=p.shape) * 0.01
        R = exp_so3(rng.normal(size=(n, 3)) * 1e-4) @ R
    return Measurements(q=q, position=p, quaternion=matrix_to_quat(R))


@pytest.fixture(scope="module")
def cal_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cal")
    rng = np.random.default_rng(12)
    robot = load_robot("staubli-tx60")
    z = robot.model
    delta = rng.normal(size=len(z.error_names)) * np.where(np.array(z.error_units) == "mm", 0.1, 3e-4)
    truth = z.retract(delta).with_frames(base=frame_from_xyz_rpy([2800, -900, 150], [0.01, -0.005, 2.2]),
                                         tool=frame_from_xyz_rpy([40, 30, 100], [0.1, 0.05, 0]))
    meas, val = _simulate(rng, robot, truth, 40, True), _simulate(rng, robot, truth, 25, False)
    write_measurements(d / "meas.csv", meas)
    write_measurements(d / "val.csv", val)
    return d, robot, truth, val


def test_calibrate_predict_and_convert(cal_files, capsys):
    d, robot, truth, val = cal_files
    cal = d / "CAL.json"
    code = main(["calibrate", str(d / "meas.csv"), "--robot", "staubli-tx60", "--method", "zrm",
                 "-o", str(cal), "--validate", str(d / "val.csv")])
    out = _text(capsys.readouterr().out)
    assert code == 0
    assert "rank 30" in out and f"wrote {cal}" in out
    c = load_calibration(cal)
    model, data = c.measurement_model, c.data
    assert data["format"] == "kincal-calibration/1" and data["method"] == "zrm"
    assert data["convention"] == "zrm" and data["robot"] == "staubli-tx60"
    assert data["fit"]["converged"]
    after = data["validation"]["after"]["pos_rms"]
    assert after < 0.05 < data["validation"]["before"]["pos_rms"]
    # the loaded model predicts the (noise-free) validation poses
    T = model.fk(val.q)
    assert np.abs(T[:, :3, 3] - val.position).max() < 0.1

    pred = d / "pred.csv"
    assert main(["predict", str(cal), str(d / "val.csv"), "-o", str(pred)]) == 0
    assert "wrote 25 predicted poses" in _text(capsys.readouterr().out)
    p = read_measurements(pred)
    np.testing.assert_allclose(p.q, val.q, atol=1e-12)
    np.testing.assert_allclose(p.position, T[:, :3, 3], atol=1e-9)  # exactly the calibrated model
    np.testing.assert_allclose(quat_to_matrix(p.quaternion), T[:, :3, :3], atol=1e-12)
    assert np.abs(p.position - val.position).max() < 0.1

    conv = d / "CAL_hayati.json"
    assert main(["convert", str(cal), "--to", "hayati-mdh", "-o", str(conv), "--samples", "500"]) == 0
    text = _text(capsys.readouterr().out)
    m = re.search(r"discrepancy over 500 random configurations: (\S+) mm, (\S+) rad", text)
    assert m and float(m.group(1)) < 1e-9 and float(m.group(2)) < 1e-12
    hc = load_calibration(conv)
    hm, hdata = hc.measurement_model, hc.data
    assert hdata["convention"] == "hayati-mdh" and hdata["converted_from"] == "zrm"
    assert hm.convention == "hayati-mdh"
    np.testing.assert_allclose(hm.fk(val.q)[:, :3, 3], T[:, :3, 3], atol=1e-9)
    # predict works from the converted file too
    pred2 = d / "pred2.csv"
    assert main(["predict", str(conv), str(d / "val.csv"), "-o", str(pred2)]) == 0
    np.testing.assert_allclose(read_measurements(pred2).position, p.position, atol=1e-9)


def test_calibrate_default_method_writes_hayati_table(cal_files, capsys):
    d, robot, truth, val = cal_files
    cal = d / "CAL_default.json"
    assert main(["calibrate", str(d / "meas.csv"), "--robot", "staubli-tx60", "-o", str(cal)]) == 0
    capsys.readouterr()
    c = load_calibration(cal)
    model, data = c.measurement_model, c.data
    assert data["method"] == "zrm-mdh" and data["convention"] == "hayati-mdh"
    assert data["conversion_discrepancy"]["position_mm"] < 1e-9
    assert np.abs(model.fk(val.q)[:, :3, 3] - val.position).max() < 0.1


# --------------------------------------------------------------------------------------------
# bad inputs: exit code 2, one line, no traceback, no output file
# --------------------------------------------------------------------------------------------


@pytest.fixture()
def joints(tmp_path):
    p = tmp_path / "joints.csv"
    p.write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n10,-20,30,40,50,60\n")
    return p


def test_unknown_robot(tmp_path, capsys, joints):
    out = tmp_path / "out.csv"
    line = _assert_input_error(capsys, main(["fk", "no-such-robot", str(joints), "-o", str(out)]), out)
    assert "no-such-robot" in line and "ur5e" in line
    y = tmp_path / "out.yaml"
    _assert_input_error(capsys, main(["convert", "no-such-robot", "--to", "poe", "-o", str(y)]), y)
    _assert_input_error(capsys, main(["show", "no-such-robot"]))
    c = tmp_path / "CAL.json"
    _assert_input_error(capsys, main(["calibrate", str(joints), "--robot", "no-such-robot", "-o", str(c)]), c)


def test_missing_files(tmp_path, capsys):
    missing = tmp_path / "missing.csv"
    out = tmp_path / "out.csv"
    line = _assert_input_error(capsys, main(["fk", "ur5e", str(missing), "-o", str(out)]), out)
    assert str(missing) in line and "not found" in line
    y = tmp_path / "x.yaml"
    _assert_input_error(capsys, main(["convert", str(tmp_path / "nope.yaml"), "--to", "poe", "-o", str(y)]), y,
                        fragment="not found")
    c = tmp_path / "CAL.json"
    _assert_input_error(capsys, main(["calibrate", str(missing), "--robot", "ur5e", "-o", str(c)]), c,
                        fragment=str(missing))
    _assert_input_error(capsys, main(["predict", str(tmp_path / "nope.json"), str(missing), "-o", str(out)]), out,
                        fragment="not found")


def test_wrong_joint_count_csv(tmp_path, capsys):
    j5 = tmp_path / "j5.csv"
    j5.write_text("q1,q2,q3,q4,q5\n0,0,0,0,0\n10,-20,30,40,50\n")
    out = tmp_path / "out.csv"
    line = _assert_input_error(capsys, main(["fk", "ur5e", str(j5), "-o", str(out)]), out)
    assert str(j5) in line and "6" in line and "5" in line
    m5 = tmp_path / "m5.csv"
    m5.write_text("q1,q2,q3,q4,q5,x,y,z\n" + "\n".join(f"{i},{-i},{2 * i},0,{i},1,2,3" for i in range(10, 60, 5)) + "\n")
    c = tmp_path / "CAL.json"
    _assert_input_error(capsys, main(["calibrate", str(m5), "--robot", "ur5e", "-o", str(c)]), c,
                        fragment=str(m5))


def test_nan_in_csv(tmp_path, capsys, cal_files):
    jn = tmp_path / "jnan.csv"
    jn.write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n10,-20,nan,40,50,60\n")
    out = tmp_path / "out.csv"
    line = _assert_input_error(capsys, main(["fk", "ur5e", str(jn), "-o", str(out)]), out)
    assert "line 3" in line and "q3" in line
    # a NaN in a measurement file given to calibrate
    d = cal_files[0]
    rows = (d / "meas.csv").read_text().splitlines()
    k = next(i for i, r in enumerate(rows) if r.startswith("q1")) + 5
    fields = rows[k].split(",")
    fields[7] = "NaN"  # y
    rows[k] = ",".join(fields)
    bad = tmp_path / "meas_nan.csv"
    bad.write_text("\n".join(rows) + "\n")
    c = tmp_path / "CAL.json"
    line = _assert_input_error(capsys, main(["calibrate", str(bad), "--robot", "staubli-tx60", "-o", str(c)]), c)
    assert f"line {k + 1}" in line and "column y" in line
    # and a NaN in the joints given to predict
    from kincal.calibration.calibrate import calibrate
    from kincal.io.calfile import save_calibration

    cal = tmp_path / "CAL.json"
    save_calibration(calibrate(cal_files[1], read_measurements(d / "meas.csv"), "zrm"), cal)
    _assert_input_error(capsys, main(["predict", str(cal), str(jn), "-o", str(out)]), out, fragment="line 3")


def test_import_commands_write_measurement_csv(tmp_path):

    from kincal.cli import main
    from kincal.io.measurements import read_measurements

    ex = EXAMPLES
    out = tmp_path / "t.csv"
    assert main(["import", "tracker", str(ex / "tracker_export.csv"), str(ex / "joints_for_tracker.csv"),
                 "-o", str(out), "--robot", "staubli-tx60"]) == 0
    m = read_measurements(out, n_joints=6)
    assert m.full_pose and m.n_poses == 7 and m.sigma_p is not None
    out2 = tmp_path / "s.csv"
    assert main(["import", "smr", str(ex / "three_smr.csv"), "-o", str(out2)]) == 0
    assert read_measurements(out2).full_pose


def test_import_wrong_joint_count_fails_cleanly(tmp_path, capsys):
    from kincal.cli import main

    ex = EXAMPLES
    bad = tmp_path / "j.csv"
    bad.write_text("Point,q1,q2,q3\nP01,0,0,0\n")
    out = tmp_path / "t.csv"
    assert main(["import", "tracker", str(ex / "tracker_export.csv"), str(bad), "-o", str(out),
                 "--robot", "staubli-tx60"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("kincal: error:") and "j.csv" in err[0]
    assert not out.exists()


def test_simulate_unreachable_region_fails_cleanly(tmp_path, capsys):
    from kincal.cli import main

    out = tmp_path / "m.csv"
    code = main(["simulate", "--robot", "staubli-tx60", "--poses", "5", "-o", str(out),
                 "--region", "cube:5000,0,0,50"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("kincal: error:") and "region" in err[0]
    assert not out.exists()


def test_simulate_writes_measurements_validation_and_truth(tmp_path):
    import json

    from kincal.cli import main
    from kincal.io.measurements import read_measurements

    out = tmp_path / "m.csv"
    assert main(["simulate", "--robot", "staubli-tx60", "--poses", "12", "--validation", "5", "--seed", "4",
                 "-o", str(out), "--truth", str(tmp_path / "t.json"), "--no-orientation"]) == 0
    m = read_measurements(out, n_joints=6)
    assert m.n_poses == 12 and not m.full_pose
    assert read_measurements(tmp_path / "m-val.csv", n_joints=6).n_poses == 5
    assert json.loads((tmp_path / "t.json").read_text())["seed"] is not None
