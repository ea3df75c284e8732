"""Robot programs: find their Cartesian and joint targets and rewrite them compensated.

One module per dialect (:mod:`.rapid`, :mod:`.krl`, :mod:`.urscript`) parses a program into
:class:`ProgramTarget` objects; :func:`filter_program` (in :mod:`.base`) compensates them with any
compensator (:class:`IdentityCompensator`, :class:`CalibrationCompensator`) and substitutes the
new numbers into exactly their spans. Conventions: ``docs/programs.md``.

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
from ...robots import Robot
from ...fileio import read_input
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
from .compensation import CalibrationCompensator
from .krl import parse_krl
from .rapid import parse_rapid
from .urscript import parse_urscript

#: Largest program read, bytes: controller programs are at most a few MB.
MAX_PROGRAM_BYTES = 100_000_000

__all__ = [
    "CARTESIAN", "JOINT", "DIALECTS", "Span", "ProgramTarget", "ParsedProgram", "CompensatorAnswer",
    "FilterResult", "IdentityCompensator", "CalibrationCompensator", "filter_program", "dialect_of",
    "read_program", "parse_program", "parse_program_file", "companion_of",
]

_VENDORS = {"rapid": "ABB", "krl": "KUKA", "urscript": "Universal Robots"}
DIALECTS = {"rapid": (".mod", ".modx", ".prg", ".sys"), "krl": (".src", ".dat"), "urscript": (".script", ".urp")}


def dialect_of(path: str | Path, dialect: str | None = None) -> str:
    """The dialect named, or the one the file extension implies (see :data:`DIALECTS`)."""
    if dialect is not None:
        if dialect not in DIALECTS:
            raise KincalInputError(f"unknown dialect {dialect!r}", hint=f"use one of {', '.join(DIALECTS)}")
        return dialect
    ext = Path(path).suffix.lower()
    for name, exts in DIALECTS.items():
        if ext in exts:
            return name
    raise KincalInputError(f"cannot tell the program dialect from the extension {ext or '(none)'!r}",
                           file=str(path), hint="pass --dialect rapid|krl|urscript")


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


def companion_of(path: str | Path) -> Path | None:
    """The other file of a KRL module (prog.src ↔ prog.dat) when it exists next to ``path``."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in (".src", ".dat"):
        return None
    for suffix in ((".dat", ".DAT") if ext == ".src" else (".src", ".SRC")):
        c = p.with_suffix(suffix)
        if c.is_file():
            return c
    return None


def parse_program(text: str, dialect: str, robot: Robot, file: str = "<program>", *,
                  companion: tuple[str, str] | None = None, default_tool: np.ndarray | None = None) -> ParsedProgram:
    """Parse program ``text`` of ``dialect`` for ``robot`` (the controller's nominal robot).

    ``default_tool`` (4, 4, mm) is the TCP, in the controller's flange frame, of moves whose tool
    the program names without values; ``companion`` is a KRL module's other file ``(text, name)``.
    """
    vendor = _VENDORS.get(dialect)
    if vendor and robot.manufacturer and vendor.lower() not in robot.manufacturer.lower():
        raise KincalInputError(f"a {dialect} program is for {vendor} arms, the calibration is of {robot.name} "
                               f"({robot.manufacturer})", file=file, hint="use the calibration of this program's robot")
    if robot.n_joints != 6:
        raise KincalInputError(f"robot {robot.name} has {robot.n_joints} joints; program filtering handles "
                               "6-axis arms")
    if dialect == "rapid":
        return parse_rapid(text, robot, file, default_tool)
    if dialect == "krl":
        return parse_krl(text, robot, file, companion, default_tool)
    if dialect == "urscript":
        return parse_urscript(text, robot, file, default_tool)
    raise KincalInputError(f"unknown dialect {dialect!r}", hint=f"use one of {', '.join(DIALECTS)}")


def parse_program_file(path: str | Path, robot: Robot, dialect: str | None = None, *,
                       default_tool: np.ndarray | None = None) -> ParsedProgram:
    """:func:`parse_program` of a file (its KRL companion read alongside)."""
    d = dialect_of(path, dialect)
    comp = companion_of(path) if d == "krl" else None
    companion = (read_program(comp)[0], str(comp)) if comp is not None else None
    return parse_program(read_program(path)[0], d, robot, str(path), companion=companion, default_tool=default_tool)
