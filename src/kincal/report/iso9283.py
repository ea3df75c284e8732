"""The ISO 9283 section (RESULT.json of ``kincal iso9283 evaluate``) and its stand-alone report, and
the path test's report (RESULT.json of ``kincal iso9283 evaluate-path``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..iso9283.conditions import describe_conditions
from .figures import _AFTER, _AXES, _AXIS_COLORS, _BEFORE, _figure, _save
from .page import _cards, _e, _fmt, _img, _page, _table
from .scene import iso_path_scene, iso_result_scene
from .view3d import view_section

__all__ = ["build_iso9283_report", "build_path_report", "iso9283_section", "path_rows"]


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


def _draw_iso_accuracy(ax, result: dict, fontsize: float = 8.0) -> None:
    """Bars of AP_p per test position, before (and after) calibration, on ``ax`` (mm)."""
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
    ax.legend(fontsize=fontsize)


def _iso_accuracy_figure(folder: Path, result: dict, prefix: str) -> str:
    fig = _figure(6.0, 3.0)
    _draw_iso_accuracy(fig.subplots(), result)
    return _save(fig, folder, f"{prefix}iso9283_accuracy.png")


def _draw_path_accuracy(ax, result: dict, fontsize: float = 8.0) -> None:
    """AT (and RT) at each calculation point along the path, on ``ax`` (mm; RESULT.json of
    ``kincal iso9283 evaluate-path``)."""
    at = np.asarray(result["AT_mm"], float)
    rt = np.asarray(result["RT_mm"], float)
    k = np.arange(1, len(at) + 1)
    ax.plot(k, at, color=_AFTER, lw=1.2, label="AT (barycentre − command)")
    ax.plot(k, rt, color=_BEFORE, lw=1.0, ls="--", label="RT (l̄ + 3·S_l)")
    ax.axhline(result["AT_p_mm"], color=_AFTER, lw=0.6, ls=":")
    ax.set_xlabel("calculation point along the path (used points)")
    ax.set_ylabel("mm")
    ax.set_xlim(1, max(len(at), 2))
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=fontsize)


def iso9283_section(folder, result: dict, prefix: str = "") -> list[str]:
    """The ISO 9283 section of a report page for one evaluation, and its two figures.

    Parameters
    ----------
    folder : str or path-like
        Existing report folder; receives the figures ``{prefix}iso9283_accuracy.png`` and
        ``{prefix}iso9283_clusters.png``.
    result : dict
        The RESULT.json mapping of ``kincal iso9283 evaluate``
        (:func:`kincal.iso9283.evaluate.evaluate_run`'s dict, JSON-decoded; robot base frame, mm, deg).
    prefix : str, optional
        Start of the figure file names, for more than one section in a folder.

    Returns
    -------
    list of str
        HTML fragments, in page order.
    """
    folder = Path(folder)
    keys = ["before"] + (["after"] if result.get("after") else [])
    orient = bool(result.get("orientation"))
    body = ["<h2>ISO 9283 pose performance</h2>",
            f'<p class="small">{_e(result["cycles"])} cycles per pose'
            + ("" if result.get("conforming_cycle_count") else " (fewer than the standard's 30)")
            + ("; cell world frame" if "world_T_base" in result else "; robot base frame")
            + "; 'before': the nominal arm's command poses, 'after': the calibrated arm's. "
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
        if drow:
            body.append(f"<h3>Distance accuracy and repeatability, {_e(k)}</h3>"
                        + _table(["poses", "D_c mm", "AD_p mm", "RD_p mm"], drow, num_cols=range(1, 4)))
        multi = result[k].get("multidirectional") or []
        if multi:
            vrow = [[m["pose_id"], ", ".join(m["axes"]), _fmt(m["vAP_p_mm"], ".4f")]
                    + ([_fmt(m[f"vAP_{a}_deg"], ".5f") for a in "abc"] if orient else []) for m in multi]
            body.append(f"<h3>Multi-directional pose accuracy variation vAP, {_e(k)}</h3>"
                        + _table(["pose", "approach axes", "vAP_p mm"] + (["vAP_a °", "vAP_b °", "vAP_c °"]
                                                                          if orient else []), vrow,
                                 num_cols=range(2, 6)))
    body.append(_img(_iso_accuracy_figure(folder, result, prefix), "Position accuracy AP_p of each test position "
                                                                     "before and after calibration (mm)."))
    body.append(_img(_iso_cluster_figure(folder, result, prefix),
                     "Clusters: attained positions of every cycle about their barycentre (µm), in the base x–y "
                     "(top) and x–z (bottom) planes; dashed, the circle of radius RP_l."))
    return body


def build_iso9283_report(result: dict, folder) -> None:
    """Write the ISO 9283 report (``index.html`` and the figures of :func:`iso9283_section`) into ``folder``.

    Parameters
    ----------
    result : dict
        The RESULT.json mapping of ``kincal iso9283 evaluate``.
    folder : str or path-like
        Existing, empty folder (the caller stages and publishes it).
    """
    folder = Path(folder)
    body = [_cards([("robot", result.get("robot", "—")), ("cycles", result["cycles"]),
                    ("source", result.get("source", "—"))]),
            f'<p><b>Test conditions:</b> {_e(describe_conditions(result.get("test_conditions")))}</p>']
    body += iso9283_section(folder, result)
    body += view_section(folder, lambda: iso_result_scene(result),
                         "the test cube, its test plane, P1 … P5 and each cycle's attained position coloured by "
                         "|attained − command| (mm)")
    (folder / "index.html").write_text(_page("kincal ISO 9283 evaluation", f"robot {result.get('robot', '—')}",
                                             body), encoding="utf-8")


def path_rows(result: dict) -> list[list[str]]:
    """(characteristic, value, unit, definition) rows of a path test's RESULT.json: AT_p, RT_p and,
    with orientations, AT_a … RT_c — the report's table and the certificate's."""
    rows = [["AT_p", f"{result['AT_p_mm']:.4f}", "mm",
             "max over the points of |barycentre of the crossings − command|"],
            ["RT_p", f"{result['RT_p_mm']:.4f}", "mm", "max over the points of l̄ + 3·S_l about the barycentre"]]
    if result.get("orientation"):
        rows += [[f"AT_{a}", f"{result[f'AT_{a}_deg']:.5f}", "°", f"max over the points of |mean {a}_j − {a}_c|"]
                 for a in "abc"]
        rows += [[f"RT_{a}", f"{result[f'RT_{a}_deg']:.5f}", "°", f"max over the points of 3·S_{a}"] for a in "abc"]
    return rows


def _path_figure(folder: Path, result: dict, prefix: str) -> str:
    """The command path and the attained one (the crossings' barycentres, their deviation from the
    command magnified) in the base x–y, x–z and y–z planes."""
    c = np.asarray(result["command_mm"], float)
    b = np.asarray(result["barycentre_mm"], float)
    span = float(np.ptp(c, axis=0).max()) or 1.0
    dev = float(np.linalg.norm(b - c, axis=1).max())
    gain = 1.0
    if dev > 0:  # the largest deviation drawn as ~10 % of the path's extent, a round factor
        raw = 0.1 * span / dev
        gain = max(1.0, float(10 ** np.floor(np.log10(raw))))
    shown = c + gain * (b - c)
    fig = _figure(10.0, 3.4)
    for ax, (i, j) in zip(fig.subplots(1, 3), ((0, 1), (0, 2), (1, 2))):
        ax.plot(c[:, i], c[:, j], color=_BEFORE, lw=1.0, label="command path")
        ax.plot(shown[:, i], shown[:, j], color=_AFTER, lw=1.2, label=f"attained (barycentres), deviation ×{gain:g}")
        ax.plot(c[:1, i], c[:1, j], "o", color=_BEFORE, ms=4)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{_AXES[i]} mm", fontsize=8)
        ax.set_ylabel(f"{_AXES[j]} mm", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.axes[0].legend(fontsize=7)
    return _save(fig, folder, f"{prefix}iso9283_path.png")


def _path_accuracy_figure(folder: Path, result: dict, prefix: str) -> str:
    fig = _figure(10.0, 3.0)
    _draw_path_accuracy(fig.subplots(), result)
    return _save(fig, folder, f"{prefix}iso9283_path_accuracy.png")


def _path_orientation_figure(folder: Path, result: dict, prefix: str) -> str:
    """|mean angle deviation| (solid) and 3·S (dashed) of a, b, c at each calculation point (degrees)."""
    at = np.asarray(result["AT_abc_deg"], float)
    rt = np.asarray(result["RT_abc_deg"], float)
    k = np.arange(1, len(at) + 1)
    fig = _figure(10.0, 3.0)
    ax = fig.subplots()
    for n, name in enumerate("abc"):
        ax.plot(k, at[:, n], color=_AXIS_COLORS[n], lw=1.2, label=f"AT_{name}")
        ax.plot(k, rt[:, n], color=_AXIS_COLORS[n], lw=0.9, ls="--", label=f"RT_{name}")
    ax.set_xlabel("calculation point along the path (used points)")
    ax.set_ylabel("degrees")
    ax.set_xlim(1, max(len(at), 2))
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=7, ncol=6)
    return _save(fig, folder, f"{prefix}iso9283_path_orientation.png")


def build_path_report(result: dict, folder) -> None:
    """Write the path test's report (``index.html`` and its figures) into ``folder``: the command and
    attained path, AT and RT along it, and the AT/RT table.

    Parameters
    ----------
    result : dict
        The RESULT.json mapping of ``kincal iso9283 evaluate-path`` (robot base frame, mm, deg).
    folder : str or path-like
        Existing, empty folder (the caller stages and publishes it).
    """
    folder = Path(folder)
    orient = bool(result.get("orientation"))
    where = "cell world" if "world_T_base" in result else "base"
    missed = f", {result['missed_points']} left out (not crossed by every cycle)" if result["missed_points"] else ""
    body = [_cards([("robot", result.get("robot", "—")), ("path", result["path"]), ("cycles", result["n"]),
                    ("calculation points", result["calculation_points"]), ("AT_p", f"{result['AT_p_mm']:.4f} mm"),
                    ("RT_p", f"{result['RT_p_mm']:.4f} mm")]),
            f'<p><b>Test conditions:</b> {_e(describe_conditions(result.get("test_conditions")))}</p>',
            "<h2>ISO 9283 path accuracy and repeatability</h2>",
            f'<p class="small">The {_e(result["path"])} test path, {_e(result["n"])} cycles, '
            f'{_e(result["calculation_points"])} calculation points used{_e(missed)}; '
            f'{"robot base" if where == "base" else where} frame. At each '
            "point the plane normal to the command path cuts every cycle's attained path; AT is the distance of "
            "the crossings' barycentre from the command point, RT their l̄ + 3·S_l. Definitions and clauses (as "
            "read here, unconfirmed): docs/iso9283.md.</p>"
            + ("" if orient else f'<p class="warn">{_e(result.get("orientation_note", "position only"))}</p>'),
            _table(["characteristic", "value", "unit", "definition (as read here)"], path_rows(result),
                   num_cols=(1,)),
            _img(_path_figure(folder, result, ""), "The command path (grey) and the attained path — the barycentre "
                                                   "of the crossings at each calculation point, its deviation from "
                                                   "the command magnified by the factor in the legend — in the "
                                                   f"{where} x–y, x–z and y–z planes (mm)."),
            _img(_path_accuracy_figure(folder, result, ""), "AT (solid) and RT (dashed) at each calculation point "
                                                            "along the path (mm); dotted, AT_p.")]
    if orient:
        body.append(_img(_path_orientation_figure(folder, result, ""),
                         "Orientation: |mean deviation| of the angles a, b, c from the command (solid, AT_a …) and "
                         "3·S (dashed, RT_a …) at each calculation point (degrees)."))
    rows = [[str(i + 1), *(f"{v:.3f}" for v in cmd), f"{at:.4f}", f"{rt:.4f}"]
            + ([f"{v:.5f}" for v in result["AT_abc_deg"][i]] if orient else [])
            for i, (cmd, at, rt) in enumerate(zip(result["command_mm"], result["AT_mm"], result["RT_mm"]))]
    body.append("<h3>At each calculation point</h3>"
                + _table(["point", "x mm", "y mm", "z mm", "AT mm", "RT mm"]
                         + (["|Δa| °", "|Δb| °", "|Δc| °"] if orient else []), rows, num_cols=range(0, 10)))
    body += view_section(folder, lambda: iso_path_scene(result),
                         "the command path and the barycentre of the crossings at each calculation point, "
                         "coloured by AT")
    (folder / "index.html").write_text(_page(f"kincal ISO 9283 {result['path']} path evaluation",
                                             f"robot {result.get('robot', '—')}", body), encoding="utf-8")
