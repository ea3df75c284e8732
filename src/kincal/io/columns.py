"""The column schema of kincal's table files: joint columns (numbering, no units in their
headers, the radians check), required and optional column groups, and the checks of
quaternion and uncertainty columns.
"""

from __future__ import annotations

import operator
import re
from typing import NamedTuple, Sequence

import numpy as np

from kincal.errors import KincalInputError
from kincal.measurements import as_joint_types

from .table import DELIMITERS_TEXT, SIMPLE_KEYS, Column, Table, merged_header_field, merged_header_text

__all__ = [
    "HEADER_HINT",
    "JOINT_COLUMN",
    "JointNames",
    "QUATERNION_NORM_TOLERANCE",
    "UNIT_SUFFIX",
    "check_angle_unit",
    "joint_columns",
    "joint_values_to_internal",
    "optional_column_group",
    "positive_uncertainties",
    "refuse_unread_uncertainties",
    "require_data_rows",
    "required_columns",
    "resolve_joint_types",
    "robot_joint_names",
    "simple_columns",
    "unique_columns",
    "unit_quaternions",
]

#: Largest accepted deviation of a quaternion's norm from 1.
QUATERNION_NORM_TOLERANCE = 1e-3

# Radians-in-a-degree-column detection, see _check_not_radians.
_RADIANS_MAX_ABS = 6.3
_RADIANS_MIN_POSES = 5
_RADIANS_MIN_RANGE = 0.5

_ANGLE_UNITS = ("deg", "rad")

#: Hint of the errors for a header that lacks the columns a reader needs.
HEADER_HINT = "the first line that is not a comment must be the header; put '#' in front of any lines above it"

#: A joint column's lower-case name, ``q1``, ``q2``, …; group 1 is the joint number as written.
JOINT_COLUMN = re.compile(r"q(\d+)", re.ASCII)

#: The prefix of a joint column named after its joint, ``q_<joint name>`` (``q_shoulder_pan_joint``).
NAMED_JOINT_PREFIX = "q_"


class JointNames(NamedTuple):
    """The joint names a reader matches ``q_<name>`` columns to (case-insensitive), in joint order.

    ``optional`` holds the joints whose column may be left out: a URDF's mimic joints, whose
    controller value is their departure from following their leader (0; :mod:`kincal.io.urdf`).
    """

    names: tuple[str, ...]
    optional: frozenset[int] = frozenset()


def robot_joint_names(robot) -> JointNames:
    """The :class:`JointNames` of a :class:`~kincal.robots.Robot` (mimic joints from its ``metadata``)."""
    mimic = set(robot.metadata.get("mimic", ()))
    return JointNames(tuple(robot.joint_names), frozenset(i for i, n in enumerate(robot.joint_names) if n in mimic))


#: The start of a header name that reads as an uncertainty: ``sigma…``, ``σ…``, ``std…``, ``uncertainty…``.
UNCERTAINTY_LIKE = re.compile(r"(sigma|σ|std|uncertainty)", re.IGNORECASE)


def refuse_unread_uncertainties(table: Table, accepted: dict[str, str], what: str, key=None) -> None:
    """Refuse a column that reads as an uncertainty (:data:`UNCERTAINTY_LIKE`) but that the reader does not
    take: ignored like a note, it would leave every row at the default σ without a word.

    Parameters
    ----------
    table : Table
        The file.
    accepted : dict
        The reader's σ columns as it matches them (``key(name)``) → what to show (name and unit).
    what : str
        The file's kind, for the message ("tracker measurements").
    key : callable, optional
        How the reader matches a header name (default: stripped, lower case).

    Raises
    ------
    KincalInputError
        Naming the file, the header line and the column, and the accepted σ columns.
    """
    key = key or (lambda name: name.strip().lower())
    for name in table.header:
        k = key(name)
        if k in accepted or not UNCERTAINTY_LIKE.match(name.strip()):
            continue
        names = ", ".join(accepted.values())
        raise KincalInputError(f"column {name!r} reads as an uncertainty, but {what} take σ only from "
                               f"{names or 'no column'}", file=table.file, row=table.header_line, column=name,
                               hint="rename it to one of those, or remove it" if names else "remove it")


