"""Self-contained HTML reports: one calibration, or the paper-experiment comparison.

Each report is a folder with ``index.html`` (inline CSS, no scripts, no network) and the PNG
figures it shows. The folder is built under a temporary name beside ``out_dir`` and renamed
into place only when complete, so a failed run leaves nothing partial; an earlier kincal report
at ``out_dir`` is replaced, any other non-empty directory there is left alone (error).

Figures are drawn on matplotlib's Agg canvas directly (``matplotlib.figure.Figure`` with
``FigureCanvasAgg``), so writing a report neither needs a display nor changes the pyplot
backend of the calling program. Lengths are shown in mm, angles in mrad (tables of model
parameters keep rad for the values themselves and give changes in mrad).

:func:`write_experiment_report` takes a plain ``dict`` (documented on the function), so the
code that runs the experiment and this module depend on nothing but that layout.
"""

from __future__ import annotations

import datetime as _dt
import html
import math
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import KincalInputError

__all__ = ["build_iso9283_report", "iso9283_section", "write_calibration_report", "write_experiment_report"]

_DPI = 120
_BEFORE = "#8c8c8c"
_AFTER = "#1f77b4"
_AXES = ("x", "y", "z")
_AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
_PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
            "#bcbd22", "#7f7f7f")

# ----------------------------------------------------------------------------------------------
# Output folder: build in a temporary sibling, then rename into place
# ----------------------------------------------------------------------------------------------


def _publish(out_dir, build) -> Path:
    """Build a report folder through :class:`~kincal.io.outputs.Outputs`; returns ``out_dir/index.html``."""
    from ..io.outputs import Outputs

    with Outputs() as out:
        build(out.folder(out_dir, option="report folder"))
    return Path(out_dir).expanduser().absolute() / "index.html"


# ----------------------------------------------------------------------------------------------
# Figures
# ----------------------------------------------------------------------------------------------


