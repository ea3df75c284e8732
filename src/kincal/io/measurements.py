"""Pose measurements of a serial robot: data container, readers and writers.

A calibration data set is a list of robot poses.  For each pose the joint
values are known from the controller and an external instrument (usually a
laser tracker) measures the target mounted on the flange: its position, and
for 6-DoF probes or three-SMR adapters also its orientation.

Units and frames
----------------
Inside kincal, revolute joint values are in radians, prismatic joint values
and all lengths in millimetres.  Degrees appear only at the file edge: the
``q`` columns of every file format are in degrees for revolute joints (mm for
prismatic joints) unless ``angle_unit="rad"`` is passed.  Target positions and
orientations are expressed in the measurement frame, i.e. the frame of the
instrument (tracker frame).  Orientations are unit quaternions, scalar first
``(qw, qx, qy, qz)``, of the rotation that maps target-frame coordinates to
measurement-frame coordinates.

The native CSV format
---------------------
One header line, then one pose per line::

    name,q1,q2,q3,q4,q5,q6,x,y,z,qw,qx,qy,qz,sigma_p,sigma_r
    P01,0,-90,90,0,45,0,2875.31,-11.02,1534.77,0.7071068,0,0.7071068,0,0.02,0.0001

============  ========================================================
column        meaning
============  ========================================================
name          optional point name (text), e.g. the tracker's point id
q1 … qN       joint values, degrees (revolute) or mm (prismatic)
x, y, z       measured target position, mm, measurement frame
qw qx qy qz   optional target orientation, unit quaternion, scalar first
sigma_p       optional standard uncertainty of the position, mm
sigma_r       optional standard uncertainty of the orientation, rad
============  ========================================================

Column names are case-insensitive and other columns are ignored.  Joint
columns are numbered from q1 without gaps; ``q0`` or ``q01`` is rejected
rather than silently ignored.  The delimiter is taken from the header line:
comma or semicolon if the header has any (the more frequent one), else tab
(unless only white space splits every row like the header), else runs of
spaces and tabs (whitespace-aligned exports).  With a
semicolon, tab or whitespace delimiter a decimal comma (``1234,5``) is
accepted as well.  Lines starting with ``#`` (comments, as older kincal
versions wrote them) and blank lines are skipped; lines whose fields are
all empty (as spreadsheet programs write them) count as blank, and trailing
empty fields are ignored.  Files whose name ends in ``.xlsx`` or ``.xlsm``
are read from the first worksheet of the workbook (needs the optional
package ``openpyxl``); there, blank rows are skipped, the first non-blank
row is the header, and line numbers in messages are spreadsheet row
numbers.

The writers produce plain CSV: the header is the first line, there are no
comment lines, the delimiter is a comma and numbers are plain decimals
(no exponent, no ``-0``) rounded per quantity, see :func:`write_measurements`.

Every problem with a file raises :class:`~kincal.errors.KincalInputError`
naming the file, the line and the column, with a hint on how to fix it.
"""

from __future__ import annotations

import contextlib
import csv
import gc
import io
import operator
import os
import re
import warnings
from dataclasses import dataclass
from types import MappingProxyType
from typing import NamedTuple, Sequence

import numpy as np

from kincal.errors import KincalInputError
from kincal.fileio import MAX_TABLE_BYTES, atomic_write_bytes, read_input
from kincal.kinematics.transforms import matrix_to_quat, quat_to_matrix
from kincal.measurements.container import Measurements, _joint_type_tuple

__all__ = [
    "Measurements",
    "PointRef",
    "TrackerImport",
    "WRITE_PRECISION",
    "format_value",
    "import_tracker_export",
    "joint_table_columns",
    "matrix_to_quat",
    "quat_to_matrix",
    "read_joints",
    "read_measurements",
    "read_targets",
    "read_three_smr",
    "read_tracker_export",
    "Targets",
    "write_joints",
    "write_table",
    "write_measurements",
    "write_poses",
]

#: Largest accepted deviation of a quaternion's norm from 1.
QUATERNION_NORM_TOLERANCE = 1e-3
#: Smallest accepted interior angle (degrees) of a three-SMR triangle.
SMR_MIN_ANGLE_DEG = 5.0

# Radians-in-a-degree-column detection, see _check_not_radians.
_RADIANS_MAX_ABS = 6.3
_RADIANS_MIN_POSES = 5
_RADIANS_MIN_RANGE = 0.5

# No joint value, length or uncertainty in robot calibration comes near this;
# the bound keeps unit conversions and geometry free of overflow.
_MAX_ABS_VALUE = 1e9

_ANGLE_UNITS = ("deg", "rad")

#: Rounding of numbers in the CSV files kincal writes, per quantity, in the
#: file's unit: ``("decimals", d)`` keeps d decimals, ``("digits", d)`` d
#: significant digits (so an uncertainty is never rounded to zero).
WRITE_PRECISION = MappingProxyType(
    {
        "length": ("decimals", 9),  # mm
        "degree": ("decimals", 9),  # 1e-9 degree = 1.7e-11 rad
        "radian": ("decimals", 12),
        "quaternion": ("decimals", 12),  # rotation error below 2e-12 rad
        "uncertainty": ("digits", 12),
    }
)
_LENGTH_UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "inch": 25.4}

# " " stands for runs of spaces and tabs (whitespace-aligned exports); None for spreadsheet cells.
_DELIMITER_NAMES = {",": "comma", ";": "semicolon", "\t": "tab", " ": "space", None: "cell"}
_DELIMITERS_TEXT = "commas, semicolons, tabs or spaces"
_HEADER_HINT = "the first line that is not a comment must be the header; put '#' in front of any lines above it"

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
_DECIMAL_COMMA_NUMBER = re.compile(r"[+-]?\d+,\d*(?:[eE][+-]?\d+)?", re.ASCII)
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.ASCII | re.IGNORECASE)
_JOINT_COLUMN = re.compile(r"q(\d+)", re.ASCII)
# Column keys the readers use; only these must not be repeated.
_SIMPLE_KEYS = re.compile(r"q\d+|[xyz]|q[wxyz]|sigma_[pr]|p[123][xyz]|name", re.ASCII)
_TRACKER_KEYS = frozenset({"x", "y", "z", "u(95)", "u95", "q0", "q1", "q2", "q3"})
_UNIT_SUFFIX = re.compile(r"(.*?)\s*[\[(]\s*([^\[\]()]*?)\s*[\])]\s*")


# --------------------------------------------------------------------------
# Public readers and writers
# --------------------------------------------------------------------------


@contextlib.contextmanager
def _gc_paused():
    """Python's cyclic garbage collector off inside the block (and back on after, if it was on).

    Splitting a million lines makes a million lists and tuples that form no cycles; with the
    collector on, its repeated passes over them took half of the reading time. Also a decorator:
    the public readers keep it off until the records are turned into arrays and dropped.
    """
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()


@_gc_paused()
def read_measurements(
    path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
) -> Measurements:
    """Read a measurement file in the native kincal CSV format.

    See the module documentation for the format.  Required columns are
    ``q1 … qN`` and ``x, y, z``; ``qw, qx, qy, qz`` (all four or none),
    ``sigma_p``, ``sigma_r`` and ``name`` are optional.

    Parameters
    ----------
    path : str or path-like
        CSV file (or ``.xlsx`` workbook).
    n_joints : int, optional
        Number of joints of the robot.  If given, the file must have exactly
        the columns ``q1 … q{n_joints}``; otherwise the number is inferred from
        the contiguous columns ``q1 … qK``.
    joint_types : sequence of {'R', 'P'}, optional
        Joint types; also fixes `n_joints`.  Default: all revolute.
    angle_unit : {'deg', 'rad'}, default 'deg'
        Unit of the revolute ``q`` columns.  With ``'deg'`` the values are
        converted to radians, and a file whose values look like radians is
        rejected (see Notes).

    Returns
    -------
    Measurements
        Joint values in rad (revolute) / mm (prismatic), positions in mm,
        unit quaternions; ``rows`` are the file's line numbers, ``names``
        the ``name`` column (None without one).

    Raises
    ------
    KincalInputError
        If the file is missing, empty or malformed, a required column is
        missing, the joint count does not match `n_joints`, a value is not a
        finite number (or its magnitude is 1e9 or more), a quaternion's norm differs from 1 by more than 1e-3,
        an uncertainty is not positive, or degree columns look like radians.
    ValueError
        If `n_joints`, `joint_types` or `angle_unit` are invalid (a
        programming error, not a data error).

    Notes
    -----
    Radians check: with ``angle_unit='deg'``, the file is rejected when it
    has at least 5 poses, every revolute joint value lies within ±6.3 (so
    all poses fit into ±2π) and at least one revolute column spans more
    than 0.5.  Real calibration poses in degrees practically never stay
    within ±6.3°, while radian values always do.
    """
    return _measurements_from_table(_read_table(path), n_joints, joint_types, angle_unit)


