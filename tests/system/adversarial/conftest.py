"""Fixtures of the adversarial catalogue: the workspace every case starts from (made once per
session and copied for each case) and the twins, files and folders of its sections."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from kincal.cli import main
from tests.paths import EXAMPLES
from tests.system.adversarial._common import (
    BAD_FILES,
    PROGRAMS,
    _bag_files,
    _edited_calibrations,
    _iso9283_files,
    _zip_bomb,
)


@pytest.fixture(scope="session")
def workspace(tmp_path_factory) -> Path:
    from kincal.calibration.calibrate import calibrate
    from kincal.io.calfile import save_calibration
    from kincal.io.measurements import write_measurements
    from kincal.robots import load_robot, save_robot
    from kincal.sim.simulate import simulate_sets

    ws = tmp_path_factory.mktemp("ws")
    tx60 = load_robot("staubli-tx60")
    (meas, val), _ = simulate_sets(tx60, [40, 12], seed=3)
    write_measurements(ws / "meas.csv", meas)
    write_measurements(ws / "val.csv", val)
    save_calibration(calibrate(tx60, meas, "zrm-mdh"), ws / "cal.json")
    save_calibration(calibrate(tx60, meas, "zrm-mdh", transmission=True), ws / "cal-tr.json")
    # Lumped compliance on a rigid twin: every coefficient dropped as insignificant (compliance.elimination).
    save_calibration(calibrate(tx60, meas, compliance="lumped"), ws / "lumped-cal.json")
    save_robot(load_robot("ur5e"), ws / "robot.yaml")
    for name in ("joints.csv", "tracker_export.csv", "joints_for_tracker.csv", "three_smr.csv"):
        shutil.copy(EXAMPLES / name, ws / name)
    shutil.copy(PROGRAMS / "weld_cell.mod", ws / "weld.mod")
    shutil.copy(EXAMPLES / "weld_cell.ls", ws / "weld.ls")  # a FANUC TP program (--frame world refused)
    abb = load_robot("abb-irb1600")  # the arm weld.mod is written for: a filter that gets to its output
    (abb_meas,), _ = simulate_sets(abb, [40], seed=4)
    save_calibration(calibrate(abb, abb_meas, "zrm-mdh"), ws / "abb-cal.json")
    gp8 = load_robot(EXAMPLES / "motoman-gp8.yaml")  # the arm of examples/weld_cell.jbi (Yaskawa INFORM)
    (gp8_meas,), _ = simulate_sets(gp8, [30], seed=5)
    save_calibration(calibrate(gp8, gp8_meas, "zrm"), ws / "gp8-cal.json")
    shutil.copy(EXAMPLES / "weld_cell.jbi", ws / "weld.jbi")
    _iso9283_files(ws, tx60)
    _bag_files(ws)
    (ws / "adir").mkdir()
    (ws / "userdir").mkdir()
    (ws / "userdir" / "notes.txt").write_text("mine\n")
    return ws


@pytest.fixture()
def quick_figures(monkeypatch):
    """Report figures written as a few bytes instead of rendered PNGs: for the tests of how report
    folders are staged, replaced and published (the figures themselves: tests/report)."""
    import kincal.report.figures as figures

    monkeypatch.setattr(figures, "_write", lambda fig, path: Path(path).write_bytes(b"\x89PNG\r\n"))


@pytest.fixture()
def ws(workspace, tmp_path, monkeypatch) -> Path:
    dst = tmp_path / "w"
    shutil.copytree(workspace, dst)
    monkeypatch.chdir(dst)
    return dst


@pytest.fixture()
def bad_ws(ws) -> Path:
    for name, text in BAD_FILES.items():
        (ws / name).write_bytes(text.encode("latin-1") if name == "binary.csv" else text.encode("utf-8"))
    _edited_calibrations(ws)
    return ws


@pytest.fixture(scope="session")
def twins(tmp_path_factory):
    """``twins(name)``: a calibration of the built-in arm (zrm, seed 11) with the simulator's true
    arm: (CAL.json path, Calibration, truth, nominal TCP model, validation mean error mm); cached."""
    from kincal.calibration.calibrate import calibrate
    from kincal.compensation.targets import tcp_models
    from kincal.io.calfile import load_calibration, save_calibration
    from kincal.robots import load_robot
    from kincal.sim.simulate import simulate_sets

    made = {}

    def twin(name):
        if name not in made:
            robot = load_robot(name)
            sets, truth = simulate_sets(robot, (60, 40), seed=11)
            res = calibrate(robot, sets[0], method="zrm", validation=sets[1])
            path = tmp_path_factory.mktemp("twin") / f"{name}.json"
            save_calibration(res, path)
            cal = load_calibration(path)
            made[name] = (path, cal, truth, tcp_models(cal)[1], res.validation["after"]["pos_mean"])
        return made[name]

    return twin


@pytest.fixture(scope="session")
def ur_twin(twins):
    return twins("ur5e")


@pytest.fixture(scope="session")
def t21_files(tmp_path_factory) -> Path:
    """The files of :func:`t21_ws`, made once."""
    import csv

    from kincal.kinematics.transforms import matrix_to_rpy, quat_to_matrix

    tmp_path = tmp_path_factory.mktemp("t21")
    for name in ("tracker_export.csv", "joints_for_tracker.csv"):
        shutil.copy(EXAMPLES / name, tmp_path / name)
    rows = list(csv.reader((EXAMPLES / "tracker_export.csv").open()))
    fixed, moving = [], []
    for r in rows[1:]:
        if not r[5]:  # the reference point has no orientation
            fixed.append(r[:4] + ["", "", ""])
            moving.append(r[:4] + ["", "", ""])
            continue
        R = quat_to_matrix(np.array([float(x) for x in r[5:9]]))
        fixed.append(r[:4] + [f"{v:.10f}" for v in np.rad2deg(matrix_to_rpy(R))])
        # R = Rx(a)·Ry(b)·Rz(c) ⇔ Rᵀ = Rz(−c)·Ry(−b)·Rx(−a): roll-pitch-yaw of Rᵀ, negated.
        moving.append(r[:4] + [f"{-v:.10f}" for v in np.rad2deg(matrix_to_rpy(R.T))])
    head = ["Point", "X [mm]", "Y [mm]", "Z [mm]", "Rx [deg]", "Ry [deg]", "Rz [deg]"]
    for name, body, h in (("euler.csv", fixed, head), ("euler-moving.csv", moving, head),
                          ("euler-rad.csv", [r[:4] + [f"{np.deg2rad(float(v)):.12f}" if v else "" for v in r[4:]]
                                             for r in fixed], head[:4] + ["Rx [rad]", "Ry [rad]", "Rz [rad]"]),
                          ("euler-partial.csv", [r[:6] for r in fixed], head[:6]),
                          ("euler-grad.csv", fixed, head[:4] + ["Rx [grad]", "Ry [grad]", "Rz [grad]"])):
        with (tmp_path / name).open("w", newline="") as f:
            csv.writer(f).writerows([h, *body])
    qrows = list(csv.reader((EXAMPLES / "tracker_export.csv").open()))
    both = [qrows[0] + head[4:]] + [q + e[4:] for q, e in zip(qrows[1:], fixed, strict=True)]
    with (tmp_path / "quat-and-euler.csv").open("w", newline="") as f:
        csv.writer(f).writerows(both)
    assert main(["iso9283", "plan", "staubli-tx60", "-o", str(tmp_path / "iso-plan.csv")]) == 0
    return tmp_path


@pytest.fixture()
def t21_ws(t21_files, tmp_path, monkeypatch) -> Path:
    """A small folder of its own (the shared workspace's calibrations are not needed here)."""
    dst = tmp_path / "w"
    shutil.copytree(t21_files, dst)
    monkeypatch.chdir(dst)
    return dst


@pytest.fixture(scope="session")
def zip_bomb(tmp_path_factory) -> Path:
    """A workbook whose sheet unpacks to 1.5 × the bound of what a workbook may unpack to
    (:data:`kincal.io.table.MAX_XLSX_UNPACKED`, 1 GiB) in zeros, made once for the module."""
    from kincal.io.table import MAX_XLSX_UNPACKED

    path = tmp_path_factory.mktemp("bomb") / "bomb.xlsx"
    _zip_bomb(path, 3 * MAX_XLSX_UNPACKED // 2)
    return path


@pytest.fixture(scope="session")
def recal_ws(tmp_path_factory) -> Path:
    """TX60 poses and held-out poses, the same in metres, and a UR5e's poses (another robot)."""
    from dataclasses import replace

    from kincal.io.measurements import write_measurements
    from kincal.robots import load_robot
    from kincal.sim.simulate import simulate_sets

    ws = tmp_path_factory.mktemp("recal")
    (meas, val), _ = simulate_sets(load_robot("staubli-tx60"), [50, 40], seed=1)
    write_measurements(ws / "meas.csv", meas)
    write_measurements(ws / "val.csv", val)
    write_measurements(ws / "metres.csv", replace(meas, position=meas.position / 1000.0))
    (ur,), _ = simulate_sets(load_robot("ur5e"), [50], seed=2)
    write_measurements(ws / "ur5e.csv", ur)
    # A mediocre arm, not a wrong input: gravity deflection and gear errors the rigid model lacks (σ0 ≈ 4).
    (soft,), _ = simulate_sets(load_robot("staubli-tx60"), [50], seed=2, compliance=True, transmission=True)
    write_measurements(ws / "soft.csv", soft)
    return ws


@pytest.fixture
def instrument_ws(tmp_path, monkeypatch) -> Path:
    """Ballbar, plane, fixed-point and length-bar files of a TX60 and their broken variants."""
    import csv

    from kincal.robots import load_robot
    from kincal.robots.workspace import sample_poses

    monkeypatch.chdir(tmp_path)
    tx60 = load_robot("staubli-tx60")
    q = sample_poses(tx60, 24, np.random.default_rng(0))
    p = tx60.model.fk(q)[:, :3, 3]
    deg = np.rad2deg(q)
    joints = [f"q{j + 1}" for j in range(6)]

    def write(name, extra_header, extra, rows=range(24), header_joints=joints):
        with open(name, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header_joints + extra_header)
            for i in rows:
                w.writerow([f"{v:.6f}" for v in deg[i][:len(header_joints)]] + [str(c) for c in extra(i)])

    centre = np.array([400.0, 0.0, 300.0])
    dist = np.linalg.norm(p - centre, axis=1)
    bar = ["distance_mm", "pivot"]
    write("bar.csv", bar, lambda i: [f"{dist[i]:.6f}", "AB"[i % 2]])
    write("bar-five-joints.csv", bar, lambda i: [f"{dist[i]:.6f}", "AB"[i % 2]], header_joints=joints[:5])
    write("bar-empty-id.csv", bar, lambda i: [f"{dist[i]:.6f}", "" if i == 3 else "A"])
    write("bar-text.csv", bar, lambda i: ["far" if i == 3 else f"{dist[i]:.6f}", "A"])
    write("bar-negative.csv", bar, lambda i: [f"{-dist[i] if i == 3 else dist[i]:.6f}", "A"])
    write("bar-sigma.csv", bar + ["sigma_mm"], lambda i: [f"{dist[i]:.6f}", "A", "0" if i == 3 else "0.001"])
    write("bar-lone-pivot.csv", bar, lambda i: [f"{dist[i]:.6f}", "Z" if i == 23 else "A"])
    write("no-instrument.csv", ["length"], lambda i: [f"{dist[i]:.6f}"])
    write("plane-two-contacts.csv", ["plane"], lambda i: ["B" if i >= 22 else "A"])
    write("plane-one-pose.csv", ["plane"], lambda i: ["A"], rows=[0, 0, 0, 0])
    write("point-two-orientations.csv", ["point"], lambda i: ["B" if i >= 22 else "A"])
    write("pair-lone-end.csv", ["distance_mm", "pair"], lambda i: ["400", f"p{i // 2 if i < 22 else 99}"],
          rows=range(23))
    write("two-ids.csv", ["plane", "point"], lambda i: ["A", "A"])
    cam = ["u_px", "v_px", "marker"]
    write("camera.csv", cam, lambda i: [f"{900 + i}", f"{500 + i}", "M0M1"[2 * (i % 2):2 * (i % 2) + 2]])
    write("camera-bad-marker.csv", cam, lambda i: [f"{900 + i}", f"{500 + i}", "M9" if i == 5 else "M0"])
    write("camera-outside.csv", cam, lambda i: [f"{5000 if i == 5 else 900}", "500", "M0"])
    (tmp_path / "markers.csv").write_text("id,x,y,z\nM0,0,0,0\nM1,40,0,0\n")
    intrinsics = "fx: 1200\nfy: 1180\ncx: 960\ncy: 600\n"
    (tmp_path / "camera.yaml").write_text("mounting: world\n" + intrinsics + "image_width: 1920\nimage_height: 1200\n")
    (tmp_path / "camera-no-intrinsics.yaml").write_text("mounting: world\nimage_width: 1920\nimage_height: 1200\n")
    return tmp_path


#: The two-arm URDF tree of the tree workspace and the frames its files observe.
TREE_URDF_ARMS = ("hand_left_link", "hand_right_link")


@pytest.fixture(scope="session")
def tree_ws(tmp_path_factory) -> Path:
    """A two-arm torso tree (tests/reference/two_arm_torso.urdf), 30 tracker positions per hand (σ 0.05 mm):
    ``left.csv``, ``right.csv``, and the right hand's file wrong — in metres (``right-m.csv``), with its last two
    joint columns swapped (``right-swap.csv``) — or with 0.5 mm of noise under a stated 0.05 mm
    (``right-noisy.csv``: a σ ten times too optimistic, not a wrong input)."""
    import pandas as pd

    from kincal.calibration import tree_of
    from kincal.io.urdf import tree_robots
    from kincal.sim import measure_frame, perturb_tree
    from kincal.sim.tree import sample_joints
    from tests.paths import REFERENCE

    ws = tmp_path_factory.mktemp("tree-trust")
    shutil.copy(REFERENCE / "two_arm_torso.urdf", ws / "tree.urdf")
    robots = tree_robots(ws / "tree.urdf", TREE_URDF_ARMS)
    rng = np.random.default_rng(4)
    truth = perturb_tree(tree_of(robots, TREE_URDF_ARMS), rng)
    for r, f, side in zip(robots, TREE_URDF_ARMS, ("left", "right")):
        m = measure_frame(truth, f, sample_joints(r, 30, rng), rng, 0.05)
        d = pd.DataFrame({f"q_{j}": np.rad2deg(m.q[:, k]) for k, j in enumerate(r.joint_names)}
                         | {"x": m.position[:, 0], "y": m.position[:, 1], "z": m.position[:, 2], "sigma_p": m.sigma_p})
        d.to_csv(ws / f"{side}.csv", index=False)
    right = pd.read_csv(ws / "right.csv")
    right.assign(x=right.x / 1000, y=right.y / 1000, z=right.z / 1000).to_csv(ws / "right-m.csv", index=False)
    qc = [c for c in right.columns if c.startswith("q_")][-2:]
    right.rename(columns={qc[0]: qc[1], qc[1]: qc[0]})[right.columns].to_csv(ws / "right-swap.csv", index=False)
    xyz = right[["x", "y", "z"]] + rng.normal(0.0, 0.5, (len(right), 3))
    right.assign(x=xyz.x, y=xyz.y, z=xyz.z).to_csv(ws / "right-noisy.csv", index=False)
    return ws
