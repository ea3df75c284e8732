"""The issue-21 inputs: floors, keep-out boxes, regions, tracker orientation columns, ISO 9283 commands.

Part of the adversarial catalogue (tests/system/adversarial/: see _common.py for the Case type)."""

from __future__ import annotations

import numpy as np
import pytest

from kincal.cli import main
from tests.system.adversarial._common import (
    Case,
    _run_case,
)

# --------------------------------------------------------------------------------------------
# Issue 21: plans above the floor, tracker orientation columns, a plan evaluated as a run
# --------------------------------------------------------------------------------------------






T21_CASES = [
    # plan: regions, floor, keep-out boxes
    Case("plan-box-flat", ("plan", "abb-irb1600", "--poses", "40", "-o", "p.csv", "--region",
                           "box:300,-300,200,300,300,700"), fragment="flat along x"),
    Case("plan-box-3-values", ("plan", "abb-irb1600", "--poses", "40", "-o", "p.csv", "--region", "box:1,2,3"),
         fragment="--region"),
    Case("plan-region-kind", ("plan", "abb-irb1600", "--poses", "40", "-o", "p.csv", "--region", "ball:1,2,3,4"),
         fragment="box:X0,Y0,Z0,X1,Y1,Z1"),
    Case("plan-floor-text", ("plan", "abb-irb1600", "--poses", "40", "-o", "p.csv", "--floor", "abc"),
         fragment="--floor 'abc'"),
    Case("plan-floor-nan", ("plan", "abb-irb1600", "--poses", "40", "-o", "p.csv", "--floor", "nan"),
         fragment="--floor 'nan'"),
    Case("plan-keep-out-on-the-foot", ("plan", "abb-irb1600", "--poses", "40", "-o", "p.csv", "--keep-out",
                                       "box:-100,-100,0,100,100,100"), fragment="foot of abb-irb1600"),
    Case("plan-keep-out-bad", ("plan", "abb-irb1600", "--poses", "40", "-o", "p.csv", "--keep-out", "0,0,0,1,1,1"),
         fragment="--keep-out"),
    Case("plan-region-below-the-floor", ("plan", "abb-irb1600", "--poses", "40", "--candidates", "200", "-o", "p.csv",
                                         "--region", "box:400,-300,-600,900,300,-100"), fragment="found only 0 of 200"),
    # iso9283 plan and simulate: the same floor and keep-out boxes
    Case("iso9283-plan-floor-text", ("iso9283", "plan", "staubli-tx60", "-o", "p.csv", "--floor", "abc"),
         fragment="--floor 'abc'"),
    Case("iso9283-plan-keep-out-on-the-foot", ("iso9283", "plan", "staubli-tx60", "-o", "p.csv", "--keep-out",
                                               "box:-100,-100,0,100,100,100"), fragment="foot of staubli-tx60"),
    Case("iso9283-plan-cube-below-the-floor", ("iso9283", "plan", "staubli-tx60", "-o", "p.csv", "--cube",
                                               "450,0,-150,100"), fragment="below the floor"),
    Case("simulate-floor-nan", ("simulate", "--robot", "abb-irb1600", "--poses", "10", "-o", "m.csv", "--floor",
                                "nan"), fragment="--floor 'nan'"),
    Case("simulate-keep-out-on-the-foot", ("simulate", "--robot", "abb-irb1600", "--poses", "10", "-o", "m.csv",
                                           "--keep-out", "box:-100,-100,0,100,100,100"), fragment="foot of abb-irb1600"),
    Case("simulate-region-below-the-floor", ("simulate", "--robot", "abb-irb1600", "--poses", "10", "-o", "m.csv",
                                             "--region", "box:400,-300,-600,900,300,-100"),
         fragment="above the floor z = 0 mm"),
    Case("simulate-iso9283-keep-out-on-the-foot", ("simulate", "--robot", "staubli-tx60", "--iso9283", "-o", "m.csv",
                                                   "--keep-out", "box:-100,-100,0,100,100,100"),
         fragment="foot of staubli-tx60"),
    # tracker exports: Euler columns are never dropped silently
    Case("tracker-euler-no-convention", ("import", "tracker", "euler.csv", "joints_for_tracker.csv", "-o", "m.csv"),
         fragment="euler.csv, line 1, column Rx [deg]"),
    Case("tracker-euler-partial", ("import", "tracker", "euler-partial.csv", "joints_for_tracker.csv", "-o", "m.csv",
                                   "--euler", "fixed-xyz"), fragment="missing Rz"),
    Case("tracker-euler-unit", ("import", "tracker", "euler-grad.csv", "joints_for_tracker.csv", "-o", "m.csv",
                                "--euler", "fixed-xyz"), fragment="column Rx [grad]"),
    Case("tracker-euler-without-columns", ("import", "tracker", "tracker_export.csv", "joints_for_tracker.csv", "-o",
                                           "m.csv", "--euler", "fixed-xyz"), fragment="no Rx, Ry, Rz columns"),
    Case("tracker-euler-and-quaternion", ("import", "tracker", "quat-and-euler.csv", "joints_for_tracker.csv", "-o",
                                          "m.csv", "--euler", "moving-xyz"), fragment="orientation twice"),
    # an ISO 9283 plan is not a measured run
    Case("iso9283-plan-as-run", ("iso9283", "evaluate", "iso-plan.csv", "--robot", "staubli-tx60", "-o", "r.json"),
         fragment="iso-plan.csv, line 2, column x"),
]


