"""Checks against the seed paper's own statements (Qiao et al. 2021)."""

import numpy as np

from kincal.calibration.calibrate import calibrate
from kincal.robots import load_robot
from kincal.robots.workspace import paper_cube
from kincal.sim.simulate import simulate


def test_paper_zrm_redundancy_matches_table_2():
    # Table 2: of the ZRM's axis and b parameters, b2y, b3y, b5y, b4z and b6z are redundant.
    robot = load_robot("staubli-tx60")
    meas, _ = simulate(robot, 50, seed=5, region=paper_cube())
    res = calibrate(robot, meas, "paper-zrm")
    assert set(res.analysis.redundant) == {"b2.y", "b3.y", "b5.y", "b4.z", "b6.z"}
    # 12 tangent-plane axis coordinates + 18 b components − 5 = 25 (the paper's 31 counts the six
    # non-physical scale directions of non-unit axes in eq (1)).
    assert len(res.analysis.kept) == 25


def test_complete_zrm_finds_30_with_rig_frames():
    robot = load_robot("staubli-tx60")
    meas, _ = simulate(robot, 50, seed=6, region=paper_cube())
    res = calibrate(robot, meas, "zrm")
    assert res.analysis.rank == 30 and len(res.analysis.kept) == 30
    assert {n for n in res.analysis.kept if n.startswith(("base.", "tool."))} == {
        f"{f}.{c}" for f in ("base", "tool") for c in ("tx", "ty", "tz", "rx", "ry", "rz")}


def test_tx60_table_1_geometry():
    m = load_robot("staubli-tx60").model
    np.testing.assert_allclose(m.u, [[0, 0, 1], [0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 1, 0], [0, 0, 1]])
    np.testing.assert_allclose(m.b, [[0, 0, 375], [0, 0, 0], [0, 20, 290], [0, 0, 310], [0, 0, 0], [0, 0, 0],
                                     [0, 0, 70]])
