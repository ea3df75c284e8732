"""kincal's terminal output: rich on a terminal, a small exact plain-text writer everywhere else.

On a terminal the CLI prints through rich (colour, live progress). When the output stream is a
file or a pipe (scripts, CI, benchmarks, ``subprocess``, click's ``CliRunner``) the colour is off
and what rich writes is plain text: console markup removed, words wrapped at the console width,
tables drawn with box characters. :class:`Console` writes that text itself, byte for byte what
rich would write for the same call, and never imports rich (~25 ms of a short command's start).

The plain writer covers what kincal prints: strings with kincal's own markup tags and escaped
brackets (:func:`escape`), with or without ``soft_wrap``, and :class:`Table` (rich's default
heavy-headed box, title and caption, left / right / centre columns, cells wrapped or shortened
with "…" when the table is wider than the console, as rich does). Anything else — another
renderable, a style, a markup tag it does not know, a character that is not exactly one terminal
cell wide (East Asian wide, combining, control, emoji), a console that is a terminal or that an
environment setting changes (``FORCE_COLOR``, ``TTY_COMPATIBLE``, ``COLUMNS``, ``NO_COLOR``,
``TERM=dumb``, Jupyter, ...), a stream that is not UTF-8, Windows — goes to rich unchanged.
``KINCAL_RICH=1`` sends everything to rich (``0`` or empty: the default). ``tests/test_term.py``
renders generated texts and tables through both writers and checks they are identical.
"""

from __future__ import annotations

import os
import re
import sys

#: Characters that every unicode table rich ships measures as one terminal cell and that are
#: not white space: Latin, Greek, Cyrillic, general punctuation (dashes, quotes, "…"), super- and
#: subscripts, currency, letter-like symbols, number forms, arrows, mathematical operators, box
#: drawing and geometric shapes (tests/test_term.py checks each against rich's tables).
_ONE_CELL_RANGES = ("\x21-\x7e", "\xa1-\xac", "\xae-\u02ff", "\u0370-\u0482", "\u2010-\u2027",
                    "\u2030-\u205e", "\u2070-\u2071", "\u2074-\u208e", "\u2090-\u209c", "\u20a0-\u20c0",
                    "\u2100-\u218b", "\u2190-\u22ff", "\u2500-\u25fc", "\u2800-\u28ff")
#: A text the plain writer may lay out: one-cell characters, spaces and line breaks only.
_PLAIN_TEXT = re.compile("[ \n" + "".join(_ONE_CELL_RANGES) + "]*")

#: A console-markup tag as rich recognises one: ``[`` + a lower-case letter, ``#``, ``/`` or ``@``
#: + anything up to the next ``]`` without another ``[``, after any run of backslashes.
_TAG = re.compile(r"(\\*)\[([a-z#/@][^[]*?)]")
#: The style tags the plain writer drops (rich's normal form of each is its own name).
_STYLES = frozenset({"bold", "dim", "italic", "underline", "reverse", "strike", "black", "red", "green", "yellow",
                     "blue", "magenta", "cyan", "white"})

#: A word of rich's word wrap: the non-space run with the spaces around it.
_WORD = re.compile(r"\s*\S+\s*")
_TRAILING_SPACE = re.compile(r"\s+$")

# rich's default table box, HEAVY_HEAD: (left, horizontal, divider, right) for the top edge, the
# header row's verticals, the rule under the header, the body rows' verticals and the bottom edge.
_BOX_TOP = ("┏", "━", "┳", "┓")
_BOX_HEAD = ("┃", "┃", "┃")
_BOX_HEAD_RULE = ("┡", "━", "╇", "┩")
_BOX_BODY = ("│", "│", "│")
_BOX_BOTTOM = ("└", "─", "┴", "┘")

#: Environment settings under which rich may treat a pipe as a terminal or lay out differently.
_RICH_ENVIRONMENT = ("FORCE_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE", "NO_COLOR", "COLUMNS", "LINES",
                     "JUPYTER_COLUMNS", "JUPYTER_LINES", "DATABRICKS_RUNTIME_VERSION", "UNICODE_VERSION")


