"""Exports (``kincal export``): every file read back by a tool that is not kincal, FK parity checked.

References used here are independent of kincal's code: the forward kinematics of the table and
of the UR description's kinematics file are re-derived below from their published formulas
(plain numpy), URDFs are evaluated by yourdfpy, and the UR5e numbers are UR's own published DH
table and the ``config/ur5e/default_kinematics.yaml`` of Universal Robots' ROS 2 description.
"""

from __future__ import annotations

import csv
import json
import re
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest
import yaml
import yourdfpy

from kincal.calibration.calibrate import calibrate
from kincal.cli import main
from kincal.errors import KincalInputError
from kincal.io.calfile import save_calibration
from kincal.io.exports import (
    TABLE_COLUMNS,
    UR_LINKS,
    export,
    load_export_source,
    read_back_discrepancy,
    ur_kinematics,
    write_urdf,
)
from kincal.robots import Robot, builtin_names, load_robot, robot_from_dict, robot_to_dict
from kincal.sim.simulate import simulate_sets

DEG = np.pi / 180.0
N_CONFIGS = 100


# --------------------------------------------------------------------------------------------
# independent references: elementary transforms and the formulas of each file format
# --------------------------------------------------------------------------------------------


def _rot(axis, t):
    c, s = np.cos(t), np.sin(t)
    T = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def _trans(x=0.0, y=0.0, z=0.0):
    T = np.eye(4)
    T[:3, 3] = x, y, z
    return T


def _xyz_rpy(x, y, z, roll, pitch, yaw):
    """URDF / kincal frame: translation, then R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return _trans(x, y, z) @ _rot("z", yaw) @ _rot("y", pitch) @ _rot("x", roll)


def _configs(robot, n=N_CONFIGS, seed=7):
    """Model joint values (rad / mm) of random controller readings within the robot's limits."""
    rng = np.random.default_rng(seed)
    return robot.to_model_joints(rng.uniform(robot.limits[:, 0], robot.limits[:, 1], size=(n, robot.n_joints)))


def _pos_err(A, B):
    return float(np.linalg.norm(A[..., :3, 3] - B[..., :3, 3], axis=-1).max())


def _rot_err(A, B):
    return float(np.abs(A[..., :3, :3] - B[..., :3, :3]).max())


# --------------------------------------------------------------------------------------------
# calibrated robots (CAL.json), seeded
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cals(tmp_path_factory):
    """CAL.json files: UR5e (zrm-mdh and zrm), TX60 (zrm-mdh, zrm) and the paper's non-rigid T0."""
    d = tmp_path_factory.mktemp("cals")
    out = {}
    for name, method, seed in [("ur5e", "zrm-mdh", 3), ("ur5e", "zrm", 4), ("staubli-tx60", "zrm-mdh", 5),
                               ("staubli-tx60", "zrm", 6), ("staubli-tx60", "paper-zrm-mdh", 7)]:
        robot = load_robot(name)
        (meas,), _ = simulate_sets(robot, [40], seed=seed)
        path = d / f"{name}-{method}.json"
        save_calibration(calibrate(robot, meas, method), path)
        out[f"{name}-{method}"] = path
    ur5e = load_robot("ur5e")
    (meas,), _ = simulate_sets(ur5e, [40], seed=8, orientation=False)
    save_calibration(calibrate(ur5e, meas, "zrm-mdh"), d / "ur5e-positions.json")
    out["ur5e-positions"] = d / "ur5e-positions.json"
    return out


def _rigid_cal_keys():
    return ["ur5e-zrm-mdh", "ur5e-zrm", "staubli-tx60-zrm-mdh", "staubli-tx60-zrm"]


# --------------------------------------------------------------------------------------------
# table
# --------------------------------------------------------------------------------------------


