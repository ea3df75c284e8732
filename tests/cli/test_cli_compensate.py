"""``kincal compensate``: files read back with pandas, checked against the simulator's true arm."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from kincal.calibration.calibrate import calibrate
from kincal.cli import main
from kincal.compensation.targets import tcp_models
from kincal.io.calfile import load_calibration, save_calibration
from kincal.kinematics.models import frame_from_xyz_rpy
from kincal.kinematics.transforms import inv_T, matrix_to_quat
from kincal.robots import load_robot
from kincal.sim.compensation import edge_joints
from kincal.sim.simulate import simulate_sets
from tests.paths import EXAMPLES

Q = [f"q{i}" for i in range(1, 7)]


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """A calibrated twin: CAL.json, the truth, and targets the true arm reaches (tracker and base frame)."""
    d = tmp_path_factory.mktemp("comp")
    robot = load_robot("staubli-tx60")
    sets, truth = simulate_sets(robot, (60, 30), seed=12)
    res = calibrate(robot, sets[0], method="zrm", validation=sets[1])
    save_calibration(res, d / "cal.json")
    cal = load_calibration(d / "cal.json")
    q_cmd = edge_joints(robot, 40, np.random.default_rng(3))
    q_cmd = q_cmd[np.abs(np.sin(q_cmd[:, 4])) > 0.1][:30]  # away from the wrist singularity (q5 = 0)
    tracker_T = truth.true_poses(q_cmd)
    base_T = inv_T(cal.tracker_T_base) @ tracker_T
    return {"dir": d, "cal": cal, "truth": truth, "q_cmd": q_cmd, "tracker_T": tracker_T, "base_T": base_T}


def _targets_csv(path, T, q=None, orientation=True):
    df = pd.DataFrame(T[:, :3, 3], columns=["x", "y", "z"])
    if orientation:
        df[["qw", "qx", "qy", "qz"]] = matrix_to_quat(T[:, :3, :3])
    if q is not None:
        df[Q] = np.rad2deg(q)
    df.to_csv(path, index=False)
    return path


def _one_line_error(capsys, rc, *fragments):
    out, err = capsys.readouterr()
    assert rc == 2, out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("kincal: error:"), err
    assert "Traceback" not in out + err
    for f in fragments:
        assert f in lines[0], lines[0]


def _true_error(cell, q_deg):
    T = cell["truth"].true_poses(np.deg2rad(q_deg))
    return np.linalg.norm(T[:, :3, 3] - cell["tracker_T"][:, :3, 3], axis=1)


def test_joints_output_reaches_targets_on_the_true_arm(cell, capsys):
    d = cell["dir"]
    tg = _targets_csv(d / "t.csv", cell["base_T"], cell["q_cmd"])
    rc = main(["compensate", str(d / "cal.json"), str(tg), "-o", str(d / "j.csv")])
    assert rc == 0, capsys.readouterr()
    df = pd.read_csv(d / "j.csv")
    assert list(df.columns) == Q + ["status", "pos_residual_mm", "rot_residual_mrad"] + \
        [f"dq{i}_deg" for i in range(1, 7)]
    assert (df["status"] == "ok").all()
    assert df["pos_residual_mm"].max() <= 1e-6 and df["rot_residual_mrad"].max() <= 1e-3
    after = _true_error(cell, df[Q].to_numpy())
    before = _true_error(cell, df[Q].to_numpy() - df[[f"dq{i}_deg" for i in range(1, 7)]].to_numpy())
    assert after.mean() <= 1.2 * cell["cal"].data["validation"]["after"]["pos_mean"]
    assert before.mean() > 10 * after.mean()


def test_tracker_frame_gives_the_same_joints(cell):
    d = cell["dir"]
    main(["compensate", str(d / "cal.json"), str(_targets_csv(d / "tb.csv", cell["base_T"], cell["q_cmd"])),
          "-o", str(d / "jb.csv")])
    rc = main(["compensate", str(d / "cal.json"), str(_targets_csv(d / "tt.csv", cell["tracker_T"], cell["q_cmd"])),
               "-o", str(d / "jt.csv"), "--frame", "tracker"])
    assert rc == 0
    np.testing.assert_allclose(pd.read_csv(d / "jt.csv")[Q], pd.read_csv(d / "jb.csv")[Q], atol=1e-7)


def test_targets_output_is_the_nominal_pose_of_the_compensated_joints(cell):
    d = cell["dir"]
    flange_T_tool = frame_from_xyz_rpy([5, -10, 120], np.deg2rad([0, 20, 0]))
    calibrated, nominal = tcp_models(cell["cal"], flange_T_tool)
    # Targets for this TCP that the calibrated arm reaches at the commanded joints.
    tg = _targets_csv(d / "t2.csv", calibrated.fk(cell["q_cmd"]), cell["q_cmd"])
    tool = "5,-10,120,0,20,0"
    assert main(["compensate", str(d / "cal.json"), str(tg), "-o", str(d / "j2.csv"), "--tool", tool]) == 0
    assert main(["compensate", str(d / "cal.json"), str(tg), "-o", str(d / "f2.csv"), "--tool", tool,
                 "--output", "targets"]) == 0
    joints = pd.read_csv(d / "j2.csv")
    filtered = pd.read_csv(d / "f2.csv")
    assert list(filtered.columns) == ["x", "y", "z", "qw", "qx", "qy", "qz", "status", "pos_residual_mm",
                                      "rot_residual_mrad"]
    T = nominal.fk(np.deg2rad(joints[Q].to_numpy()))
    np.testing.assert_allclose(filtered[["x", "y", "z"]], T[:, :3, 3], atol=1e-8)
    q = filtered[["qw", "qx", "qy", "qz"]].to_numpy()
    ref = matrix_to_quat(T[:, :3, :3])
    np.testing.assert_allclose(np.abs(np.sum(q * ref, axis=1)), 1.0, atol=1e-12)


def test_joint_program_in_joints_out(cell):
    d = cell["dir"]
    pd.DataFrame(np.rad2deg(cell["q_cmd"]), columns=Q).to_csv(d / "prog.csv", index=False)
    rc = main(["compensate", str(d / "cal.json"), str(d / "prog.csv"), "-o", str(d / "jp.csv")])
    df = pd.read_csv(d / "jp.csv")
    ok = (df["status"] == "ok").to_numpy()
    assert rc == (0 if ok.all() else 3) and ok.mean() >= 0.9
    dq = df[[f"dq{i}_deg" for i in range(1, 7)]].to_numpy()
    np.testing.assert_allclose(df[Q].to_numpy() - dq, np.rad2deg(cell["q_cmd"]), atol=1e-9)
    assert (np.abs(dq[ok]) > 1e-4).any()
    # The true arm at the compensated joints is where the nominal model puts the program's joints.
    _, nominal = tcp_models(cell["cal"])
    wanted = cell["cal"].tracker_T_base @ nominal.fk(cell["q_cmd"])
    true = cell["truth"].true_poses(np.deg2rad(df[Q].to_numpy()))
    err = np.linalg.norm(true[:, :3, 3] - wanted[:, :3, 3], axis=1)[ok]
    assert err.mean() <= 1.2 * cell["cal"].data["validation"]["after"]["pos_mean"]


def test_position_targets_without_joints(cell):
    d = cell["dir"]
    tg = _targets_csv(d / "tp.csv", cell["base_T"], orientation=False)
    rc = main(["compensate", str(d / "cal.json"), str(tg), "-o", str(d / "jpos.csv"),
               "--seed-joints", ",".join(str(v) for v in np.rad2deg(cell["q_cmd"][0]))])
    df = pd.read_csv(d / "jpos.csv")
    assert rc == (0 if (df["status"] == "ok").all() else 3)
    ok = (df["status"] == "ok").to_numpy()
    assert ok.mean() > 0.9
    after = _true_error(cell, df[Q].to_numpy())[ok]
    assert after.mean() <= 1.2 * cell["cal"].data["validation"]["after"]["pos_mean"]


def test_flagged_rows_exit_3_and_are_marked(cell, capsys):
    d = cell["dir"]
    T = cell["base_T"][:4].copy()
    T[1, 0, 3] += 5000.0  # 5 m beyond the reach
    tg = _targets_csv(d / "far.csv", T, cell["q_cmd"][:4])
    rc = main(["compensate", str(d / "cal.json"), str(tg), "-o", str(d / "jf.csv")])
    out, err = capsys.readouterr()
    assert rc == 3
    df = pd.read_csv(d / "jf.csv")
    assert list(df["status"]) == ["ok", "unreachable", "ok", "ok"]
    np.testing.assert_allclose(df[Q].to_numpy()[[0, 2, 3]], pd.read_csv(d / "j.csv")[Q].to_numpy()[[0, 2, 3]],
                               atol=1e-9)  # the other rows are unaffected
    assert df["pos_residual_mm"][1] > 1000
    assert "line(s) 3" in " ".join(err.split())


@pytest.mark.parametrize("case", ["nan", "joints5", "quat3", "tool", "seed"])
def test_bad_input_one_line_nothing_written(cell, capsys, case):
    d = cell["dir"]
    src = d / f"bad_{case}.csv"
    _targets_csv(src, cell["base_T"][:3], cell["q_cmd"][:3])
    df = pd.read_csv(src)
    args = []
    if case == "nan":
        df.loc[1, "y"] = np.nan
        fragments = [src.name, "line 3", "column y"]
    elif case == "joints5":
        df = df.drop(columns=["q6"])
        fragments = [src.name, "5 joint columns"]
    elif case == "quat3":
        df = df.drop(columns=["qz"])
        fragments = [src.name, "qz"]
    elif case == "tool":
        args = ["--tool", "1,2,3"]
        fragments = ["--tool", "6 values"]
    else:
        args = ["--seed-joints", "1,2"]
        fragments = ["--seed-joints"]
        df = df.drop(columns=Q)
    df.to_csv(src, index=False, na_rep="nan")
    out_path = d / f"out_{case}.csv"
    rc = main(["compensate", str(d / "cal.json"), str(src), "-o", str(out_path), *args])
    _one_line_error(capsys, rc, *fragments)
    assert not out_path.exists()


def test_calibration_without_rigid_base_is_refused(cell, capsys, tmp_path):
    robot = load_robot("staubli-tx60")
    sets, _ = simulate_sets(robot, (40,), seed=2)
    save_calibration(calibrate(robot, sets[0], method="paper-zrm-mdh"), tmp_path / "paper.json")
    tg = _targets_csv(tmp_path / "t.csv", cell["base_T"][:2])
    rc = main(["compensate", str(tmp_path / "paper.json"), str(tg), "-o", str(tmp_path / "o.csv")])
    _one_line_error(capsys, rc, "paper.json", "rigid")
    assert not (tmp_path / "o.csv").exists()


def test_angle_unit_rad_in_and_out(cell):
    d = cell["dir"]
    tg = d / "trad.csv"
    df = pd.DataFrame(cell["base_T"][:, :3, 3], columns=["x", "y", "z"])
    df[["qw", "qx", "qy", "qz"]] = matrix_to_quat(cell["base_T"][:, :3, :3])
    df[Q] = cell["q_cmd"]
    df.to_csv(tg, index=False)
    assert main(["compensate", str(d / "cal.json"), str(tg), "-o", str(d / "jrad.csv"), "--angle-unit", "rad"]) in (0, 3)
    main(["compensate", str(d / "cal.json"), str(_targets_csv(d / "tdeg.csv", cell["base_T"], cell["q_cmd"])),
          "-o", str(d / "jdeg.csv")])
    rad, deg = pd.read_csv(d / "jrad.csv"), pd.read_csv(d / "jdeg.csv")
    assert [c for c in rad.columns if c.startswith("dq")] == [f"dq{i}_rad" for i in range(1, 7)]
    np.testing.assert_allclose(np.rad2deg(rad[Q].to_numpy()), deg[Q].to_numpy(), atol=1e-9)


def test_read_targets_forms(tmp_path):
    from kincal.errors import KincalInputError
    from kincal.io.measurements import read_targets

    pd.DataFrame({"q1": [10.0, 20.0], **{f"q{i}": [1.0, 2.0] for i in range(2, 7)}}).to_csv(tmp_path / "j.csv",
                                                                                            index=False)
    t = read_targets(tmp_path / "j.csv", n_joints=6)
    assert t.position is None and t.quaternion is None
    np.testing.assert_allclose(t.q[:, 0], np.deg2rad([10.0, 20.0]))
    assert list(t.rows) == [2, 3]
    pd.DataFrame({"x": [1.0], "y": [2.0], "z": [3.0]}).to_csv(tmp_path / "p.csv", index=False)
    t = read_targets(tmp_path / "p.csv", n_joints=6)
    assert t.q is None and t.quaternion is None and t.position.tolist() == [[1.0, 2.0, 3.0]]
    pd.DataFrame({"qw": [1.0], "qx": [0.0], "qy": [0.0], "qz": [0.0]}).to_csv(tmp_path / "o.csv", index=False)
    with pytest.raises(KincalInputError, match="without the position columns"):
        read_targets(tmp_path / "o.csv", n_joints=6)
    pd.DataFrame({"x": [1.0], "y": [2.0]}).to_csv(tmp_path / "xy.csv", index=False)
    with pytest.raises(KincalInputError, match="column z"):
        read_targets(tmp_path / "xy.csv", n_joints=6)
    pd.DataFrame({"a": [1.0]}).to_csv(tmp_path / "none.csv", index=False)
    with pytest.raises(KincalInputError, match="x, y, z .* or the joint columns"):
        read_targets(tmp_path / "none.csv", n_joints=6)


def test_seed_joints_with_joint_columns_is_refused(cell, capsys):
    d = cell["dir"]
    tg = _targets_csv(d / "tsq.csv", cell["base_T"][:3], cell["q_cmd"][:3])
    rc = main(["compensate", str(d / "cal.json"), str(tg), "-o", str(d / "jsq.csv"), "--seed-joints", "0,0,0,0,0,0"])
    _one_line_error(capsys, rc, "tsq.csv", "--seed-joints")
    assert not (d / "jsq.csv").exists()


def test_the_readme_example(cell, capsys):
    """examples/targets.csv: flange poses of a TX60 program with its joints (README tour, --tool flange)."""
    example = EXAMPLES / "targets.csv"
    d = cell["dir"]
    rc = main(["compensate", str(d / "cal.json"), str(example), "--tool", "flange", "-o", str(d / "ex.csv")])
    assert rc == 0, capsys.readouterr()
    df = pd.read_csv(d / "ex.csv")
    prog = pd.read_csv(example)
    assert (df["status"] == "ok").all() and len(df) == len(prog)
    dq = df[[f"dq{i}_deg" for i in range(1, 7)]].to_numpy()
    # q − dq is the nominal solution: the program's joints up to the file's rounding (1 µm, 1e-6).
    np.testing.assert_allclose(df[Q].to_numpy() - dq, prog[Q].to_numpy(), atol=1e-3)
    assert 1e-2 < np.abs(dq).max() < 1.0
