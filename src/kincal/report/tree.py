"""The report of a kinematic tree's calibration (``kincal calibrate … --frame-of … --report DIR``).

A summary of the tree (frames, the QR's rank against the tree's complete-model count, σ0), what
each file contributed to which frame, the held-out files' scores, the residuals per file (the
figures of the instrument report, :func:`kincal.report.instruments.residual_figures`), the
coordinates the frames share, the rigs (``--rig-of``: each tracker frame's files and frames, and a
further rig's pose relative to the reference with σ, from the summary's ``rigs`` entry), and one
section per frame: its parameter table, as its CAL.json holds it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._version import __version__
from ..kinematics.transforms import log_so3
from .figures import _batch
from .instruments import _contribution_rows, _validation_rows, residual_figures
from .page import _cards, _e, _fmt, _kv_table, _page, _param_rows_html, _table

__all__ = ["build_tree_report"]


def _shared_rows(res) -> list:
    rows = []
    for r in res.table():
        if len(r["frames"]) < 2:
            continue
        scale, unit = (np.rad2deg(1.0), "deg") if r["unit"] == "rad" else (1.0, r["unit"])
        rows.append((r["name"], ", ".join(r["frames"]), r["status"],
                     (_fmt(r["change"] * scale, ".6g"), "n"),
                     (_fmt(None if r["std"] is None else r["std"] * scale, ".2g"), "n"), unit))
    return rows


#: The coordinates of a further rig's pose in the reference rig, as the table shows them: (name, scale, unit).
_RIG_COORDS = (("tx", 1.0, "mm"), ("ty", 1.0, "mm"), ("tz", 1.0, "mm"),
               ("rx", 1e3, "mrad"), ("ry", 1e3, "mrad"), ("rz", 1e3, "mrad"))


def _rig_rows(rigs: dict) -> list:
    """One row per rig of the summary's ``rigs`` entry: name, role, files, frames, then for a further rig
    its pose relative to the reference (``rig_T_reference``: translation mm, rotation vector mrad), each
    coordinate with its σ; blank for the reference."""
    rows = []
    for name, r in rigs.items():
        row = [name, "reference" if r.get("reference") else "further", ", ".join(r["files"]) or "—",
               ", ".join(r["frames"])]
        if r.get("reference"):
            row += ["—"] * len(_RIG_COORDS)
        else:
            S = np.asarray(r["rig_T_reference"], float)
            values = np.concatenate([S[:3, 3], log_so3(S[:3, :3])])
            std = r.get("rig_T_reference_std") or [None] * len(_RIG_COORDS)
            for (_, scale, _), v, sd in zip(_RIG_COORDS, values, std):
                text = _fmt(v * scale, ".6g") + ("" if sd is None else f" ± {_fmt(sd * scale, '.2g')}")
                row.append((text, "n"))
        rows.append(tuple(row))
    return rows


def _build(folder: Path, res, urdf: str | None, files: dict | None) -> None:
    t, fit = res.tree, res.fit
    body = [_cards([("robot", str(urdf or "—")), ("frames", ", ".join(t.frames)),
                    ("level", res.level), ("rank / complete count", f"{res.model_rank} / {res.complete_count}"),
                    ("coordinates (shared)", f"{len(t.error_names)} ({len(t.shared)})"),
                    ("converged", "yes" if fit.converged else "NO"), ("σ0", f"{fit.sigma0:.3f}")])]
    for w in res.warnings:
        body.append(f'<p class="warn">Warning [{_e(w.code)}]: {_e(w.message)}</p>')
    if not res.validation:
        body.append('<p class="warn">No held-out observations: the residuals below are those of the data the model '
                    "was fitted to and are optimistic.</p>")
    body.append('<p class="small">One model for every frame: the base frame and the joints several chains pass '
                "through are one set of coordinates, identified once from every file. Complete-model count: 4 per "
                "revolute and 2 per prismatic joint, each joint once, plus 6 per measured frame, 3 fewer for a "
                "frame seen by position only.</p>")
    body.append("<h2>What each file contributed</h2>")
    body.append(_table(["frame", "instrument", "file", "observations", "rows", "unit", "RMS before", "RMS after",
                        "σ0", "its unknowns"], _contribution_rows(res, frame=True)))
    if res.validation:
        body.append("<h2>Held-out observations</h2>")
        body.append(_table(["frame", "instrument", "file", "observations", "unit", "error before", "error after",
                            "σ0"], _validation_rows(res, frame=True)))
    body.extend(residual_figures(folder, res, res.blocks, res.held))
    if res.rigs:
        body.append("<h2>Rigs (tracker frames)</h2>")
        body.append('<p class="small">Each rig is a tracker frame of its own (<code>--rig-of</code>); a further '
                    "rig's pose relative to the reference rig, identified with the tree (translation in mm, "
                    "rotation vector in mrad, ± σ).</p>")
        body.append(_table(["rig", "role", "files", "frames",
                            *(f"{c} ({u})" for c, _, u in _RIG_COORDS)], _rig_rows(res.rigs)))
    body.append("<h2>Coordinates the frames share</h2>")
    body.append(_table(["coordinate", "frames", "status", "change", "σ", "unit"], _shared_rows(res)))
    an = res.analysis
    body.append(_kv_table([("residual rows", an.n_rows), ("stacked rank (tree + instruments' unknowns)",
                                                          f"{an.rank} of {len(an.names)}"),
                           ("gauges", ", ".join(an.gauges) or "none"),
                           ("redundant", ", ".join(an.redundant) or "none")]))
    for f in t.frames:
        cal = res.calibrations[f]
        body.append(f"<h2>Frame {_e(f)}</h2>")
        where = (files or {}).get(f)
        table, counts = _param_rows_html(cal.parameter_rows())
        body.append(f"<p>{'Its CAL.json: <code>' + _e(where) + '</code>. ' if where else ''}"
                    f"The chain from the base to {_e(f)} ({len(cal.nominal_robot.joint_names)} joints, POE): "
                    f"{counts.get('identified', 0)} identified, {counts.get('redundant', 0)} redundant, "
                    f"{counts.get('fixed', 0)} fixed, {counts.get('undetermined', 0)} undetermined; σ from the "
                    "tree's covariance." + (" The joint zeros are folded into its axis lines." if t.zeros is not None
                                             else "") + "</p>")
        body.append(table)
    body.append("<h2>Provenance</h2>")
    body.append(_kv_table([("kincal_version", __version__), ("robot", str(urdf or "—")),
                           ("files", ", ".join(str(c["file"] or "—") for c in res.instruments))]))
    page = _page(f"kincal calibration report — kinematic tree ({', '.join(t.frames)})", str(urdf or ""), body)
    (folder / "index.html").write_text(page, encoding="utf-8")


def build_tree_report(res, folder, urdf: str | None = None, files: dict | None = None) -> None:
    """Write the report of a tree's calibration into an existing, empty ``folder``.

    Parameters
    ----------
    res : TreeCalibration
        From :func:`kincal.calibration.calibrate_tree`.
    folder : str or path-like
        Existing, empty folder; receives ``index.html`` and the PNG figures.
    urdf : str, optional
        The robot's URDF, named in the report.
    files : dict, optional
        Frame → its CAL.json, named in the frame's section.
    """
    with _batch():
        _build(Path(folder), res, urdf, files)