def _figure(width: float, height: float):
    """A matplotlib Figure on an Agg canvas (no pyplot, no global backend switch)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, folder: Path, name: str) -> str:
    fig.savefig(folder / name, dpi=_DPI, format="png")
    return name


def _integer_ticks(ax) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def _arr(x, shape_tail=None) -> np.ndarray | None:
    if x is None:
        return None
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        return None
    if shape_tail is not None and (a.ndim != 2 or a.shape[1] != shape_tail):
        return None
    return a


def _per_pose_figure(folder: Path, name: str, title: str, unit: str, before_norm, after_norm,
                     after_err=None, before_label: str = "before", after_label: str = "after",
                     set_label: str = "pose", symbol: str | None = None) -> str:
    """Per-pose comprehensive error before/after (top) and the after-calibration components (bottom)."""
    b = _arr(before_norm)
    a = _arr(after_norm)
    e = _arr(after_err, 3)
    symbol = symbol or ("δ" if unit == "mrad" else "Δ")
    rows = 2 if (a is not None) else 1
    fig = _figure(10.0, 3.2 * rows + 0.6)
    axs = fig.subplots(rows, 1, squeeze=False)[:, 0]
    ax = axs[0]
    n = max(len(b) if b is not None else 0, len(a) if a is not None else 0)
    idx = np.arange(1, n + 1)
    if n <= 60:
        w = 0.4
        if b is not None:
            ax.bar(idx[:len(b)] - w / 2, b, w, color=_BEFORE, label=f"{before_label}\nmean {b.mean():.4g} {unit}")
        if a is not None:
            ax.bar(idx[:len(a)] + w / 2, a, w, color=_AFTER, label=f"{after_label}\nmean {a.mean():.4g} {unit}")
    else:
        if b is not None:
            ax.plot(idx[:len(b)], b, "-", color=_BEFORE, lw=1.2, label=f"{before_label}\nmean {b.mean():.4g} {unit}")
        if a is not None:
            ax.plot(idx[:len(a)], a, "-", color=_AFTER, lw=1.2, label=f"{after_label}\nmean {a.mean():.4g} {unit}")
    ax.set_title(title)
    ax.set_xlabel(f"{set_label} number")
    ax.set_ylabel(f"comprehensive error ({unit})")
    ax.set_xlim(0.3, n + 0.7)
    _integer_ticks(ax)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)
    if rows == 2:
        ax = axs[1]
        m = "o" if n <= 80 else None
        if e is not None:
            for k in range(3):
                ax.plot(idx[:len(e)], e[:, k], marker=m, ms=3, lw=1.0, color=_AXIS_COLORS[k],
                        label=f"{symbol}{_AXES[k]}")
        ax.plot(idx[:len(a)], a, marker=m, ms=3, lw=1.6, color="black", label=f"|{symbol}| comprehensive")
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_title(f"{after_label}: error components per {set_label} (own scale)")
        ax.set_xlabel(f"{set_label} number")
        ax.set_ylabel(f"error after calibration ({unit})")
        ax.set_xlim(0.3, n + 0.7)
        _integer_ticks(ax)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)
    return _save(fig, folder, name)


def _grouped_bars(ax, categories, series, unit: str, markers=(), annotate: bool | None = None):
    """``series``: (label, values, errs|None, colour); ``markers``: (label, values) drawn as ◆ on bars.

    ``markers[i]`` belongs to ``series[i]`` when given as a list aligned with ``series`` (None to skip).
    """
    ncat, nser = len(categories), max(len(series), 1)
    if annotate is None:
        annotate = nser <= 3  # more labels than that only clutter; the tables hold the numbers
    x = np.arange(ncat)
    w = 0.8 / nser
    tops = []
    marker_drawn = False
    for i, (label, vals, errs, colour) in enumerate(series):
        vals = np.array([np.nan if v is None else v for v in vals], dtype=float)
        pos = x - 0.4 + w * (i + 0.5)
        ek = None
        if errs is not None:
            ek = np.array([0.0 if (v is None or not np.isfinite(v)) else v for v in errs], dtype=float)
        ax.bar(pos, np.nan_to_num(vals), w * 0.92, yerr=ek, capsize=3 if ek is not None else 0, color=colour,
               label=label, error_kw={"lw": 1.0})
        top = np.nan_to_num(vals) + (0 if ek is None else ek)
        tops.append(top)
        if annotate:
            for p, v, t in zip(pos, vals, top):
                if np.isfinite(v):
                    ax.annotate(f"{v:.3g}", (p, t), xytext=(0, 2), textcoords="offset points", ha="center",
                                va="bottom", fontsize=8 if nser <= 2 else 7)
        if i < len(markers) and markers[i] is not None:
            mv = np.array([np.nan if v is None else v for v in markers[i]], dtype=float)
            if np.any(np.isfinite(mv)):
                ax.plot(pos, mv, "D", color="black", mfc="white", ms=6, mew=1.3, ls="none",
                        label="paper (published)" if not marker_drawn else None, zorder=5)
                tops.append(np.nan_to_num(mv))
                marker_drawn = True
    ax.set_xticks(x)
    ax.set_xticklabels(categories)
    ax.set_ylabel(f"mean error ({unit})")
    ax.grid(axis="y", alpha=0.3)
    if tops:
        top = float(np.nanmax(np.concatenate([np.atleast_1d(t) for t in tops])))
        if top > 0:
            ax.set_ylim(0, top * (1.15 if annotate else 1.08))


def _distribution_figure(folder: Path, name: str, title: str, unit: str, before, after) -> str:
    b, a = _arr(before), _arr(after)
    fig = _figure(10.0, 3.8)
    ax1, ax2 = fig.subplots(1, 2)
    data = [(v, lab, c) for v, lab, c in ((b, "before", _BEFORE), (a, "after", _AFTER)) if v is not None]
    allv = np.concatenate([v for v, _, _ in data])
    pos = allv[allv > 0]
    lo, hi = (pos.min(), pos.max()) if pos.size else (1e-3, 1.0)
    if hi <= lo:
        hi = lo * 10
    bins = np.geomspace(lo * 0.9, hi * 1.1, 30)
    for v, lab, c in data:
        ax1.hist(np.maximum(v, lo * 0.9), bins=bins, color=c, alpha=0.75, label=f"{lab} (n={len(v)})")
        s = np.sort(v)
        ax2.step(np.maximum(s, lo * 0.9), np.arange(1, len(s) + 1) / len(s), where="post", color=c, lw=1.8,
                 label=f"{lab}: median {np.median(v):.3g}, 95 % {np.percentile(v, 95):.3g} {unit}")
    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.set_xlabel(f"comprehensive error ({unit}, log scale)")
        ax.grid(alpha=0.3)
    ax1.set_ylabel("number of poses")
    ax1.set_title("histogram")
    ax1.legend(fontsize=9)
    ax2.set_ylabel("fraction of poses ≤ error")
    ax2.set_ylim(0, 1.02)
    ax2.set_title("cumulative distribution")
    ax2.legend(fontsize=8, loc="lower right")
    fig.suptitle(title)
    return _save(fig, folder, name)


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
# Calibration report
# ----------------------------------------------------------------------------------------------


def _stats_table(st: dict) -> str:
    b, a = st.get("before", {}), st.get("after", {})
    rows = []

    def add(label, unit, key, i=None, scale=1.0):
        vb, va = b.get(key), a.get(key)
        if vb is None and va is None:
            return
        if i is not None:
            vb = None if vb is None else vb[i]
            va = None if va is None else va[i]
        vb = None if vb is None else vb * scale
        va = None if va is None else va * scale
        rows.append((label, unit, (_fmt(vb, ".4f"), "n"), (_fmt(va, ".4f"), "n"), (_pct(vb, va), "n")))

    for i, ax in enumerate(_AXES):
        add(f"mean |Δ{ax}|", "mm", "pos_mean_abs", i)
    add("comprehensive position error, mean", "mm", "pos_mean")
    add("comprehensive position error, RMS", "mm", "pos_rms")
    add("comprehensive position error, std", "mm", "pos_std")
    add("comprehensive position error, max", "mm", "pos_max")
    if "rot_mean" in b or "rot_mean" in a:
        for i, ax in enumerate(_AXES):
            add(f"mean |δ{ax}| (orientation)", "mrad", "rot_mean_abs", i, 1e3)
        add("orientation error, mean", "mrad", "rot_mean", scale=1e3)
        add("orientation error, RMS", "mrad", "rot_rms", scale=1e3)
        add("orientation error, max", "mrad", "rot_max", scale=1e3)
    return _table(["quantity", "unit", "before", "after", "change"], rows)


def _calibration_set_figures(folder: Path, tag: str, label: str, st: dict, method: str) -> list[str]:
    b, a = st.get("before", {}), st.get("after", {})
    short = "validation" if tag == "validation" else "calibration"
    out = []
    out.append(_img(_per_pose_figure(
        folder, f"{tag}_position_per_pose.png", f"Position error per pose, {label}: before vs after ({method})",
        "mm", b.get("pos_norm"), a.get("pos_norm"), a.get("pos_error"), set_label="pose"),
        f"Position error of each {short} pose (mm). Top: comprehensive (Euclidean) error before and after "
        "calibration. Bottom: the components after calibration on their own scale (robot base axes)."))
    has_rot = "rot_norm" in b and "rot_norm" in a
    if has_rot:
        out.append(_img(_per_pose_figure(
            folder, f"{tag}_orientation_per_pose.png",
            f"Orientation error per pose, {label}: before vs after ({method})", "mrad",
            np.asarray(b["rot_norm"]) * 1e3, np.asarray(a["rot_norm"]) * 1e3,
            None if a.get("rot_error") is None else np.asarray(a["rot_error"]) * 1e3, set_label="pose"),
            f"Orientation error (rotation-vector magnitude, mrad) of each {short} pose before and after "
            "calibration. Bottom: the components after calibration (robot base axes)."))
    fig = _figure(10.0, 3.8)
    axs = fig.subplots(1, 2 if has_rot else 1, squeeze=False)[0]
    cats = ["|Δx|", "|Δy|", "|Δz|", "comprehensive"]
    sers = []
    for lab, s, c in (("before", b, _BEFORE), ("after", a, _AFTER)):
        if s.get("pos_mean_abs") is not None:
            sers.append((lab, list(s["pos_mean_abs"]) + [s.get("pos_mean")], None, c))
    _grouped_bars(axs[0], cats, sers, "mm")
    axs[0].set_title("position: mean error per axis")
    axs[0].legend(fontsize=9)
    if has_rot:
        sers = [(lab, [v * 1e3 for v in s["rot_mean_abs"]] + [s["rot_mean"] * 1e3], None, c)
                for lab, s, c in (("before", b, _BEFORE), ("after", a, _AFTER))]
        _grouped_bars(axs[1], ["|δx|", "|δy|", "|δz|", "comprehensive"], sers, "mrad")
        axs[1].set_title("orientation: mean error per axis")
        axs[1].legend(fontsize=9)
    fig.suptitle(f"Mean error per axis, {label} ({method})")
    out.append(_img(_save(fig, folder, f"{tag}_axis_means.png"),
                    f"Mean absolute error per base axis and mean comprehensive error, {label}, before vs after."))
    if b.get("pos_norm") is not None or a.get("pos_norm") is not None:
        out.append(_img(_distribution_figure(folder, f"{tag}_error_distribution.png",
                                             f"Comprehensive position error, {label}", "mm",
                                             b.get("pos_norm"), a.get("pos_norm")),
                        f"Distribution of the comprehensive position error over the {short} poses (mm), "
                        "before and after calibration."))
    return out


_DEG = 180.0 / np.pi


def _shown(value, unit: str):
    """(value, unit) for a human-facing table: angles in degrees, lengths in mm."""
    if value is None or not _isnum(value):
        return None, ("deg" if unit == "rad" else unit)
    return (float(value) * _DEG, "deg") if unit == "rad" else (float(value), unit)


def _param_rows_html(rows) -> tuple[str, dict]:
    """Table of :meth:`~kincal.calibration.calibrate.CalibrationResult.parameter_rows` (angles in deg)."""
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


def _transmission_html(res) -> list[str]:
    """The identified transmission harmonics per joint and the model-choice figures (empty without)."""
    from ..calibration.transmission import harmonic_table

    model = res.model
    if not hasattr(model, "term") or model.term("transmission") is None:
        return []
    rows = [(str(r["joint"]), (_fmt(r["amplitude_urad"], ".1f"), "n"), (_fmt(r["amplitude_std_urad"], ".1f"), "n"),
             (_fmt(r["phase_deg"], ".1f"), "n"), r["status"]) for r in harmonic_table(model, res.fit)]
    out = ["<h3>Transmission error (first harmonic per joint)</h3>",
           "<p>Δq = A sin(q + φ) in each revolute joint's model angle q (gear eccentricity); the QR fixes at 0 "
           "the harmonics these data cannot tell from the geometry.</p>",
           _table(["joint", "A (µrad)", "σ_A (µrad)", "φ (deg)", "status"], rows)]
    mc = res.options.get("transmission_choice")
    if mc:
        pairs = [("identifiable harmonic coordinates", mc["n_parameters"]),
                 ("BIC with / without", f"{mc['bic']:.1f} / {mc['bic_without']:.1f} (lower is better)"),
                 ("AIC with / without", f"{mc['aic']:.1f} / {mc['aic_without']:.1f}")]
        if mc.get("cv_pos_mean") is not None:
            pairs.append(("cross-validated mean error with / without",
                          f"{mc['cv_pos_mean']:.4f} / {mc['cv_pos_mean_without']:.4f} mm"))
        out.append(_kv_table(pairs))
    return out


_TOOL_ORIENTATION = ("tool.roll", "tool.pitch", "tool.yaw")


def _output_model_table(res) -> str:
    """The converted (controller) model's parameters next to the nominal robot in that convention."""
    from ..kinematics.convert import convert, to_hayati_mdh
    from ..kinematics.models import HayatiMDHModel

    out_model = res.robot_model
    out_model = getattr(out_model, "geometry", out_model)  # a JointErrorModel's rigid table
    try:
        if out_model.convention == "hayati-mdh" and not isinstance(res.robot.model, HayatiMDHModel):
            nom = to_hayati_mdh(res.robot.model)
        elif out_model.convention == res.robot.model.convention:
            nom = res.robot.model
        else:  # the branch (signs, offsets) of the calibrated table, so that changes are comparable
            nom = convert(res.robot.model, out_model.convention, reference=out_model.with_frames(
                base=np.eye(4), tool=np.eye(4)))
        nominal = dict(zip(nom.param_names, nom.params.tolist()))
    except Exception:
        nominal = {}
    undetermined = _TOOL_ORIENTATION if res.analysis.error_model == "position" else ()
    rows = []
    for name, value, unit in out_model.table():
        v0 = nominal.get(name)
        d = None
        if v0 is not None:
            d = value - v0
            if unit == "rad":
                d = (d + np.pi) % (2 * np.pi) - np.pi
        (s0, su), (s1, _), (sd, _) = _shown(v0, unit), _shown(value, unit), _shown(d, unit)
        if name in undetermined:
            rows.append((name, su, (_fmt(s0, ".6f"), "n"), "not determined", "—"))
            continue
        rows.append((name, su, (_fmt(s0, ".6f"), "n"), (_fmt(s1, ".6f"), "n"), (_fmt(sd, "+.6f"), "n")))
    return _table(["parameter", "unit", "nominal", "calibrated", "change"], rows)