#: A header name with a unit in brackets or parentheses, ``X [mm]``, ``q1 (deg)``: group 1 the
#: name, group 2 the unit.
UNIT_SUFFIX = re.compile(r"(.*?)\s*[\[(]\s*([^\[\]()]*?)\s*[\])]\s*")


# --------------------------------------------------------------------------
# Argument checks and unit conversion
# --------------------------------------------------------------------------


def resolve_joint_types(n_joints, joint_types) -> tuple[int | None, tuple[str, ...] | None]:
    """Check a reader's `n_joints` and `joint_types` arguments against each other.

    Parameters
    ----------
    n_joints : int or None
        Number of joints the file must have, or None to take it from the file.
    joint_types : sequence of {'R', 'P'} or None
        Joint types (revolute, prismatic); they fix the number of joints.

    Returns
    -------
    n_joints : int or None
    joint_types : tuple of str or None
        Upper-case types, None if not given.

    Raises
    ------
    ValueError
        If `n_joints` is below 1, a type is unknown or the two disagree.
    """
    if n_joints is not None:
        n_joints = operator.index(n_joints)
        if n_joints < 1:
            raise ValueError(f"n_joints must be at least 1, got {n_joints}")
    if joint_types is None:
        return n_joints, None
    joint_types = tuple(joint_types)
    types = as_joint_types(joint_types, len(joint_types))
    if n_joints is not None and n_joints != len(types):
        raise ValueError(f"n_joints={n_joints} but {len(types)} joint types given")
    return len(types), types


def check_angle_unit(angle_unit: str) -> None:
    """Raise ValueError unless `angle_unit` is ``'deg'`` or ``'rad'``."""
    if angle_unit not in _ANGLE_UNITS:
        raise ValueError(f"angle_unit must be 'deg' or 'rad', got {angle_unit!r}")


def joint_values_to_internal(table, values, joint_cols, joint_types, angle_unit) -> np.ndarray:
    """Joint values read in file units turned into rad (revolute) and mm (prismatic).

    Parameters
    ----------
    table : Table
        The file, for error messages.
    values : numpy.ndarray, shape (N, n)
        The joint columns as read: revolute in `angle_unit`, prismatic in mm.
    joint_cols : list of Column
        The n joint columns.
    joint_types : sequence of {'R', 'P'}
    angle_unit : {'deg', 'rad'}

    Returns
    -------
    numpy.ndarray, shape (N, n)
        `values` itself for ``'rad'``, else a copy with the revolute columns in rad.

    Raises
    ------
    KincalInputError
        With ``'deg'``, if the revolute columns look like radians (rule in
        :func:`kincal.io.measurements.read_measurements`).
    """
    revolute = np.array([t == "R" for t in joint_types])
    if angle_unit == "rad":
        return values
    _check_not_radians(table, values, joint_cols, revolute)
    q = values.copy()
    q[:, revolute] = np.deg2rad(q[:, revolute])
    return q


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
# Columns
# --------------------------------------------------------------------------


def simple_columns(table: Table) -> dict[str, Column]:
    """Columns of the native formats, keyed by lower-case name."""
    entries = ((name.lower(), i, name, 1.0) for i, name in enumerate(table.header))
    return unique_columns(table, entries, lambda key: SIMPLE_KEYS.fullmatch(key) is not None)


