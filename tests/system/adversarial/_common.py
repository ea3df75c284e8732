"""Shared pieces of the adversarial catalogue: the Case type, the workspace's extra files and bad
files, and the helpers that run a case or a child kincal process."""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kincal.cli import main
from tests.paths import DATA, EXAMPLES

PROGRAMS = DATA / "programs"
_JBI = (EXAMPLES / "weld_cell.jbi").read_text()


@dataclass(frozen=True)
class Case:
    id: str
    argv: tuple[str, ...]
    code: int = 2
    fragment: str | None = None  # must appear in the error line (the place it names)



ISO_CUBE = "-185.464,-370.292,370.281,200"

BAG_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint"]


def _bag_files(ws: Path) -> None:
    """A ROS 2 bag of UR joint states (100 Hz, 2 s, and a std_msgs/String topic), a tracker file timed on it,
    and broken variants of the tracker file (``import bag``)."""
    from tests.io.rosbag_files import write_joint_state_bag

    t0 = 1_766_400_000_000_000_000
    q = np.deg2rad(np.linspace(0, 30, 200)[:, None] + np.arange(6))
    write_joint_state_bag(ws / "run", "/joint_states", t0 + 10_000_000 * np.arange(200), BAG_JOINTS, q,
                          extra_topic="/chatter")
    times = [t0 / 1e9 + 0.1 * k + 0.001 for k in range(10)]
    (ws / "bag-meas.csv").write_text("t,x,y,z\n" + "".join(f"{t:.6f},{500 + k},0,400\n" for k, t in enumerate(times)))
    (ws / "bag-meas-no-time.csv").write_text("x,y,z\n500,0,400\n")
    (ws / "bag-meas-joints.csv").write_text(f"t,q1,x,y,z\n{times[0]:.6f},0,500,0,400\n")
    (ws / "bag-meas-late.csv").write_text(f"t,x,y,z\n{times[0] + 3600:.6f},500,0,400\n")
    (ws / "bag-meas-text-time.csv").write_text("t,x,y,z\nnoon,500,0,400\n")
    (ws / "ur5e-bag.urdf").write_text(
        "<robot name='ur'>" + "".join(f"<link name='l{k}'/>" for k in range(7)) + "".join(
            f"<joint name='{n}' type='revolute'><parent link='l{k}'/><child link='l{k + 1}'/>"
            f"<origin xyz='0 0 {0.1 * (k + 1)}'/><axis xyz='{'0 0 1' if k % 2 == 0 else '0 1 0'}'/>"
            "<limit lower='-6' upper='6'/></joint>" for k, n in enumerate(BAG_JOINTS)) + "</robot>")