def _outlier_text(rows, shown: int = 100) -> str:
    """The first outlier lines; all of them are in the ``--residuals`` CSV (column ``outlier``)."""
    if not rows:
        return "none"
    text = ", ".join(map(str, rows[:shown]))
    return text + (f" … and {len(rows) - shown} more (all in the --residuals CSV)" if len(rows) > shown else "")


def _frames_html(res) -> str:
    """Rig frames as xyz (mm) and roll-pitch-yaw (deg); the target's orientation only when determined."""
    from ..kinematics.models import frame_to_xyz_rpy

    known = res.analysis.error_model != "position"
    rows = []
    for name, T, ok in (("tracker_T_base", res.tracker_T_base, True), ("flange_T_target", res.model.tool, known)):
        v = frame_to_xyz_rpy(np.asarray(T, dtype=float))
        rpy = [(_fmt(x * _DEG, ".6f"), "n") for x in v[3:]] if ok else ["not determined"] * 3
        rows.append((name, *[(_fmt(x, ".6f"), "n") for x in v[:3]], *rpy))
    out = _table(["frame", "x (mm)", "y (mm)", "z (mm)", "roll (deg)", "pitch (deg)", "yaw (deg)"], rows)
    if not known:
        out += ('<p class="small">Position-only data: the target\'s orientation in the flange (and so every '
                "predicted orientation) is not determined by the measurements.</p>")
    return out


def _parameter_change_figure(folder: Path, res) -> str | None:
    free = list(res.fit.free)
    if not free:
        return None
    delta = np.asarray(res.fit.delta, dtype=float)
    std = np.asarray(res.fit.std, dtype=float)
    units = dict(zip(res.identified_model.error_names, res.identified_model.error_units))
    groups = [("mm", [i for i, n in enumerate(free) if units.get(n) == "mm"], 1.0, "mm"),
              ("rad", [i for i, n in enumerate(free) if units.get(n) == "rad"], _DEG, "deg")]
    groups = [g for g in groups if g[1]]
    fig = _figure(10.0, 3.4 * len(groups) + 0.5)
    axs = fig.subplots(len(groups), 1, squeeze=False)[:, 0]
    for ax, (_, idx, scale, unit) in zip(axs, groups):
        x = np.arange(len(idx))
        ax.bar(x, delta[idx] * scale, 0.7, yerr=2 * std[idx] * scale, capsize=2, color=_AFTER,
               error_kw={"lw": 0.8}, label="identified change ± 2σ")
        ax.axhline(0, color="0.4", lw=0.6)
        ax.set_xticks(x)
        ax.set_xticklabels([free[i] for i in idx], rotation=70, fontsize=8)
        ax.set_ylabel(f"change ({unit})")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=9)
    axs[0].set_title(f"Identified error coordinates of the {res.identified_model.convention} model (change from start)")
    return _save(fig, folder, "parameter_changes.png")


def _identifiability_figure(folder: Path, res) -> str:
    an = res.analysis
    s = np.asarray(an.singular_values, dtype=float)
    rd = np.asarray(an.r_diag, dtype=float)
    names = list(an.names)
    fig = _figure(10.0, 7.0)
    ax1, ax2 = fig.subplots(2, 1, height_ratios=[1, 1.3])
    ax1.semilogy(np.arange(1, len(s) + 1), np.maximum(s, 1e-300), "o-", color=_AFTER, ms=4)
    ax1.set_xlabel("index (descending)")
    _integer_ticks(ax1)
    ax1.set_ylabel("singular value (dimensionless)")
    ax1.set_title(f"Singular values of the unit-column-scaled Jacobian of the {len(an.kept)} kept coordinates "
                  f"(condition {an.condition:.4g})", fontsize=10)
    ax1.grid(alpha=0.3, which="both")
    kept = set(an.kept)
    col = ["#2ca02c" if n in kept else "#d62728" for n in names]
    x = np.arange(len(names))
    ax2.bar(x, np.maximum(rd, 1e-17), 0.75, color=col)
    ax2.set_yscale("log")
    tol = float(res.options.get("rank_tol", 1e-7)) if isinstance(res.options, dict) else 1e-7
    ax2.axhline(tol, color="black", ls="--", lw=0.8, label=f"rank tolerance {tol:g}")
    ax2.set_xticks(x)
    ax2.set_xticklabels(names, rotation=90, fontsize=7)
    ax2.set_ylabel("|R_kk| (dimensionless)")
    ax2.set_title("QR in priority order: green kept, red redundant / fixed", fontsize=10)
    ax2.grid(axis="y", alpha=0.3, which="both")
    ax2.legend(fontsize=9, loc="lower left")
    return _save(fig, folder, "singular_values.png")


