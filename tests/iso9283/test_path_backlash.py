"""ISO 9283 path accuracy AT and repeatability RT on the twin with joint backlash.

The physics (kincal.sim.backlash): every cycle of a test path is the same sequence of commands (a
line run from P2 to P4 and back to its start between cycles, a circle around its loop), so once a
joint has moved more than its play its output lags b/2 behind the command against its direction of
travel — at the same place of the path in every cycle. The lag is an error of the path, not a
scatter: AT grows with b (linearly, by the lever of each joint to the target), RT stays the
arm's scatter. The path is judged against the twin's own true arm at the plan's joints, so no
calibration is involved and AT without backlash is the noise of the barycentres.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from kincal.cli import main
from kincal.iso9283.path import evaluate_path, make_path_plan
from kincal.iso9283.plan import cube_from_spec
from kincal.robots import load_robot
from kincal.sim.backlash import Backlash
from kincal.sim.iso9283 import PATH_SAMPLES, measure_iso9283, simulate_path

CUBE = (-185.464, -370.292, 370.281, 200.0)  # a TX60 test cube (tests/system/adversarial/_common.py)


@pytest.fixture(scope="module")
def tx60_cube():
    robot = load_robot("staubli-tx60")
    return robot, cube_from_spec(robot, np.array(CUBE[:3]), CUBE[3])


@pytest.fixture(scope="module")
def paths(tx60_cube):
    """Per kind: the commanded joints of a cycle as simulate_path makes them (a circle closed; 400
    points, the line 397 so that every fourth is one of the plan's 100 calculation points, whose
    joints are those), and the twin of seed 1 (built once)."""
    from kincal.sim.simulate import simulate_sets

    robot, cube = tx60_cube
    _, truth = simulate_sets(robot, [0], 1, orientation=False)
    out = {}
    for kind in ("line", "circle"):
        q = make_path_plan(robot, cube, kind, points=PATH_SAMPLES - 3 * (kind == "line")).q
        out[kind] = (np.vstack([q, q[:1]]) if kind == "circle" else q, q[::4])
    return out, truth


def _at_rt(robot, paths, kind, backlash, cycles=4):
    """AT / RT of the twin's path against its true arm at the plan's joints: over all cycles and over
    cycles 2 … n (the arm arriving at the start as it left it); the twin and the plan's joints."""
    (cycle_q, q), truth = paths[0][kind], paths[1]
    sim = measure_iso9283(truth, robot, np.tile(cycle_q, (cycles, 1)), orientation=False, backlash=backlash)
    cyc = np.repeat(np.arange(1, cycles + 1), len(cycle_q))
    command = truth.true_poses(q)[:, :3, 3]  # the true arm at the commanded joints: tracker frame
    later = cyc >= 2
    return (evaluate_path(sim.meas.position, cyc, command, kind, np.eye(4)),
            evaluate_path(sim.meas.position[later], cyc[later], command, kind, np.eye(4)), truth, q)


@pytest.mark.slow  # the module's twin and two 400-point paths: ~5 s on the loaded 2-core machine
def test_backlash_on_a_path_is_a_lag_at_and_no_scatter_rt(tx60_cube, paths):
    robot = tx60_cube[0]
    runs = {(kind, b): _at_rt(robot, paths, kind, None if b is None else Backlash((b,) * 6))[:2]
            for kind, b in (("line", None), ("line", 0.3e-3), ("line", 1e-3), ("circle", None), ("circle", 1e-3))}
    for (kind, b), (every, later) in runs.items():
        print(f"{kind}, b = {0 if b is None else 1e3 * b:g} mrad on every joint: AT_p {every['AT_p_mm']:.4f} mm, "
              f"RT_p {every['RT_p_mm']:.4f} mm (cycles 2 … n: AT_p {later['AT_p_mm']:.4f}, RT_p "
              f"{later['RT_p_mm']:.4f} mm)")
    for kind in ("line", "circle"):
        (plain, plain_later), (lost, lost_later) = runs[kind, None], runs[kind, 1e-3]
        assert plain["AT_p_mm"] < 0.015  # the barycentres' noise: 4 cycles of 5.5 µm scatter and the tracker's
        assert lost["AT_p_mm"] > 10 * plain["AT_p_mm"]
        # Cycles 2 … n run the same commands after the same return move: the same lag at each place, so
        # RT is the scatter, as without backlash (the same seed's draws).
        assert 0.6 < lost_later["RT_p_mm"] / plain_later["RT_p_mm"] < 1.5, kind  # max over ~99 points of 3 cycles
        assert np.median(lost_later["RT_mm"]) == pytest.approx(np.median(plain_later["RT_mm"]), abs=0.003)
    # Linear in b: AT_p is the largest normal deviation of the lag along the path, plus noise.
    ratio = runs["line", 1e-3][0]["AT_p_mm"] / runs["line", 0.3e-3][0]["AT_p_mm"]
    assert ratio == pytest.approx(1e-3 / 0.3e-3, rel=0.12)
    # The first cycle is not like the others: the twin's arm arrives at the start moving up in every
    # joint (kincal.sim.backlash), the later cycles as the path left it. On the circle, whose joints
    # move less than a degree, that different history lasts far into the loop and shows in RT.
    assert runs["circle", 1e-3][0]["RT_p_mm"] > 3 * runs["circle", None][0]["RT_p_mm"]