def unique_columns(table: Table, entries, used) -> dict[str, Column]:
    """Map keys to columns; a repeated key is an error if ``used(key)``."""
    columns: dict[str, Column] = {}
    for key, index, name, factor in entries:
        if not key:
            continue
        first = columns.get(key)
        if first is None:
            columns[key] = Column(index, name, factor)
        elif used(key):
            raise KincalInputError(
                f"column {name!r} (column {index + 1}) duplicates column {first.name!r} (column {first.index + 1})",
                file=table.file,
                row=table.header_line,
                column=name,
                hint="rename or remove one of them",
            )
    return columns


_JOINT_ANGLE_UNITS = frozenset({"deg", "degree", "degrees", "°", "rad", "radian", "radians"})
_JOINT_LENGTH_UNITS = frozenset({"mm", "m", "cm", "in", "inch"})


def _check_joint_headers_have_no_units(table: Table, joint_types) -> None:
    """A joint header with a unit (``q1 [deg]``) is refused with what kincal expects, by joint type."""
    for name in table.header:
        m = UNIT_SUFFIX.fullmatch(name.strip())
        if m is None or not JOINT_COLUMN.fullmatch(m[1].strip().lower()):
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


def _named_joint_columns(table: Table, columns: dict[str, Column], names: JointNames) -> list[Column] | None:
    """The ``q_<joint name>`` columns in joint order, None when the table has none of them.

    A left-out optional joint's column is added to ``table`` (header and every record) with 0.
    """
    wanted = {NAMED_JOINT_PREFIX + n.lower(): i for i, n in enumerate(names.names)}
    named = {k: c for k, c in columns.items() if k.startswith(NAMED_JOINT_PREFIX)}
    if not any(k in wanted for k in named):
        return None
    numbered = [c for k, c in columns.items() if JOINT_COLUMN.fullmatch(k)]
    if numbered:
        raise KincalInputError(
            f"the file has joint columns by number ({numbered[0].name}) and by name "
            f"({next(c.name for k, c in named.items() if k in wanted)})",
            file=table.file, row=table.header_line, column=numbered[0].name,
            hint="use one way: q1..qN, or q_<joint name> for every joint")
    for key, column in named.items():
        if key not in wanted:
            raise KincalInputError(
                f"column {column.name!r} names no joint of the robot (its joints: {', '.join(names.names)})",
                file=table.file, row=table.header_line, column=column.name,
                hint="rename the column q_<joint name>, or remove it")
    found: list[Column] = []
    for key, i in wanted.items():
        column = named.get(key)
        if column is None and i in names.optional:
            column = Column(len(table.header), NAMED_JOINT_PREFIX + names.names[i])
            table.header.append(column.name)
            for _, fields in table.records:
                fields.append("0")
        elif column is None:
            raise KincalInputError(
                f"missing joint column {NAMED_JOINT_PREFIX + names.names[i]} (the file names its joint columns)",
                file=table.file, row=table.header_line, column=NAMED_JOINT_PREFIX + names.names[i],
                hint=f"add a column for every joint: {', '.join(NAMED_JOINT_PREFIX + n for n in names.names)}")
        found.append(column)
    return found


def joint_columns(table: Table, columns: dict[str, Column], n_joints: int | None,
                  joint_types=None, joint_names: JointNames | Sequence[str] | None = None) -> list[Column]:
    """The joint columns ``q1 … qN`` of a table, in joint order.

    With ``joint_names``, columns ``q_<joint name>`` (any letter case; a robot's joints, e.g. a URDF's
    ``q_shoulder_pan_joint``) are taken instead when the table has them: one per joint, except the
    ``optional`` ones of :class:`JointNames` (left out: 0); neither numbered joint columns nor a
    ``q_`` column of another name may be there too.

    Parameters
    ----------
    table : Table
    columns : dict of str to Column
        The table's columns by key (:func:`simple_columns`).
    n_joints : int or None
        Number of joint columns required; None takes every contiguous one.
    joint_types : sequence of {'R', 'P'}, optional
        Used only to word the error for a joint header with a unit.

    Raises
    ------
    KincalInputError
        No joint column, a gap (``q3`` without ``q2``), a leading zero (``q01``), a unit in a
        joint header, or a count other than `n_joints`; by name: a joint's column missing, a
        ``q_`` column naming no joint, numbered and named joint columns together.
    """
    if joint_names is not None:
        if not isinstance(joint_names, JointNames):
            joint_names = JointNames(tuple(joint_names))
        named = _named_joint_columns(table, columns, joint_names)
        if named is not None:
            return named
    _check_joint_headers_have_no_units(table, joint_types)
    found = {}
    for key, column in columns.items():
        match = JOINT_COLUMN.fullmatch(key)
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
        _raise_missing_columns(table, "missing required joint columns q1, q2, ...", "q1", JOINT_COLUMN.fullmatch)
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