def _accuracy_map_section(folder: Path, amap: dict) -> list[str]:
    """Predicted accuracy (kincal.calibration.uncertainty.accuracy_map) as a figure and a few numbers."""
    p = np.asarray(amap["position_mm"], float)
    s = np.asarray(amap["sigma_pos_mm"], float)
    fig = _figure(9.0, 3.8)
    axes = fig.subplots(1, 2)
    for ax, (i, j, lab) in zip(axes, ((0, 1, "x–y (top view)"), (0, 2, "x–z (side view)"))):
        sc = ax.scatter(p[:, i], p[:, j], c=s, s=14, cmap="viridis", vmin=0.0)
        ax.set_xlabel("xyz"[i] + " (mm)")
        ax.set_ylabel("xyz"[j] + " (mm)")
        ax.set_title(lab, fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
    fig.colorbar(sc, ax=axes, label="predicted σ_pos (mm)")
    name = _save(fig, folder, "accuracy_map.png")
    out = ["<h2>Predicted accuracy</h2>",
           '<p class="small">Standard deviation of the calibrated model\'s target position predicted from the '
           "parameter covariance (σ0² (JᵀWJ)⁻¹ propagated through the pose Jacobian), RMS of the 3-D error, "
           f"at {len(s)} {_e(amap.get('label', 'configurations'))}; parameter uncertainty only — a measurement "
           "adds its own noise.</p>",
           _kv_table([("median σ_pos", f"{np.median(s):.4f} mm"),
                      ("95th percentile", f"{np.percentile(s, 95):.4f} mm"), ("max", f"{s.max():.4f} mm")]
                     + ([("mean validation error: predicted / measured",
                          f"{amap['predicted_validation_mm']:.4f} / {amap['measured_validation_mm']:.4f} mm "
                          "(against the measurements, their noise included)")]
                        if amap.get("predicted_validation_mm") is not None else [])),
           _img(name, "Predicted position σ of the calibrated model over the configurations, robot base frame.")]
    return out


def _build_calibration(folder: Path, res, validation_meas, accuracy_map=None) -> None:
    from ..calibration.calibrate import validate

    validation = res.validation
    if validation_meas is not None:
        validation = validate(res, validation_meas)
    fs = res.fit_stats or {}
    n_fit = fs.get("after", {}).get("n", res.options.get("n_poses") if isinstance(res.options, dict) else None)
    n_val = validation.get("after", {}).get("n") if validation else None
    an, fit = res.analysis, res.fit
    body = []

    head = validation if validation else fs
    hb, ha = head.get("before", {}), head.get("after", {})
    cards = [("method", res.method), ("robot", res.robot.name),
             ("poses (fit / validation)", f"{n_fit} / {n_val if n_val is not None else '—'}"),
             ("rank / coordinates", f"{an.rank} / {len(an.names)}"),
             ("condition number", f"{an.condition:.4g}"),
             ("converged", "yes" if fit.converged else "NO"), ("σ0", f"{fit.sigma0:.3f}")]
    if hb.get("pos_mean") is not None and ha.get("pos_mean") is not None:
        cards.append((f"mean position error ({'validation' if validation else 'fit'})",
                      f"{hb['pos_mean']:.4f} → {ha['pos_mean']:.4f} mm"))
    if hb.get("rot_mean") is not None and ha.get("rot_mean") is not None:
        cards.append((f"mean orientation error ({'validation' if validation else 'fit'})",
                      f"{hb['rot_mean'] * 1e3:.3f} → {ha['rot_mean'] * 1e3:.3f} mrad"))
    body.append(_cards(cards))
    # Fit-quality warnings (calibration/quality.py) include non-convergence.
    for w in getattr(res, "warnings", ()):
        body.append(f'<p class="warn">Warning [{_e(w.code)}]: {_e(w.message)}</p>')
    if not validation:
        body.append('<p class="warn">No held-out validation poses: the accuracy below is on the poses the '
                    "model was fitted to and is optimistic.</p>")

    body.append("<h2>Accuracy</h2>")
    body.append('<p class="small">“Before” is the nominal geometry with least-squares tracker→base and '
                "flange→target frames (a fair baseline, not the unregistered nominal model); “after” is the "
                f"calibrated <code>{_e(res.model.convention)}</code> model. Errors are expressed in the robot "
                "base axes.</p>")
    sets = []
    if validation:
        sets.append(("validation", "validation poses (held out)", validation))
    if fs:
        sets.append(("fit", "calibration poses (fit)", fs))
    for _tag, label, st in sets:
        body.append(f"<h3>{_e(label[0].upper() + label[1:])}</h3>")
        body.append(_stats_table(st))
    for tag, label, st in sets:
        body.append(f"<h3>Figures: {_e(label)}</h3>")
        body.extend(_calibration_set_figures(folder, tag, label, st, res.method))

    cv = getattr(res, "cross_validation", None)
    if cv:
        body.append(f"<h3>{cv['k']}-fold cross-validation by pose</h3>")
        body.append('<p class="small">Each fold calibrated on the other poses and scored on its own (robot base '
                    "axes); “total” pools every held-out pose.</p>")
        rows = [(str(f["fold"]), (str(f["n_train"]), "n"), (str(f["n_test"]), "n"), (_fmt(f["pos_mean"], ".4f"), "n"),
                 (_fmt(f["pos_rms"], ".4f"), "n"), (_fmt(f["pos_max"], ".4f"), "n"),
                 (_fmt(f["rot_mean"] * 1e3, ".4f") if "rot_mean" in f else "—", "n"))
                for f in cv["folds"] + [dict(cv["total"], fold="total", n_train="", n_test=cv["total"]["n"])]]
        body.append(_table(["fold", "train", "test", "position mean (mm)", "RMS (mm)", "max (mm)",
                            "orientation mean (mrad)"], rows))
    if accuracy_map is not None:
        body.extend(_accuracy_map_section(folder, accuracy_map))

    body.append("<h2>Parameters</h2>")
    table, counts = _param_rows_html(res.parameter_rows())
    body.append(f"<p>Identified model: <code>{_e(res.identified_model.convention)}</code> — "
                f"{counts.get('identified', 0)} identified, {counts.get('redundant', 0)} redundant"
                f"{', ' + str(counts.get('insignificant')) + ' insignificant' if counts.get('insignificant') else ''}"
                f"{', ' + str(counts.get('fixed')) + ' fixed' if counts.get('fixed') else ''} "
                "(analogue of the paper's Table 3). std: one standard deviation from the fit covariance.</p>")
    body.append(table)
    name = _parameter_change_figure(folder, res)
    if name:
        body.append(_img(name, "Identified change of each free error coordinate with ±2σ bars (mm, deg)."))
    body.extend(_transmission_html(res))
    if res.model.convention != res.identified_model.convention:
        body.append(f"<h3>Output model ({_e(res.model.convention)}, robot base frame)</h3>")
        body.append("<p>The table a controller takes (analogue of the paper's Table 5), next to the nominal "
                    "robot in the same convention.</p>")
        body.append(_output_model_table(res))
        body.append('<p class="small">A large change in a link parameter that cancels against the base or tool '
                    "frame is a change of representation (where the conversion places an offset), not of "
                    "geometry.</p>")
        if res.conversion_discrepancy is not None:
            dp, dr = res.conversion_discrepancy
            body.append(f"<p>Largest forward-kinematics discrepancy left by the conversion: "
                        f"{_e(f'{dp:.3e}')} mm, {_e(f'{dr * 1e3:.3e}')} mrad.</p>")

    body.append("<h2>Identifiability</h2>")
    o = an.observability
    body.append(_kv_table([("error model", an.error_model), ("residual rows", an.n_rows),
                           ("error coordinates", len(an.names)), ("numerical rank", an.rank),
                           ("identified (kept)", len(an.kept)), ("condition number (kept columns)",
                                                                 f"{an.condition:.6g}")]))
    body.append(_table(["index", "value", "meaning"], [
        ("O1", (_fmt(o.get("O1"), ".4g"), "n"), "geometric mean of singular values / √rows (Borm & Menq)"),
        ("O2", (_fmt(o.get("O2"), ".4g"), "n"), "σ_min / σ_max, inverse condition number (Driels & Pathre)"),
        ("O3", (_fmt(o.get("O3"), ".4g"), "n"), "σ_min, minimum singular value"),
        ("O4", (_fmt(o.get("O4"), ".4g"), "n"), "σ_min² / σ_max, noise amplification index (Nahvi & Hollerbach)"),
        ("O5", (_fmt(o.get("O5"), ".4g"), "n"), "1 / Σ(1/σ_i)"),
    ]))
    body.append(f"<p><b>Redundant / fixed coordinates ({len(an.redundant)}):</b> "
                f"{_e(', '.join(an.redundant) if an.redundant else 'none')}</p>")
    el = getattr(res, "elimination", None)
    if el is not None:
        dropped = "; ".join(f"{d.name} (t = {d.t:+.2f})" for d in el.dropped) or "none"
        body.append(f"<p><b>Insignificant coordinates ({len(el.dropped)} of {len(el.candidates)} compliance "
                    f"coordinates the QR kept):</b> {_e(dropped)}. Backward elimination: the coordinate with the "
                    f"smallest |t| = |estimate| / std goes back to zero and the rest are refitted while |t| &lt; "
                    f"{el.t_critical:.2f}, the two-sided Bonferroni-corrected {el.alpha:.0%} level over the family."
                    "</p>")
    body.append(_img(_identifiability_figure(folder, res),
                     "Top: singular values of the scaled identification Jacobian (kept columns). Bottom: |R_kk| of "
                     "the priority-order QR per error coordinate; below the tolerance a coordinate is redundant."))

    body.append("<h2>Fit</h2>")
    body.append(_kv_table([
        ("converged", _Raw('<span class="ok">yes</span>' if fit.converged else '<span class="bad">no</span>')),
        ("message", fit.message), ("iterations", fit.iterations),
        ("cost (weighted sum of squares)", f"{fit.cost_initial:.6g} → {fit.cost:.6g}"),
        ("σ0 (a-posteriori std of unit weight)", f"{fit.sigma0:.4f}"),
        ("outlier poses (file rows)", _outlier_text(fit.outlier_rows)),
    ]))
    hc = fit.high_correlations()
    body.append(f"<h3>High correlations (|r| &gt; 0.95): {len(hc)}</h3>")
    if hc:
        hc = sorted(hc, key=lambda t: -abs(t[2]))
        shown = hc[:40]
        body.append(_table(["coordinate", "coordinate", "correlation"],
                           [(a, b, (f"{c:+.4f}", "n")) for a, b, c in shown]))
        if len(hc) > len(shown):
            body.append(f'<p class="small">… and {len(hc) - len(shown)} more pairs.</p>')
    else:
        body.append("<p>none</p>")

    body.append("<h2>Rig frames</h2>")
    body.append(_frames_html(res))
    body.append("<h3>tracker_T_base (mm)</h3>" + _matrix_html(res.tracker_T_base))
    body.append("<h3>flange_T_target (mm)</h3>" + _matrix_html(res.model.tool))

    body.append("<h2>Provenance</h2>")
    prov = dict(res.provenance or {})
    prov.setdefault("kincal_version", __version__)
    pairs = [(k, v) for k, v in prov.items()]
    pairs += [(f"option: {k}", ", ".join(map(str, v)) if isinstance(v, (list, tuple)) else v)
              for k, v in (res.options or {}).items()]
    if validation_meas is not None:
        pairs.append(("validation data", getattr(validation_meas, "source", None) or "given to the report"))
    body.append(_kv_table([(k, "—" if v is None or v == "" else v) for k, v in pairs]))
    page = _page(f"kincal calibration report — {res.robot.name}, method {res.method}",
                 res.robot.description or "", body)
    (folder / "index.html").write_text(page, encoding="utf-8")


def build_calibration_report(res, folder, validation_meas=None, accuracy_map=None) -> None:
    """Write the calibration report's files into an existing, empty ``folder`` (e.g. a staging folder
    of :class:`~kincal.io.outputs.Outputs`); see :func:`write_calibration_report`.

    ``accuracy_map``: optional predicted accuracy to show (``kincal.calibration.uncertainty.accuracy_map``'s
    dict, with ``label`` and optionally ``predicted_validation_mm`` / ``measured_validation_mm``).
    """
    _build_calibration(Path(folder), res, validation_meas, accuracy_map)


def write_calibration_report(res, out_dir, validation_meas=None) -> Path:
    """Write an HTML report of a calibration into the folder ``out_dir``.

    Parameters
    ----------
    res : CalibrationResult
    out_dir : str or path-like
        Folder to create (an earlier kincal report there is replaced; any other non-empty folder
        is an error).
    validation_meas : Measurements, optional
        Held-out poses to validate on; overrides ``res.validation`` for the report.

    Returns
    -------
    Path
        ``out_dir/index.html``.
    """
    return _publish(out_dir, lambda folder: _build_calibration(folder, res, validation_meas))


# ----------------------------------------------------------------------------------------------
# Experiment report
# ----------------------------------------------------------------------------------------------

_PARAM_TITLES = {
    "zrm": "ZRM parameters identified by kincal (analogue of the paper's Table 3)",
    "hayati-mdh": "Hayati-MDH parameters from direct identification (analogue of the paper's Table 5)",
    "zrm-mdh": "Hayati-MDH parameters from the exact ZRM → MDH conversion (analogue of the paper's Table 5)",
    "paper-cpa": "MDH parameters from the paper's CPA conversion with fitted T0 (analogue of the paper's Table 5)",
}


def _val(d, key, i=None, scale=1.0):
    if not isinstance(d, dict):
        return None
    v = d.get(key)
    if v is None:
        return None
    if i is not None:
        try:
            v = v[i]
        except (IndexError, TypeError):
            return None
    if v is None or not _isnum(v) or not math.isfinite(float(v)):
        return None
    return float(v) * scale


def _method_colour(i: int, key: str) -> str:
    return _BEFORE if key == "before" else _PALETTE[i % len(_PALETTE)]


def _check_experiment(exp) -> list[dict]:
    if not isinstance(exp, dict):
        raise KincalInputError("the experiment must be a dict", hint="see kincal.report.write_experiment_report")
    methods = exp.get("methods")
    if not isinstance(methods, (list, tuple)) or not methods:
        raise KincalInputError("the experiment has no 'methods' list", hint="give one entry per method, "
                               "including a 'before' entry")
    out = []
    for i, m in enumerate(methods):
        if not isinstance(m, dict) or "key" not in m:
            raise KincalInputError(f"methods[{i}] must be a dict with a 'key'")
        m = dict(m)
        m.setdefault("label", m["key"])
        out.append(m)
    return out


def _results_table(methods: list[dict], trials: int) -> str:
    """Quantities as rows; per method a column 'ours' and (if published) 'paper (published)'."""
    before = next((m for m in methods if m["key"] == "before"), None)
    quantities = [
        ("mean |Δx|", "mm", "pos_mean_abs", 0, 1.0),
        ("mean |Δy|", "mm", "pos_mean_abs", 1, 1.0),
        ("mean |Δz|", "mm", "pos_mean_abs", 2, 1.0),
        ("comprehensive position error, mean", "mm", "pos_mean", None, 1.0),
        ("comprehensive position error, RMS", "mm", "pos_rms", None, 1.0),
        ("comprehensive position error, max", "mm", "pos_max", None, 1.0),
        ("mean |δx| (orientation)", "mrad", "rot_mean_abs", 0, 1e3),
        ("mean |δy| (orientation)", "mrad", "rot_mean_abs", 1, 1e3),
        ("mean |δz| (orientation)", "mrad", "rot_mean_abs", 2, 1e3),
        ("orientation error, mean", "mrad", "rot_mean", None, 1e3),
    ]
    has_paper = [bool(isinstance(m.get("paper"), dict) and m["paper"]) for m in methods]

    def ours(m, key, i, scale):
        v = _val(m.get("test"), key, i, scale)
        s = _val(m.get("test"), key + "_std", i, scale)
        if v is None:
            return None
        return f"{v:.4f} ± {s:.4f}" if (s is not None and trials > 1) else f"{v:.4f}"

    def paper(m, key, i, scale):
        v = _val(m.get("paper"), key, i, scale)
        return None if v is None else f"{v:.4g}"  # as published, no invented digits

    rows = []
    for label, unit, key, i, scale in quantities:
        cells_o = [ours(m, key, i, scale) for m in methods]
        cells_p = [paper(m, key, i, scale) if hp else None for m, hp in zip(methods, has_paper)]
        if all(c is None for c in cells_o + cells_p):
            continue
        row = [label, unit]
        for hp, co, cp in zip(has_paper, cells_o, cells_p):
            row.append((co if co is not None else "—", "n"))
            if hp:
                row.append((cp if cp is not None else "—", "n paper"))
        rows.append(row)
    # reductions against "before"
    for label, key, pkey in (("position error reduction vs before", "pos_mean", "pos_reduction_pct"),
                             ("orientation error reduction vs before", "rot_mean", "rot_reduction_pct")):
        row, any_val = [label, "%"], False
        for m, hp in zip(methods, has_paper):
            vb, vm = _val((before or {}).get("test"), key), _val(m.get("test"), key)
            co = None
            if m is not before and vb and vm is not None:
                co = f"{100.0 * (vb - vm) / vb:.1f}"
                any_val = True
            row.append((co or "—", "n"))
            if hp:
                cp = _val(m.get("paper"), pkey)
                if cp is None and m is not before:
                    pb, pm = _val((before or {}).get("paper"), key), _val(m.get("paper"), key)
                    cp = 100.0 * (pb - pm) / pb if (pb and pm is not None) else None
                any_val = any_val or cp is not None
                row.append((_fmt(cp, ".1f"), "n paper"))
        if any_val:
            rows.append(row)
    # regions
    row, any_val = ["mean error over the five region cubes", "mm"], False
    for m, hp in zip(methods, has_paper):
        v, s = _val(m, "regions_mean"), _val(m, "regions_mean_std")
        co = None if v is None else (f"{v:.4f} ± {s:.4f}" if (s is not None and trials > 1) else f"{v:.4f}")
        any_val = any_val or co is not None
        row.append((co or "—", "n"))
        if hp:
            cp = _val(m.get("paper"), "regions_mean")
            any_val = any_val or cp is not None
            row.append((_fmt(cp, ".4g"), "n paper"))
    if any_val:
        rows.append(row)
    top = "<tr><th rowspan=\"2\">quantity</th><th rowspan=\"2\">unit</th>"
    sub = "<tr>"
    for m, hp in zip(methods, has_paper):
        top += f'<th colspan="{2 if hp else 1}">{_e(m["label"])}</th>'
        sub += "<th>ours</th>" + ('<th class="paper">paper (published)</th>' if hp else "")
    header = top + "</tr>" + sub + "</tr>"
    out = [f'<table class="results"><thead>{header}</thead><tbody>']
    for r in rows:
        out.append("<tr>")
        for c in r:
            if isinstance(c, tuple):
                out.append(f'<td class="{c[1]}">{_e(c[0])}</td>')
            else:
                out.append(f"<td>{_e(c)}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _methods_axis_figure(folder: Path, name: str, methods, kind: str, trials: int) -> str | None:
    key, scale, unit = ("pos", 1.0, "mm") if kind == "pos" else ("rot", 1e3, "mrad")
    ser, markers = [], []
    for i, m in enumerate(methods):
        t = m.get("test") or {}
        if m["key"] == "before" or t.get(f"{key}_mean_abs") is None:
            continue
        vals = [_val(t, f"{key}_mean_abs", k, scale) for k in range(3)] + [_val(t, f"{key}_mean", None, scale)]
        errs = None
        if trials > 1 and t.get(f"{key}_mean_abs_std") is not None:
            errs = ([_val(t, f"{key}_mean_abs_std", k, scale) for k in range(3)]
                    + [_val(t, f"{key}_mean_std", None, scale)])
        ser.append((m["label"], vals, errs, _method_colour(i, m["key"])))
        p = m.get("paper")
        if isinstance(p, dict) and p:
            markers.append([_val(p, f"{key}_mean_abs", k, scale) for k in range(3)]
                           + [_val(p, f"{key}_mean", None, scale)])
        else:
            markers.append(None)
    if not ser:
        return None
    fig = _figure(11.0, 4.6)
    ax = fig.subplots()
    sym = "Δ" if kind == "pos" else "δ"
    _grouped_bars(ax, [f"|{sym}x|", f"|{sym}y|", f"|{sym}z|", "comprehensive"], ser, unit, markers)
    what = "position" if kind == "pos" else "orientation"
    ax.set_title(f"Mean {what} error per axis on the test poses after calibration"
                 + (f" (mean ± std over {trials} trials)" if trials > 1 else ""))
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, folder, name)


def _comprehensive_per_pose_figure(folder: Path, methods) -> str | None:
    series = [(i, m) for i, m in enumerate(methods)
              if m["key"] != "before" and _arr((m.get("per_pose") or {}).get("pos_norm")) is not None]
    if not series:
        return None
    fig = _figure(10.5, 4.4)
    ax = fig.subplots()
    markers = "osD^vP*X"
    for j, (i, m) in enumerate(series):
        v = _arr(m["per_pose"]["pos_norm"])
        ax.plot(np.arange(1, len(v) + 1), v, marker=markers[j % len(markers)], ms=4, lw=1.2,
                color=_method_colour(i, m["key"]), label=f"{m['label']} (mean {v.mean():.4f} mm)")
    ax.set_xlabel("test pose number")
    _integer_ticks(ax)
    ax.set_ylabel("comprehensive position error (mm)")
    ax.set_title("Comprehensive position error per test pose, calibrated models compared")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, folder, "fig7_comprehensive_per_pose.png")


