"""Robot programs: find their Cartesian and joint targets and rewrite them compensated.

One module per dialect (:mod:`.rapid`, :mod:`.krl`, :mod:`.urscript`, :mod:`.fanuc_tp`,
:mod:`.val3`, :mod:`.inform`) parses a program into
:class:`ProgramTarget` objects and describes itself with a :class:`Dialect` entry, registered
below in :data:`DIALECTS` (:mod:`.registry`); :func:`filter_program` (in :mod:`.base`) compensates
the targets with any compensator (:class:`IdentityCompensator`, :class:`CalibrationCompensator`) and
substitutes the new numbers into exactly their spans. Conventions: ``docs/programs.md``.

>>> from kincal.io.calfile import load_calibration               # doctest: +SKIP
>>> cal = load_calibration("CAL.json")
>>> parsed = parse_program_file("weld.mod", cal.nominal_robot)
>>> text, encoding = read_program("weld.mod")
>>> res = filter_program(text, parsed, CalibrationCompensator(cal))
>>> res.text  # the compensated module
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import KincalInputError
from ...fileio import read_input
from ...robots import Robot
from . import fanuc_tp, inform, krl, rapid, urscript, val3
from .base import (
    CARTESIAN,
    JOINT,
    CompensatorAnswer,
    FilterResult,
    IdentityCompensator,
    ParsedProgram,
    ProgramTarget,
    Span,
    filter_program,
)
from .cell import CellData, CellEntry, load_cell, read_cell_file
from .compensation import CalibrationCompensator
from .registry import DIALECTS, Dialect, dialect_for_extension, get_dialect, register_dialect, unregister_dialect

#: Largest program read, bytes: controller programs are at most a few MB.
MAX_PROGRAM_BYTES = 100_000_000

__all__ = [
    "CARTESIAN", "JOINT", "DIALECTS", "Dialect", "register_dialect", "unregister_dialect", "get_dialect",
    "Span", "ProgramTarget", "ParsedProgram", "CompensatorAnswer", "FilterResult", "IdentityCompensator",
    "CalibrationCompensator", "filter_program", "dialect_of", "read_program", "parse_program", "parse_program_file",
    "companion_of", "CellData", "CellEntry", "load_cell", "read_cell_file", "program_root_T_base",
]

# The built-in dialects, in the order --dialect lists them. A new dialect: its module, and a line here.
register_dialect(rapid.DIALECT)
register_dialect(krl.DIALECT)
register_dialect(urscript.DIALECT)
register_dialect(fanuc_tp.DIALECT)
register_dialect(val3.DIALECT)
register_dialect(inform.DIALECT)


def dialect_of(path: str | Path, dialect: str | None = None) -> str:
    """The dialect named, or the one the file extension implies (see :data:`DIALECTS`)."""
    if dialect is not None:
        return get_dialect(dialect).name
    ext = Path(path).suffix.lower()
    found = dialect_for_extension(ext)
    if found is None:
        raise KincalInputError(f"cannot tell the program dialect from the extension {ext or '(none)'!r}",
                               file=str(path), hint=f"pass --dialect {'|'.join(DIALECTS)}")
    return found.name


def read_program(path: str | Path) -> tuple[str, str]:
    """The text of a program file and its encoding; line endings kept as they are (CRLF stays CRLF).

    Write the filtered text back with the same encoding to keep every other byte.

    Raises
    ------
    KincalInputError
        Missing, binary (e.g. a compressed .urp) or not text.
    """
    p = Path(path)
    try:
        raw = read_input(p, MAX_PROGRAM_BYTES, "a robot program", text=False)  # NULs are diagnosed below
    except FileNotFoundError:
        raise KincalInputError("file not found", file=str(p), hint="check the path") from None
    except IsADirectoryError:
        raise KincalInputError("is a folder, not a program file", file=str(p)) from None
    if raw[:2] == b"\x1f\x8b" or b"\x00" in raw:
        raise KincalInputError("binary file, not a program text", file=str(p),
                               hint="a PolyScope .urp is compressed: export the program as a .script")
    try:
        return raw.decode("utf-8"), "utf-8"
    except UnicodeDecodeError:
        # Controllers write Latin-1 comments; every byte is valid Latin-1, so this round-trips.
        return raw.decode("latin-1"), "latin-1"


def companion_of(path: str | Path, dialect: str | None = None) -> Path | None:
    """The file read with ``path`` (a KRL module's prog.src ↔ prog.dat) when it exists next to it.

    ``dialect`` defaults to the one the extension implies; None when that dialect's programs are one
    file or the extension implies none (see :attr:`Dialect.companions`).
    """
    d = get_dialect(dialect) if dialect is not None else dialect_for_extension(Path(path).suffix)
    return d.companion_of(path) if d is not None else None


def parse_program(text: str, dialect: str, robot: Robot, file: str = "<program>", *,
                  companion: tuple[str, str] | None = None, default_tool: np.ndarray | None = None,
                  cell: CellData | None = None,
                  options: dict | None = None) -> ParsedProgram:
    """Parse program ``text`` of ``dialect`` for ``robot`` (the controller's nominal robot).

    ``default_tool`` (4, 4, mm) is the TCP, in the controller's flange frame, of moves whose tool
    the program names without values; ``companion`` is a KRL module's other file ``(text, name)``;
    ``cell`` the tools and frames kept outside the program (``--tools`` / ``--frames``,
    :func:`load_cell`), for the dialects that take them (:attr:`Dialect.cell`).
    ``options`` the dialect's own parameters (:attr:`Dialect.options`, e.g. INFORM's
    ``pulses_per_degree``), None values left out.
    """
    d = DIALECTS.get(dialect)
    vendor = d.vendor if d is not None else None
    if vendor and robot.manufacturer and vendor.lower() not in robot.manufacturer.lower():
        raise KincalInputError(f"a {dialect} program is for {vendor} arms, the calibration is of {robot.name} "
                               f"({robot.manufacturer})", file=file, hint="use the calibration of this program's robot")
    if robot.n_joints != 6:
        raise KincalInputError(f"robot {robot.name} has {robot.n_joints} joints; program filtering handles "
                               "6-axis arms")
    d = get_dialect(dialect)  # an unknown name is refused here, after the robot checks, as it always was
    # Only a dialect whose programs have companion files takes one (see Dialect.parse).
    extra = {"companion": companion} if d.companions else {}
    if cell is not None:
        if not d.cell:
            given = " / ".join(f"--{k}" for k, f in (("tools", cell.tools_file), ("frames", cell.frames_file)) if f)
            raise KincalInputError(f"{given}: a {d.title} program keeps its tools and frames in the program "
                                   "(or its application), not in a controller file kincal reads", file=file,
                                   hint=f"remove {given}; RAPID, KRL and FANUC TP programs take them")
        extra["cell"] = cell
    for key, value in (options or {}).items():
        if value is None:
            continue
        if key not in d.options:
            raise KincalInputError(f"--{key.replace('_', '-')} is not an option of {d.title} programs", file=file,
                                   hint=f"it is for {', '.join(x.title for x in DIALECTS.values() if key in x.options)}"
                                        " programs")
        extra[key] = value
    return d.parse(text, robot, file, default_tool=default_tool, **extra)


def parse_program_file(path: str | Path, robot: Robot, dialect: str | None = None, *,
                       default_tool: np.ndarray | None = None, cell: CellData | None = None) -> ParsedProgram:
    """:func:`parse_program` of a file (its KRL companion read alongside)."""
    d = dialect_of(path, dialect)
    comp = companion_of(path, d)
    companion = (read_program(comp)[0], str(comp)) if comp is not None else None
    return parse_program(read_program(path)[0], d, robot, str(path), companion=companion, default_tool=default_tool,
                         cell=cell)


def program_root_T_base(calibration, dialect: str, frame: str, file: str = "<program>") -> np.ndarray:
    """The robot base in the frame a ``dialect`` program's targets are stated in (4, 4, mm), for
    :class:`CalibrationCompensator`'s ``root_T_base``.

    ``frame="base"``: the identity (kincal takes the controller's world to be the base frame).
    ``frame="world"``: the program's world is the cell's, where the controller keeps the base
    (:attr:`Dialect.world_base`) at the calibration's ``world_T_base``
    (:meth:`~kincal.calibration.result.Calibration.frame_T_base`). A dialect whose world frame is
    fixed on the robot is refused with the way to state the cell's world in it instead.
    """
    d = get_dialect(dialect)
    if frame == "world" and not d.world_base:
        raise KincalInputError(f"--frame world: a {d.title} controller's world frame is fixed on the robot, so a "
                               "program cannot be stated in the cell's world frame by placing the base",
                               file=str(file),
                               hint="state the cell's world as a frame the program names (kincal export CAL.json "
                                    "--format tooldata --frame world writes it) and filter with --frame base")
    return calibration.frame_T_base(frame, "filter a program")

