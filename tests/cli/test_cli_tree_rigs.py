"""``kincal calibrate --rig-of FILE=NAME``: a tree's runs measured from a tracker that moved between them.

The twin: the two-arm torso; run 1 (the left hand) from the tracker's first place, run 2 (the right hand and
the left again) after it moved by 0.4 m / 0.3 rad. With one rig for all the fit misses every file (σ0 ≫ 1);
``--rig-of`` gives run 2 its rig: the files written are read back by json, pandas and
kincal — the rigs' tracker_T_base in OUT.json, the right hand's CAL.json in run 2's frame."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from kincal.calibration import tree_of
from kincal.cli import main
from kincal.io.calfile import load_calibration
from kincal.io.urdf import tree_robots
from kincal.kinematics.transforms import exp_so3, make_T
from kincal.sim import measure_frame, perturb_tree
from kincal.sim.tree import sample_joints
from tests.paths import REFERENCE

URDF = REFERENCE / "two_arm_torso.urdf"
ARMS = ("hand_left_link", "hand_right_link")
MOVED = make_T(exp_so3(np.array([0.1, -0.25, 0.15])), [400.0, -150.0, 80.0])


def _frame(robot, m, S=np.eye(4)) -> pd.DataFrame:
    p = m.position @ S[:3, :3].T + S[:3, 3]
    d = {f"q_{j}": np.rad2deg(m.q[:, k]) for k, j in enumerate(robot.joint_names)}
    return pd.DataFrame(d | {"x": p[:, 0], "y": p[:, 1], "z": p[:, 2], "sigma_p": m.sigma_p})


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("rigs")
    robots = tree_robots(URDF, ARMS)
    rng = np.random.default_rng(11)
    truth = perturb_tree(tree_of(robots, ARMS), rng)
    (left, right) = robots
    _frame(left, measure_frame(truth, ARMS[0], sample_joints(left, 40, rng), rng, 0.05)).to_csv(d / "run1.csv",
                                                                                               index=False)
    _frame(right, measure_frame(truth, ARMS[1], sample_joints(right, 40, rng), rng, 0.05), MOVED).to_csv(
        d / "run2-right.csv", index=False)
    _frame(left, measure_frame(truth, ARMS[0], sample_joints(left, 20, rng), rng, 0.05), MOVED).to_csv(
        d / "run2-left.csv", index=False)
    val = measure_frame(truth, ARMS[1], sample_joints(right, 50, rng), rng, 0.0)
    _frame(right, replace(val, sigma_p=np.full(50, 0.05)), MOVED).to_csv(d / "run2-right-val.csv", index=False)
    return d


def _run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _argv(d, out):
    return ["calibrate", d / "run1.csv", d / "run2-right.csv", d / "run2-left.csv", "--robot", URDF,
            "--frame-of", f"{d / 'run1.csv'}={ARMS[0]}", "--frame-of", f"{d / 'run2-right.csv'}={ARMS[1]}",
            "--frame-of", f"{d / 'run2-left.csv'}={ARMS[0]}", "-o", d / out]


@pytest.mark.slow  # two tree fits through the command line, one with its report (~3 s)
def test_a_rig_per_run_from_the_command_line(runs, capsys):
    d = runs
    # one rig for both runs: the fit misses every file by hundreds of times its σ (said per file), a wrong
    # input kincal does not trust (exit 3, tests/system/adversarial/test_trust.py); written when accepted
    code, out, err = _run([*_argv(d, "one.json"), "--max-iter", "15", "--accept-bad-fit"], capsys)
    assert code == 0 and err.count("warning: [block-misfit]") == 3, err
    assert json.loads((d / "one.json").read_text())["fit"]["sigma0"] > 30
    code, out, err = _run([*_argv(d, "rigs.json"), "--rig-of", f"{d / 'run2-right.csv'}=moved",
                           "--rig-of", f"{d / 'run2-left.csv'}=moved",
                           "--validate", d / "run2-right-val.csv", "--frame-of", f"{d / 'run2-right-val.csv'}={ARMS[1]}",
                           "--rig-of", f"{d / 'run2-right-val.csv'}=moved", "--report", d / "rigs-rep"], capsys)
    assert code == 0, err
    assert "rank 70 of the tree's complete-model count 70" in out and "rigs (tracker frames)" in out
    tree = json.loads((d / "rigs.json").read_text())  # read back by json
    assert tree["rank"] == 70 and tree["stack_rank"] == 70 + 6  # + the moved rig's pose
    assert 0.8 < tree["fit"]["sigma0"] < 1.2
    rigs = pd.DataFrame(tree["rigs"]).T  # and by pandas: one row per rig
    assert list(rigs.index) == ["tracker", "moved"] and list(rigs["reference"]) == [True, False]
    assert rigs.loc["moved", "files"] == [str(d / "run2-right.csv"), str(d / "run2-left.csv")]
    assert rigs.loc["moved", "frames"] == [ARMS[1], ARMS[0]]
    S = np.array(rigs.loc["moved", "rig_T_reference"])
    assert np.abs(S[:3, 3] - MOVED[:3, 3]).max() < 0.1 and np.abs(S[:3, :3] - MOVED[:3, :3]).max() < 1e-4
    assert np.allclose(np.array(rigs.loc["moved", "tracker_T_base"]), S @ np.array(rigs.loc["tracker",
                                                                                           "tracker_T_base"]))
    # held out in the moved rig: scored with its fitted pose, at the noise floor
    v = tree["validation"][0]
    assert v["error_after"]["mm"] < 0.1 < v["error_before"]["mm"]
    # the right hand is seen only through the moved rig: its CAL.json is in that rig's frame
    raw = json.loads((d / f"rigs.{ARMS[1]}.json").read_text())
    assert raw["options"]["rig"] == "moved" and raw["options"]["reference_rig"] == "tracker"
    assert json.loads((d / f"rigs.{ARMS[0]}.json").read_text())["options"]["rig"] == "tracker"
    cal = load_calibration(d / f"rigs.{ARMS[1]}.json")
    val = pd.read_csv(d / "run2-right-val.csv")
    q = np.deg2rad(val[[c for c in val.columns if c.startswith("q_")]].to_numpy())
    err_mm = np.linalg.norm(cal.model.fk(q)[:, :3, 3] - val[["x", "y", "z"]].to_numpy(), axis=1)
    assert np.sqrt(np.mean(err_mm ** 2)) < 0.1  # it predicts run 2's tracker readings
    _check_rig_report(d / "rigs-rep" / "index.html", tree["rigs"])
    code, out, err = _run(["show", d / "rigs.json"], capsys)
    assert code == 0 and "rigs (tracker frames)" in out and "moved" in out, err
    # analyze takes the rigs too: the tree's complete count, the rig's 6 among the stack's unknowns
    argv = _argv(d, "x.json")[:-2]
    code, out, err = _run(["analyze", *argv[1:], "--rig-of", f"{d / 'run2-right.csv'}=moved",
                           "--rig-of", f"{d / 'run2-left.csv'}=moved"], capsys)
    assert code == 0 and "rank 70 of the tree's complete-model count 70" in out, err


def _check_rig_report(page, rigs: dict) -> None:
    """The report's rig table, read back by lxml: one row per rig with its files, frames and, for the moved
    rig, its pose relative to the reference (mm, mrad) ± σ as the tree's JSON holds them."""
    from lxml import html

    from kincal.kinematics.transforms import log_so3

    doc = html.parse(str(page))
    (h2,) = doc.xpath("//h2[normalize-space()='Rigs (tracker frames)']")
    table = h2.xpath("following-sibling::table[1]")[0]
    head = [th.text_content() for th in table.xpath(".//th")]
    assert head[:4] == ["rig", "role", "files", "frames"] and head[4:] == [
        "tx (mm)", "ty (mm)", "tz (mm)", "rx (mrad)", "ry (mrad)", "rz (mrad)"]
    rows = {tr.xpath("td")[0].text_content(): [td.text_content() for td in tr.xpath("td")]
            for tr in table.xpath(".//tbody/tr")}
    assert list(rows) == list(rigs) == ["tracker", "moved"]
    for name, r in rigs.items():
        assert rows[name][2] == ", ".join(r["files"]) and rows[name][3] == ", ".join(r["frames"])
    assert rows["tracker"][1] == "reference" and rows["tracker"][4:] == ["—"] * 6
    S = np.array(rigs["moved"]["rig_T_reference"])
    want = np.concatenate([S[:3, 3], 1e3 * log_so3(S[:3, :3])])
    std = np.array(rigs["moved"]["rig_T_reference_std"], float) * [1, 1, 1, 1e3, 1e3, 1e3]
    cells = [c.split(" ± ") for c in rows["moved"][4:]]
    assert rows["moved"][1] == "further" and all(len(c) == 2 for c in cells)
    got, got_std = np.array([[float(v), float(s)] for v, s in cells]).T
    assert np.allclose(got, want, rtol=1e-5, atol=1e-6) and np.allclose(got_std, std, rtol=0.05)
    # the moved rig's translation is the simulated move, within its σ's scale
    assert np.abs(got[:3] - MOVED[:3, 3]).max() < 0.1
