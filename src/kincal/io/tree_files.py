"""The data files of a kinematic tree: which frame each file (or row) observes, as observation blocks.

``kincal calibrate A.csv B.csv --robot robot.urdf --frame-of A.csv=LINK_A --frame-of B.csv=LINK_B``
fits one tree (:func:`kincal.calibration.tree.calibrate_tree`): each file is tracker measurements
or any instrument's data file (:mod:`kincal.io.observations`), its joint columns those of the chain
from the URDF's base to its frame (``q_<joint>`` by name, or ``q1 … qN`` in chain order). A file
without ``--frame-of`` names its frame per row in a ``frame`` column: its rows are split into one
block per frame.

A file given ``--sensor-frame FILE=SENSOR_LINK`` (with ``--frame-of FILE=TARGET_LINK``) holds relative
poses (:class:`~kincal.instruments.relative_pose.RelativePoses`): per row the whole robot's joints
(``q_<joint>`` of both chains, by URDF name; shared joints once) and the target frame's pose measured
in the sensor frame, in the tracker-measurement columns ``x, y, z`` (mm) and optionally
``qw, qx, qy, qz`` (without them: positions only), ``sigma_p`` (mm), ``sigma_r`` (rad).

``--rig-of FILE=NAME`` names the rig (tracker frame) a tracker file was measured in
(:func:`parse_rigs`; :mod:`kincal.calibration.tree_rigs`): files without it share the default rig.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..calibration.identify import Weights, get_error_model
from ..errors import KincalInputError
from ..instruments import RelativePoses, TrackerObservations
from ..instruments.base import Observations
from ..robots import Robot
from .columns import robot_joint_names, simple_columns
from .measurements import measurements_from_table
from .observations import holds_observations, instrument_of, observations_from_table
from .table import Table, read_table
from .urdf import tree_robots

__all__ = ["FRAME_COLUMN", "TreeData", "parse_frame_of", "parse_sensor_frames", "parse_rigs", "frame_tables",
           "read_tree_data"]

#: The column that names, per row, the frame a row observes.
FRAME_COLUMN = "frame"


@dataclass(frozen=True)
class TreeData:
    """What a tree's files hold: the frames (in order of first appearance), one robot per frame,
    and per block its frame, its file (``FILE`` or ``FILE[frame=LINK]`` for a split file), the block and
    its rig (``--rig-of``; None: the default)."""

    frames: tuple[str, ...]
    robots: tuple[Robot, ...]
    blocks: tuple[Observations, ...]
    block_frames: tuple[str, ...]
    sources: tuple[str, ...]
    rigs: tuple[str | None, ...] = ()


def parse_frame_of(values: Sequence[str], paths: Sequence[str], option: str = "--frame-of",
                   example: str = "left.csv=hand_left_link") -> dict[str, str]:
    """``--frame-of FILE=LINK`` values → {path as given: link}; FILE may be any spelling of an input's path.
    ``option``, ``example``: another ``FILE=VALUE`` option's name and example, for its messages.

    Raises
    ------
    KincalInputError
        A value not ``FILE=VALUE``, a file that is none of ``paths``, a file named twice.
    """
    by_real = {str(Path(p).expanduser().resolve()): str(p) for p in paths}
    what = option.lstrip("-").split("-")[0]  # frame, sensor, rig
    out: dict[str, str] = {}
    for v in values:
        file, sep, link = str(v).rpartition("=")
        if not sep or not file or not link.strip():
            raise KincalInputError(f"{option} {v!r}: expected FILE={'NAME' if option == '--rig-of' else 'LINK'}",
                                   key=option, hint=f"e.g. {option} {example}")
        key = by_real.get(str(Path(file).expanduser().resolve()))
        if key is None:
            raise KincalInputError(f"{option} {v}: {file} is none of the command's data files", key=option,
                                   hint="name a calibration or --validate file")
        if key in out:
            raise KincalInputError(f"{option} names {file} twice", key=option, hint=f"one {what} per file")
        out[key] = link.strip()
    return out


def parse_rigs(values: Sequence[str], paths: Sequence[str], sensor_of: dict[str, str]) -> dict[str, str]:
    """``--rig-of FILE=NAME`` values → {path as given: rig name}: FILE was measured in the tracker frame
    NAME (files of one name share it; a file without shares the default rig).

    Raises
    ------
    KincalInputError
        As :func:`parse_frame_of`; a relative-pose file (``--sensor-frame``: it sees no world, so no rig).
    """
    out = parse_frame_of(values, paths, "--rig-of", "right.csv=moved")
    for path, rig in out.items():
        if path in sensor_of:
            raise KincalInputError(f"--rig-of {path}={rig}: {path} holds relative poses (--sensor-frame), which see "
                                   "no world, so have no rig", key="--rig-of",
                                   hint="give --rig-of to tracker-measurement files only")
    return out


def parse_sensor_frames(values: Sequence[str], paths: Sequence[str], frame_of: dict[str, str]) -> dict[str, str]:
    """``--sensor-frame FILE=LINK`` values → {path as given: sensor link}: FILE's poses are of its
    ``--frame-of`` link measured in LINK's frame (a camera on the robot).

    Raises
    ------
    KincalInputError
        As :func:`parse_frame_of`; a file without ``--frame-of`` (its target), a sensor link that is
        also the target.
    """
    out = parse_frame_of(values, paths, "--sensor-frame", "cam.csv=head_2_link")
    for path, link in out.items():
        v = f"{path}={link}"
        if path not in frame_of:
            raise KincalInputError(f"--sensor-frame {v}: which link does the sensor see? {path} has no --frame-of",
                                   key="--sensor-frame", hint=f"add --frame-of {path}=TARGET_LINK")
        if frame_of[path] == link:
            raise KincalInputError(f"--sensor-frame {v}: the sensor and the target are the same link {link!r}",
                                   key="--sensor-frame", hint="the sensor is on one link, what it sees on another")
    return out


def _frame_index(table: Table) -> int | None:
    for i, h in enumerate(table.header):
        if h.strip().lower() == FRAME_COLUMN:
            return i
    return None


def frame_tables(paths: Sequence[str], frame_of: dict[str, str]) -> list[tuple[str, str, Table]]:
    """``(source, frame, table)`` per block: a file with ``--frame-of`` whole, a file with a ``frame``
    column split by it (its column left out), in file order, frames in order of first appearance.

    Raises
    ------
    KincalInputError
        A file with neither, or with an empty frame cell (naming its line).
    """
    out = []
    for p in paths:
        table = read_table(p)
        col = _frame_index(table)
        if str(p) in frame_of:
            out.append((str(p), frame_of[str(p)], table if col is None else _without(table, col, table.records)))
            continue
        if col is None:
            raise KincalInputError("which frame does this file observe? a tree's files need --frame-of FILE=LINK "
                                   f"or a '{FRAME_COLUMN}' column", file=str(p),
                                   hint=f"add --frame-of {p}=LINK (a link of the URDF)")
        groups: dict[str, list] = {}
        for line, fields in table.records:
            f = fields[col].strip() if col < len(fields) else ""
            if not f:
                raise KincalInputError(f"empty '{FRAME_COLUMN}' cell", file=str(p), row=line,
                                       hint="name the frame (a link of the URDF) on every row")
            groups.setdefault(f, []).append((line, fields))
        for f, recs in groups.items():
            out.append((f"{p}[frame={f}]", f, _without(table, col, recs)))
    return out


def _without(table: Table, col: int, records) -> Table:
    """The table's ``records`` without column ``col``."""
    keep = [i for i in range(len(table.header)) if i != col]
    return replace(table, header=[table.header[i] for i in keep],
                   records=[(line, [fields[i] for i in keep if i < len(fields)]) for line, fields in records])