def escape(text: str) -> str:
    """``text`` with every ``[`` that would open a markup tag escaped, so that it prints as it is.

    The same result as ``rich.markup.escape``: a backslash before each tag-like ``[...]`` (the
    backslashes already in front of it doubled), and one more backslash at the end when the text
    ends in a single backslash.
    """
    out = _TAG.sub(lambda m: m.group(1) * 2 + "\\[" + m.group(2) + "]", text)
    return out + "\\" if out.endswith("\\") and not out.endswith("\\\\") else out


def markup_plain(text: str) -> str | None:
    """The characters rich prints for console markup ``text`` when colour is off, or None when the
    markup is beyond the plain writer (a tag other than a simple style, a tag with parameters, a
    closing tag that closes nothing — rich raises for that one)."""
    if "[" not in text:
        return text
    out: list[str] = []
    open_tags: list[str] = []
    pos = 0
    for m in _TAG.finditer(text):
        backslashes, body = m.group(1), m.group(2)
        start = m.start()
        if start > pos:
            out.append(text[pos:start].replace("\\[", "["))
        literal, escaped = divmod(len(backslashes), 2)
        out.append("\\" * literal)
        pos = m.end()
        if escaped:  # an escaped tag prints as written, without its escaping backslash
            out.append(m.group(0)[len(backslashes):])
            continue
        if body.startswith("/"):
            name = body[1:].strip()
            if not name:
                if not open_tags:
                    return None
                open_tags.pop()
            elif name in _STYLES and name in open_tags:
                del open_tags[len(open_tags) - 1 - open_tags[::-1].index(name)]
            else:
                return None
        elif body in _STYLES:
            open_tags.append(body)
        else:
            return None
    out.append(text[pos:].replace("\\[", "["))
    return "".join(out)


def _break_offsets(line: str, width: int, fold: bool) -> list[int]:
    """Where rich's word wrap breaks ``line`` (one-cell characters) to fit ``width`` columns:
    before a word that does not fit the rest of the line; a word longer than a whole line is cut
    into ``width``-long pieces (``fold``) or starts a line of its own (to be shortened)."""
    breaks: list[int] = []
    used = 0
    for m in _WORD.finditer(line):
        start, word = m.start(), m.group(0)
        length = len(word.rstrip())
        if width - used >= length:
            used += len(word)
        elif length > width:
            if fold:
                pieces = [word[i:i + width] for i in range(0, len(word), width)]
                for piece in pieces[:-1]:
                    if start:
                        breaks.append(start)
                    start += len(piece)
                if start:
                    breaks.append(start)
                used = len(pieces[-1])
            else:
                if start:
                    breaks.append(start)
                used = len(word)
        elif used and start:
            breaks.append(start)
            used = len(word)
    return breaks


def _shorten(line: str, width: int, overflow: str) -> str:
    if len(line) <= width:
        return line
    return line[:max(width - 1, 0)] + "…" if overflow == "ellipsis" else line[:width]


def wrap(text: str, width: int, justify: str = "default", overflow: str = "fold", no_wrap: bool = False) -> list[str]:
    """The lines rich's ``Text.wrap`` makes of ``text`` (one-cell characters) at ``width`` columns.

    Lines break at the ``\\n`` and between words; a line keeps the spaces after its last word up
    to the width. ``justify`` "left" pads each line to the width, "right" and "center" strip its
    trailing spaces and pad on the left (and right); ``overflow`` "fold" cuts over-long words,
    "ellipsis" shortens them to end in "…"; ``no_wrap`` breaks only at the ``\\n`` (and shortens).
    """
    lines: list[str] = []
    for line in text.split("\n"):
        offsets = [] if no_wrap else _break_offsets(line, width, fold=overflow == "fold")
        bounds = [0, *offsets, len(line)]
        for a, b in zip(bounds, bounds[1:]):
            piece = line[a:b]
            if len(piece) > width and not no_wrap:  # spaces beyond the width go; the words stay
                m = _TRAILING_SPACE.search(piece)
                if m is not None:
                    piece = piece[:len(piece) - min(len(m.group(0)), len(piece) - width)]
            if justify == "left":
                piece = _shorten(piece, width, overflow).ljust(width)
            elif justify in ("right", "center"):
                piece = _shorten(piece.rstrip(), width, overflow)
                left = width - len(piece) if justify == "right" else (width - len(piece)) // 2
                piece = (" " * left + piece).ljust(width)
            lines.append(_shorten(piece, width, overflow))
    return lines


