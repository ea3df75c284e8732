"""Tables: a CSV file or an .xlsx workbook read into a header and records of text fields, and
cells turned into numbers.

The format rules (delimiter detection, comments, blank rows, decimal commas, spreadsheet rows)
are documented in :mod:`kincal.io.measurements`. Reading is tuned for files of a million rows
(benchmarks/README.md): the cyclic garbage collector is paused while the records are built,
lines without quotes are split with ``str.split``, and blocks of plain numbers are converted
with one ``float`` per cell; every other cell takes the careful path that names it in an error.
"""

from __future__ import annotations

import contextlib
import csv
import gc
import io
import os
import re
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from kincal.errors import KincalInputError
from kincal.fileio import MAX_TABLE_BYTES, read_input

__all__ = [
    "DELIMITERS_TEXT",
    "SIMPLE_KEYS",
    "TRACKER_KEYS",
    "Column",
    "Table",
    "gc_paused",
    "merged_header_field",
    "merged_header_text",
    "name_key",
    "parse_groups",
    "read_table",
]

# No joint value, length or uncertainty in robot calibration comes near this;
# the bound keeps unit conversions and geometry free of overflow.
_MAX_ABS_VALUE = 1e9

# " " stands for runs of spaces and tabs (whitespace-aligned exports); None for spreadsheet cells.
_DELIMITER_NAMES = {",": "comma", ";": "semicolon", "\t": "tab", " ": "space", None: "cell"}
#: The delimiters the readers take, for messages.
DELIMITERS_TEXT = "commas, semicolons, tabs or spaces"

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
_DECIMAL_COMMA_NUMBER = re.compile(r"[+-]?\d+,\d*(?:[eE][+-]?\d+)?", re.ASCII)
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.ASCII | re.IGNORECASE)

# Column keys the readers use; only these must not be repeated. They live here, below the column
# schema, because read_table names a header split at the wrong delimiter by the known names it
# finds merged in one field.
#: Lower-case keys of the native formats' columns (measurements, joints, targets, three SMRs).
SIMPLE_KEYS = re.compile(r"q\d+|[xyz]|q[wxyz]|sigma_[pr]|p[123][xyz]|name", re.ASCII)
#: Normalized keys (:func:`name_key`, unit removed) of a tracker export's columns.
TRACKER_KEYS = frozenset({"x", "y", "z", "u(95)", "u95", "q0", "q1", "q2", "q3"})


@contextlib.contextmanager
def gc_paused():
    """Python's cyclic garbage collector off inside the block (and back on after, if it was on).

    Splitting a million lines makes a million lists and tuples that form no cycles; with the
    collector on, its repeated passes over them took half of the reading time. Also a decorator:
    the public readers keep it off until the records are turned into arrays and dropped.
    """
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()


# --------------------------------------------------------------------------
# Tables: reading files into header + records
# --------------------------------------------------------------------------


class Column(NamedTuple):
    """A column of a :class:`Table` a reader uses."""

    index: int  # position in the record
    name: str  # as written in the header
    factor: float = 1.0  # unit conversion to mm (tracker length columns)


@dataclass
class Table:
    """A table file read by :func:`read_table`: the header and the data records, as text.

    Attributes
    ----------
    file : str
        The file's path, for messages.
    header : list of str
        Column names as written (stripped, trailing empty ones dropped).
    header_line : int
        Line (spreadsheet row) number of the header.
    records : list of (int, list of str)
        Line number and fields of each data row, one field per header column.
    delimiter : {',', ';', '\\t', ' ', None}
        The field delimiter (``' '``: runs of white space; None: spreadsheet cells).
    """

    file: str
    header: list[str]
    header_line: int
    records: list[tuple[int, list[str]]]  # (line number, fields)
    delimiter: str | None  # a key of _DELIMITER_NAMES

    @property
    def decimal_comma(self) -> bool:
        """Whether ``1234,5`` is a number: only where a comma cannot be the delimiter."""
        return self.delimiter in (";", "\t", " ")