def _iso9283_files(ws: Path, tx60) -> None:
    """A simulated ISO 9283 run of the calibrated twin (seed 3) and broken variants of it."""
    from kincal.cli.iso9283 import plan_columns
    from kincal.io.measurements import write_measurements
    from kincal.iso9283.plan import cube_from_spec, make_plan
    from kincal.sim.iso9283 import simulate_iso9283

    c = [float(v) for v in ISO_CUBE.split(",")]
    plan = make_plan(tx60, cube_from_spec(tx60, c[:3], c[3]))
    sim = simulate_iso9283(tx60, plan.q, seed=3)
    write_measurements(ws / "iso.csv", sim.meas, leading_columns=plan_columns(plan))
    header, *rows = (ws / "iso.csv").read_text().splitlines()
    cells = [r.split(",") for r in rows]

    def put(name, lines, head=header):
        (ws / name).write_text("\n".join([head] + lines) + "\n")

    put("iso-missing-cycle.csv", [r for r, c in zip(rows, cells) if (c[0], c[1]) != ("P3", "17")])
    put("iso-few-cycles.csv", [r for r, c in zip(rows, cells) if int(c[1]) <= 10])
    put("iso-duplicate.csv", rows + [rows[7]])
    bad = [list(c) for c in cells]
    for j in (9, 10, 11):  # x, y, z of one row in metres
        bad[20][j] = str(float(bad[20][j]) / 1000.0)
    put("iso-mixed-units.csv", [",".join(c) for c in bad])
    bad = [list(c) for c in cells]
    for j in range(3, 9):  # one row's joints in radians
        bad[33][j] = str(np.deg2rad(float(bad[33][j])))
    put("iso-radians-row.csv", [",".join(c) for c in bad])
    bad = [list(c) for c in cells]
    bad[5][1] = "1.5"
    put("iso-bad-cycle.csv", [",".join(c) for c in bad])
    put("iso-no-pose-id.csv", [",".join(c[1:]) for c in cells], ",".join(header.split(",")[1:]))
    # The path test: its plan (the line of the same cube) and a short stream of the same twin, and broken variants.
    from kincal.cli import main

    assert main(["iso9283", "plan", "staubli-tx60", "--cube", ISO_CUBE, "--path", "line", "-o",
                 str(ws / "path.csv")]) == 0
    assert main(["simulate", "--robot", "staubli-tx60", "--seed", "3", "--iso9283", "--region", f"cube:{ISO_CUBE}",
                 "--path", "line", "--cycles", "3", "-o", str(ws / "path-stream.csv")]) == 0
    header, *rows = (ws / "path-stream.csv").read_text().splitlines()
    col = header.split(",").index("cycle")
    put("path-one-cycle.csv", [r for r in rows if r.split(",")[col] == "1"], header)
    put("path-no-cycle.csv", [",".join(c for j, c in enumerate(r.split(",")) if j != col) for r in rows],
        ",".join(c for j, c in enumerate(header.split(",")) if j != col))
    bad = [r.split(",") for r in rows]
    bad[4][col] = "2.5"
    put("path-bad-cycle.csv", [",".join(c) for c in bad], header)
    # Orientation columns: one missing, one quaternion not of unit length (issue 22: path orientation).
    names = header.split(",")
    qz, qw = names.index("qz"), names.index("qw")
    put("path-three-quats.csv", [",".join(c for j, c in enumerate(r.split(",")) if j != qz) for r in rows],
        ",".join(n for j, n in enumerate(names) if j != qz))
    bad = [r.split(",") for r in rows]
    bad[6][qw:qw + 4] = [str(1.2 * float(v)) for v in bad[6][qw:qw + 4]]
    put("path-long-quat.csv", [",".join(c) for c in bad], header)
    # Test conditions in the plan: a constant load, and one that changes in the middle of the test.
    head, *plan_rows = (ws / "path.csv").read_text().splitlines()
    put("path-load.csv", [r + ",2" for r in plan_rows], head + ",load_kg")
    put("path-load-differs.csv", [r + (",3" if k == 4 else ",2") for k, r in enumerate(plan_rows)], head + ",load_kg")
    # The frame of the plan's targets: a target_frame cell that names no frame, one that changes, a world-frame plan
    # of a calibration without nests, and targets moved off the joints' poses (a world plan that lost its column).
    put("path-frame-bad.csv", [r + (",tool" if k == 6 else ",base") for k, r in enumerate(plan_rows)],
        head + ",target_frame")
    put("path-frame-mixed.csv", [r + (",world" if k == 3 else ",base") for k, r in enumerate(plan_rows)],
        head + ",target_frame")
    put("path-frame-world.csv", [r + ",world" for r in plan_rows], head + ",target_frame")
    ix = head.split(",").index("x")
    moved = [r.split(",") for r in plan_rows]
    for c in moved:
        c[ix] = f"{float(c[ix]) + 1500.0:.6f}"
    put("path-moved.csv", [",".join(c) for c in moved], head)



def _snapshot(folder: Path) -> dict[str, str]:
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "<dir>"
    return out



