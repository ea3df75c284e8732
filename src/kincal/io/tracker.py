"""Laser-tracker point exports: read and joined with the robot's joint file by point name (or row order)."""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from kincal.errors import KincalInputError
from kincal.kinematics.transforms import matrix_to_quat, rotx, roty, rotz
from kincal.measurements import Measurements

from .columns import (
    UNIT_SUFFIX,
    check_angle_unit,
    joint_columns,
    joint_values_to_internal,
    optional_column_group,
    positive_uncertainties,
    require_data_rows,
    required_columns,
    resolve_joint_types,
    simple_columns,
    unique_columns,
    unit_quaternions,
)
from .table import TRACKER_KEYS, Column, Table, gc_paused, name_key, parse_groups, read_table

__all__ = ["EULER_CONVENTIONS", "PointRef", "TrackerImport", "import_tracker_export", "read_tracker_export"]

_LENGTH_UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "inch": 25.4}
_ANGLE_UNITS = {"deg": np.pi / 180.0, "degree": np.pi / 180.0, "degrees": np.pi / 180.0, "°": np.pi / 180.0,
                "rad": 1.0, "radian": 1.0, "radians": 1.0}
#: Header names (normalized) of Euler-angle orientation columns, by the axis they turn about.
_EULER_KEYS = {"rx": 0, "ry": 1, "rz": 2, "rotx": 0, "roty": 1, "rotz": 2}
#: Quaternion columns named by component instead of Q0..Q3 (scalar first either way).
_QUATERNION_ALIASES = ("qw", "qx", "qy", "qz")


def _fixed_xyz(a):
    return rotz(a[:, 2]) @ roty(a[:, 1]) @ rotx(a[:, 0])


def _moving_xyz(a):
    return rotx(a[:, 0]) @ roty(a[:, 1]) @ rotz(a[:, 2])


#: How Rx, Ry, Rz columns turn into a rotation (tracker frame ← target frame), by ``euler`` name:
#: ``fixed-xyz`` turns by Rx about the tracker's x axis, then Ry about its y axis, then Rz about its
#: z axis, R = Rz·Ry·Rx (roll-pitch-yaw, the convention of kincal's robot files); ``moving-xyz``
#: turns about the target's own axes as they move, x then y' then z'', R = Rx·Ry·Rz. ``ignore``
#: imports positions only (an explicit choice, named in a warning).
EULER_CONVENTIONS = {"fixed-xyz": _fixed_xyz, "moving-xyz": _moving_xyz, "ignore": None}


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
    notes: tuple[str, ...] = ()
    nest_mm: np.ndarray | None = None
    nest_sigma_mm: np.ndarray | None = None

    @property
    def nests(self) -> tuple[list[str], np.ndarray, np.ndarray | None]:
        """The reference nests: the named tracker points without a pose (``points_without_pose``), their
        positions (N, 3) mm in the tracker frame and per-coordinate σ (U(95) / 2, None without the column)."""
        names = [p.name for p in self.points_without_pose if p.name]
        xyz = np.zeros((0, 3)) if self.nest_mm is None else self.nest_mm
        return names, xyz, self.nest_sigma_mm

    def warnings(self) -> list[str]:
        """One line per kind of unmatched row, naming every one of them (after ``notes``: columns of the
        tracker file that were not imported, and why)."""
        lines = list(self.notes)
        for refs, what in (
            (self.points_without_pose, "tracker point{s} without a pose in the joint file, not imported"),
            (self.poses_without_point, "joint row{s} without a tracker point, not imported"),
        ):
            if refs:
                text = what.format(s="s" if len(refs) > 1 else "")
                lines.append(f"{refs[0].file}: {len(refs)} {text}: {', '.join(map(str, refs))}")
        return lines


@gc_paused()
def read_tracker_export(
    tracker_path: str | os.PathLike,
    joints_path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
    euler: str | None = None,
    joint_names=None,
) -> Measurements:
    """Read a laser-tracker point export together with the robot's joint file.

    The poses are :func:`import_tracker_export`'s ``measurements``; joint
    rows without a tracker point are left out with a :class:`UserWarning`
    naming them (use :func:`import_tracker_export` for the lists).
    Parameters, return value and errors are those of
    :func:`import_tracker_export`.
    """
    result = import_tracker_export(tracker_path, joints_path, n_joints, joint_types, angle_unit, euler, joint_names)
    for line in result.notes:
        warnings.warn(line, UserWarning, stacklevel=2)
    if result.poses_without_point:
        warnings.warn(result.warnings()[-1], UserWarning, stacklevel=2)
    return result.measurements