def read_table(path) -> Table:
    """Read a CSV file or an .xlsx workbook into header and data records.

    Blank lines, lines whose fields are all empty and (CSV only) comment
    lines starting with '#' are skipped; the first remaining line is the
    header.  Fields are stripped of surrounding white space, and every
    record is checked to have one field per header column (trailing empty
    fields are dropped first; spreadsheet rows are padded with empty cells).

    Parameters
    ----------
    path : str or path-like
        CSV file, or ``.xlsx`` / ``.xlsm`` workbook (first sheet; needs openpyxl).

    Returns
    -------
    Table

    Raises
    ------
    KincalInputError
        If the file cannot be read, is not UTF-8 text, has no header, or a row has more or
        fewer fields than the header (naming the delimiter when another one fits the row).
    """
    file = os.fsdecode(os.fspath(path))
    data = _read_bytes(file)
    lines = None
    if file.lower().endswith((".xlsx", ".xlsm")):
        rows, delimiter = _xlsx_rows(file, data), None
    else:
        lines = _decode(file, data).replace("\r\n", "\n").replace("\r", "\n").split("\n")
        with gc_paused():
            rows, delimiter = _csv_rows(file, lines)
    if not rows:
        raise KincalInputError(
            "file is empty" if not data.strip() else "file has no header line, only comments or blank lines",
            file=file,
            hint="the first line that is not a comment must name the columns, e.g. q1,q2,...,x,y,z",
        )
    (header_line, header), *rows = rows
    while header and not header[-1]:
        header.pop()
    width = len(header)
    for line, fields in rows:
        if len(fields) > width and not any(fields[width:]):
            del fields[width:]
        if delimiter is None and len(fields) < width:
            fields += [""] * (width - len(fields))
        if len(fields) != width:
            count = f"{len(fields)} field{'' if len(fields) == 1 else 's'}"
            message = f"line has {count} but the header (line {header_line}) has {width}"
            hint = f"check for a missing or extra {_DELIMITER_NAMES[delimiter]} on this line"
            other = None if lines is None else _fitting_delimiter(lines[line - 1], delimiter, width)
            merged = None if lines is None else merged_header_field(header, _is_known_key)
            if other is not None:
                message += (
                    f"; the header is separated by {_DELIMITER_NAMES[delimiter]}s, "
                    f"this line by {_DELIMITER_NAMES[other]}s"
                )
                hint = f"use one delimiter throughout the file ({DELIMITERS_TEXT})"
            elif merged is not None:
                message += "; " + merged_header_text(delimiter, header_line, merged)
                hint = f"use one delimiter throughout the file ({DELIMITERS_TEXT})"
            raise KincalInputError(
                message,
                file=file,
                row=line,
                column=header[len(fields)] if len(fields) < width else None,
                hint=hint,
            )
    return Table(file, header, header_line, rows, delimiter)


def _read_bytes(file: str) -> bytes:
    spreadsheet = file.lower().endswith((".xlsx", ".xlsm"))
    what = "a spreadsheet" if spreadsheet else "a CSV text file"
    return read_input(file, MAX_TABLE_BYTES, what, text=not spreadsheet)


def _decode(file: str, data: bytes) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        if data.startswith(b"PK\x03\x04"):
            hint = "this looks like an Excel workbook: give it the extension .xlsx, or export it as CSV"
        else:
            hint = "save the file as UTF-8 text (CSV)"
        raise KincalInputError(
            f"file is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})",
            file=file,
            row=data.count(b"\n", 0, exc.start) + 1,
            hint=hint,
        ) from None


def _csv_rows(file: str, lines: list[str]) -> tuple[list[tuple[int, list[str]]], str | None]:
    content = []  # (line number, text) of the lines that are not blank or comments
    delimiter = None
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if delimiter is None:
            if not stripped.strip(" \t,;"):
                continue  # only delimiters: an empty spreadsheet row
            delimiter = _detect_delimiter(stripped)
        content.append((number, line))
    rows = _split_rows(file, content, delimiter)
    if delimiter == "\t" and not _same_width(rows):
        # Tabs in the header but rows aligned with spaces and tabs: white space
        # separates the columns, if that gives every row the header's width.
        spaced = _split_rows(file, content, " ")
        if _same_width(spaced):
            rows, delimiter = spaced, " "
    return [(number, fields) for number, fields in rows if any(fields)], delimiter


def _split_rows(file: str, content, delimiter) -> list[tuple[int, list[str]]]:
    rows = []
    for number, line in content:
        try:
            rows.append((number, _split(line, delimiter)))
        except csv.Error as exc:
            raise KincalInputError(
                f"cannot split the line into fields ({exc})",
                file=file,
                row=number,
                hint="check the quotes and the length of this line",
            ) from None
    return rows


def _same_width(rows) -> bool:
    """Whether every row has as many fields as the first (the header), trailing empty ones aside."""

    def width(fields):
        n = len(fields)
        while n and not fields[n - 1]:
            n -= 1
        return n

    return all(width(fields) == width(rows[0][1]) for _, fields in rows if any(fields))