def _measurements_from_table(table: _Table, n_joints, joint_types, angle_unit: str) -> Measurements:
    """:func:`read_measurements` on a table already read (callers that need its other columns too)."""
    n_joints, joint_types = _resolve_joint_types(n_joints, joint_types)
    _check_angle_unit(angle_unit)
    columns = _simple_columns(table)
    joint_cols = _joint_columns(table, columns, n_joints, joint_types)
    joint_types = joint_types or ("R",) * len(joint_cols)
    position_cols = _required_columns(table, columns, ("x", "y", "z"))
    quat_cols = _optional_column_group(table, columns, ("qw", "qx", "qy", "qz"), "quaternion")
    sigma_p_col = columns.get("sigma_p")
    sigma_r_col = columns.get("sigma_r")
    if sigma_r_col is not None and quat_cols is None:
        raise KincalInputError(
            "column sigma_r (orientation uncertainty) is given but the orientation columns qw, qx, qy, qz are not",
            file=table.file,
            row=table.header_line,
            column=sigma_r_col.name,
            hint="add the quaternion columns or remove sigma_r",
        )
    _require_data_rows(table)
    records = table.records
    q, position, quat, sigma_p, sigma_r = _parse_groups(
        table,
        records,
        joint_cols,
        position_cols,
        quat_cols,
        None if sigma_p_col is None else [sigma_p_col],
        None if sigma_r_col is None else [sigma_r_col],
    )
    q = _joint_values_to_internal(table, q, joint_cols, joint_types, angle_unit)
    if quat is not None:
        quat = _unit_quaternions(table, records, quat, quat_cols)
    if sigma_p is not None:
        sigma_p = _positive(table, records, sigma_p[:, 0], sigma_p_col)
    if sigma_r is not None:
        sigma_r = _positive(table, records, sigma_r[:, 0], sigma_r_col)
    name_col = columns.get("name")
    return Measurements(
        q=q,
        position=position,
        quaternion=quat,
        sigma_p=sigma_p,
        sigma_r=sigma_r,
        rows=[line for line, _ in records],
        source=table.file,
        joint_types=joint_types,
        names=None if name_col is None else [fields[name_col.index] for _, fields in records],
    )


@_gc_paused()
def read_joints(
    path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
) -> tuple[np.ndarray, np.ndarray]:
    """Read a file of joint values (``q1 … qN`` columns, others ignored).

    Used for forward kinematics and prediction.  The file format, the joint
    column rules and the validation are those of :func:`read_measurements`.

    Parameters
    ----------
    path : str or path-like
        CSV file (or ``.xlsx`` workbook).
    n_joints : int, optional
        Required number of joints; inferred from the file if omitted.
    joint_types : sequence of {'R', 'P'}, optional
        Joint types; also fixes `n_joints`.  Default: all revolute.
    angle_unit : {'deg', 'rad'}, default 'deg'
        Unit of the revolute ``q`` columns.

    Returns
    -------
    q : numpy.ndarray, shape (N, n)
        Joint values, rad (revolute) / mm (prismatic).
    rows : numpy.ndarray of int, shape (N,)
        Line number of each pose in the file.

    Raises
    ------
    KincalInputError
        On any problem with the file or its values.
    ValueError
        If `n_joints`, `joint_types` or `angle_unit` are invalid.
    """
    n_joints, joint_types = _resolve_joint_types(n_joints, joint_types)
    _check_angle_unit(angle_unit)
    table = _read_table(path)
    joint_cols = _joint_columns(table, _simple_columns(table), n_joints, joint_types)
    joint_types = joint_types or ("R",) * len(joint_cols)
    _require_data_rows(table)
    (q,) = _parse_groups(table, table.records, joint_cols)
    q = _joint_values_to_internal(table, q, joint_cols, joint_types, angle_unit)
    return q, np.array([line for line, _ in table.records], dtype=np.int64)


class Targets(NamedTuple):
    """Targets read by :func:`read_targets` (positions mm, unit quaternions, joints rad / mm)."""

    position: np.ndarray | None  # (N, 3) mm, None for a joints-only file
    quaternion: np.ndarray | None  # (N, 4) scalar first, None without orientation columns
    q: np.ndarray | None  # (N, n) rad / mm, None without joint columns
    rows: np.ndarray  # (N,) line numbers
    source: str


@_gc_paused()
def read_targets(
    path: str | os.PathLike,
    n_joints: int,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
) -> Targets:
    """Read a file of targets: ``x, y, z`` (mm), optionally ``qw, qx, qy, qz`` and ``q1 … qN``.

    A file with only ``q1 … qN`` is a joint program (joints in, joints out). With positions,
    the joint columns are optional (the program's own joints, which pick the configuration).
    Validation as in :func:`read_measurements`.

    Parameters
    ----------
    path : str or path-like
        CSV file (or ``.xlsx`` workbook).
    n_joints : int
        Number of joints of the robot; joint columns, when present, must be ``q1 … q{n_joints}``.
    joint_types : sequence of {'R', 'P'}, optional
        Joint types. Default: all revolute.
    angle_unit : {'deg', 'rad'}, default 'deg'
        Unit of the revolute ``q`` columns.

    Raises
    ------
    KincalInputError
        Missing ``x, y, z`` and joint columns, an incomplete quaternion, wrong joint count, a
        value that is not a finite number, a quaternion that is not of unit norm.
    """
    n_joints, joint_types = _resolve_joint_types(n_joints, joint_types)
    _check_angle_unit(angle_unit)
    table = _read_table(path)
    columns = _simple_columns(table)
    has_joints = any(_JOINT_COLUMN.fullmatch(k) for k in columns)
    has_position = any(k in columns for k in ("x", "y", "z"))
    quat_cols = _optional_column_group(table, columns, ("qw", "qx", "qy", "qz"), "quaternion")
    if quat_cols is not None and not has_position:
        raise KincalInputError(
            "orientation columns qw, qx, qy, qz are given without the position columns x, y, z",
            file=table.file,
            row=table.header_line,
            column="x",
            hint="add x, y, z (mm) or remove the orientation columns",
        )
    if not has_joints and not has_position:
        raise KincalInputError(
            "a targets file needs the position columns x, y, z (mm) or the joint columns q1, q2, ...",
            file=table.file,
            row=table.header_line,
            column="x",
            hint=_HEADER_HINT,
        )
    joint_cols = _joint_columns(table, columns, n_joints) if has_joints else None
    position_cols = _required_columns(table, columns, ("x", "y", "z")) if has_position else None
    _require_data_rows(table)
    records = table.records
    q, position, quat = _parse_groups(table, records, joint_cols, position_cols, quat_cols)
    if q is not None:
        q = _joint_values_to_internal(table, q, joint_cols, joint_types or ("R",) * n_joints, angle_unit)
    if quat is not None:
        quat = _unit_quaternions(table, records, quat, quat_cols)
    return Targets(position=position, quaternion=quat, q=q,
                   rows=np.array([line for line, _ in records], dtype=np.int64), source=table.file)


def write_table(path: str | os.PathLike, columns: Sequence[tuple[str, np.ndarray, str | None]]) -> None:
    """Write a plain CSV (atomically) of named columns, with the rounding rules of the other writers.

    ``columns`` are ``(name, values, quantity)``: ``values`` of length N, ``quantity`` one of
    :data:`WRITE_PRECISION`'s keys (numbers, see :func:`format_value`) or None (text cells).
    Header first, no comment lines.
    """
    if not columns:
        raise ValueError("no columns to write")
    n_rows = len(columns[0][1])
    spec = []
    for name, values, quantity in columns:
        if len(values) != n_rows:
            raise ValueError(f"column {name!r} has {len(values)} values, expected {n_rows}")
        spec.append(([name], [str(v) for v in values] if quantity is None else np.asarray(values, float), quantity))
    _write_file(path, _csv_chunks(spec, n_rows))


