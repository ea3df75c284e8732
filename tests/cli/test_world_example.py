"""examples/world_cell end to end, and every command's --frame world against its base-frame result.

The example is the twin of :mod:`tests.cli.world_example` (an IRB 1600 whose base sits at a known
place in the cell's world, four surveyed nests). Checks, on the twin's true arm and independent of
kincal's readers where files are read (pandas, json, regular expressions, scipy's Rotation):

* the committed files are the twin's (to their written decimals);
* docs/world-frame.md's commands run on them; world-frame compensation reaches the world targets
  within 1.3 × the base-frame result + 2 σ of the registration;
* ``filter --frame world`` of a program stated in the world writes the world-frame image of what
  ``filter`` writes for the same program in the base frame, and the filtered program reaches its
  targets on the true arm; the tool data export's ``wCellWorld`` work object gives the same program;
* ``iso9283 evaluate --frame world``: the base-frame results carried by ``world_T_base``.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from kincal.cli import main
from tests import paths
from tests.cli.world_example import WORLD_T_BASE, example_files

EXAMPLE = paths.EXAMPLES / "world_cell"
CELL = paths.EXAMPLES / "two_tool_cell"


def _quat_T(q, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix(), p
    return T


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """The docs' import and calibrate on examples/world_cell; the twin's truth."""
    d = tmp_path_factory.mktemp("world-example")
    files, truth = example_files()
    assert main(["import", "tracker", str(EXAMPLE / "tracker_export.csv"), str(EXAMPLE / "joints.csv"),
                 "-o", str(d / "meas.csv")]) == 0
    assert main(["calibrate", str(d / "meas.csv"), "--robot", "abb-irb1600", "--world-points",
                 str(EXAMPLE / "ref.csv"), "-o", str(d / "cal.json")]) == 0
    return d, files, truth


def test_example_files_are_the_twins():
    files, _ = example_files()
    for name, text in files.items():
        got = pd.read_csv(EXAMPLE / name, comment="#")
        want = pd.read_csv(__import__("io").StringIO(text), comment="#")
        assert list(got.columns) == list(want.columns), name
        num = got.select_dtypes("number").columns
        np.testing.assert_allclose(got[num].to_numpy(float), want[num].to_numpy(float), atol=2e-4, err_msg=name)
    ref = pd.read_csv(EXAMPLE / "ref.csv", comment="#")
    assert list(ref["id"]) == ["REF1", "REF2", "REF3", "REF4"]


def test_example_world_frame_compensation_on_the_true_arm(example, capsys):
    from kincal.compensation.targets import compensate
    from kincal.io.calfile import load_calibration

    d, _, t = example
    cal_path = d / "cal.json"
    block = json.loads(cal_path.read_text())["world_T_tracker"]
    assert [n["id"] for n in block["nests"]] == ["REF1", "REF2", "REF3", "REF4"] and block["rms_mm"] < 0.05
    assert main(["compensate", str(cal_path), str(EXAMPLE / "targets_world.csv"), "--frame", "world",
                 "-o", str(d / "joints_world.csv")]) == 0
    capsys.readouterr()
    got = pd.read_csv(d / "joints_world.csv")
    assert (got["status"] == "ok").all()
    q = np.deg2rad(got[[f"q{j}" for j in range(1, 7)]].to_numpy())
    truth, W, targets = t["truth"], t["world_T_tracker"], t["targets_world"]
    e_world = np.linalg.norm((W @ truth.true_poses(q))[:, :3, 3] - targets[:, :3, 3], axis=1)
    # The same targets given in the (calibration's) base frame, exactly: the base-frame result.
    cal = load_calibration(cal_path)
    base = compensate(cal, np.linalg.inv(cal.tracker_T_base) @ np.linalg.inv(W) @ targets, t["held_q"])
    e_base = np.linalg.norm((W @ truth.true_poses(base.q))[:, :3, 3] - targets[:, :3, 3], axis=1)
    sigma = cal.world.sigma_at(targets[:, :3, 3]).mean()
    print(f"world example: base-frame {e_base.mean():.4f} mm, world-frame {e_world.mean():.4f} mm, "
          f"registration σ at the targets {sigma:.4f} mm")
    assert e_world.mean() <= 1.3 * e_base.mean() + 2 * sigma
    # The registration found the cell the twin was placed in (the base's own definition differs
    # from the twin's by the calibration's base convention: a fraction of a mm).
    np.testing.assert_allclose(cal.world_T_base[:3, :3], WORLD_T_BASE[:3, :3], atol=1e-3)
    assert np.linalg.norm(cal.world_T_base[:3, 3] - WORLD_T_BASE[:3, 3]) < 1.0


def _world_program(cal, tmp_path):
    """examples/two_tool_cell stated in the cell's world: user.sys's wFixture and the program's base-frame
    targets (wobj0) carried into the world by world_T_base; the tools as they are."""
    from kincal.io.programs import load_cell, parse_program_file

    wb = cal.world_T_base
    prog, sys_ = (CELL / "glue_and_pick.mod").read_text(), (CELL / "user.sys").read_text()
    cell = load_cell(CELL / "user.sys", CELL / "user.sys")
    parsed = parse_program_file(CELL / "glue_and_pick.mod", cal.nominal_robot, cell=cell)
    moved = 0
    for t in parsed.targets:
        if t.kind != "cartesian" or not np.allclose(t.base_T_frame, np.eye(4)):
            continue  # in wFixture: the same numbers in the world's wFixture
        moved += 1
        Tw = wb @ t.base_T_tool
        q = Rotation.from_matrix(Tw[:3, :3]).as_quat()
        old = prog.splitlines()[t.line - 1]
        m = re.search(r"\[\[([^\]]*)\],\[([^\]]*)\]", old)
        new = old.replace(m.group(0), "[[{:.4f},{:.4f},{:.4f}],[{:.9f},{:.9f},{:.9f},{:.9f}]".format(
            *Tw[:3, 3], q[3], q[0], q[1], q[2]), 1)
        prog = prog.replace(old, new, 1)
    assert moved == 2  # pPlace and the inline place target
    m = re.search(r"wobjdata wFixture := \[FALSE, TRUE, \"\", \[\[([^\]]*)\], \[([^\]]*)\]\]", sys_)
    assert m, "user.sys layout"
    p, q = (np.array(g.split(","), float) for g in m.groups())
    Uw = wb @ _quat_T(q, p)
    qu = Rotation.from_matrix(Uw[:3, :3]).as_quat()
    sys_w = sys_.replace(m.group(0), m.group(0).replace(
        f"[[{m.group(1)}], [{m.group(2)}]]",
        "[[{:.6f}, {:.6f}, {:.6f}], [{:.10f}, {:.10f}, {:.10f}, {:.10f}]]".format(*Uw[:3, 3], qu[3], *qu[:3])), 1)
    (tmp_path / "world.mod").write_text(prog)
    (tmp_path / "world.sys").write_text(sys_w)
    return tmp_path / "world.mod", tmp_path / "world.sys"


def test_filter_frame_world_is_the_base_result_carried_to_the_world(example, tmp_path, capsys):
    from kincal.compensation.targets import tcp_models
    from kincal.io.calfile import load_calibration
    from kincal.io.programs import load_cell, parse_program_file
    from kincal.kinematics import ik

    d, _, t = example
    cal_path = d / "cal.json"
    cal = load_calibration(cal_path)
    world_mod, world_sys = _world_program(cal, tmp_path)
    base_out, world_out = tmp_path / "base_out.mod", tmp_path / "world_out.mod"
    assert main(["filter", str(cal_path), str(CELL / "glue_and_pick.mod"), "-o", str(base_out),
                 "--tools", str(CELL / "user.sys"), "--frames", str(CELL / "user.sys")]) == 0
    assert main(["filter", str(cal_path), str(world_mod), "-o", str(world_out), "--frame", "world",
                 "--tools", str(world_sys), "--frames", str(world_sys)]) == 0
    assert "cartesian targets: 9 found, 9 compensated" in capsys.readouterr().out
    robot = cal.nominal_robot
    pb = parse_program_file(base_out, robot, cell=load_cell(CELL / "user.sys", CELL / "user.sys"))
    pw = parse_program_file(world_out, robot, cell=load_cell(world_sys, world_sys))
    pin = parse_program_file(world_mod, robot, cell=load_cell(world_sys, world_sys))
    wb = cal.world_T_base
    truth, W = t["truth"], t["world_T_tracker"]
    target = tcp_models(cal)[1].tool
    errors, base_errors = [], []
    pb_in = parse_program_file(CELL / "glue_and_pick.mod", robot, cell=load_cell(CELL / "user.sys", CELL / "user.sys"))

    def reached(t, root_T_base):
        """The true arm's TCP, tracker frame, when the controller moves to t (its base at root_T_base)."""
        _, nom = tcp_models(cal, t.flange_T_tool)
        for seed in np.atleast_2d(t.seed):
            sol = ik.ik_nearest(nom, (np.linalg.inv(root_T_base) @ t.base_T_tool)[None], seed, limits=robot.limits)
            cand = t.resolve(sol.q)[0]
            if sol.ok[0] and np.isfinite(cand).all():
                return truth.true_poses(cand[None])[0] @ np.linalg.inv(target) @ t.flange_T_tool
        raise AssertionError(t.label)

    for b, w, w_in, b_in in zip(pb.targets, pw.targets, pin.targets, pb_in.targets):
        if b.kind != "cartesian":
            np.testing.assert_allclose(w.joints, b.joints, atol=1e-8)
            continue
        # The world program's filtered target is the base program's, stated in the world (to the digits written).
        np.testing.assert_allclose(w.base_T_tool[:3, 3], (wb @ b.base_T_tool)[:3, 3], atol=2e-3, err_msg=b.label)
        np.testing.assert_allclose(w.base_T_tool[:3, :3], (wb @ b.base_T_tool)[:3, :3], atol=2e-6)
        # On the true arm: the controller (base frame set to world_T_base) moves to the written world target.
        errors.append(np.linalg.norm((W @ reached(w, wb))[:3, 3] - w_in.base_T_tool[:3, 3]))
        base_errors.append(np.linalg.norm(reached(b, np.eye(4))[:3, 3] - (cal.tracker_T_base @ b_in.base_T_tool)[:3, 3]))
    errors, base_errors = np.array(errors), np.array(base_errors)
    sigma = cal.world.sigma_at(np.array([x.base_T_tool[:3, 3] for x in pin.targets if x.kind == "cartesian"])).mean()
    print(f"world two-tool cell: {errors.mean():.4f} mm mean ({errors.max():.4f} max), the base-frame program "
          f"{base_errors.mean():.4f} mm; registration σ {sigma:.4f} mm")
    assert len(errors) == 9 and errors.mean() <= 1.3 * base_errors.mean() + 2 * sigma