def _cube_edges(centre, side):
    c = np.asarray(centre, dtype=float)
    h = 0.5 * np.broadcast_to(np.asarray(side, dtype=float), (3,))
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h + c
    edges = []
    for a in range(8):
        for b in range(a + 1, 8):
            if np.sum(np.abs(corners[a] - corners[b]) > 1e-9) == 1:
                edges.append((corners[a], corners[b]))
    return edges


def _draw_box(ax, box, colour, label):
    try:
        centre, side = box["centre"], box["side"]
    except (KeyError, TypeError):
        return
    for j, (p, q) in enumerate(_cube_edges(centre, side)):
        ax.plot(*zip(p, q), color=colour, lw=1.0, alpha=0.8, label=label if j == 0 else None)


def _equal_3d(ax, pts):
    pts = np.asarray(pts, dtype=float)
    lo, hi = pts.min(0), pts.max(0)
    mid, r = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1.0)
    ax.set_xlim(mid[0] - r, mid[0] + r)
    ax.set_ylim(mid[1] - r, mid[1] + r)
    ax.set_zlim(mid[2] - r, mid[2] + r)
    try:
        ax.set_box_aspect((1, 1, 1))
    except AttributeError:  # pragma: no cover
        pass


def _workspace_figure(folder: Path, exp: dict) -> str | None:
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3d projection)

    poses = exp.get("poses") or {}
    boxes = exp.get("region_boxes") or {}
    cal, test = _arr(poses.get("calibration"), 3), _arr(poses.get("test"), 3)
    regions = {k: _arr(v, 3) for k, v in (poses.get("regions") or {}).items()}
    regions = {k: v for k, v in regions.items() if v is not None}
    if cal is None and test is None and not regions:
        return None
    panels = 2 if regions else 1
    fig = _figure(6.2 * panels, 6.0)
    ax = fig.add_subplot(1, panels, 1, projection="3d")
    pts = [np.zeros((1, 3))]
    if cal is not None:
        ax.scatter(cal[:, 0], cal[:, 1], cal[:, 2], s=14, color="#1f77b4", label=f"calibration ({len(cal)})",
                   depthshade=False)
        pts.append(cal)
    if test is not None:
        ax.scatter(test[:, 0], test[:, 1], test[:, 2], s=18, marker="^", color="#ff7f0e",
                   label=f"test ({len(test)})", depthshade=False)
        pts.append(test)
    cb = exp.get("calibration_box")
    if cb:
        _draw_box(ax, cb, "0.35", "calibration cube")
        pts.extend(np.array([p for e in _cube_edges(cb["centre"], cb["side"]) for p in e]))
    ax.scatter([0], [0], [0], s=60, marker="*", color="black", label="robot base origin", depthshade=False)
    _equal_3d(ax, np.vstack([np.atleast_2d(p) for p in pts]))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_title("calibration and test poses")
    ax.legend(fontsize=8, loc="upper left")
    if regions:
        ax = fig.add_subplot(1, panels, 2, projection="3d")
        pts = [np.zeros((1, 3))]
        for i, (name, p) in enumerate(regions.items()):
            c = _PALETTE[(i + 2) % len(_PALETTE)]
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=8, color=c, label=f"{name} ({len(p)})", depthshade=False)
            pts.append(p)
            if name in boxes:
                _draw_box(ax, boxes[name], c, None)
                pts.append(np.array([q for e in _cube_edges(boxes[name]["centre"], boxes[name]["side"]) for q in e]))
        for name, box in boxes.items():
            if name not in regions:
                _draw_box(ax, box, "0.5", name)
        ax.scatter([0], [0], [0], s=60, marker="*", color="black", depthshade=False)
        _equal_3d(ax, np.vstack(pts))
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_zlabel("z (mm)")
        ax.set_title("stability regions (cubes) and their poses")
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle("Sampled target positions in the robot base frame")
    return _save(fig, folder, "fig8_workspace_poses.png")


