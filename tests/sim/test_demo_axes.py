"""Beyond six axes, end to end (issue 12): the demo's experiment, planning and predicted accuracy on
the 7-axis Panda, the TX60 on its 3 m track and the Cobra 600 SCARA.

The reports and files are read back with the standard library's HTML parser, matplotlib's PNG
reader and pandas, not kincal.
"""

from __future__ import annotations

import re
from html.parser import HTMLParser

import matplotlib.image
import numpy as np
import pandas as pd
import pytest

from kincal.cli import main
from kincal.robots import load_robot
from kincal.robots.workspace import paper_cube, paper_regions, sample_poses
from kincal.sim.simulate import simulate_sets
from kincal.sim.workspace import carrier_joints, experiment_regions, experiment_rig

NEW_ARMS = ("franka-panda", "staubli-tx60-track", "adept-cobra600")
# largest_cube(load_robot(name)) of each arm, its centre to 0.1 mm and its side rounded down to 1 mm
ISO_CUBES = {"franka-panda": "cube:-109.5,502.8,230.9,403", "staubli-tx60-track": "cube:2771.0,95.7,522.9,478",
             "adept-cobra600": "cube:256.4,-12.5,297.6,178"}


def _probe(offset_mm=100.0):
    T = np.eye(4)
    T[2, 3] = offset_mm
    return T


def test_the_paper_arm_keeps_the_paper_boxes_and_the_default_rig():
    boxes = experiment_regions(load_robot("staubli-tx60"))
    assert not boxes.derived and boxes.cube == paper_cube() and boxes.regions == paper_regions()
    assert experiment_rig(boxes, 0) is None


def test_carriers_are_the_leading_prismatic_joints_only():
    assert carrier_joints(load_robot("staubli-tx60-track")).tolist() == [True] + [False] * 6
    assert not carrier_joints(load_robot("adept-cobra600")).any()  # the quill is part of the arm
    assert not carrier_joints(load_robot("franka-panda")).any()


@pytest.mark.parametrize("name", NEW_ARMS)
def test_boxes_come_from_the_arms_own_workspace(name):
    robot = load_robot(name)
    boxes = experiment_regions(robot)
    assert boxes.derived and set(boxes.regions) == {"centre", "up", "down", "left", "right"}
    cube = boxes.cube
    for region in boxes.regions.values():
        assert np.all(region.lower >= cube.lower - 1e-9) and np.all(region.upper <= cube.upper + 1e-9)
    # every box is reachable with the rig's nominal probe: at least 1 % of random configurations
    for box in [cube, *boxes.regions.values()]:
        _, stats = sample_poses(robot, 1, np.random.default_rng(5), region=box, target=_probe(), batch=8000,
                                max_tries=8000, return_stats=True)
        assert stats["acceptance"] > 0.01, (name, box.describe(), stats)
    assert experiment_regions(robot).to_dict() == boxes.to_dict()  # seeded


def test_track_boxes_span_the_rail_and_scara_boxes_fit_its_flat_workspace():
    track = experiment_regions(load_robot("staubli-tx60-track"))
    np.testing.assert_allclose(track.travel_mm, [3000.0, 0.0, 0.0], atol=1e-9)
    assert track.cube.lower[0] < 0.0 and track.cube.upper[0] > 3000.0  # the whole rail and the arm's reach
    assert abs(track.heading @ [1.0, 0.0, 0.0]) < 1e-12  # the arm works beside its rail
    left, right = track.regions["left"].centre, track.regions["right"].centre
    assert abs(left[0] - right[0]) > 1500.0 and left[1] == right[1]  # left / right lie along the rail
    scara = experiment_regions(load_robot("adept-cobra600"))
    side = np.broadcast_to(np.asarray(scara.cube.side), (3,))
    assert side[2] <= 210.0 and side[2] <= 0.5 * min(side[:2])  # the quill's stroke, not a cube
    assert np.hypot(*scara.cube.centre[:2]) < 600.0  # inside the 600 mm reach, not at the paper's x = 550 + 500


def test_the_tracker_sees_every_track_pose_within_its_range():
    robot = load_robot("staubli-tx60-track")
    boxes = experiment_regions(robot)
    for seed in range(4):
        rig = experiment_rig(boxes, seed)
        (meas,), _ = simulate_sets(robot, [60], seed=seed, region=boxes.cube, rig=rig)
        dist = np.linalg.norm(meas.position, axis=1)  # tracker frame: distance from the tracker head
        assert 1500.0 <= dist.min() and dist.max() <= 20000.0, (seed, dist.min(), dist.max())
        assert meas.q[:, 0].min() < 500.0 and meas.q[:, 0].max() > 2500.0  # spread along the rail
    with pytest.raises(ValueError, match="too large for a tracker"):
        experiment_rig(boxes, 0, max_range_mm=5000.0)


