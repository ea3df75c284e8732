"""Beyond six axes (issue 12): the simulator, counts, conversions and the CLI on the 7-axis arm,
the arm on a track and the SCARA."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from kincal.calibration.calibrate import calibrate
from kincal.calibration.quality import complete_count
from kincal.cli import main
from kincal.kinematics.convert import convert, fk_discrepancy
from kincal.robots import load_robot
from kincal.robots.workspace import sample_poses, travel_centre
from kincal.sim.simulate import simulate_sets


def test_complete_count_counts_prismatic_joints_as_two():
    assert complete_count("RRRRRRR", "pose") == 34 and complete_count("RRRRRRR", "position") == 31
    assert complete_count("PRRRRRR", "pose") == 32 and complete_count("PRRRRRR", "position") == 29
    assert complete_count("RRPR", "pose") == 20 and complete_count("RRPR", "position") == 17


def test_track_poses_spread_along_the_rail_and_the_tracker_faces_its_middle():
    robot = load_robot("staubli-tx60-track")
    np.testing.assert_allclose(travel_centre(robot), [1500.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(travel_centre(load_robot("staubli-tx60")), 0.0, atol=1e-12)
    for seed in range(3):
        (meas,), truth = simulate_sets(robot, [80], seed=seed)
        track = meas.q[:, 0]
        assert track.min() < 400.0 and track.max() > 2600.0  # the whole rail, not one end
        base_T_tracker = np.linalg.inv(truth.rig.tracker_T_base)
        horizontal = np.hypot(*(base_T_tracker[:2, 3] - [1500.0, 0.0]))
        assert 2000.0 <= horizontal <= 4000.0
        # every target within a tracker's range (AT960 6DoF: 20 m), each measured with its range's noise
        dist = np.linalg.norm(meas.position, axis=1)
        assert dist.max() < 6000.0
        true_dist = np.linalg.norm(truth.true_poses(meas.q)[:, :3, 3], axis=1)
        sigma = np.sqrt(truth.rig.tracker_sigma(true_dist) ** 2 + truth.rig.repeatability_sigma ** 2)
        np.testing.assert_allclose(meas.sigma_p[:, 0] if meas.sigma_p.ndim > 1 else meas.sigma_p, sigma, rtol=1e-6)
        assert np.ptp(sigma) > 0.1 * sigma.min()  # near and far ends of the rail are measured differently


def test_scara_and_panda_poses_pass_the_singularity_test():
    for name in ("adept-cobra600", "franka-panda"):
        q, stats = sample_poses(load_robot(name), 200, 1, return_stats=True)
        assert stats["acceptance"] > 0.5, name
    q = sample_poses(load_robot("adept-cobra600"), 200, 2)
    assert np.ptp(q[:, 2]) > 150.0  # the quill over most of its 210 mm


def test_calibrated_scara_converts_exactly_and_dh_family_warns():
    robot = load_robot("adept-cobra600")
    (meas,), _ = simulate_sets(robot, [50], seed=4)
    res = calibrate(robot, meas, "zrm")
    assert res.analysis.rank == 20 and res.warnings == []
    for to in ("hayati-mdh", "dh", "craig-mdh"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            table = convert(res.robot_model, to)
        dp, dr = fk_discrepancy(res.robot_model, table, limits=robot.limits)
        assert dp < 1e-5 and dr < 1e-9  # exact, if ill-conditioned
        assert any("joint 3 is prismatic" in str(w.message) and "zrm or poe" in str(w.message) for w in caught), to
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # exactly parallel nominal axes: nothing to warn about
        convert(robot.model, "hayati-mdh")
        convert(res.robot_model, "poe")


@pytest.mark.parametrize("name, expected", [("staubli-tx60-track", 32), ("adept-cobra600", 20)])
def test_analyze_prints_the_count(tmp_path, capsys, monkeypatch, name, expected):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--robot", name, "--poses", "40", "--seed", "2", "-o", "s.csv"]) == 0
    capsys.readouterr()
    assert main(["analyze", "s.csv", "--robot", name]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert f"N = 4R + 2P + 6 = {expected}; found {expected}" in out