def _regions_figure(folder: Path, methods, trials: int) -> str | None:
    names: list[str] = []
    for m in methods:
        for k in (m.get("regions") or {}):
            if k not in names:
                names.append(k)
    if not names:
        return None
    ser, markers = [], []
    for i, m in enumerate(methods):
        r = m.get("regions") or {}
        if m["key"] == "before" or not r:
            continue
        vals = [_val(r, k) for k in names] + [_val(m, "regions_mean")]
        errs = None
        if trials > 1 and (m.get("regions_std") or m.get("regions_mean_std") is not None):
            rs = m.get("regions_std") or {}
            errs = [_val(rs, k) for k in names] + [_val(m, "regions_mean_std")]
        ser.append((m["label"], vals, errs, _method_colour(i, m["key"])))
        p = m.get("paper")
        markers.append([None] * len(names) + [_val(p, "regions_mean")] if isinstance(p, dict) else None)
    if not ser:
        return None
    fig = _figure(11.0, 4.6)
    ax = fig.subplots()
    _grouped_bars(ax, names + ["mean"], ser, "mm", markers)
    ax.set_ylabel("mean comprehensive position error (mm)")
    ax.set_title("Stability: mean position error in each region cube after calibration"
                 + (f" (mean ± std over {trials} trials)" if trials > 1 else ""))
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(fig, folder, "fig9_regions.png")


def _param_comparison_html(sets: dict) -> str:
    """Identified values of several parameter sets side by side, by parameter name."""
    keys = [k for k in sets if k != "zrm"]
    if len(keys) < 2:
        return ""
    names: list[str] = []
    units: dict[str, str] = {}
    vals: dict[str, dict] = {}
    for k in keys:
        vals[k] = {}
        for r in sets[k]:
            n = str(r.get("name"))
            if n not in names:
                names.append(n)
            units.setdefault(n, str(r.get("unit", "")))
            vals[k][n] = r
    rows = []
    for n in names:
        row = [n, units[n]]
        for k in keys:
            r = vals[k].get(n) or {}
            v, s = r.get("identified"), r.get("std")
            spec = ".6f" if units[n] == "rad" else ".4f"
            row.append((_fmt(v if _isnum(v) else None, spec), "n"))
            row.append((_fmt(None if not _isnum(s) else s * (1e3 if units[n] == "rad" else 1.0), ".2g"), "n"))
        rows.append(row)
    header = ["parameter", "unit"]
    for k in keys:
        header += [f"{k}: identified", f"{k}: std (mm | mrad)"]
    return ("<h3>Side by side (analogue of the paper's Table 5)</h3>"
            "<p class=\"small\">Conventions differ between sets (Hayati vs Craig MDH); a name present in one set "
            "only shows “—” in the others.</p>" + _table(header, rows))


