"""What the command line prints: rich on a terminal, kincal's own plain text everywhere else.

On a terminal (the stream's ``isatty()``) every message and table goes to a rich console, made
on first use (rich is imported only then): colour, tables drawn with box characters, text wrapped
at the terminal's width, live progress.

Anywhere else (a pipe, a file, ``subprocess``, CI, click's ``CliRunner``) kincal writes plain text
itself, laid out for programs rather than eyes (docs/cli-output.md):

* a message is written as one line, exactly as composed: its console-markup tags (``[bold]``,
  ``[/yellow]``, ...) removed and its escapes (:func:`escape`) undone, never wrapped;
* a :class:`Table` is written as tab-separated values: ``# title``, the header row, one line per
  row, ``# caption``, then an empty line that ends the table (tabs and line breaks inside a cell
  become spaces).

``KINCAL_RICH=1`` sends everything to rich even off a terminal (``0``: plain text even on one).
"""

from __future__ import annotations

import codecs
import errno
import os
import re
import sys

__all__ = ["Console", "Table", "begin_command", "console_streams", "error_line", "escape", "plain_markup", "printable"]

#: A console-markup tag, as rich recognises one: ``[`` + a lower-case letter, ``#``, ``/`` or ``@``
#: + anything up to the next ``]`` without another ``[`` in between, after any run of backslashes.
_TAG = re.compile(r"(\\*)\[([a-z#/@][^[]*?)]")
#: White space that would split a tab-separated cell.
_CELL_BREAK = re.compile(r"[\t\r\n]")


def escape(text: str) -> str:
    """``text`` with every ``[`` that would open a markup tag escaped, so that it prints as it is
    (on a terminal through rich, and off one through :func:`plain_markup`).

    The same result as ``rich.markup.escape``: a backslash before each tag-like ``[...]`` (the
    backslashes already in front of it doubled), and one more backslash at the end when the text
    ends in a single backslash (so that a tag after it stays a tag).
    """
    out = _TAG.sub(lambda m: m.group(1) * 2 + "\\[" + m.group(2) + "]", text)
    return out + "\\" if out.endswith("\\") and not out.endswith("\\\\") else out


def plain_markup(text: str) -> str:
    """The characters of console markup ``text`` without its tags: what rich shows of it, colour aside.

    Every tag is dropped (kincal's are styles: ``[bold]``, ``[yellow]``, ``[/]``, ...); an escaped
    tag ``\\[...]`` prints as ``[...]``; a backslash pair before a tag prints as one backslash.
    """
    if "[" not in text:
        return text
    out: list[str] = []
    pos = 0
    for m in _TAG.finditer(text):
        out.append(text[pos:m.start()].replace("\\[", "["))
        literal, escaped = divmod(len(m.group(1)), 2)
        out.append("\\" * literal)
        if escaped:  # an escaped tag prints as written, without its escaping backslash
            out.append("[" + m.group(2) + "]")
        pos = m.end()
    out.append(text[pos:].replace("\\[", "["))
    return "".join(out)


def _cell(value, markup: bool = True) -> str:
    """A table cell as one tab-free line of plain text (``None``: empty)."""
    if value is None:
        return ""
    text = plain_markup(value) if markup and isinstance(value, str) else str(value)
    return _CELL_BREAK.sub(" ", text)


class Table:
    """A table of text cells for :meth:`Console.print`: tab-separated off a terminal, a
    ``rich.table.Table`` (:meth:`to_rich`) on one.

    Headers, cells, ``title`` and ``caption`` are console markup (escape free text with :func:`escape`).
    """

    def __init__(self, *headers: str, title: str | None = None, caption: str | None = None):
        self.title = title
        self.caption = caption
        self.headers: list[str] = []
        self.justify: list[str] = []
        self.no_wrap: list[bool] = []
        self.rows: list[list[str]] = []
        for h in headers:
            self.add_column(h)

    def add_column(self, header: str = "", *, justify: str = "left", no_wrap: bool = False) -> None:
        """A column; ``justify`` "left", "right" or "center" and ``no_wrap`` (never wrap its cells)
        shape it on a terminal only."""
        self.headers.append(header)
        self.justify.append(justify)
        self.no_wrap.append(no_wrap)
        for row in self.rows:
            row.append("")

    def add_row(self, *cells) -> None:
        """One row of strings (``None``: an empty cell); a short row is filled with empty cells, a
        long one adds columns with an empty header."""
        while len(cells) > len(self.headers):
            self.add_column("")
        self.rows.append(["" if c is None else c for c in cells] + [""] * (len(self.headers) - len(cells)))

    @classmethod
    def from_rich(cls, table) -> Table:
        """The cells, headers, title and caption of a ``rich.table.Table`` whose cells are strings
        of markup or ``rich.text.Text`` (a table the library makes for the terminal)."""

        def markup(value) -> str | None:
            return value if value is None or isinstance(value, str) else escape(str(value))

        t = cls(title=markup(table.title), caption=markup(table.caption))
        for col in table.columns:
            t.add_column(markup(col.header) or "", justify=col.justify, no_wrap=col.no_wrap)
        for row in zip(*(list(col.cells) for col in table.columns)):
            t.add_row(*(markup(c) for c in row))
        return t

    def __repr__(self) -> str:
        return f"Table(title={self.title!r}, caption={self.caption!r}, headers={self.headers!r}, rows={self.rows!r})"

    def tsv(self) -> str:
        """The table as kincal prints it off a terminal: ``# title``, the header row, the rows,
        ``# caption`` and an empty line; cells tab-separated and markup removed."""
        lines = []
        if self.title:
            lines.append("# " + _cell(self.title))
        lines += ["\t".join(_cell(c) for c in row) for row in (self.headers, *self.rows)]
        if self.caption:
            lines.append("# " + _cell(self.caption))
        return "".join(line + "\n" for line in lines) + "\n"

    def to_rich(self):
        """The same table as a ``rich.table.Table`` (imports rich)."""
        from rich.table import Table as RichTable

        t = RichTable(title=self.title, caption=self.caption)
        for header, justify, no_wrap in zip(self.headers, self.justify, self.no_wrap):
            t.add_column(header, justify=justify, no_wrap=no_wrap)
        for row in self.rows:
            t.add_row(*row)
        return t

    def __rich__(self):
        return self.to_rich()