class Table:
    """A table for :class:`Console`: rich's ``Table`` as kincal uses it, drawn plainly when the
    output is not a terminal and as a ``rich.table.Table`` (:meth:`rich_table`) otherwise.

    Headers, cells, ``title`` and ``caption`` are console markup, as in rich.
    """

    def __init__(self, *headers: str, title: str | None = None, caption: str | None = None):
        self.title = title
        self.caption = caption
        self.columns: list[dict] = []
        self.rows: list[list] = []
        self._calls: list[tuple[str, tuple, dict]] = []  # replayed on a rich Table by rich_table()
        for h in headers:
            self.add_column(h)

    def add_column(self, header: str = "", *, justify: str = "left", no_wrap: bool = False) -> None:
        """A column; ``justify`` "left", "right" or "center"; ``no_wrap``: never wrap its cells."""
        self._calls.append(("add_column", (header,), {"justify": justify, "no_wrap": no_wrap}))
        self.columns.append({"header": header, "justify": justify, "no_wrap": no_wrap, "late": bool(self.rows)})

    def add_row(self, *cells) -> None:
        """One row (strings; ``None`` is an empty cell). As in rich, a short row is filled with
        empty cells and a long one adds columns with an empty header."""
        self._calls.append(("add_row", cells, {}))
        cells = ["" if c is None else c for c in cells]
        for _ in range(len(cells) - len(self.columns)):
            self.columns.append({"header": "", "justify": "left", "no_wrap": False, "late": False})
            for row in self.rows:
                row.append("")
        self.rows.append(cells + [""] * (len(self.columns) - len(cells)))

    def __repr__(self) -> str:
        return f"Table(title={self.title!r}, caption={self.caption!r}, columns={self.columns!r}, rows={self.rows!r})"

    def rich_table(self):
        """The same table as a ``rich.table.Table`` (imports rich)."""
        from rich.table import Table as RichTable

        t = RichTable(title=self.title, caption=self.caption)
        for name, args, kwargs in self._calls:
            getattr(t, name)(*args, **kwargs)
        return t

    def __rich__(self):
        return self.rich_table()

    def plain(self, width: int) -> str | None:
        """The table as rich draws it at console ``width`` without colour, or None when that is
        beyond the plain writer (non-string cells, unknown markup, characters not one cell wide, a
        console too narrow for the columns)."""
        n = len(self.columns)
        avail = width - (n + 1)  # the room for the columns between the n + 1 vertical lines
        if not n or avail < 3 or any(c["late"] or c["justify"] not in ("left", "right", "center")
                                     for c in self.columns):
            return None  # (rich keeps only as many rows as a column added after them has cells)
        grid = [[c["header"] for c in self.columns], *self.rows]
        cells = []
        for row in grid:
            texts = [markup_plain(c) if isinstance(c, str) else None for c in row]
            if any(t is None or not _is_plain(t) for t in texts):
                return None
            cells.append(texts)
        widths = _column_widths(cells, [c["no_wrap"] for c in self.columns], avail)
        if widths is None:
            return None
        table_width = sum(widths) + n + 1
        notes = []
        for note in (self.title, self.caption):  # rich prints them only when they are not empty
            text = (markup_plain(note) if isinstance(note, str) else None) if note else ""
            if text is None or not _is_plain(text):
                return None
            notes.append(wrap(text, table_width, "center") if note else [])
        lines = notes[0]
        lines.append(_rule(_BOX_TOP, widths))
        for i, row in enumerate(cells):
            rendered = [wrap(t, w - 2, c["justify"], "ellipsis", c["no_wrap"])
                        for t, w, c in zip(row, widths, self.columns)]
            height = max(len(r) for r in rendered)
            edges = _BOX_HEAD if i == 0 else _BOX_BODY
            for r, w in zip(rendered, widths):
                blank = [" " * (w - 2)] * (height - len(r))
                r[:] = blank + r if i == 0 else r + blank  # the header is aligned at the bottom
            for k in range(height):
                lines.append(edges[0] + edges[1].join(f" {r[k]} " for r in rendered) + edges[2])
            if i == 0:
                lines.append(_rule(_BOX_HEAD_RULE, widths))
        lines.append(_rule(_BOX_BOTTOM, widths))
        lines += notes[1]
        return "\n".join(lines) + "\n"


