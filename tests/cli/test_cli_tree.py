"""``kincal calibrate --frame-of FILE=LINK`` (issue 19): two arms of one URDF tree in one fit, the files
it writes read back (json, pandas, kincal), a ``frame`` column instead, and bad input in one line."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from kincal.calibration import tree_of
from kincal.cli import main
from kincal.io.calfile import load_calibration
from kincal.io.urdf import tree_robots
from kincal.sim import measure_frame, perturb_tree
from kincal.sim.tree import sample_joints
from tests.paths import REFERENCE

URDF = REFERENCE / "two_arm_torso.urdf"
ARMS = ("hand_left_link", "hand_right_link")


def _frame(robot, m) -> pd.DataFrame:
    d = {f"q_{j}": np.rad2deg(m.q[:, k]) for k, j in enumerate(robot.joint_names)}
    return pd.DataFrame(d | {"x": m.position[:, 0], "y": m.position[:, 1], "z": m.position[:, 2],
                             "sigma_p": m.sigma_p})


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("tree")
    robots = tree_robots(URDF, ARMS)
    rng = np.random.default_rng(4)
    truth = perturb_tree(tree_of(robots, ARMS), rng)
    both = []
    for r, f, side in zip(robots, ARMS, ("left", "right")):
        cal = _frame(r, measure_frame(truth, f, sample_joints(r, 30, rng), rng, 0.05))
        cal.to_csv(d / f"{side}.csv", index=False)
        _frame(r, measure_frame(truth, f, sample_joints(r, 40, rng), rng, 0.0)).to_csv(d / f"{side}-val.csv",
                                                                                         index=False)
        both.append(cal.assign(frame=f))
    pd.concat(both, ignore_index=True).to_csv(d / "both.csv", index=False)  # the other arm's columns empty
    return d


def _run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow  # one tree fit through the command line (~2 s)
def test_two_arm_files_fit_as_one_tree(files, capsys):
    d = files
    argv = ["calibrate", d / "left.csv", d / "right.csv", "--robot", URDF,
            "--frame-of", f"{d / 'left.csv'}={ARMS[0]}", "--frame-of", f"{d / 'right.csv'}={ARMS[1]}",
            "--validate", d / "left-val.csv", "--frame-of", f"{d / 'left-val.csv'}={ARMS[0]}",
            "-o", d / "tree.json"]
    code, out, err = _run(argv, capsys)
    assert code == 0, err
    assert "rank 70 of the tree's complete-model count 70" in out
    tree = json.loads((d / "tree.json").read_text())  # read back by json
    assert tree["kind"] == "kincal-tree" and tree["frames"] == list(ARMS) and tree["rank"] == 70
    params = pd.DataFrame(tree["parameters"])  # and by pandas
    shared = params[params["frames"].map(len) == 2]
    assert set(shared["name"]) == set(tree["shared"]) and len(shared) == 14
    assert (shared["status"] == "identified").sum() >= 8  # base 6 + torso S2.r1, S2.t1
    assert tree["validation"][0]["error_after"]["mm"] < 0.1 < tree["validation"][0]["error_before"]["mm"]
    cals = {f: load_calibration(d / f"tree.{f}.json") for f in ARMS}
    raw = {f: json.loads((d / f"tree.{f}.json").read_text()) for f in ARMS}
    assert raw[ARMS[0]]["options"]["tree"]["frame"] == ARMS[0]
    a, b = (cals[f].identified_model for f in ARMS)
    assert np.abs(a.axis[:2] - b.axis[:2]).max() < 1e-9 and np.abs(a.point[:2] - b.point[:2]).max() < 1e-6
    # kincal show reads the tree; a command that takes one chain's CAL.json names the frames' files instead
    code, out, err = _run(["show", d / "tree.json"], capsys)
    assert code == 0, err
    assert "rank 70 of the tree's complete-model count 70" in out and str(d / f"tree.{ARMS[1]}.json") in out
    shown = [ln.split("\t") for ln in out.splitlines() if ln.startswith("S2.t1\t")]
    assert shown and shown[0][1] == ", ".join(ARMS) and shown[0][2] == "identified"
    code, out, err = _run(["fk", d / "tree.json", d / "left.csv", "-o", d / "p.csv"], capsys)
    assert code == 2 and f"give one frame's file: {d / f'tree.{ARMS[0]}.json'} or" in err, err
    assert not (d / "p.csv").exists()
    # the same rows given as one file with a frame column: the same fit
    code, out, err = _run(["calibrate", d / "both.csv", "--robot", URDF, "-o", d / "tree2.json"], capsys)
    assert code == 0, err
    again = pd.DataFrame(json.loads((d / "tree2.json").read_text())["parameters"])
    assert np.abs(again["change"].to_numpy() - params["change"].to_numpy()).max() < 1e-6


@pytest.mark.parametrize("extra, fragment", [
    (["--frame-of", "{d}/left.csv=hand_lft_link"], "no link 'hand_lft_link'"),
    (["--frame-of", "{d}/left.csv"], "expected FILE=LINK"),
    (["--frame-of", "{d}/other.csv=hand_left_link"], "none of the command's data files"),
    (["--frame-of", "{d}/left.csv=hand_left_link", "--method", "zrm"], "--method is not available"),
])
def test_bad_frames_are_one_line_and_write_nothing(files, capsys, extra, fragment):
    d = files
    code, out, err = _run(["calibrate", d / "left.csv", "--robot", URDF, *[e.format(d=d) for e in extra],
                           "-o", d / "bad.json"], capsys)
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1, err
    assert not list(d.glob("bad*.json"))


def test_a_chain_that_is_not_connected_is_refused(files, capsys):
    d = files
    code, out, err = _run(["calibrate", d / "left.csv", "--robot", f"{URDF}#arm_right_1_link:hand_right_link",
                           "--frame-of", f"{d / 'left.csv'}=hand_left_link", "-o", d / "bad.json"], capsys)
    assert code == 2 and "not below the base link 'arm_right_1_link'" in err, err
    code, out, err = _run(["calibrate", d / "left.csv", d / "right.csv", "--robot", URDF,
                           "--frame-of", f"{d / 'left.csv'}=hand_left_link", "-o", d / "bad.json"], capsys)
    assert code == 2 and "right.csv" in err and "--frame-of" in err, err
    assert not list(d.glob("bad*.json"))