def _table_fk(df: pd.DataFrame, convention: str, q: np.ndarray) -> np.ndarray:
    """FK of the table's rows, from the formula in docs/exports.md (not from kincal's models)."""
    rows = df[df["convention"] == convention]
    base = rows[rows["kind"] == "base"].iloc[0]
    tool = rows[rows["kind"] == "tool"].iloc[0]
    links = rows[rows["kind"].isin(["revolute", "prismatic"])]

    def frame(r):
        return _xyz_rpy(r.x_mm, r.y_mm, r.z_mm, r.roll_deg * DEG, r.pitch_deg * DEG, r.yaw_deg * DEG)

    out = np.empty((len(q), 4, 4))
    for k, qk in enumerate(q):
        T = frame(base)
        for i, (_, r) in enumerate(links.iterrows()):
            rev = r.kind == "revolute"
            beta = 0.0 if convention == "dh" else r.beta_deg * DEG
            T = (T @ _rot("z", r.theta_deg * DEG + (qk[i] if rev else 0.0)) @ _trans(z=r.d_mm + (0.0 if rev else qk[i]))
                 @ _trans(x=r.a_mm) @ _rot("x", r.alpha_deg * DEG) @ _rot("y", beta))
        out[k] = T @ frame(tool)
    return out


def _check_clean_csv(path):
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    assert lines[0] == ",".join(TABLE_COLUMNS)  # header first, no comments
    assert not any(ln.startswith("#") for ln in lines)
    number = re.compile(r"^-?\d+(\.\d{1,9})?$")
    for row in csv.DictReader(text.splitlines()):
        for col in TABLE_COLUMNS[3:]:
            cell = row[col]
            # empty, or a plain decimal with at most 9 places, no trailing zeros, never "-0"
            assert cell == "" or number.match(cell), (col, cell)
            assert cell != "-0" and not re.search(r"\.\d*0$", cell), (col, cell)


@pytest.mark.parametrize("name", builtin_names())
def test_table_of_builtin_reads_back_with_pandas_and_matches_fk(name, tmp_path):
    robot = load_robot(name)
    path = tmp_path / "table.csv"
    notes = export(robot, "table", path)
    # only a robot with a controller joint map (the FANUC's J2/J3 coupling) gets a note
    assert len(notes) == (0 if robot.controller.is_identity else 1)
    assert all("controller joint map" in n for n in notes)
    _check_clean_csv(path)
    df = pd.read_csv(path)
    assert tuple(df.columns) == TABLE_COLUMNS
    # both tables: every built-in's parallel axes are exactly parallel, so standard DH is exact here
    assert set(df["convention"]) == {"hayati-mdh", "dh"}
    for conv in ("hayati-mdh", "dh"):
        rows = df[df["convention"] == conv]
        kinds = ["revolute" if t == "R" else "prismatic" for t in robot.model.joint_types]
        assert list(rows["kind"]) == ["base"] + kinds + ["tool"]
        assert list(rows["name"]) == ["base", *robot.joint_names, "tool"]
        q = _configs(robot)
        T = _table_fk(df, conv, q)
        assert _pos_err(T, robot.model.fk(q)) < 1e-9
        assert _rot_err(T, robot.model.fk(q)) < 1e-12
    assert df[df["convention"] == "dh"]["beta_deg"].isna().all()


def test_ur5e_table_is_urs_published_dh_table(tmp_path):
    path = tmp_path / "ur5e.csv"
    export(load_robot("ur5e"), "table", path)
    df = pd.read_csv(path)
    dh = df[(df["convention"] == "dh") & (df["kind"] == "revolute")]
    # Universal Robots' UR5e DH parameters (mm, deg)
    np.testing.assert_array_equal(dh["d_mm"], [162.5, 0, 0, 133.3, 99.7, 99.6])
    np.testing.assert_array_equal(dh["a_mm"], [0, -425, -392.2, 0, 0, 0])
    np.testing.assert_array_equal(dh["alpha_deg"], [90, 0, 0, 90, -90, 0])
    np.testing.assert_array_equal(dh["theta_deg"], [0] * 6)


def test_table_of_an_arm_with_a_prismatic_joint(tmp_path):
    robot = _prismatic_robot()
    path = tmp_path / "rpr.csv"
    export(robot, "table", path)
    _check_clean_csv(path)
    df = pd.read_csv(path)
    assert list(df[df["convention"] == "hayati-mdh"]["kind"]) == ["base", "revolute", "prismatic", "revolute", "tool"]
    q = _configs(robot)
    for conv in set(df["convention"]):
        # a base frame with arbitrary angles: its rounding to 1e-9 deg is what moves the tool
        assert _pos_err(_table_fk(df, conv, q), robot.model.fk(q)) < 1e-7, conv