def test_export_world_gives_the_work_object_of_the_world_frame(example, tmp_path, capsys):
    """export --format tooldata --frame world: the base frame parameters are world_T_base, and a
    program in the world run through wCellWorld (--frame base) filters as --frame world does."""
    from kincal.io.calfile import load_calibration

    d, _, _ = example
    cal_path = d / "cal.json"
    cal = load_calibration(cal_path)
    sys_out = tmp_path / "cell_world.sys"
    assert main(["export", str(cal_path), "--format", "tooldata", "--dialect", "rapid", "--frame", "world",
                 "-o", str(sys_out)]) == 0
    text = sys_out.read_text()
    pos = [float(re.search(rf"base_frame_pos_{k} (\S+)", text).group(1)) for k in "xyz"]
    quat = [float(re.search(rf"base_frame_orient_u{k} (\S+)", text).group(1)) for k in range(4)]
    np.testing.assert_allclose(_quat_T(quat, np.array(pos) * 1e3), cal.world_T_base, atol=1e-6)
    m = re.search(r"PERS wobjdata wCellWorld := \[FALSE,TRUE,\"\",\[\[([^\]]*)\],\[([^\]]*)\]\],"
                  r"\[\[0,0,0\],\[1,0,0,0\]\]\];", text)
    p, q = (np.array(g.split(","), float) for g in m.groups())
    np.testing.assert_allclose(_quat_T(q, p) @ cal.world_T_base, np.eye(4), atol=1e-6)
    # A world-frame program: the same move in wobj0 with --frame world and in \WObj:=wCellWorld.
    Tw = cal.world_T_base @ cal.robot.model.fk(np.deg2rad([[10.0, 20.0, 10.0, 5.0, 40.0, 15.0]]))[0]
    qq = Rotation.from_matrix(Tw[:3, :3]).as_quat()
    lit = "[[{:.3f},{:.3f},{:.3f}],[{:.8f},{:.8f},{:.8f},{:.8f}],[0,0,0,0],[9E+09,9E+09,9E+09,9E+09,9E+09,9E+09]]".format(
        *Tw[:3, 3], qq[3], qq[0], qq[1], qq[2])
    body = "MODULE W\n  CONST robtarget pW := {};\n  PROC main()\n    MoveL pW, v100, fine, tool0{};\n  ENDPROC\nENDMODULE\n"
    (tmp_path / "a.mod").write_text(body.format(lit, ""))
    (tmp_path / "b.mod").write_text(body.format(lit, "\\WObj:=wCellWorld"))
    assert main(["filter", str(cal_path), str(tmp_path / "a.mod"), "-o", str(tmp_path / "a_out.mod"),
                 "--frame", "world"]) == 0
    assert main(["filter", str(cal_path), str(tmp_path / "b.mod"), "-o", str(tmp_path / "b_out.mod"),
                 "--frames", str(sys_out)]) == 0
    capsys.readouterr()
    na, nb = (np.array(re.findall(r"-?\d+\.\d+", (tmp_path / f"{k}_out.mod").read_text()), float) for k in "ab")
    assert not np.allclose(na, np.array(re.findall(r"-?\d+\.\d+", body.format(lit, "")), float))  # compensated
    np.testing.assert_allclose(na, nb, atol=2e-3)


