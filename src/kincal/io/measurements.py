"""Pose measurements of a serial robot: the native CSV format, its readers and writers.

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

The data set itself is :class:`kincal.measurements.Measurements`. Files are read into
rows by :mod:`kincal.io.table` and their columns checked by :mod:`kincal.io.columns`;
tracker exports and three-SMR files have their own readers, :mod:`kincal.io.tracker`
and :mod:`kincal.io.smr`.
"""

from __future__ import annotations

import os
from types import MappingProxyType
from typing import NamedTuple, Sequence

import numpy as np

from kincal.errors import KincalInputError
from kincal.fileio import atomic_write_bytes
from kincal.kinematics.transforms import matrix_to_quat
from kincal.measurements import Measurements, as_joint_types

from .columns import (
    HEADER_HINT,
    JOINT_COLUMN,
    check_angle_unit,
    joint_columns,
    joint_values_to_internal,
    optional_column_group,
    positive_uncertainties,
    refuse_unread_uncertainties,
    require_data_rows,
    required_columns,
    resolve_joint_types,
    simple_columns,
    unit_quaternions,
)
from .table import Table, gc_paused, parse_groups, read_table

#: The σ columns of tracker measurements (a column that reads as another σ is refused, not ignored).
TRACKER_SIGMA_COLUMNS = {"sigma_p": "sigma_p (mm)", "sigma_r": "sigma_r (rad)"}

__all__ = [
    "WRITE_PRECISION",
    "format_value",
    "joint_table_columns",
    "measurements_from_table",
    "read_joints",
    "read_measurements",
    "read_targets",
    "Targets",
    "write_joints",
    "write_table",
    "write_measurements",
    "write_poses",
]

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


# --------------------------------------------------------------------------
# Public readers and writers
# --------------------------------------------------------------------------