def require_data_rows(table: Table) -> None:
    """Raise KincalInputError if the table has a header but no data rows."""
    if not table.records:
        raise KincalInputError(
            "file has a header but no data rows",
            file=table.file,
            row=table.header_line,
            hint="add at least one measured pose below the header",
        )


def required_columns(table: Table, columns: dict[str, Column], keys: Sequence[str]) -> list[Column]:
    """The columns named by `keys`, in that order.

    Raises
    ------
    KincalInputError
        Naming every missing key, and the delimiter when a header split at the wrong one is
        the cause.
    """
    missing = [key for key in keys if key not in columns]
    if missing:
        _raise_missing_columns(
            table,
            f"missing required column{'s' if len(missing) > 1 else ''} {', '.join(missing)}",
            missing[0],
            lambda token: token in missing,
        )
    return [columns[key] for key in keys]


def _raise_missing_columns(table: Table, message: str, column: str, wanted) -> None:
    """Raise for missing header columns, naming the delimiter when it is the cause.

    `wanted(token)` tells whether a lower-case name is one of the missing
    columns; a header field holding such a name among others means the
    fields are separated by something other than the detected delimiter.
    """
    hint = HEADER_HINT
    if table.delimiter is not None:
        merged = merged_header_field(table.header, wanted)
        if merged is not None:
            message += "; " + merged_header_text(table.delimiter, table.header_line, merged)
            hint = f"separate all column names and values with one delimiter ({DELIMITERS_TEXT})"
        elif len(table.header) == 1:
            message += f"; the header line has a single column {table.header[0]!r}"
            hint = f"separate the column names with {DELIMITERS_TEXT}"
    raise KincalInputError(message, file=table.file, row=table.header_line, column=column, hint=hint)


def optional_column_group(table, columns, keys, what) -> list[Column] | None:
    """The columns named by `keys` (e.g. ``qw, qx, qy, qz``), all or none.

    Returns
    -------
    list of Column or None
        None if the table has none of them.

    Raises
    ------
    KincalInputError
        If only some are present; `what` names the group in the message (``"quaternion"``).
    """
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


def unit_quaternions(table: Table, records, quat: np.ndarray, columns: list[Column]) -> np.ndarray:
    """Quaternions read from `columns` of `records`, checked to be of unit norm and normalized.

    Parameters
    ----------
    table : Table
    records : list of (int, list of str)
        The records `quat` was read from, for the line number of a bad one.
    quat : numpy.ndarray, shape (N, 4)
        Scalar first ``(qw, qx, qy, qz)``.
    columns : list of Column
        The four columns.

    Returns
    -------
    numpy.ndarray, shape (N, 4)
        Each divided by its norm.

    Raises
    ------
    KincalInputError
        If a norm differs from 1 by more than :data:`QUATERNION_NORM_TOLERANCE`.
    """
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


def positive_uncertainties(table: Table, records, values: np.ndarray, column: Column) -> np.ndarray:
    """`values` read from an uncertainty `column` (mm or rad) of `records`, checked to be positive.

    Raises
    ------
    KincalInputError
        Naming the first line whose value is not positive.
    """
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
