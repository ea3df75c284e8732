"""The program dialects kincal reads, by name: one :class:`Dialect` entry per dialect module.

Each dialect module (:mod:`.rapid`, :mod:`.krl`, :mod:`.urscript`) describes itself with a
module-level ``DIALECT``; :mod:`kincal.io.programs` registers them with :func:`register_dialect`
when it is imported, in the order ``--dialect`` lists them. Everything that names dialects,
guesses one from a file extension or looks for a companion file reads :data:`DIALECTS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from ...errors import KincalInputError
from ...registry import Registry

if TYPE_CHECKING:
    from .base import ParsedProgram

__all__ = ["Dialect", "DIALECTS", "register_dialect", "unregister_dialect", "get_dialect", "dialect_for_extension"]


@dataclass(frozen=True)
class Dialect:
    """What kincal needs to know of one robot program language.

    Attributes
    ----------
    name : str
        The ``--dialect`` value (``"rapid"``).
    title : str
        The language's own name, as ``--help`` shows it (``"RAPID"``).
    vendor : str or None
        The manufacturer whose arms run it, matched (case-insensitive, as a substring) against
        the calibration's ``Robot.manufacturer``; ``None``: any arm.
    extensions : tuple of str
        Lower-case file extensions with the dot (``".mod"``) that imply this dialect, as
        ``--help`` lists them.
    parse : callable
        ``parse(text, robot, file, default_tool=...) -> ParsedProgram``: the targets of a program
        text for ``robot`` (the controller's nominal robot); ``default_tool`` (4, 4, mm, in the
        controller's flange frame) or None. A dialect with :attr:`companions` is also passed
        ``companion=``, the companion file's ``(text, name)`` or None. The parser's
        :class:`~.base.ParsedProgram` carries the writer that formats compensated targets, so
        filtering itself is the same for every dialect.
    extra_extensions : tuple of str
        Extensions that imply this dialect too but ``--help`` does not list: rarer files (RAPID
        system modules) and files refused with a hint (a compressed PolyScope ``.urp``).
    companions : mapping of str to tuple of str
        Extension of a program file → the suffixes, in the order tried, of the file read with it
        from the same folder (KRL ``.src`` ↔ ``.dat``); empty when a program is one file.
    cell : bool
        Whether ``parse`` takes ``cell=``, the tools and frames of ``--tools`` / ``--frames``
        (:class:`~.cell.CellData` or None): dialects whose programs name tools and frames kept in
        the controller's system files (RAPID, KRL, FANUC TP).
    options : tuple of str
        Keyword arguments of :attr:`parse` that only this dialect takes, each a ``kincal filter``
        option of the same name (INFORM's ``pulses_per_degree``: ``--pulses-per-degree``); passed
        only when given.
    world_base : str
        Where the controller keeps its robot base frame in its world frame, the frame the
        program's work objects / bases are stated in (RAPID: the system parameters *Motion >
        Robot > Base Frame*; KRL: ``$ROBROOT``): ``kincal filter --frame world`` takes that world to
        be the cell's, with the base at the calibration's ``world_T_base``. Empty: the controller's
        world frame is fixed on the robot (FANUC, URScript, VAL3, INFORM), and ``--frame world`` is
        refused (the cell's world is then a user frame / frame datum the program names).
    """

    name: str
    title: str
    vendor: str | None
    extensions: tuple[str, ...]
    parse: Callable[..., ParsedProgram]
    extra_extensions: tuple[str, ...] = ()
    companions: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    cell: bool = False
    options: tuple[str, ...] = ()
    world_base: str = ""

    def companion_of(self, path: str | Path) -> Path | None:
        """The existing file read alongside ``path`` (see :attr:`companions`), or None."""
        p = Path(path)
        for suffix in self.companions.get(p.suffix.lower(), ()):
            c = p.with_suffix(suffix)
            if c.is_file():
                return c
        return None


#: The registered dialects by name, in registration order (read-only; see :func:`register_dialect`).
DIALECTS: Registry[Dialect] = Registry("dialect")


def register_dialect(dialect: Dialect) -> Dialect:
    """Add ``dialect`` to :data:`DIALECTS` (it is listed after those registered before it).

    Raises
    ------
    ValueError
        The name is taken, or an extension already implies another dialect (the guess from an
        extension must be unique).
    """
    if dialect.name in DIALECTS:
        raise ValueError(f"dialect {dialect.name!r} is already registered")
    for ext in dialect.extensions + dialect.extra_extensions:
        if ext != ext.lower() or not ext.startswith("."):
            raise ValueError(f"dialect {dialect.name!r}: extension {ext!r} must be lower case and start with '.'")
        other = dialect_for_extension(ext)
        if other is not None:
            raise ValueError(f"dialect {dialect.name!r}: extension {ext!r} already implies {other.name!r}")
    return DIALECTS.register(dialect)


def unregister_dialect(name: str) -> Dialect:
    """Remove the dialect ``name`` from :data:`DIALECTS` and return it (``KeyError`` if absent)."""
    return DIALECTS.unregister(name)


def get_dialect(name: str) -> Dialect:
    """The registered dialect ``name``.

    Raises
    ------
    KincalInputError
        No dialect of that name; the hint lists the registered ones.
    """
    try:
        return DIALECTS[name]
    except KeyError:
        raise KincalInputError(f"unknown dialect {name!r}", hint=f"use one of {', '.join(DIALECTS)}") from None


def dialect_for_extension(ext: str) -> Dialect | None:
    """The dialect a file extension (``".mod"``, any case) implies, or None."""
    ext = ext.lower()
    for d in DIALECTS.values():
        if ext in d.extensions or ext in d.extra_extensions:
            return d
    return None