def _compensation_html(comp: dict | None) -> list[str]:
    """The compensation before / after section: true error at the test targets (mm)."""
    if not comp or comp.get("after") is None:
        return []
    trials = int(comp.get("trials") or 1)
    rows = [("commanded with the nominal model's joints (before)", _fmt(comp.get("before"), ".4f")),
            ("commanded with the compensated joints (after)", _fmt(comp.get("after"), ".4f")),
            ("largest error after compensation", _fmt(comp.get("after_max"), ".4f")),
            ("targets reached on the calibrated model (status ok)", f"{100 * float(comp.get('ok_fraction', 0)):.1f} %")]
    return ["<h2>Compensation on the true arm</h2>",
            f'<p class="small">The true target {"position" if comp.get("targets") == "position" else "pose"} '
            f'of each test pose, compensated with the '
            f'<code>{_e(comp.get("method", ""))}</code> calibration (<code>kincal compensate</code>)'
            f" and commanded to the true arm: mean position error in mm "
            f"against the target, tracker frame, {int(comp.get('n_targets', 0))} targets"
            + (f", mean over {trials} trials" if trials > 1 else "") + ".</p>",
            _table(["", "mm"], rows, num_cols={1})]


def _build_experiment(folder: Path, exp: dict) -> None:
    methods = _check_experiment(exp)
    trials = int(exp.get("trials") or 1)
    keys = [m["key"] for m in methods]
    head_key = exp.get("headline") or ("zrm-mdh" if "zrm-mdh" in keys else next((k for k in keys if k != "before"),
                                                                                   keys[0]))
    head = next((m for m in methods if m["key"] == head_key), methods[0])
    before = next((m for m in methods if m["key"] == "before"), None)
    body = []
    cards = [("robot", exp.get("robot", "—")), ("seed", exp.get("seed", "—")), ("trials", trials)]
    poses = exp.get("poses") or {}
    for k in ("calibration", "test"):
        a = _arr(poses.get(k), 3)
        if a is not None:
            cards.append((f"{k} poses", len(a)))
    if exp.get("runtime_s") is not None:
        cards.append(("runtime", f"{float(exp['runtime_s']):.1f} s"))
    cards.append(("kincal", exp.get("kincal_version", __version__)))
    body.append(_cards(cards))
    if exp.get("winner_line"):
        body.append(f'<p class="winner">{_e(exp["winner_line"])}</p>')

    body.append("<h2>Results on the test poses</h2>")
    body.append("<p class=\"small\">Mean errors in the robot base axes"
                + (f"; ours as mean ± std over {trials} independent trials" if trials > 1 else "")
                + ". Shaded columns: the numbers published in the paper (Qiao et al. 2021) for the same "
                "quantity, where it gives one.</p>")
    body.append(_results_table(methods, trials))
    for s in (exp.get("skipped") or {}).values():
        body.append(f'<p class="small">{_e(s.get("label", ""))}: not applicable to this arm — '
                    f'{_e(s.get("reason", ""))}</p>')
    notes = []
    nf = exp.get("noise_floor") or {}
    if _val(nf, "pos_mean") is not None:
        notes.append(("noise floor (mean comprehensive error of the true model on the test poses)",
                      f"{_val(nf, 'pos_mean'):.4f} mm"))
    if _val(nf, "rot_mean") is not None:
        notes.append(("noise floor, orientation", f"{_val(nf, 'rot_mean', scale=1e3):.4f} mrad"))
    comp = exp.get("compliance") or {}
    if _val(comp, "geometric_only") is not None:
        notes.append(("mean position error, geometric model only (with joint compliance in the data)",
                      f"{_val(comp, 'geometric_only'):.4f} mm"))
    if _val(comp, "with_compliance") is not None:
        notes.append(("mean position error, geometric + compliance model",
                      f"{_val(comp, 'with_compliance'):.4f} mm"))
    trn = exp.get("transmission") or {}
    if _val(trn, "geometric_only") is not None:
        notes += [("mean position error, geometric model only (transmission error in the data; validation poses)",
                   f"{_val(trn, 'geometric_only'):.4f} mm"),
                  ("… with --transmission", f"{_val(trn, 'with_transmission'):.4f} mm"),
                  ("… with --transmission on the same twin without transmission error (floor)",
                   f"{_val(trn, 'floor'):.4f} mm"),
                  ("share of the gap closed by --transmission", f"{100 * _val(trn, 'gap_closed'):.0f} %")]
    if notes:
        body.append(_kv_table(notes))

    body.extend(_compensation_html(exp.get("compensation")))

    body.append("<h2>Figures</h2>")
    hp = (head.get("per_pose") or {})
    bp = ((before or {}).get("per_pose") or {})
    if hp.get("pos_norm") is not None or bp.get("pos_norm") is not None:
        body.append(_img(_per_pose_figure(
            folder, "fig3_position_per_pose.png", f"Position error per test pose: before vs {head['label']}", "mm",
            bp.get("pos_norm"), hp.get("pos_norm"), hp.get("pos_error"), after_label=head["label"],
            set_label="test pose"),
            f"Fig. 3 analogue: comprehensive position error of each test pose before calibration and after "
            f"{head['label']} (mm); bottom, the result on its own scale."))
    if hp.get("rot_norm") is not None or bp.get("rot_norm") is not None:
        sc = lambda v: None if v is None else np.asarray(v, dtype=float) * 1e3  # noqa: E731
        body.append(_img(_per_pose_figure(
            folder, "fig4_orientation_per_pose.png", f"Orientation error per test pose: before vs {head['label']}",
            "mrad", sc(bp.get("rot_norm")), sc(hp.get("rot_norm")), sc(hp.get("rot_error")),
            after_label=head["label"], set_label="test pose"),
            "Fig. 4 analogue: orientation error (rotation-vector magnitude, mrad) of each test pose."))
    for kind, name, cap in (("pos", "fig5_position_per_axis.png",
                             "Fig. 5 analogue: mean absolute position error per base axis and mean comprehensive "
                             "error on the test poses after calibration (mm); ◆ the paper's published value. Before "
                             "calibration: see the table and Fig. 3."),
                            ("rot", "fig6_orientation_per_axis.png",
                             "Fig. 6 analogue: mean absolute orientation error per base axis (mrad); ◆ the "
                             "paper's published value.")):
        n = _methods_axis_figure(folder, name, methods, kind, trials)
        if n:
            body.append(_img(n, cap))
    n = _comprehensive_per_pose_figure(folder, methods)
    if n:
        body.append(_img(n, "Fig. 7 analogue: comprehensive position error of each test pose for each calibrated "
                            "model (mm)."))
    n = _workspace_figure(folder, exp)
    if n:
        body.append(_img(n, "Fig. 8 analogue: target positions of the sampled poses in the robot base frame (mm), "
                            "with the sampling cubes."))
    n = _regions_figure(folder, methods, trials)
    if n:
        body.append(_img(n, "Fig. 9 analogue: mean comprehensive position error of each method in each region "
                            "cube after calibration (mm); ◆ the paper's published mean over the regions."))

    params = exp.get("parameters") or {}
    if params:
        body.append("<h2>Identified parameters</h2>")
        for key, rows in params.items():
            if not rows:
                continue
            body.append(f"<h3>{_e(_PARAM_TITLES.get(key, f'Parameters: {key}'))}</h3>")
            table, counts = _param_rows_html(rows)
            body.append(f'<p class="small">{counts.get("identified", 0)} identified, '
                        f'{counts.get("redundant", 0)} redundant, {counts.get("fixed", 0)} fixed.</p>')
            body.append(table)
        body.append(_param_comparison_html({k: v for k, v in params.items() if v}))
    mats = exp.get("matrices") or {}
    for label, T in mats.items():
        body.append(f"<h3>{_e(label)}</h3>" + _matrix_html(T))

    if exp.get("iso9283"):
        body += iso9283_section(folder, exp["iso9283"])

    body.append("<h2>Provenance</h2>")
    pairs = [("title", exp.get("title", "—")), ("robot", exp.get("robot", "—")), ("seed", exp.get("seed", "—")),
             ("trials", trials), ("headline method", head["label"]),
             ("methods", ", ".join(f"{m['key']} ({m['label']})" for m in methods)),
             ("runtime", "—" if exp.get("runtime_s") is None else f"{float(exp['runtime_s']):.2f} s"),
             ("kincal version", exp.get("kincal_version", __version__))]
    for k, v in (exp.get("provenance") or {}).items():
        pairs.append((k, v))
    body.append(_kv_table(pairs))
    title = exp.get("title") or "kincal paper experiment"
    (folder / "index.html").write_text(_page(title, f"robot {exp.get('robot', '—')}", body), encoding="utf-8")


