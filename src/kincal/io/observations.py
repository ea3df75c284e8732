"""Data files of the instruments beyond the tracker: joint columns plus each instrument's own columns.

A file has the controller joints ``q1 … qN`` — or ``q_<joint name>`` (the robot's joint names,
e.g. a URDF's), as tracker files take them (:func:`kincal.io.columns.joint_columns`) — (degrees for
revolute joints unless ``angle_unit='rad'``, mm for prismatic ones) and the columns its instrument declares
(:attr:`kincal.instruments.base.Observations.file_columns`, e.g. ``distance_mm, pivot[,
sigma_mm]`` for a ballbar). Which instrument a file holds is read from its columns: the one
registered instrument whose required columns are all there (``instrument=`` names it when
several fit). Tracker measurements keep their own reader (:mod:`kincal.io.measurements`).
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import KincalInputError
from ..instruments.base import INSTRUMENTS, Observations
from ..robots import Robot
from .columns import (
    check_angle_unit,
    joint_columns,
    joint_values_to_internal,
    positive_uncertainties,
    refuse_unread_uncertainties,
    require_data_rows,
    robot_joint_names,
    simple_columns,
)
from .table import Table, parse_groups, read_table

__all__ = ["read_observations", "observations_from_table", "instrument_of", "holds_observations"]


def _file_instruments() -> dict[str, type[Observations]]:
    return {name: cls for name, cls in INSTRUMENTS.items() if cls.file_columns}


def _missing(cls: type[Observations], keys: set[str]) -> list[str]:
    """The required columns of ``cls`` a header with the column ``keys`` lacks."""
    return [f.name for f in cls.file_columns if f.required and f.name not in keys]


def _describe(cls: type[Observations]) -> str:
    cols = ", ".join(c.name if c.required else f"[{c.name}]" for c in cls.file_columns)
    return f"{cls.instrument} ({cols})"


def instrument_of(table: Table, instrument: str | None = None) -> type[Observations]:
    """The instrument whose data ``table`` holds: ``instrument`` if given (its columns checked), else
    the one registered instrument whose required columns the header has.

    Raises
    ------
    KincalInputError
        No instrument's columns, several (name one), or an ``instrument`` the file does not fit.
    """
    keys = set(simple_columns(table))
    known = _file_instruments()
    if instrument is not None:
        cls = known.get(instrument)
        if cls is None:
            raise KincalInputError(f"unknown instrument {instrument!r}", file=table.file,
                                   hint=f"use one of {', '.join(known)}")
        candidates = [cls]
    else:
        candidates = [c for c in known.values() if not _missing(c, keys)]
    if len(candidates) > 1:
        raise KincalInputError(f"the columns fit several instruments: {', '.join(c.instrument for c in candidates)}",
                               file=table.file, row=table.header_line, hint="name it with --instrument")
    missing = _missing(candidates[0], keys) if candidates else []
    if not candidates or missing:
        what = (f"missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} of {candidates[0].instrument}"
                if candidates else "the columns are no instrument's")
        raise KincalInputError(what, file=table.file, row=table.header_line, column=missing[0] if missing else None,
                               hint="an instrument file has q1..qN (or q_<joint name>) and: "
                                    + "; ".join(_describe(c) for c in (candidates or known.values())))
    return candidates[0]


def _require_positive(table: Table, records, values: np.ndarray, column) -> None:
    """Refuse, naming the first line, a value of a ``positive`` column that is not above 0."""
    bad = np.flatnonzero(~(values > 0))
    if bad.size:
        line = records[bad[0]][0]
        raise KincalInputError(f"{column.name} must be positive, got {float(values[bad[0]])!r}", file=table.file,
                               row=line, column=column.name, hint="fix or remove the row")


def holds_observations(table: Table, instrument: str | None = None) -> bool:
    """Whether ``table`` (:func:`~kincal.io.table.read_table`) is an instrument's data file rather
    than tracker measurements: ``instrument`` is given, or the header has no ``x`` column and some
    instrument's required columns."""
    if instrument is not None:
        return True
    keys = set(simple_columns(table))
    return "x" not in keys and any(not _missing(c, keys) for c in _file_instruments().values())


def read_observations(path: str | os.PathLike, robot: Robot, instrument: str | None = None,
                      angle_unit: str = "deg", **context) -> Observations:
    """Read an instrument's data file for ``robot`` into its :class:`~kincal.instruments.base.Observations`.

    Parameters
    ----------
    path : str or path-like
        CSV file (or ``.xlsx`` workbook).
    robot : Robot
        The robot: its joint count and types, and its controller joint map (the file has the
        controller's joints; the observations hold the model's).
    instrument : str, optional
        The instrument's registered name; default: from the file's columns.
    angle_unit : {'deg', 'rad'}
        Unit of the revolute joint columns.
    **context
        Settings the file does not hold, each instrument taking those of its
        :attr:`~kincal.instruments.base.Observations.context_keys`: ``bar_length_mm`` (a ballbar's
        nominal length), ``camera`` (:class:`~kincal.instruments.camera.Camera`) and ``markers``
        (id → (3,) mm) for a camera file.

    Raises
    ------
    KincalInputError
        Naming the file, the line and the column: a malformed file, missing columns, a cell that is
        not a number, an empty id, a σ that is not positive, or values the instrument refuses.
    """
    return observations_from_table(read_table(path), robot, instrument, angle_unit, **context)


def observations_from_table(table: Table, robot: Robot, instrument: str | None = None,
                            angle_unit: str = "deg", **context) -> Observations:
    """:func:`read_observations` of a table already read (:func:`~kincal.io.table.read_table`)."""
    check_angle_unit(angle_unit)
    cls = instrument_of(table, instrument)
    columns = simple_columns(table)
    refuse_unread_uncertainties(table, {c.name.lower(): c.name for c in cls.file_columns if c.kind == "sigma"},
                                f"{cls.instrument} observations")
    joint_types = tuple(robot.model.joint_types)
    joint_cols = joint_columns(table, columns, len(joint_types), joint_types, robot_joint_names(robot))
    require_data_rows(table)
    records = table.records
    (q,) = parse_groups(table, records, joint_cols)
    q = robot.to_model_joints(joint_values_to_internal(table, q, joint_cols, joint_types, angle_unit))
    values: dict = {}
    for spec in cls.file_columns:
        col = columns.get(spec.name)
        if col is None:  # an optional column the file does not have
            if spec.kind == "sigma":
                values[spec.name] = np.full(len(records), cls.default_sigma)
            continue
        if spec.kind == "id":
            ids = tuple(fields[col.index].strip() for _, fields in records)
            for (line, _), text in zip(records, ids):
                if not text:
                    raise KincalInputError(f"empty {spec.name}", file=table.file, row=line, column=col.name,
                                           hint=f"give every row its {spec.name} id")
            values[spec.name] = ids
        else:
            (v,) = parse_groups(table, records, [col])
            v = v[:, 0]
            if spec.kind == "sigma":
                v = positive_uncertainties(table, records, v, col)
            elif spec.kind == "positive":
                _require_positive(table, records, v, col)
            values[spec.name] = v
    try:
        return cls.from_columns(q, values, **context)
    except ValueError as exc:
        raise KincalInputError(str(exc), file=table.file, hint=f"check the {cls.instrument} columns") from None
    except KincalInputError as exc:  # named here: the instrument does not know the file
        if exc.file is not None:
            raise
        raise KincalInputError(exc.message, file=table.file, hint=exc.hint) from None