def _choice() -> bool | None:
    """``KINCAL_RICH``: True (``1``) rich everywhere, False (``0``) plain everywhere, None (unset
    or empty) rich on a terminal only."""
    value = os.environ.get("KINCAL_RICH", "").strip()
    return None if not value else value != "0"


_CONSOLES: list = []


class Console:
    """kincal's console on stdout (or stderr): :meth:`print` a message or a :class:`Table`, through
    rich on a terminal and as plain text (module docstring) anywhere else."""

    def __init__(self, stderr: bool = False):
        self._stderr = stderr
        self._console = None
        self._quiet = False
        _CONSOLES.append(self)

    def _stream(self):
        return sys.stderr if self._stderr else sys.stdout

    def is_terminal(self) -> bool:
        """Whether output goes to rich: the stream is a terminal (or ``KINCAL_RICH`` says so)."""
        choice = _choice()
        if choice is not None:
            return choice
        try:
            return bool(self._stream().isatty())
        except (AttributeError, ValueError, OSError):
            return False

    @property
    def real(self):
        """The rich ``Console`` on the same stream (made on first use), for rich APIs that take one
        (``Progress(console=...)``)."""
        if self._console is None:
            from rich.console import Console as RichConsole

            # emoji=False: a file or robot name with ":…:" in it prints as it is. Off a terminal
            # (KINCAL_RICH=1) rich lays out at 120 columns, not its 80.
            stream = self._stream()
            try:
                width = None if stream.isatty() else 120
            except (AttributeError, ValueError, OSError):
                width = 120
            self._console = RichConsole(stderr=self._stderr, width=width, emoji=False)
        return self._console

    @property
    def width(self) -> int:
        """The width text is laid out at on a terminal (the terminal's); 120 off one."""
        return self.real.width if self.is_terminal() else 120

    def print(self, obj="", *, markup: bool = True, soft_wrap: bool = False, highlight: bool | None = None) -> None:
        """Print one message (a string of console markup; ``markup=False``: printed as it is) or a
        :class:`Table`. On a terminal ``soft_wrap`` (no wrapping at the terminal's width) and
        ``highlight`` (rich's colouring of numbers and the like) are rich's; off one a message is
        never wrapped and nothing is coloured."""
        if self.is_terminal():
            self.real.print(obj, markup=markup, soft_wrap=soft_wrap, highlight=highlight)
            return
        if self._quiet:
            return
        if isinstance(obj, Table):
            text = obj.tsv()
        else:
            text = plain_markup(obj) if markup and isinstance(obj, str) else str(obj)
            text += "\n"
        self._write(text)

    def _write(self, text: str) -> None:
        if self._quiet:
            return
        stream = self._stream()
        try:
            if stream is None:  # the process was started with this stream closed
                raise OSError(errno.EBADF, "the stream is closed")
            stream.write(printable(text, stream))
            stream.flush()
        except (OSError, ValueError) as exc:  # ValueError: a closed file object
            self._lost(stream, exc)

    def _lost(self, stream, exc: BaseException) -> None:
        """The stream cannot take output (docs/cli-output.md, "When a stream fails"): nothing more
        is written to it; a broken pipe or stderr is quiet, any other stdout failure ends the command
        (exit 1) unless it already published its files, which a warning then says."""
        self._quiet = True
        _silence(stream)
        if self._stderr or isinstance(exc, BrokenPipeError):
            return
        cause = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        if _published_since_start():
            error_line(f"warning: standard output: {cause}; kincal's further messages are not shown "
                       "(the files it wrote are complete)")
            return
        from ..errors import KincalError

        raise KincalError(f"cannot write to standard output ({cause}); nothing was written")