def test_iso9283_evaluate_in_the_world_frame(example, tmp_path, capsys):
    from kincal.cli.iso9283 import build_plan, cube_for
    from kincal.io.calfile import load_calibration
    from kincal.kinematics.transforms import matrix_to_quat
    from kincal.robots import load_robot

    d, _, t = example
    cal_path = d / "cal.json"
    cal = load_calibration(cal_path)
    robot = load_robot("abb-irb1600")
    cube = "-620,296,530,400"  # base frame: inside the IRB 1600's largest cube (the search takes seconds)
    plan = build_plan(robot, cube_for(robot, cube), 3)
    keep = [i for i, p in enumerate(plan.pose_id) if "/" not in p]
    rng = np.random.default_rng(3)
    T = t["truth"].true_poses(plan.q[keep])
    p = T[:, :3, 3] + rng.normal(0.0, 0.01, (len(keep), 3))
    qt = matrix_to_quat(T[:, :3, :3])
    rows = ["pose_id,cycle,q1,q2,q3,q4,q5,q6,x,y,z,qw,qx,qy,qz"]
    for k, i in enumerate(keep):
        rows.append(",".join([plan.pose_id[i], str(plan.cycle[i]), *(f"{v:.6f}" for v in np.rad2deg(plan.q[i])),
                              *(f"{v:.5f}" for v in p[k]), *(f"{v:.8f}" for v in qt[k])]))
    (tmp_path / "run.csv").write_text("\n".join(rows) + "\n")
    res = {}
    for frame in ("base", "world"):
        report = ["--report", str(tmp_path / "rep")] if frame == "world" else []
        assert main(["iso9283", "evaluate", str(tmp_path / "run.csv"), "--cal", str(cal_path), "--min-cycles", "2",
                     "--frame", frame, "-o", str(tmp_path / f"{frame}.json"), *report]) == 0
        res[frame] = json.loads((tmp_path / f"{frame}.json").read_text())
    assert "cell world frame" in capsys.readouterr().out
    assert "cell world frame" in (tmp_path / "rep" / "index.html").read_text()
    wb = np.array(res["world"]["world_T_base"])
    np.testing.assert_allclose(wb, cal.world_T_base, atol=1e-9)
    for k in ("before", "after"):
        for b, w in zip(res["base"][k]["poses"], res["world"][k]["poses"]):
            assert b["pose_id"] == w["pose_id"]
            for key in ("AP_p_mm", "RP_l_mm", "l_mean_mm"):
                assert w[key] == pytest.approx(b[key], abs=1e-9)
            for key in ("barycentre_mm", "command_mm"):
                np.testing.assert_allclose(w[key], wb[:3, :3] @ np.array(b[key]) + wb[:3, 3], atol=1e-8)
        assert res["world"][k]["summary"]["AD_p_mm"] == pytest.approx(res["base"][k]["summary"]["AD_p_mm"], abs=1e-9)
    # iso9283 plan --frame world: the cube's centre given in the world, the plan's target poses carried into it.
    c_world = wb[:3, :3] @ np.array([-620.0, 296.0, 530.0]) + wb[:3, 3]
    for frame, spec in (("base", cube), ("world", ",".join(f"{v:.9f}" for v in c_world) + ",400")):
        assert main(["iso9283", "plan", "abb-irb1600", "--cal", str(cal_path), "--cycles", "2", "--frame", frame,
                     "--cube", spec, "-o", str(tmp_path / f"plan-{frame}.csv")]) == 0
    pb, pw = (pd.read_csv(tmp_path / f"plan-{f}.csv") for f in ("base", "world"))
    np.testing.assert_allclose(pw[["x", "y", "z"]].to_numpy(), pb[["x", "y", "z"]].to_numpy() @ wb[:3, :3].T
                               + wb[:3, 3], atol=1e-5)
    np.testing.assert_allclose(pw[[f"q{j}" for j in range(1, 7)]], pb[[f"q{j}" for j in range(1, 7)]], atol=1e-6)


