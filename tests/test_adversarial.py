"""The adversarial catalogue: every subcommand against faulty outputs, clobbered inputs and bad files.

Each case runs ``kincal.cli.main`` in a fresh copy of a small workspace and asserts the contract a
calibration engineer relies on: the exit code, exactly one ``kincal: error:`` line that names the
place, no traceback, no file left behind (not even a hidden temporary), and every input unchanged.
Add a case here for every new command and every new kind of input.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from kincal.cli import main

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
PROGRAMS = Path(__file__).resolve().parent / "data" / "programs"


@dataclass(frozen=True)
class Case:
    id: str
    argv: tuple[str, ...]
    code: int = 2
    fragment: str | None = None  # must appear in the error line (the place it names)


# --------------------------------------------------------------------------------------------
# The workspace every case starts from
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    from kincal.calibration.calibrate import calibrate
    from kincal.io.calfile import save_calibration
    from kincal.io.measurements import write_measurements
    from kincal.robots import load_robot, save_robot
    from kincal.sim.simulate import simulate_sets

    ws = tmp_path_factory.mktemp("ws")
    tx60 = load_robot("staubli-tx60")
    (meas, val), _ = simulate_sets(tx60, [40, 12], seed=3)
    write_measurements(ws / "meas.csv", meas)
    write_measurements(ws / "val.csv", val)
    save_calibration(calibrate(tx60, meas, "zrm-mdh"), ws / "cal.json")
    save_calibration(calibrate(tx60, meas, "zrm-mdh", transmission=True), ws / "cal-tr.json")
    # Lumped compliance on a rigid twin: every coefficient dropped as insignificant (compliance.elimination).
    save_calibration(calibrate(tx60, meas, compliance="lumped"), ws / "lumped-cal.json")
    save_robot(load_robot("ur5e"), ws / "robot.yaml")
    for name in ("joints.csv", "tracker_export.csv", "joints_for_tracker.csv", "three_smr.csv"):
        shutil.copy(EXAMPLES / name, ws / name)
    shutil.copy(PROGRAMS / "weld_cell.mod", ws / "weld.mod")
    abb = load_robot("abb-irb1600")  # the arm weld.mod is written for: a filter that gets to its output
    (abb_meas,), _ = simulate_sets(abb, [40], seed=4)
    save_calibration(calibrate(abb, abb_meas, "zrm-mdh"), ws / "abb-cal.json")
    _iso9283_files(ws, tx60)
    (ws / "adir").mkdir()
    (ws / "userdir").mkdir()
    (ws / "userdir" / "notes.txt").write_text("mine\n")
    return ws


ISO_CUBE = "-185.464,-370.292,370.281,200"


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


def _snapshot(folder: Path) -> dict[str, str]:
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "<dir>"
    return out


@pytest.fixture()
def ws(workspace, tmp_path, monkeypatch) -> Path:
    dst = tmp_path / "w"
    shutil.copytree(workspace, dst)
    monkeypatch.chdir(dst)
    return dst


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


# --------------------------------------------------------------------------------------------
# Output faults × every command that writes
# --------------------------------------------------------------------------------------------

# (command id, argv with {OUT} for the output, an input path the command reads, output extension)
WRITERS = [
    ("fk", ("fk", "ur5e", "joints.csv", "-o", "{OUT}"), "joints.csv", ".csv"),
    ("fk-robotfile", ("fk", "robot.yaml", "joints.csv", "-o", "{OUT}"), "robot.yaml", ".csv"),
    ("predict", ("predict", "cal.json", "joints.csv", "-o", "{OUT}"), "cal.json", ".csv"),
    ("convert", ("convert", "robot.yaml", "--to", "poe", "-o", "{OUT}"), "robot.yaml", ".yaml"),
    ("convert-cal", ("convert", "cal.json", "--to", "dh", "-o", "{OUT}"), "cal.json", ".json"),
    ("calibrate", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "{OUT}"), "meas.csv", ".json"),
    ("calibrate-val", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--validate", "val.csv", "-o", "{OUT}"),
     "val.csv", ".json"),
    ("simulate", ("simulate", "--robot", "ur5e", "--poses", "5", "-o", "{OUT}"), None, ".csv"),
    ("simulate-truth", ("simulate", "--robot", "ur5e", "--poses", "5", "-o", "s.csv", "--truth", "{OUT}"),
     None, ".json"),
    ("simulate-robotfile", ("simulate", "--robot", "robot.yaml", "--poses", "5", "-o", "{OUT}"), "robot.yaml",
     ".csv"),
    ("import-tracker", ("import", "tracker", "tracker_export.csv", "joints_for_tracker.csv", "-o", "{OUT}"),
     "tracker_export.csv", ".csv"),
    ("import-tracker-joints", ("import", "tracker", "tracker_export.csv", "joints_for_tracker.csv", "-o", "{OUT}"),
     "joints_for_tracker.csv", ".csv"),
    ("import-smr", ("import", "smr", "three_smr.csv", "-o", "{OUT}"), "three_smr.csv", ".csv"),
    ("plan", ("plan", "ur5e", "--poses", "10", "--candidates", "300", "-o", "{OUT}"), None, ".csv"),
    ("plan-robotfile", ("plan", "robot.yaml", "--poses", "10", "--candidates", "300", "-o", "{OUT}"), "robot.yaml",
     ".csv"),
    ("plan-accuracy-region", ("plan", "ur5e", "--poses", "10", "--candidates", "300", "--criterion", "I",
                              "--accuracy-region", "cube:400,0,300,600", "-o", "{OUT}"), None, ".csv"),
    ("accuracy", ("accuracy", "cal.json", "--points", "20", "-o", "{OUT}"), "cal.json", ".csv"),
    ("predict-uncertainty", ("predict", "cal.json", "joints.csv", "--uncertainty", "-o", "{OUT}"), "cal.json",
     ".csv"),
    ("calibrate-cv", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--cv", "3", "-o", "{OUT}"), "meas.csv",
     ".json"),
    ("compensate", ("compensate", "cal.json", "joints.csv", "-o", "{OUT}"), "joints.csv", ".csv"),
    ("compensate-cal", ("compensate", "cal.json", "joints.csv", "-o", "{OUT}", "--output", "targets"), "cal.json",
     ".csv"),
    ("export-table", ("export", "cal.json", "--format", "table", "-o", "{OUT}"), "cal.json", ".csv"),
    ("export-robot", ("export", "cal.json", "--format", "robot", "-o", "{OUT}"), "cal.json", ".json"),
    ("export-urdf", ("export", "robot.yaml", "--format", "urdf", "-o", "{OUT}"), "robot.yaml", ".urdf"),
    ("export-ur-kinematics", ("export", "robot.yaml", "--format", "ur-kinematics", "-o", "{OUT}"), "robot.yaml",
     ".yaml"),
    ("filter", ("filter", "cal.json", "weld.mod", "-o", "{OUT}"), "weld.mod", ".mod"),
    ("filter-cal", ("filter", "cal.json", "weld.mod", "-o", "{OUT}"), "cal.json", ".mod"),
    ("calibrate-residuals", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c.json", "--residuals",
                             "{OUT}"), "meas.csv", ".csv"),
    ("iso9283-plan", ("iso9283", "plan", "staubli-tx60", "--cube", ISO_CUBE, "-o", "{OUT}"), None, ".csv"),
    ("iso9283-evaluate", ("iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "{OUT}"), "iso.csv", ".json"),
    ("iso9283-evaluate-cal", ("iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "{OUT}"), "cal.json",
     ".json"),
    ("simulate-iso9283", ("simulate", "--robot", "staubli-tx60", "--iso9283", "--region", f"cube:{ISO_CUBE}", "-o",
                          "{OUT}"), None, ".csv"),
    ("calibrate-transmission", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--transmission", "-o", "{OUT}"),
     "meas.csv", ".json"),
    ("simulate-transmission", ("simulate", "--robot", "ur5e", "--poses", "5", "--transmission", "-o", "{OUT}"), None,
     ".csv"),
    ("predict-transmission", ("predict", "cal-tr.json", "joints.csv", "-o", "{OUT}"), "cal-tr.json", ".csv"),
    ("compensate-transmission", ("compensate", "cal-tr.json", "joints.csv", "-o", "{OUT}"), "cal-tr.json", ".csv"),
]

OUTPUT_FAULTS = [
    ("missing-folder", "nodir/out{EXT}", "does not exist"),
    ("deep-missing-folder", "a/b/c/out{EXT}", "does not exist"),
    ("parent-is-a-file", "meas.csv/out{EXT}", "not a folder"),
    ("proc", "/proc/kincal-test-out{EXT}", "/proc"),
    ("sys", "/sys/kincal-test-out{EXT}", "/sys"),
    ("input-itself", "{INPUT}", "input"),
    # "out/" names a folder: it used to become a file called "out"; "-" used to become a file called "-".
    ("trailing-slash", "out/", "names a folder"),
    ("dash", "-", "standard output"),
]


def _writer_cases():
    cases = []
    for cid, argv, inp, ext in WRITERS:
        for fid, template, frag in OUTPUT_FAULTS:
            if fid == "input-itself" and inp is None:
                continue
            if fid == "parent-is-a-file" and cid.startswith("simulate") and "truth" not in cid:
                pass
            out = template.replace("{EXT}", ext).replace("{INPUT}", inp or "")
            cases.append(Case(f"{cid}:{fid}", tuple(a.replace("{OUT}", out) for a in argv), 2, frag))
        # A directory where the file should go: click or kincal refuses it.
        cases.append(Case(f"{cid}:a-directory", tuple(a.replace("{OUT}", "adir") for a in argv), 2, "adir"))
    return cases


@pytest.mark.parametrize("case", _writer_cases(), ids=lambda c: c.id)
def test_output_faults(case, ws, capsys):
    _run_case(case, ws, capsys)


# --------------------------------------------------------------------------------------------
# Report folders and companions
# --------------------------------------------------------------------------------------------

REPORT_FAULTS = [
    Case("calibrate:report-user-folder",
         ("calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c.json", "--report", "userdir"), 2, "userdir"),
    Case("calibrate:report-is-a-file",
         ("calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c.json", "--report", "val.csv"), 2, "val.csv"),
    Case("calibrate:report-missing-parent",
         ("calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c.json", "--report", "x/y/rep"), 2,
         "does not exist"),
    Case("calibrate:report-in-proc",
         ("calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c.json", "--report", "/proc/kincal-rep"), 2,
         "/proc"),
    Case("calibrate:report-holds-input",
         ("calibrate", "userdir/notes.txt", "--robot", "staubli-tx60", "-o", "c.json", "--report", "userdir"), 2,
         "userdir"),
    Case("calibrate:output-is-report",
         ("calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "rep", "--report", "rep"), 2, "rep"),
    Case("demo:report-user-folder", ("demo", "--report", "userdir"), 2, "userdir"),
    Case("demo:report-is-a-file", ("demo", "--report", "meas.csv"), 2, "meas.csv"),
    Case("demo:report-in-proc", ("demo", "--report", "/proc/kincal-demo"), 2, "/proc"),
    Case("demo:report-missing-parent", ("demo", "--report", "nodir/rep"), 2, "does not exist"),
    Case("simulate:truth-is-output", ("simulate", "--robot", "ur5e", "--poses", "5", "-o", "s.csv", "--truth",
                                      "s.csv"), 2, "s.csv"),
    Case("simulate:truth-is-val-sibling", ("simulate", "--robot", "ur5e", "--poses", "5", "--validation", "3", "-o",
                                           "s.csv", "--truth", "s-val.csv"), 2, "s-val.csv"),
    Case("iso9283-evaluate:report-user-folder",
         ("iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "r.json", "--report", "userdir"), 2, "userdir"),
    Case("iso9283-evaluate:output-is-report",
         ("iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "rep", "--report", "rep"), 2, "rep"),
    Case("simulate:val-sibling-is-input", ("simulate", "--robot", "robot.yaml", "--poses", "5", "--validation",
                                           "3", "-o", "robot.yaml"), 2, "robot.yaml"),
]


@pytest.mark.parametrize("case", REPORT_FAULTS, ids=lambda c: c.id)
def test_report_and_companion_faults(case, ws, capsys):
    _run_case(case, ws, capsys)


# --------------------------------------------------------------------------------------------
# Malformed and wrong inputs
# --------------------------------------------------------------------------------------------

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
    # a track measurement file whose track column is labelled in degrees
    "track-meas-deg.csv": ("q1 [deg],q2,q3,q4,q5,q6,q7,x,y,z\n"
                           + "".join(f"{15 + k},0,10,20,0,30,0,{2000 + k},100,900\n" for k in range(40))),
}

INPUT_CASES = [
    Case("calibrate:empty", ("calibrate", "empty.csv", "--robot", "staubli-tx60", "-o", "c.json"), 2, "empty.csv"),
    Case("calibrate:header-only", ("calibrate", "header-only.csv", "--robot", "staubli-tx60", "-o", "c.json"), 2,
         "header-only.csv"),
    Case("calibrate:nan", ("calibrate", "nan.csv", "--robot", "staubli-tx60", "-o", "c.json"), 2, "nan.csv"),
    Case("calibrate:text", ("calibrate", "text.csv", "--robot", "staubli-tx60", "-o", "c.json"), 2, "q3"),
    Case("calibrate:wrong-joint-count", ("calibrate", "five-joints.csv", "--robot", "staubli-tx60", "-o", "c.json"),
         2, "five-joints.csv"),
    Case("calibrate:binary", ("calibrate", "binary.csv", "--robot", "staubli-tx60", "-o", "c.json"), 2,
         "binary.csv"),
    Case("calibrate:non-unit-quaternion", ("calibrate", "quat.csv", "--robot", "staubli-tx60", "-o", "c.json"), 2,
         "quat.csv"),
    Case("calibrate:missing-file", ("calibrate", "nosuch.csv", "--robot", "staubli-tx60", "-o", "c.json"), 2,
         "nosuch.csv"),
    Case("calibrate:unknown-robot", ("calibrate", "meas.csv", "--robot", "no-such-arm", "-o", "c.json"), 2,
         "no-such-arm"),
    Case("calibrate:broken-robot-file", ("calibrate", "meas.csv", "--robot", "robot-bad.yaml", "-o", "c.json"), 2,
         "robot-bad.yaml"),
    Case("calibrate:empty-robot-file", ("calibrate", "meas.csv", "--robot", "robot-empty.yaml", "-o", "c.json"), 2,
         "robot-empty.yaml"),
    Case("calibrate:list-robot-file", ("calibrate", "meas.csv", "--robot", "robot-list.yaml", "-o", "c.json"), 2,
         "robot-list.yaml"),
    Case("calibrate:wrong-robot-joints", ("calibrate", "meas.csv", "--robot", "ur5e", "--validate", "five-joints.csv",
                                          "-o", "c.json"), 2, "five-joints.csv"),
    Case("calibrate:too-few-poses", ("calibrate", "few.csv", "--robot", "staubli-tx60", "-o", "c.json"), 2,
         "few.csv"),
    Case("calibrate:identical-poses", ("calibrate", "same.csv", "--robot", "staubli-tx60", "-o", "c.json"), 2,
         "same.csv"),
    Case("calibrate:no-joint-columns", ("calibrate", "joints-five.csv", "--robot", "staubli-tx60", "-o", "c.json"),
         2, "joints-five.csv"),
    Case("calibrate:unknown-fix", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--fix", "nonsense", "-o",
                                   "c.json"), 2, "nonsense"),
    Case("calibrate:bad-method", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--method", "magic", "-o",
                                  "c.json"), 2, "magic"),
    Case("calibrate:bad-max-iter", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--max-iter", "0", "-o",
                                    "c.json"), 2, "max-iter"),
    Case("analyze:nan", ("analyze", "nan.csv", "--robot", "staubli-tx60"), 2, "nan.csv"),
    Case("analyze:wrong-joint-count", ("analyze", "five-joints.csv", "--robot", "staubli-tx60"), 2,
         "five-joints.csv"),
    Case("analyze:unknown-robot", ("analyze", "meas.csv", "--robot", "no-such-arm"), 2, "no-such-arm"),
    Case("fk:nan", ("fk", "ur5e", "joints-nan.csv", "-o", "p.csv"), 2, "joints-nan.csv"),
    Case("fk:five-joints", ("fk", "ur5e", "joints-five.csv", "-o", "p.csv"), 2, "joints-five.csv"),
    Case("fk:text", ("fk", "ur5e", "joints-text.csv", "-o", "p.csv"), 2, "q3"),
    Case("fk:missing", ("fk", "ur5e", "nosuch.csv", "-o", "p.csv"), 2, "nosuch.csv"),
    Case("fk:unknown-robot", ("fk", "no-such-arm", "joints.csv", "-o", "p.csv"), 2, "no-such-arm"),
    Case("fk:broken-robot", ("fk", "robot-bad.yaml", "joints.csv", "-o", "p.csv"), 2, "robot-bad.yaml"),
    Case("predict:not-json", ("predict", "not-json.json", "joints.csv", "-o", "p.csv"), 2, "not-json.json"),
    Case("predict:wrong-format", ("predict", "cal-wrong-format.json", "joints.csv", "-o", "p.csv"), 2,
         "cal-wrong-format.json"),
    Case("predict:missing-cal", ("predict", "nosuch.json", "joints.csv", "-o", "p.csv"), 2, "nosuch.json"),
    Case("predict:nan-joints", ("predict", "cal.json", "joints-nan.csv", "-o", "p.csv"), 2, "joints-nan.csv"),
    Case("predict:five-joints", ("predict", "cal.json", "joints-five.csv", "-o", "p.csv"), 2, "joints-five.csv"),
    Case("compensate:nan", ("compensate", "cal.json", "joints-nan.csv", "-o", "j.csv"), 2, "joints-nan.csv"),
    Case("compensate:five-joints", ("compensate", "cal.json", "joints-five.csv", "-o", "j.csv"), 2,
         "joints-five.csv"),
    Case("compensate:text", ("compensate", "cal.json", "joints-text.csv", "-o", "j.csv"), 2, "q3"),
    Case("compensate:not-json", ("compensate", "not-json.json", "joints.csv", "-o", "j.csv"), 2, "not-json.json"),
    Case("compensate:missing-cal", ("compensate", "nosuch.json", "joints.csv", "-o", "j.csv"), 2, "nosuch.json"),
    Case("compensate:bad-tool", ("compensate", "cal.json", "joints.csv", "-o", "j.csv", "--tool", "1,2"), 2,
         "--tool"),
    Case("compensate:bad-frame", ("compensate", "cal.json", "joints.csv", "-o", "j.csv", "--frame", "world"), 2,
         "world"),
    Case("show:unknown", ("show", "no-such-arm"), 2, "no-such-arm"),
    Case("show:broken", ("show", "robot-bad.yaml"), 2, "robot-bad.yaml"),
    Case("show:not-json", ("show", "not-json.json"), 2, "not-json.json"),
    Case("convert:unknown", ("convert", "no-such-arm", "--to", "dh", "-o", "o.yaml"), 2, "no-such-arm"),
    Case("convert:bad-target", ("convert", "ur5e", "--to", "quaternions", "-o", "o.yaml"), 2, "quaternions"),
    Case("convert:not-json", ("convert", "not-json.json", "--to", "dh", "-o", "o.yaml"), 2, "not-json.json"),
    Case("export:unknown", ("export", "no-such-arm", "--format", "urdf", "-o", "o.urdf"), 2, "no-such-arm"),
    Case("export:bad-format", ("export", "cal.json", "--format", "step", "-o", "o.csv"), 2, "step"),
    Case("export:wrong-extension", ("export", "cal.json", "--format", "urdf", "-o", "o.csv"), 2, "o.csv"),
    Case("export:not-json", ("export", "not-json.json", "--format", "table", "-o", "o.csv"), 2, "not-json.json"),
    Case("export:ur-for-tx60", ("export", "cal.json", "--format", "ur-kinematics", "-o", "o.yaml"), 2,
         "Universal Robots"),
    Case("import-tracker:empty", ("import", "tracker", "tracker-empty.csv", "joints_for_tracker.csv", "-o", "m.csv"),
         2, "tracker-empty.csv"),
    Case("import-tracker:missing", ("import", "tracker", "nosuch.csv", "joints_for_tracker.csv", "-o", "m.csv"), 2,
         "nosuch.csv"),
    Case("import-tracker:wrong-robot", ("import", "tracker", "tracker_export.csv", "joints_for_tracker.csv",
                                        "--robot", "no-such-arm", "-o", "m.csv"), 2, "no-such-arm"),
    Case("import-smr:degenerate", ("import", "smr", "smr-bad.csv", "-o", "m.csv"), 2, "smr-bad.csv"),
    Case("import-smr:missing", ("import", "smr", "nosuch.csv", "-o", "m.csv"), 2, "nosuch.csv"),
    Case("simulate:unknown-robot", ("simulate", "--robot", "no-such-arm", "--poses", "5", "-o", "s.csv"), 2,
         "no-such-arm"),
    Case("simulate:zero-poses", ("simulate", "--robot", "ur5e", "--poses", "0", "-o", "s.csv"), 2, "poses"),
    Case("simulate:bad-region", ("simulate", "--robot", "ur5e", "--poses", "5", "--region", "sphere:1,2", "-o",
                                 "s.csv"), 2, "region"),
    Case("simulate:unreachable-region", ("simulate", "--robot", "ur5e", "--poses", "5", "--region",
                                         "cube:5000,0,0,100", "-o", "s.csv"), 2, None),
    Case("iso9283-evaluate:missing-cycle", ("iso9283", "evaluate", "iso-missing-cycle.csv", "--cal", "cal.json",
                                            "-o", "r.json"), 2, "no cycle 17"),
    Case("iso9283-evaluate:few-cycles", ("iso9283", "evaluate", "iso-few-cycles.csv", "--cal", "cal.json", "-o",
                                         "r.json"), 2, "prescribes 30"),
    Case("iso9283-evaluate:duplicate", ("iso9283", "evaluate", "iso-duplicate.csv", "--cal", "cal.json", "-o",
                                        "r.json"), 2, "twice"),
    Case("iso9283-evaluate:mixed-units", ("iso9283", "evaluate", "iso-mixed-units.csv", "--cal", "cal.json", "-o",
                                          "r.json"), 2, "line 22, column x"),
    Case("iso9283-evaluate:radians-row", ("iso9283", "evaluate", "iso-radians-row.csv", "--cal", "cal.json", "-o",
                                          "r.json"), 2, "line 35"),
    Case("iso9283-evaluate:bad-cycle", ("iso9283", "evaluate", "iso-bad-cycle.csv", "--cal", "cal.json", "-o",
                                        "r.json"), 2, "line 7, column cycle"),
    Case("iso9283-evaluate:no-pose-id", ("iso9283", "evaluate", "iso-no-pose-id.csv", "--cal", "cal.json", "-o",
                                         "r.json"), 2, "pose_id"),
    Case("iso9283-evaluate:no-frames", ("iso9283", "evaluate", "iso.csv", "-o", "r.json"), 2, "--cal"),
    Case("iso9283-evaluate:plain-measurements", ("iso9283", "evaluate", "meas.csv", "--cal", "cal.json", "-o",
                                                 "r.json"), 2, "pose_id"),
    Case("iso9283-evaluate:nan", ("iso9283", "evaluate", "nan.csv", "--robot", "staubli-tx60", "-o", "r.json"), 2,
         "nan.csv"),
    Case("iso9283-plan:bad-cube", ("iso9283", "plan", "staubli-tx60", "--cube", "1,2", "-o", "p.csv"), 2, "--cube"),
    Case("iso9283-plan:unreachable-cube", ("iso9283", "plan", "staubli-tx60", "--cube", "5000,0,0,100", "-o",
                                           "p.csv"), 2, "out of reach"),
    Case("iso9283-plan:unknown-robot", ("iso9283", "plan", "no-such-arm", "-o", "p.csv"), 2, "no-such-arm"),
    Case("simulate-iso9283:with-poses", ("simulate", "--robot", "ur5e", "--iso9283", "--poses", "5", "-o", "s.csv"),
         2, "--iso9283"),
    Case("simulate-iso9283:bad-region", ("simulate", "--robot", "ur5e", "--iso9283", "--region", "centre", "-o",
                                         "s.csv"), 2, "--region"),
    Case("plan:too-few-poses", ("plan", "ur5e", "--poses", "3", "--candidates", "300", "-o", "p.csv"), 2, "--poses"),
    Case("plan:unreachable-region", ("plan", "ur5e", "--poses", "10", "--region", "cube:5000,0,0,100", "-o",
                                     "p.csv"), 2, "--region"),
    Case("plan:unreachable-accuracy-region", ("plan", "ur5e", "--poses", "10", "--candidates", "300",
                                              "--accuracy-region", "cube:5000,0,0,100", "-o", "p.csv"), 2,
         "--accuracy-region"),
    Case("plan:bad-accuracy-region", ("plan", "ur5e", "--poses", "10", "--accuracy-region", "cube:1,2", "-o",
                                      "p.csv"), 2, "--accuracy-region"),
    Case("plan:accuracy-region-nan", ("plan", "ur5e", "--poses", "10", "--accuracy-region", "cube:nan,0,0,100",
                                      "-o", "p.csv"), 2, "--accuracy-region"),
    Case("plan:tracker-inside", ("plan", "ur5e", "--poses", "10", "--tracker", "0,0,50", "-o", "p.csv"), 2,
         "--tracker"),
    Case("plan:bad-tracker", ("plan", "ur5e", "--poses", "10", "--tracker", "1,2", "-o", "p.csv"), 2, "--tracker"),
    Case("plan:bad-criterion", ("plan", "ur5e", "--poses", "10", "--criterion", "O9", "-o", "p.csv"), 2, "O9"),
    Case("plan:unknown-robot", ("plan", "no-such-arm", "--poses", "10", "-o", "p.csv"), 2, "no-such-arm"),
    Case("accuracy:wrong-format", ("accuracy", "cal-wrong-format.json", "-o", "m.csv"), 2, "cal-wrong-format.json"),
    Case("accuracy:unreachable-region", ("accuracy", "cal.json", "--region", "cube:9000,0,0,10", "-o", "m.csv"), 2,
         "--region"),
    Case("calibrate:cv-one", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--cv", "1", "-o", "c.json"), 2,
         "--cv"),
    Case("calibrate:cv-too-many", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--cv", "100000", "-o",
                                   "c.json"), 2, "--cv"),
    # CLI numbers: every comma-separated option goes through one parser that refuses magnitudes no
    # cell has (1e308 passed isfinite and overflowed in the writer as a traceback); nan slipped
    # through click's FloatRange; a negative --seed reached numpy as a traceback.
    Case("compensate:tool-huge", ("compensate", "cal.json", "joints.csv", "-o", "j.csv", "--tool", "1e308,0,0,0,0,0"),
         2, "--tool"),
    Case("compensate:tool-angle-huge", ("compensate", "cal.json", "joints.csv", "-o", "j.csv", "--tool",
                                        "0,0,0,1e300,0,0"), 2, "deg"),
    Case("filter:tool-huge", ("filter", "cal.json", "weld.mod", "-o", "w.mod", "--tool", "1e308,0,0,0,0,0"), 2,
         "--tool"),
    Case("filter:tool-nan", ("filter", "cal.json", "weld.mod", "-o", "w.mod", "--tool", "nan,0,0,0,0,0"), 2,
         "--tool"),
    Case("plan:tracker-huge", ("plan", "ur5e", "--poses", "10", "--tracker", "1e308,0,0", "-o", "p.csv"), 2,
         "--tracker"),
    Case("plan:target-huge", ("plan", "ur5e", "--poses", "10", "--target", "0,0,1e12", "-o", "p.csv"), 2,
         "--target"),
    Case("plan:acceptance-nan", ("plan", "ur5e", "--poses", "10", "--tracker", "2000,0,0", "--acceptance-deg", "nan",
                                 "-o", "p.csv"), 2, "--acceptance-deg"),
    Case("plan:negative-seed", ("plan", "ur5e", "--poses", "10", "--seed", "-1", "-o", "p.csv"), 2, "--seed"),
    Case("accuracy:negative-seed", ("accuracy", "cal.json", "--seed", "-1", "-o", "m.csv"), 2, "--seed"),
    Case("show:cal-huge-axis", ("show", "cal-huge-axis.json"), 2, "identified_model.params"),
    Case("predict:cal-huge-param", ("predict", "cal-huge-param.json", "joints.csv", "-o", "p.csv"), 2,
         "model.params"),
    Case("compensate:cal-huge-frame", ("compensate", "cal-huge-frame.json", "joints.csv", "-o", "j.csv"), 2,
         "tracker_T_base"),
    Case("export:cal-huge-param", ("export", "cal-huge-param.json", "--format", "table", "-o", "t.csv"), 2,
         "model.params"),
    Case("iso9283-plan:cube-huge", ("iso9283", "plan", "staubli-tx60", "--cube", "1e308,0,0,100", "-o", "p.csv"), 2,
         "--cube"),
    Case("demo:bad-trials", ("demo", "--trials", "0"), 2, "trials"),
    Case("demo:bad-workers", ("demo", "--workers", "0"), 2, "workers"),
    Case("fk:panda-given-six-joints", ("fk", "franka-panda", "joints.csv", "-o", "p.csv"), 2, "joints.csv"),
    Case("calibrate:track-given-six-joints", ("calibrate", "meas.csv", "--robot", "staubli-tx60-track", "-o",
                                              "c.json"), 2, "meas.csv"),
    Case("analyze:scara-given-six-joints", ("analyze", "meas.csv", "--robot", "adept-cobra600"), 2,
         "meas.csv"),
    Case("fk:track-position-in-degrees", ("fk", "staubli-tx60-track", "track-deg.csv", "-o", "p.csv"), 2,
         "prismatic"),
    Case("fk:scara-angle-in-mm", ("fk", "adept-cobra600", "scara-mm.csv", "-o", "p.csv"), 2, "revolute"),
    Case("fk:track-limits-in-wrong-unit", ("fk", "robot-track-m.yaml", "track-deg.csv", "-o", "p.csv"), 2,
         "robot-track-m.yaml"),
    Case("calibrate:track-limits-in-wrong-unit", ("calibrate", "meas.csv", "--robot", "robot-track-m.yaml", "-o",
                                                  "c.json"), 2, "limits"),
    Case("calibrate:track-position-in-degrees", ("calibrate", "track-meas-deg.csv", "--robot", "staubli-tx60-track",
                                                 "-o", "c.json"), 2, "prismatic"),
    Case("demo:unknown-robot", ("demo", "--robot", "no-such-arm", "--report", "rep"), 2, "no-such-arm"),
    Case("demo:track-limits-in-wrong-unit", ("demo", "--robot", "robot-track-m.yaml", "--report", "rep"), 2, "limits"),
    Case("demo:robot-is-a-calibration-of-nothing", ("demo", "--robot", "not-json.json", "--report", "rep"), 2,
         "not-json.json"),
    Case("simulate:track-limits-in-wrong-unit", ("simulate", "--robot", "robot-track-m.yaml", "--poses", "5", "-o",
                                                 "s.csv"), 2, "limits"),
    Case("plan:track-limits-in-wrong-unit", ("plan", "robot-track-m.yaml", "--poses", "10", "-o", "p.csv"), 2,
         "limits"),
    Case("demo:compliance-on-a-7-axis-arm", ("demo", "--robot", "franka-panda", "--compliance", "--report", "rep"), 2,
         "--compliance"),
    Case("simulate:compliance-on-a-scara", ("simulate", "--robot", "adept-cobra600", "--poses", "5", "--compliance",
                                            "-o", "s.csv"), 2, "4 joints"),
    # The transmission option and its CAL.json block.
    Case("predict:transmission-values-text", ("predict", "cal-tr-text.json", "joints.csv", "-o", "p.csv"), 2,
         "transmission.values"),
    Case("predict:transmission-joint-zero", ("predict", "cal-tr-joint0.json", "joints.csv", "-o", "p.csv"), 2,
         "transmission.joints[0]"),
    Case("fk:transmission-no-amplitude", ("fk", "cal-tr-noamp.json", "joints.csv", "-o", "p.csv"), 2,
         "transmission.amplitude_urad"),
    Case("compensate:transmission-flag-off", ("compensate", "cal-tr-flag.json", "joints.csv", "-o", "j.csv"), 2,
         "options.transmission"),
    Case("predict:transmission-huge", ("predict", "cal-tr-huge.json", "joints.csv", "-o", "p.csv"), 2,
         "transmission.values"),
    Case("predict:transmission-short-values", ("predict", "cal-tr-short.json", "joints.csv", "-o", "p.csv"), 2,
         "transmission.values"),
    Case("show:transmission-block-list", ("show", "cal-tr-list.json"), 2, "transmission"),
    Case("iso9283-evaluate:transmission-names", ("iso9283", "evaluate", "iso.csv", "--cal", "cal-tr-names.json",
                                                 "-o", "r.json"), 2, "transmission.names"),
    Case("calibrate:compliance-alpha-out-of-range", ("calibrate", "meas.csv", "--robot", "staubli-tx60",
                                                     "--compliance", "--compliance-alpha", "1", "-o", "c.json"), 2,
         "--compliance-alpha"),
    Case("calibrate:compliance-alpha-without-compliance", ("calibrate", "meas.csv", "--robot", "staubli-tx60",
                                                           "--compliance-alpha", "off", "-o", "c.json"), 2,
         "--compliance"),
    Case("calibrate:transmission-payload", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--transmission",
                                            "--payload", "2kg", "-o", "c.json"), 2, "--payload"),
    Case("simulate:transmission-iso9283", ("simulate", "--robot", "staubli-tx60", "--iso9283", "--transmission",
                                           "-o", "s.csv"), 2, "--transmission"),
    Case("predict:transmission-payload", ("predict", "cal-tr.json", "joints.csv", "-o", "p.csv", "--payload", "2kg"),
         2, "--payload"),
    Case("predict:cal-elimination-edited", ("predict", "cal-elimination-edited.json", "joints.csv", "-o", "p.csv"),
         2, "compliance.elimination.dropped"),
    Case("cli:unknown-command", ("calibrat",), 2, "calibrat"),
    Case("cli:missing-argument", ("fk", "ur5e"), 2, "JOINTS"),
]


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


@pytest.fixture()
def bad_ws(ws) -> Path:
    for name, text in BAD_FILES.items():
        (ws / name).write_bytes(text.encode("latin-1") if name == "binary.csv" else text.encode("utf-8"))
    _edited_calibrations(ws)
    return ws


@pytest.mark.parametrize("case", INPUT_CASES, ids=lambda c: c.id)
def test_bad_inputs(case, bad_ws, capsys):
    _run_case(case, bad_ws, capsys)


# --------------------------------------------------------------------------------------------
# What must succeed: replacing kincal's own outputs, and outputs inside a report folder
# --------------------------------------------------------------------------------------------


def test_rerun_replaces_own_outputs_and_keeps_everything_else(ws, capsys):
    argv = ["calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "rep/cal2.json", "--report", "rep"]
    assert main(argv) == 0
    assert (ws / "rep" / "cal2.json").is_file() and (ws / "rep" / "index.html").is_file()
    assert main(argv) == 0  # the same command again replaces the folder it made, CAL.json included
    assert (ws / "rep" / "cal2.json").is_file()
    assert not [p for p in ws.rglob("*kincal-tmp*")]
    assert (ws / "userdir" / "notes.txt").read_text() == "mine\n"


def test_sigterm_during_work_leaves_nothing(ws, capsys, monkeypatch):
    import signal

    import kincal.calibration.calibrate as cal_mod

    real = cal_mod.calibrate

    def interrupted(*args, **kwargs):
        res = real(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGTERM)
        return res

    monkeypatch.setattr(cal_mod, "calibrate", interrupted)
    before = _snapshot(ws)
    code = main(["calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c.json", "--report", "rep"])
    assert code == 143
    assert _snapshot(ws) == before
    assert signal.getsignal(signal.SIGTERM) is not None


def test_written_files_are_complete_or_absent_when_a_writer_fails(ws, capsys, monkeypatch):
    import kincal.report.calibration as html

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(html, "_build_calibration", boom)
    before = _snapshot(ws)
    with pytest.raises(RuntimeError):
        main(["calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c.json", "--report", "rep"])
    assert _snapshot(ws) == before  # CAL.json was written to its staging file, and removed with it


def test_catalogue_size():
    n = len(_writer_cases()) + len(REPORT_FAULTS) + len(INPUT_CASES)
    assert n >= 150, n


def test_unit_outputs_api(tmp_path):
    from kincal.errors import KincalInputError
    from kincal.io.outputs import MARKER, Outputs

    inp = tmp_path / "in.csv"
    inp.write_text("x\n")
    with Outputs(inputs=[inp]) as out:
        a = out.file(tmp_path / "a.csv")
        d = out.folder(tmp_path / "rep")
        b = out.file(tmp_path / "rep" / "b.json")
        Path(a).write_text("a\n")
        (d / "index.html").write_text("<html></html>")
        Path(b).write_text("{}")
        assert not (tmp_path / "a.csv").exists()
    assert (tmp_path / "a.csv").read_text() == "a\n"
    assert (tmp_path / "rep" / MARKER).is_file() and (tmp_path / "rep" / "b.json").read_text() == "{}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "in.csv", "rep"]
    assert [replaced for _, replaced in out.published] == [False, False, False]
    with pytest.raises(KincalInputError, match="input"):
        Outputs(inputs=[inp]).file(inp)
    with pytest.raises(KincalInputError, match="already the output"):
        o = Outputs()
        o.file(tmp_path / "x.csv")
        o.file(tmp_path / "x.csv")
    o.discard()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "in.csv", "rep"]
    # the staging name keeps the extension, because writers choose their format by it
    with Outputs() as out2:
        s = out2.file(tmp_path / "r.yaml")
        assert s.endswith(".yaml")
        Path(s).write_text("a: 1\n")
    assert out2.published == [((tmp_path / "r.yaml").absolute(), False)]
    # permissions: a replaced file keeps its mode
    os.chmod(tmp_path / "r.yaml", 0o640)
    with Outputs() as out3:
        Path(out3.file(tmp_path / "r.yaml")).write_text("a: 2\n")
    assert (os.stat(tmp_path / "r.yaml").st_mode & 0o777) == 0o640 and out3.published[0][1] is True
    np.testing.assert_equal((tmp_path / "r.yaml").read_text(), "a: 2\n")


def test_long_names_and_linked_report_folders(ws, capsys):
    """A name the file system takes is not refused because its staging name is longer; a report
    folder given through a symbolic link is built in the linked folder, the link kept, nothing left."""
    long_name = "p" * 240 + ".csv"
    assert main(["fk", "ur5e", "joints.csv", "-o", long_name]) == 0
    assert (ws / long_name).is_file()
    (ws / "linked").symlink_to(ws / "adir", target_is_directory=True)
    argv = ["calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c.json", "--report", "linked"]
    assert main(argv) == 0 and main(argv) == 0  # the second run replaces the folder the first one made
    assert (ws / "linked").is_symlink() and (ws / "adir" / "index.html").is_file()
    assert not [p for p in ws.iterdir() if p.name.startswith(".")]


DEVICE_INPUTS = [
    ("fk", "joints", ("fk", "ur5e", "{DEV}", "-o", "p.csv")),
    ("calibrate", "meas", ("calibrate", "{DEV}", "--robot", "staubli-tx60", "-o", "c.json")),
    ("predict", "cal", ("predict", "{DEV}", "joints.csv", "-o", "p.csv")),
    ("compensate", "targets", ("compensate", "cal.json", "{DEV}", "-o", "j.csv")),
    ("import-tracker", "tracker", ("import", "tracker", "{DEV}", "joints_for_tracker.csv", "-o", "m.csv")),
    ("import-smr", "smr", ("import", "smr", "{DEV}", "-o", "m.csv")),
    ("filter", "program", ("filter", "cal.json", "{DEV}", "--dialect", "rapid", "-o", "w.mod")),
    ("show", "robot", ("show", "{DEV}")),
    ("accuracy", "cal", ("accuracy", "{DEV}", "-o", "m.csv")),
]


def test_endless_device_inputs_are_refused_in_bounded_memory(ws):
    """``/dev/zero`` or ``/dev/urandom`` given as an input was read until the kernel killed the
    process (22 GB); every reader now stops at its size limit or the first NUL byte of a text file.
    Run in a child with its address space capped, so that a regression fails instead of exhausting
    the machine."""
    import json
    import subprocess
    import sys

    script = (
        "import resource, sys, json, contextlib, io\n"
        "resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))\n"
        "from kincal.cli import main\n"
        "out = []\n"
        "for argv in json.loads(sys.argv[1]):\n"
        "    err = io.StringIO()\n"
        "    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):\n"
        "        code = main(argv)\n"
        "    out.append([code, err.getvalue()])\n"
        "print(json.dumps(out))\n"
    )
    argvs = [[a.replace("{DEV}", dev) for a in argv] for _, _, argv in DEVICE_INPUTS
             for dev in ("/dev/zero", "/dev/urandom")]
    before = _snapshot(ws)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    run = subprocess.run([sys.executable, "-c", script, json.dumps(argvs)], cwd=ws, env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    for argv, (code, err) in zip(argvs, json.loads(run.stdout.strip().splitlines()[-1]), strict=True):
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 2 and len(lines) == 1 and "/dev/" in lines[0], (argv, code, err)
    assert _snapshot(ws) == before


def test_folder_filled_while_the_command_ran_is_not_replaced(tmp_path):
    """The report folder is checked when declared and again when published: files a user (or a
    second run) put there meanwhile were renamed away with the old folder and deleted."""
    from kincal.errors import KincalInputError
    from kincal.io.outputs import Outputs

    with pytest.raises(KincalInputError, match="appeared"):
        with Outputs() as out:
            stage = out.folder(tmp_path / "rep")
            (stage / "index.html").write_text("<html></html>")
            (tmp_path / "rep").mkdir()
            (tmp_path / "rep" / "mine.txt").write_text("mine\n")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["mine.txt", "rep"]


@pytest.mark.parametrize("argv", [("--cal", "cal.json", "--angle-unit", "rad"), ("--robot", "ur5e")],
                         ids=["degrees-as-radians", "wrong-robot"])
def test_iso9283_result_that_cannot_be_right_is_warned(ws, capsys, argv):
    """An ISO 9283 run evaluated with the wrong angle unit or robot gave AP_p of 0.7–2.8 m and a
    plain exit 0; it now carries a warning naming what to check (the good run has none)."""
    assert main(["iso9283", "evaluate", "iso.csv", *argv, "-o", "r.json"]) == 0
    err = capsys.readouterr().err
    assert "warning: before: AP_p up to" in err and "--robot" in err
    assert main(["iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "r.json"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_readme_tour_inputs_exist_or_are_made_earlier_in_the_tour():
    """Every file a README tour line reads is shipped in examples/ or written by an earlier line
    (the tour's filter line named a weld.mod that did not exist)."""
    import re
    import shlex

    readme = (EXAMPLES.parent / "README.md").read_text(encoding="utf-8")
    lines = [ln.split("  #")[0] for ln in readme.splitlines() if ln.startswith("kincal ")]
    assert len(lines) > 10
    made: set[str] = set()
    for line in lines:
        words = shlex.split(line)
        outputs = {w for k, w in zip(words, words[1:], strict=False) if k in ("-o", "--truth", "--residuals",
                                                                                "--report")}
        if "--validation" in words and "-o" in words:
            o = words[words.index("-o") + 1]
            outputs.add(re.sub(r"(\.[^.]+)$", r"-val\1", o))
        for w in words[2:]:
            if re.search(r"\.(csv|json|yaml|mod|src|script)$", w) and w not in outputs:
                assert w in made or (EXAMPLES.parent / w).is_file(), f"README tour: {line!r} reads {w}"
        made |= outputs


@pytest.mark.parametrize("writer", WRITERS, ids=lambda w: w[0])
def test_sigterm_at_publication_leaves_nothing(writer, bad_ws, capsys, monkeypatch):
    """Every writing command, terminated at the last moment (its outputs staged, about to land):
    exit 143 and no file added or changed."""
    import signal

    from kincal.io.outputs import Outputs

    cid, argv, _, ext = writer
    argv = [a.replace("{OUT}", f"fresh-out{ext}") for a in argv]
    if argv[0] == "filter":  # weld.mod is an ABB program: filter it with the ABB calibration
        argv = [("abb-cal.json" if a == "cal.json" else a) for a in argv]

    def terminated(self):
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(Outputs, "_publish", terminated)
    before = _snapshot(bad_ws)
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 143, f"{cid}: exit {code}: {err}"
    assert "Traceback" not in out + err
    assert _snapshot(bad_ws) == before


def test_rerun_keeps_a_users_file_in_the_report_folder(ws, capsys):
    """Issue 21: replacing a kincal-made report folder deleted a file the user had put there."""
    argv = ["calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c-user.json", "--report", "rep-user"]
    assert main(argv) == 0
    (ws / "rep-user" / "notes.txt").write_text("measured on the second shift\n")
    assert main(argv) == 0
    assert (ws / "rep-user" / "notes.txt").read_text() == "measured on the second shift\n"
    assert (ws / "rep-user" / "index.html").is_file()
    assert not [p for p in ws.iterdir() if p.name.startswith(".rep-user")]
