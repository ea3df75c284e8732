"""The ISO 9283 section (RESULT.json of ``kincal iso9283 evaluate``) and its stand-alone report."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import _AFTER, _AXES, _BEFORE, _figure, _save
from .page import _cards, _e, _fmt, _img, _page, _table
from .scene import iso_result_scene
from .view3d import view_section

__all__ = ["build_iso9283_report", "iso9283_section"]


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
                    ("source", result.get("source", "—"))])]
    body += iso9283_section(folder, result)
    body += view_section(folder, lambda: iso_result_scene(result),
                         "the test cube, its test plane, P1 … P5 and each cycle's attained position coloured by "
                         "|attained − command| (mm)")
    (folder / "index.html").write_text(_page("kincal ISO 9283 evaluation", f"robot {result.get('robot', '—')}",
                                             body), encoding="utf-8")