@pytest.mark.slow  # (shares the module's twin and paths)
def test_the_line_accuracy_with_backlash_is_the_hand_computed_lag(tx60_cube, paths):
    """Joints 2 and 3 with play b, the two that carry the line (each turns one way along it, by tens of
    degrees, ≫ b per calculation point): their outputs are b/2 behind, so the barycentre lies at the
    true arm's target with each turned by −b/2·sign(dq_j), and AT is that shift's component normal
    to the line (the along-line part only slides the crossing along the path)."""
    robot = tx60_cube[0]
    b = 1e-3
    _, res, truth, q = _at_rt(robot, paths, "line", Backlash.of_joints(6, {1: b, 2: b}))
    model = truth.target_model()
    qt = robot.to_model_joints(q) + truth.joint_offsets
    dq = np.diff(qt, axis=0)
    assert (np.abs(dq[:, 1:3]) > 5 * b).all() and (np.sign(dq[:, 1:3]) == np.sign(dq[0, 1:3])).all()
    lagged = qt.copy()
    lagged[:, 1:3] -= b / 2 * np.sign(dq[0, 1:3])
    p = model.fk(qt)[:, :3, 3]
    shift = model.fk(lagged)[:, :3, 3] - p
    tangent = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
    normal_shift = np.linalg.norm(shift - (shift @ tangent)[:, None] * tangent, axis=1)
    cmd = truth.true_poses(q)[:, :3, 3]  # the command as evaluated (tracker frame): which points were used
    idx = [int(np.argmin(np.linalg.norm(cmd - c, axis=1))) for c in np.array(res["command_mm"])]
    at, hand = np.array(res["AT_mm"]), normal_shift[idx]
    print(f"line, J2 and J3 with 1 mrad: AT {at.min():.4f} … {at.max():.4f} mm, hand {hand.min():.4f} … "
          f"{hand.max():.4f} mm, largest difference {np.abs(at - hand).max():.4f} mm")
    assert len(idx) > 90 and hand.max() > 0.05  # 1 mrad of J2, J3 at the target: tens of µm
    np.testing.assert_allclose(at, hand, atol=0.012)  # the barycentres' noise
    assert res["AT_p_mm"] == pytest.approx(hand.max(), abs=0.012)


@pytest.mark.slow  # three simulated streams through the CLI: ~4 s
def test_cli_simulate_path_with_backlash(tmp_path, tx60_cube):
    """`simulate --iso9283 --path line --backlash-mrad` streams what simulate_path(backlash=…) gives: the
    flag reaches the twin's path (pandas reads the streams back)."""
    robot, cube = tx60_cube
    streams = {}
    for name, extra in (("plain", []), ("lost", ["--backlash-mrad", "all=1"])):
        out = tmp_path / f"{name}.csv"
        assert main(["simulate", "--robot", "staubli-tx60", "--seed", "1", "--iso9283", "--path", "line",
                     "--region", "cube:" + ",".join(f"{v:g}" for v in CUBE), "--cycles", "3", "-o", str(out)]
                    + extra) == 0
        streams[name] = pd.read_csv(out)
    sim, cyc = simulate_path(robot, cube, "line", 3, 1, backlash=Backlash((1e-3,) * 6))
    np.testing.assert_allclose(streams["lost"][["x", "y", "z"]].to_numpy(), sim.meas.position, atol=1e-4)
    np.testing.assert_array_equal(streams["lost"]["cycle"].to_numpy(), cyc)
    moved = np.linalg.norm(streams["lost"][["x", "y", "z"]].to_numpy() - streams["plain"][["x", "y", "z"]].to_numpy(),
                           axis=1)
    assert 0.05 < np.median(moved) < 2.0  # 1 mrad at the TX60's reach: a few tenths of a millimetre