def write_measurements(path: str | os.PathLike, meas: Measurements, angle_unit: str = "deg",
                       leading_columns: Sequence[tuple[str, Sequence[str]]] = ()) -> str:
    """Write measurements in the native CSV format (atomically).

    The file is plain CSV that spreadsheets and ``pandas.read_csv`` open
    with default options: the header is the first line, no comment lines,
    comma delimiter.  Columns, in this order: ``name`` (if `meas` has
    names), ``q1 … qN``, ``x, y, z``, then ``qw, qx, qy, qz``, ``sigma_p``
    and ``sigma_r`` where present.  Numbers are plain decimals without
    exponent or ``-0``, rounded per quantity (:data:`WRITE_PRECISION`):

    * lengths (x, y, z, prismatic q) to 1e-9 mm,
    * revolute q to 1e-9 degree (1e-12 rad with ``angle_unit='rad'``),
    * quaternion components to 1e-12,
    * uncertainties to 12 significant digits (never rounded to zero),

    then written as the shortest decimal that reads back as the same
    double, so ``99.69999999999999`` is written ``99.7`` and ``-1e-17`` as
    ``0``.  :func:`read_measurements` therefore returns every value within
    half a unit of the last kept decimal (plus float rounding).

    Parameters
    ----------
    path : str or path-like
        Destination CSV file.
    meas : Measurements
        Data to write; revolute joints are converted to `angle_unit`.
    angle_unit : {'deg', 'rad'}, default 'deg'
        Unit of the revolute ``q`` columns in the file.  A file written with
        ``'rad'`` must be read with ``angle_unit='rad'``.
    leading_columns : sequence of (name, texts), optional
        Text columns written first, one text per pose (e.g. ISO 9283's
        ``pose_id`` and ``cycle``); the readers ignore them.

    Returns
    -------
    str
        One line describing the columns and their units, for the summary a
        command prints (the file itself carries no comments).

    Raises
    ------
    KincalInputError
        If the file cannot be written (e.g. the directory does not exist).
    ValueError
        If `angle_unit` is invalid.
    """
    _check_angle_unit(angle_unit)
    columns = _leading(leading_columns, meas.n_poses)
    if meas.names is not None:
        columns.append((["name"], list(meas.names), None))
    columns += _joint_csv_columns(meas.q, meas.joint_types, angle_unit)
    columns.append((["x", "y", "z"], meas.position, "length"))
    if meas.quaternion is not None:
        columns.append((["qw", "qx", "qy", "qz"], meas.quaternion, "quaternion"))
    if meas.sigma_p is not None:
        columns.append((["sigma_p"], meas.sigma_p[:, None], "uncertainty"))
    if meas.sigma_r is not None:
        columns.append((["sigma_r"], meas.sigma_r[:, None], "uncertainty"))
    return _write_csv(path, columns, meas.n_poses, _joint_unit_text(meas.joint_types, angle_unit))


def write_poses(
    path: str | os.PathLike,
    q: np.ndarray,
    transforms: np.ndarray,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
    leading_columns: Sequence[tuple[str, Sequence[str]]] = (),
    extra: dict[str, np.ndarray] | None = None,
) -> str:
    """Write joint values with the corresponding poses, e.g. from forward
    kinematics (atomically).

    The file has the columns ``q1 … qN`` (revolute in `angle_unit`,
    prismatic in mm), ``x, y, z`` (mm) and ``qw, qx, qy, qz`` (unit
    quaternion, scalar first, ``qw >= 0``), so it can be read back with
    :func:`read_measurements`.  It is plain CSV with the rounding rules of
    :func:`write_measurements`.

    Parameters
    ----------
    path : str or path-like
        Destination CSV file.
    q : array_like, shape (N, n)
        Joint values, rad (revolute) / mm (prismatic).
    transforms : array_like, shape (N, 4, 4)
        Homogeneous transforms of the poses, translation in mm.
    joint_types : sequence of {'R', 'P'}, optional
        Joint types.  Default: all revolute.
    angle_unit : {'deg', 'rad'}, default 'deg'
        Unit of the revolute ``q`` columns in the file.
    leading_columns : sequence of (name, texts), optional
        Text columns written first, one text per row (see :func:`write_measurements`).
    extra : dict of str to array_like (N,), optional
        Further columns after the pose (e.g. predicted ``sigma_pos_mm``; the name carries the
        unit), written to 12 significant digits.

    Returns
    -------
    str
        One line describing the columns and their units (the frame of the
        poses is the caller's to state).

    Raises
    ------
    KincalInputError
        If the file cannot be written (e.g. the directory does not exist).
    ValueError
        If the shapes of `q` and `transforms` do not match, or the joint
        types or `angle_unit` are invalid.
    """
    _check_angle_unit(angle_unit)
    q = np.asarray(q, dtype=float)
    transforms = np.asarray(transforms, dtype=float)
    if q.ndim != 2:
        raise ValueError(f"q must be a 2-D array (poses × joints), got shape {q.shape}")
    if transforms.shape != (q.shape[0], 4, 4):
        raise ValueError(f"transforms must have shape ({q.shape[0]}, 4, 4), got {transforms.shape}")
    joint_types = _joint_type_tuple(joint_types, q.shape[1])
    columns = _leading(leading_columns, q.shape[0]) + _joint_csv_columns(q, joint_types, angle_unit)
    columns.append((["x", "y", "z"], transforms[:, :3, 3], "length"))
    columns.append((["qw", "qx", "qy", "qz"], matrix_to_quat(transforms[:, :3, :3]), "quaternion"))
    return _write_csv(path, columns + _extra_columns(extra, q.shape[0]), q.shape[0],
                      _joint_unit_text(joint_types, angle_unit))


class PointRef(NamedTuple):
    """A data row of an input file, by point name and line."""

    name: str  # "" if the row has no name
    file: str
    line: int

    def __str__(self) -> str:
        return f"{self.name or '(no name)'} (line {self.line})"


@dataclass(frozen=True)
class TrackerImport:
    """Result of :func:`import_tracker_export`: the joined poses and what was left over.

    Attributes
    ----------
    measurements : Measurements
        The matched poses, see :func:`import_tracker_export`.
    joined_by : {'name', 'row order'}
        How tracker points and joint rows were paired.
    points_without_pose : tuple of PointRef
        Tracker points that no joint row names (e.g. reference points), in
        tracker-file order.
    poses_without_point : tuple of PointRef
        Joint rows whose name has no tracker point (or that have no name),
        in joint-file order; these poses are not in `measurements`.
    """

    measurements: Measurements
    joined_by: str
    points_without_pose: tuple[PointRef, ...] = ()
    poses_without_point: tuple[PointRef, ...] = ()

    def warnings(self) -> list[str]:
        """One line per kind of unmatched row, naming every one of them."""
        lines = []
        for refs, what in (
            (self.points_without_pose, "tracker point{s} without a pose in the joint file, not imported"),
            (self.poses_without_point, "joint row{s} without a tracker point, not imported"),
        ):
            if refs:
                text = what.format(s="s" if len(refs) > 1 else "")
                lines.append(f"{refs[0].file}: {len(refs)} {text}: {', '.join(map(str, refs))}")
        return lines


def write_joints(
    path: str | os.PathLike,
    q: np.ndarray,
    joint_types: Sequence[str] | None = None,
    extra: dict[str, np.ndarray] | None = None,
    angle_unit: str = "deg",
) -> str:
    """Write joint values ``q1 … qN`` (revolute in `angle_unit`, prismatic in mm), optionally followed by
    named columns (atomically); plain CSV, readable by :func:`read_joints` (which ignores the extra
    columns). Used for planned pose sets and accuracy maps.

    Parameters
    ----------
    path : str or path-like
        Destination CSV file.
    q : array_like, shape (N, n)
        Joint values, rad (revolute) / mm (prismatic).
    joint_types : sequence of {'R', 'P'}, optional
        Joint types.  Default: all revolute.
    extra : dict of str to array_like (N,), optional
        Further columns, written to 12 significant digits (the names should carry their unit, e.g.
        ``sigma_pos_mm``).
    angle_unit : {'deg', 'rad'}, default 'deg'

    Returns
    -------
    str
        One line describing the columns and their units.
    """
    _check_angle_unit(angle_unit)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2:
        raise ValueError(f"q must be a 2-D array (poses × joints), got shape {q.shape}")
    joint_types = _joint_type_tuple(joint_types, q.shape[1])
    columns = _joint_csv_columns(q, joint_types, angle_unit) + _extra_columns(extra, len(q))
    return _write_csv(path, columns, len(q), _joint_unit_text(joint_types, angle_unit))


def _extra_columns(extra: dict | None, n_rows: int) -> list:
    """Writer columns for named extra values (one per row), 12 significant digits."""
    out = []
    for name, values in (extra or {}).items():
        values = np.asarray(values, dtype=float)
        if values.shape != (n_rows,):
            raise ValueError(f"column {name!r} must have one value per row ({n_rows}), got shape {values.shape}")
        out.append(([name], values[:, None], "uncertainty"))
    return out