def test_table_numbers_are_clean(tmp_path):
    r = load_robot("ur5e")
    d = robot_to_dict(r)
    d["joints"][5]["d"] = 99.6999999999  # float noise as a fit or a unit conversion leaves it
    d["joints"][4]["a"] = -1e-10         # would print as -0.000000
    d["joints"][2]["alpha"] = 1e-12
    path = tmp_path / "t.csv"
    export(robot_from_dict(d), "table", path)
    rows = list(csv.DictReader(path.read_text(encoding="utf-8").splitlines()))
    dh = [x for x in rows if x["convention"] == "dh" and x["kind"] == "revolute"]
    assert dh[5]["d_mm"] == "99.7" and dh[4]["a_mm"] == "0" and dh[2]["alpha_deg"] == "0"
    assert dh[0]["d_mm"] == "162.5" and dh[2]["a_mm"] == "-392.2" and dh[4]["alpha_deg"] == "-90"


@pytest.mark.parametrize("key", _rigid_cal_keys())
def test_table_of_calibration_omits_dh_and_matches_fk_within_rounding(key, cals, tmp_path):
    src = load_export_source(cals[key])
    robot, nominal = src.robot, src.nominal
    path = tmp_path / "table.csv"
    notes = export(robot, "table", path, reference=nominal)
    _check_clean_csv(path)
    df = pd.read_csv(path)
    # calibrated J2/J3 are nearly, not exactly, parallel: DH would need a huge d2, so it is left out
    assert set(df["convention"]) == {"hayati-mdh"}
    assert len(notes) == 1 and "axes 2 and 3" in notes[0] and "d2 =" in notes[0]
    hay = df[df["kind"] == "revolute"]
    assert (hay["beta_deg"] != 0).sum() >= 1  # the Hayati form carries the parallel-axis tilt
    assert hay.loc[hay["beta_deg"] != 0, "d_mm"].eq(0).all()
    # signs follow the nominal table: calibrated values stay near the nominal ones
    nom = pd.read_csv(_write(tmp_path / "nominal.csv", nominal))
    nom = nom[(nom["convention"] == "hayati-mdh") & (nom["kind"] == "revolute")]
    assert np.abs(hay["a_mm"].to_numpy() - nom["a_mm"].to_numpy()).max() < 2.0
    assert np.abs(hay["theta_deg"].to_numpy() - nom["theta_deg"].to_numpy()).max() < 1.0
    q = _configs(robot)
    T, ref = _table_fk(df, "hayati-mdh", q), robot.model.fk(q)
    # 1e-9 mm and 1e-9 deg: the rounding moves the tool by ~1e-8 mm (measured 0.7e-8 to 1.5e-8)
    assert _pos_err(T, ref) < 1e-7
    assert 1e-11 < read_back_discrepancy(robot, "table", path)[0] < 1e-7


def _write(path, robot):
    export(robot, "table", path)
    return path


# --------------------------------------------------------------------------------------------
# robot file
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("ext", [".yaml", ".json"])
@pytest.mark.parametrize("src", ["staubli-tx60", "kuka-kr6-r900", "ur5e-zrm-mdh", "staubli-tx60-zrm"])
def test_robot_file_reads_back_to_the_same_fk(src, ext, cals, tmp_path):
    robot = load_export_source(cals[src] if src in cals else src).robot
    path = tmp_path / f"robot{ext}"
    export(robot, "robot", path)
    text = path.read_text(encoding="utf-8")
    d = json.loads(text) if ext == ".json" else yaml.safe_load(text)
    assert d["format"] == "kincal-robot/1" and d["convention"] == robot.model.convention
    assert [j["name"] for j in d["joints"]] == list(robot.joint_names)
    if src in cals:
        assert "calibrated by kincal" in d["source"]
    back = load_robot(path)
    q = _configs(robot)
    assert _pos_err(back.model.fk(q), robot.model.fk(q)) < 1e-9
    np.testing.assert_allclose(back.limits, robot.limits, atol=1e-12)


