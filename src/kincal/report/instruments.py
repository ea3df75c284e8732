"""The report of a calibration from instruments (``kincal calibrate A.csv B.csv … --report DIR``).

What each file contributed (its rows, residual RMS before / after in its own unit, σ0, its own
unknowns), the residuals' distribution per file, the held-out files' scores, and what the
instruments cannot see: the gauges the rank analysis held (the world frame, the scale), whether the
base frame is determined, the tool's orientation, the redundant coordinates.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._version import __version__
from ..calibration.observe import block_residuals
from .figures import _batch, _distribution_figure, _later
from .page import _cards, _e, _fmt, _img, _kv_table, _page, _param_rows_html, _publish, _table
from .scene import calibration_scene
from .view3d import view_section

__all__ = ["build_instrument_report", "write_instrument_report"]

#: How a held gauge reads in the report.
_GAUGE_TEXT = {"world": "the world frame (a rigid motion of the arm with every instrument's own unknowns)",
               "scale": "the scale (the arm's size: no file carries an absolute length)"}


def _unit(u: str) -> tuple[float, str]:
    return (1e3, "mrad") if u == "rad" else (1.0, u)


def _contribution_rows(res, frame: bool = False) -> list:
    """One row per file and unit; ``frame``: first the frame(s) the file observes (a tree's)."""
    rows = []
    for c in res.instruments:
        nu = c["nuisance"]
        own = f"{len(nu['names'])}: " + ", ".join(nu["names"][:6]) + (" …" if len(nu["names"]) > 6 else "") \
            if nu["names"] else "none"
        for j, u in enumerate(c["units"]):
            scale, shown = _unit(u)
            first = j == 0
            rows.append(((c["frame"] if first else "",) if frame else ()) + (
                         c["instrument"] if first else "", str(c["file"] or "") if first else "",
                         (str(c["observations"]) if first else "", "n"), (str(c["rows"]) if first else "", "n"),
                         shown, (_fmt(c["rms_before"][u] * scale, ".4g"), "n"),
                         (_fmt(c["rms_after"][u] * scale, ".4g"), "n"),
                         (f"{c['sigma0']:.3f}" if first else "", "n"), own if first else ""))
    return rows


def _validation_rows(res, frame: bool = False) -> list:
    rows = []
    for v in res.instrument_validation:
        for j, u in enumerate(v["units"]):
            scale, shown = _unit(u)
            first = j == 0
            rows.append(((v["frame"] if first else "",) if frame else ()) + (
                         v["instrument"] if first else "", str(v["file"] or "") if first else "",
                         (str(v["observations"]) if first else "", "n"), shown,
                         (_fmt(v["error_before"][u] * scale, ".4g"), "n"),
                         (_fmt(v["error_after"][u] * scale, ".4g"), "n"),
                         (f"{v['sigma0']:.3f}" if first else "", "n")))
    return rows


def _unseen_html(res) -> list[str]:
    an = res.analysis
    gauges = tuple(getattr(an, "gauges", ()) or ())
    held = [t for key, t in _GAUGE_TEXT.items() if any(g.startswith(key) for g in gauges)]
    items = [f"<li><b>Held as gauges</b> (no observation can see them; one coordinate per gauge keeps its "
             f"value): {_e('; '.join(held)) if held else 'none'}</li>",
             "<li><b>Base frame</b>: " + ("determined (a file sees the instruments' world)" if res.base_determined
                                          else "not determined — the calibration's world is the robot's own base "
                                               "frame (tracker_T_base = identity), the base coordinates are marked "
                                               "undetermined") + "</li>",
             "<li><b>Tool orientation</b>: " + ("not determined (no file sees the observed frame's orientation)"
                                                if res.position_only else "determined") + "</li>",
             f"<li><b>Redundant coordinates</b> ({len(an.redundant)}): "
             f"{_e(', '.join(an.redundant) if an.redundant else 'none')}</li>"]
    return ["<h2>What these instruments cannot see</h2>", "<ul>" + "".join(items) + "</ul>"]


def residual_figures(folder: Path, res, blocks, validation) -> list[str]:
    """The "Residuals per file" section: per block and unit, the distribution of each observation's
    |residual| before and after (figures drawn at the batch's end); none without ``res.stack_fits`` or
    blocks. ``res``: a calibration from instruments, or a tree's result (each block's ``frame`` named)."""
    if res.stack_fits is None or not blocks:
        return []
    body = ["<h2>Residuals per file</h2>"]
    labels = [c for c in res.instruments] + [v for v in res.instrument_validation]
    for j, b in enumerate(block_residuals(res, blocks, validation)):
        for u in dict.fromkeys(b["units"]):
            cols = [k for k, ku in enumerate(b["units"]) if ku == u]
            scale, shown = _unit(u)
            before = np.linalg.norm(b["before"][:, cols], axis=1) * scale
            after = np.linalg.norm(b["after"][:, cols], axis=1) * scale
            frame = f", frame {labels[j]['frame']}" if "frame" in labels[j] else ""
            label = f"{b['set']} file: {b['instrument']} ({labels[j]['file'] or 'data'}{frame})"
            name = _later(_distribution_figure, folder, f"residuals_{j + 1}_{shown}.png",
                          f"{label}, |residual| per observation ({shown})", shown, before, after,
                          quantity="|residual|", items="observations", cost=1.2)
            body.append(_img(name, f"{label}: the norm of each observation's {shown} residual rows, before and "
                                   "after (histogram and cumulative distribution, log scale)."))
    return body


def _build(folder: Path, res, blocks, validation) -> None:
    an, fit = res.analysis, res.fit
    body = []
    files = ", ".join(f"{c['file'] or '—'} ({c['instrument']})" for c in res.instruments)
    cards = [("method", res.method), ("robot", res.nominal_robot.name), ("files", files),
             ("rank / coordinates", f"{an.rank} / {len(an.names)}"), ("condition number", f"{an.condition:.4g}"),
             ("converged", "yes" if fit.converged else "NO"), ("σ0", f"{fit.sigma0:.3f}"),
             ("base frame", "determined" if res.base_determined else "not determined")]
    body.append(_cards(cards))
    for w in getattr(res, "warnings", ()):
        body.append(f'<p class="warn">Warning [{_e(w.code)}]: {_e(w.message)}</p>')
    if not res.instrument_validation:
        body.append('<p class="warn">No held-out observations: the residuals below are those of the data the model '
                    "was fitted to and are optimistic.</p>")
    body.append("<h2>What each file contributed</h2>")
    body.append('<p class="small">Residuals are measured − predicted in each row\'s unit. “Before” is the nominal '
                "arm with each instrument's own unknowns (and the rig frames the data determine) fitted; σ0 is the "
                "RMS of the file's weighted residuals after the fit, about 1 when its σ is right.</p>")
    body.append(_table(["instrument", "file", "observations", "rows", "unit", "RMS before", "RMS after", "σ0",
                        "its unknowns"], _contribution_rows(res)))
    if res.instrument_validation:
        body.append("<h2>Held-out observations</h2>")
        body.append('<p class="small">Each held-out file is scored with the unknowns identified for the calibration '
                    "file of the same instrument (the same pivots, planes, points, camera): the RMS over its "
                    "observations of each one's error (a distance, a tip to its point, a reprojection).</p>")
        body.append(_table(["instrument", "file", "observations", "unit", "error before", "error after", "σ0"],
                           _validation_rows(res)))
    body.extend(residual_figures(folder, res, blocks, validation))
    body.extend(_unseen_html(res))
    body.extend(view_section(folder, lambda: calibration_scene(res),
                             "the calibrated arm at zero joints (a stick figure through the joint frames; a URDF "
                             "robot's own link visuals too)" + ("" if not res.base_determined else
                                                                 " and the instruments' world frame origin")))
    stack = (res.options or {}).get("stack", {})
    body.append(_kv_table([("residual rows", an.n_rows), ("arm's coordinates", len(an.names)),
                           ("identified (kept)", len(an.kept)), ("condition number (kept columns)",
                                                                 f"{an.condition:.6g}"),
                           ("stacked rank (arm + instruments' unknowns)",
                            f"{stack.get('rank', '—')} of {stack.get('unknowns', '—')}"),
                           ("instruments' own unknowns", stack.get("instrument_unknowns", "—"))]))
    body.append("<h2>Parameters</h2>")
    table, counts = _param_rows_html(res.parameter_rows())
    body.append(f"<p>Identified model: <code>{_e(res.identified_model.convention)}</code> — "
                f"{counts.get('identified', 0)} identified, {counts.get('redundant', 0)} redundant, "
                f"{counts.get('undetermined', 0)} undetermined. std: one standard deviation from the fit "
                "covariance.</p>")
    body.append(table)
    body.append("<h2>Provenance</h2>")
    prov = dict(res.provenance or {})
    prov.setdefault("kincal_version", __version__)
    pairs = list(prov.items()) + [(f"option: {k}", v) for k, v in (res.options or {}).items() if k != "stack"]
    body.append(_kv_table([(k, "—" if v is None or v == "" else
                            ", ".join(map(str, v)) if isinstance(v, (list, tuple)) else v) for k, v in pairs]))
    page = _page(f"kincal calibration report — {res.nominal_robot.name}, method {res.method}, instruments",
                 res.nominal_robot.description or "", body)
    (folder / "index.html").write_text(page, encoding="utf-8")


def build_instrument_report(res, folder, blocks=(), validation=()) -> None:
    """Write the report of a calibration from instruments into an existing, empty ``folder``.

    Parameters
    ----------
    res : Calibration
        From :func:`kincal.calibration.observe.calibrate_observations`.
    folder : str or path-like
        Existing, empty folder; receives ``index.html`` and the PNG figures.
    blocks, validation : sequence of Observations
        The calibration's blocks and its held-out ones, in the order given to it: the residual
        figures (none without them).
    """
    with _batch():
        _build(Path(folder), res, tuple(blocks), tuple(validation))


def write_instrument_report(res, out_dir, blocks=(), validation=()) -> Path:
    """:func:`build_instrument_report` into the folder ``out_dir``, staged and published as
    :func:`~kincal.report.write_calibration_report` does; returns ``out_dir/index.html``."""
    return _publish(out_dir, lambda folder: build_instrument_report(res, folder, blocks, validation))
