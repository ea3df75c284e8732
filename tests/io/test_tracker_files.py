"""Tests of kincal.io.tracker and kincal.io.smr: tracker exports joined with joint files, workbooks, three-SMR frames."""

from __future__ import annotations

import sys
import zipfile

import numpy as np
import pytest

from kincal.errors import KincalInputError
from kincal.io.measurements import (
    read_measurements,
)
from kincal.io.smr import read_three_smr
from kincal.io.tracker import read_tracker_export
from tests.io.test_measurements import HEADER, ROWS6, assert_input_error, assert_valid, csv_text, radian_rows, write
from tests.paths import EXAMPLES

# --------------------------------------------------------------------------
# tracker export importer
# --------------------------------------------------------------------------


def test_tracker_export_example():
    meas = read_tracker_export(EXAMPLES / "tracker_export.csv", EXAMPLES / "joints_for_tracker.csv", n_joints=6)
    assert_valid(meas)
    assert meas.n_poses == 7 and meas.full_pose
    # REF1 (line 2) has no pose in the joint file and is ignored.
    assert meas.rows.tolist() == [3, 4, 5, 6, 7, 8, 9]
    assert meas.source == str(EXAMPLES / "tracker_export.csv")
    np.testing.assert_allclose(meas.position[0], [2390.7970, 304.8613, -367.9438])
    np.testing.assert_allclose(meas.sigma_p[0], 0.0198 / 2)
    np.testing.assert_allclose(np.rad2deg(meas.q[1]), [25.5, -75.2, 102.3, 15.0, 38.7, -20.0])
    np.testing.assert_allclose(meas.quaternion[0], [0.3826506, 0.0120932, 0.9238004, -0.0050092], atol=1e-6)
    # The robot stands about 2.5 m from the tracker.
    assert np.all(np.abs(np.linalg.norm(meas.position, axis=1) - 2500) < 400)


def test_tracker_export_units_case_and_row_order(tmp_path):
    tracker = write(
        tmp_path / "t.csv",
        "point name;x [M];Y(m);z [in];u95 [m]\nA;2,5;0,1;10;0,00004\nB;2,4;-0,1;-10;0,00004\n",
    )
    joints = write(tmp_path / "j.csv", "q1,q2\n10,20\n30,40\n")  # no names: joined by row order
    meas = read_tracker_export(tracker, joints)
    np.testing.assert_allclose(meas.position, [[2500, 100, 254], [2400, -100, -254]])
    np.testing.assert_allclose(meas.sigma_p, [0.02, 0.02])
    np.testing.assert_allclose(np.rad2deg(meas.q), [[10, 20], [30, 40]])
    assert not meas.full_pose