# --------------------------------------------------------------------------------------------
# URDF
# --------------------------------------------------------------------------------------------


def _prismatic_robot() -> Robot:
    return robot_from_dict({
        "format": "kincal-robot/1", "name": "rpr-test", "convention": "dh", "units": {"length": "mm", "angle": "deg"},
        "base": {"xyz": [10, -20, 30], "rpy": [5, -3, 40]}, "tool": {"xyz": [0, 15, 80], "rpy": [0, 90, 0]},
        "joints": [
            {"name": "turn", "type": "revolute", "limits": [-170, 170], "theta": 0, "d": 300, "a": 50, "alpha": -90},
            {"name": "slide", "type": "prismatic", "limits": [-200, 400], "theta": -90, "d": 100, "a": 0, "alpha": 90},
            {"name": "wrist", "type": "revolute", "limits": [-350, 350], "theta": 30, "d": 60, "a": 20, "alpha": 0},
        ]})


def _urdf_sources():
    return builtin_names() + ["ur5e-zrm-mdh", "ur5e-zrm", "staubli-tx60-zrm", "rpr-test"]


@pytest.mark.parametrize("src", _urdf_sources())
def test_urdf_matches_kincal_fk_in_yourdfpy(src, cals, tmp_path):
    if src == "rpr-test":
        robot = _prismatic_robot()
    else:
        robot = load_export_source(cals[src] if src in cals else src).robot
    path = tmp_path / "robot.urdf"
    assert len(export(robot, "urdf", path)) == (0 if robot.controller.is_identity else 1)
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    assert urdf.actuated_joint_names == list(robot.joint_names)
    si = np.where(np.array(robot.model.joint_types) == "P", 1e-3, 1.0)  # URDF prismatic joints move in m
    q = _configs(robot)
    worst_p = worst_r = 0.0
    for qk in q:
        urdf.update_cfg(qk * si)
        T = np.array(urdf.get_transform("tool0", "world"))
        T[:3, 3] *= 1000.0
        ref = robot.model.fk(qk[None])[0]
        worst_p, worst_r = max(worst_p, _pos_err(T, ref)), max(worst_r, _rot_err(T, ref))
    assert worst_p <= 1e-9, worst_p
    assert worst_r <= 1e-12, worst_r
    # the flange sits before the tool, as kincal's flange_T_tool
    urdf.update_cfg(q[0] * si)
    F = np.array(urdf.get_transform("flange", "world"))
    F[:3, 3] *= 1000.0
    np.testing.assert_allclose(F @ robot.model.tool, robot.model.fk(q[:1])[0], atol=1e-9)


def test_urdf_structure_with_xml_etree(tmp_path):
    robot = _prismatic_robot()
    path = tmp_path / "rpr.urdf"
    write_urdf(robot, path)
    root = ET.parse(path).getroot()
    assert root.tag == "robot" and root.get("name") == "rpr-test"
    links = [e.get("name") for e in root.findall("link")]
    assert links == ["world", "base_link", "turn_link", "slide_link", "wrist_link", "flange", "tool0"]
    assert not list(root.iter("visual"))  # no meshes needed
    joints = {j.get("name"): j for j in root.findall("joint")}
    assert [joints[n].get("type") for n in ("base_joint", "turn", "slide", "wrist", "flange_joint", "tool0_joint")] \
        == ["fixed", "revolute", "prismatic", "revolute", "fixed", "fixed"]
    assert joints["base_joint"].find("parent").get("link") == "world"
    assert joints["tool0_joint"].find("parent").get("link") == "flange"
    for name in ("turn", "slide", "wrist"):
        assert joints[name].find("axis").get("xyz") == "0 0 1"
    lim = {n: (float(joints[n].find("limit").get("lower")), float(joints[n].find("limit").get("upper")))
           for n in ("turn", "slide", "wrist")}
    # 15 significant digits: limits exact to 1e-14 rad / m
    np.testing.assert_allclose(lim["turn"], np.deg2rad([-170, 170]), rtol=0, atol=1e-14)
    np.testing.assert_allclose(lim["slide"], [-0.2, 0.4], rtol=0, atol=1e-15)  # mm → m
    np.testing.assert_allclose(lim["wrist"], np.deg2rad([-350, 350]), rtol=0, atol=1e-14)
    # base frame of the file, m and rad: 10, -20, 30 mm and rpy 5, -3, 40 deg
    o = joints["base_joint"].find("origin")
    np.testing.assert_allclose([float(v) for v in o.get("xyz").split()], [0.01, -0.02, 0.03], atol=1e-15)
    np.testing.assert_allclose([float(v) for v in o.get("rpy").split()], np.deg2rad([5, -3, 40]), atol=1e-15)