#: The count of published outputs (kincal.io.outputs) when the current command started.
_PUBLISHED_AT_START = 0


def _published_count() -> int:
    outputs = sys.modules.get("kincal.io.outputs")  # not imported: nothing was published
    return getattr(outputs, "PUBLISHED", 0) if outputs is not None else 0


def begin_command() -> None:
    """Mark the start of one command (:func:`kincal.cli.main`): its consoles print again, and
    outputs published by earlier commands of the process do not count as its own."""
    global _PUBLISHED_AT_START
    _PUBLISHED_AT_START = _published_count()
    for console in _CONSOLES:
        console._quiet = False


def _published_since_start() -> bool:
    return _published_count() > _PUBLISHED_AT_START


def _silence(stream) -> None:
    """Point a failed stream's file descriptor at the null device, so that Python's final flush
    of what is still buffered does not fail again at exit (a second error, exit status 120)."""
    try:
        fd = stream.fileno()
    except (AttributeError, ValueError, OSError):
        return
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        return
    try:
        os.dup2(devnull, fd)
    except OSError:
        pass
    finally:
        os.close(devnull)


#: What a console that cannot show a character prints instead (ASCII).
_FALLBACK = str.maketrans({"µ": "u", "σ": "sigma", "→": "->", "←": "<-", "—": "-", "–": "-", "±": "+/-",
                           "×": "x", "≥": ">=", "≤": "<=", "°": " deg", "≈": "~", "…": "...", "·": "*",
                           "’": "'", "‘": "'", "“": '"', "”": '"', "Δ": "d", "φ": "phi", "θ": "theta",
                           "α": "alpha", "β": "beta", "γ": "gamma", "χ": "chi", "²": "^2", "³": "^3",
                           "⁻": "^-", "¹": "^1", "√": "sqrt", "∞": "inf", "≠": "!=", "✓": "ok", "✗": "x",
                           "│": "|", "─": "-", "ä": "ae", "ö": "oe", "ü": "ue", "Ä": "Ae", "Ö": "Oe",
                           "Ü": "Ue", "ß": "ss", "é": "e", "è": "e"})


def _fallback(exc):
    """Codec error handler ``kincal-fallback``: a character the console's encoding lacks is written
    as its ASCII spelling (µ → u, σ → sigma, → → ->, — → -) or ``?``; a byte of a file name that was
    not valid in the locale (a surrogate escape) is written back as that byte."""
    if not isinstance(exc, UnicodeEncodeError):
        raise exc
    out = []
    for ch in exc.object[exc.start:exc.end]:
        if 0xDC80 <= ord(ch) <= 0xDCFF:
            out.append(bytes([ord(ch) - 0xDC00]))
        else:
            text = ch.translate(_FALLBACK)
            out.append((text if text.isascii() and text != ch else "?").encode("ascii"))
    return b"".join(out), exc.end


codecs.register_error("kincal-fallback", _fallback)


def printable(text: str, stream) -> str:
    """``text`` as the stream's encoding can show it: unchanged on a UTF-8 console; on another
    (a C locale's ASCII, Latin-1) kincal's symbols in ASCII (µ → u, σ → sigma, → → ->, — → -)
    and any other character the encoding lacks as ``?``."""
    encoding = getattr(stream, "encoding", None) or "utf-8"
    errors = getattr(stream, "errors", None) or "strict"
    try:
        text.encode(encoding, errors)
        return text
    except UnicodeEncodeError:
        pass
    except LookupError:
        return text
    keep = errors in ("surrogateescape", "kincal-fallback")
    data = text.encode(encoding, "kincal-fallback")
    return data.decode(encoding, "surrogateescape" if keep else "replace")


def console_streams():
    """A context manager for one command: stdout and stderr that cannot encode a character write
    the fallback of :func:`printable` instead of failing (click's help and usage lines included)."""
    import contextlib

    @contextlib.contextmanager
    def manage():
        changed = []
        for name in ("stdout", "stderr"):
            stream = getattr(sys, name)
            encoding = (getattr(stream, "encoding", None) or "utf-8").lower().replace("_", "-")
            if encoding in ("utf-8", "utf8") or not hasattr(stream, "reconfigure"):
                continue
            try:
                old = stream.errors
                stream.reconfigure(errors="kincal-fallback")
            except (AttributeError, ValueError, OSError, LookupError):
                continue
            changed.append((stream, old))
        try:
            yield
        finally:
            for stream, old in changed:
                try:
                    stream.reconfigure(errors=old)
                except (AttributeError, ValueError, OSError):
                    pass

    return manage()


def error_line(text: str) -> None:
    """One line on stderr (an error, a warning), shown as the console can; nothing when stderr is
    closed or failing — the exit status still says what happened."""
    stream = sys.stderr
    if stream is None:
        return
    try:
        stream.write(printable(text, stream) + "\n")
        stream.flush()
    except (OSError, ValueError):
        _silence(stream)
