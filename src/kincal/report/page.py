"""The HTML page of a report: CSS, escaping, number formats, tables, cards, and publishing the folder.

A page is self-contained (inline CSS, no scripts, no network) and names its figures by file
name only, so the folder can be moved or mailed as a whole.
"""

from __future__ import annotations

import datetime as _dt
import html
import math
from pathlib import Path

import numpy as np

from .._version import __version__
from ..io.outputs import Outputs

__all__: list[str] = []

# ----------------------------------------------------------------------------------------------
# Output folder: build in a temporary sibling, then rename into place
# ----------------------------------------------------------------------------------------------


def _publish(out_dir, build) -> Path:
    """Build a report folder through :class:`~kincal.io.outputs.Outputs`; returns ``out_dir/index.html``."""
    with Outputs() as out:
        build(out.folder(out_dir, option="report folder"))
    return Path(out_dir).expanduser().absolute() / "index.html"


# ----------------------------------------------------------------------------------------------
# HTML
# ----------------------------------------------------------------------------------------------

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:0;
     color:#1d232a;background:#f6f7f9;line-height:1.45}
main{max-width:1150px;margin:0 auto;padding:24px 28px 60px;background:#fff;box-shadow:0 0 12px #0001}
h1{font-size:1.6em;margin:.2em 0 .1em} h2{font-size:1.25em;margin-top:2em;border-bottom:2px solid #dde3ea;
   padding-bottom:.2em} h3{font-size:1.05em;margin-top:1.4em}
p.sub{color:#5a6673;margin-top:0}
.cards{display:flex;flex-wrap:wrap;gap:10px;margin:14px 0}
.card{border:1px solid #dde3ea;border-radius:6px;padding:8px 12px;min-width:150px;background:#fbfcfd}
.card .k{font-size:.78em;color:#5a6673;text-transform:uppercase;letter-spacing:.03em}
.card .v{font-size:1.15em;font-weight:600}
.winner{background:#eef6ee;border-left:4px solid #2ca02c;padding:8px 12px;font-weight:600}
.warn{background:#fff5e6;border-left:4px solid #ff9800;padding:6px 12px}
.ok{color:#1b7a1b;font-weight:600} .bad{color:#b3261e;font-weight:600}
table{border-collapse:collapse;margin:8px 0 14px;font-size:.88em}
th,td{border:1px solid #dde3ea;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#eef2f6} tbody tr:nth-child(even){background:#f8fafb}
td.n{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
td.paper{background:#fff8e1} th.paper{background:#ffecb3}
tr.redundant td,tr.insignificant td{color:#8a8f96} tr.fixed td{color:#8a8f96;font-style:italic}
figure{margin:14px 0 22px} figure img{max-width:100%;border:1px solid #e3e7ec}
figcaption{font-size:.86em;color:#4a5561;margin-top:4px}
code{background:#f0f2f5;padding:0 3px;border-radius:3px}
.small{font-size:.85em;color:#5a6673}
footer{margin-top:40px;font-size:.8em;color:#7a8490}
"""


class _Raw(str):
    """HTML that must not be escaped."""


def _e(x) -> str:
    if isinstance(x, _Raw):
        return str(x)
    return html.escape(str(x), quote=True)


def _isnum(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _fmt(v, spec: str = ".4g") -> str:
    if v is None:
        return "—"
    if _isnum(v):
        if not math.isfinite(float(v)):
            return "—"
        text = format(float(v), spec)
        if text.lstrip("+-").strip("0.") == "" and text[:1] in "+-":
            text = text[1:]  # no "-0.0000" for values that round to zero
        return text
    return str(v)


def _table(header, rows, cls: str = "", num_cols=None, row_classes=None, header_html: str | None = None) -> str:
    """Rows of cells; numeric cells (or those in ``num_cols``) right-aligned. ``header`` may be None."""
    out = [f'<table class="{_e(cls)}">' if cls else "<table>"]
    if header_html is not None:
        out.append(f"<thead>{header_html}</thead>")
    elif header:
        out.append("<thead><tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr></thead>")
    out.append("<tbody>")
    for i, r in enumerate(rows):
        rc = row_classes[i] if row_classes else ""
        out.append(f'<tr class="{_e(rc)}">' if rc else "<tr>")
        for j, c in enumerate(r):
            klass = c[1] if isinstance(c, tuple) else ("n" if (num_cols and j in num_cols) or _isnum(c) else "")
            text = c[0] if isinstance(c, tuple) else c
            text = _fmt(text) if _isnum(text) or text is None else text
            out.append(f'<td class="{klass}">{_e(text)}</td>' if klass else f"<td>{_e(text)}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _kv_table(pairs) -> str:
    return _table(None, [(k, v) for k, v in pairs])


def _img(name: str, caption: str) -> str:
    return (f'<figure><img src="{_e(name)}" alt="{_e(caption)}"><figcaption>{_e(caption)}</figcaption>'
            f"</figure>")


def _cards(pairs) -> str:
    return '<div class="cards">' + "".join(
        f'<div class="card"><div class="k">{_e(k)}</div><div class="v">{_e(v)}</div></div>' for k, v in pairs
    ) + "</div>"


def _page(title: str, subtitle: str, body: list[str]) -> str:
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<meta name=\"generator\" content=\"kincal {__version__}\"><title>{_e(title)}</title>"
            f"<style>{_CSS}</style></head><body><main>"
            f"<h1>{_e(title)}</h1><p class=\"sub\">{_e(subtitle)}</p>" + "\n".join(body) +
            f"<footer>Generated by kincal {_e(__version__)} on {_e(now)}. Self-contained: this folder holds "
            "every file the page uses.</footer></main></body></html>\n")


def _matrix_html(T) -> str:
    T = np.asarray(T, dtype=float)
    return _table(None, [[(f"{v: .6f}", "n") for v in row] for row in T])


def _pct(before, after) -> str:
    if before is None or after is None or not _isnum(before) or not _isnum(after) or before == 0:
        return "—"
    return f"{100.0 * (after - before) / before:+.1f} %"


# ----------------------------------------------------------------------------------------------
# Model parameter tables (shown in both reports)
# ----------------------------------------------------------------------------------------------

_DEG = 180.0 / np.pi


def _shown(value, unit: str):
    """(value, unit) for a human-facing table: angles in degrees, lengths in mm."""
    if value is None or not _isnum(value):
        return None, ("deg" if unit == "rad" else unit)
    return (float(value) * _DEG, "deg") if unit == "rad" else (float(value), unit)


def _param_rows_html(rows) -> tuple[str, dict]:
    """Table of :meth:`~kincal.calibration.result.Calibration.parameter_rows` (angles in deg)."""
    body, classes = [], []
    counts = {"identified": 0, "redundant": 0, "fixed": 0}
    for r in rows:
        name, unit = str(r.get("name", "?")), str(r.get("unit", ""))
        status = str(r.get("status", "identified"))
        counts[status] = counts.get(status, 0) + 1
        v0, shown_unit = _shown(r.get("nominal"), unit)
        v1, _ = _shown(r.get("identified"), unit)
        ch, _ = _shown(r.get("change"), unit)
        sd, _ = _shown(r.get("std"), unit)
        ratio = abs(ch / sd) if (ch is not None and sd and math.isfinite(sd) and sd > 0) else None
        if status == "undetermined":
            cells = ["not determined", "not determined", "—"]
        else:
            cells = [(_fmt(v0, ".6f"), "n"), (_fmt(v1, ".6f"), "n"), (_fmt(ch, "+.6f"), "n")]
        body.append((name, str(r.get("value_of", "")), *cells, (_fmt(sd, ".2g"), "n"), shown_unit,
                     (_fmt(ratio, ".1f"), "n"), status))
        classes.append(status)
    note = ('<p class="small">value of: <i>parameter</i> — the parameter of that name; <i>tilt</i> — the angle '
            "the identified axis is turned from the nominal one about w1 / w2; <i>shift</i> — the perpendicular "
            "shift of the axis line; <i>twist</i> — the frame's change in its own axes (0 = nominal). "
            "The coordinate names are the ones <code>kincal calibrate --fix</code> takes.</p>")
    return _table(["coordinate", "value of", "nominal", "identified", "change", "std", "unit", "|change|/std",
                   "status"], body, row_classes=classes) + note, counts
