"""``kincal calibrate FILE --frame-of FILE=TARGET --sensor-frame FILE=SENSOR`` (issue 19): a camera on a
tree's head link seeing a board on its hand, from files; what it writes read back by json and pandas."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from kincal.calibration import tree_of
from kincal.cli import main
from kincal.io.urdf import tree_robots
from kincal.kinematics.transforms import matrix_to_quat
from kincal.sim.tree import measure_relative, perturb_mounts, perturb_tree
from tests.paths import REFERENCE

URDF = REFERENCE / "two_arm_torso.urdf"
CAMERA, BOARD = "head_2_link", "hand_left_link"


def _file(tree, block, position_only=False) -> pd.DataFrame:
    Q = block.q[:, 0, :-1]
    d = {f"q_{j}": np.rad2deg(Q[:, k]) for k, j in enumerate(tree.tree_joints)}
    d |= {"x": block.position_mm[:, 0], "y": block.position_mm[:, 1], "z": block.position_mm[:, 2],
          "sigma_p": block.sigma_mm}
    if not position_only:
        qu = matrix_to_quat(block.rotation)
        d |= {"qw": qu[:, 0], "qx": qu[:, 1], "qy": qu[:, 2], "qz": qu[:, 3], "sigma_r": block.sigma_rad}
    return pd.DataFrame(d)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("camera")
    robots = tree_robots(URDF, (CAMERA, BOARD))
    tree = tree_of(robots, (CAMERA, BOARD))
    rng = np.random.default_rng(8)
    truth = perturb_mounts(perturb_tree(tree, rng), (CAMERA, BOARD), rng, mm=60.0, rad=0.4)
    lo, hi = -np.ones(tree.n_joints), np.ones(tree.n_joints)
    lo[1], hi[1] = -0.15, 0.7
    for name, n, sp, sr in (("cam", 50, 0.05, 1e-4), ("cam-val", 60, 0.0, 0.0)):
        block = measure_relative(truth, CAMERA, BOARD, rng.uniform(lo, hi, (n, tree.n_joints)), rng, sp, sr)
        _file(tree, block).to_csv(d / f"{name}.csv", index=False)
        _file(tree, block, position_only=True).to_csv(d / f"{name}-xyz.csv", index=False)
    return d


def _argv(d, cal, val, out):
    argv = [cal, "--robot", URDF, "--frame-of", f"{d / cal}={BOARD}", "--sensor-frame", f"{d / cal}={CAMERA}",
            "--validate", d / val, "--frame-of", f"{d / val}={BOARD}", "--sensor-frame", f"{d / val}={CAMERA}",
            "-o", out]
    return ["calibrate", d / argv[0], *argv[1:]]


@pytest.mark.parametrize("suffix,count", [("", 42), pytest.param("-xyz", 39, marks=pytest.mark.slow)])  # (~3 s)
def test_a_camera_on_the_head_from_files(files, tmp_path, capsys, suffix, count):
    out = tmp_path / "cam.json"
    code = main([str(a) for a in _argv(files, f"cam{suffix}.csv", f"cam-val{suffix}.csv", out)])
    text, err = capsys.readouterr()
    assert code == 0, err
    assert "relative poses: the chain from the sensor to the target" in text
    summary = json.loads(out.read_text())
    assert summary["kind"] == "kincal-tree" and summary["frames"] == [CAMERA, BOARD]
    assert summary["rank"] == summary["complete_count"] == count
    assert len(summary["gauges"]) == 6
    assert summary["blocks"][0]["instrument"] == "relative-pose"
    v = summary["validation"][0]
    assert v["error_before"]["mm"] > 0.3 and v["error_after"]["mm"] < 0.1, v
    table = pd.DataFrame(summary["parameters"])
    assert set(table.loc[table["name"].str.startswith("base."), "status"]) == {"redundant"}
    assert set(table.loc[table["name"].isin(["S1.r1", "S2.t1"]), "status"]) == {"redundant"}  # the shared torso
    for frame, path in summary["calibrations"].items():
        cal = json.loads(open(path).read())
        assert cal["options"]["tree"]["frame"] == frame
