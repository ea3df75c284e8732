"""Printable ISO 9283 certificates: one A4 PDF page per test, drawn with matplotlib's PDF backend.

A pose test (RESULT.json of ``kincal iso9283 evaluate``) gives one page per evaluation: "before"
(the nominal arm's command poses) and, with a calibration, "after" (the calibrated arm's). Each
page holds the AP/RP table per pose, AD/RD per pose pair, vAP where the run is multi-directional,
and the AP_p bar chart of the HTML report. A path test (RESULT.json of ``kincal iso9283
evaluate-path``) gives one page: AT_p / RT_p and AT, RT along the path. Every page names the
robot, the date of issue, the source files (with their SHA-256), the calibration, the cycles, the
frame and units, and the clauses, with the caveat of docs/iso9283.md that their numbers are as
read here and unconfirmed.

Only formatting happens here: the numbers are the RESULT.json's, the file digests and the date
are the caller's. Text stays text (matplotlib's Type 3 fonts carry an encoding), so a PDF reader
can search and copy it (tests/iso9283/test_certificate.py reads it back with pypdf). TrueType
embedding (``pdf.fonttype`` 42) was tried: the font subsetting took longer than drawing the page.
"""

from __future__ import annotations

import textwrap

from .._version import __version__
from ..iso9283.conditions import describe_conditions
from .figures import _figure
from .iso9283 import _draw_iso_accuracy, _draw_path_accuracy, path_rows

__all__ = ["A4_INCHES", "CLAUSE_CAVEAT", "write_path_certificate", "write_pose_certificate"]

#: A4 portrait, inches (210 x 297 mm: a PDF MediaBox of 595.3 x 841.9 pt).
A4_INCHES = (210.0 / 25.4, 297.0 / 25.4)
#: The caveat every page carries (docs/iso9283.md, "About the clause numbers").
CLAUSE_CAVEAT = ("Clause numbers as read here, unconfirmed: written from public descriptions of ISO 9283:1998, "
                 "not from its text. Check them against your copy before citing them (docs/iso9283.md).")

_MARGIN = 0.6  # in
_LINE = 0.16  # in, one line of 7.5 pt text
_ROW = 0.15  # in, one table row at 7 pt
_WRAP = 140  # characters of a 7.5 pt line across the page
_MAX_PAIRS = 10  # distance pairs listed; the rest are in RESULT.json
_POSE_CLAUSES = ("6.8.2, 6.8.3 (test cube and poses), 6.9, 7.2.3 (cycles and their sequence), 7.2.1 (pose "
                 "accuracy AP), 7.2.2 (pose repeatability RP), 7.3 (multi-directional variation vAP), 7.4 "
                 "(distance accuracy AD, repeatability RD)")
_PATH_CLAUSES = "8 (path accuracy AT, path repeatability RT; calculation points and cycles)"
_CONDITION = {"before": "before calibration: attained against the nominal arm's command poses",
              "after": "after calibration: attained against the calibrated arm's command poses"}


class _Page:
    """An A4 figure written top-down: ``y`` is the distance from the top edge in inches."""

    def __init__(self):
        self.fig = _figure(*A4_INCHES, layout=None)
        self.w, self.h = A4_INCHES
        self.y = _MARGIN

    def text(self, s: str, x: float = _MARGIN, size: float = 7.5, weight: str = "normal", ha: str = "left",
             step: float | None = None, color: str = "black") -> None:
        self.fig.text(x / self.w, 1.0 - self.y / self.h, s, fontsize=size, fontweight=weight, ha=ha, va="top",
                      color=color)
        self.y += _LINE * size / 7.5 if step is None else step

    def para(self, s: str, size: float = 7.5, color: str = "black") -> None:
        for line in textwrap.wrap(s, int(_WRAP * 7.5 / size), break_long_words=True, break_on_hyphens=False):
            self.text(line, size=size, color=color)

    def heading(self, s: str) -> None:
        self.y += 0.08
        self.text(s, size=9.5, weight="bold")

    def table(self, header: list[str], rows: list[list[str]], widths: list[float], left=(0,)) -> None:
        """Columns ``left`` left-aligned, the others right-aligned; ``widths`` in inches."""
        edges = [_MARGIN]
        for wd in widths:
            edges.append(edges[-1] + wd)
        for k, row in enumerate([header, *rows]):
            for j, cell in enumerate(row):
                x, ha = (edges[j] + (0.15 if j else 0.0), "left") if j in left else (edges[j + 1] - 0.04, "right")
                self.fig.text(x / self.w, 1.0 - self.y / self.h, cell, fontsize=7, ha=ha, va="top",
                              fontweight="bold" if k == 0 else "normal")
            self.y += _ROW
            if k == 0:
                self.fig.add_artist(_rule(self, edges[0], edges[-1]))
                self.y += 0.03

    def axes(self, height: float):
        """Axes of ``height`` inches across the page below ``y`` (room for tick labels included)."""
        left, bottom = _MARGIN + 0.55, self.h - self.y - height + 0.45
        ax = self.fig.add_axes((left / self.w, bottom / self.h, (self.w - left - _MARGIN) / self.w,
                                (height - 0.65) / self.h))
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_size(7.5)
        ax.yaxis.label.set_size(7.5)
        self.y += height
        return ax