def _drop_joints(table: Table, joints: set[str]) -> Table:
    """The table without the ``q_<joint>`` columns (a unit after the name allowed) of ``joints``."""
    names = {f"q_{j}".lower() for j in joints}
    drop = [i for i, h in enumerate(table.header) if re.split(r"\s*[\[(]", h.strip(), maxsplit=1)[0].lower() in names]
    for i in sorted(drop, reverse=True):
        table = _without(table, i, table.records)
    return table


def _block(table: Table, robot: Robot, error_model: str | None, angle_unit: str) -> Observations:
    if holds_observations(table):
        return observations_from_table(table, robot, None, angle_unit)
    if "x" not in simple_columns(table):
        instrument_of(table)  # neither tracker measurements nor an instrument's: its error lists both
    m = robot.model_measurements(measurements_from_table(table, robot.n_joints, robot.model.joint_types,
                                                         angle_unit, robot_joint_names(robot)))
    em = error_model or ("pose" if m.full_pose else "position")
    try:
        return TrackerObservations(m, Weights.from_measurements(m).sigma_p, Weights.from_measurements(m).sigma_r,
                                   get_error_model(em))
    except ValueError as exc:
        raise KincalInputError(str(exc), file=table.file, hint="use --error-model position") from None


def _chain_measurements(table: Table, robot: Robot, every: set[str], angle_unit: str):
    t = _drop_joints(table, every - set(robot.joint_names))
    return robot.model_measurements(measurements_from_table(t, robot.n_joints, robot.model.joint_types, angle_unit,
                                                            robot_joint_names(robot)))


