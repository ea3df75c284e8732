"""benchmarks/figaroh_mocap.py: a FIGAROH mocap posture file (bodies in the mocap world, metres,
scalar-last quaternions, joints in radians) becomes a kincal measurement CSV — the target body in
the reference body's frame, mm, ``q_<joint>`` in degrees — read back with pandas; relabelled
(flipped) target bodies are found fit-free and left out; ``kincal calibrate`` takes the result."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "tests" / "reference" / "two_arm_torso.urdf"


def _module():
    spec = importlib.util.spec_from_file_location("figaroh_mocap", ROOT / "benchmarks" / "figaroh_mocap.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


fm = _module()


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _xyzw(R: np.ndarray) -> np.ndarray:
    """A scalar-last quaternion of R (trace > -1 here), written independently of kincal's."""
    w = np.sqrt(1.0 + np.trace(R)) / 2.0
    return np.array([(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w])


def _figaroh_file(path, joints, q, waist, target):
    """Rows of a FIGAROH mocap file: joints (rad), a waist and an end-effector body (R, p in m) per row."""
    cols = {"plateau": np.arange(len(q)), "t_start_robot": 1.6e9 + 10.0 * np.arange(len(q))}
    cols |= {j: q[:, k] for k, j in enumerate(joints)}
    for name, poses in (("waist", waist), ("endeffector", target)):
        for k, s in enumerate("xyz"):
            cols[f"{name}_{s}"] = [p[k] for _, p in poses]
        quats = np.array([_xyzw(R) for R, _ in poses])
        for k, s in enumerate(("qx", "qy", "qz", "qw")):
            cols[f"{name}_{s}"] = quats[:, k]
        cols[f"n_{name}"] = 5
        cols[f"{name}_std_mm"] = 0.05
    pd.DataFrame(cols).to_csv(path, index=False)


def test_three_rows_become_the_target_in_the_reference_frame(tmp_path):
    joints = ["arm_left_1_joint", "torso_1_joint"]
    q = np.array([[0.1, -0.2], [0.5, 0.0], [-1.0, 0.3]])
    waist = [(_rot("z", 30.0), np.array([0.1, 0.2, 0.3])), (_rot("x", -20.0), np.array([-0.4, 0.0, 1.1])),
             (_rot("y", 75.0) @ _rot("z", 10.0), np.array([2.0, 1.0, 0.0]))]
    rel = [(_rot("x", 90.0), np.array([0.25, -0.1, 0.4])), (np.eye(3), np.array([0.0, 0.3, -0.2])),
           (_rot("z", -45.0), np.array([0.5, 0.5, 0.5]))]
    target = [(Rw @ Rr, pw + Rw @ pr) for (Rw, pw), (Rr, pr) in zip(waist, rel)]
    _figaroh_file(tmp_path / "run.csv", joints, q, waist, target)
    fm.convert_file(tmp_path / "run.csv", tmp_path / "out.csv", pose=True, frame="arm_left_7_link")
    out = pd.read_csv(tmp_path / "out.csv")
    assert list(out.columns) == ["frame", "q_arm_left_1_joint", "q_torso_1_joint", "x", "y", "z", "qw", "qx", "qy", "qz"]
    assert (out["frame"] == "arm_left_7_link").all()
    assert np.allclose(out[["q_arm_left_1_joint", "q_torso_1_joint"]].to_numpy(), np.degrees(q), atol=1e-8)
    assert np.allclose(out[["x", "y", "z"]].to_numpy(), [1000.0 * p for _, p in rel], atol=1e-6)
    expect = np.array([np.roll(_xyzw(R), 1) for R, _ in rel])  # scalar first
    assert np.allclose(out[["qw", "qx", "qy", "qz"]].to_numpy(), expect, atol=1e-8)
    assert (out["qw"] >= 0).all()
    # --sigma-p: each position's σ in the column kincal's tracker reader takes
    fm.convert_file(tmp_path / "run.csv", tmp_path / "out-s.csv", sigma_p=1.0)
    from kincal.io.measurements import read_measurements

    assert list(pd.read_csv(tmp_path / "out-s.csv").columns)[-1] == "sigma_p"
    assert np.allclose(read_measurements(tmp_path / "out-s.csv", 2, joint_names=joints).sigma_p, 1.0)


def test_a_missing_body_or_no_joints_is_one_line_exit_2(tmp_path, capsys):
    joints = ["torso_1_joint"]
    pose = [(np.eye(3), np.zeros(3))] * 3
    _figaroh_file(tmp_path / "run.csv", joints, np.zeros((3, 1)), pose, pose)
    assert fm.main([str(tmp_path / "run.csv"), str(tmp_path / "out.csv"), "--target", "hand"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no body 'hand'" in err and "endeffector, waist" in err
    assert not (tmp_path / "out.csv").exists()
    pd.read_csv(tmp_path / "run.csv").drop(columns=joints).to_csv(tmp_path / "bare.csv", index=False)
    assert fm.main([str(tmp_path / "bare.csv"), str(tmp_path / "out.csv")]) == 2
    assert "no joint columns" in capsys.readouterr().err


@pytest.fixture(scope="module")
def left_chain():
    from kincal.io.urdf import tree_robots

    (robot,) = tree_robots(FIXTURE, ["arm_left_7_link"])
    return robot


def test_relabelled_target_bodies_are_left_out(tmp_path, left_chain):
    robot, rng = left_chain, np.random.default_rng(4)
    joints = list(robot.joint_names)
    q = rng.uniform(-0.6, 0.6, (8, len(joints)))
    T = robot.model.fk(q)
    mount, flip = _rot("y", 20.0) @ _rot("x", 5.0), _rot("x", 90.0) @ _rot("z", 90.0)
    centre = np.array([0.02, -0.01, 0.03])  # m: the markers' centroid on the body
    waist, target, rel = [], [], []
    for i in range(len(q)):
        Rw, pw = _rot("z", 15.0 * i) @ _rot("x", 3.0), np.array([0.1 * i, 0.05, 0.4])
        Rb, pb = T[i, :3, :3] @ mount, T[i, :3, 3] / 1000.0  # the body in the waist frame
        rel.append(pb)
        if i in (2, 5):  # relabelled: the axes turned about the centroid, the origin moved with them
            Rb, pb = Rb @ flip, pb + Rb @ (centre - flip @ centre)
        waist.append((Rw, pw))
        target.append((Rw @ Rb, pw + Rw @ pb))
    _figaroh_file(tmp_path / "run.csv", joints, q, waist, target)
    out = fm.convert_file(tmp_path / "run.csv", tmp_path / "out.csv", drop_flipped=f"{FIXTURE}#base_link:arm_left_7_link")
    assert out.attrs["flipped"] == [2, 5]
    back = pd.read_csv(tmp_path / "out.csv")
    keep = [i for i in range(len(q)) if i not in (2, 5)]
    assert len(back) == len(keep)
    assert np.allclose(back[["x", "y", "z"]].to_numpy(), 1000.0 * np.array(rel)[keep], atol=1e-6)
    # what kincal calibrate reads of it (a tree's file, degrees): the rows' joints and positions
    from kincal.io.tree_files import read_tree_data

    data = read_tree_data(str(FIXTURE), [str(tmp_path / "out.csv")], {str(tmp_path / "out.csv"): "arm_left_7_link"},
                          angle_unit="deg")
    (block,) = data.blocks
    assert np.allclose(block.q, q[keep], atol=1e-9) and np.allclose(block.meas.position, back[["x", "y", "z"]])
    # the rule alone, on the bodies' rotations in the waist frame: within 45° of the medoid, or flipped
    R = np.array([Rw.T @ Rt for (Rw, _), (Rt, _) in zip(waist, target)])
    assert np.flatnonzero(fm.flipped_rows(robot.model, q, R)).tolist() == [2, 5]
    assert not fm.flipped_rows(robot.model, q[keep], R[keep]).any()