def import_tracker_export(
    tracker_path: str | os.PathLike,
    joints_path: str | os.PathLike,
    n_joints: int | None = None,
    joint_types: Sequence[str] | None = None,
    angle_unit: str = "deg",
    euler: str | None = None,
    joint_names=None,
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
                         scalar first (all four or none); also named
                         Qw, Qx, Qy, Qz
    Rx, Ry, Rz           optional orientation as Euler angles (also RotX …),
                         ``[deg]`` (the default) or ``[rad]``: imported only
                         with ``euler`` naming their convention
                         (:data:`EULER_CONVENTIONS`); without it the file is
                         refused, never read as position-only
    ===================  ====================================================

    With both quaternion and Euler columns the quaternions are the orientation
    and the Euler columns are named in a warning (``notes``); ``euler`` must
    not be given then.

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
    euler : {'fixed-xyz', 'moving-xyz', 'ignore'}, optional
        Convention of the tracker file's Rx, Ry, Rz columns (:data:`EULER_CONVENTIONS`);
        ``ignore`` imports positions only. Required when the file has them and no quaternion.
    joint_names : JointNames or sequence of str, optional
        The robot's joint names: the joint file's ``q_<joint name>`` columns are then read instead of
        ``q1 … qN`` (:func:`kincal.io.columns.joint_columns`, as tracker measurement files take them).

    Returns
    -------
    TrackerImport
        ``measurements``: the matched poses in the order of the joint file,
        positions in mm in the tracker frame; ``source`` is the tracker file,
        ``rows`` its line numbers and ``names`` the point names (None when
        neither file names its rows).  Plus the unmatched rows of each file
        and ``notes`` on orientation columns not imported.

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
    n_joints, joint_types = resolve_joint_types(n_joints, joint_types)
    check_angle_unit(angle_unit)

    tracker = read_table(tracker_path)
    tracker_cols = _tracker_columns(tracker)
    position_cols = required_columns(tracker, tracker_cols, ("x", "y", "z"))
    quat_cols = optional_column_group(tracker, tracker_cols, ("q0", "q1", "q2", "q3"), "quaternion")
    aliases = _quaternion_alias_columns(tracker)
    if quat_cols is None and aliases:
        quat_cols = optional_column_group(tracker, aliases, _QUATERNION_ALIASES, "quaternion")
    euler_cols, convert_euler, notes = _euler_columns(tracker, euler, quat_cols)
    uncertainty_col = tracker_cols.get("u(95)") or tracker_cols.get("u95")
    tracker_name = _name_column(tracker)

    joints = read_table(joints_path)
    joint_cols = joint_columns(joints, simple_columns(joints), n_joints, None, joint_names)
    joint_types = joint_types or ("R",) * len(joint_cols)
    joints_name = _name_column(joints)

    require_data_rows(tracker)
    require_data_rows(joints)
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

    (q,) = parse_groups(joints, joint_records, joint_cols)
    q = joint_values_to_internal(joints, q, joint_cols, joint_types, angle_unit)
    position, quat, uncertainty, angles = parse_groups(
        tracker,
        tracker_records,
        position_cols,
        quat_cols,
        None if uncertainty_col is None else [uncertainty_col],
        euler_cols if convert_euler is not None else None,
    )
    position = position * np.array([c.factor for c in position_cols])
    if quat is not None:
        quat = unit_quaternions(tracker, tracker_records, quat, quat_cols)
    elif angles is not None:
        quat = matrix_to_quat(convert_euler(angles * np.array([c.factor for c in euler_cols])))
    sigma_p = None
    if uncertainty is not None:
        sigma_p = positive_uncertainties(tracker, tracker_records, uncertainty[:, 0], uncertainty_col)
        sigma_p = sigma_p * uncertainty_col.factor / 2.0
    names = None
    if tracker_name is not None:
        names = [fields[tracker_name.index] for _, fields in tracker_records]
    elif joints_name is not None:
        names = [fields[joints_name.index] for _, fields in joint_records]
    nest_mm = nest_sigma = None
    named_refs = {p.name for p in points_without_pose if p.name}
    if named_refs:  # the reference nests: kept for the world frame (kincal.io.world)
        nest_records = [r for r in tracker.records if r[1][tracker_name.index] in named_refs]
        nest_mm, nest_u = parse_groups(tracker, nest_records, position_cols,
                                       None if uncertainty_col is None else [uncertainty_col])
        nest_mm = nest_mm * np.array([c.factor for c in position_cols])
        if nest_u is not None:
            nest_sigma = positive_uncertainties(tracker, nest_records, nest_u[:, 0], uncertainty_col)
            nest_sigma = nest_sigma * uncertainty_col.factor / 2.0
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
    return TrackerImport(measurements, joined_by, tuple(points_without_pose), tuple(poses_without_point),
                         tuple(notes), nest_mm, nest_sigma)


def _quaternion_alias_columns(table: Table) -> dict[str, Column]:
    """Qw, Qx, Qy, Qz columns of a tracker export, keyed ``qw`` … ``qz``."""
    found = {}
    for i, name in enumerate(table.header):
        key = name_key(name)
        if key in _QUATERNION_ALIASES and key not in found:
            found[key] = Column(i, name)
    return found


def _euler_columns(table: Table, euler: str | None, quat_cols) -> tuple[list[Column] | None, object, list[str]]:
    """The Rx, Ry, Rz columns (factor: their unit to rad), the function turning them into rotations
    (None: not imported) and the warning lines, after checking them against ``euler``."""
    if euler is not None and euler not in EULER_CONVENTIONS:
        raise ValueError(f"euler must be one of {', '.join(EULER_CONVENTIONS)}, got {euler!r}")
    cols: dict[int, Column] = {}
    for i, name in enumerate(table.header):
        match = UNIT_SUFFIX.fullmatch(name)
        key, unit = (name_key(match[1]), match[2]) if match else (name_key(name), None)
        axis = _EULER_KEYS.get(key)
        if axis is None or axis in cols:
            continue
        factor = _ANGLE_UNITS.get((unit or "deg").strip().lower())
        if factor is None:
            raise KincalInputError(f"unknown angle unit {unit!r}", file=table.file, row=table.header_line, column=name,
                                   hint="use [deg] or [rad] (no unit means degrees)")
        cols[axis] = Column(i, name, factor)
    choices = " or ".join(f"--euler {k}" for k in EULER_CONVENTIONS if k != "ignore")
    if not cols:
        if euler is not None:
            raise KincalInputError(f"--euler {euler}: the tracker file has no Rx, Ry, Rz columns", file=table.file,
                                   row=table.header_line, hint="drop --euler")
        return None, None, []
    first = cols[min(cols)]
    if len(cols) < 3:
        missing = ", ".join("R" + "xyz"[a] for a in range(3) if a not in cols)
        raise KincalInputError(f"orientation columns Rx, Ry, Rz must be given together; missing {missing}",
                               file=table.file, row=table.header_line, column=first.name,
                               hint="add the missing column(s) or remove the others")
    ordered = [cols[a] for a in range(3)]
    names = ", ".join(c.name for c in ordered)
    if quat_cols is not None:
        if euler is not None:
            raise KincalInputError(f"--euler {euler}: the tracker file gives the orientation twice, as a quaternion "
                                   f"({', '.join(c.name for c in quat_cols)}) and as Euler angles ({names})",
                                   file=table.file, row=table.header_line, column=first.name,
                                   hint="drop --euler to use the quaternion")
        return None, None, [f"{table.file}: columns {names} not imported: the orientation is read from the "
                            f"quaternion ({', '.join(c.name for c in quat_cols)})"]
    if euler is None:
        raise KincalInputError(f"orientation columns {names} (Euler angles) found, but not their convention",
                               file=table.file, row=table.header_line, column=first.name,
                               hint=f"give {choices} (docs/file-formats.md), or --euler ignore to import "
                                    "positions only")
    if EULER_CONVENTIONS[euler] is None:
        return ordered, None, [f"{table.file}: columns {names} not imported (--euler ignore): position-only poses"]
    return ordered, EULER_CONVENTIONS[euler], []


def _tracker_columns(table: Table) -> dict[str, Column]:
    """Columns of a tracker export, keyed by normalized name without unit.

    Length columns (X, Y, Z, U(95), U95) get the factor converting their
    bracketed unit to mm.
    """
    length_keys = TRACKER_KEYS - {"q0", "q1", "q2", "q3"}
    entries = []
    for i, name in enumerate(table.header):
        match = UNIT_SUFFIX.fullmatch(name)
        if match and name_key(match[1]) in length_keys:
            key, unit = name_key(match[1]), match[2]
        else:
            key, unit = name_key(name), None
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
    return unique_columns(table, entries, lambda key: key in TRACKER_KEYS)


def _name_column(table: Table) -> Column | None:
    """The point-name column (Point, Point Name, Name, Point ID, ID), if any."""
    keys = {name_key(name): Column(i, name) for i, name in reversed(list(enumerate(table.header)))}
    for key in ("point", "pointname", "name", "pointid", "id"):
        if key in keys:
            return keys[key]
    return None


def _join_by_name(tracker: Table, tracker_name: Column, joints: Table, joints_name: Column):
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


def _sample_names(table: Table, column: Column, count: int = 3) -> str:
    names = [fields[column.index] for _, fields in table.records if fields[column.index]]
    if not names:
        return "all empty"
    shown = ", ".join(repr(n) for n in names[:count])
    return shown + (f", … ({len(names)} names)" if len(names) > count else "")