def _detect_delimiter(header: str) -> str:
    """The delimiter of a file, from its (stripped) header line.

    Comma or semicolon if the header has any (the more frequent; ties:
    comma), else tab, else runs of white space.  A header whose tabs are
    doubled up (alignment, not empty column names) counts as white space.
    """
    commas, semicolons = header.count(","), header.count(";")
    if commas or semicolons:
        return "," if commas >= semicolons else ";"
    if "\t" in header and "\t\t" not in re.sub(r" +", "", header):
        return "\t"
    return " " if len(header.split()) > 1 else ","


def _split(line: str, delimiter: str) -> list[str]:
    """Fields of one line, stripped; quotes ("a, b") are honoured."""
    if delimiter == " ":
        line = line.strip().replace("\t", " ")
    elif '"' not in line:  # no quotes to honour: what csv would give, ~3× faster
        if line.split(None, 1) == [line]:  # no white space at all (str.split's is strip's): nothing to strip
            return line.split(delimiter)
        return [f.strip() for f in line.split(delimiter)]
    fields = next(csv.reader([line], delimiter=delimiter, skipinitialspace=True))
    return [f.strip() for f in fields]


def _fitting_delimiter(line: str, delimiter: str | None, width: int) -> str | None:
    """Another delimiter that splits `line` into the header's `width` fields, if any."""
    if width < 2:
        return None
    for other in (",", ";", "\t", " "):
        if other == delimiter:
            continue
        try:
            fields = _split(line, other)
        except csv.Error:
            continue
        while fields and not fields[-1]:
            fields.pop()
        if len(fields) == width:
            return other
    return None


#: Largest unpacked size of a workbook's parts, bytes (a million poses unpack to ~300 MB), and
#: the most parts: past them a workbook is a zip bomb, not a measurement table.
MAX_XLSX_UNPACKED = 1 << 30
MAX_XLSX_PARTS = 10_000


def _check_zip_bounds(file: str, data: bytes) -> None:
    """Refuse a workbook whose parts would unpack beyond :data:`MAX_XLSX_UNPACKED` before any part
    is unpacked (``zipfile`` never unpacks more than a part's recorded size)."""
    import zipfile

    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            parts = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        return  # not a zip: the workbook reader says what is wrong with it
    unpacked = sum(p.file_size for p in parts)
    if len(parts) > MAX_XLSX_PARTS or unpacked > MAX_XLSX_UNPACKED:
        raise KincalInputError(f"the workbook would unpack to {unpacked} bytes in {len(parts)} parts, more than the "
                               f"{MAX_XLSX_UNPACKED} bytes a measurement table may have (a zip bomb?)", file=file,
                               hint="check the file, or export the sheet as CSV")


def _xlsx_rows(file: str, data: bytes) -> list[tuple[int, list[str]]]:
    _check_zip_bounds(file, data)
    try:
        import openpyxl
    except ImportError:
        raise KincalInputError(
            "reading .xlsx files needs the optional package openpyxl",
            file=file,
            hint="pip install openpyxl (or pip install 'kincal[xlsx]'), or export the sheet as CSV",
        ) from None
    try:
        workbook = openpyxl.load_workbook(io.BytesIO(data), read_only=True, data_only=True)
        try:
            sheets = workbook.worksheets
            # In read-only mode the sheet is parsed while iterating, so damage
            # in the sheet itself only shows up here.
            cells = list(sheets[0].iter_rows(min_row=1, values_only=True)) if sheets else None
        finally:
            workbook.close()
    except Exception as exc:  # openpyxl and its XML and zip layers raise many types
        raise KincalInputError(
            f"cannot read the file as an .xlsx workbook ({type(exc).__name__}: {str(exc)[:120]})",
            file=file,
            hint="check that the file is an Excel workbook, or export the sheet as CSV",
        ) from None
    if cells is None:
        raise KincalInputError("workbook has no worksheets", file=file, hint="put the data on the first sheet")
    rows = []
    for number, values in enumerate(cells, start=1):
        fields = [_cell_text(value) for value in values]
        if any(fields):
            rows.append((number, fields))
    return rows


def _cell_text(value) -> str:
    # Numbers are turned into text losslessly, so that spreadsheet and CSV
    # cells go through the same parsing and checks.
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value).strip()


# --------------------------------------------------------------------------
# Header names
# --------------------------------------------------------------------------