def _rule(page: _Page, x0: float, x1: float):
    from matplotlib.lines import Line2D

    y = 1.0 - (page.y - 0.01) / page.h
    return Line2D([x0 / page.w, x1 / page.w], [y, y], lw=0.5, color="black", transform=page.fig.transFigure)


def _n(v, fmt: str) -> str:
    return "—" if v is None else format(v, fmt)


def _head(page: _Page, title: str, subtitle: str, facts: list[tuple[str, str]]) -> None:
    page.text(title, size=14, weight="bold", step=0.3)
    page.text(subtitle, size=9, step=0.26)
    for label, value in facts:
        lines = textwrap.wrap(str(value), _WRAP - 22, break_long_words=True, break_on_hyphens=False) or ["—"]
        for i, line in enumerate(lines):
            if i == 0:
                page.fig.text(_MARGIN / page.w, 1.0 - page.y / page.h, label, fontsize=7.5, fontweight="bold",
                              va="top")
            page.text(line, x=_MARGIN + 1.35)


def _foot(page: _Page, clauses: str, number: int, total: int) -> None:
    page.y = page.h - _MARGIN - 4 * _LINE
    page.fig.add_artist(_rule(page, _MARGIN, page.w - _MARGIN))
    page.y += 0.04
    page.para("Clauses of ISO 9283:1998: " + clauses + ".", size=6.5)
    page.para(CLAUSE_CAVEAT, size=6.5)
    page.text(f"kincal {__version__} — page {number} of {total}", x=page.w - _MARGIN, ha="right", size=6.5)


def _files(files) -> list[tuple[str, str]]:
    """(label, "path (SHA-256 …)") of the caller's (label, path, sha256 or None) triples."""
    return [(label, f"{path}" + (f"   SHA-256 {digest}" if digest else "")) for label, path, digest in files]


def _pdf(path, pages: list[_Page], title: str, issued: str) -> None:
    from matplotlib.backends.backend_pdf import PdfPages

    meta = {"Title": title, "Creator": f"kincal {__version__}", "Subject": f"ISO 9283 certificate, issued {issued}"}
    with PdfPages(path, metadata=meta) as pdf:
        for page in pages:
            pdf.savefig(page.fig)