@pytest.mark.parametrize("case", T21_CASES, ids=lambda c: c.id)
def test_issue21_bad_inputs(case, t21_ws, capsys):
    _run_case(case, t21_ws, capsys)


def test_plan_keeps_the_arm_above_the_floor_and_out_of_keep_out_boxes(tmp_path, monkeypatch, capsys):
    """``plan`` put 13 of 40 IRB 1600 poses with the flange below its base plane (down to
    z = −368 mm); every joint point, the flange and the target now stay above the floor, and no
    segment of the arm enters a ``--keep-out`` box."""
    from kincal.calibration.plan import candidate_poses
    from kincal.io.measurements import read_joints
    from kincal.robots import load_robot
    from kincal.robots.workspace import Region, link_points, segments_cross_box

    monkeypatch.chdir(tmp_path)
    irb = load_robot("abb-irb1600")
    free = candidate_poses(irb, 2000, 0, floor_mm=None)
    pts = link_points(irb.model, irb.to_model_joints(free))
    assert (pts[..., 2].min(axis=1) < -1.0).mean() > 0.03  # without a floor, 5.7 % of the candidates reach under it
    box = Region.from_corners((500, -300, 200), (900, 300, 700))
    for extra, floor in (((), 0.0), (("--floor", "150"), 150.0)):
        argv = ["plan", "abb-irb1600", "--poses", "40", "--candidates", "1500", "-o", "p.csv", "--target", "0,0,100",
                "--keep-out", "box:500,-300,200,900,300,700", *extra]
        assert main(argv) == 0, capsys.readouterr().err
        assert f"above the floor z = {floor:g} mm, clear of 1 keep-out box" in capsys.readouterr().out
        q, _ = read_joints("p.csv", n_joints=6)
        model = irb.model.with_frames(tool=irb.model.tool @ np.array(
            [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 100.0], [0, 0, 0, 1]]))
        qm = irb.to_model_joints(q)
        arm = np.concatenate([link_points(irb.model, qm), model.fk(qm)[:, None, :3, 3]], axis=1)[:, 2:]
        assert arm[..., 2].min() >= floor - 1e-6
        assert not segments_cross_box(arm[:, :-1], arm[:, 1:], box).any()
        assert not box.contains(arm).any()
    assert main(["plan", "abb-irb1600", "--poses", "40", "--candidates", "300", "-o", "p.csv", "--floor", "off"]) == 0
    assert "no floor" in capsys.readouterr().out


