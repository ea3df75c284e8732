"""kincal.cli.term, the plain-text writer for output that is not a terminal, against rich itself.

Every property renders generated text or tables through the plain writer and through rich
(imported here, on a file, at the same width, as kincal's consoles are set up) and asserts the
two outputs are the same characters; the subprocess tests check that the commands users script
(`calibrate`, `robots`, `show`, `--help`) never import rich off a terminal and print what rich
prints.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rich.console import Console as RichConsole
from rich.markup import escape as rich_escape
from rich.markup import render as rich_render

from kincal.cli import term
from tests import paths

SRC = str(paths.SRC)
FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _rich(obj, width: int, **kwargs) -> str:
    buf = io.StringIO()
    # a file, not a terminal, whatever this process's environment says (FORCE_COLOR, TTY_COMPATIBLE)
    RichConsole(file=buf, width=width, emoji=False, force_terminal=False).print(obj, **kwargs)
    return buf.getvalue()


def _plain(obj, width: int, end: str = "\n", **kwargs) -> str | None:
    c = term.Console()
    c._setup = (width, True)  # a file at this width, nothing in the environment against plain output
    return c._plain((obj,), " ", end, kwargs)


# --------------------------------------------------------------------------------------------
# Generated text: words, numbers, one-cell unicode, markup, escaped brackets, odd spacing
# --------------------------------------------------------------------------------------------

_LETTERS = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789σ→—±µ°ΔφÄöü×·…–−≤\"'.,;:()/=+-_~%"
_words = st.one_of(
    st.text(_LETTERS, min_size=1, max_size=12),
    st.text("x", min_size=20, max_size=200),  # longer than a line: folded or shortened
    st.floats(-1e6, 1e6, allow_nan=False).map(lambda v: f"{v:.4g}"),
    st.sampled_from(["[1, 2, 3]", "[0.5]", "a[", "]", "[", "[A]", "\\", "\\\\", "[x mm]"]).map(rich_escape),
    st.sampled_from(["[1, 2]", "[ x]", "a[B", "x]", "\\[", "[0.1]"]),  # brackets that are no tag
)
_spaces = st.sampled_from([" ", " ", " ", "  ", "   ", "\n", "\n\n", " \n ", " " * 30])


@st.composite
def markup_texts(draw, styles=("bold", "yellow", "red", "green", "dim")):
    """Console markup with balanced tags (``[/name]`` or ``[/]``)."""
    out, stack = [], []
    for _ in range(draw(st.integers(0, 25))):
        kind = draw(st.sampled_from(["word"] * 6 + ["open", "close"]))
        if kind == "open":
            stack.append(draw(st.sampled_from(styles)))
            out.append(f"[{stack[-1]}]")
        elif kind == "close" and stack:
            name = stack.pop()
            out.append(draw(st.sampled_from([f"[/{name}]", "[/]"])))
        else:  # (a word and the next one apart, else "a[" and "x]" would make a tag "[x]")
            out.append(draw(_words) + draw(_spaces))
            continue
        out.append(draw(st.one_of(_spaces, st.just(""))))
    return "".join(out)


@FAST
@given(text=markup_texts(), width=st.integers(8, 150), soft_wrap=st.booleans(), markup=st.booleans(),
       end=st.sampled_from(["\n", "", " ", "\n\n"]))
def test_text_is_written_as_rich_writes_it(text, width, soft_wrap, markup, end):
    ours = _plain(text, width, end=end, soft_wrap=soft_wrap, markup=markup, highlight=False)
    assert ours is not None  # all of it is within the plain writer's subset
    assert ours == _rich(text, width, end=end, soft_wrap=soft_wrap, markup=markup, highlight=False)


def test_wrapping_at_the_width_keeps_the_space_after_the_last_word():
    # the known shape of rich's output, so that the properties above cannot both be wrong
    assert _plain("word " * 5, 10) == "word word \nword word \nword \n"
    assert _plain("x" * 12 + " y", 5) == "xxxxx\nxxxxx\nxx y\n"
    assert _plain("a" + " " * 20 + "b", 10) == "a" + " " * 9 + "\nb\n"
    assert _plain("[bold]b[/bold] \\[x] [yellow]y[/]", 40) == "b [x] y\n"


@FAST
@given(text=st.text(alphabet="ab[]\\/ #@=x", max_size=30))
def test_escape_and_markup_are_rich_s(text):
    assert term.escape(text) == rich_escape(text)
    # escaped text prints as it was written (a trailing single backslash is doubled, as in rich)
    assert term.markup_plain(term.escape(text)) == rich_render(rich_escape(text), emoji=False).plain
    try:
        expected = rich_render(text, emoji=False).plain
    except Exception:  # rich's MarkupError: the plain writer must leave such markup to rich
        assert term.markup_plain(text) is None
    else:
        ours = term.markup_plain(text)
        assert ours is None or ours == expected


def test_markup_beyond_the_subset_goes_to_rich():
    for text in ("[x mm] value", "[link=https://x]a[/link]", "[bold red]a[/]", "[/bold]", "[/]", "[@click]a[/]"):
        assert term.markup_plain(text) is None, text
    assert term.markup_plain("[0.5, 1] [Bold] a\\[b") == "[0.5, 1] [Bold] a[b"


def test_style_tags_are_their_own_normal_form():
    from rich.style import Style

    for name in term._STYLES:
        assert Style.normalize(name) == name


def test_one_cell_characters_are_one_cell_in_every_unicode_table_rich_has():
    from rich._unicode_data import load
    from rich._unicode_data._versions import VERSIONS
    from rich.cells import get_character_cell_size

    accepted = [c for c in map(chr, range(0x2A00)) if c not in " \n" and term._is_plain(c)]
    assert len(accepted) > 2000 and all(c in accepted for c in "σ→—±µ°…×·ΔÄ━┃│")
    assert not any(term._is_plain(c) for c in "\t\r\x1b\xa0\u0301\u200b\u2028\u3000中😀\ufe0f")
    assert not any(c.isspace() for c in accepted)  # rich's word wrap splits at any white space
    for version in VERSIONS:
        load(version)  # (a table rich cannot load would fail here, not pass silently)
        wrong = [hex(ord(c)) for c in accepted if get_character_cell_size(c, version) != 1]
        assert not wrong, (version, wrong[:10])


def test_characters_of_other_widths_are_left_to_rich():
    for text in ("中文 name", "e\u0301", "tab\there", "emoji 😀", "nbsp\xa0x", "cr\r"):
        assert _plain(text, 40) is None, text
        t = term.Table("a")
        t.add_row(text)
        assert _plain(t, 40) is None, text


# --------------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------------

_cells = st.one_of(st.just(""), markup_texts(), st.floats(-1e4, 1e4, allow_nan=False).map(lambda v: f"{v:.6f}"),
                   st.text(_LETTERS, max_size=40), st.sampled_from(["not determined", "—", "a\nb", "x\n", " pad "]))


@st.composite
def tables(draw, headed: bool = False):
    """Tables of generated cells; ``headed``: every column has a header and may wrap, as the CLI's."""
    t = term.Table(title=draw(st.one_of(st.none(), st.just(""), markup_texts())),
                   caption=draw(st.one_of(st.none(), st.text(_LETTERS + " ", max_size=60))))
    n = draw(st.integers(1, 7))
    for _ in range(n):
        header = st.text(_LETTERS, min_size=1, max_size=14) if headed else st.text(_LETTERS, max_size=14)
        t.add_column(draw(st.one_of(header, st.just("x mm\nsub"))),
                     justify=draw(st.sampled_from(["left", "right", "center"])), no_wrap=not headed and draw(st.booleans()))
    for _ in range(draw(st.integers(0, 6))):
        t.add_row(*draw(st.lists(_cells, min_size=0, max_size=n + 1)))
    return t


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(table=tables(), width=st.integers(12, 160))
def test_tables_are_drawn_as_rich_draws_them(table, width):
    ours = _plain(table, width)
    if ours is None:  # only a console too narrow for the columns is left to rich
        grid = [[c["header"] for c in table.columns], *table.rows]
        cells = [[term.markup_plain(c) for c in row] for row in grid]
        avail = width - len(table.columns) - 1
        assert avail < 3 or term._column_widths(cells, [c["no_wrap"] for c in table.columns], avail) is None
        return
    assert ours == _rich(table, width)