def write_pose_certificate(path, result: dict, files, issued: str) -> int:
    """Write the certificate of a pose test: one A4 page per evaluation ("before", "after").

    Parameters
    ----------
    path : str or path-like
        The PDF to write (the caller stages it).
    result : dict
        The RESULT.json mapping of ``kincal iso9283 evaluate`` (robot base frame, mm, deg).
    files : sequence of (str, str, str or None)
        (label, path, SHA-256 hex digest or None) of each file the result comes from, in order.
    issued : str
        Date (and time) of issue, as it is to be printed.

    Returns
    -------
    int
        The number of pages written.
    """
    keys = [k for k in ("before", "after") if result.get(k)]
    orient = bool(result.get("orientation"))
    pages = []
    for number, k in enumerate(keys, 1):
        page = _Page()
        cycles = f"{result['cycles']} per pose" + ("" if result.get("conforming_cycle_count", True)
                                                   else " (fewer than the standard's 30: not conforming)")
        _head(page, "ISO 9283 pose test certificate", _CONDITION[k],
              [("robot", result.get("robot") or "—"), ("date of issue", issued), *_files(files),
               ("cycles", cycles), ("test conditions", describe_conditions(result.get("test_conditions"))),
               ("frame", result.get("frame", "robot base")),
               ("units", "lengths mm, angles degrees" + ("" if orient else " (no orientation measured)"))])
        ev = result[k]
        s = ev["summary"]
        page.y += 0.05
        page.text("  ".join(f"{a} {_n(s.get(b), '.4f')} mm" for a, b in (
            ("max AP_p", "AP_p_max_mm"), ("max RP_l", "RP_l_max_mm"), ("AD_p (P2–P4)", "AD_p_mm"),
            ("RD_p (P2–P4)", "RD_p_mm"), ("max vAP_p", "vAP_p_max_mm")) if b in s), size=8.5, weight="bold")
        page.heading("Pose accuracy AP and repeatability RP")
        header = ["pose", "n", "AP_p mm", "APx mm", "APy mm", "APz mm", "RP_l mm"]
        if orient:
            header += ["AP_a °", "AP_b °", "AP_c °", "RP_a °", "RP_b °", "RP_c °"]
        rows = []
        for p in ev["poses"]:
            r = [p["pose_id"], str(p["n"]), *(_n(p[c], ".4f") for c in ("AP_p_mm", "APx_mm", "APy_mm", "APz_mm",
                                                                      "RP_l_mm"))]
            if orient:
                r += [_n(p[f"{m}_{a}_deg"], ".5f") for m in ("AP", "RP") for a in "abc"]
            rows.append(r)
        page.table(header, rows, [0.75, 0.3] + [0.55] * 5 + [0.53] * (6 if orient else 0))
        pairs = ev.get("distances") or []
        if pairs:
            pairs = sorted(pairs, key=lambda d: not d["standard_pair"])
            page.heading("Distance accuracy AD and repeatability RD")
            page.table(["poses", "D_c mm", "D mean mm", "AD_p mm", "RD_p mm"],
                       [["–".join(d["poses"]) + (" (standard)" if d["standard_pair"] else ""),
                         _n(d["D_c_mm"], ".3f"), _n(d["D_mean_mm"], ".3f"), _n(d["AD_p_mm"], ".4f"),
                         _n(d["RD_p_mm"], ".4f")] for d in pairs[:_MAX_PAIRS]], [1.3, 0.8, 0.8, 0.8, 0.8])
            if len(pairs) > _MAX_PAIRS:
                page.text(f"… and {len(pairs) - _MAX_PAIRS} more pairs in RESULT.json", size=7)
        multi = ev.get("multidirectional") or []
        if multi:
            page.heading("Multi-directional pose accuracy variation vAP")
            page.table(["pose", "approach axes", "vAP_p mm"] + (["vAP_a °", "vAP_b °", "vAP_c °"] if orient else []),
                       [[m["pose_id"], ", ".join(m["axes"]), _n(m["vAP_p_mm"], ".4f")]
                        + ([_n(m[f"vAP_{a}_deg"], ".5f") for a in "abc"] if orient else []) for m in multi],
                       [0.75, 1.0, 0.7] + ([0.7] * 3 if orient else []), left=(0, 1))
        page.heading("Position accuracy AP_p per pose, before and after calibration (mm)")
        room = page.h - _MARGIN - 4 * _LINE - 0.1 - page.y
        ax = page.axes(max(min(room, 3.2), 1.6))
        _draw_iso_accuracy(ax, result, fontsize=7)
        vals = [p["AP_p_mm"] for e in keys for p in result[e]["poses"] if p["AP_p_mm"] > 0]
        if vals and max(vals) > 20 * min(vals):  # the after bars would not show beside the before ones
            ax.set_yscale("log")
        _foot(page, _POSE_CLAUSES, number, len(keys))
        pages.append(page)
    _pdf(path, pages, f"ISO 9283 pose test, {result.get('robot') or 'robot'}", issued)
    return len(pages)


def write_path_certificate(path, result: dict, robot: str, files, issued: str) -> int:
    """Write the certificate of a path test: one A4 page with AT_p, RT_p (AT_a … RT_c where the stream
    has orientations) and AT, RT along the path.

    Parameters
    ----------
    path : str or path-like
        The PDF to write (the caller stages it).
    result : dict
        The RESULT.json mapping of ``kincal iso9283 evaluate-path`` (robot base frame, mm).
    robot : str
        The robot's name (the calibration's).
    files : sequence of (str, str, str or None)
        (label, path, SHA-256 hex digest or None) of each file the result comes from, in order.
    issued : str
        Date (and time) of issue, as it is to be printed.

    Returns
    -------
    int
        The number of pages written (1).
    """
    page = _Page()
    _head(page, "ISO 9283 path test certificate",
          f"{result['path']} test path: the measured target's path against the command path of the plan",
          [("robot", robot), ("date of issue", issued), *_files(files),
           ("cycles", f"{result['n']}" + ("" if result["n"] >= 10 else " (fewer than the standard's 10)")),
           ("calculation points", f"{result['calculation_points']} used"
            + (f", {result['missed_points']} not crossed by every cycle (left out)" if result["missed_points"]
               else "")),
           ("test conditions", describe_conditions(result.get("test_conditions"))),
           ("frame", result.get("frame", "robot base")),
           ("units", "lengths mm, angles degrees" if result.get("orientation") else
            "lengths mm (position only: the stream has no orientations, AT_a … RT_c not computed)")])
    page.y += 0.05
    page.text(f"AT_p {result['AT_p_mm']:.4f} mm   RT_p {result['RT_p_mm']:.4f} mm", size=11, weight="bold",
              step=0.25)
    page.heading("Path accuracy AT and repeatability RT")
    page.table(["characteristic", "value", "unit", "definition (as read here)"], path_rows(result),
               [1.2, 0.8, 0.4, 4.1], left=(0, 3))
    page.heading("AT and RT at each calculation point along the path (mm)")
    room = page.h - _MARGIN - 4 * _LINE - 0.1 - page.y
    _draw_path_accuracy(page.axes(max(min(room, 3.6), 1.6)), result, fontsize=7)
    _foot(page, _PATH_CLAUSES, 1, 1)
    _pdf(path, [page], f"ISO 9283 {result['path']} path test, {robot}", issued)
    return 1