@_gc_paused()
def read_tracker_export(
    tracker_path: str | os.PathLike,
    joints_path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
) -> Measurements:
    """Read a laser-tracker point export together with the robot's joint file.

    The poses are :func:`import_tracker_export`'s ``measurements``; joint
    rows without a tracker point are left out with a :class:`UserWarning`
    naming them (use :func:`import_tracker_export` for the lists).
    Parameters, return value and errors are those of
    :func:`import_tracker_export`.
    """
    result = import_tracker_export(tracker_path, joints_path, n_joints, joint_types, angle_unit)
    if result.poses_without_point:
        warnings.warn(result.warnings()[-1], UserWarning, stacklevel=2)
    return result.measurements


def import_tracker_export(
    tracker_path: str | os.PathLike,
    joints_path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
) -> TrackerImport:
    """Join a laser-tracker point export with the robot's joint file.

    Tracker file (CSV or ``.xlsx``, first sheet): one measured point per
    row.  Column names are matched case-insensitively, ignoring spaces and
    underscores, with an optional unit in brackets:

    ===================  ====================================================
    column               meaning
    ===================  ====================================================
    Point / Name / ID    optional point name, used to join with the joint file
                         (also ``Point Name``, ``Point ID``)
    X, Y, Z              target position in the tracker frame (required)
    U(95) or U95         optional expanded uncertainty (k = 2) of the position;
                         ``sigma_p = U / 2``
    Q0, Q1, Q2, Q3       optional orientation (6-DoF probe), unit quaternion,
                         scalar first (all four or none)
    ===================  ====================================================

    Length units are given in brackets or parentheses after the name, e.g.
    ``X [mm]``, ``X [m]``, ``X (in)``; supported are mm, cm, m and in.
    Without a unit, mm is assumed.  Other columns are ignored.

    Joint file (CSV or ``.xlsx``): columns ``q1 … qN`` (degrees for
    revolute, mm for prismatic joints), optionally a point-name column
    (``Point`` / ``Name`` / ``ID``), one pose per row.

    Joining: if both files have a point-name column, every pose of the joint
    file is matched to the tracker point of the same name (exact match after
    stripping spaces).  Tracker points without a pose (e.g. reference
    points) and joint rows without a tracker point are left out and listed
    in the result; it is an error if no pose matches at all.  Otherwise the
    files are joined by row order and must have the same number of data
    rows.

    Parameters
    ----------
    tracker_path : str or path-like
        Tracker export.
    joints_path : str or path-like
        Joint values of the measured poses.
    n_joints : int, optional
        Required number of joints; inferred from the joint file if omitted.
    joint_types : sequence of {'R', 'P'}, optional
        Joint types; also fixes `n_joints`.  Default: all revolute.
    angle_unit : {'deg', 'rad'}, default 'deg'
        Unit of the revolute ``q`` columns of the joint file.

    Returns
    -------
    TrackerImport
        ``measurements``: the matched poses in the order of the joint file,
        positions in mm in the tracker frame; ``source`` is the tracker file,
        ``rows`` its line numbers and ``names`` the point names (None when
        neither file names its rows).  Plus the unmatched rows of each file.

    Raises
    ------
    KincalInputError
        On any problem with either file, a point name that is repeated (in
        the joint file, or in the tracker file for a point a pose uses), no
        matching point name at all, or unequal row counts when joining by
        order.
    ValueError
        If `n_joints`, `joint_types` or `angle_unit` are invalid.

    Examples
    --------
    >>> result = import_tracker_export("examples/tracker_export.csv",
    ...                                "examples/joints_for_tracker.csv")  # doctest: +SKIP
    >>> result.points_without_pose  # doctest: +SKIP
    (PointRef(name='REF1', file='examples/tracker_export.csv', line=2),)
    """
    n_joints, joint_types = _resolve_joint_types(n_joints, joint_types)
    _check_angle_unit(angle_unit)

    tracker = _read_table(tracker_path)
    tracker_cols = _tracker_columns(tracker)
    position_cols = _required_columns(tracker, tracker_cols, ("x", "y", "z"))
    quat_cols = _optional_column_group(tracker, tracker_cols, ("q0", "q1", "q2", "q3"), "quaternion")
    uncertainty_col = tracker_cols.get("u(95)") or tracker_cols.get("u95")
    tracker_name = _name_column(tracker)

    joints = _read_table(joints_path)
    joint_cols = _joint_columns(joints, _simple_columns(joints), n_joints)
    joint_types = joint_types or ("R",) * len(joint_cols)
    joints_name = _name_column(joints)

    _require_data_rows(tracker)
    _require_data_rows(joints)
    points_without_pose = poses_without_point = ()
    if tracker_name is not None and joints_name is not None:
        pairs, points_without_pose, poses_without_point = _join_by_name(tracker, tracker_name, joints, joints_name)
        joined_by = "name"
    elif len(tracker.records) != len(joints.records):
        raise KincalInputError(
            f"{tracker.file} has {len(tracker.records)} data rows but {joints.file} has "
            f"{len(joints.records)}; without a point-name column in both files they are joined by row order",
            hint="add a 'Point' column with the point names to both files, "
            "or list the same poses in the same order in both",
        )
    else:
        pairs = list(zip(tracker.records, joints.records))
        joined_by = "row order"
    tracker_records = [t for t, _ in pairs]
    joint_records = [j for _, j in pairs]

    (q,) = _parse_groups(joints, joint_records, joint_cols)
    q = _joint_values_to_internal(joints, q, joint_cols, joint_types, angle_unit)
    position, quat, uncertainty = _parse_groups(
        tracker,
        tracker_records,
        position_cols,
        quat_cols,
        None if uncertainty_col is None else [uncertainty_col],
    )
    position = position * np.array([c.factor for c in position_cols])
    if quat is not None:
        quat = _unit_quaternions(tracker, tracker_records, quat, quat_cols)
    sigma_p = None
    if uncertainty is not None:
        sigma_p = _positive(tracker, tracker_records, uncertainty[:, 0], uncertainty_col)
        sigma_p = sigma_p * uncertainty_col.factor / 2.0
    names = None
    if tracker_name is not None:
        names = [fields[tracker_name.index] for _, fields in tracker_records]
    elif joints_name is not None:
        names = [fields[joints_name.index] for _, fields in joint_records]
    measurements = Measurements(
        q=q,
        position=position,
        quaternion=quat,
        sigma_p=sigma_p,
        rows=[line for line, _ in tracker_records],
        source=tracker.file,
        joint_types=joint_types,
        names=names,
    )
    return TrackerImport(measurements, joined_by, tuple(points_without_pose), tuple(poses_without_point))


@_gc_paused()
def read_three_smr(
    path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
) -> Measurements:
    """Read poses measured with three SMRs on the flange.

    The CSV file (or ``.xlsx`` workbook) has the joint columns ``q1 … qN``
    (degrees for revolute, mm for prismatic joints) and the three reflector
    positions ``p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z`` in mm in the
    tracker frame.  Each triple defines the target frame:

    * origin at p1,
    * x axis from p1 toward p2,
    * z axis along the plane normal (p2 − p1) × (p3 − p1),
    * y axis = z × x.

    Parameters
    ----------
    path : str or path-like
        CSV file (or ``.xlsx`` workbook).
    n_joints : int, optional
        Required number of joints; inferred from the file if omitted.
    joint_types : sequence of {'R', 'P'}, optional
        Joint types; also fixes `n_joints`.  Default: all revolute.
    angle_unit : {'deg', 'rad'}, default 'deg'
        Unit of the revolute ``q`` columns.

    Returns
    -------
    Measurements
        Full-pose measurements: position = p1 (mm, tracker frame),
        quaternion = orientation of the target frame in the tracker frame;
        ``names`` from an optional ``name`` column.

    Raises
    ------
    KincalInputError
        On any problem with the file, or if the three positions of a pose
        are (nearly) collinear: the smallest angle of their triangle must be
        at least 5°.
    ValueError
        If `n_joints`, `joint_types` or `angle_unit` are invalid.
    """
    n_joints, joint_types = _resolve_joint_types(n_joints, joint_types)
    _check_angle_unit(angle_unit)
    table = _read_table(path)
    columns = _simple_columns(table)
    joint_cols = _joint_columns(table, columns, n_joints)
    joint_types = joint_types or ("R",) * len(joint_cols)
    smr_cols = _required_columns(table, columns, tuple(f"p{i}{axis}" for i in (1, 2, 3) for axis in "xyz"))
    _require_data_rows(table)
    q, smr = _parse_groups(table, table.records, joint_cols, smr_cols)
    q = _joint_values_to_internal(table, q, joint_cols, joint_types, angle_unit)
    points = smr.reshape(-1, 3, 3)  # pose, reflector, coordinate
    p1, p2, p3 = points[:, 0], points[:, 1], points[:, 2]
    smallest = np.minimum(np.minimum(_angle(p2 - p1, p3 - p1), _angle(p1 - p2, p3 - p2)), _angle(p1 - p3, p2 - p3))
    bad = np.flatnonzero(~(np.degrees(smallest) >= SMR_MIN_ANGLE_DEG))
    if bad.size:
        i = bad[0]
        raise KincalInputError(
            f"the three SMR positions are collinear or nearly so: the smallest angle of their triangle is "
            f"{np.degrees(smallest[i]):.2f}°, at least {SMR_MIN_ANGLE_DEG:g}° is needed",
            file=table.file,
            row=table.records[i][0],
            hint="check p1, p2 and p3 on this line; the reflectors must span a triangle",
        )
    x_axis = _unit(p2 - p1)
    z_axis = _unit(np.cross(p2 - p1, p3 - p1))
    y_axis = np.cross(z_axis, x_axis)
    rotation = np.stack([x_axis, y_axis, z_axis], axis=-1)
    name_col = columns.get("name")
    return Measurements(
        q=q,
        position=p1,
        quaternion=matrix_to_quat(rotation),
        rows=[line for line, _ in table.records],
        source=table.file,
        joint_types=joint_types,
        names=None if name_col is None else [fields[name_col.index] for _, fields in table.records],
    )


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    # atan2 form: accurate near 0 and 180 degrees; 0 if either vector is zero.
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.einsum("ij,ij->i", u, v))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --------------------------------------------------------------------------
# Argument checks and unit conversion
# --------------------------------------------------------------------------


