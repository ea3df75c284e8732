"""Controller joints (issue 8): the robot file's ``controller`` map and its use at every edge.

Every ``q1..qN`` column kincal reads is a controller reading and every joint value it writes
is a controller command; models work in their own joint variables,
``q_model = coupling · (sign · q_controller) + offset``.
"""

from __future__ import annotations

import copy
import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import yaml

from kincal.calibration.calibrate import calibrate
from kincal.calibration.identify import error_statistics, levenberg_marquardt
from kincal.cli import main
from kincal.errors import KincalInputError
from kincal.io.calfile import load_calibration
from kincal.io.measurements import write_measurements
from kincal.kinematics.convert import convert
from kincal.kinematics.transforms import quat_to_matrix
from kincal.robots import JointMap, load_robot, robot_from_dict, robot_to_dict, save_robot
from kincal.robots.workspace import Region
from kincal.sim.experiment import _truth_meas, true_model_at_commanded
from kincal.sim.simulate import simulate_sets
from kincal.sim.truth import truth_from_dict

DEG = np.pi / 180.0
FANUC = "fanuc-r2000ic-165f"
# A region the R-2000iC reaches comfortably (base frame, mm): in front of the arm, at J2/J3 height.
FANUC_REGION = Region(centre=(1800.0, 0.0, 1200.0), side=1200.0)


def _read_csv(path) -> pd.DataFrame:
    return pd.read_csv(path, comment="#")


def _coupled_wrist(**controller) -> dict:
    """The TX60 with a coupled wrist: J6's reading includes J5's motion (gear coupling 1:-0.5),
    J4 turning the other way and J2 with a 90° zero offset."""
    d = copy.deepcopy(robot_to_dict(load_robot("staubli-tx60")))
    d["name"] = "tx60-coupled"
    d["controller"] = controller or {
        "sign": {"J4": -1},
        "offset": {"J2": 90},
        "coupling": [[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0],
                     [0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 1, 0], [0, 0, 0, 0, -0.5, 1]],
    }
    return d


# --------------------------------------------------------------------------------------------
# the map itself
# --------------------------------------------------------------------------------------------


def test_identity_when_absent():
    for name in ("staubli-tx60", "ur5e", "kuka-kr6-r900"):
        r = load_robot(name)
        assert r.controller.is_identity
        q = np.random.default_rng(0).uniform(-3, 3, (7, 6))
        np.testing.assert_array_equal(r.to_model_joints(q), q)
        np.testing.assert_array_equal(r.to_controller_joints(q), q)
        assert "controller" not in robot_to_dict(r)


def test_fanuc_map_is_the_ros_industrial_correction():
    r = load_robot(FANUC)
    qc = np.deg2rad([[10, 20, -30, 40, 50, 60]])
    qm = r.to_model_joints(qc)
    np.testing.assert_allclose(qm, np.deg2rad([[10, 20, -10, 40, 50, 60]]), rtol=0, atol=1e-15)
    # (n,) input is accepted and gives (1, n)
    np.testing.assert_array_equal(r.to_model_joints(qc[0]), qm)
    # integer coupling: the inverse is exact, not merely close
    q = np.random.default_rng(1).uniform(-7, 7, (1000, 6))
    np.testing.assert_array_equal(r.to_controller_joints(r.to_model_joints(q))[:, [0, 1, 3, 4, 5]], q[:, [0, 1, 3, 4, 5]])
    np.testing.assert_allclose(r.to_controller_joints(r.to_model_joints(q)), q, rtol=0, atol=4e-15)