def _rule(box: tuple[str, str, str, str], widths: list[int]) -> str:
    return box[0] + box[2].join(box[1] * w for w in widths) + box[3]


def _reduce(total: int, ratios: list[int], maximums: list[int], values: list[int]) -> list[int]:
    """``values`` less ``total`` shared out in proportion to ``ratios`` (each share rounded
    half to even, at most its ``maximums``), as rich shrinks a table's columns."""
    ratios = [r if m else 0 for r, m in zip(ratios, maximums)]
    left_ratio = sum(ratios)
    out = []
    for r, m, v in zip(ratios, maximums, values):
        if r and left_ratio > 0:
            share = min(m, round(r * total / left_ratio))
            out.append(v - share)
            total -= share
            left_ratio -= r
        else:
            out.append(v)
    return out


def _column_widths(cells: list[list[str]], no_wrap: list[bool], avail: int) -> list[int] | None:
    """Column widths (padding included) as rich lays a table out in ``avail`` columns: each as wide
    as its widest line + 2, at most ``avail``; when they do not fit, the widest wrappable columns
    are narrowed to the next widest in turn, then all evenly. None when a column with text would
    have less than one column of room for it (rich's layout is not reproduced there)."""
    natural = [max(len(line) for row in cells for line in row[j].split("\n")) + 2 for j in range(len(cells[0]))]
    widths = [min(w, avail) for w in natural]
    if sum(widths) <= avail:
        return widths
    wrappable = [not nw for nw in no_wrap]
    excess = sum(widths) - avail
    if any(wrappable):
        while excess > 0:
            widest = max(w for w, ok in zip(widths, wrappable) if ok)
            second = max((w if ok and w != widest else 0) for w, ok in zip(widths, wrappable))
            if widest == second:
                break
            ratios = [1 if ok and w == widest else 0 for w, ok in zip(widths, wrappable)]
            widths = _reduce(excess, ratios, [min(excess, widest - second)] * len(widths), widths)
            excess = sum(widths) - avail
    if excess > 0:
        widths = _reduce(excess, [1] * len(widths), widths, widths)
    return widths if all(w >= 3 or w == n == 2 for w, n in zip(widths, natural)) else None


def _is_plain(text: str) -> bool:
    return _PLAIN_TEXT.fullmatch(text) is not None


def _width(stream) -> int | None:
    """The console width kincal asks rich for: the terminal's (None) on a terminal or when
    ``COLUMNS`` is set, else 120 columns (rich would use 80 for a file or pipe)."""
    if os.environ.get("COLUMNS"):
        return None
    return None if stream.isatty() else 120