@pytest.mark.slow
def test_iso9283_plans_and_simulated_poses_keep_the_arm_above_the_floor(tmp_path, monkeypatch, capsys):
    """``iso9283 plan`` and ``simulate`` had no floor: the UR5e's largest test cube had its arm down
    to z = −238 mm, and simulated poses anywhere in reach reached under the base plane. Both now
    keep every joint point, the flange and the target above ``--floor`` (default the base plane)
    and out of ``--keep-out`` boxes — the test :func:`kincal.robots.workspace.arm_clear` that
    ``sample_poses`` applies and ``plan`` uses."""
    import pandas as pd

    from kincal.io.measurements import read_measurements
    from kincal.iso9283.plan import cube_from_spec, largest_cube, make_plan
    from kincal.robots import load_robot
    from kincal.robots.workspace import Region, arm_clear, link_points, sample_poses

    monkeypatch.chdir(tmp_path)
    ur = load_robot("ur5e")
    # The largest cube found without a floor (largest_cube(ur, floor_mm=None)): its plan goes under
    # the floor; with the floor the same cube is reached on a branch that stays above it.
    free = cube_from_spec(ur, (-279.001, 181.568, 294.783), 399.93, floor_mm=None)
    q = make_plan(ur, free, 2, floor_mm=None).q
    assert not arm_clear(ur, q).all() and link_points(ur.model, ur.to_model_joints(q))[:, 2:, 2].min() < -100
    assert arm_clear(ur, make_plan(ur, free, 2).q).all()
    kept = largest_cube(ur)
    assert arm_clear(ur, make_plan(ur, kept, 2).q).all()
    cube = ",".join(f"{v:.3f}" for v in (*kept.centre, 0.8 * kept.side))
    box = "box:-1000,-1000,750,1000,1000,900"
    # A raised floor 50 mm under the test positions' lowest point (and at most 100 mm).
    high = float(np.floor(min(100.0, kept.centre[2] - 0.8 * 0.4 * kept.side - 50.0)))
    for extra, floor in (((), 0.0), (("--floor", f"{high:g}", "--keep-out", box), high)):
        assert main(["iso9283", "plan", "ur5e", "--cube", cube, "--cycles", "2", "-o", "iso.csv", *extra]) == 0
        assert f"above the floor z = {floor:g} mm" in capsys.readouterr().out
        q = np.deg2rad(pd.read_csv("iso.csv")[[f"q{k}" for k in range(1, 7)]].to_numpy())
        pts = link_points(ur.model, ur.to_model_joints(q))[:, 2:]
        assert pts[..., 2].min() >= floor - 1e-6 and arm_clear(ur, q, floor).all()
        if extra:
            assert arm_clear(ur, q, floor, [Region.from_corners((-1000, -1000, 750), (1000, 1000, 900))]).all()
    # arm_clear is sample_poses' own test: the draws with the floor are those without it that pass.
    irb = load_robot("abb-irb1600")
    q_free = sample_poses(irb, 600, 3, floor_mm=None)
    ok = arm_clear(irb, q_free)
    assert 0.03 < 1 - ok.mean() < 0.5
    n = int(ok.sum()) - 40
    np.testing.assert_array_equal(sample_poses(irb, n, 3, floor_mm=0.0), q_free[ok][:n])
    # simulate: the default floor, --floor off to lift it.
    assert main(["simulate", "--robot", "ur5e", "--poses", "30", "--region", "box:-800,-800,-400,800,800,900",
                 "-o", "m.csv"]) == 0
    assert "above the floor z = 0 mm" in capsys.readouterr().out
    assert arm_clear(ur, read_measurements("m.csv").q).all()
    assert main(["simulate", "--robot", "ur5e", "--poses", "30", "--region", "box:-800,-800,-400,800,800,900",
                 "-o", "m.csv", "--floor", "off"]) == 0
    assert "no floor" in capsys.readouterr().out and not arm_clear(ur, read_measurements("m.csv").q).all()


def test_region_with_too_few_candidates_says_how_many(capsys):
    """A region that holds some but too few candidates names the count found and how to plan from it."""
    from kincal.calibration.plan import candidate_poses
    from kincal.errors import KincalInputError
    from kincal.robots import load_robot
    from kincal.robots.workspace import Region

    irb = load_robot("abb-irb1600")
    low = Region.from_corners((200, -200, 0), (1000, 200, 200))
    with pytest.raises(KincalInputError) as e:
        candidate_poses(irb, 2000, 0, region=low, floor_mm=150.0, max_tries=200_000)
    msg = str(e.value) + " " + (e.value.hint or "")
    found = int(msg.split("found only ")[1].split()[0])
    assert 0 < found < 2000 and f"--candidates {found}" in msg
    assert "arm below the floor" in msg and "--floor" in msg
    # The same candidates are drawn when asked for the number found: the floor only removes draws.
    assert len(candidate_poses(irb, found, 0, region=low, floor_mm=150.0, max_tries=200_000)) == found