def test_tracker_export_rejects_huge_values_before_unit_conversion(tmp_path):
    tracker = write(tmp_path / "t.csv", "X [m],Y [m],Z [m]\n1e306,0,0\n")
    joints = write(tmp_path / "j.csv", "q1\n10\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    assert_input_error(exc_info, tracker, 2, "X [m]", "out of range")



def test_tracker_export_joins_by_name_in_joint_file_order(tmp_path):
    tracker = write(tmp_path / "t.csv", "Name,X,Y,Z\nREF,0,0,0\nP2,2,2,2\nP1,1,1,1\n")
    joints = write(tmp_path / "j.csv", "ID,q1\nP1,10\nP2,20\n")
    meas = read_tracker_export(tracker, joints)
    np.testing.assert_allclose(meas.position, [[1, 1, 1], [2, 2, 2]])
    assert meas.rows.tolist() == [4, 3]


def test_tracker_export_errors(tmp_path):
    joints = write(tmp_path / "j.csv", "Point,q1\nP1,10\nP2,20\n")

    # A joint row without a tracker point is left out, named in a warning.
    tracker = write(tmp_path / "t1.csv", "Point,X [mm],Y [mm],Z [mm]\nP1,1,2,3\n")
    with pytest.warns(UserWarning, match=r"1 joint row without a tracker point.*P2 \(line 3\)"):
        meas = read_tracker_export(tracker, joints)
    assert meas.names == ("P1",) and meas.rows.tolist() == [2]

    # No name in common: an error naming both files and some names of each.
    tracker = write(tmp_path / "t0.csv", "Point,X,Y,Z\nA1,1,2,3\nA2,1,2,3\nA3,1,2,3\nA4,1,2,3\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    text = str(exc_info.value)
    assert "\n" not in text and exc_info.value.hint
    for fragment in (str(joints), str(tracker), "'P1', 'P2'", "'A1', 'A2', 'A3', … (4 names)"):
        assert fragment in text
    joints_twice = write(tmp_path / "j2.csv", "Point,q1\nP1,10\nP1,20\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints_twice)
    assert_input_error(exc_info, joints_twice, 3, "Point", "'P1' appears twice (also on line 2)")

    tracker = write(tmp_path / "t2.csv", "Point,X,Y,Z\nP1,1,2,3\nP2,1,2,3\nP1,1,2,4\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    assert_input_error(exc_info, tracker, 4, "Point", "'P1' appears 2 times (lines 2, 4)")

    tracker = write(tmp_path / "t6.csv", "Point,X [mm],Y,Z,X [m]\nP1,1,2,3,4\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    assert_input_error(exc_info, tracker, 1, "X [m]", "duplicates column 'X [mm]'")

    tracker = write(tmp_path / "t3.csv", "Point,X [ft],Y,Z\nP1,1,2,3\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    assert_input_error(exc_info, tracker, 1, "X [ft]", "unknown length unit 'ft'")

    tracker = write(tmp_path / "t4.csv", "Point,X,Y,Z,U(95) [mm]\nP1,1,2,3,0.01\nP2,1,2,oops,0.01\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    assert_input_error(exc_info, tracker, 3, "Z", "'oops' is not a number")

    tracker = write(tmp_path / "t5.csv", "Point,X,Y,Z,Q0,Q1,Q2,Q3\nP1,1,2,3,1,0,0,0\nP2,1,2,3,0.5,0.5,0.5,0.4\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    assert_input_error(exc_info, tracker, 3, "Q0..Q3", "unit quaternion, scalar first")


def test_tracker_export_row_count_mismatch_names_both_files(tmp_path):
    tracker = write(tmp_path / "t.csv", "X,Y,Z\n1,2,3\n4,5,6\n7,8,9\n")
    joints = write(tmp_path / "j.csv", "q1\n1\n2\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    text = str(exc_info.value)
    assert str(tracker) in text and str(joints) in text and "3 data rows" in text and "has 2" in text


def test_tracker_export_radians_in_joint_file(tmp_path):
    tracker = write(tmp_path / "t.csv", csv_text(["X", "Y", "Z"], [r[6:] for r in ROWS6]))
    joints = write(tmp_path / "j.csv", csv_text(HEADER[:6], [r[:6] for r in radian_rows(6)]))
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    assert_input_error(exc_info, joints, 1, "q6", "values look like radians")


def test_tracker_export_xlsx(tmp_path):
    openpyxl = pytest.importorskip("openpyxl")
    workbook = openpyxl.Workbook()
    sheet = workbook.active
    sheet.append(["Point", "X [m]", "Y [m]", "Z [m]"])
    sheet.append([])  # blank rows are skipped but keep the row numbering
    sheet.append(["P1", 2.5, 0.25, -0.3])
    sheet.append(["P2", 2.4, 0.2, "bad"])
    tracker = tmp_path / "tracker.xlsx"
    workbook.save(tracker)
    joints = write(tmp_path / "j.csv", "Point,q1\nP1,10\n")
    meas = read_tracker_export(tracker, joints)
    np.testing.assert_allclose(meas.position, [[2500, 250, -300]])
    assert meas.rows.tolist() == [3]
    joints = write(tmp_path / "j2.csv", "Point,q1\nP1,10\nP2,20\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(tracker, joints)
    assert_input_error(exc_info, tracker, 4, "Z [m]", "'bad' is not a number")


def test_xlsx_without_openpyxl(tmp_path, monkeypatch):
    path = tmp_path / "tracker.xlsx"
    path.write_bytes(b"PK\x03\x04 not really a workbook")
    monkeypatch.setitem(sys.modules, "openpyxl", None)  # makes the import fail
    with pytest.raises(KincalInputError) as exc_info:
        read_tracker_export(path, EXAMPLES / "joints_for_tracker.csv")
    assert "pip install openpyxl" in str(exc_info.value)


def test_damaged_xlsx(tmp_path):
    openpyxl = pytest.importorskip("openpyxl")
    path = tmp_path / "tracker.xlsx"
    path.write_bytes(b"PK\x03\x04 not really a workbook")
    with pytest.raises(KincalInputError, match="cannot read the file as an .xlsx workbook"):
        read_tracker_export(path, EXAMPLES / "joints_for_tracker.csv")
    # A workbook whose sheet XML is damaged (found only while reading the rows).
    workbook = openpyxl.Workbook()
    workbook.active.append(["Point", "X", "Y", "Z"])
    workbook.save(tmp_path / "good.xlsx")
    with zipfile.ZipFile(tmp_path / "good.xlsx") as src, zipfile.ZipFile(path, "w") as dst:
        for item in src.infolist():
            content = src.read(item)
            dst.writestr(item, content[: len(content) // 2] if item.filename.endswith("sheet1.xml") else content)
    with pytest.raises(KincalInputError, match="cannot read the file as an .xlsx workbook") as exc_info:
        read_measurements(path)
    assert exc_info.value.file == str(path)


# --------------------------------------------------------------------------
# three-SMR importer
# --------------------------------------------------------------------------


def smr_file(tmp_path, points):
    header = ["q1", "q2"] + [f"p{i}{a}" for i in (1, 2, 3) for a in "xyz"]
    rows = [[10 * k, -5 * k] + list(np.ravel(p)) for k, p in enumerate(points)]
    return write(tmp_path / "smr.csv", csv_text(header, rows))


def test_three_smr_example_is_orthonormal():
    meas = read_three_smr(EXAMPLES / "three_smr.csv", n_joints=6)
    assert_valid(meas)
    assert meas.n_poses == 6 and meas.full_pose
    rot = meas.rotation
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0)
    np.testing.assert_allclose(meas.position[0], [2390.7948, 304.8266, -367.9461])
    # x axis points from p1 to p2 (second pose of the file).
    p1 = np.array([2595.0572, 293.1937, -254.4013])
    p2 = np.array([2553.4874, 256.2262, -360.7288])
    np.testing.assert_allclose(rot[1][:, 0], (p2 - p1) / np.linalg.norm(p2 - p1), atol=1e-12)


def test_three_smr_hand_constructed_frames(tmp_path):
    origin = np.array([2500.0, 100.0, -300.0])
    points = [
        [origin, origin + [100, 0, 0], origin + [30, 80, 0]],  # aligned with the tracker frame
        [origin, origin + [0, 100, 0], origin + [-80, 10, 0]],  # rotated 90° about z
        [origin, origin + [0, 0, -120], origin + [0, 50, -20]],  # x down, z = x × y-ish
    ]
    meas = read_three_smr(smr_file(tmp_path, points))
    np.testing.assert_allclose(meas.position, [origin] * 3)
    np.testing.assert_allclose(meas.rotation[0], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(meas.quaternion[1], [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-15)
    # x = -Z; z ∝ (0,0,-120) × (0,50,-20) = (6000, 0, 0) → +X; y = z × x = +Y.
    np.testing.assert_allclose(meas.rotation[2], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(np.rad2deg(meas.q[:, 0]), [0, 10, 20])


@pytest.mark.parametrize(
    "bad",
    [
        [[0, 0, 0], [100, 0, 0], [200, 3, 0]],  # nearly on a line
        [[0, 0, 0], [100, 0, 0], [50, 2, 0]],  # p3 almost between p1 and p2
        [[0, 0, 0], [0, 0, 0], [0, 100, 0]],  # two reflectors coincide
    ],
)
def test_three_smr_rejects_collinear_points(tmp_path, bad):
    good = [[0, 0, 0], [100, 0, 0], [0, 100, 0]]
    path = smr_file(tmp_path, [good, good, bad])
    with pytest.raises(KincalInputError) as exc_info:
        read_three_smr(path)
    assert_input_error(exc_info, path, 4, None, "collinear", "at least 5°")


def test_three_smr_missing_column(tmp_path):
    path = write(tmp_path / "smr.csv", "q1,p1x,p1y,p1z,p2x,p2y,p2z,p3x,p3y\n" + "1," * 8 + "1\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_three_smr(path)
    assert_input_error(exc_info, path, 1, "p3z", "missing required column p3z")


def test_import_readers_take_joint_columns_by_joint_name(tmp_path):
    """The three-SMR file and the tracker export's joint file with ``q_<joint name>`` columns (given the robot's
    names) read the same poses as with ``q1 … q6``; a name the robot lacks is one line naming the column."""
    from kincal.io.columns import robot_joint_names
    from kincal.io.tracker import import_tracker_export
    from kincal.robots import load_robot

    names = robot_joint_names(load_robot("ur5e"))
    renamed = {f"q{k + 1}": f"q_{n}" for k, n in enumerate(names.names)}

    def rename(src, dst, **extra):
        lines = (EXAMPLES / src).read_text().splitlines()
        i = next(k for k, ln in enumerate(lines) if not ln.startswith("#"))
        lines[i] = ",".join(renamed.get(h, h) for h in lines[i].split(",") + list(extra))
        lines[i + 1:] = [ln + "".join("," + v for v in extra.values()) for ln in lines[i + 1:]]
        (tmp_path / dst).write_text("\n".join(lines) + "\n")
        return tmp_path / dst

    ref = read_three_smr(EXAMPLES / "three_smr.csv", n_joints=6)
    got = read_three_smr(rename("three_smr.csv", "smr.csv"), n_joints=6, joint_names=names)
    assert np.array_equal(got.q, ref.q) and np.array_equal(got.position, ref.position)
    ref = import_tracker_export(EXAMPLES / "tracker_export.csv", EXAMPLES / "joints_for_tracker.csv").measurements
    got = import_tracker_export(EXAMPLES / "tracker_export.csv", rename("joints_for_tracker.csv", "joints.csv"),
                                joint_names=names).measurements
    assert np.array_equal(got.q, ref.q) and np.array_equal(got.position, ref.position)
    with pytest.raises(KincalInputError, match="column 'q_wrist_9_joint' names no joint") as e:
        read_three_smr(rename("three_smr.csv", "bad.csv", q_wrist_9_joint="0"), joint_names=names)
    assert e.value.column == "q_wrist_9_joint"