@FAST
@given(table=tables(headed=True))
def test_tables_at_kincal_s_width_are_drawn_plainly(table):
    """At 120 columns tables with headers stay within the plain writer (no rich needed)."""
    ours = _plain(table, 120)
    assert ours is not None
    assert ours == _rich(table, 120)


def test_a_table_wider_than_the_console_wraps_and_shortens_cells_like_rich():
    t = term.Table("name", "description", title="a title longer than the whole table is wide")
    t.add_column("n", justify="right", no_wrap=True)
    t.add_row("staubli-tx60", "6-axis industrial arm, 670 mm reach, ±0.02 mm repeatability", "6")
    t.add_row("x" * 40, "a-very-long-word-that-cannot-be-wrapped-anywhere-at-all", "7")
    for width in (30, 45, 60):
        out = _plain(t, width)
        assert out is not None and out == _rich(t, width)
        assert max(len(line) for line in out.splitlines()) <= width and "…" in out


def test_the_table_shape():
    t = term.Table("a", title="T")
    t.add_column("b", justify="right")
    t.add_row("1", "22")
    assert _plain(t, 120) == ("    T     \n┏━━━┳━━━━┓\n┃ a ┃  b ┃\n┡━━━╇━━━━┩\n│ 1 │ 22 │\n"
                              "└───┴────┘\n")


