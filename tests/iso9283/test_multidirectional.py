"""The multi-directional test (vAP): its plan's geometry, and vAP recovered from a run with a known
direction-dependent offset."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from kincal.cli import main
from kincal.iso9283.evaluate import IsoRun, evaluate_run, nominal_in_tracker
from kincal.iso9283.multidirectional import (
    APPROACH_FRACTION,
    MOTION_SUFFIX,
    VAP_POSES,
    make_multidirectional_plan,
    split_step,
)
from kincal.iso9283.plan import largest_cube
from kincal.robots import load_robot
from kincal.sim.iso9283 import simulate_iso9283
from tests.iso9283.cubes import TX60_CUBE


@pytest.fixture(scope="module")
def tx60():
    return load_robot("staubli-tx60")


@pytest.fixture(scope="module")
def plan(tx60):
    return make_multidirectional_plan(tx60, largest_cube(tx60, candidates=12, steps=6), cycles=3)


def test_every_arrival_comes_straight_along_its_axis(tx60, plan):
    T = tx60.model.fk(tx60.to_model_joints(plan.q))
    assert np.abs(T[:, :3, 3] - plan.T[:, :3, 3]).max() < 1e-6  # the joints reach the plan's targets
    assert tx60.within_limits(plan.q).all()
    positions = plan.cube.positions()
    arrivals = [i for i, p in enumerate(plan.pose_id) if not p.endswith(MOTION_SUFFIX)]
    assert len(arrivals) == 3 * 3 * len(VAP_POSES)
    for i in arrivals:
        pose, axis = split_step(plan.pose_id[i])
        assert plan.approach_from[i] == plan.pose_id[i] + MOTION_SUFFIX and plan.pose_id[i - 1] == plan.approach_from[i]
        np.testing.assert_allclose(plan.T[i, :3, 3], positions[pose], atol=1e-9)
        step = plan.T[i, :3, 3] - plan.T[i - 1, :3, 3]  # approach point → pose
        k = "xyz".index(axis)
        assert abs(abs(step[k]) - APPROACH_FRACTION * plan.cube.side) < 1e-9
        assert np.abs(np.delete(step, k)).max() < 1e-9
        np.testing.assert_allclose(plan.T[i, :3, :3], plan.cube.rotation, atol=1e-12)


def test_vap_is_the_largest_distance_between_the_directions_barycentres(tx60, plan):
    sim = simulate_iso9283(tx60, plan.q, seed=4)
    rig = sim.truth.rig
    # vAP compares the attained barycentres with each other: no command model enters it.
    pos = sim.meas.position.copy()
    rows = np.array([p == "P2@y" for p in plan.pose_id])
    pos[rows] += rig.tracker_T_base[:3, :3] @ [0.05, 0.0, 0.0]  # P2 reached along y: 50 µm further along base x
    meas = dataclasses.replace(sim.meas, position=pos)
    run = IsoRun(meas=meas, pose_id=plan.pose_id, cycle=plan.cycle, approach_from=plan.approach_from)
    nominal = nominal_in_tracker(tx60, rig.tracker_T_base, rig.flange_T_target)
    res = evaluate_run(run, tx60, nominal, rig.tracker_T_base, min_cycles=3)
    multi = {m["pose_id"]: m for m in res["before"]["multidirectional"]}
    assert set(multi) == set(VAP_POSES) and all(m["axes"] == ["x", "y", "z"] for m in multi.values())
    noise = 3 * sim.repeatability_mm / np.sqrt(3)  # barycentres of 3 cycles scatter by ~σ/√3 each
    assert multi["P2"]["vAP_p_mm"] == pytest.approx(0.05, abs=noise)
    assert multi["P1"]["vAP_p_mm"] < noise and multi["P4"]["vAP_p_mm"] < noise
    assert res["before"]["summary"]["vAP_p_max_mm"] == pytest.approx(multi["P2"]["vAP_p_mm"])
    assert not any(p["pose_id"].endswith(MOTION_SUFFIX) for p in res["before"]["poses"])
    assert res["before"]["distances"] == []  # no unidirectional pose: no AD/RD


@pytest.mark.slow
def test_cli_plan_simulate_evaluate_multidirectional(tmp_path, simulated):
    import json

    from kincal.calibration.calibrate import calibrate
    from kincal.io.calfile import save_calibration

    robot, meas, _ = simulated("staubli-tx60", seed=1)
    save_calibration(calibrate(robot, meas), tmp_path / "cal.json")
    plan_csv, run_csv, out = tmp_path / "plan.csv", tmp_path / "run.csv", tmp_path / "r.json"
    assert main(["iso9283", "plan", "staubli-tx60", "--multidirectional", "--cycles", "2", "--cube", TX60_CUBE,
                 "-o", str(plan_csv)]) == 0
    steps = pd.read_csv(plan_csv)
    assert len(steps) == 2 * 18 and steps["pose_id"].str.endswith(MOTION_SUFFIX).sum() == 18
    assert main(["simulate", "--robot", "staubli-tx60", "--seed", "1", "--iso9283", "--multidirectional", "--cycles",
                 "3", "--region", f"cube:{TX60_CUBE}", "-o", str(run_csv)]) == 0
    run = pd.read_csv(run_csv)
    assert len(run) == 3 * 9 and not run["pose_id"].str.endswith(MOTION_SUFFIX).any()  # the tracker reads arrivals
    assert main(["iso9283", "evaluate", str(run_csv), "--cal", str(tmp_path / "cal.json"), "--min-cycles", "3",
                 "-o", str(out)]) == 0
    res = json.loads(out.read_text())
    assert [m["pose_id"] for m in res["after"]["multidirectional"]] == list(VAP_POSES)
    assert res["after"]["summary"]["vAP_p_max_mm"] < 0.05  # the twin has no direction-dependent error


def test_multidirectional_needs_the_iso_run(tmp_path):
    assert main(["simulate", "--robot", "ur5e", "--multidirectional", "--poses", "5", "-o",
                 str(tmp_path / "s.csv")]) == 2
    assert not (tmp_path / "s.csv").exists()
