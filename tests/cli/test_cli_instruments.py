"""``kincal analyze`` on an instrument's data file: the stacked rank analysis, the instrument read
from the columns, what it cannot see printed; a file that fits no instrument is refused (exit 2)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from kincal.calibration.calibrate import starting_model
from kincal.calibration.stack import analyze_stack
from kincal.cli import main
from kincal.io.observations import read_observations
from kincal.robots import load_robot
from kincal.robots.workspace import sample_poses


def _ballbar_file(path, robot, n=60):
    rng = np.random.default_rng(0)
    q = sample_poses(robot, n, rng)
    p = robot.model.fk(q)[:, :3, 3]
    pivots = np.array([[400.0, 0.0, 300.0], [300.0, 300.0, 200.0], [300.0, -300.0, 400.0]])
    which = np.arange(n) % 3
    frame = {f"q{j + 1}": np.rad2deg(q[:, j]) for j in range(q.shape[1])}
    frame |= {"distance_mm": np.linalg.norm(p - pivots[which], axis=1), "pivot": ["ABC"[i] for i in which]}
    pd.DataFrame(frame).to_csv(path, index=False)
    return path


def test_analyze_reads_a_ballbar_file_and_says_what_it_cannot_see(tmp_path, capsys):
    robot = load_robot("staubli-tx60")
    path = _ballbar_file(tmp_path / "bar.csv", robot)
    assert main(["analyze", str(path), "--robot", "staubli-tx60"]) == 0
    out = capsys.readouterr().out
    assert "60 pivot-distance observations (60 rows)" in out
    assert "the instrument's own unknowns: 9 (pivot.A.x" in out
    redundant = out.split("redundant (not determined by this instrument and these poses): ")[1].split("\n")[0]
    assert {"base.tx", "base.ty", "base.tz", "base.rx", "base.ry", "base.rz"} <= set(redundant.split(", "))
    # the same analysis as the library's
    a = analyze_stack(starting_model(robot.model, "zrm"), [read_observations(path, robot)])
    assert f"rank {a.rank} " in out and redundant.split(", ") == list(a.redundant)


def test_analyze_refuses_a_file_that_is_not_the_named_instruments(tmp_path, capsys):
    path = _ballbar_file(tmp_path / "bar.csv", load_robot("staubli-tx60"))
    assert main(["analyze", str(path), "--robot", "staubli-tx60", "--instrument", "plane-contact"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "column plane: missing column plane of plane-contact" in err
