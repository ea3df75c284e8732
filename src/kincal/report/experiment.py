"""The paper-experiment report: every method against the published numbers (Qiao et al. 2021).

:func:`write_experiment_report` takes a plain ``dict`` (documented on the function), so the
code that runs the experiment and this module depend on nothing but that layout.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import KincalInputError
from .figures import (
    _BEFORE,
    _PALETTE,
    _arr,
    _figure,
    _grouped_bars,
    _integer_ticks,
    _per_pose_figure,
    _save,
)
from .iso9283 import iso9283_section
from .page import (
    _cards,
    _e,
    _fmt,
    _img,
    _isnum,
    _kv_table,
    _matrix_html,
    _page,
    _param_rows_html,
    _publish,
    _table,
)

__all__ = ["build_experiment_report", "write_experiment_report"]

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

    - ``title`` str, ``seed`` int, ``trials`` int (> 1: ``*_std`` values are shown as ± / error
      bars), ``robot`` str, ``headline`` str (method key of Figs 3–4; default ``zrm-mdh``, else
      the first method that is not ``before``), ``winner_line`` str, ``runtime_s`` float,
      ``kincal_version`` str, ``provenance`` dict (extra key/value rows);
    - ``methods``: list of dicts, one per method including one with ``key == "before"``:
      ``key`` str, ``label`` str, ``paper`` dict or None (the published numbers, same keys as
      ``test`` plus ``regions_mean``, ``pos_reduction_pct``, ``rot_reduction_pct``),
      ``test`` dict: ``pos_mean_abs`` [x, y, z], ``pos_mean``, optional ``pos_rms``,
      ``pos_max``, ``rot_mean_abs`` [x, y, z], ``rot_mean``, and ``<key>_std`` for each,
      ``regions`` {name: mean mm}, ``regions_std`` {name: std}, ``regions_mean`` float,
      ``regions_mean_std`` float,
      ``per_pose``: ``pos_norm`` [N], ``rot_norm`` [N], optional ``pos_error`` / ``rot_error``
      N×3 (signed components, drawn in Figs 3–4);
    - ``skipped`` {key: {``label``, ``reason``}}: methods not applicable to the arm;
    - ``poses``: ``calibration`` N×3, ``test`` N×3, ``regions`` {name: N×3} target positions in
      the robot base frame; ``region_boxes`` {name: {"centre": [x, y, z], "side": s}};
      ``calibration_box`` {"centre", "side"}; ``parameters`` {set key: rows like
      ``Calibration.parameter_rows()``} (keys ``zrm``, ``hayati-mdh``, ``zrm-mdh``,
      ``paper-cpa`` get the paper's table titles); ``matrices`` {label: 4×4} (e.g. the paper's T0);
      ``noise_floor`` {``pos_mean``, ``rot_mean``}; ``compliance`` {``geometric_only``,
      ``with_compliance``} (mm); ``transmission`` (:func:`kincal.sim.experiment.transmission_study`'s
      numbers: ``geometric_only``, ``with_transmission``, ``floor`` mm, ``gap_closed``);
    - ``compensation``: ``before``, ``after``, ``after_max`` (mean / largest true position error at
      the test targets, tracker frame, mm), ``ok_fraction``, ``n_targets``, ``trials``,
      ``targets`` (``position`` or ``pose``), ``method``;
    - ``iso9283``: a RESULT.json mapping of ``kincal iso9283 evaluate`` (see :func:`kincal.report.iso9283_section`).

    Parameters
    ----------
    experiment : dict
        The layout above.
    out_dir : str or path-like
        Folder to create (an earlier kincal report there is replaced, files the user added to it
        kept; any other non-empty folder is an error).

    Returns
    -------
    Path
        ``out_dir/index.html``.

    Raises
    ------
    KincalInputError
        ``experiment`` is not a dict, has no ``methods`` list or a method without ``key``; or
        ``out_dir`` cannot be the report folder.
    """
    _check_experiment(experiment)
    return _publish(out_dir, lambda folder: _build_experiment(folder, experiment))


def build_experiment_report(experiment: dict, folder) -> None:
    """Write the experiment report's files into an existing, empty ``folder``.

    For a caller that stages its outputs itself; :func:`write_experiment_report` stages and
    publishes.

    Parameters
    ----------
    experiment : dict
        The layout of :func:`write_experiment_report`.
    folder : str or path-like
        Existing, empty folder; receives ``index.html`` and the PNG figures.

    Raises
    ------
    KincalInputError
        ``experiment`` is not a dict, has no ``methods`` list or a method without ``key``.
    """
    _check_experiment(experiment)
    _build_experiment(Path(folder), experiment)