@pytest.mark.parametrize("seed", range(5))
def test_random_maps_round_trip(seed):
    rng = np.random.default_rng(seed)
    jt = ("R", "R", "P", "R", "R", "R")
    coupling = np.eye(6) + np.where(np.array(jt)[:, None] == np.array(jt)[None, :], rng.normal(0, 0.3, (6, 6)), 0)
    jm = JointMap(rng.choice([-1.0, 1.0], 6), rng.uniform(-1, 1, 6), coupling, jt)
    q = rng.uniform(-5, 5, (200, 6))
    qm = jm.to_model(q)
    np.testing.assert_allclose(qm, q @ (coupling @ np.diag(jm.sign)).T + jm.offset, rtol=0, atol=1e-12)
    np.testing.assert_allclose(jm.to_controller(qm), q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(jm.to_model(jm.to_controller(q)), q, rtol=0, atol=1e-11)


def test_joint_map_rejects_bad_values():
    jt = ("R",) * 3
    with pytest.raises(ValueError, match="singular"):
        JointMap(np.ones(3), np.zeros(3), [[1, 0, 0], [1, 0, 0], [0, 0, 1]], jt)
    with pytest.raises(ValueError, match="sign"):
        JointMap([1, 2, 1], np.zeros(3), np.eye(3), jt)
    with pytest.raises(ValueError, match="3×3"):
        JointMap(np.ones(3), np.zeros(3), np.eye(2), jt)
    with pytest.raises(ValueError, match="finite"):
        JointMap(np.ones(3), [0, np.nan, 0], np.eye(3), jt)
    with pytest.raises(ValueError, match="prismatic"):
        JointMap(np.ones(3), np.zeros(3), [[1, 0, 0], [0, 1, 0], [0, 1, 1]], ("R", "R", "P"))
    with pytest.raises(ValueError, match="shape"):
        JointMap.identity(jt).to_model(np.zeros((4, 2)))


# --------------------------------------------------------------------------------------------
# the robot file
# --------------------------------------------------------------------------------------------


def test_coupled_wrist_file_reads_as_written(tmp_path):
    p = tmp_path / "coupled.yaml"
    p.write_text(yaml.safe_dump(_coupled_wrist()), encoding="utf-8")
    r = load_robot(str(p))
    qc = np.deg2rad([[10, -20, 30, 40, 50, 60]])
    expected = np.deg2rad([[10, -20 + 90, 30, -40, 50, 60 - 0.5 * 50]])
    np.testing.assert_allclose(r.to_model_joints(qc), expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.to_controller_joints(expected), qc, rtol=0, atol=1e-15)


@pytest.mark.parametrize("ext", ["yaml", "json"])
def test_save_and_load_keep_the_map(tmp_path, ext):
    p = tmp_path / f"coupled.{ext}"
    p.write_text(yaml.safe_dump(_coupled_wrist()), encoding="utf-8") if ext == "yaml" else \
        p.write_text(json.dumps(_coupled_wrist()), encoding="utf-8")
    r = load_robot(str(p))
    out = tmp_path / f"again.{ext}"
    save_robot(r, out)
    text = out.read_text(encoding="utf-8")
    data = json.loads(text) if ext == "json" else yaml.safe_load(text)  # read back by a non-kincal reader
    assert data["controller"]["sign"] == [1, 1, 1, -1, 1, 1]
    assert data["controller"]["offset"] == [0, 90, 0, 0, 0, 0]
    assert data["controller"]["coupling"][5] == [0, 0, 0, 0, -0.5, 1]
    back = load_robot(str(out))
    for a in ("sign", "offset", "coupling", "C", "C_inv"):
        np.testing.assert_array_equal(getattr(back.controller, a), getattr(r.controller, a))
    # a converted / calibrated model keeps the map
    conv = r.with_model(convert(r.model, "hayati-mdh"))
    np.testing.assert_array_equal(robot_from_dict(robot_to_dict(conv)).controller.C, r.controller.C)


def test_offsets_in_the_files_angle_unit():
    deg_file = _coupled_wrist(offset=[0, 90, 0, 0, 0, 0])
    assert robot_from_dict(deg_file).controller.offset[1] == pytest.approx(np.pi / 2, abs=1e-15)
    rad_file = _coupled_wrist(offset=[0, float(np.pi / 2), 0, 0, 0, 0])
    rad_file["units"] = {"length": "mm", "angle": "rad"}
    for j in rad_file["joints"]:
        j["limits"] = [x * DEG for x in j["limits"]]
    r = robot_from_dict(rad_file)
    assert r.controller.offset[1] == pytest.approx(np.pi / 2, abs=1e-15)
    assert robot_to_dict(r)["controller"]["offset"] == [0, 90, 0, 0, 0, 0]  # written in mm / deg


@pytest.mark.parametrize(("controller", "key", "fragment"), [
    ({"coupling": [[1, 0, 0, 0, 0, 0]] * 6}, "controller.coupling", "singular"),
    ({"coupling": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}, "controller.coupling", "6×6"),
    ({"coupling": [[1, 0, 0, 0, 0, 0]] * 5 + [[0, 0, 0, 0, 1]]}, "controller.coupling[6]", "expected 6 numbers"),
    ({"coupling": [[1, 0, 0, 0, 0, 0]] * 5 + [[0, 0, 0, 0, 0, float("nan")]]}, "controller.coupling[6][6]",
     "finite"),
    ({"coupling": [[1e-9, 0, 0, 0, 0, 0]] + [list(r) for r in np.eye(6)[1:].astype(int).tolist()]},
     "controller.coupling", "nearly singular"),
    ({"coupling": "identity"}, "controller.coupling", "6×6"),
    ({"sign": [1, 1, -1]}, "controller.sign", "6 values"),
    ({"sign": {"J4": 2}}, "controller.sign.J4", "1 or -1"),
    ({"sign": {"J7": -1}}, "controller.sign.J7", "no joint"),
    ({"offset": {"J2": float("inf")}}, "controller.offset.J2", "finite"),
    ({"offset": {"J2": 1e6}}, "controller.offset.J2", "implausibly large"),
    ({"offset": "90"}, "controller.offset", "list of 6"),
    ({"coupling_matrix": []}, "controller.coupling_matrix", "did you mean 'coupling'"),
    ([1, 2], "controller", "mapping"),
])
def test_bad_controller_maps_are_rejected(tmp_path, controller, key, fragment):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(_coupled_wrist() | {"controller": controller}),
                 encoding="utf-8")
    with pytest.raises(KincalInputError) as ei:
        load_robot(str(p))
    assert ei.value.key == key, str(ei.value)
    assert fragment in str(ei.value) and str(p) in str(ei.value)
    assert main(["show", str(p)]) == 2