class _Report(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.images.append(dict(attrs).get("src", ""))

    def handle_data(self, data):
        self.text.append(data)


@pytest.mark.slow
@pytest.mark.parametrize("name", NEW_ARMS)
def test_demo_runs_on_the_arm_and_its_report_renders(tmp_path, capsys, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--robot", name, "--trials", "1", "--workers", "1", "--report", "rep"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert f"({name} twin" in out and "paper reports" not in out
    assert "ISO 9283" in out and "compensated" in out
    html = (tmp_path / "rep" / "index.html").read_text(encoding="utf-8")
    page = _Report()
    page.feed(html)
    text = " ".join(page.text)
    assert not re.search(r"\bnan\b|\binf\b", text, re.IGNORECASE)
    assert "paper (published)" not in text  # the paper's TX60 numbers are not put beside this arm's
    assert name in text and "ISO 9283" in text and "Compensation on the true arm" in text
    figures = {"fig3_position_per_pose.png", "fig8_workspace_poses.png", "fig9_regions.png",
               "iso9283_accuracy.png", "iso9283_clusters.png"}
    assert figures <= set(page.images)
    for src in page.images:
        img = matplotlib.image.imread(tmp_path / "rep" / src)
        assert img.shape[0] > 100 and img.shape[1] > 100 and float(img[..., :3].std()) > 0.01, src
    if name == "adept-cobra600":
        assert "positions: fewer than six joints" in out


@pytest.mark.parametrize("name", NEW_ARMS)
def test_plan_and_accuracy_run_on_the_arm(tmp_path, capsys, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    robot = load_robot(name)
    extra = ["--tracker", "1500,-3000,1200"] if name == "staubli-tx60-track" else []
    assert main(["plan", name, "--poses", "30", "--candidates", "600", "--seed", "1", "-o", "plan.csv", *extra]) == 0
    out = " ".join(capsys.readouterr().out.split())
    n_complete = 4 * robot.model.joint_types.count("R") + 2 * robot.model.joint_types.count("P") + 6
    assert f"{n_complete} identifiable parameters, plan rank {n_complete}" in out
    plan = pd.read_csv("plan.csv")
    assert len(plan) == 30 and plan.shape[1] == robot.n_joints and np.isfinite(plan.to_numpy()).all()
    if name == "staubli-tx60-track":
        assert np.ptp(plan.iloc[:, 0]) > 2000.0  # the plan uses the rail (mm)
    assert main(["simulate", "--robot", name, "--poses", "60", "--seed", "3", "-o", "m.csv"]) == 0
    assert main(["calibrate", "m.csv", "--robot", name, "--method", "zrm", "-o", "cal.json"]) == 0
    capsys.readouterr()
    assert main(["accuracy", "cal.json", "--points", "200", "-o", "map.csv"]) == 0
    amap = pd.read_csv("map.csv")
    assert len(amap) == 200 and np.isfinite(amap.to_numpy()).all()
    sigma = amap["sigma_pos_mm"].to_numpy()
    assert 0.0 < np.median(sigma) < 0.1  # µm-level parameter uncertainty of a 60-pose calibration


@pytest.mark.slow
@pytest.mark.parametrize("name", NEW_ARMS)
def test_simulate_cli_uses_the_arms_box_and_one_rig_per_seed(tmp_path, capsys, monkeypatch, name):
    import json

    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--robot", name, "--poses", "50", "--seed", "6", "-o", "s.csv", "--truth", "t.json"]) == 0
    # The ISO run's cube is given (the largest cube of each arm, rounded down): the rig does not depend
    # on the cube, and searching for it (largest_cube, ~2 s an arm) is tested in tests/iso9283.
    assert main(["simulate", "--robot", name, "--iso9283", "--cycles", "2", "--seed", "6", "-o", "i.csv",
                 "--truth", "ti.json", "--region", ISO_CUBES[name]]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "calibration-box" in out and "paper-cube" not in out
    meas = pd.read_csv("s.csv")
    dist = np.linalg.norm(meas[["x", "y", "z"]].to_numpy(), axis=1)
    assert dist.min() >= 1500.0 and dist.max() <= 20000.0  # within the tracker's range, clear of its head
    box = experiment_regions(load_robot(name)).cube
    truth = json.loads((tmp_path / "t.json").read_text())
    base_T_tracker = np.linalg.inv(np.array(truth["rig"]["tracker_T_base"]))
    assert not box.contains(base_T_tracker[:3, 3][None])[0]
    # the ISO run of the same seed measures the same arm with the same tracker
    iso_truth = json.loads((tmp_path / "ti.json").read_text())
    np.testing.assert_allclose(iso_truth["rig"]["tracker_T_base"], truth["rig"]["tracker_T_base"], atol=0)
    if name == "staubli-tx60-track":
        assert meas["q1"].min() < 500.0 and meas["q1"].max() > 2500.0  # along the whole rail


@pytest.mark.slow
def test_a_paper_method_that_refuses_the_arm_is_reported_not_run(tmp_path):
    """The paper's CPA conversion moves a UR5e's tool by hundreds of mm (it suits the TX60 only):
    the experiment reports it as not applicable and runs every other method."""
    from kincal.report import write_experiment_report
    from kincal.sim.experiment import run_experiment

    exp = run_experiment(seed=2, robot="ur5e", n_cal=30, n_test=10, n_region=8)
    keys = [m["key"] for m in exp["methods"]]
    assert "paper-zrm-mdh" not in keys and {"before", "paper-mdh", "zrm", "hayati-mdh", "zrm-mdh"} <= set(keys)
    assert "CPA conversion only suits arms like the TX60" in exp["skipped"]["paper-zrm-mdh"]["reason"]
    assert all(m["paper"] is None for m in exp["methods"])
    page = _Report()
    page.feed(write_experiment_report(exp, tmp_path / "rep").read_text(encoding="utf-8"))
    text = " ".join(" ".join(page.text).split())
    assert "paper: ZRM→MDH (CPA + T0): not applicable to this arm" in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)


def test_compliance_defaults_that_do_not_fit_the_arm_fail_at_once():
    from kincal.sim.gravity import Compliance

    with pytest.raises(ValueError, match="franka-panda has 7 joints: default joint stiffness"):
        Compliance.for_robot(load_robot("franka-panda"))
    c = Compliance.for_robot(load_robot("adept-cobra600"), stiffness=(2e5, 1e5, 1e3, 1e4),
                             link_masses_kg=(8.0, 5.0, 1.0, 0.5))
    assert c.masses_for(4).tolist() == [8.0, 5.0, 1.0, 0.5, 3.0]  # the file states no payload: 3 kg


def test_targets_at_a_joint_limit_are_compensated_next_to_the_program():
    """The real arm reaches each target at the program's joints, some of them a hair inside a limit,
    where the nominal model needs a joint beyond it: the compensation must stay on the program's
    branch (not jump to another one far away, track included)."""
    from kincal.compensation.targets import compensate, tcp_models
    from kincal.kinematics.ik import redundancy_weights, solve_ik
    from kincal.kinematics.transforms import inv_T

    robot = load_robot("staubli-tx60-track")
    (meas,), truth = simulate_sets(robot, [60], seed=8)
    from kincal.calibration.calibrate import calibrate

    cal = calibrate(robot, meas, "zrm-mdh")
    rng = np.random.default_rng(3)
    lo, hi = robot.limits.T
    q = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo), (120, 7))
    joint = rng.integers(1, 7, len(q))  # one revolute joint per row 0.02° inside its upper or lower limit
    side = rng.random(len(q)) < 0.5
    q[np.arange(len(q)), joint] = np.where(side, hi[joint] - np.deg2rad(0.02), lo[joint] + np.deg2rad(0.02))
    target = inv_T(cal.tracker_T_base) @ truth.true_poses(q)
    nom_model = tcp_models(cal)[1]
    nom = solve_ik(nom_model, target, q, reference=q, weights=redundancy_weights(nom_model, q, False),
                   limits=robot.limits)
    assert (nom.status == "limit").sum() >= 3  # the case under test: the nominal arm stops at the limit
    comp = compensate(cal, target, q)
    assert comp.ok.mean() >= 0.95
    dq = (comp.q - q)[comp.ok]
    assert np.abs(np.rad2deg(dq[:, 1:])).max() < 1.0 and np.abs(dq[:, 0]).max() < 1.0
