"""Output faults × every command that writes; report folders and companion outputs.

Part of the adversarial catalogue (tests/system/adversarial/: see _common.py for the Case type)."""

from __future__ import annotations

import pytest

from tests.system.adversarial._common import (
    ISO_CUBE,
    Case,
    _run_case,
)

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
    ("import-bag", ("import", "bag", "run", "--joints", "/joint_states", "--measurements", "bag-meas.csv",
                    "--robot", "ur5e-bag.urdf", "-o", "{OUT}"), "bag-meas.csv", ".csv"),
    ("filter-cal", ("filter", "cal.json", "weld.mod", "-o", "{OUT}"), "cal.json", ".mod"),
    ("calibrate-residuals", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c.json", "--residuals",
                             "{OUT}"), "meas.csv", ".csv"),
    ("iso9283-plan", ("iso9283", "plan", "staubli-tx60", "--cube", ISO_CUBE, "-o", "{OUT}"), None, ".csv"),
    ("iso9283-evaluate", ("iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "{OUT}"), "iso.csv", ".json"),
    ("iso9283-evaluate-cal", ("iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "{OUT}"), "cal.json",
     ".json"),
    ("iso9283-evaluate-certificate", ("iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "r.json",
                                      "--certificate", "{OUT}"), "iso.csv", ".pdf"),
    ("simulate-iso9283", ("simulate", "--robot", "staubli-tx60", "--iso9283", "--region", f"cube:{ISO_CUBE}", "-o",
                          "{OUT}"), None, ".csv"),
    # session 7: the ISO 9283 multi-directional and path tests
    ("iso9283-plan-multidirectional", ("iso9283", "plan", "staubli-tx60", "--cube", ISO_CUBE, "--multidirectional",
                                       "--cycles", "2", "-o", "{OUT}"), None, ".csv"),
    ("iso9283-plan-path", ("iso9283", "plan", "staubli-tx60", "--cube", ISO_CUBE, "--path", "line", "-o", "{OUT}"),
     None, ".csv"),
    ("simulate-iso9283-path", ("simulate", "--robot", "staubli-tx60", "--iso9283", "--region", f"cube:{ISO_CUBE}",
                               "--path", "line", "--cycles", "2", "-o", "{OUT}"), None, ".csv"),
    ("iso9283-evaluate-path", ("iso9283", "evaluate-path", "path-stream.csv", "--plan", "path.csv", "--cal",
                               "cal.json", "-o", "{OUT}"), "path-stream.csv", ".json"),
    ("iso9283-evaluate-path-plan", ("iso9283", "evaluate-path", "path-stream.csv", "--plan", "path.csv", "--cal",
                                    "cal.json", "-o", "{OUT}"), "path.csv", ".json"),
    # session 6: instruments, priors, program dialects
    ("simulate-instrument", ("simulate", "--robot", "staubli-tx60", "--instrument", "pivot-distance", "--poses",
                             "30", "-o", "{OUT}"), None, ".csv"),
    ("calibrate-prior", ("calibrate", "meas.csv", "--prior", "cal.json", "-o", "{OUT}"), "cal.json", ".json"),
    ("plan-prior", ("plan", "cal.json", "--prior", "cal.json", "--poses", "8", "--candidates", "300", "-o", "{OUT}"),
     "cal.json", ".csv"),
    ("calibrate-transmission", ("calibrate", "meas.csv", "--robot", "staubli-tx60", "--transmission", "-o", "{OUT}"),
     "meas.csv", ".json"),
    ("simulate-transmission", ("simulate", "--robot", "ur5e", "--poses", "5", "--transmission", "-o", "{OUT}"), None,
     ".csv"),
    ("predict-transmission", ("predict", "cal-tr.json", "joints.csv", "-o", "{OUT}"), "cal-tr.json", ".csv"),
    ("compensate-transmission", ("compensate", "cal-tr.json", "joints.csv", "-o", "{OUT}"), "cal-tr.json", ".csv"),
    # session 7: the 3D view
    ("view", ("view", "cal.json", "-o", "{OUT}"), "cal.json", ".html"),
    ("view-measurements", ("view", "meas.csv", "--robot", "staubli-tx60", "-o", "{OUT}"), "meas.csv", ".html"),
    # session 8: tool data (with the cell's world), path certificates
    ("export-tooldata", ("export", "cal.json", "--format", "tooldata", "--dialect", "val3", "-o", "{OUT}"),
     "cal.json", ".dtx"),
    ("iso9283-evaluate-path-certificate", ("iso9283", "evaluate-path", "path-stream.csv", "--plan", "path.csv",
                                           "--cal", "cal.json", "-o", "r.json", "--certificate", "{OUT}"),
     "path-stream.csv", ".pdf"),
]

#: Writers of kinematic trees (session 8): run in the workspace of the bad files, which holds the small tree
#: URDF and its files (the output is checked before any fit).
TREE_WRITERS = [
    ("calibrate-tree", ("calibrate", "tree-left.csv", "--robot", "tree.urdf", "--frame-of", "tree-left.csv=l1", "-o",
                        "{OUT}"), "tree-left.csv", ".json"),
    ("calibrate-tree-residuals", ("calibrate", "tree-left.csv", "--robot", "tree.urdf", "--frame-of",
                                  "tree-left.csv=l1", "-o", "t.json", "--residuals", "{OUT}"), "tree-left.csv", ".csv"),
    ("calibrate-sensor-frame", ("calibrate", "tree-cam.csv", "--robot", "tree.urdf", "--frame-of", "tree-cam.csv=r1",
                                "--sensor-frame", "tree-cam.csv=l1", "-o", "{OUT}"), "tree-cam.csv", ".json"),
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
    # Issue 21: a name longer than the folder takes, a loop of symbolic links (made by the test).
    ("long-name", "n" * 300 + "{EXT}", "File name too long"),
    ("symlink-loop", "loop1", "loop of symbolic links"),
]


def _writer_cases(writers=WRITERS):
    cases = []
    for cid, argv, inp, ext in writers:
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


def _output_case(case, ws, capsys):
    if case.id.endswith(":symlink-loop"):
        (ws / "loop1").symlink_to("loop2")
        (ws / "loop2").symlink_to("loop1")
    _run_case(case, ws, capsys)


@pytest.mark.parametrize("case", _writer_cases(), ids=lambda c: c.id)
def test_output_faults(case, ws, capsys):
    _output_case(case, ws, capsys)


@pytest.mark.parametrize("case", _writer_cases(TREE_WRITERS), ids=lambda c: c.id)
def test_tree_output_faults(case, bad_ws, capsys):
    _output_case(case, bad_ws, capsys)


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
    Case("iso9283-evaluate:certificate-is-output",
         ("iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "r.pdf", "--certificate", "r.pdf"), 2, "r.pdf"),
    Case("iso9283-evaluate:output-is-report",
         ("iso9283", "evaluate", "iso.csv", "--cal", "cal.json", "-o", "rep", "--report", "rep"), 2, "rep"),
    Case("simulate:val-sibling-is-input", ("simulate", "--robot", "robot.yaml", "--poses", "5", "--validation",
                                           "3", "-o", "robot.yaml"), 2, "robot.yaml"),
]


@pytest.mark.parametrize("case", REPORT_FAULTS, ids=lambda c: c.id)
def test_report_and_companion_faults(case, ws, capsys):
    _run_case(case, ws, capsys)