# --------------------------------------------------------------------------------------------
# The console: when it writes plainly, and that the stream gets exactly rich's text
# --------------------------------------------------------------------------------------------


def test_console_on_a_captured_stream_writes_rich_s_text(capsys, monkeypatch):
    for var in term._RICH_ENVIRONMENT + ("KINCAL_RICH", "TERM"):
        monkeypatch.delenv(var, raising=False)
    c = term.Console()
    t = term.Table("k", "v", title="t")
    t.add_row("[bold]a[/bold]", "1.0")
    c.print("[yellow]warning:[/yellow] " + "long " * 40, highlight=False)
    c.print(t)
    c.print("[x mm] goes to rich", soft_wrap=True)  # a tag the plain writer does not know
    c.print()
    assert c._console is not None  # the last but one call made rich's console
    ours = capsys.readouterr().out
    expected = (_rich("[yellow]warning:[/yellow] " + "long " * 40, 120) + _rich(t, 120)
                + _rich("[x mm] goes to rich", 120, soft_wrap=True) + "\n")
    assert ours == expected
    assert c.width == 120


@pytest.mark.parametrize("var, value", [("FORCE_COLOR", "1"), ("TTY_COMPATIBLE", "1"), ("COLUMNS", "90"),
                                        ("NO_COLOR", "1"), ("TERM", "dumb"), ("KINCAL_RICH", "1")])
def test_settings_that_change_rich_s_output_make_the_console_use_rich(monkeypatch, var, value):
    monkeypatch.setenv(var, value)
    c = term.Console()
    assert c._plain(("text",), " ", "\n", {}) is None


def test_kincal_rich_0_keeps_the_plain_writer(monkeypatch, capsys):
    for var in term._RICH_ENVIRONMENT + ("TERM",):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("KINCAL_RICH", "0")
    assert term.Console()._plain(("text",), " ", "\n", {}) == "text\n"