def test_urdf_refuses_joint_names_that_clash_with_its_fixed_frames(tmp_path):
    r = load_robot("ur5e")
    from dataclasses import replace

    bad = replace(r, joint_names=("J1", "base", "J3", "J4", "J5", "J6"))
    with pytest.raises(KincalInputError, match=r"joints\[2\]\.name"):
        write_urdf(bad, tmp_path / "x.urdf")
    assert not (tmp_path / "x.urdf").exists()


def test_controller_joint_map_urdf_uses_model_joints_with_their_range(tmp_path):
    fanuc = load_robot("fanuc-r2000ic-165f")  # model J3 = controller J2 + J3
    assert not fanuc.controller.is_identity
    path = tmp_path / "fanuc.urdf"
    notes = export(fanuc, "urdf", path)
    assert len(notes) == 1 and "controller joint map" in notes[0] and "to_model_joints" in notes[0]
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    lim = np.array([[urdf.joint_map[j].limit.lower, urdf.joint_map[j].limit.upper] for j in fanuc.joint_names])
    expected = fanuc.limits.copy()
    expected[2] = fanuc.limits[1] + fanuc.limits[2]  # the range J2 + J3 takes in the controller's box
    np.testing.assert_allclose(lim, expected, atol=1e-14)
    rng = np.random.default_rng(2)
    for q_ctrl in rng.uniform(fanuc.limits[:, 0], fanuc.limits[:, 1], (20, 6)):
        urdf.update_cfg(fanuc.to_model_joints(q_ctrl)[0])
        T = np.array(urdf.get_transform("tool0", "world"))
        T[:3, 3] *= 1000.0
        assert _pos_err(T, fanuc.model.fk(fanuc.to_model_joints(q_ctrl))[0]) < 1e-9
    # the robot file keeps the map itself
    back = tmp_path / "fanuc.yaml"
    assert export(fanuc, "robot", back) == []
    assert "controller" in yaml.safe_load(back.read_text(encoding="utf-8"))
    np.testing.assert_array_equal(load_robot(back).controller.C, fanuc.controller.C)


def test_controller_joint_map_is_noted_for_table_and_ur_kinematics(tmp_path):
    d = robot_to_dict(load_robot("ur5e"))
    d["controller"] = {"sign": {"J4": -1}}
    signed = robot_from_dict(d)
    for fmt, ext in (("table", ".csv"), ("ur-kinematics", ".yaml"), ("urdf", ".urdf")):
        notes = export(signed, fmt, tmp_path / f"x{ext}")
        assert any("controller joint map" in n for n in notes), (fmt, notes)
    assert not any("controller joint map" in n for n in export(load_robot("ur5e"), "urdf", tmp_path / "u.urdf"))
    # the sign flips the range of model J4
    root = ET.parse(tmp_path / "x.urdf").getroot()
    j4 = next(j for j in root.findall("joint") if j.get("name") == "J4").find("limit")
    lo, hi = signed.limits[3]
    assert (float(j4.get("lower")), float(j4.get("upper"))) == pytest.approx((-hi, -lo), abs=1e-14)


# --------------------------------------------------------------------------------------------
# Universal Robots ROS description kinematics
# --------------------------------------------------------------------------------------------