@gc_paused()
def read_measurements(
    path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
    joint_names=None,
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
    joint_names : JointNames or sequence of str, optional
        The robot's joint names: columns ``q_<joint name>`` may stand for ``q1 … qN``
        (:func:`kincal.io.columns.joint_columns`, :func:`kincal.io.columns.robot_joint_names`).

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
    return measurements_from_table(read_table(path), n_joints, joint_types, angle_unit, joint_names)


def measurements_from_table(table: Table, n_joints, joint_types, angle_unit: str, joint_names=None) -> Measurements:
    """:func:`read_measurements` on a table already read (callers that need its other columns too).

    Parameters
    ----------
    table : Table
        The file, read by :func:`kincal.io.table.read_table`.
    n_joints, joint_types, angle_unit, joint_names
        As in :func:`read_measurements`.

    Returns
    -------
    Measurements
        Joint values in rad / mm, positions in mm in the measurement frame, unit quaternions.

    Raises
    ------
    KincalInputError, ValueError
        As :func:`read_measurements`.
    """
    n_joints, joint_types = resolve_joint_types(n_joints, joint_types)
    check_angle_unit(angle_unit)
    columns = simple_columns(table)
    refuse_unread_uncertainties(table, TRACKER_SIGMA_COLUMNS, "tracker measurements")
    joint_cols = joint_columns(table, columns, n_joints, joint_types, joint_names)
    joint_types = joint_types or ("R",) * len(joint_cols)
    position_cols = required_columns(table, columns, ("x", "y", "z"))
    quat_cols = optional_column_group(table, columns, ("qw", "qx", "qy", "qz"), "quaternion")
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
    require_data_rows(table)
    records = table.records
    q, position, quat, sigma_p, sigma_r = parse_groups(
        table,
        records,
        joint_cols,
        position_cols,
        quat_cols,
        None if sigma_p_col is None else [sigma_p_col],
        None if sigma_r_col is None else [sigma_r_col],
    )
    q = joint_values_to_internal(table, q, joint_cols, joint_types, angle_unit)
    if quat is not None:
        quat = unit_quaternions(table, records, quat, quat_cols)
    if sigma_p is not None:
        sigma_p = positive_uncertainties(table, records, sigma_p[:, 0], sigma_p_col)
    if sigma_r is not None:
        sigma_r = positive_uncertainties(table, records, sigma_r[:, 0], sigma_r_col)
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


@gc_paused()
def read_joints(
    path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
    joint_names=None,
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
    joint_names : JointNames or sequence of str, optional
        As in :func:`read_measurements`: ``q_<joint name>`` columns.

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
    n_joints, joint_types = resolve_joint_types(n_joints, joint_types)
    check_angle_unit(angle_unit)
    table = read_table(path)
    joint_cols = joint_columns(table, simple_columns(table), n_joints, joint_types, joint_names)
    joint_types = joint_types or ("R",) * len(joint_cols)
    require_data_rows(table)
    (q,) = parse_groups(table, table.records, joint_cols)
    q = joint_values_to_internal(table, q, joint_cols, joint_types, angle_unit)
    return q, np.array([line for line, _ in table.records], dtype=np.int64)


class Targets(NamedTuple):
    """Targets read by :func:`read_targets` (positions mm, unit quaternions, joints rad / mm)."""

    position: np.ndarray | None  # (N, 3) mm, None for a joints-only file
    quaternion: np.ndarray | None  # (N, 4) scalar first, None without orientation columns
    q: np.ndarray | None  # (N, n) rad / mm, None without joint columns
    rows: np.ndarray  # (N,) line numbers
    source: str


@gc_paused()
def read_targets(
    path: str | os.PathLike,
    n_joints: int,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
    joint_names=None,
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
    joint_names : JointNames or sequence of str, optional
        As in :func:`read_measurements`: ``q_<joint name>`` columns.

    Raises
    ------
    KincalInputError
        Missing ``x, y, z`` and joint columns, an incomplete quaternion, wrong joint count, a
        value that is not a finite number, a quaternion that is not of unit norm.
    """
    n_joints, joint_types = resolve_joint_types(n_joints, joint_types)
    check_angle_unit(angle_unit)
    table = read_table(path)
    columns = simple_columns(table)
    names = () if joint_names is None else getattr(joint_names, "names", joint_names)
    has_joints = any(JOINT_COLUMN.fullmatch(k) for k in columns) or any(f"q_{n.lower()}" in columns for n in names)
    has_position = any(k in columns for k in ("x", "y", "z"))
    quat_cols = optional_column_group(table, columns, ("qw", "qx", "qy", "qz"), "quaternion")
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
            hint=HEADER_HINT,
        )
    joint_cols = joint_columns(table, columns, n_joints, None, joint_names) if has_joints else None
    position_cols = required_columns(table, columns, ("x", "y", "z")) if has_position else None
    require_data_rows(table)
    records = table.records
    q, position, quat = parse_groups(table, records, joint_cols, position_cols, quat_cols)
    if q is not None:
        q = joint_values_to_internal(table, q, joint_cols, joint_types or ("R",) * n_joints, angle_unit)
    if quat is not None:
        quat = unit_quaternions(table, records, quat, quat_cols)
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
    check_angle_unit(angle_unit)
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
    check_angle_unit(angle_unit)
    q = np.asarray(q, dtype=float)
    transforms = np.asarray(transforms, dtype=float)
    if q.ndim != 2:
        raise ValueError(f"q must be a 2-D array (poses × joints), got shape {q.shape}")
    if transforms.shape != (q.shape[0], 4, 4):
        raise ValueError(f"transforms must have shape ({q.shape[0]}, 4, 4), got {transforms.shape}")
    joint_types = as_joint_types(joint_types, q.shape[1])
    columns = _leading(leading_columns, q.shape[0]) + _joint_csv_columns(q, joint_types, angle_unit)
    columns.append((["x", "y", "z"], transforms[:, :3, 3], "length"))
    columns.append((["qw", "qx", "qy", "qz"], matrix_to_quat(transforms[:, :3, :3]), "quaternion"))
    return _write_csv(path, columns + _extra_columns(extra, q.shape[0]), q.shape[0],
                      _joint_unit_text(joint_types, angle_unit))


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
    check_angle_unit(angle_unit)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2:
        raise ValueError(f"q must be a 2-D array (poses × joints), got shape {q.shape}")
    joint_types = as_joint_types(joint_types, q.shape[1])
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
        text = joints_text if JOINT_COLUMN.fullmatch(names[0]) else _COLUMN_TEXT.get(names[0], names[0])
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