def _resolve_joint_types(n_joints, joint_types) -> tuple[int | None, tuple[str, ...] | None]:
    if n_joints is not None:
        n_joints = operator.index(n_joints)
        if n_joints < 1:
            raise ValueError(f"n_joints must be at least 1, got {n_joints}")
    if joint_types is None:
        return n_joints, None
    joint_types = tuple(joint_types)
    types = _joint_type_tuple(joint_types, len(joint_types))
    if n_joints is not None and n_joints != len(types):
        raise ValueError(f"n_joints={n_joints} but {len(types)} joint types given")
    return len(types), types


def _check_angle_unit(angle_unit: str) -> None:
    if angle_unit not in _ANGLE_UNITS:
        raise ValueError(f"angle_unit must be 'deg' or 'rad', got {angle_unit!r}")


def _joint_unit_text(joint_types: tuple[str, ...], angle_unit: str) -> str:
    """E.g. ``"q1..q6 deg"`` or ``"q1,q2,q4 deg, q3 mm"`` (file units of the joint columns)."""
    units = {"R": angle_unit, "P": "mm"}
    if len(set(joint_types)) <= 1:
        n = len(joint_types)
        return f"q1..q{n} {units[joint_types[0]] if n else ''}".strip()
    groups = {}
    for i, t in enumerate(joint_types, start=1):
        groups.setdefault(units[t], []).append(f"q{i}")
    return ", ".join(f"{','.join(names)} {unit}" for unit, names in groups.items())


def _joint_values_to_internal(table, values, joint_cols, joint_types, angle_unit) -> np.ndarray:
    revolute = np.array([t == "R" for t in joint_types])
    if angle_unit == "rad":
        return values
    _check_not_radians(table, values, joint_cols, revolute)
    q = values.copy()
    q[:, revolute] = np.deg2rad(q[:, revolute])
    return q


def joint_table_columns(q, joint_types, angle_unit: str = "deg", name: str = "q{j}") -> list:
    """:func:`write_table` columns of joint values in file units, one per joint.

    ``q`` (N, n) in rad / mm; revolute columns are written in ``angle_unit`` (``"deg"`` or
    ``"rad"``), prismatic ones in mm. ``name`` is a template with ``{j}`` (1-based joint) and
    ``{unit}`` (``deg``, ``rad`` or ``mm``), e.g. ``"dq{j}_{unit}"``.
    """
    values = np.array(q, dtype=float)
    angle_kind = "degree" if angle_unit == "deg" else "radian"
    columns = []
    for j, joint_type in enumerate(joint_types):
        column = values[:, j]
        if joint_type == "R":
            column = np.rad2deg(column) if angle_unit == "deg" else column
            columns.append((name.format(j=j + 1, unit=angle_unit), column, angle_kind))
        else:
            columns.append((name.format(j=j + 1, unit="mm"), column, "length"))
    return columns


def _joint_csv_columns(q, joint_types, angle_unit) -> list:
    """Writer columns q1..qN in file units, each with its rounding rule."""
    return [([n], v[:, None], kind) for n, v, kind in joint_table_columns(q, joint_types, angle_unit)]


def _check_not_radians(table, values, joint_cols, revolute) -> None:
    """Reject degree columns that look like radians (rule in read_measurements)."""
    if not revolute.any() or values.shape[0] < _RADIANS_MIN_POSES:
        return
    rev = values[:, revolute]
    largest = np.max(np.abs(rev))
    spans = np.ptp(rev, axis=0)
    if largest >= _RADIANS_MAX_ABS or spans.max() <= _RADIANS_MIN_RANGE:
        return
    widest = [c for c, r in zip(joint_cols, revolute) if r][int(np.argmax(spans))]
    raise KincalInputError(
        f"every revolute joint value is within ±{_RADIANS_MAX_ABS:g} (largest |q| is {largest:.4g}) "
        "although q columns are read as degrees",
        file=table.file,
        row=table.header_line,
        column=widest.name,
        hint="values look like radians; kincal expects degrees in q columns "
        "(pass angle_unit='rad' / --angle-unit rad if they really are radians)",
    )


# --------------------------------------------------------------------------
# Tables: reading files into header + records
# --------------------------------------------------------------------------


class _Column(NamedTuple):
    index: int  # position in the record
    name: str  # as written in the header
    factor: float = 1.0  # unit conversion to mm (tracker length columns)


@dataclass
class _Table:
    file: str
    header: list[str]
    header_line: int
    records: list[tuple[int, list[str]]]  # (line number, fields)
    delimiter: str | None  # a key of _DELIMITER_NAMES

    @property
    def decimal_comma(self) -> bool:
        """Whether ``1234,5`` is a number: only where a comma cannot be the delimiter."""
        return self.delimiter in (";", "\t", " ")


def _read_table(path) -> _Table:
    """Read a CSV file or an .xlsx workbook into header and data records.

    Blank lines, lines whose fields are all empty and (CSV only) comment
    lines starting with '#' are skipped; the first remaining line is the
    header.  Fields are stripped of surrounding white space, and every
    record is checked to have one field per header column (trailing empty
    fields are dropped first; spreadsheet rows are padded with empty cells).
    """
    file = os.fsdecode(os.fspath(path))
    data = _read_bytes(file)
    lines = None
    if file.lower().endswith((".xlsx", ".xlsm")):
        rows, delimiter = _xlsx_rows(file, data), None
    else:
        lines = _decode(file, data).replace("\r\n", "\n").replace("\r", "\n").split("\n")
        with _gc_paused():
            rows, delimiter = _csv_rows(file, lines)
    if not rows:
        raise KincalInputError(
            "file is empty" if not data.strip() else "file has no header line, only comments or blank lines",
            file=file,
            hint="the first line that is not a comment must name the columns, e.g. q1,q2,...,x,y,z",
        )
    (header_line, header), *rows = rows
    while header and not header[-1]:
        header.pop()
    width = len(header)
    for line, fields in rows:
        if len(fields) > width and not any(fields[width:]):
            del fields[width:]
        if delimiter is None and len(fields) < width:
            fields += [""] * (width - len(fields))
        if len(fields) != width:
            count = f"{len(fields)} field{'' if len(fields) == 1 else 's'}"
            message = f"line has {count} but the header (line {header_line}) has {width}"
            hint = f"check for a missing or extra {_DELIMITER_NAMES[delimiter]} on this line"
            other = None if lines is None else _fitting_delimiter(lines[line - 1], delimiter, width)
            merged = None if lines is None else _merged_header_field(header, _is_known_key)
            if other is not None:
                message += (
                    f"; the header is separated by {_DELIMITER_NAMES[delimiter]}s, "
                    f"this line by {_DELIMITER_NAMES[other]}s"
                )
                hint = f"use one delimiter throughout the file ({_DELIMITERS_TEXT})"
            elif merged is not None:
                message += "; " + _merged_header_text(delimiter, header_line, merged)
                hint = f"use one delimiter throughout the file ({_DELIMITERS_TEXT})"
            raise KincalInputError(
                message,
                file=file,
                row=line,
                column=header[len(fields)] if len(fields) < width else None,
                hint=hint,
            )
    return _Table(file, header, header_line, rows, delimiter)