def write_experiment_report(experiment: dict, out_dir) -> Path:
    """Write the paper-experiment comparison report into the folder ``out_dir``.

    ``experiment`` is a plain dict; every key but ``methods`` is optional and a missing one only
    drops the table row or figure that needs it. Lengths in mm, **angles in rad** (shown in mrad):

    ``title`` str, ``seed`` int, ``trials`` int (> 1: ``*_std`` values are shown as ± / error
    bars), ``robot`` str, ``headline`` str (method key of Figs 3–4; default ``zrm-mdh``, else
    the first method that is not ``before``), ``winner_line`` str, ``runtime_s`` float,
    ``kincal_version`` str, ``provenance`` dict (extra key/value rows);

    ``methods``: list of dicts, one per method including one with ``key == "before"``:
        ``key`` str, ``label`` str, ``paper`` dict or None (the published numbers, same keys as
        ``test`` plus ``regions_mean``, ``pos_reduction_pct``, ``rot_reduction_pct``),
        ``test`` dict: ``pos_mean_abs`` [x, y, z], ``pos_mean``, optional ``pos_rms``,
        ``pos_max``, ``rot_mean_abs`` [x, y, z], ``rot_mean``, and ``<key>_std`` for each,
        ``regions`` {name: mean mm}, ``regions_std`` {name: std}, ``regions_mean`` float,
        ``regions_mean_std`` float,
        ``per_pose``: ``pos_norm`` [N], ``rot_norm`` [N], optional ``pos_error`` / ``rot_error``
        N×3 (signed components, drawn in Figs 3–4);

    ``poses``: ``calibration`` N×3, ``test`` N×3, ``regions`` {name: N×3} target positions in
    the robot base frame; ``region_boxes`` {name: {"centre": [x, y, z], "side": s}};
    ``calibration_box`` {"centre", "side"}; ``parameters`` {set key: rows like
    ``CalibrationResult.parameter_rows()``} (keys ``zrm``, ``hayati-mdh``, ``zrm-mdh``,
    ``paper-cpa`` get the paper's table titles); ``matrices`` {label: 4×4} (e.g. the paper's T0);
    ``noise_floor`` {``pos_mean``, ``rot_mean``}; ``compliance`` {``geometric_only``,
    ``with_compliance``} (mm); ``transmission`` (:func:`kincal.sim.experiment.transmission_study`'s
    numbers: ``geometric_only``, ``with_transmission``, ``floor`` mm, ``gap_closed``).

    Returns
    -------
    Path
        ``out_dir/index.html``.
    """
    _check_experiment(experiment)
    return _publish(out_dir, lambda folder: _build_experiment(folder, experiment))


def build_experiment_report(experiment: dict, folder) -> None:
    """Write the experiment report's files into an existing, empty ``folder``; see
    :func:`write_experiment_report`."""
    _check_experiment(experiment)
    _build_experiment(Path(folder), experiment)


# ----------------------------------------------------------------------------------------------
# ISO 9283 section (RESULT.json of kincal iso9283 evaluate)
# ----------------------------------------------------------------------------------------------


def _iso_cluster_figure(folder: Path, result: dict, prefix: str) -> str:
    """Per pose, the attained positions about their barycentre (µm, base x–y and x–z), RP_l circle."""
    poses = result["before"]["poses"]
    fig = _figure(2.3 * len(poses), 4.4)
    axes = fig.subplots(2, len(poses), squeeze=False)
    for j, p in enumerate(poses):
        d = np.asarray(p["attained_minus_command_mm"], float)
        rel = 1e3 * (d - d.mean(axis=0))  # µm about the barycentre
        rp = 1e3 * p["RP_l_mm"]
        for i, (a, b) in enumerate(((0, 1), (0, 2))):
            ax = axes[i, j]
            ax.scatter(rel[:, a], rel[:, b], s=8, color=_AFTER, alpha=0.7)
            t = np.linspace(0, 2 * np.pi, 100)
            ax.plot(rp * np.cos(t), rp * np.sin(t), color=_BEFORE, lw=1, ls="--")
            ax.set_aspect("equal")
            ax.set_xlabel(f"{_AXES[a]} µm", fontsize=8)
            ax.set_ylabel(f"{_AXES[b]} µm", fontsize=8)
            ax.tick_params(labelsize=7)
            if i == 0:
                ax.set_title(f"{p['pose_id']}: RP_l {rp:.1f} µm", fontsize=9)
    return _save(fig, folder, f"{prefix}iso9283_clusters.png")


def _iso_accuracy_figure(folder: Path, result: dict, prefix: str) -> str:
    fig = _figure(6.0, 3.0)
    ax = fig.subplots()
    series = [("before", [p["AP_p_mm"] for p in result["before"]["poses"]], _BEFORE)]
    if result.get("after"):
        series.append(("after", [p["AP_p_mm"] for p in result["after"]["poses"]], _AFTER))
    names = [p["pose_id"] for p in result["before"]["poses"]]
    x = np.arange(len(names))
    w = 0.8 / len(series)
    for k, (label, vals, colour) in enumerate(series):
        ax.bar(x + (k - (len(series) - 1) / 2) * w, vals, w, label=label, color=colour)
    ax.set_xticks(x, names)
    ax.set_ylabel("AP_p (mm)")
    ax.legend(fontsize=8)
    return _save(fig, folder, f"{prefix}iso9283_accuracy.png")


def iso9283_section(folder, result: dict, prefix: str = "") -> list[str]:
    """HTML parts of the ISO 9283 section for ``result`` (the RESULT.json mapping); writes its two
    figures into ``folder`` (file names start with ``prefix``)."""
    folder = Path(folder)
    keys = ["before"] + (["after"] if result.get("after") else [])
    orient = bool(result.get("orientation"))
    body = ["<h2>ISO 9283 pose performance</h2>",
            f'<p class="small">{_e(result["cycles"])} cycles per pose'
            + ("" if result.get("conforming_cycle_count") else " (fewer than the standard's 30)")
            + "; robot base frame; 'before': the nominal arm's command poses, 'after': the calibrated arm's. "
              "RP is the spread about the barycentre and does not depend on the model. Definitions and clauses: "
              "docs/iso9283.md.</p>"]
    for k in keys:
        header = ["pose", "AP_p mm", "APx mm", "APy mm", "APz mm", "RP_l mm"]
        if orient:
            header += ["AP_a °", "AP_b °", "AP_c °", "RP_a °", "RP_b °", "RP_c °"]
        rows = []
        for p in result[k]["poses"]:
            r = [p["pose_id"], *(_fmt(p[c], ".4f") for c in ("AP_p_mm", "APx_mm", "APy_mm", "APz_mm", "RP_l_mm"))]
            if orient:
                r += [_fmt(p[f"{m}_{a}_deg"], ".5f") for m in ("AP", "RP") for a in "abc"]
            rows.append(r)
        body.append(f"<h3>Pose accuracy and repeatability, {_e(k)}</h3>" + _table(header, rows, num_cols=range(1, 20)))
        drow = []
        for d in result[k]["distances"]:
            drow.append(["–".join(d["poses"]) + (" (standard)" if d["standard_pair"] else ""),
                         _fmt(d["D_c_mm"], ".3f"), _fmt(d["AD_p_mm"], ".4f"), _fmt(d["RD_p_mm"], ".4f")])
        body.append(f"<h3>Distance accuracy and repeatability, {_e(k)}</h3>"
                    + _table(["poses", "D_c mm", "AD_p mm", "RD_p mm"], drow, num_cols=range(1, 4)))
    body.append(_img(_iso_accuracy_figure(folder, result, prefix), "Position accuracy AP_p of each test position "
                                                                     "before and after calibration (mm)."))
    body.append(_img(_iso_cluster_figure(folder, result, prefix),
                     "Clusters: attained positions of every cycle about their barycentre (µm), in the base x–y "
                     "(top) and x–z (bottom) planes; dashed, the circle of radius RP_l."))
    return body


def build_iso9283_report(result: dict, folder) -> None:
    """Write the ISO 9283 report (``index.html`` + figures) for a RESULT.json mapping into ``folder``."""
    folder = Path(folder)
    body = [_cards([("robot", result.get("robot", "—")), ("cycles", result["cycles"]),
                    ("source", result.get("source", "—"))])]
    body += iso9283_section(folder, result)
    (folder / "index.html").write_text(_page("kincal ISO 9283 evaluation", f"robot {result.get('robot', '—')}",
                                             body), encoding="utf-8")