# config/ur5e/default_kinematics.yaml of UniversalRobots/Universal_Robots_ROS2_Description (m, rad)
UR5E_DEFAULT = {
    "shoulder": (0, 0, 0.1625, 0, 0, 0),
    "upper_arm": (0, 0, 0, 1.570796327, 0, 0),
    "forearm": (-0.425, 0, 0, 0, 0, 0),
    "wrist_1": (-0.3922, 0, 0.1333, 0, 0, 0),
    "wrist_2": (0, -0.0997, -2.044881182297852e-11, 1.570796327, 0, 0),
    "wrist_3": (0, 0.09959999999999999, -2.042830148012698e-11, 1.570796326589793, 3.141592653589793,
                3.141592653589793),
}


def _ur_chain(kin: dict, q: np.ndarray) -> np.ndarray:
    """The UR description's chain base_link_inertia → wrist_3_link (= tool0): origin, then Rz(q)."""
    out = np.empty((len(q), 4, 4))
    for k, qk in enumerate(q):
        T = np.eye(4)
        for i, link in enumerate(UR_LINKS):
            e = kin[link]
            T = T @ _xyz_rpy(e["x"], e["y"], e["z"], e["roll"], e["pitch"], e["yaw"]) @ _rot("z", qk[i])
        out[k] = T
    return out


def test_ur5e_kinematics_file_is_urs_default(tmp_path):
    path = tmp_path / "ur5e_kinematics.yaml"
    export(load_robot("ur5e"), "ur-kinematics", path)
    d = yaml.safe_load(path.read_text(encoding="utf-8"))
    kin = d["kinematics"]
    assert list(kin) == [*UR_LINKS, "hash"] and kin["hash"].startswith("kincal_")
    for link in UR_LINKS:
        assert set(kin[link]) == {"x", "y", "z", "roll", "pitch", "yaw"}
        ours = _xyz_rpy(*(kin[link][k] for k in ("x", "y", "z", "roll", "pitch", "yaw")))
        # UR's file rounds pi/2 to 1e-9 and leaves 2e-11 m of float noise in the wrist
        np.testing.assert_allclose(ours, _xyz_rpy(*UR5E_DEFAULT[link]), atol=1e-9, err_msg=link)
    assert all(abs(v) < 1e-15 for v in d["kincal"]["tool0_T_tool"].values())


@pytest.mark.parametrize("src", ["ur5e", "ur5e-zrm-mdh", "ur5e-zrm"])
def test_ur_kinematics_rebuilt_as_the_description_does_matches_kincal(src, cals, tmp_path):
    s = load_export_source(cals[src] if src in cals else src)
    robot, nominal = s.robot, s.nominal
    path = tmp_path / "kin.yaml"
    notes = export(robot, "ur-kinematics", path, reference=nominal)
    assert any("hash" in n for n in notes)
    d = yaml.safe_load(path.read_text(encoding="utf-8"))
    t = d["kincal"]["tool0_T_tool"]
    tool0_T_tool = _xyz_rpy(t["x"], t["y"], t["z"], t["roll"], t["pitch"], t["yaw"])
    q = _configs(robot)
    T = _ur_chain(d["kinematics"], q) @ tool0_T_tool
    T[:, :3, 3] *= 1000.0
    ref = robot.model.fk(q)
    assert _pos_err(T, ref) <= 1e-9
    assert _rot_err(T, ref) <= 1e-12
    if src != "ur5e":
        # link frames laid out as UR's: each origin within 1 mm / 5 mrad of the nominal file's,
        # so the description's meshes stay on their links
        for link in UR_LINKS:
            ours = _xyz_rpy(*(d["kinematics"][link][k] for k in ("x", "y", "z", "roll", "pitch", "yaw")))
            nom = _xyz_rpy(*UR5E_DEFAULT[link])
            assert np.linalg.norm(ours[:3, 3] - nom[:3, 3]) < 1e-3, link
            assert np.abs(ours[:3, :3] - nom[:3, :3]).max() < 5e-3, link
        # the measured target sits ~0.1 m from the flange: tool0_T_tool carries it
        assert 0.01 < np.linalg.norm(tool0_T_tool[:3, 3]) < 0.5