def _read_bytes(file: str) -> bytes:
    spreadsheet = file.lower().endswith((".xlsx", ".xlsm"))
    what = "a spreadsheet" if spreadsheet else "a CSV text file"
    return read_input(file, MAX_TABLE_BYTES, what, text=not spreadsheet)


def _decode(file: str, data: bytes) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        if data.startswith(b"PK\x03\x04"):
            hint = "this looks like an Excel workbook: give it the extension .xlsx, or export it as CSV"
        else:
            hint = "save the file as UTF-8 text (CSV)"
        raise KincalInputError(
            f"file is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})",
            file=file,
            row=data.count(b"\n", 0, exc.start) + 1,
            hint=hint,
        ) from None


def _csv_rows(file: str, lines: list[str]) -> tuple[list[tuple[int, list[str]]], str | None]:
    content = []  # (line number, text) of the lines that are not blank or comments
    delimiter = None
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if delimiter is None:
            if not stripped.strip(" \t,;"):
                continue  # only delimiters: an empty spreadsheet row
            delimiter = _detect_delimiter(stripped)
        content.append((number, line))
    rows = _split_rows(file, content, delimiter)
    if delimiter == "\t" and not _same_width(rows):
        # Tabs in the header but rows aligned with spaces and tabs: white space
        # separates the columns, if that gives every row the header's width.
        spaced = _split_rows(file, content, " ")
        if _same_width(spaced):
            rows, delimiter = spaced, " "
    return [(number, fields) for number, fields in rows if any(fields)], delimiter


def _split_rows(file: str, content, delimiter) -> list[tuple[int, list[str]]]:
    rows = []
    for number, line in content:
        try:
            rows.append((number, _split(line, delimiter)))
        except csv.Error as exc:
            raise KincalInputError(
                f"cannot split the line into fields ({exc})",
                file=file,
                row=number,
                hint="check the quotes and the length of this line",
            ) from None
    return rows


def _same_width(rows) -> bool:
    """Whether every row has as many fields as the first (the header), trailing empty ones aside."""

    def width(fields):
        n = len(fields)
        while n and not fields[n - 1]:
            n -= 1
        return n

    return all(width(fields) == width(rows[0][1]) for _, fields in rows if any(fields))


def _detect_delimiter(header: str) -> str:
    """The delimiter of a file, from its (stripped) header line.

    Comma or semicolon if the header has any (the more frequent; ties:
    comma), else tab, else runs of white space.  A header whose tabs are
    doubled up (alignment, not empty column names) counts as white space.
    """
    commas, semicolons = header.count(","), header.count(";")
    if commas or semicolons:
        return "," if commas >= semicolons else ";"
    if "\t" in header and "\t\t" not in re.sub(r" +", "", header):
        return "\t"
    return " " if len(header.split()) > 1 else ","


def _split(line: str, delimiter: str) -> list[str]:
    """Fields of one line, stripped; quotes ("a, b") are honoured."""
    if delimiter == " ":
        line = line.strip().replace("\t", " ")
    elif '"' not in line:  # no quotes to honour: what csv would give, ~3× faster
        if line.split(None, 1) == [line]:  # no white space at all (str.split's is strip's): nothing to strip
            return line.split(delimiter)
        return [f.strip() for f in line.split(delimiter)]
    fields = next(csv.reader([line], delimiter=delimiter, skipinitialspace=True))
    return [f.strip() for f in fields]


def _fitting_delimiter(line: str, delimiter: str | None, width: int) -> str | None:
    """Another delimiter that splits `line` into the header's `width` fields, if any."""
    if width < 2:
        return None
    for other in (",", ";", "\t", " "):
        if other == delimiter:
            continue
        try:
            fields = _split(line, other)
        except csv.Error:
            continue
        while fields and not fields[-1]:
            fields.pop()
        if len(fields) == width:
            return other
    return None


def _xlsx_rows(file: str, data: bytes) -> list[tuple[int, list[str]]]:
    try:
        import openpyxl
    except ImportError:
        raise KincalInputError(
            "reading .xlsx files needs the optional package openpyxl",
            file=file,
            hint="pip install openpyxl (or pip install 'kincal[xlsx]'), or export the sheet as CSV",
        ) from None
    try:
        workbook = openpyxl.load_workbook(io.BytesIO(data), read_only=True, data_only=True)
        try:
            sheets = workbook.worksheets
            # In read-only mode the sheet is parsed while iterating, so damage
            # in the sheet itself only shows up here.
            cells = list(sheets[0].iter_rows(min_row=1, values_only=True)) if sheets else None
        finally:
            workbook.close()
    except Exception as exc:  # openpyxl and its XML and zip layers raise many types
        raise KincalInputError(
            f"cannot read the file as an .xlsx workbook ({type(exc).__name__}: {str(exc)[:120]})",
            file=file,
            hint="check that the file is an Excel workbook, or export the sheet as CSV",
        ) from None
    if cells is None:
        raise KincalInputError("workbook has no worksheets", file=file, hint="put the data on the first sheet")
    rows = []
    for number, values in enumerate(cells, start=1):
        fields = [_cell_text(value) for value in values]
        if any(fields):
            rows.append((number, fields))
    return rows


def _cell_text(value) -> str:
    # Numbers are turned into text losslessly, so that spreadsheet and CSV
    # cells go through the same parsing and checks.
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value).strip()


# --------------------------------------------------------------------------
# Columns
# --------------------------------------------------------------------------


def _simple_columns(table: _Table) -> dict[str, _Column]:
    """Columns of the native formats, keyed by lower-case name."""
    entries = ((name.lower(), i, name, 1.0) for i, name in enumerate(table.header))
    return _unique_columns(table, entries, lambda key: _SIMPLE_KEYS.fullmatch(key) is not None)


def _tracker_columns(table: _Table) -> dict[str, _Column]:
    """Columns of a tracker export, keyed by normalized name without unit.

    Length columns (X, Y, Z, U(95), U95) get the factor converting their
    bracketed unit to mm.
    """
    length_keys = _TRACKER_KEYS - {"q0", "q1", "q2", "q3"}
    entries = []
    for i, name in enumerate(table.header):
        match = _UNIT_SUFFIX.fullmatch(name)
        if match and _name_key(match[1]) in length_keys:
            key, unit = _name_key(match[1]), match[2]
        else:
            key, unit = _name_key(name), None
        factor = 1.0
        if key in length_keys and unit is not None:
            factor = _LENGTH_UNITS.get(unit.lower())
            if factor is None:
                raise KincalInputError(
                    f"unknown length unit {unit!r}",
                    file=table.file,
                    row=table.header_line,
                    column=name,
                    hint="use one of " + ", ".join(f"[{u}]" for u in _LENGTH_UNITS) + " (no unit means mm)",
                )
        entries.append((key, i, name, factor))
    return _unique_columns(table, entries, lambda key: key in _TRACKER_KEYS)


def _is_known_key(key: str) -> bool:
    """Whether a normalized name is a column some kincal reader uses."""
    return _SIMPLE_KEYS.fullmatch(key) is not None or key in _TRACKER_KEYS


def _name_key(name: str) -> str:
    return re.sub(r"[\s_]+", "", name).lower()


def _unique_columns(table: _Table, entries, used) -> dict[str, _Column]:
    """Map keys to columns; a repeated key is an error if ``used(key)``."""
    columns: dict[str, _Column] = {}
    for key, index, name, factor in entries:
        if not key:
            continue
        first = columns.get(key)
        if first is None:
            columns[key] = _Column(index, name, factor)
        elif used(key):
            raise KincalInputError(
                f"column {name!r} (column {index + 1}) duplicates column {first.name!r} (column {first.index + 1})",
                file=table.file,
                row=table.header_line,
                column=name,
                hint="rename or remove one of them",
            )
    return columns


def _name_column(table: _Table) -> _Column | None:
    """The point-name column (Point, Point Name, Name, Point ID, ID), if any."""
    keys = {_name_key(name): _Column(i, name) for i, name in reversed(list(enumerate(table.header)))}
    for key in ("point", "pointname", "name", "pointid", "id"):
        if key in keys:
            return keys[key]
    return None


_JOINT_ANGLE_UNITS = frozenset({"deg", "degree", "degrees", "°", "rad", "radian", "radians"})
_JOINT_LENGTH_UNITS = frozenset({"mm", "m", "cm", "in", "inch"})