def test_box_region_is_the_box_of_its_corners():
    from kincal.cli.common import parse_region

    r = parse_region("box:900,300,700,300,-300,200")
    assert np.allclose(r.lower, (300, -300, 200)) and np.allclose(r.upper, (900, 300, 700))
    assert parse_region("cube:600,0,450,500").contains(np.array([[600.0, 0, 450]]))[0]


def test_floor_does_not_change_a_plan_that_never_went_below_it():
    """The floor only removes candidates: where none was under it, the candidate pool is unchanged."""
    from kincal.calibration.plan import candidate_poses
    from kincal.robots import load_robot
    from kincal.robots.workspace import Region

    tx60 = load_robot("staubli-tx60")
    high = Region((500.0, 0.0, 700.0), 300.0)
    assert np.array_equal(candidate_poses(tx60, 200, 3, region=high), candidate_poses(tx60, 200, 3, region=high,
                                                                                     floor_mm=None))


@pytest.mark.parametrize("name,euler", [("euler.csv", "fixed-xyz"), ("euler-moving.csv", "moving-xyz"),
                                        ("euler-rad.csv", "fixed-xyz")])
def test_tracker_euler_columns_are_imported_as_orientation(t21_ws, capsys, name, euler):
    """``import tracker`` read an export with Rx/Ry/Rz as position-only poses; with the convention
    named they are the same orientations as the export's quaternions."""
    import pandas as pd

    assert main(["import", "tracker", "tracker_export.csv", "joints_for_tracker.csv", "-o", "ref.csv"]) == 0
    assert main(["import", "tracker", name, "joints_for_tracker.csv", "-o", "e.csv", "--euler", euler]) == 0
    assert "full poses" in capsys.readouterr().out
    ref, got = pd.read_csv("ref.csv"), pd.read_csv("e.csv")
    cols = ["qw", "qx", "qy", "qz"]
    dot = np.abs(np.sum(ref[cols].to_numpy() * got[cols].to_numpy(), axis=1))
    assert np.allclose(dot, 1.0, atol=1e-9)
    # The other convention gives other orientations: the choice matters and is not guessed.
    other = "moving-xyz" if euler == "fixed-xyz" else "fixed-xyz"
    assert main(["import", "tracker", name, "joints_for_tracker.csv", "-o", "o.csv", "--euler", other]) == 0
    dot = np.abs(np.sum(ref[cols].to_numpy() * pd.read_csv("o.csv")[cols].to_numpy(), axis=1))
    assert dot.min() < 0.999


def test_tracker_orientation_columns_dropped_only_with_a_warning(t21_ws, capsys):
    assert main(["import", "tracker", "euler.csv", "joints_for_tracker.csv", "-o", "p.csv", "--euler", "ignore"]) == 0
    out, err = capsys.readouterr()
    assert "position-only poses" in out and "Rx [deg], Ry [deg], Rz [deg] not imported (--euler ignore)" in err
    assert main(["import", "tracker", "quat-and-euler.csv", "joints_for_tracker.csv", "-o", "q.csv"]) == 0
    out, err = capsys.readouterr()
    assert "full poses" in out and "not imported: the orientation is read from the quaternion" in err


def test_iso9283_positions_equal_to_the_commands_are_refused(tmp_path):
    """A run whose cycles scatter in the joints but whose positions are the commanded ones exactly
    (the plan's poses copied as 'measured') is refused, not given AP = 0."""
    from kincal.errors import KincalInputError
    from kincal.iso9283.evaluate import IsoRun, evaluate_model
    from kincal.iso9283.plan import cube_from_spec, make_plan
    from kincal.measurements import Measurements
    from kincal.robots import load_robot
    from tests.iso9283.cubes import TX60_CUBE

    tx60 = load_robot("staubli-tx60")
    *centre, side = (float(v) for v in TX60_CUBE.split(","))  # the largest cube, given (the search: tests/iso9283)
    plan = make_plan(tx60, cube_from_spec(tx60, centre, side), 30)
    q = plan.q + np.random.default_rng(0).normal(0, 1e-6, plan.q.shape)  # controller jitter, µrad
    T = tx60.model.fk(tx60.to_model_joints(q))
    meas = Measurements(q=q, position=T[:, :3, 3], source="copied.csv", rows=np.arange(2, len(q) + 2))
    run = IsoRun(meas=meas, pose_id=plan.pose_id, cycle=plan.cycle)
    with pytest.raises(KincalInputError, match="equals the command pose of its row"):
        evaluate_model(run, tx60, tx60.model, np.eye(4))