def _ur_description_urdf(kin: dict) -> str:
    """The frames of ur_macro.xacro (Universal_Robots_ROS2_Description), expanded with ``kin``, no meshes."""
    joints = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]
    links = ["base_link_inertia", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
             "wrist_2_link", "wrist_3_link"]
    pi = np.pi

    def fixed(name, parent, child, xyz, rpy):
        return (f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="{xyz}" rpy="{rpy}"/></joint>')

    parts = ['<robot name="ur">'] + [f'<link name="{n}"/>' for n in ["base_link", *links, "base", "flange", "tool0"]]
    parts.append(fixed("base_link-base_link_inertia", "base_link", "base_link_inertia", "0 0 0", f"0 0 {pi!r}"))
    for j, (name, link) in enumerate(zip(joints, UR_LINKS)):
        e = kin[link]
        parts.append(f'<joint name="{name}_joint" type="revolute"><parent link="{links[j]}"/>'
                     f'<child link="{links[j + 1]}"/><origin xyz="{e["x"]!r} {e["y"]!r} {e["z"]!r}" '
                     f'rpy="{e["roll"]!r} {e["pitch"]!r} {e["yaw"]!r}"/><axis xyz="0 0 1"/>'
                     '<limit lower="-6.283" upper="6.283" effort="150" velocity="3.14"/></joint>')
    parts.append(fixed("base_link-base_fixed_joint", "base_link", "base", "0 0 0", f"0 0 {pi!r}"))
    parts.append(fixed("wrist_3-flange", "wrist_3_link", "flange", "0 0 0", f"0 {-pi / 2!r} {-pi / 2!r}"))
    parts.append(fixed("flange-tool0", "flange", "tool0", "0 0 0", f"{pi / 2!r} 0 {pi / 2!r}"))
    return "".join(parts) + "</robot>"


@pytest.mark.parametrize("src", ["ur5e", "ur5e-zrm-mdh"])
def test_ur_kinematics_in_the_descriptions_frames_in_yourdfpy(src, cals, tmp_path):
    """In the description, tool0 seen from 'base' (UR's Base) is kincal's flange, for any q."""
    s = load_export_source(cals[src] if src in cals else src)
    kin = ur_kinematics(s.robot, s.nominal)
    path = tmp_path / "ur_description.urdf"
    path.write_text(_ur_description_urdf(kin["kinematics"]))
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    model = s.robot.model
    worst = 0.0
    for qk in _configs(s.robot, 50):
        urdf.update_cfg(qk)
        T = np.array(urdf.get_transform("tool0", "base"))
        T[:3, 3] *= 1000.0
        flange = model.fk(qk[None])[0] @ np.linalg.inv(model.tool)
        worst = max(worst, _pos_err(T, flange))
        assert _rot_err(T, flange) < 1e-12
    assert worst <= 1e-9, worst


@pytest.mark.parametrize("name", ["puma560", "staubli-tx60", "abb-irb1600", "kuka-kr6-r900"])
def test_ur_kinematics_refused_for_other_arms(name):
    with pytest.raises(KincalInputError, match="not a 6R Universal Robots arm"):
        ur_kinematics(load_robot(name))


def test_ur_kinematics_refused_for_a_ur_that_is_not_6r():
    from dataclasses import replace

    from kincal.kinematics.models import DHModel

    r = load_robot("ur5e")
    m = r.model
    five = DHModel(m.joint_types[:5], theta=m.theta[:5], d=m.d[:5], a=m.a[:5], alpha=m.alpha[:5])
    with pytest.raises(KincalInputError, match="5 joints"):
        ur_kinematics(replace(r, model=five, joint_names=r.joint_names[:5], limits=r.limits[:5], controller=None))


# --------------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------------


def _one_error_line(capsys, code, *paths, fragment=None):
    out, err = capsys.readouterr()
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("kincal: error:") and "Traceback" not in out + err
    if fragment:
        assert fragment in lines[0], lines[0]
    for p in paths:
        assert not p.exists(), f"{p} was written"
    return lines[0]


@pytest.mark.parametrize("fmt,ext,limit", [("table", ".csv", 1e-7), ("robot", ".yaml", 1e-9),
                                           ("robot", ".json", 1e-9), ("urdf", ".urdf", 1e-9),
                                           ("ur-kinematics", ".yml", 1e-9)])
def test_cli_exports_a_calibration(fmt, ext, limit, cals, tmp_path, capsys):
    out = tmp_path / f"OUT{ext}"
    assert main(["export", str(cals["ur5e-zrm-mdh"]), "--format", fmt, "-o", str(out)]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"wrote {fmt} of calibrated ur5e to {out}" in text
    m = re.search(r"largest FK difference (\S+) mm, (\S+) rad", text)
    assert m and float(m.group(1)) <= limit
    assert out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_cli_exports_a_builtin_and_a_robot_file(tmp_path, capsys):
    robot_file = tmp_path / "tx60.yaml"
    assert main(["export", "staubli-tx60", "--format", "robot", "-o", str(robot_file)]) == 0
    urdf = tmp_path / "tx60.urdf"
    assert main(["export", str(robot_file), "--format", "urdf", "-o", str(urdf)]) == 0
    assert "wrote urdf of staubli-tx60" in " ".join(capsys.readouterr().out.split())
    u = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_collision_scene_graph=False)
    u.update_cfg(np.zeros(6))
    np.testing.assert_allclose(np.array(u.get_transform("tool0", "world"))[:3, 3] * 1000.0, [0, 20, 1045],
                               atol=1e-9)  # docs/robot-format.md: TX60 flange at (0, 20, 1045) mm at q = 0


@pytest.mark.parametrize("argv,fragment", [
    (["--format", "step", "-o", "{tmp}/out.csv"], "unknown export format"),
    (["--format", "urdf", "-o", "{tmp}/out.csv"], "writes a .urdf file"),
    (["--format", "table", "-o", "{tmp}/out.urdf"], "writes a .csv file"),
    (["--format", "ur-kinematics", "-o", "{tmp}/out.json"], "writes a .yaml or .yml file"),
    (["--format", "robot", "-o", "{tmp}/out"], "without extension"),
])
def test_cli_bad_format_or_extension(argv, fragment, cals, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code = main(["export", str(cals["ur5e-zrm-mdh"]), *argv])
    _one_error_line(capsys, code, tmp_path / argv[-1].rsplit("/", 1)[-1], fragment=fragment)
    assert not list(tmp_path.iterdir())


def test_cli_refuses_the_papers_non_rigid_t0(cals, tmp_path, capsys):
    out = tmp_path / "t0.urdf"
    line = _one_error_line(capsys, main(["export", str(cals["staubli-tx60-paper-zrm-mdh"]), "--format", "urdf",
                                         "-o", str(out)]), out, fragment="no rigid robot")
    assert str(cals["staubli-tx60-paper-zrm-mdh"]) in line and "--method zrm-mdh" in line


def test_cli_refuses_ur_kinematics_for_a_non_ur_and_keeps_an_existing_file(cals, tmp_path, capsys):
    out = tmp_path / "kin.yaml"
    out.write_text("keep me\n")
    code = main(["export", str(cals["staubli-tx60-zrm-mdh"]), "--format", "ur-kinematics", "-o", str(out)])
    _one_error_line(capsys, code, fragment="not a 6R Universal Robots arm")
    assert out.read_text() == "keep me\n"
    assert [p.name for p in tmp_path.iterdir()] == ["kin.yaml"]


def test_cli_notes_an_undetermined_tool_orientation(cals, tmp_path, capsys):
    out = tmp_path / "pos.urdf"
    assert main(["export", str(cals["ur5e-positions"]), "--format", "urdf", "-o", str(out)]) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert "calibrated from positions only" in err and "orientation is not determined" in err
    assert main(["export", str(cals["ur5e-zrm-mdh"]), "--format", "urdf", "-o", str(out)]) == 0
    assert "positions only" not in capsys.readouterr().err


def test_cli_unknown_source(tmp_path, capsys):
    out = tmp_path / "x.urdf"
    _one_error_line(capsys, main(["export", "no-such-robot", "--format", "urdf", "-o", str(out)]), out,
                    fragment="unknown robot")