def _check_joint_headers_have_no_units(table: _Table, joint_types) -> None:
    """A joint header with a unit (``q1 [deg]``) is refused with what kincal expects, by joint type."""
    for name in table.header:
        m = _UNIT_SUFFIX.fullmatch(name.strip())
        if m is None or not _JOINT_COLUMN.fullmatch(m[1].strip().lower()):
            continue
        k, unit = int(m[1].strip()[1:]), m[2].strip().lower()
        kind = joint_types[k - 1] if joint_types is not None and 1 <= k <= len(joint_types) else None
        if kind == "P" and unit in _JOINT_ANGLE_UNITS:
            what = (f"joint {k} is prismatic (a track or lift): its column holds mm, not an angle — give its "
                    f"position in mm")
        elif kind == "R" and unit in _JOINT_LENGTH_UNITS:
            what = f"joint {k} is revolute: its column holds an angle (deg, or rad with --angle-unit rad)"
        else:
            what = "revolute joints in deg (or rad with --angle-unit rad), prismatic joints in mm"
        raise KincalInputError(
            f"joint column {name!r} carries a unit ({m[2].strip()}); {what}",
            file=table.file,
            row=table.header_line,
            column=name,
            hint=f"name the column q{k} without a unit",
        )


def _joint_columns(table: _Table, columns: dict[str, _Column], n_joints: int | None,
                   joint_types=None) -> list[_Column]:
    _check_joint_headers_have_no_units(table, joint_types)
    found = {}
    for key, column in columns.items():
        match = _JOINT_COLUMN.fullmatch(key)
        if match is None:
            continue
        if match[1].startswith("0"):
            raise KincalInputError(
                f"{column.name!r} is not a valid joint column name",
                file=table.file,
                row=table.header_line,
                column=column.name,
                hint="joint columns are numbered q1, q2, ... without leading zeros; rename the column",
            )
        found[int(match[1])] = column
    if not found:
        _raise_missing_columns(table, "missing required joint columns q1, q2, ...", "q1", _JOINT_COLUMN.fullmatch)
    count = max(found)
    missing = [k for k in range(1, count + 1) if k not in found]
    if missing:
        raise KincalInputError(
            f"joint columns are not contiguous: q{missing[0]} is missing although q{count} is present",
            file=table.file,
            row=table.header_line,
            column=f"q{missing[0]}",
            hint="number the joint columns q1, q2, ... without gaps",
        )
    if n_joints is not None and count != n_joints:
        raise KincalInputError(
            f"file has {count} joint columns q1..q{count}, robot has {n_joints} joints",
            file=table.file,
            row=table.header_line,
            column=f"q{min(count, n_joints) + 1}",
            hint="use the file that belongs to this robot, or check the robot model",
        )
    return [found[k] for k in range(1, count + 1)]


def _require_data_rows(table: _Table) -> None:
    if not table.records:
        raise KincalInputError(
            "file has a header but no data rows",
            file=table.file,
            row=table.header_line,
            hint="add at least one measured pose below the header",
        )


def _required_columns(table: _Table, columns: dict[str, _Column], keys: Sequence[str]) -> list[_Column]:
    missing = [key for key in keys if key not in columns]
    if missing:
        _raise_missing_columns(
            table,
            f"missing required column{'s' if len(missing) > 1 else ''} {', '.join(missing)}",
            missing[0],
            lambda token: token in missing,
        )
    return [columns[key] for key in keys]


def _raise_missing_columns(table: _Table, message: str, column: str, wanted) -> None:
    """Raise for missing header columns, naming the delimiter when it is the cause.

    `wanted(token)` tells whether a lower-case name is one of the missing
    columns; a header field holding such a name among others means the
    fields are separated by something other than the detected delimiter.
    """
    hint = _HEADER_HINT
    if table.delimiter is not None:
        merged = _merged_header_field(table.header, wanted)
        if merged is not None:
            message += "; " + _merged_header_text(table.delimiter, table.header_line, merged)
            hint = f"separate all column names and values with one delimiter ({_DELIMITERS_TEXT})"
        elif len(table.header) == 1:
            message += f"; the header line has a single column {table.header[0]!r}"
            hint = f"separate the column names with {_DELIMITERS_TEXT}"
    raise KincalInputError(message, file=table.file, row=table.header_line, column=column, hint=hint)


def _merged_header_field(header: list[str], wanted) -> str | None:
    """The first header field made of several names, one of them ``wanted``."""
    for name in header:
        tokens = [_name_key(t) for t in re.split(r"[,;\s]+", name) if t]
        if len(tokens) > 1 and any(wanted(t) for t in tokens):
            return name
    return None


def _merged_header_text(delimiter: str, header_line: int, field: str) -> str:
    return (
        f"the header was split at {_DELIMITER_NAMES[delimiter]}s (the delimiter detected on line "
        f"{header_line}), which leaves {field!r} as one column name"
    )


def _optional_column_group(table, columns, keys, what) -> list[_Column] | None:
    present = [key for key in keys if key in columns]
    if not present:
        return None
    missing = [key for key in keys if key not in columns]
    if missing:
        raise KincalInputError(
            f"{what} columns {', '.join(keys)} must be given together; missing {', '.join(missing)}",
            file=table.file,
            row=table.header_line,
            column=missing[0],
            hint=f"add the missing column{'s' if len(missing) > 1 else ''} or remove the others",
        )
    return [columns[key] for key in keys]


# --------------------------------------------------------------------------
# Values
# --------------------------------------------------------------------------


def _parse_groups(table: _Table, records, *groups) -> list[np.ndarray | None]:
    """Parse the cells of column groups into arrays, row by row.

    Returns one (len(records), len(group)) array per group, None for a
    group that is None.  The first bad cell in file order raises.
    """
    columns = [c for group in groups if group is not None for c in group]
    values = None if table.decimal_comma else _plain_numbers(records, [c.index for c in columns])
    if values is None:  # a cell the quick path does not take: cell by cell, the first bad one raises
        values = np.empty((len(records), len(columns)))
        for i, (line, fields) in enumerate(records):
            for j, column in enumerate(columns):
                values[i, j] = _number(table, line, column, fields[column.index])
    result, start = [], 0
    for group in groups:
        if group is None:
            result.append(None)
        else:
            result.append(values[:, start : start + len(group)])
            start += len(group)
    return result


def _plain_numbers(records, indices: list[int]) -> np.ndarray | None:
    """The cells ``indices`` of every record as a (len(records), len(indices)) array, if each is a
    number :func:`_number` accepts (no decimal comma) — else None.

    The quick path of :func:`_parse_groups`: one ``float`` per cell instead of a regular
    expression and an error message prepared per cell. ``float`` accepts more than
    :data:`_NUMBER` does (``nan``, ``inf``, ``1_000``, non-ASCII digits, surrounding white space);
    those are ruled out before (no ``_`` or non-ASCII character; cells arrive stripped, and inner
    white space fails ``float``) or after (non-finite and out-of-range values fail the bound).
    """
    values = np.empty((len(records), len(indices)))
    for start in range(0, len(records), _QUICK_ROWS):  # in blocks: the temporary lists stay small
        block = records[start : start + _QUICK_ROWS]
        try:
            cells = [fields[i] for _, fields in block for i in indices]
            text = "".join(cells)
            if "_" in text or not text.isascii():
                return None
            values[start : start + len(block)] = np.array(list(map(float, cells))).reshape(len(block), len(indices))
        except (ValueError, IndexError):
            return None
    return values if bool(np.all(np.abs(values) < _MAX_ABS_VALUE)) else None


#: Rows per block of :func:`_plain_numbers`.
_QUICK_ROWS = 4096


def _number(table: _Table, line: int, column: _Column, text: str) -> float:
    value = None
    if not text:
        message, hint = "value is missing", "fill in the value or remove the row"
    else:
        shown = repr(text if len(text) <= 40 else text[:37] + "...")
        message, hint = f"value {shown} is not a number", "fix or remove the row"
        if _NUMBER.fullmatch(text):
            value = float(text)
        elif table.decimal_comma and _DECIMAL_COMMA_NUMBER.fullmatch(text):
            value = float(text.replace(",", "."))
        elif _NON_FINITE.fullmatch(text):
            message = f"value {shown} is not a finite number"
            hint = "replace it with a measured value or remove the row"
        if value is not None and not abs(value) < _MAX_ABS_VALUE:
            value, message = None, f"value {shown} is out of range (|value| must be below {_MAX_ABS_VALUE:g})"
    if value is None:
        raise KincalInputError(message, file=table.file, row=line, column=column.name, hint=hint)
    return value


def _unit_quaternions(table: _Table, records, quat: np.ndarray, columns: list[_Column]) -> np.ndarray:
    norm = np.linalg.norm(quat, axis=1)
    bad = np.flatnonzero(~(np.abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE))
    if bad.size:
        i = bad[0]
        names = ", ".join(c.name for c in columns)
        raise KincalInputError(
            f"quaternion ({names}) has norm {norm[i]:.6g}; it must be a unit quaternion, scalar first",
            file=table.file,
            row=records[i][0],
            column=f"{columns[0].name}..{columns[-1].name}",
            hint="check the column order (scalar first) and that the orientation is exported with full precision",
        )
    return quat / norm[:, None]