def test_a_terminal_gets_rich(monkeypatch):
    class Tty(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.setattr(sys, "stdout", Tty())
    assert term.Console()._plain(("text",), " ", "\n", {}) is None


# --------------------------------------------------------------------------------------------
# Whole commands in fresh processes: no rich, and rich's text
# --------------------------------------------------------------------------------------------

_RUN = """
import json, sys
from kincal.cli import main
rc = main(sys.argv[2:])
with open(sys.argv[1], "w") as f:
    json.dump([rc, sorted(m for m in sys.modules if m == "rich" or m.startswith("rich."))], f)
"""


def _kincal(args, cwd: Path, rich: bool) -> tuple[int, list[str], str, str]:
    env = {k: v for k, v in os.environ.items() if k not in term._RICH_ENVIRONMENT + ("KINCAL_RICH", "TERM")}
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    if rich:
        env["KINCAL_RICH"] = "1"
    probe = cwd / "probe.json"
    p = subprocess.run([sys.executable, "-c", _RUN, str(probe), *args], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=120)
    rc, modules = json.loads(probe.read_text())
    return rc, modules, p.stdout, p.stderr


@pytest.fixture(scope="module")
def measured(tmp_path_factory) -> Path:
    from kincal.io.measurements import write_measurements
    from kincal.robots import load_robot
    from kincal.sim.simulate import simulate_sets

    d = tmp_path_factory.mktemp("term")
    (meas,), _ = simulate_sets(load_robot("staubli-tx60"), [50], seed=3)
    write_measurements(d / "m.csv", meas)
    return d


@pytest.mark.parametrize("args", [["calibrate", "m.csv", "--robot", "staubli-tx60", "-o", "cal[x].json"],
                                  ["robots"], ["show", "kuka-kr6-r900"], ["--help"]],
                         ids=["calibrate", "robots", "show", "help"])
def test_commands_off_a_terminal_never_import_rich_and_print_rich_s_text(measured, tmp_path, args):
    runs = {}
    for rich in (False, True):
        cwd = tmp_path / ("rich" if rich else "plain")
        cwd.mkdir()
        (cwd / "m.csv").write_bytes((measured / "m.csv").read_bytes())
        runs[rich] = _kincal(args, cwd, rich)
    (rc, modules, out, err), (rc_r, modules_r, out_r, err_r) = runs[False], runs[True]
    assert rc == rc_r == 0, err
    assert modules == [], modules
    assert out == out_r and err == err_r
    assert out.strip()
    if args[0] == "calibrate":
        assert modules_r and "rich.table" in modules_r  # the comparison ran through rich indeed
        assert "┏" in out and "wrote cal[x].json\n" in out  # (the name as it is, not markup)


def test_a_column_added_after_rows_is_left_to_rich():
    from rich.table import Table as RichTable

    t, r = term.Table("a"), RichTable("a")
    for table in (t, r):
        table.add_row("1")
        table.add_column("b")  # rich then keeps no row (the new column has no cells)
        table.add_row("2", "3")
    assert _plain(t, 80) is None
    assert _rich(t, 80) == _rich(r, 80)


def test_show_prints_a_robot_file_s_free_text_as_written(tmp_path, capsys):
    """A description or source with markup-like brackets is printed, not parsed (rich raised a
    MarkupError for the "[/]" and dropped the "[x]")."""
    import dataclasses

    from kincal.cli import main
    from kincal.robots import load_robot, save_robot

    text = "arm [/] with [x] and [bold]brackets[/bold]"
    save_robot(dataclasses.replace(load_robot("ur5e"), name="myarm", description=text, source=text + "\nmore"),
               tmp_path / "myarm.yaml")
    assert main(["show", str(tmp_path / "myarm.yaml")]) == 0
    out = capsys.readouterr().out
    assert f"myarm — {text}\n" in out and f"source: {text} …\n" in out