def test_limits_apply_to_controller_values():
    r = load_robot(FANUC)
    # J2 = 70°, J3 = 170° (controller) is inside both ranges; its model J3 = 240° is not
    qc = np.deg2rad([[0, 70, 170, 0, 0, 0]])
    assert r.within_limits(qc).all()
    assert not r.within_limits(r.to_model_joints(qc)).all()
    assert not r.within_limits(np.deg2rad([[0, 0, -140, 0, 0, 0]])).all()


# --------------------------------------------------------------------------------------------
# the edges: fk, simulate, calibrate, predict
# --------------------------------------------------------------------------------------------


def test_fk_reads_and_writes_controller_values(tmp_path, capsys):
    p = tmp_path / "coupled.yaml"
    p.write_text(yaml.safe_dump(_coupled_wrist()), encoding="utf-8")
    r = load_robot(str(p))
    q_deg = np.array([[0, 0, 0, 0, 0, 0], [10, -20, 30, 40, 50, 60], [-90.5, 45.25, -120, 170, -30, 200]])
    joints = tmp_path / "joints.csv"
    pd.DataFrame(q_deg, columns=[f"q{i}" for i in range(1, 7)]).to_csv(joints, index=False)
    out = tmp_path / "poses.csv"
    assert main(["fk", str(p), str(joints), "-o", str(out)]) == 0
    df = _read_csv(out)
    np.testing.assert_allclose(df[[f"q{i}" for i in range(1, 7)]].to_numpy(), q_deg, atol=1e-12)
    T = r.model.fk(r.to_model_joints(q_deg * DEG))
    np.testing.assert_allclose(df[["x", "y", "z"]].to_numpy(), T[:, :3, 3], atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(df[["qw", "qx", "qy", "qz"]].to_numpy()), T[:, :3, :3], atol=1e-12)
    # the map moves the flange: without it the poses differ
    assert np.abs(df[["x", "y", "z"]].to_numpy() - r.model.fk(q_deg * DEG)[:, :3, 3]).max() > 100


def test_simulated_joints_are_controller_values():
    r = load_robot(FANUC)
    (meas,), truth = simulate_sets(r, [40], seed=3, region=FANUC_REGION)
    assert r.within_limits(meas.q).all()  # sampled within the controller's limits
    # the noise-free poses of the true arm at the model joints those readings command
    T = truth.rig.tracker_T_base @ truth.target_model().fk(r.to_model_joints(meas.q) + truth.joint_offsets)
    np.testing.assert_allclose(truth.true_poses(meas.q), T, atol=1e-9)
    assert np.linalg.norm(meas.position - T[:, :3, 3], axis=1).max() < 0.1  # tracker noise only
    # the target region holds for the model joints, not for the raw readings
    base_pts = r.model.with_frames(tool=truth.rig.flange_T_target).fk(r.to_model_joints(meas.q))[:, :3, 3]
    assert FANUC_REGION.contains(base_pts).all()
    assert not FANUC_REGION.contains(
        r.model.with_frames(tool=truth.rig.flange_T_target).fk(meas.q)[:, :3, 3]).all()
    # the truth round-trips with the map
    back = truth_from_dict(json.loads(json.dumps(truth.to_dict())))
    np.testing.assert_array_equal(back.robot.controller.C, r.controller.C)
    np.testing.assert_allclose(back.true_poses(meas.q), truth.true_poses(meas.q), atol=1e-9)