def _positive(table: _Table, records, values: np.ndarray, column: _Column) -> np.ndarray:
    bad = np.flatnonzero(values <= 0)
    if bad.size:
        i = bad[0]
        raise KincalInputError(
            f"uncertainty must be positive, got {values[i]!r}",
            file=table.file,
            row=records[i][0],
            column=column.name,
            hint="give an uncertainty > 0, or remove the column to weight all poses equally",
        )
    return values


def _join_by_name(tracker: _Table, tracker_name: _Column, joints: _Table, joints_name: _Column):
    """Pair every joint record with the tracker record of the same point name.

    Returns the pairs in joint-file order, the tracker points no pose uses
    and the joint rows without a point (both as PointRef lists).
    """
    points: dict[str, list] = {}
    for record in tracker.records:
        points.setdefault(record[1][tracker_name.index], []).append(record)
    pairs, poses_without_point = [], []
    seen: dict[str, int] = {}
    for line, fields in joints.records:
        name = fields[joints_name.index]
        if name in seen:
            raise KincalInputError(
                f"point name {name!r} appears twice (also on line {seen[name]})",
                file=joints.file,
                row=line,
                column=joints_name.name,
                hint="give every pose a unique name",
            )
        if name:
            seen[name] = line
        matches = points.get(name) if name else None
        if not matches:
            poses_without_point.append(PointRef(name, joints.file, line))
            continue
        if len(matches) > 1:
            raise KincalInputError(
                f"point {name!r} appears {len(matches)} times (lines {', '.join(str(r[0]) for r in matches)})",
                file=tracker.file,
                row=matches[1][0],
                column=tracker_name.name,
                hint="remove or rename the repeated measurement",
            )
        pairs.append((matches[0], (line, fields)))
    if not pairs:
        raise KincalInputError(
            f"no point name of {joints.file} (column {joints_name.name!r}: {_sample_names(joints, joints_name)}) "
            f"matches one of {tracker.file} (column {tracker_name.name!r}: {_sample_names(tracker, tracker_name)})",
            hint="check that both files name the points the same way, or remove one name column to join by row order",
        )
    points_without_pose = [
        PointRef(fields[tracker_name.index], tracker.file, line)
        for line, fields in tracker.records
        if fields[tracker_name.index] not in seen
    ]
    return pairs, points_without_pose, poses_without_point


def _sample_names(table: _Table, column: _Column, count: int = 3) -> str:
    names = [fields[column.index] for _, fields in table.records if fields[column.index]]
    if not names:
        return "all empty"
    shown = ", ".join(repr(n) for n in names[:count])
    return shown + (f", … ({len(names)} names)" if len(names) > count else "")


# --------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------


def format_value(value: float, quantity: str) -> str:
    """Format one number for a kincal CSV file.

    The value is rounded by the rule of `quantity` in
    :data:`WRITE_PRECISION` and written as the shortest plain decimal that
    reads back as the rounded double: no exponent, no trailing ``.0``, and
    ``0`` instead of ``-0``.

    Parameters
    ----------
    value : float
        Finite number, in the unit the file uses for the quantity (mm,
        degree, rad, or 1 for quaternion components).
    quantity : {'length', 'degree', 'radian', 'quaternion', 'uncertainty'}
        Which rounding rule applies.

    Returns
    -------
    str
        E.g. ``format_value(99.69999999999999, 'length') == '99.7'``.

    Raises
    ------
    ValueError
        If `value` is not finite or `quantity` is unknown.
    """
    return _format_columns(np.array([[value]], dtype=float), quantity)[0][0]


def _format_columns(values: np.ndarray, quantity: str) -> list[list[str]]:
    """The formatted cells of each column of a 2-D array, by the rule of `quantity` (see format_value)."""
    rule = WRITE_PRECISION.get(quantity)
    if rule is None:
        raise ValueError(f"quantity must be one of {', '.join(WRITE_PRECISION)}, got {quantity!r}")
    if not np.all(np.isfinite(values)):
        raise ValueError(f"cannot write non-finite values ({quantity})")
    kind, count = rule
    if kind == "decimals":
        # rint(v·10^d)/10^d is the double nearest to a d-decimal number, so
        # repr (shortest round trip) prints at most d decimals; + 0.0 turns -0.0 into 0.0.
        rounded = np.round(values, count) + 0.0
    else:
        spec = f".{count - 1}e"
        rounded = np.array([float(format(v, spec)) for v in values.ravel().tolist()]).reshape(values.shape) + 0.0
    return [[_positional(t) if "e" in t else (t[:-2] if t.endswith(".0") else t) for t in map(repr, column)]
            for column in rounded.T.tolist()]


def _positional(text: str) -> str:
    """``repr``'s exponent form (``-8.7e-05``, ``1e+16``) written out without the exponent, the
    same shortest digits (what ``np.format_float_positional(v, unique=True, trim="-")`` gives)."""
    mantissa, _, exponent = text.partition("e")
    sign = "-" if mantissa.startswith("-") else ""
    whole, _, fraction = mantissa.lstrip("-").partition(".")
    digits = whole + fraction  # repr's exponent form: one non-zero digit before the point
    point = int(exponent) + len(whole)  # digits before the decimal point
    if point <= 0:
        return f"{sign}0.{'0' * -point}{digits}"
    if point >= len(digits):
        return sign + digits + "0" * (point - len(digits))
    return f"{sign}{digits[:point]}.{digits[point:]}"


# What each written column block holds, for the summary line of a command.
_COLUMN_TEXT = {
    "name": "name",
    "x": "x,y,z mm",
    "y": "x,y,z mm",  # when written as single columns (write_joints' extra), described once
    "z": "x,y,z mm",
    "qw": "qw,qx,qy,qz unit quaternion (scalar first)",
    "sigma_p": "sigma_p mm",
    "sigma_r": "sigma_r rad",
}


def _leading(leading_columns, n_rows: int) -> list:
    """Caller-named text columns for _csv_chunks."""
    out = []
    for name, texts in leading_columns:
        texts = [str(t) for t in texts]
        if len(texts) != n_rows:
            raise ValueError(f"column {name!r} has {len(texts)} values for {n_rows} rows")
        out.append(([name], texts, None))
    return out


def _write_csv(path, columns, n_rows: int, joints_text: str) -> str:
    """Write `columns` (see _csv_chunks) atomically; return the one-line description of the columns."""
    _write_file(path, _csv_chunks(columns, n_rows))
    parts = []
    for names, _, _ in columns:
        text = joints_text if _JOINT_COLUMN.fullmatch(names[0]) else _COLUMN_TEXT.get(names[0], names[0])
        if text not in parts:
            parts.append(text)
    return ", ".join(parts)


def _csv_chunks(columns, n_rows: int):
    """Plain CSV as UTF-8 blocks: the header line, then the rows, :data:`_WRITE_ROWS` at a time
    (a million-pose file is not held as one string of every formatted cell).

    `columns` holds ``(names, values, quantity)``: numeric (n_rows, len(names))
    values formatted by :func:`format_value`, or (quantity None) a list of
    n_rows strings, quoted where a reader would otherwise misread them.
    """
    yield (",".join(name for names, _, _ in columns for name in names) + "\n").encode("utf-8")
    blocks = [(None, values) if quantity is None
              else (quantity, np.asarray(values, dtype=float).reshape(n_rows, len(names)))
              for names, values, quantity in columns]
    for start in range(0, n_rows, _WRITE_ROWS):
        cells = []  # one list of cells per column
        for quantity, values in blocks:
            if quantity is None:
                cells.append([_text_cell(v) for v in values[start : start + _WRITE_ROWS]])
            else:
                cells += _format_columns(values[start : start + _WRITE_ROWS], quantity)
        yield ("\n".join(map(",".join, zip(*cells))) + "\n").encode("utf-8")


#: Rows per block of :func:`_csv_chunks`.
_WRITE_ROWS = 8192


def _text_cell(text: str) -> str:
    # Quote what would split the field or turn the line into a comment.
    if any(c in text for c in ',;"\t') or text.startswith("#"):
        return '"' + text.replace('"', '""') + '"'
    return text


def _write_file(path, chunks) -> None:
    try:
        atomic_write_bytes(path, chunks)
    except OSError as exc:
        raise KincalInputError(
            f"cannot write the file ({exc.strerror or exc})",
            file=os.fsdecode(os.fspath(path)),
            hint="check that the directory exists and is writable",
        ) from None