def test_iso9283_path_in_the_world_frame(example, tmp_path, capsys):
    """plan --path --frame world writes the base plan's targets carried into the world (marked by its
    target_frame column); evaluate-path reads either plan alike, and --frame world states the same
    AT_p / RT_p with the command path and barycentres carried by world_T_base."""
    from kincal.io.calfile import load_calibration

    d, _, t = example
    cal_path = d / "cal.json"
    wb = load_calibration(cal_path).world_T_base
    c_world = wb[:3, :3] @ np.array([-620.0, 296.0, 530.0]) + wb[:3, 3]
    for frame, spec in (("base", "-620,296,530,400"), ("world", ",".join(f"{v:.9f}" for v in c_world) + ",400")):
        assert main(["iso9283", "plan", "abb-irb1600", "--cal", str(cal_path), "--frame", frame, "--cube", spec,
                     "--path", "line", "-o", str(tmp_path / f"plan-{frame}.csv")]) == 0
    pb, pw = (pd.read_csv(tmp_path / f"plan-{f}.csv") for f in ("base", "world"))
    assert "target_frame" not in pb.columns and (pw["target_frame"] == "world").all()
    np.testing.assert_allclose(pw[["x", "y", "z"]].to_numpy(), pb[["x", "y", "z"]].to_numpy() @ wb[:3, :3].T
                               + wb[:3, 3], atol=1e-5)
    # The true arm runs the compensated joints, densely interpolated, three cycles (tracker frame, 5 µm noise).
    q = np.deg2rad(pb[[f"q{j}" for j in range(1, 7)]].to_numpy())
    s = np.linspace(0.0, len(q) - 1, 5 * len(q))
    dense = np.array([np.interp(s, np.arange(len(q)), q[:, j]) for j in range(6)]).T
    T = t["truth"].true_poses(dense)
    rng = np.random.default_rng(7)
    rows = ["cycle,x,y,z,qw,qx,qy,qz"]
    for c in (1, 2, 3):
        p = T[:, :3, 3] + rng.normal(0.0, 0.005, (len(T), 3))
        qt = Rotation.from_matrix(T[:, :3, :3]).as_quat()  # x, y, z, w
        rows += [f"{c}," + ",".join(f"{v:.5f}" for v in p[k]) + "," + ",".join(f"{v:.9f}" for v in qt[k, [3, 0, 1, 2]])
                 for k in range(len(T))]
    (tmp_path / "stream.csv").write_text("\n".join(rows) + "\n")
    res = {}
    for plan in ("base", "world"):
        for frame in ("base", "world"):
            report = ["--report", str(tmp_path / "rep")] if (plan, frame) == ("world", "world") else []
            out = tmp_path / f"{plan}-{frame}.json"
            assert main(["iso9283", "evaluate-path", str(tmp_path / "stream.csv"), "--plan",
                         str(tmp_path / f"plan-{plan}.csv"), "--cal", str(cal_path), "--frame", frame, "-o", str(out),
                         *report]) == 0
            res[plan, frame] = json.loads(out.read_text())
    assert "(cell world frame)" in capsys.readouterr().out
    assert "cell world frame" in (tmp_path / "rep" / "index.html").read_text()
    ref = res["base", "base"]
    print(f"world path: AT_p {ref['AT_p_mm']:.4f} mm, RT_p {ref['RT_p_mm']:.4f} mm; AT_a/b/c base "
          f"{[round(ref[f'AT_{a}_deg'], 5) for a in 'abc']}, world "
          f"{[round(res['world', 'world'][f'AT_{a}_deg'], 5) for a in 'abc']}")
    assert ref["AT_p_mm"] < 0.05  # compensated on the true arm: the calibration's floor, not the arm's ~mm
    for key, r in res.items():
        assert r["AT_p_mm"] == pytest.approx(ref["AT_p_mm"], abs=1e-5), key
        assert r["RT_p_mm"] == pytest.approx(ref["RT_p_mm"], abs=1e-5), key
        assert r["calculation_points"] == ref["calculation_points"], key
        # The cell's world is the base turned about z (the calibration's tilt is µrad): a, b unchanged, c
        # shifted, so the differences from the command, and AT_a … RT_c, are the base frame's.
        for a in "abc":
            for name in ("AT", "RT"):
                assert r[f"{name}_{a}_deg"] == pytest.approx(ref[f"{name}_{a}_deg"], abs=1e-4), (key, name, a)
        if key[1] == "world":
            assert r["frame"].startswith("cell world")
            np.testing.assert_allclose(np.array(r["world_T_base"]), wb, atol=1e-9)
            for k in ("command_mm", "barycentre_mm"):
                np.testing.assert_allclose(r[k], np.array(ref[k]) @ wb[:3, :3].T + wb[:3, 3], atol=1e-5)
        else:
            assert r["frame"] == "robot base" and "world_T_base" not in r
            np.testing.assert_allclose(r["command_mm"], ref["command_mm"], atol=1e-5)