def test_calibrate_fanuc_from_controller_joints_reaches_the_noise_floor():
    r = load_robot(FANUC)
    (cal, test), truth = simulate_sets(r, [60, 40], seed=11, region=FANUC_REGION)
    res = calibrate(r, cal, method="zrm")
    assert res.fit.converged
    test_model = r.model_measurements(_truth_meas(truth, test))  # noise-free, model joints
    after = error_statistics(res.model, test_model, frame=res.tracker_T_base)["pos_mean"]
    before = error_statistics(res.before, test_model, frame=res.tracker_T_base)["pos_mean"]
    # noise floor: the same fit started from the true arm
    fit = levenberg_marquardt(convert(true_model_at_commanded(truth), "zrm"), r.model_measurements(cal),
                              res.analysis.kept)
    floor = error_statistics(fit.model, test_model, frame=res.tracker_T_base)["pos_mean"]
    assert before > 0.5
    assert after <= 1.05 * floor + 1e-4, (before, after, floor)
    # reading the controller's J3 as the model's joint variable cannot fit at all
    wrong = calibrate(replace(r, controller=None), cal, method="zrm")
    assert wrong.fit_stats["after"]["pos_mean"] > 50 * res.fit_stats["after"]["pos_mean"]


def test_cli_simulate_calibrate_predict_fanuc(tmp_path, capsys):
    meas, truth_p, cal_p = tmp_path / "meas.csv", tmp_path / "truth.json", tmp_path / "cal.json"
    assert main(["simulate", "--robot", FANUC, "--poses", "60", "--seed", "5", "--region", "cube:1800,0,1200,1200",
                 "-o", str(meas), "--truth", str(truth_p)]) == 0
    r = load_robot(FANUC)
    df = _read_csv(meas)
    qc = df[[f"q{i}" for i in range(1, 7)]].to_numpy() * DEG
    assert r.within_limits(qc).all()
    assert main(["calibrate", str(meas), "--robot", FANUC, "--method", "zrm-mdh", "-o", str(cal_p)]) == 0
    capsys.readouterr()
    d = json.loads(cal_p.read_text(encoding="utf-8"))
    assert d["robot_file"]["controller"]["coupling"][2] == [0, 1, 1, 0, 0, 0]
    assert d["nominal_robot_file"]["controller"] == d["robot_file"]["controller"]
    assert d["fit_stats"]["after"]["pos_rms"] < 0.1
    # predict: controller joints in, controller joints out, poses from the model joints
    joints = tmp_path / "joints.csv"
    df[[f"q{i}" for i in range(1, 7)]].iloc[:10].to_csv(joints, index=False)
    poses = tmp_path / "poses.csv"
    assert main(["predict", str(cal_p), str(joints), "-o", str(poses)]) == 0
    out = _read_csv(poses)
    np.testing.assert_allclose(out[[f"q{i}" for i in range(1, 7)]].to_numpy(),
                               df[[f"q{i}" for i in range(1, 7)]].iloc[:10].to_numpy(), atol=1e-12)
    c = load_calibration(cal_p)
    np.testing.assert_array_equal(c.robot.controller.C, r.controller.C)
    np.testing.assert_array_equal(c.nominal_robot.controller.C, r.controller.C)
    # predictions match the measurements to the noise
    err = np.linalg.norm(out[["x", "y", "z"]].to_numpy() - df[["x", "y", "z"]].iloc[:10].to_numpy(), axis=1)
    assert err.max() < 0.2
    # analyze works on the same file (controller joints converted before the analysis)
    assert main(["analyze", str(meas), "--robot", FANUC]) == 0
    assert "found 30" in " ".join(capsys.readouterr().out.split())


def test_calibrate_warns_on_controller_limits(tmp_path, capsys):
    r = load_robot(FANUC)
    (meas,), _ = simulate_sets(r, [40], seed=2, region=FANUC_REGION)
    # controller J3 = 179° is inside its range though model J3 = J2 + J3 may not be
    q = np.array(meas.q)
    q[0, 2] = 179 * DEG
    q[1, 2] = -140 * DEG  # outside
    path = tmp_path / "meas.csv"
    write_measurements(path, replace(meas, q=q))
    assert main(["analyze", str(path), "--robot", FANUC]) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert "column q3" in err and "-140.000 deg is outside" in err and "(1 row(s) outside limits)" in err


def test_show_prints_the_map_only_when_there_is_one(capsys):
    assert main(["show", FANUC]) == 0
    raw = capsys.readouterr().out
    out = " ".join(raw.split())
    assert "q_model = C · q_controller + offset" in out and "limits apply to controller values" in out
    assert "J3\t0\t1\t1\t0\t0\t0\t0\tdeg" in raw.splitlines()
    assert main(["show", "staubli-tx60"]) == 0
    assert "q_controller" not in capsys.readouterr().out
