"""Plain, trustworthy CSV files: what kincal writes, what it accepts, what it says.

Every written CSV is read back with pandas' default options (an independent reader) and must
give the same numbers as kincal's reader, within the rounding rule the writer states.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from kincal.cli import main
from kincal.errors import KincalInputError
from kincal.io.measurements import (
    WRITE_PRECISION,
    format_value,
    read_joints,
    read_measurements,
    write_measurements,
    write_poses,
)
from kincal.io.tracker import import_tracker_export
from kincal.measurements import Measurements
from kincal.robots import load_robot
from tests.paths import EXAMPLES

PLAIN_DECIMAL = re.compile(r"-?(0|[1-9]\d*)(\.\d*[1-9])?")  # no exponent, no trailing zeros, no "+"

# Half a unit of the last kept decimal, in the file's unit, per quantity.
BOUND = {"length": 0.5e-9, "degree": 0.5e-9, "radian": 0.5e-12, "quaternion": 0.5e-12}


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def random_measurements(n=12, seed=4, names=True, joint_types=("R",) * 6) -> Measurements:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, len(joint_types)))
    q[:, [t == "P" for t in joint_types]] *= 200.0
    return Measurements(
        q=q,
        position=rng.uniform(-3000, 3000, (n, 3)),
        quaternion=Rotation.random(n, random_state=seed).as_quat()[:, [3, 0, 1, 2]],
        sigma_p=rng.uniform(0.005, 0.05, n),
        sigma_r=rng.uniform(1e-5, 1e-4, n),
        joint_types=joint_types,
        names=[f"P{i:02d}" for i in range(n)] if names else None,
    )


def read_plain(path: Path) -> pd.DataFrame:
    """pandas with default options, after checking the file is plain CSV."""
    lines = path.read_text(encoding="utf-8").splitlines()
    assert not any(line.lstrip().startswith("#") for line in lines), "comment line in output"
    assert all(line.strip() for line in lines), "blank line in output"
    frame = pd.read_csv(path)
    assert len(frame) == len(lines) - 1  # the header is the first line
    return frame


# --------------------------------------------------------------------------------------------
# number formatting
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value, quantity, text",
    [
        (99.69999999999999, "length", "99.7"),
        (0.1 + 0.2, "length", "0.3"),
        (-1e-17, "length", "0"),
        (1e-17, "quaternion", "0"),
        (-0.0, "degree", "0"),
        (2400.0, "length", "2400"),
        (-90.00000000000001, "degree", "-90"),
        (np.rad2deg(np.deg2rad(-75.2)), "degree", "-75.2"),
        (0.7071067811865476, "quaternion", "0.707106781187"),
        (1.23456789e-5, "radian", "0.000012345679"),
        (8.726646259971648e-05, "uncertainty", "0.0000872664625997"),
        (1e-15, "uncertainty", "0.000000000000001"),  # never rounded to zero
        (123456.0004999, "length", "123456.0004999"),
    ],
)
def test_format_value_examples(value, quantity, text):
    assert format_value(value, quantity) == text


def test_format_value_rejects_bad_input():
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError):
            format_value(bad, "length")
    with pytest.raises(ValueError):
        format_value(1.0, "volts")


@given(
    st.floats(min_value=-1e6, max_value=1e6, allow_nan=False),
    st.sampled_from(["length", "degree", "radian", "quaternion"]),
)
def test_format_value_is_plain_and_within_the_stated_rule(value, quantity):
    text = format_value(value, quantity)
    assert PLAIN_DECIMAL.fullmatch(text), text
    decimals = WRITE_PRECISION[quantity][1]
    assert len(text.partition(".")[2]) <= decimals
    assert abs(float(text) - value) <= BOUND[quantity] + 2 * np.spacing(abs(value))
    assert format_value(float(text), quantity) == text  # stable: writing what was read changes nothing


@given(st.floats(min_value=1e-300, max_value=1e6))
def test_uncertainties_keep_twelve_digits_and_stay_positive(value):
    text = format_value(value, "uncertainty")
    assert PLAIN_DECIMAL.fullmatch(text) and float(text) > 0
    assert float(text) == pytest.approx(value, rel=0.5e-11)


# --------------------------------------------------------------------------------------------
# written files are plain CSV that pandas reads with default options
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("angle_unit", ["deg", "rad"])
def test_measurements_csv_reads_the_same_with_pandas(tmp_path, angle_unit):
    types = ("R", "R", "P", "R", "R", "R")
    meas = random_measurements(joint_types=types)
    path = tmp_path / "meas.csv"
    columns = write_measurements(path, meas, angle_unit=angle_unit)
    frame = read_plain(path)
    expected = ["name", "q1", "q2", "q3", "q4", "q5", "q6", "x", "y", "z", "qw", "qx", "qy", "qz", "sigma_p",
                "sigma_r"]
    assert list(frame.columns) == expected
    assert frame["name"].tolist() == list(meas.names)
    assert columns.startswith("name, q1,q2,q4,q5,q6 " + angle_unit + ", q3 mm, x,y,z mm")

    back = read_measurements(path, joint_types=types, angle_unit=angle_unit)
    # Same numbers from both readers (both parse the same decimals to the nearest double).
    q_file = frame[[f"q{i}" for i in range(1, 7)]].to_numpy()
    revolute = np.array([t == "R" for t in types])
    to_internal = q_file.copy()
    if angle_unit == "deg":
        to_internal[:, revolute] = np.deg2rad(q_file[:, revolute])
    np.testing.assert_array_equal(back.q, to_internal)
    np.testing.assert_array_equal(back.position, frame[["x", "y", "z"]].to_numpy())
    np.testing.assert_array_equal(back.sigma_p, frame["sigma_p"].to_numpy())
    np.testing.assert_array_equal(back.sigma_r, frame["sigma_r"].to_numpy())
    quat = frame[["qw", "qx", "qy", "qz"]].to_numpy()
    np.testing.assert_allclose(back.quaternion, quat / np.linalg.norm(quat, axis=1, keepdims=True), atol=1e-16)
    assert back.names == meas.names and back.rows.tolist() == list(range(2, 2 + meas.n_poses))

    # And the numbers are the written ones within the stated rule.
    angle = "degree" if angle_unit == "deg" else "radian"
    original = meas.q.copy()
    if angle_unit == "deg":
        original[:, revolute] = np.rad2deg(original[:, revolute])
    assert np.abs(q_file[:, revolute] - original[:, revolute]).max() <= BOUND[angle] * 1.01
    assert np.abs(q_file[:, ~revolute] - original[:, ~revolute]).max() <= BOUND["length"] * 1.01
    assert np.abs(frame[["x", "y", "z"]].to_numpy() - meas.position).max() <= BOUND["length"] * 1.01
    assert np.abs(quat - meas.quaternion).max() <= BOUND["quaternion"] * 1.01
    np.testing.assert_allclose(frame["sigma_p"], meas.sigma_p, rtol=0.5e-11)


def test_poses_csv_is_clean_where_the_arithmetic_is_not(tmp_path):
    # Values as floating-point arithmetic delivers them: 1e-17 for zero, -0.0, 99.69999999999999.
    q = np.deg2rad(np.array([[0.0, -90.0, 90.0, 0.0, 45.0, 0.0], [25.5, -75.2, 102.3, 15.0, 38.7, -20.0]]))
    transforms = np.tile(np.eye(4), (2, 1, 1))
    transforms[0, :3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()  # has 6e-17 entries
    transforms[0, :3, 3] = [99.69999999999999, -1e-17, -0.0]
    transforms[1, :3, 3] = [0.1 + 0.2, 1045.0000000000002, -367.94380000000007]
    path = tmp_path / "poses.csv"
    columns = write_poses(path, q, transforms)
    assert path.read_text(encoding="utf-8").splitlines() == [
        "q1,q2,q3,q4,q5,q6,x,y,z,qw,qx,qy,qz",
        "0,-90,90,0,45,0,99.7,0,0,0.707106781187,0,0,0.707106781187",
        "25.5,-75.2,102.3,15,38.7,-20,0.3,1045,-367.9438,1,0,0,0",
    ]
    assert columns == "q1..q6 deg, x,y,z mm, qw,qx,qy,qz unit quaternion (scalar first)"
    frame = read_plain(path)
    np.testing.assert_array_equal(frame.loc[1, ["x", "y", "z"]].to_numpy(float), [0.3, 1045, -367.9438])


def test_fk_output_read_by_pandas_matches_the_model(tmp_path, capsys):
    robot = load_robot("ur5e")
    joints = write(tmp_path / "joints.csv", "q1,q2,q3,q4,q5,q6\n0,-90,90,0,45,0\n10,-80,100,-30,60,90\n"
                   "-45.5,-120.25,70,15,-30,180\n")
    out = tmp_path / "poses.csv"
    assert main(["fk", "ur5e", str(joints), "-o", str(out)]) == 0
    summary = " ".join(capsys.readouterr().out.split())
    assert "q1..q6 deg, x,y,z mm, qw,qx,qy,qz unit quaternion (scalar first)" in summary
    assert "world frame" in summary
    frame = read_plain(out)
    q_deg = frame[[f"q{i}" for i in range(1, 7)]].to_numpy()
    np.testing.assert_array_equal(q_deg, [[0, -90, 90, 0, 45, 0], [10, -80, 100, -30, 60, 90],
                                          [-45.5, -120.25, 70, 15, -30, 180]])
    T = robot.model.fk(np.deg2rad(q_deg))
    assert np.abs(frame[["x", "y", "z"]].to_numpy() - T[:, :3, 3]).max() <= 0.5e-9 * 1.01
    rot = Rotation.from_quat(frame[["qx", "qy", "qz", "qw"]].to_numpy()).as_matrix()
    np.testing.assert_allclose(rot, T[:, :3, :3], atol=2e-12)


def test_names_that_need_quoting_survive_both_readers(tmp_path):
    names = ["P 1", "a,b", 'say "hi"', "#7", "", "x;y", "tab\there", "Ø-ü 12"]
    meas = random_measurements(len(names), names=False)
    meas = Measurements(q=meas.q, position=meas.position, names=names)
    path = tmp_path / "named.csv"
    write_measurements(path, meas)
    assert read_measurements(path).names == tuple(names)
    frame = pd.read_csv(path, keep_default_na=False)  # "" must stay "", not NaN
    assert frame["name"].tolist() == names
    assert len(frame) == len(names)


def test_old_files_with_comment_lines_are_still_read(tmp_path):
    # As kincal wrote them before: two comment lines, 15 significant digits.
    old = write(tmp_path / "old.csv",
                "# kincal measurements: q1..q2 in degrees; x,y,z target position in mm (measurement frame)\n"
                "# qw,qx,qy,qz: target orientation, unit quaternion, scalar first\n"
                "q1,q2,x,y,z,qw,qx,qy,qz\n"
                "99.6999999999999,-1.00000000000000e-17,2875.31,-11.02,1534.77,1,0,0,0\n")
    meas = read_measurements(old)
    assert meas.rows.tolist() == [4] and meas.names is None
    np.testing.assert_allclose(np.rad2deg(meas.q), [[99.6999999999999, 0]], rtol=1e-15, atol=1e-15)


# --------------------------------------------------------------------------------------------
# Measurements.names
# --------------------------------------------------------------------------------------------


def test_names_are_carried_and_validated():
    meas = random_measurements(4)
    sub = meas.subset([2, 0])
    assert sub.names == ("P02", "P00")
    assert meas.subset(np.array([False, True, False, True])).names == ("P01", "P03")
    assert meas.label(1) == "line 2 (P01)"
    assert random_measurements(2, names=False).label(0) == "line 1"
    base = dict(q=meas.q, position=meas.position)
    for bad in (["a"] * 3, "abcd", [1, 2, 3, 4], ["a", "b\nc", "d", "e"]):
        with pytest.raises(ValueError):
            Measurements(**base, names=bad)


# --------------------------------------------------------------------------------------------
# input delimiters
# --------------------------------------------------------------------------------------------


EXPECTED_Q = np.deg2rad([[10.5, -20, 30], [0, 45.25, -90]])
EXPECTED_P = [[2500.5, -10, 300], [2400, 0.125, -1234.5]]


@pytest.mark.parametrize(
    "text",
    [
        "q1,q2,q3,x,y,z\n10.5,-20,30,2500.5,-10,300\n0,45.25,-90,2400,0.125,-1234.5\n",
        "q1;q2;q3;x;y;z\n10,5;-20;30;2500,5;-10;300\n0;45,25;-90;2400;0,125;-1234,5\n",
        "q1\tq2\tq3\tx\ty\tz\n10.5\t-20\t30\t2500.5\t-10\t300\n0\t45.25\t-90\t2400\t0.125\t-1234.5\n",
        # Aligned columns: runs of spaces, tabs mixed in, indentation, trailing spaces.
        "  q1     q2   q3       x       y        z\n"
        "  10.5  -20   30  2500.5     -10      300   \n"
        "   0\t45.25  -90\t 2400   0.125  -1234.5\n",
        # Whitespace-delimited with decimal commas, and a comment line above the header.
        "# exported by the cell controller\nq1 q2 q3 x y z\n10,5 -20 30 2500,5 -10 300\n0 45,25 -90 2400 0,125 -1234,5\n",
        # Aligned with tabs: a doubled tab in the header is alignment, not an empty column.
        "q1\t\tq2\tq3\tx\t\ty\tz\n10.5\t\t-20\t30\t2500.5\t-10\t300\n0\t\t45.25\t-90\t2400\t0.125\t-1234.5\n",
        # Tabs in the header, rows aligned with spaces.
        "q1\tq2\tq3\tx\ty\tz\n10.5  -20 30  2500.5 -10 300\n0 45.25\t-90 2400 0.125 -1234.5\n",
    ],
    ids=["comma", "semicolon", "tab", "aligned-spaces", "spaces-decimal-comma", "aligned-tabs", "tab-header"],
)
def test_delimiters_give_the_same_measurements(tmp_path, text):
    meas = read_measurements(write(tmp_path / "m.csv", text))
    np.testing.assert_allclose(meas.q, EXPECTED_Q, rtol=1e-15)
    np.testing.assert_array_equal(meas.position, EXPECTED_P)
    q, _ = read_joints(tmp_path / "m.csv", n_joints=3)
    np.testing.assert_array_equal(q, meas.q)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    values=st.lists(st.lists(st.floats(-1e5, 1e5, allow_nan=False), min_size=4, max_size=4), min_size=1,
                    max_size=6),
    padding=st.lists(st.sampled_from([" ", "  ", "\t", " \t", "   "]), min_size=5, max_size=5),
)
def test_all_delimiters_parse_identically(tmp_path, values, padding):
    header = ["q1", "x", "y", "z"]
    cells = [[repr(v) for v in row] for row in values]
    texts = {
        ",": [",".join(header)] + [",".join(row) for row in cells],
        ";": [";".join(header)] + [";".join(c.replace(".", ",") for c in row) for row in cells],
        "\t": ["\t".join(header)] + ["\t".join(row) for row in cells],
        "space": [padding[0].join(header)] + [padding[(i % 4) + 1].join(row) + padding[0]
                                             for i, row in enumerate(cells)],
    }
    results = []
    for lines in texts.values():
        path = write(tmp_path / f"m{len(results)}.csv", "\n".join(lines) + "\n")
        results.append(read_measurements(path, angle_unit="rad"))
    for meas in results:
        np.testing.assert_array_equal(meas.q, results[0].q)
        np.testing.assert_array_equal(meas.position, results[0].position)
    np.testing.assert_array_equal(results[0].position, np.array(values)[:, 1:])


def test_tab_separated_empty_cell_is_a_missing_value_not_a_shift(tmp_path):
    # Spreadsheet TSV: two tabs are an empty cell, so the values must not slide left.
    path = write(tmp_path / "m.tsv", "q1\tx\ty\tz\n1\t5\t2\t3\n1\t\t2\t3\n")
    with pytest.raises(KincalInputError) as exc_info:
        read_measurements(path)
    assert (exc_info.value.row, exc_info.value.column) == (3, "x") and "value is missing" in str(exc_info.value)


def test_whitespace_file_with_quoted_names(tmp_path):
    path = write(tmp_path / "m.txt", 'name q1 x y z\n"Point 1" 10 1 2 3\nP2 20 4 5 6\n')
    meas = read_measurements(path)
    assert meas.names == ("Point 1", "P2")
    np.testing.assert_array_equal(meas.position, [[1, 2, 3], [4, 5, 6]])


def test_tab_separated_tracker_export_with_spaces_in_names(tmp_path):
    tracker = write(tmp_path / "t.tsv", "Point Name\tX [m]\tY [m]\tZ [m]\nP1\t2,5\t0,1\t-0,25\nREF 1\t0\t0\t0\n")
    joints = write(tmp_path / "j.txt", "Point   q1    q2\nP1      10    20\n")
    result = import_tracker_export(tracker, joints)
    np.testing.assert_allclose(result.measurements.position, [[2500, 100, -250]])
    assert [str(p) for p in result.points_without_pose] == ["REF 1 (line 3)"]


@pytest.mark.parametrize(
    "text, row, column, fragments",
    [
        # Header separated by spaces, data by commas.
        ("q1 q2 q3 x y z\n1,2,3,4,5,6\n", 2, "q2", ["separated by spaces, this line by commas"]),
        # Header by commas, data by semicolons.
        ("q1,q2,x,y,z\n1,2,3,4,5\n1;2;3;4;5\n", 3, "q2", ["separated by commas, this line by semicolons"]),
        # A header mixing commas and spaces: some names end up in one column.
        ("q1,q2 q3,x,y,z\n1,2,3,4,5,6\n", 2, None, ["split at commas", "'q2 q3' as one column name"]),
        ("q1 q2 q3 x y z,note\n1,2\n", 1, "q1", ["missing required joint columns", "split at commas",
                                                  "'q1 q2 q3 x y z' as one column name"]),
        ("Q1 Q2,X;Y;Z\n1;2;3\n", 1, "q1", ["split at semicolons", "'Q1 Q2,X'"]),
        # A delimiter kincal does not know.
        ("q1|q2|x|y|z\n1|2|3|4|5\n", 1, "q1", ["single column 'q1|q2|x|y|z'"]),
    ],
)
def test_wrong_delimiter_messages_name_what_was_detected(tmp_path, text, row, column, fragments):
    path = write(tmp_path / "m.csv", text)
    with pytest.raises(KincalInputError) as exc_info:
        read_measurements(path)
    err = exc_info.value
    message = str(err)
    assert (err.file, err.row, err.column) == (str(path), row, column)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, message
    assert "commas, semicolons, tabs or spaces" in err.hint


def test_wrong_delimiter_via_cli_exits_2_without_output(tmp_path, capsys):
    joints = write(tmp_path / "j.csv", "q1 q2 q3 q4 q5 q6\n1,2,3,4,5,6\n")
    out = tmp_path / "poses.csv"
    assert main(["fk", "staubli-tx60", str(joints), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "this line by commas" in err and "line 2" in err
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# angle units at the joint inputs of fk and predict
# --------------------------------------------------------------------------------------------


def radian_joint_file(path: Path, q: np.ndarray) -> Path:
    return write(path, "q1,q2,q3,q4,q5,q6\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in q) + "\n")


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    from kincal.sim.simulate import simulate_sets

    d = tmp_path_factory.mktemp("cal")
    robot = load_robot("staubli-tx60")
    (meas,), _ = simulate_sets(robot, [30], 5)
    write_measurements(d / "meas.csv", meas)
    assert main(["calibrate", str(d / "meas.csv"), "--robot", "staubli-tx60", "--method", "zrm",
                 "-o", str(d / "cal.json")]) == 0
    return d / "cal.json"


@pytest.mark.parametrize("command", ["fk", "predict"])
def test_radian_joint_files_are_refused_then_accepted_with_angle_unit(tmp_path, capsys, command, calibration):
    rng = np.random.default_rng(8)
    q = rng.uniform(-2.0, 2.0, (8, 6))
    rad_file = radian_joint_file(tmp_path / "rad.csv", q)
    deg_file = radian_joint_file(tmp_path / "deg.csv", np.rad2deg(q))
    model_arg = "staubli-tx60" if command == "fk" else str(calibration)
    out = tmp_path / "out.csv"

    assert main([command, model_arg, str(rad_file), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "values look like radians" in err and "--angle-unit rad" in err and "line 1" in err
    assert not out.exists()

    assert main([command, model_arg, str(rad_file), "-o", str(out), "--angle-unit", "rad"]) == 0
    assert "q1..q6 rad" in " ".join(capsys.readouterr().out.split())
    from_rad = read_plain(out)
    np.testing.assert_allclose(from_rad[[f"q{i}" for i in range(1, 7)]], q, atol=0.5e-12)

    out_deg = tmp_path / "out_deg.csv"
    assert main([command, model_arg, str(deg_file), "-o", str(out_deg)]) == 0
    from_deg = read_plain(out_deg)
    # The same poses whatever unit the joints came in.
    np.testing.assert_allclose(from_rad[["x", "y", "z"]], from_deg[["x", "y", "z"]], atol=2e-9)
    np.testing.assert_allclose(from_rad[["qw", "qx", "qy", "qz"]], from_deg[["qw", "qx", "qy", "qz"]], atol=2e-12)
    back = read_measurements(out, angle_unit="rad")
    np.testing.assert_allclose(back.q, q, atol=0.5e-12)


# --------------------------------------------------------------------------------------------
# import tracker: what could not be matched is reported
# --------------------------------------------------------------------------------------------


def test_import_tracker_reports_unmatched_rows_and_keeps_names(tmp_path, capsys):
    tracker = write(tmp_path / "tracker.csv",
                    "Point,X [mm],Y [mm],Z [mm]\nREF1,0,0,0\nP01,2400,10,-300\nP02,2500,20,-310\n"
                    "P03,2450,15,-305\n,1,1,1\nREF2,5,5,5\n")
    joints = write(tmp_path / "joints.csv",
                   "Point,q1,q2,q3,q4,q5,q6\nP03,1,2,3,4,5,6\nP01,7,8,9,10,11,12\nP09,1,1,1,1,1,1\n"
                   ",2,2,2,2,2,2\n")
    out = tmp_path / "meas.csv"
    assert main(["import", "tracker", str(tracker), str(joints), "-o", str(out)]) == 0
    captured = capsys.readouterr()
    err = " ".join(captured.err.split())
    assert (f"{tracker}: 4 tracker points without a pose in the joint file, not imported: "
            "REF1 (line 2), P02 (line 4), (no name) (line 6), REF2 (line 7)") in err
    assert f"{joints}: 2 joint rows without a tracker point, not imported: P09 (line 4), (no name) (line 5)" in err
    out_text = " ".join(captured.out.split())
    assert "wrote 2 position-only poses" in out_text and "joined by name" in out_text
    assert "x,y,z mm" in out_text and "tracker frame" in out_text

    frame = read_plain(out)
    assert frame["name"].tolist() == ["P03", "P01"]
    np.testing.assert_array_equal(frame[["x", "y", "z"]], [[2450, 15, -305], [2400, 10, -300]])
    meas = read_measurements(out)
    assert meas.names == ("P03", "P01")


def test_import_tracker_example_reports_the_reference_point(tmp_path, capsys):
    out = tmp_path / "meas.csv"
    tracker = EXAMPLES / "tracker_export.csv"
    assert main(["import", "tracker", str(tracker), str(EXAMPLES / "joints_for_tracker.csv"), "-o", str(out)]) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert "1 tracker point without a pose in the joint file, not imported: REF1 (line 2)" in err
    assert "joint row" not in err
    frame = read_plain(out)
    assert frame["name"].tolist() == [f"P0{i}" for i in range(1, 8)]
    np.testing.assert_allclose(frame.loc[0, ["x", "y", "z", "sigma_p"]].to_numpy(float),
                               [2390.797, 304.8613, -367.9438, 0.0099])


def test_import_tracker_nothing_matches_is_an_error(tmp_path, capsys):
    tracker = write(tmp_path / "tracker.csv", "Point,X,Y,Z\nA1,1,2,3\nA2,4,5,6\n")
    joints = write(tmp_path / "joints.csv", "Point,q1\n1,10\n2,20\n")
    out = tmp_path / "meas.csv"
    assert main(["import", "tracker", str(tracker), str(joints), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "no point name of" in err and "'A1', 'A2'" in err and "'1', '2'" in err
    assert not out.exists()


def test_import_tracker_by_row_order_names_from_either_file(tmp_path):
    tracker = write(tmp_path / "t.csv", "X,Y,Z\n1,2,3\n4,5,6\n")
    joints = write(tmp_path / "j.csv", "Name,q1\nA,10\nB,20\n")
    result = import_tracker_export(tracker, joints)
    assert result.joined_by == "row order" and result.measurements.names == ("A", "B")
    assert result.warnings() == []
    no_names = import_tracker_export(tracker, write(tmp_path / "j2.csv", "q1\n10\n20\n"))
    assert no_names.measurements.names is None


def test_every_cli_measurement_output_is_plain(tmp_path, capsys):
    out = tmp_path / "sim.csv"
    assert main(["simulate", "--robot", "staubli-tx60", "--poses", "10", "--validation", "4", "-o", str(out)]) == 0
    summary = " ".join(capsys.readouterr().out.split())
    assert ("q1..q6 deg, x,y,z mm, qw,qx,qy,qz unit quaternion (scalar first), sigma_p mm, sigma_r rad; "
            "target poses in the tracker frame") in summary
    for path, n in ((out, 10), (tmp_path / "sim-val.csv", 4)):
        frame = read_plain(path)
        assert list(frame.columns) == ["q1", "q2", "q3", "q4", "q5", "q6", "x", "y", "z", "qw", "qx", "qy", "qz",
                                       "sigma_p", "sigma_r"]
        meas = read_measurements(path)
        np.testing.assert_array_equal(meas.position, frame[["x", "y", "z"]].to_numpy())
        np.testing.assert_array_equal(meas.q, np.deg2rad(frame.iloc[:, :6].to_numpy()))
        assert meas.n_poses == n and meas.rows.tolist() == list(range(2, n + 2))

    smr = tmp_path / "smr.csv"
    assert main(["import", "smr", str(EXAMPLES / "three_smr.csv"), "-o", str(smr)]) == 0
    assert "q1..q6 deg, x,y,z mm, qw,qx,qy,qz unit quaternion" in " ".join(capsys.readouterr().out.split())
    frame = read_plain(smr)
    quat = frame[["qw", "qx", "qy", "qz"]].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)
    assert np.all(quat[:, 0] >= 0)


def test_calibrate_outlier_warning_names_the_point(tmp_path, capsys):
    from kincal.sim.simulate import simulate_sets

    (meas,), _ = simulate_sets(load_robot("staubli-tx60"), [30], 6)
    position = meas.position.copy()
    position[7] += [4.0, -3.0, 2.0]  # a gross error on one pose
    named = Measurements(q=meas.q, position=position, quaternion=meas.quaternion, sigma_p=meas.sigma_p,
                         sigma_r=meas.sigma_r, names=[f"P{i + 1:02d}" for i in range(30)])
    path = tmp_path / "meas.csv"
    write_measurements(path, named)
    assert main(["calibrate", str(path), "--robot", "staubli-tx60", "--method", "zrm", "--loss", "huber",
                 "-o", str(tmp_path / "cal.json")]) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert f"outlier poses at lines 9 (P08) of {path}" in err


def test_three_smr_names_are_kept(tmp_path):
    from kincal.io.smr import read_three_smr

    path = write(tmp_path / "smr.csv", "name;q1;p1x;p1y;p1z;p2x;p2y;p2z;p3x;p3y;p3z\n"
                 "S1;10;0;0;0;100;0;0;30;80;0\nS2;20;0;0;0;0;100;0;-80;10;0\n")
    meas = read_three_smr(path)
    assert meas.names == ("S1", "S2")
    out = tmp_path / "meas.csv"
    write_measurements(out, meas)
    frame = read_plain(out)
    assert frame["name"].tolist() == ["S1", "S2"]
    # Second pose: x axis along +Y of the tracker, z along +Z → quaternion of 90° about z.
    np.testing.assert_array_equal(frame.loc[1, ["qw", "qx", "qy", "qz"]].to_numpy(float),
                                  [0.707106781187, 0, 0, 0.707106781187])