def _run_case(case: Case, ws: Path, capsys) -> str:
    before = _snapshot(ws)
    code = main(list(case.argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    assert code == case.code, f"exit {code}, expected {case.code}: {err}"
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one error line, got:\n{err}"
    assert lines[0].startswith("kincal: error:"), lines[0]
    if case.fragment:
        assert case.fragment in lines[0], lines[0]
    after = _snapshot(ws)
    assert after == before, f"files changed: {sorted(set(after.items()) ^ set(before.items()))}"
    return lines[0]



BAD_FILES = {
    "empty.csv": "",
    "header-only.csv": "q1,q2,q3,q4,q5,q6,x,y,z\n",
    "nan.csv": "q1,q2,q3,q4,q5,q6,x,y,z\n" + "".join(f"{i},{i},{i},0,0,0,1,2,3\n" for i in range(1, 40))
    + "1,2,nan,4,5,6,1,2,3\n",
    "text.csv": "q1,q2,q3,q4,q5,q6,x,y,z\n1,2,three,4,5,6,1,2,3\n",
    "five-joints.csv": "q1,q2,q3,q4,q5,x,y,z\n" + "".join(f"{i},{2 * i},{3 * i},0,0,1,2,3\n" for i in range(40)),
    "binary.csv": "\x00\x01\x02garbage\xff",
    "quat.csv": "q1,q2,q3,q4,q5,q6,x,y,z,qw,qx,qy,qz\n" + "".join(
        f"{i},{2 * i},{3 * i},0,0,0,1,2,3,0.5,0.5,0.5,0.1\n" for i in range(40)),
    "few.csv": "q1,q2,q3,q4,q5,q6,x,y,z\n" + "".join(f"{10 * i},{5 * i},{3 * i},0,{i},0,{500 + i},2,3\n"
                                                      for i in range(4)),
    "same.csv": "q1,q2,q3,q4,q5,q6,x,y,z\n" + "".join(f"10,20,30,0,40,0,{500 + 1e-3 * i},2,3\n" for i in range(60)),
    "joints-nan.csv": "q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n1,2,nan,4,5,6\n",
    "joints-five.csv": "q1,q2,q3,q4,q5\n0,0,0,0,0\n",
    "joints-text.csv": "q1,q2,q3,q4,q5,q6\n0,0,zero,0,0,0\n",
    "robot-bad.yaml": "format: kincal-robot/1\nname: [unclosed\n",
    "robot-empty.yaml": "",
    "robot-list.yaml": "- 1\n- 2\n",
    "not-json.json": "{\"format\": \"kincal-calibration/1\", ",
    "cal-wrong-format.json": "{\"format\": \"something-else\"}",
    "tracker-empty.csv": "Point,X [mm],Y [mm],Z [mm]\n",
    "smr-bad.csv": "q1,q2,q3,q4,q5,q6,p1x,p1y,p1z,p2x,p2y,p2z,p3x,p3y,p3z\n1,2,3,4,5,6,0,0,0,0,0,0,0,0,0\n",
    # beyond six axes: a track position labelled as an angle, a SCARA angle labelled as a length
    "track-deg.csv": "q1 [deg],q2,q3,q4,q5,q6,q7\n15,0,10,20,0,30,0\n",
    "scara-mm.csv": "q1,q2 (mm),q3,q4\n10,20,50,0\n",
    # the TX60 track in metres, its track limits left in mm
    "robot-track-m.yaml": (
        "format: kincal-robot/1\nname: track-m\nconvention: zrm\nunits: {length: m, angle: deg}\njoints:\n"
        "  - {name: T1, type: prismatic, limits: [0, 3000], u: [1, 0, 0], b: [0, 0, 0]}\n"
        "  - {name: J1, type: revolute, u: [0, 0, 1], b: [0, 0, 0.375]}\n"
        "  - {name: J2, type: revolute, u: [0, 1, 0], b: [0, 0, 0]}\n"
        "  - {name: J3, type: revolute, u: [0, 1, 0], b: [0, 0.02, 0.29]}\n"
        "  - {name: J4, type: revolute, u: [0, 0, 1], b: [0, 0, 0.31]}\n"
        "  - {name: J5, type: revolute, u: [0, 1, 0], b: [0, 0, 0]}\n"
        "  - {name: J6, type: revolute, u: [0, 0, 1], b: [0, 0, 0]}\n"
        "flange: {b: [0, 0, 0.07]}\n"),
    # session 6: a URDF that is not XML, a FANUC program moving to a position register
    "robot-bad.urdf": "<robot name='x'><link name='a'/>",
    # issue 19: a xacro whose argument `reach` has no default (--xacro-arg reach:=0.3 expands it)
    "arm-args.urdf.xacro": ('<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="a"/>'
                            '<link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
                            '<origin xyz="$(arg reach) 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
                            '</joint></robot>'),
    "joints-one.csv": "q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n",
    "pr.ls": ("/PROG  PR_MOVE\n/ATTR\n/MN\n   1:J PR[1] 100% FINE    ;\n/POS\n/END\n"),
    # session 7: tools and frames from the controller's files (filter --tools / --frames)
    "cell.mod": ("MODULE Cell\n  CONST robtarget p1 := [[813.40,0.00,814.79],[0.173648178,0,0.984807753,0],[0,0,0,0],"
                 "[9E9,9E9,9E9,9E9,9E9,9E9]];\n  PROC main()\n    MoveL p1, v100, fine, tNozzle\\WObj:=wFix;\n"
                 "    MoveL p1, v100, fine, tOther;\n  ENDPROC\nENDMODULE\n"),
    "cell-user.sys": ("MODULE user (SYSMODULE)\n  TASK PERS tooldata tNozzle := [TRUE, [[0, 0, 150], [1, 0, 0, 0]], "
                      "[1, [0, 0, 50], [1, 0, 0, 0], 0, 0, 0]];\n  TASK PERS wobjdata wFix := [FALSE, TRUE, \"\", "
                      "[[0, 0, 0], [1, 0, 0, 0]], [[0, 0, 0], [1, 0, 0, 0]]];\nENDMODULE\n"),
    "cell-bad.sys": ("MODULE user (SYSMODULE)\n  TASK PERS tooldata tNozzle := [TRUE, [[0, 0], [1, 0, 0, 0]], "
                     "[1, [0, 0, 50], [1, 0, 0, 0], 0, 0, 0]];\nENDMODULE\n"),
    "cell-bad.csv": "name,x,y,z,qw,qx,qy,qz\ntNozzle,0,0,150,1,0,0\n",
    "cell-targets.csv": "x,y,z,tool\n813.4,0,814.79,tOther\n",
    # session 7: Yaskawa INFORM jobs: a malformed C-line, an instruction that moves the arm and kincal does not know
    "bad-cline.jbi": _JBI.replace("C00003=498.820,70.059,", "C00003=498.820 70.059,"),
    "smovl.jbi": _JBI.replace("MOVL C00003 V=8.0", "SMOVL C00003 V=8.0"),
    # session 7: a kinematic tree (a torso joint, one joint per arm) and one arm's file
    "tree.urdf": ("<robot name='t'><link name='base'/><link name='torso'/><link name='l1'/><link name='r1'/>"
                  "<joint name='jt' type='revolute'><parent link='base'/><child link='torso'/><axis xyz='0 0 1'/>"
                  "<limit lower='-1' upper='1'/></joint>"
                  "<joint name='jl' type='revolute'><parent link='torso'/><child link='l1'/>"
                  "<origin xyz='0 0.2 0.5'/><axis xyz='0 1 0'/><limit lower='-1' upper='1'/></joint>"
                  "<joint name='jr' type='revolute'><parent link='torso'/><child link='r1'/>"
                  "<origin xyz='0 -0.2 0.5'/><axis xyz='0 1 0'/><limit lower='-1' upper='1'/></joint></robot>"),
    "tree-left.csv": "q_jt,q_jl,x,y,z\n" + "".join(f"{k},{2 * k},0,{200 + k},500\n" for k in range(10)),
    # a camera on l1 seeing r1 (relative poses, --sensor-frame), and one without its z column
    "tree-cam.csv": "q_jt,q_jl,q_jr,x,y,z,qw,qx,qy,qz\n" + "".join(f"{k},{2 * k},{-k},0,-400,{k},1,0,0,0\n"
                                                                  for k in range(10)),
    "tree-cam-no-z.csv": "q_jt,q_jl,q_jr,x,y\n" + "".join(f"{k},{2 * k},{-k},0,-400\n" for k in range(10)),
    "tree-cam-q1.csv": "q1,q2,x,y,z\n" + "".join(f"{k},{2 * k},0,-400,{k}\n" for k in range(10)),
    # session 8: the tree's left arm measured again with the tracker moved (--rig-of), a bar on the left arm
    "tree-left-moved.csv": "q_jt,q_jl,x,y,z\n" + "".join(f"{k},{2 * k},300,{200 + k},500\n" for k in range(10)),
    "tree-bar.csv": "q_jt,q_jl,distance_mm,pivot\n" + "".join(f"{k},{2 * k},{400 + k},A\n" for k in range(10)),
    # session 8: σ columns a reader does not take (ignored, every row would get the default σ)
    "meas-sigma-mm.csv": "q1,q2,q3,q4,q5,q6,x,y,z,sigma_mm\n" + "".join(
        f"{k},{-40 + k},{60 - k},0,{30 + k},0,{500 + k},0,400,0.05\n" for k in range(12)),
    "bar-sigma-p.csv": "q1,q2,q3,q4,q5,q6,distance_mm,pivot,sigma_p\n" + "".join(
        f"{k},{-40 + k},{60 - k},0,{30 + k},0,{150 + k / 10},A,0.001\n" for k in range(20)),
    "ref-sigma-p.csv": "id,x,y,z,sigma_p\nN1,1200,900,0,0.01\nN2,1300,-1000,200,0.01\nN3,-900,-1100,800,0.01\n",
    # an instrument file and a three-SMR file whose joint columns by name include one the robot lacks
    "bar-named-bad.csv": "q_J1,q_J2,q_J3,q_J4,q_J5,q_elbow,distance_mm,pivot\n" + "".join(
        f"{k},{-40 + k},{60 - k},0,{30 + k},0,{150 + k / 10},A\n" for k in range(20)),
    "smr-named-bad.csv": ("q_J1,q_J2,q_J3,q_J4,q_J5,q_elbow,p1x,p1y,p1z,p2x,p2y,p2z,p3x,p3y,p3z\n"
                          "0,-90,90,0,45,0,2390.8,304.8,-367.9,2306.0,307.1,-452.8,2372.1,400.4,-389.2\n"),
    # a tree's OUT.json (calibrate --frame-of) where one chain's CAL.json is expected
    "tree-out.json": ('{"kind": "kincal-tree", "frames": ["l1", "r1"], "calibrations": {"l1": "tree-out.l1.json", '
                      '"r1": "tree-out.r1.json"}, "shared": [], "rank": 0, "complete_count": 16, "unknowns": 0}\n'),
    # a track measurement file whose track column is labelled in degrees
    "track-meas-deg.csv": ("q1 [deg],q2,q3,q4,q5,q6,q7,x,y,z\n"
                           + "".join(f"{15 + k},0,10,20,0,30,0,{2000 + k},100,900\n" for k in range(40))),
    # issue 22: reference nests (the companion import tracker writes beside meas.csv) and world points
    "meas.nests.csv": ("id,x_mm,y_mm,z_mm,sigma_mm\nN1,1200,900,0,0.01\nN2,1300,-1000,200,0.01\n"
                       "N3,-900,-1100,800,0.01\nN4,-1000,1000,50,0.01\nL1,0,0,0,0.01\nL2,500,0,0,0.01\n"
                       "L3,1000,0,0.3,0.01\n"),
    "ref-collinear.csv": "id,x,y,z\nL1,100,0,0\nL2,600,0,0\nL3,1100,0.2,0\n",
    # issue 22: a FANUC SYSFRAME.VA whose tool frame is in joints (kincal reads Cartesian frames)
    "bad-sysframe.va": ("[*SYSTEM*]$MNUTOOL  Storage: SHADOW  Access: RW  : ARRAY[1,1] OF POSITION\n    [1,1] = \n"
                        "  Group: 1   Config: N U T, 0, 0, 0\n  J1 =    10.000 deg   J2 =   0.000 deg\n"),
    "ref-two.csv": "id,x,y,z\nN1,1200,900,0\nN2,1300,-1000,200\n",
    "ref-unknown-id.csv": "id,x,y,z\nN1,1200,900,0\nN2,1300,-1000,200\nN9,0,0,0\nN4,-1000,1000,50\n",
    "ref-no-z.csv": "id,x,y\nN1,1200,900\nN2,1300,-1000\nN3,-900,-1100\n",
    "ref-twice.csv": "id,x,y,z\nN1,1200,900,0\nN2,1300,-1000,200\nN1,-900,-1100,800\n",
    # issue 22: a URDF whose visuals kincal view cannot draw (each one warning, the stick figure instead)
    "bad-mesh.urdf": (
        "<robot name='m'><link name='a'>"
        + "".join(f"<visual><geometry><mesh filename='{f}'/></geometry></visual>" for f in (
            "package://meshpkg/../../../../../etc/passwd", "package://nopkg/a.stl", "http://example.com/a.stl",
            "corrupt.stl", "file:///dev/zero", "nosuch.stl"))
        + "<visual><geometry><box size='0.1 -1 0.1'/></geometry></visual>"
          "<visual><geometry><box size='0.1 0.1 0.1'/></geometry></visual></link><link name='b'/>"
          "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
          "<limit lower='-3' upper='3'/></joint></robot>"),
    "corrupt.stl": "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 zero\n",
    "mesh-plan.csv": "q1\n0\n10\n",
}



def _edited_calibrations(ws: Path) -> None:
    """Hand edits of the workspace's CAL.json: finite but absurd geometry (1e308 overflowed in the
    kinematics: numpy warnings, then a line about a unit vector or a discrepancy of inf mm)."""
    import json

    cal = json.loads((ws / "cal.json").read_text())
    for name, (block, index) in {"cal-huge-axis.json": ("identified_model", 0),
                                 "cal-huge-param.json": ("model", 3)}.items():
        d = json.loads(json.dumps(cal))
        params = d[block]["params"]
        params[list(params)[index]] = 1e308
        (ws / name).write_text(json.dumps(d))
    d = json.loads(json.dumps(cal))
    d["tracker_T_base"][0][3] = 1e300
    (ws / "cal-huge-frame.json").write_text(json.dumps(d))
    tr = json.loads((ws / "cal-tr.json").read_text())

    def edit(name, change):
        d = json.loads(json.dumps(tr))
        change(d)
        (ws / name).write_text(json.dumps(d))

    edit("cal-tr-text.json", lambda d: d["transmission"]["values"].__setitem__(2, "12.5"))
    edit("cal-tr-joint0.json", lambda d: d["transmission"]["joints"].__setitem__(0, 0))
    edit("cal-tr-noamp.json", lambda d: d["transmission"].pop("amplitude_urad"))
    edit("cal-tr-flag.json", lambda d: d["options"].__setitem__("transmission", False))
    edit("cal-tr-huge.json", lambda d: d["transmission"]["values"].__setitem__(0, 1e300))
    edit("cal-tr-short.json", lambda d: d["transmission"]["values"].pop())
    edit("cal-tr-list.json", lambda d: d.__setitem__("transmission", [1, 2, 3]))
    edit("cal-tr-names.json", lambda d: d["transmission"]["names"].__setitem__(0, "tr1.sine"))
    d = json.loads((ws / "lumped-cal.json").read_text())
    d["compliance"]["elimination"]["dropped"].pop()  # a row still says 'insignificant'
    (ws / "cal-elimination-edited.json").write_text(json.dumps(d))



def _kincal(argv, cwd, *, fsize=None, env=None, timeout=300, preexec_fn=None, **kwargs):
    """``python -m kincal argv`` in a child process; ``fsize``: its file-size limit in bytes (a
    write past it fails with EFBIG, as on a full disk; SIGXFSZ ignored)."""
    import resource
    import signal
    import subprocess
    import sys

    def prepare():
        if fsize is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
        if preexec_fn is not None:
            preexec_fn()

    return subprocess.run([sys.executable, "-m", "kincal", *argv], cwd=cwd, env=_child_env(env), timeout=timeout,
                          preexec_fn=prepare, **kwargs)


def _default_signals() -> None:
    """In a child before exec: SIGINT and SIGTERM back to their default actions."""
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


def _child_env(extra=None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2] / "src"), KINCAL_RICH="0")
    env.update(extra or {})
    return env




def _zip_bomb(path: Path, size: int) -> None:
    """A workbook whose sheet unpacks to ``size`` bytes of zeros (a few MB on disk; zlib's fastest
    level, as deflating 1.5 GiB at the default level takes ~15 s)."""
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        z.writestr("[Content_Types].xml", "<Types/>")
        with z.open("xl/worksheets/sheet1.xml", "w", force_zip64=True) as f:
            block = b"\0" * (1 << 24)
            for _ in range(size // len(block)):
                f.write(block)