def _plain_possible() -> bool:
    """Whether nothing in the process or its environment makes rich's output differ from the
    plain writer's (checked once, when a console is first used, as rich reads them then)."""
    env = os.environ
    if env.get("KINCAL_RICH", "0") not in ("", "0") or any(k in env for k in _RICH_ENVIRONMENT):
        return False
    if env.get("TERM", "").lower() in ("dumb", "unknown") or sys.platform == "win32":
        return False
    import builtins

    if hasattr(builtins, "get_ipython"):  # IPython / Jupyter: rich renders for the notebook
        return False
    return not getattr(sys.stdin, "__module__", "").startswith("idlelib")


class Console:
    """kincal's console on stdout (or stderr): ``print`` like rich's ``Console.print``; plain
    text when the stream is not a terminal, rich (made on first need, width 120 on a file or
    pipe, no emoji codes) for everything the plain writer does not reproduce exactly."""

    def __init__(self, stderr: bool = False):
        self._stderr = stderr
        self._console = None
        self._setup: tuple[int | None, bool] | None = None  # (width, plain allowed), at first use
        self._quiet = False

    def _stream(self):
        return sys.stderr if self._stderr else sys.stdout

    def _settings(self) -> tuple[int | None, bool]:
        if self._setup is None:
            try:
                width = _width(self._stream())
            except (AttributeError, ValueError, OSError):
                width = None
            self._setup = (width, width is not None and _plain_possible())
        return self._setup

    @property
    def real(self):
        """The rich ``Console`` itself, for rich APIs that take one (``Progress(console=...)``)."""
        if self._console is None:
            from rich.console import Console as RichConsole

            # emoji=False: kincal writes no emoji codes, and a file or robot name with ":…:" in it
            # must print as it is (it also spares every command the import of rich's emoji table).
            self._console = RichConsole(stderr=self._stderr, width=self._settings()[0], emoji=False)
        return self._console

    @property
    def width(self) -> int:
        """The console width in columns."""
        width = self._settings()[0]
        return width if width is not None else self.real.width

    def __getattr__(self, name):
        if name.startswith("_"):  # (not forwarded: copy / pickle probe them before __init__ ran)
            raise AttributeError(name)
        return getattr(self.real, name)

    def print(self, *objects, sep: str = " ", end: str = "\n", **options) -> None:
        """Print ``objects`` as rich's ``Console.print`` would (same arguments)."""
        text = self._plain(objects, sep, end, options)
        if text is None:
            self.real.print(*objects, sep=sep, end=end, **options)
        elif not self._quiet:
            self._write(text)

    def _plain(self, objects, sep, end, options) -> str | None:
        """What rich would write for this call, or None when the plain writer cannot say."""
        width, plain = self._settings()
        if not plain:
            return None
        stream = self._stream()
        try:
            if (stream is None or hasattr(stream, "rich_proxied_file") or stream.isatty()
                    or not (getattr(stream, "encoding", None) or "utf-8").lower().startswith("utf")):
                return None
        except (AttributeError, ValueError, OSError):
            return None
        if not set(options) <= {"highlight", "markup", "soft_wrap"}:
            return None  # (highlighting only colours, it never changes the characters)
        markup = options.get("markup") in (None, True)
        if len(objects) == 1 and isinstance(objects[0], Table):
            return objects[0].plain(width) if set(options) <= {"highlight"} and end == "\n" else None
        if not all(type(o) is str for o in objects) or not _is_plain(sep) or not _is_plain(end):
            return None
        parts = [markup_plain(o) if markup else o for o in objects]
        if any(p is None or not _is_plain(p) for p in parts):
            return None
        text = sep.join(parts)
        if options.get("soft_wrap"):  # no wrapping, no cropping
            return text + end
        out = "\n".join(wrap(text, width)) + end
        return "\n".join(line[:width] for line in out.split("\n"))

    def _write(self, text: str) -> None:
        stream = self._stream()
        try:
            stream.write(text)
            stream.flush()
        except BrokenPipeError:  # as rich does: no further output, exit status 1
            self._quiet = True
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            raise SystemExit(1) from None