def merged_header_field(header: list[str], wanted) -> str | None:
    """The first header field made of several names, one of them ``wanted``."""
    for name in header:
        tokens = [name_key(t) for t in re.split(r"[,;\s]+", name) if t]
        if len(tokens) > 1 and any(wanted(t) for t in tokens):
            return name
    return None


def merged_header_text(delimiter: str, header_line: int, field: str) -> str:
    """The message part telling that the header split at `delimiter` left `field` as one name."""
    return (
        f"the header was split at {_DELIMITER_NAMES[delimiter]}s (the delimiter detected on line "
        f"{header_line}), which leaves {field!r} as one column name"
    )


def _is_known_key(key: str) -> bool:
    """Whether a normalized name is a column some kincal reader uses."""
    return SIMPLE_KEYS.fullmatch(key) is not None or key in TRACKER_KEYS


def name_key(name: str) -> str:
    """A header name without white space and underscores, lower case (``"Point ID"`` → ``"pointid"``)."""
    return re.sub(r"[\s_]+", "", name).lower()


# --------------------------------------------------------------------------
# Values
# --------------------------------------------------------------------------


def parse_groups(table: Table, records, *groups) -> list[np.ndarray | None]:
    """Parse the cells of column groups into arrays, row by row.

    Returns one (len(records), len(group)) array per group, None for a
    group that is None.  The first bad cell in file order raises.

    Parameters
    ----------
    table : Table
        The file, for messages and its decimal-comma rule.
    records : list of (int, list of str)
        The records to parse (``table.records`` or a selection of them).
    *groups : list of Column or None

    Raises
    ------
    KincalInputError
        For the first empty cell, or one that is not a finite number below 1e9 in magnitude.
    """
    columns = [c for group in groups if group is not None for c in group]
    values = None if table.decimal_comma else _plain_numbers(records, [c.index for c in columns])
    if values is None:  # a cell the quick path does not take: cell by cell, the first bad one raises
        values = np.empty((len(records), len(columns)))
        for i, (line, fields) in enumerate(records):
            for j, column in enumerate(columns):
                values[i, j] = _number(table, line, column, fields[column.index])
    result, start = [], 0
    for group in groups:
        if group is None:
            result.append(None)
        else:
            result.append(values[:, start : start + len(group)])
            start += len(group)
    return result


def _plain_numbers(records, indices: list[int]) -> np.ndarray | None:
    """The cells ``indices`` of every record as a (len(records), len(indices)) array, if each is a
    number :func:`_number` accepts (no decimal comma) — else None.

    The quick path of :func:`parse_groups`: one ``float`` per cell instead of a regular
    expression and an error message prepared per cell. ``float`` accepts more than
    :data:`_NUMBER` does (``nan``, ``inf``, ``1_000``, non-ASCII digits, surrounding white space);
    those are ruled out before (no ``_`` or non-ASCII character; cells arrive stripped, and inner
    white space fails ``float``) or after (non-finite and out-of-range values fail the bound).
    """
    values = np.empty((len(records), len(indices)))
    for start in range(0, len(records), _QUICK_ROWS):  # in blocks: the temporary lists stay small
        block = records[start : start + _QUICK_ROWS]
        try:
            cells = [fields[i] for _, fields in block for i in indices]
            text = "".join(cells)
            if "_" in text or not text.isascii():
                return None
            values[start : start + len(block)] = np.array(list(map(float, cells))).reshape(len(block), len(indices))
        except (ValueError, IndexError):
            return None
    return values if bool(np.all(np.abs(values) < _MAX_ABS_VALUE)) else None


#: Rows per block of :func:`_plain_numbers`.
_QUICK_ROWS = 4096


def _number(table: Table, line: int, column: Column, text: str) -> float:
    value = None
    if not text:
        message, hint = "value is missing", "fill in the value or remove the row"
    else:
        shown = repr(text if len(text) <= 40 else text[:37] + "...")
        message, hint = f"value {shown} is not a number", "fix or remove the row"
        if _NUMBER.fullmatch(text):
            value = float(text)
        elif table.decimal_comma and _DECIMAL_COMMA_NUMBER.fullmatch(text):
            value = float(text.replace(",", "."))
        elif _NON_FINITE.fullmatch(text):
            message = f"value {shown} is not a finite number"
            hint = "replace it with a measured value or remove the row"
        if value is not None and not abs(value) < _MAX_ABS_VALUE:
            value, message = None, f"value {shown} is out of range (|value| must be below {_MAX_ABS_VALUE:g})"
    if value is None:
        raise KincalInputError(message, file=table.file, row=line, column=column.name, hint=hint)
    return value
