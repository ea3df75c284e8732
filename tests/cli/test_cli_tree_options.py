"""``kincal calibrate --frame-of`` with the single-chain options a tree takes (issue 19): --level,
--residuals (one table with a frame column, read back by pandas), --report (read back by lxml),
the fit-quality warnings with --strict; and the options it still refuses, in one line."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from kincal.io.calfile import load_calibration
from tests.cli.test_cli_tree import ARMS, URDF, _run, files  # noqa: F401  (the module's twin files)


def _argv(d, *extra):
    return ["calibrate", d / "left.csv", d / "right.csv", "--robot", URDF, "--frame-of", f"{d / 'left.csv'}={ARMS[0]}",
            "--frame-of", f"{d / 'right.csv'}={ARMS[1]}", *extra]


@pytest.mark.slow  # one tree fit with zeros, its residual table and report (~2 s)
def test_level_residuals_and_report_of_a_tree(files, capsys):  # noqa: F811
    from lxml import html

    d = files
    code, out, err = _run(_argv(d, "--validate", d / "left-val.csv", "--frame-of", f"{d / 'left-val.csv'}={ARMS[0]}",
                                "--level", "joint-offsets", "--residuals", d / "lv.csv", "--report", d / "lv-rep",
                                "-o", d / "lv.json"), capsys)
    assert code == 0, err
    assert "level joint-offsets" in out
    tree = json.loads((d / "lv.json").read_text())
    assert tree["level"] == "joint-offsets" and set(tree["zeros"]) >= {"torso_2_joint", "arm_left_3_joint"}
    identified = {r["name"] for r in tree["parameters"] if r["status"] == "identified"}
    assert all(n.startswith(("base.", "tool.", "zero.")) for n in identified)  # the lines stay nominal
    # each frame's CAL.json (json, and kincal's checked reader): the level, its joints' zeros as the tree has them
    for f in ARMS:
        raw = json.loads((d / f"lv.{f}.json").read_text())
        assert raw["options"]["level"] == "joint-offsets"
        zeros = raw["options"]["tree"]["zeros"]
        assert zeros and all(zeros[j] == tree["zeros"][j] for j in zeros)
        assert load_calibration(d / f"lv.{f}.json").data["options"]["tree"]["frame"] == f
    # the residuals: one line per residual row, a frame column; their RMS is the tree's own figure per file
    r = pd.read_csv(d / "lv.csv")
    assert list(r.columns[:4]) == ["set", "file", "frame", "instrument"]
    assert len(r) == 3 * (30 + 30 + 40)
    for b in tree["blocks"]:
        rows = r[(r["set"] == "calibration") & (r["frame"] == b["frame"])]
        assert len(rows) == 3 * b["observations"]
        assert np.sqrt(np.mean(rows["after"] ** 2)) == pytest.approx(b["rms_after"]["mm"], rel=1e-5)
    assert set(r.loc[r["set"] == "validation", "frame"]) == {ARMS[0]}
    # the report: one page with a section per frame and a residual figure per file
    page = html.parse(str(d / "lv-rep" / "index.html")).getroot()
    heads = [h.text_content() for h in page.iter("h2")]
    assert [f"Frame {f}" for f in ARMS] == [h for h in heads if h.startswith("Frame ")]
    assert "Coordinates the frames share" in heads and "Held-out observations" in heads
    imgs = [i.get("src") for i in page.iter("img")]
    assert len(imgs) == 3 and all((d / "lv-rep" / s).is_file() for s in imgs)


@pytest.mark.slow  # one tree fit (~1 s)
def test_strict_stops_a_tree_fit_with_warnings_before_anything_is_written(files, capsys):  # noqa: F811
    d = files
    # the rig frames only: the arms' errors stay in the residuals, far above the files' σ
    code, out, err = _run(_argv(d, "--level", "registration", "--strict", "--residuals", d / "st.csv",
                                "-o", d / "st.json"), capsys)
    assert code == 3, err
    assert "warning: [sigma0]" in err and "--strict" in err
    assert not list(d.glob("st*"))


@pytest.mark.parametrize("extra, fragment", [
    (["--cv", "5"], "--cv is not available for a tree calibration"),
    (["--compliance"], "--compliance is not available"),
    (["--level", "auto"], "--level auto chooses the model by cross-validation"),
    (["--fix", "S2.r9"], "cannot fix 'S2.r9'"),
])
def test_options_a_tree_does_not_take_are_one_line(files, capsys, extra, fragment):  # noqa: F811
    d = files
    code, out, err = _run(_argv(d, *extra, "-o", d / "no.json"), capsys)
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1, err
    assert not list(d.glob("no*"))


def test_analyze_a_tree_counts_its_rank_against_the_complete_model(files, capsys):  # noqa: F811
    d = files
    argv = ["analyze", d / "left.csv", d / "right.csv", "--robot", URDF,
            "--frame-of", f"{d / 'left.csv'}={ARMS[0]}", "--frame-of", f"{d / 'right.csv'}={ARMS[1]}"]
    code, out, err = _run(argv, capsys)
    assert code == 0, err
    assert "rank 70 of the tree's complete-model count 70" in out and "do not excite" not in out
    rows = {ln.split("\t")[0]: ln.split("\t") for ln in out.splitlines() if "\t" in ln}
    assert rows["S2.r1"][1:] == [", ".join(ARMS), "identifiable"] and rows["S1.r1"][2] == "redundant"
    # the torso held still in every file: its second joint's line is no longer seen
    for side in ("left", "right"):
        t = pd.read_csv(d / f"{side}.csv")
        t[["q_torso_1_joint", "q_torso_2_joint"]] = 0.0
        t.to_csv(d / f"still-{side}.csv", index=False)
    code, out, err = _run(["analyze", d / "still-left.csv", d / "still-right.csv", "--robot", URDF,
                           "--frame-of", f"{d / 'still-left.csv'}={ARMS[0]}",
                           "--frame-of", f"{d / 'still-right.csv'}={ARMS[1]}"], capsys)
    assert code == 0, err
    rows = {ln.split("\t")[0]: ln.split("\t") for ln in out.splitlines() if "\t" in ln}
    rank = int(out.split(" of the tree's complete-model count 70")[0].rsplit("rank ", 1)[1])
    assert rank < 70 and "— the poses do not excite the complete tree" in out
    assert rows["S2.r1"][2] == "redundant" and rows["S2.t1"][2] == "redundant"
