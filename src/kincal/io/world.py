"""Reference nests and world points: the files that tie a calibration to the cell's world frame.

* ``NESTS.csv`` (written by ``kincal import tracker``: the tracker points no joint row names, the
  reference nests): ``id, x_mm, y_mm, z_mm[, sigma_mm]`` in the **tracker frame**; ``sigma_mm``
  is the per-coordinate σ of the measurement (``U(95) / 2`` of the export).
* ``REF.csv`` (the cell's nominal coordinates, written by the user): ``id, x, y, z`` (mm, **world
  frame**; ``x_mm`` … also accepted) and an optional ``sigma`` / ``sigma_mm`` column, the σ of the
  nominal coordinates (a survey's), 0 if absent.

:func:`register_from_files` matches the two by id and fits ``world_T_tracker``
(:func:`kincal.calibration.world.register_world`); every problem is one
:class:`~kincal.errors.KincalInputError` naming the file and line.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..calibration.world import COLLINEAR_MM, WorldRegistration, collinear_spread, register_world
from ..errors import KincalInputError
from ..fileio import atomic_write_text
from .columns import refuse_unread_uncertainties
from .measurements import format_value
from .table import Column, name_key, parse_groups, read_table

__all__ = ["DEFAULT_NEST_SIGMA_MM", "Points", "nests_path_for", "read_points", "register_from_files", "write_nests"]

#: σ per coordinate (mm) of a measured nest whose file gives none (a tracker's ~10 µm at a few metres).
DEFAULT_NEST_SIGMA_MM = 0.01

_HINT = "columns: id, x, y, z (mm), optional sigma (mm)"


class Points(NamedTuple):
    """Named points of a file: ids, positions (N, 3) mm, σ (N,) mm or None, their lines and the file."""

    ids: list[str]
    xyz: np.ndarray
    sigma: np.ndarray | None
    lines: list[int]
    file: str


def nests_path_for(meas_path: str | Path) -> Path:
    """The companion nests file of a measurement file: ``MEAS.csv`` → ``MEAS.nests.csv``."""
    p = Path(meas_path)
    return p.with_name(p.stem + ".nests.csv")


def write_nests(path, ids, xyz_mm, sigma_mm=None) -> None:
    """Write ``NESTS.csv`` (module docstring): one nest a line, tracker frame, mm."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["id", "x_mm", "y_mm", "z_mm"] + ([] if sigma_mm is None else ["sigma_mm"]))
    for k, i in enumerate(ids):
        row = [i] + [format_value(float(v), "length") for v in xyz_mm[k]]
        if sigma_mm is not None:
            row.append(format_value(float(sigma_mm[k]), "length"))
        w.writerow(row)
    atomic_write_text(path, buf.getvalue())


def _point_key(name: str) -> str:
    """A points file's header name as its reader matches it (``X_mm`` → ``x``, ``Point ID`` → ``id``)."""
    k = name_key(name)
    k = k[:-2] if k.endswith("mm") and k[:-2] in ("x", "y", "z", "sigma") else k
    return "id" if k in ("point", "name", "pointname", "pointid") else k


def read_points(path, what: str) -> Points:
    """Read an ``id, x, y, z[, sigma]`` file (mm); ``what`` names it in messages ("world points", "nests").

    Raises
    ------
    KincalInputError
        Missing columns, no rows, a cell that is not a number, an empty or repeated id, σ ≤ 0.
    """
    table = read_table(path)
    keys: dict[str, Column] = {}
    for i, name in enumerate(table.header):
        keys.setdefault(_point_key(name), Column(i, name))
    refuse_unread_uncertainties(table, {"sigma": "sigma (mm; or sigma_mm)"}, what, _point_key)
    missing = [k for k in ("id", "x", "y", "z") if k not in keys]
    if missing:
        raise KincalInputError(f"{what}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}",
                               file=table.file, row=table.header_line, hint=_HINT)
    if not table.records:
        raise KincalInputError(f"{what}: no rows after the header", file=table.file, row=table.header_line,
                               hint="one point a line")
    xyz_cols = [keys[k] for k in "xyz"]
    sig_col = [keys["sigma"]] if "sigma" in keys else None
    xyz, sig = parse_groups(table, table.records, xyz_cols, sig_col)
    ids, lines, seen = [], [], {}
    for line, fields in table.records:
        pid = fields[keys["id"].index].strip()
        if not pid:
            raise KincalInputError(f"{what}: empty id", file=table.file, row=line, column=keys["id"].name,
                                   hint="give every point an id")
        if pid in seen:
            raise KincalInputError(f"{what}: id {pid!r} is given twice (also on line {seen[pid]})", file=table.file,
                                   row=line, column=keys["id"].name, hint="give every point a unique id")
        seen[pid] = line
        ids.append(pid)
        lines.append(line)
    sigma = None
    if sig is not None:
        sigma = sig[:, 0]
        bad = np.flatnonzero(~(sigma >= 0))
        if bad.size:
            raise KincalInputError(f"{what}: sigma {sigma[bad[0]]:g} is negative", file=table.file,
                                   row=lines[bad[0]], column=keys["sigma"].name, hint="σ in mm, ≥ 0")
    return Points(ids, xyz, sigma, lines, table.file)


def register_from_files(world_points, nests) -> WorldRegistration:
    """Match ``world_points`` (REF.csv, world frame) with ``nests`` (NESTS.csv, tracker frame) by id and
    fit ``world_T_tracker``.

    Every id of the world points must be a measured nest (nests the world file does not list are
    left out); at least three, not collinear. The pair's σ is the nest's (default
    :data:`DEFAULT_NEST_SIGMA_MM`) and the world point's in quadrature.

    Raises
    ------
    KincalInputError
        Naming the file and line: a bad file, an id that is not among the nests, fewer than three
        ids, collinear points.
    """
    world = read_points(world_points, "world points")
    measured = read_points(nests, "nests")
    index = {i: k for k, i in enumerate(measured.ids)}
    for pid, line in zip(world.ids, world.lines):
        if pid not in index:
            sample = ", ".join(measured.ids[:5]) + (", …" if len(measured.ids) > 5 else "")
            raise KincalInputError(f"world point {pid!r} is not among the nests measured in {measured.file} "
                                   f"({sample})", file=world.file, row=line,
                                   hint="use the nests' ids as the tracker export names them, or remove the row")
    if len(world.ids) < 3:
        raise KincalInputError(f"{len(world.ids)} world point(s); a frame needs at least 3 nests (4 or more give "
                               "a residual to check)", file=world.file, row=world.lines[-1],
                               hint="add nominal coordinates of more reference nests")
    k = [index[i] for i in world.ids]
    spread = min(collinear_spread(world.xyz), collinear_spread(measured.xyz[k]))
    if spread < COLLINEAR_MM:
        raise KincalInputError(f"the {len(world.ids)} world points lie on one line (RMS {spread:.3g} mm off it, "
                               f"below {COLLINEAR_MM:g} mm), so the rotation about it is not determined",
                               file=world.file, row=world.lines[-1],
                               hint="add a nest away from that line")
    s_nest = (np.full(len(k), DEFAULT_NEST_SIGMA_MM) if measured.sigma is None
              else np.where(measured.sigma[k] > 0, measured.sigma[k], DEFAULT_NEST_SIGMA_MM))
    s_world = np.zeros(len(k)) if world.sigma is None else world.sigma
    return register_world(world.ids, measured.xyz[k], world.xyz, np.hypot(s_nest, s_world),
                          world_points_file=world.file, nests_file=measured.file)