def _relative_block(table: Table, robots: dict, order: list[str], sensor: str, target: str,
                    angle_unit: str) -> RelativePoses:
    """A relative-pose file's block: both chains' joints of each row as tree rows (one per frame)."""
    tree_joints = list(dict.fromkeys(j for f in order for j in robots[f].joint_names))
    every = set(tree_joints)
    have = {re.split(r"\s*[\[(]", h.strip(), maxsplit=1)[0].lower() for h in table.header}
    missing = [j for f in (sensor, target) for j in robots[f].joint_names if f"q_{j}".lower() not in have]
    if missing:
        raise KincalInputError(f"missing column q_{missing[0]}: a relative-pose file names each joint of both chains "
                               f"({sensor} and {target}) by its URDF name", file=table.file, row=table.header_line,
                               hint="name the joint columns q_<joint>, one per joint, shared joints once")
    Q = None
    for f in (sensor, target):
        m = _chain_measurements(table, robots[f], every, angle_unit)
        Q = np.zeros((m.n_poses, len(tree_joints))) if Q is None else Q
        Q[:, [tree_joints.index(j) for j in robots[f].joint_names]] = m.q
    rows = np.stack([np.column_stack([Q, np.full(len(Q), float(order.index(f)))]) for f in (sensor, target)], axis=1)
    w = Weights.from_measurements(m)
    try:
        return RelativePoses.from_quaternions(rows, m.position, m.quaternion, w.sigma_p, w.sigma_r)
    except ValueError as exc:
        raise KincalInputError(str(exc), file=table.file, hint="check the pose columns") from None


def read_tree_data(urdf: str, paths: Sequence[str], frame_of: dict[str, str], error_model: str | None = None,
                   angle_unit: str = "rad", frames: Sequence[str] = (), sensor_of: dict[str, str] | None = None,
                   rig_of: dict[str, str] | None = None) -> TreeData:
    """The tree of ``urdf`` whose frames the files observe, and their blocks.

    ``frames``: frames the tree must have besides the files' (a --validate file's frames are the
    calibration's: pass those). ``sensor_of``: file → sensor link for files of relative poses
    (:func:`parse_sensor_frames`); such a block observes its sensor's frame and its ``--frame-of`` link,
    its frame in :attr:`TreeData.block_frames` None. ``rig_of``: file → rig name (:func:`parse_rigs`), each
    block of the file in that rig. Raises :class:`~kincal.errors.KincalInputError` as :func:`frame_tables`,
    :func:`kincal.io.urdf.tree_robots` and the file readers.
    """
    sensor_of, rig_of = sensor_of or {}, rig_of or {}
    tables = frame_tables(paths, frame_of)
    for link in dict.fromkeys(sensor_of.values()):
        try:
            tree_robots(urdf, [link])
        except KincalInputError as exc:
            raise KincalInputError(exc.message.replace("--frame-of", "--sensor-frame"), file=exc.file,
                                   hint=exc.hint) from None
    order = list(dict.fromkeys([*frames, *(x for s, f, _ in tables for x in ((sensor_of[s], f) if s in sensor_of
                                                                            else (f,)))]))
    robots = dict(zip(order, tree_robots(urdf, order)))
    every = {j for r in robots.values() for j in r.joint_names}
    # a file split by its frame column has the columns of every frame's joints: each block keeps its chain's
    tables = [(s, f, _drop_joints(t, every - set(robots[f].joint_names)) if s.endswith("]") else t)
              for s, f, t in tables]
    blocks = tuple(_relative_block(t, robots, order, sensor_of[s], f, angle_unit) if s in sensor_of
                   else _block(t, robots[f], error_model, angle_unit) for s, f, t in tables)
    return TreeData(tuple(order), tuple(robots[f] for f in order), blocks,
                    tuple(None if s in sensor_of else f for s, f, _ in tables), tuple(s for s, _, _ in tables),
                    tuple(rig_of.get(p) for s, _, _ in tables for p in (s.partition("[frame=")[0],)))
