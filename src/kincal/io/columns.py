"""The column schema of kincal's table files: joint columns (numbering, no units in their
headers, the radians check), required and optional column groups, and the checks of
quaternion and uncertainty columns.
"""

from __future__ import annotations

import operator
import re
from typing import Sequence

import numpy as np

from kincal.errors import KincalInputError
from kincal.measurements.container import _joint_type_tuple

from .table import _DELIMITERS_TEXT, _SIMPLE_KEYS, _Column, _merged_header_field, _merged_header_text, _Table

__all__ = ["QUATERNION_NORM_TOLERANCE"]

#: Largest accepted deviation of a quaternion's norm from 1.
QUATERNION_NORM_TOLERANCE = 1e-3

# Radians-in-a-degree-column detection, see _check_not_radians.
_RADIANS_MAX_ABS = 6.3
_RADIANS_MIN_POSES = 5
_RADIANS_MIN_RANGE = 0.5

_ANGLE_UNITS = ("deg", "rad")

_HEADER_HINT = "the first line that is not a comment must be the header; put '#' in front of any lines above it"

_JOINT_COLUMN = re.compile(r"q(\d+)", re.ASCII)

_UNIT_SUFFIX = re.compile(r"(.*?)\s*[\[(]\s*([^\[\]()]*?)\s*[\])]\s*")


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


def _joint_values_to_internal(table, values, joint_cols, joint_types, angle_unit) -> np.ndarray:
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


def _simple_columns(table: _Table) -> dict[str, _Column]:
    """Columns of the native formats, keyed by lower-case name."""
    entries = ((name.lower(), i, name, 1.0) for i, name in enumerate(table.header))
    return _unique_columns(table, entries, lambda key: _SIMPLE_KEYS.fullmatch(key) is not None)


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
