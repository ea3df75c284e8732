"""Tools and frames a controller keeps outside the program: ``kincal filter --tools FILE --frames FILE``.

A cell's tools and work objects / bases / user frames usually live in the controller's system
files, not in the program that moves with them. :func:`read_cell_file` reads them from

* a RAPID module (``user.sys`` or any ``.sys`` / ``.mod``): every ``tooldata`` (its ``tframe`` in
  tool0) and ``wobjdata`` (``uframe · oframe`` in the world frame, taken as the robot base), by
  name (RAPID Reference Manual, data types *tooldata*, *wobjdata*);
* a KUKA ``$config.dat`` (or any ``.dat``): every ``TOOL_DATA[n]`` ($FLANGE → TCP) and
  ``BASE_DATA[n]`` ($WORLD → base, $WORLD taken as the robot base), by number, ``{X, Y, Z, A, B, C}``
  in mm and deg (KSS system variables *$TOOL*, *$BASE*);
* a FANUC system variable file ``SYSFRAME.VA`` (the controller's ASCII dump of its frames):
  ``$MNUTOOL[1,n]`` (tool frame n in the faceplate frame) and ``$MNUFRAME[1,n]`` (user frame n in
  FANUC's world), by number, ``X, Y, Z`` mm and ``W, P, R`` deg (``Rz(R)·Ry(P)·Rx(W)``); see
  :func:`_read_va` for the layout;
* a CSV with a header: ``name`` (a RAPID name, or a KRL / FANUC number), ``x, y, z`` (mm) and the
  orientation in one of three conventions, told by the column names: ``qw, qx, qy, qz`` (unit
  quaternion, scalar first, as RAPID writes it); ``a, b, c`` (deg, KUKA: ``Rz(a)·Ry(b)·Rx(c)``);
  ``w, p, r`` (deg, FANUC: ``Rz(r)·Ry(p)·Rx(w)``, the same rotation as ``--tool``'s
  roll, pitch, yaw).

Values are as the controller keeps them: a tool in the controller's flange frame (ABB tool0,
KUKA $FLANGE, FANUC faceplate); a frame in the controller's world (ABB and KUKA: the robot base;
FANUC user frames: the FANUC world frame). Each dialect places them on the arm as it places the
tools and frames a program declares. Units: mm and rad inside.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import KincalInputError
from ...fileio import read_input
from ...kinematics.transforms import make_T, quat_to_matrix, rpy_to_matrix
from ..table import read_table
from .base import line_of
from .syntax import Leaf, mask, parse_aggregate

__all__ = ["CellEntry", "CellData", "read_cell_file", "load_cell", "cell_key", "names_by_line"]

#: Largest tools / frames file read, bytes (a $config.dat is a few hundred kB).
MAX_CELL_BYTES = 20_000_000
_KINDS = {"tools": ("tooldata", "TOOL"), "frames": ("wobjdata", "BASE")}
_RAPID_DECL = re.compile(r"(?<![\w.])(?:CONST|PERS|VAR)\s+(tooldata|wobjdata)\s+(\w+)\s*:=\s*", re.IGNORECASE)
_KRL_DATA = re.compile(r"(?<![\w$.])(TOOL|BASE)_DATA\s*\[\s*(\d+)\s*\]\s*=\s*", re.IGNORECASE)
_ORIENTATIONS = (("qw", "qx", "qy", "qz"), ("a", "b", "c"), ("w", "p", "r"))


@dataclass(frozen=True)
class CellEntry:
    """One tool or frame of a tools / frames file.

    Attributes
    ----------
    T : (4, 4) ndarray
        The tool in the controller's flange frame, or the frame in the controller's world (mm).
    name : str
        As written (``tGun``, ``TOOL_DATA[3]``, ``3``).
    file : str
    line : int
        1-based line of its values.
    """

    T: np.ndarray
    name: str
    file: str
    line: int


@dataclass
class CellData:
    """The tools and frames of a run (``--tools``, ``--frames``), by :func:`cell_key`."""

    tools: dict[str, CellEntry] = field(default_factory=dict)
    frames: dict[str, CellEntry] = field(default_factory=dict)
    tools_file: str | None = None
    frames_file: str | None = None

    def tool(self, name: str | int) -> CellEntry | None:
        return self.tools.get(cell_key(name))

    def frame(self, name: str | int) -> CellEntry | None:
        return self.frames.get(cell_key(name))

    def missing(self, kind: str, name: str | int) -> str:
        """Why ``name`` has no values: ``"not in the tools file user.sys"`` or ``"no --tools file is given"``."""
        path = self.tools_file if kind == "tools" else self.frames_file
        if path is None:
            return f"no --{kind} file is given"
        return f"not in the {kind} file {path}"


def cell_key(name: str | int) -> str:
    """The lookup key of a tool / frame name: lower case; a number without leading zeros (``"03"`` → ``"3"``)."""
    text = str(name).strip().lower()
    return str(int(text)) if text.isdigit() else text


def load_cell(tools: str | Path | None, frames: str | Path | None) -> CellData | None:
    """The :class:`CellData` of ``--tools`` / ``--frames`` (either may be None; None when both are)."""
    if tools is None and frames is None:
        return None
    return CellData(read_cell_file(tools, "tools") if tools is not None else {},
                    read_cell_file(frames, "frames") if frames is not None else {},
                    None if tools is None else str(tools), None if frames is None else str(frames))


def names_by_line(path: str | Path, column: str) -> dict[int, str] | None:
    """The ``column`` (``tool`` / ``frame``) of a targets table by line number (``""`` for an empty
    cell), or None when the table has no such column (case-insensitive)."""

    table = read_table(path)
    idx = [i for i, h in enumerate(table.header) if h.strip().lower() == column]
    if not idx:
        return None
    return {line: (fields[idx[0]].strip() if idx[0] < len(fields) else "") for line, fields in table.records}


def read_cell_file(path: str | Path, kind: str) -> dict[str, CellEntry]:
    """The tools (``kind="tools"``) or frames (``"frames"``) of a RAPID module, KRL .dat or CSV, by key.

    The format is told by the extension (``.csv``; ``.dat`` KRL; ``.sys``, ``.mod``, ``.modx``,
    ``.prg`` RAPID) or, for another extension, by the first declaration found.

    Raises
    ------
    KincalInputError
        Missing or unreadable file, no tool / frame in it, a malformed declaration or row, a name
        given twice (file and line named).
    """
    p, file = Path(path), str(path)
    try:
        raw = read_input(p, MAX_CELL_BYTES, f"a {kind} file", text=False)
    except FileNotFoundError:
        raise KincalInputError("file not found", file=file, hint="check the path") from None
    except IsADirectoryError:
        raise KincalInputError(f"is a folder, not a {kind} file", file=file) from None
    if b"\x00" in raw:
        raise KincalInputError(f"binary file, not a {kind} file", file=file,
                               hint="export the controller's tools / frames as text (RAPID user.sys, KRL "
                                    "$config.dat, CSV)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    ext = p.suffix.lower()
    reader = CELL_FORMATS.get(ext)
    if reader is None:  # another extension: the first format whose declarations the text holds
        reader = next((r for r, sniff in _SNIFFERS if sniff.search(text)), None)
    if reader is None:
        raise KincalInputError(f"cannot tell the format of this {kind} file", file=file,
                               hint="give a RAPID module (.sys/.mod), a KRL .dat, a FANUC SYSFRAME.VA or a .csv")
    out = reader(text, file, kind)
    if not out:
        what = {"tools": "tooldata / TOOL_DATA[n] / $MNUTOOL / rows",
                "frames": "wobjdata / BASE_DATA[n] / $MNUFRAME / rows"}[kind]
        raise KincalInputError(f"no {kind} in this file (looked for {what})", file=file,
                               hint=f"check that the file is the controller's {kind}")
    return out


def _add(out: dict, entry: CellEntry, kind: str) -> None:
    key = cell_key(entry.name.split("[")[-1].rstrip("]") if "[" in entry.name else entry.name)
    if key in out:
        raise KincalInputError(f"{entry.name} is given twice (also on line {out[key].line})", file=entry.file,
                               row=entry.line, hint=f"keep one value per {kind[:-1]}")
    out[key] = entry


# -- RAPID ---------------------------------------------------------------------------------------

def _rapid_frame(node) -> np.ndarray:
    """``[[x, y, z], [q1, q2, q3, q4]]`` → 4×4 (mm); ValueError when not numbers or not a unit quaternion."""
    if (not isinstance(node, list) or len(node) != 2 or not all(isinstance(n, list) for n in node)
            or len(node[0]) != 3 or len(node[1]) != 4
            or not all(isinstance(x, Leaf) and x.is_number for x in node[0] + node[1])):
        raise ValueError("not [[x, y, z], [q1, q2, q3, q4]] with numbers")
    q = np.array([float(x.text) for x in node[1]])
    if abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise ValueError(f"the quaternion has norm {np.linalg.norm(q):.6g}, not 1")
    return make_T(quat_to_matrix(q), np.array([float(x.text) for x in node[0]]))


def _flag(node, k: int) -> str:
    if not isinstance(node[k], Leaf):
        raise ValueError(f"item {k + 1} is not TRUE / FALSE")
    return node[k].text.strip().upper()


def _read_rapid(text: str, file: str, kind: str) -> dict[str, CellEntry]:
    want = _KINDS[kind][0]
    masked = mask(text, "!")
    out: dict[str, CellEntry] = {}
    for m in _RAPID_DECL.finditer(masked):
        if m.group(1).lower() != want:
            continue
        name, row = m.group(2), line_of(text, m.start())
        node = None
        if m.end() < len(masked) and masked[m.end()] == "[":
            node, _ = parse_aggregate(text, masked, m.end())
        shape = ("[robhold, [[x,y,z],[q1..q4]], loaddata]" if want == "tooldata"
                 else "[robhold, ufprog, ufmec, [[x,y,z],[q]], [[x,y,z],[q]]]")
        try:
            if node is None:
                raise ValueError("no literal value")
            if want == "tooldata":
                if len(node) < 2:
                    raise ValueError("too few items")
                if _flag(node, 0) != "TRUE":
                    raise KincalInputError(f"tool {name} is a stationary tool (robhold FALSE): the robot holds the "
                                           "work object, which kincal does not compensate", file=file, row=row)
                T = _rapid_frame(node[1])
            else:
                if len(node) < 5:
                    raise ValueError("too few items")
                ufmec = node[2].text.strip('"').strip() if isinstance(node[2], Leaf) else "?"
                if _flag(node, 0) != "FALSE" or _flag(node, 1) != "TRUE" or ufmec:
                    raise KincalInputError(f"work object {name} is held by the robot or moved by a mechanical unit "
                                           "(robhold TRUE, ufprog FALSE or ufmec set): kincal compensates fixed "
                                           "work objects only", file=file, row=row)
                T = _rapid_frame(node[3]) @ _rapid_frame(node[4])
        except ValueError as exc:
            raise KincalInputError(f"{want} {name} is not a literal {shape}: {exc}", file=file, row=row,
                                   hint=f"fix the declaration of {name}") from None
        _add(out, CellEntry(T, name, file, row), kind)
    return out


# -- KRL -----------------------------------------------------------------------------------------

def _read_krl(text: str, file: str, kind: str) -> dict[str, CellEntry]:
    want = _KINDS[kind][1]
    masked = mask(text, ";")
    out: dict[str, CellEntry] = {}
    for m in _KRL_DATA.finditer(masked):
        if m.group(1).upper() != want:
            continue
        name, row = f"{want}_DATA[{int(m.group(2))}]", line_of(text, m.start())
        end = masked.find("}", m.end())
        stop = masked.find("\n", m.end())
        body = masked[m.end():end + 1] if end >= 0 and (stop < 0 or end < stop) else ""
        fields = {}
        if body.startswith("{"):
            inner = re.sub(r"^\{\s*(?:\w+\s*:)?", "", body[:-1])
            for item in inner.split(","):
                parts = item.split()
                if len(parts) == 2:
                    fields[parts[0].upper()] = parts[1]
                elif item.strip():
                    fields["?"] = item.strip()
        try:
            if set(fields) != set("XYZABC"):
                raise ValueError
            v = [float(fields[k]) for k in "XYZABC"]
            if not np.all(np.isfinite(v)):
                raise ValueError
        except ValueError:
            raise KincalInputError(f"{name} is not a frame {{X .., Y .., Z .., A .., B .., C ..}} of numbers",
                                   file=file, row=row, hint=f"fix the line of {name}") from None
        R = rpy_to_matrix(np.deg2rad([v[5], v[4], v[3]]))  # Rz(A)·Ry(B)·Rx(C), as the KRL dialect reads frames
        _add(out, CellEntry(make_T(R, np.array(v[:3])), name, file, row), kind)
    return out


# -- FANUC SYSFRAME.VA ---------------------------------------------------------------------------

#: A record of a .VA dump: ``[PROGRAM]$NAME  Storage: S  Access: A  : TYPE`` (``[*SYSTEM*]`` for system variables).
_VA_RECORD = re.compile(r"^\[([^\]]*)\](\$?\w+)\s+Storage:\s*\S+\s+Access:\s*\S+\s*:\s*(.*?)\s*$")
_VA_ENTRY = re.compile(r"^\s*\[\s*(\d+)\s*,\s*(\d+)\s*\]\s*=\s*(?:'[^']*')?\s*(Uninitialized)?\s*$")
_VA_GROUP = re.compile(r"^\s*Group:\s*(\d+)\s+Config:.*$")
_VA_NUM = r"([-+]?(?:\d+\.?\d*|\.\d+))"
_VA_XYZ = re.compile(rf"^\s*X:\s*{_VA_NUM}\s+Y:\s*{_VA_NUM}\s+Z:\s*{_VA_NUM}\s*$")
_VA_WPR = re.compile(rf"^\s*W:\s*{_VA_NUM}\s+P:\s*{_VA_NUM}\s+R:\s*{_VA_NUM}\s*$")
_VA_VARS = {"tools": ("$MNUTOOL", "UTOOL"), "frames": ("$MNUFRAME", "UFRAME")}


def _read_va(text: str, file: str, kind: str) -> dict[str, CellEntry]:
    """``$MNUTOOL`` / ``$MNUFRAME`` of a FANUC ``SYSFRAME.VA``, by frame number (motion group 1).

    The file is a sequence of records, each a header line ``[*SYSTEM*]$MNUTOOL  Storage: SHADOW
    Access: RW  : ARRAY[g,n] OF POSITION`` and its body up to the next header. In the frame arrays
    every entry is ``[g,n] =`` (optionally a comment in quotes, or ``Uninitialized`` for a frame
    never set) then ``Group: g   Config: …``, ``X: … Y: … Z: …`` (mm) and ``W: … P: … R: …``
    (deg). Records of other variables are skipped whole; in the frame arrays a line of another
    shape (a joint representation, a truncated entry) is refused with its line. Only motion group 1
    is read (kincal's arm); an all-zero frame is the identity, as the controller uses it.
    """
    var, label = _VA_VARS[kind]
    out: dict[str, CellEntry] = {}
    lines = text.splitlines()
    current, entry = None, None  # the record being read; the entry: [g, n, line, xyz, wpr, group seen]

    def close():
        if entry is None:
            return
        g, n, line, xyz, wpr, group = entry
        if group is None or xyz is None or wpr is None:
            raise KincalInputError(f"{var}[{g},{n}] is not complete (Group:, X: Y: Z: and W: P: R: lines)",
                                   file=file, row=line, hint="copy SYSFRAME.VA from the controller as it is")
        if g == 1:
            R = rpy_to_matrix(np.deg2rad(wpr))
            _add(out, CellEntry(make_T(R, np.array(xyz)), f"{label}[{n}]", file, line), kind)

    for row, raw in enumerate(lines, start=1):
        line = raw.strip()
        m = _VA_RECORD.match(raw)
        if m:
            if current == var:
                close()
            entry = None
            current = m.group(2).upper()
            if current == var and not re.fullmatch(r"ARRAY\[\s*\d+\s*,\s*\d+\s*\]\s+OF\s+POSITION", m.group(3),
                                                   re.IGNORECASE):
                raise KincalInputError(f"{var} is declared {m.group(3)!r}, not ARRAY[groups,frames] OF POSITION",
                                       file=file, row=row, hint="give the controller's SYSFRAME.VA")
            continue
        if current is None:
            # Before the first record: blank lines, and the HTML wrapper of the controller's web server.
            if line and not (line.startswith("<") and line.endswith(">")):
                raise KincalInputError(f"{line[:40]!r} is not a .VA record header ([*SYSTEM*]$NAME  Storage: …)",
                                       file=file, row=row, hint="give the controller's SYSFRAME.VA")
            continue
        if current != var or not line or (line.startswith("<") and line.endswith(">")):
            continue  # another variable's record, a blank line, the web server's HTML wrapper
        e = _VA_ENTRY.match(raw)
        if e:
            close()
            entry = [int(e.group(1)), int(e.group(2)), row, None, None, None]
            if e.group(3):
                entry = None  # never set: not a frame kincal can use
            continue
        g, x, w = _VA_GROUP.match(raw), _VA_XYZ.match(raw), _VA_WPR.match(raw)
        slot = 5 if g else 3 if x else 4 if w else None
        if slot is None or entry is None or entry[slot] is not None:
            raise KincalInputError(f"{var}: {line[:50]!r} is not a line kincal reads in a frame array (expected "
                                   "[g,n] =, Group: g Config: …, X: Y: Z: or W: P: R:)", file=file, row=row,
                                   hint="kincal reads Cartesian frames; give the frame in X, Y, Z, W, P, R")
        if g:
            if int(g.group(1)) != entry[0]:
                raise KincalInputError(f"{var}[{entry[0]},{entry[1]}] names motion group {g.group(1)}", file=file,
                                       row=row, hint="copy SYSFRAME.VA from the controller as it is")
            entry[5] = int(g.group(1))
        else:
            entry[slot] = [float(v) for v in (x or w).groups()]
    if current == var:
        close()
    return out


# -- CSV -----------------------------------------------------------------------------------------

def _read_csv(text: str, file: str, kind: str) -> dict[str, CellEntry]:
    reader = csv.reader(io.StringIO(text))
    body = []
    for r in reader:
        if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#"):
            body.append((reader.line_num, r))
    if not body:
        return {}
    header_line, header = body[0]
    cols = [c.strip().lower() for c in header]
    orient = [o for o in _ORIENTATIONS if set(o) <= set(cols)]
    need = {"name", "x", "y", "z"}
    if not need <= set(cols) or len(orient) != 1:
        raise KincalInputError(f"the header {','.join(cols)} is not name,x,y,z and one orientation "
                               "(qw,qx,qy,qz | a,b,c | w,p,r)", file=file, row=header_line,
                               hint="e.g. name,x,y,z,qw,qx,qy,qz (mm, unit quaternion scalar first)")
    o = orient[0]
    idx = {c: cols.index(c) for c in ("name", "x", "y", "z", *o)}
    out: dict[str, CellEntry] = {}
    for ln, r in body[1:]:
        if len(r) < len(cols):
            raise KincalInputError(f"{len(r)} values, the header has {len(cols)}", file=file, row=ln)
        name = r[idx["name"]].strip()
        if not name:
            raise KincalInputError("empty name", file=file, row=ln, column="name")
        v = {}
        for c in ("x", "y", "z", *o):
            try:
                v[c] = float(r[idx[c]])
                if not np.isfinite(v[c]):
                    raise ValueError
            except ValueError:
                raise KincalInputError(f"{r[idx[c]].strip()!r} is not a number", file=file, row=ln,
                                       column=c) from None
        if o[0] == "qw":
            q = np.array([v[c] for c in o])
            if abs(np.linalg.norm(q) - 1.0) > 1e-3:
                raise KincalInputError(f"the quaternion has norm {np.linalg.norm(q):.6g}, not 1", file=file, row=ln,
                                       column="qw", hint="write a unit quaternion (scalar first)")
            R = quat_to_matrix(q)
        elif o[0] == "a":
            R = rpy_to_matrix(np.deg2rad([v["c"], v["b"], v["a"]]))
        else:
            R = rpy_to_matrix(np.deg2rad([v["w"], v["p"], v["r"]]))
        _add(out, CellEntry(make_T(R, np.array([v["x"], v["y"], v["z"]])), name, file, ln), kind)
    return out


#: The tools / frames file formats by extension: ``reader(text, file, kind) -> {key: CellEntry}``.
#: A new format: its reader above and one entry here (and, if its extension varies, a sniffer).
CELL_FORMATS = {".csv": _read_csv, ".dat": _read_krl, ".sys": _read_rapid, ".mod": _read_rapid,
                ".modx": _read_rapid, ".prg": _read_rapid, ".va": _read_va}
#: For other extensions, in order: the first format whose declarations the text holds.
_SNIFFERS = ((_read_va, re.compile(r"^\[[^\]]*\]\$MNU(?:TOOL|FRAME)\s+Storage:", re.MULTILINE)),
             (_read_rapid, _RAPID_DECL), (_read_krl, _KRL_DATA))

