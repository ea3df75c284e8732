"""The calibration report: accuracy before / after, parameters, identifiability, fit and rig frames.

Lengths are shown in mm, angles in mrad (tables of model parameters keep rad for the values
themselves and give changes in mrad).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._version import __version__
from ..calibration.calibrate import validate
from ..calibration.transmission import harmonic_table
from ..kinematics.convert import convert, to_hayati_mdh
from ..kinematics.models import HayatiMDHModel, frame_to_xyz_rpy
from .figures import (
    _AFTER,
    _AXES,
    _BEFORE,
    _bars,
    _batch,
    _distribution_figure,
    _figure,
    _grid,
    _grouped_bars,
    _integer_ticks,
    _later,
    _log_scale,
    _per_pose_figure,
    _save,
    _text_width,
)
from .page import (
    _DEG,
    _cards,
    _e,
    _fmt,
    _img,
    _kv_table,
    _matrix_html,
    _page,
    _param_rows_html,
    _pct,
    _publish,
    _Raw,
    _shown,
    _table,
)
from .scene import calibration_scene
from .view3d import view_section

__all__ = ["build_calibration_report", "write_calibration_report"]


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
    out.append(_img(_later(
        _per_pose_figure, folder, f"{tag}_position_per_pose.png",
        f"Position error per pose, {label}: before vs after ({method})",
        "mm", b.get("pos_norm"), a.get("pos_norm"), a.get("pos_error"), set_label="pose", cost=1.7),
        f"Position error of each {short} pose (mm). Top: comprehensive (Euclidean) error before and after "
        "calibration. Bottom: the components after calibration on their own scale (robot base axes)."))
    has_rot = "rot_norm" in b and "rot_norm" in a
    if has_rot:
        out.append(_img(_later(
            _per_pose_figure, folder, f"{tag}_orientation_per_pose.png",
            f"Orientation error per pose, {label}: before vs after ({method})", "mrad",
            np.asarray(b["rot_norm"]) * 1e3, np.asarray(a["rot_norm"]) * 1e3,
            None if a.get("rot_error") is None else np.asarray(a["rot_error"]) * 1e3, set_label="pose", cost=1.7),
            f"Orientation error (rotation-vector magnitude, mrad) of each {short} pose before and after "
            "calibration. Bottom: the components after calibration (robot base axes)."))
    out.append(_img(_later(_axis_means_figure, folder, f"{tag}_axis_means.png", label, b, a, has_rot, method,
                           cost=1.6 if has_rot else 1.0),
                    f"Mean absolute error per base axis and mean comprehensive error, {label}, before vs after."))
    if b.get("pos_norm") is not None or a.get("pos_norm") is not None:
        out.append(_img(_later(_distribution_figure, folder, f"{tag}_error_distribution.png",
                               f"Comprehensive position error, {label}", "mm", b.get("pos_norm"), a.get("pos_norm"),
                               cost=2.0),
                        f"Distribution of the comprehensive position error over the {short} poses (mm), "
                        "before and after calibration."))
    return out


def _axis_means_figure(folder: Path, name: str, label: str, b: dict, a: dict, has_rot: bool, method: str) -> str:
    fig = _figure(10.0, 3.8, layout=None)
    axs = _grid(fig, 1, 2 if has_rot else 1, left=0.8, right=0.15, top=0.75, bottom=0.35, wgap=0.95)[0]
    cats = ["|Δx|", "|Δy|", "|Δz|", "comprehensive"]
    sers = []
    for lab, s, c in (("before", b, _BEFORE), ("after", a, _AFTER)):
        if s.get("pos_mean_abs") is not None:
            sers.append((lab, list(s["pos_mean_abs"]) + [s.get("pos_mean")], None, c))
    _grouped_bars(axs[0], cats, sers, "mm")
    axs[0].set_title("position: mean error per axis", y=1.0)
    axs[0].legend(fontsize=9)
    if has_rot:
        sers = [(lab, [v * 1e3 for v in s["rot_mean_abs"]] + [s["rot_mean"] * 1e3], None, c)
                for lab, s, c in (("before", b, _BEFORE), ("after", a, _AFTER))]
        _grouped_bars(axs[1], ["|δx|", "|δy|", "|δz|", "comprehensive"], sers, "mrad")
        axs[1].set_title("orientation: mean error per axis", y=1.0)
        axs[1].legend(fontsize=9)
    fig.suptitle(f"Mean error per axis, {label} ({method})")
    return _save(fig, folder, name)


def _transmission_html(res) -> list[str]:
    """The identified transmission harmonics per joint and the model-choice figures (empty without)."""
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
    out_model = res.robot_model
    out_model = getattr(out_model, "geometry", out_model)  # a JointErrorModel's rigid table
    try:
        if out_model.convention == "hayati-mdh" and not isinstance(res.nominal_robot.model, HayatiMDHModel):
            nom = to_hayati_mdh(res.nominal_robot.model)
        elif out_model.convention == res.nominal_robot.model.convention:
            nom = res.nominal_robot.model
        else:  # the branch (signs, offsets) of the calibrated table, so that changes are comparable
            nom = convert(res.nominal_robot.model, out_model.convention, reference=out_model.with_frames(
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


def _parameter_change_figure(folder: Path, name: str, res) -> str:
    free = list(res.fit.free)
    delta = np.asarray(res.fit.delta, dtype=float)
    std = np.asarray(res.fit.std, dtype=float)
    units = dict(zip(res.identified_model.error_names, res.identified_model.error_units))
    groups = [("mm", [i for i, n in enumerate(free) if units.get(n) == "mm"], 1.0, "mm"),
              ("rad", [i for i, n in enumerate(free) if units.get(n) == "rad"], _DEG, "deg")]
    groups = [g for g in groups if g[1]]
    fig = _figure(10.0, 3.4 * len(groups) + 0.5, layout=None)
    names = _text_width(fig, free, 8) * np.sin(np.radians(70.0)) + 0.35  # the names, turned 70°, below each axes
    axs = _grid(fig, len(groups), 1, left=0.9, right=0.15, top=0.4, bottom=names, hgap=names + 0.15)[:, 0]
    for ax, (_, idx, scale, unit) in zip(axs, groups):
        x = np.arange(len(idx))
        _bars(ax, x, delta[idx] * scale, 0.7, _AFTER, label="identified change ± 2σ")
        ax.errorbar(x, delta[idx] * scale, yerr=2 * std[idx] * scale, fmt="none", ecolor="black", elinewidth=0.8,
                    capsize=2)
        ax.set_xlim(-0.6, len(idx) - 0.4)  # as ax.bar's margins
        ax.axhline(0, color="0.4", lw=0.6)
        ax.set_xticks(x)
        ax.set_xticklabels([free[i] for i in idx], rotation=70, fontsize=8)
        ax.set_ylabel(f"change ({unit})")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=9)
    axs[0].set_title(f"Identified error coordinates of the {res.identified_model.convention} model (change from start)",
                     y=1.0)
    return _save(fig, folder, name)


def _identifiability_figure(folder: Path, name: str, res) -> str:
    an = res.analysis
    s = np.asarray(an.singular_values, dtype=float)
    rd = np.asarray(an.r_diag, dtype=float)
    names = list(an.names)
    fig = _figure(10.0, 7.0, layout=None)
    names_h = _text_width(fig, names, 7) + 0.2  # the coordinate names, turned 90°, below the lower axes
    ax1, ax2 = _grid(fig, 2, 1, left=1.0, right=0.15, top=0.35, bottom=names_h, hgap=0.85,
                     height_ratios=[1, 1.3])[:, 0]
    ax1.plot(np.arange(1, len(s) + 1), np.maximum(s, 1e-300), "o-", color=_AFTER, ms=4)
    _log_scale(ax1, "y")
    ax1.set_xlabel("index (descending)")
    _integer_ticks(ax1)
    ax1.set_ylabel("singular value (dimensionless)")
    ax1.set_title(f"Singular values of the unit-column-scaled Jacobian of the {len(an.kept)} kept coordinates "
                  f"(condition {an.condition:.4g})", fontsize=10, y=1.0)
    ax1.grid(alpha=0.3, which="both")
    kept = set(an.kept)
    col = ["#2ca02c" if n in kept else "#d62728" for n in names]
    x = np.arange(len(names))
    _bars(ax2, x, np.maximum(rd, 1e-17), 0.75, col)
    ax2.set_xlim(-0.6, len(names) - 0.4)  # as ax.bar's margins
    _log_scale(ax2, "y")
    tol = float(res.options.get("rank_tol", 1e-7)) if isinstance(res.options, dict) else 1e-7
    ax2.axhline(tol, color="black", ls="--", lw=0.8, label=f"rank tolerance {tol:g}")
    ax2.set_xticks(x)
    ax2.set_xticklabels(names, rotation=90, fontsize=7)
    ax2.set_ylabel("|R_kk| (dimensionless)")
    ax2.set_title("QR in priority order: green kept, red redundant / fixed", fontsize=10, y=1.0)
    ax2.grid(axis="y", alpha=0.3, which="both")
    ax2.legend(fontsize=9, loc="lower left")
    return _save(fig, folder, name)


def _accuracy_map_figure(folder: Path, name: str, amap: dict) -> str:
    p = np.asarray(amap["position_mm"], float)
    s = np.asarray(amap["sigma_pos_mm"], float)
    fig = _figure(9.0, 3.8, layout=None)
    axes = _grid(fig, 1, 2, left=0.85, right=1.3, top=0.35, bottom=0.55, wgap=0.85)[0]
    for ax, (i, j, lab) in zip(axes, ((0, 1, "x–y (top view)"), (0, 2, "x–z (side view)"))):
        sc = ax.scatter(p[:, i], p[:, j], c=s, s=14, cmap="viridis", vmin=0.0)
        ax.set_xlabel("xyz"[i] + " (mm)")
        ax.set_ylabel("xyz"[j] + " (mm)")
        ax.set_title(lab, fontsize=9, y=1.0)
        ax.set_aspect("equal", adjustable="datalim")
    w, h = fig.get_size_inches()
    cax = fig.add_axes([1.0 - 1.05 / w, 0.55 / h, 0.18 / w, 1.0 - 0.9 / h])  # 0.25 in right of the axes
    fig.colorbar(sc, cax=cax, label="predicted σ_pos (mm)")
    return _save(fig, folder, name)


def _accuracy_map_section(folder: Path, amap: dict) -> list[str]:
    """Predicted accuracy (kincal.calibration.uncertainty.accuracy_map) as a figure and a few numbers."""
    s = np.asarray(amap["sigma_pos_mm"], float)
    name = _later(_accuracy_map_figure, folder, "accuracy_map.png", amap, cost=1.2)
    return ["<h2>Predicted accuracy</h2>",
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


def _view_section(folder: Path, res, measurements, validation_poses) -> list[str]:
    """The interactive 3D view (:func:`kincal.report.view3d.view_section`): the calibrated arm, tracker, poses."""
    what = "the measured poses coloured by their position residual after calibration (mm), " if (
        measurements is not None or validation_poses is not None) else ""
    return view_section(folder, lambda: calibration_scene(res, measurements, validation_poses),
                        "the calibrated arm (a stick figure through the joint frames; a URDF robot's own link "
                        f"visuals too), the tracker and its line of sight, {what}the slider moving the arm through "
                        "the poses")


def _build_calibration(folder: Path, res, validation_meas, accuracy_map=None, measurements=None,
                       validation_poses=None) -> None:
    with _batch():  # the figures are drawn together at the end, in parallel where possible
        _build_calibration_page(folder, res, validation_meas, accuracy_map, measurements, validation_poses)


def _build_calibration_page(folder: Path, res, validation_meas, accuracy_map=None, measurements=None,
                            validation_poses=None) -> None:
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
    cards = [("method", res.method), ("robot", res.nominal_robot.name),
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

    body.extend(_view_section(folder, res, measurements,
                              validation_meas if validation_meas is not None else validation_poses))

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
    if len(res.fit.free):
        name = _later(_parameter_change_figure, folder, "parameter_changes.png", res, cost=1.8)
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
    body.append(_img(_later(_identifiability_figure, folder, "singular_values.png", res, cost=2.7),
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
    page = _page(f"kincal calibration report — {res.nominal_robot.name}, method {res.method}",
                 res.nominal_robot.description or "", body)
    (folder / "index.html").write_text(page, encoding="utf-8")


def build_calibration_report(res, folder, validation_meas=None, accuracy_map=None, measurements=None,
                             validation_poses=None) -> None:
    """Write the calibration report's files into an existing, empty ``folder``.

    For a caller that stages its outputs itself (e.g. in a folder of
    :class:`kincal.io.outputs.Outputs`); :func:`write_calibration_report` stages and publishes.

    Parameters
    ----------
    res : Calibration
        The result of :func:`kincal.calibration.calibrate.calibrate`.
    folder : str or path-like
        Existing, empty folder; receives ``index.html`` and the PNG figures.
    validation_meas : Measurements, optional
        Held-out poses to validate on (controller joint readings, rad / mm, as for ``calibrate``);
        overrides ``res.validation`` for the report.
    accuracy_map : dict, optional
        Predicted accuracy to show: :func:`kincal.calibration.uncertainty.accuracy_map`'s dict
        (``position_mm`` in the robot base frame, ``sigma_pos_mm``), plus ``label`` (which
        configurations) and optionally ``predicted_validation_mm`` / ``measured_validation_mm``.
    measurements, validation_poses : Measurements, optional
        The calibration poses and held-out poses as given to ``calibrate`` (controller joints, tracker
        frame), for the 3D view (``view3d.html``: each pose coloured by its residual after
        calibration); ``validation_meas``, when given, stands for ``validation_poses``. Without
        them the view shows the arm and the tracker only.
    """
    _build_calibration(Path(folder), res, validation_meas, accuracy_map, measurements, validation_poses)


def write_calibration_report(res, out_dir, validation_meas=None, measurements=None) -> Path:
    """Write an HTML report of a calibration into the folder ``out_dir``.

    Parameters
    ----------
    res : Calibration
        The result of :func:`kincal.calibration.calibrate.calibrate`.
    out_dir : str or path-like
        Folder to create (an earlier kincal report there is replaced, files the user added to it
        kept; any other non-empty folder is an error).
    validation_meas : Measurements, optional
        Held-out poses to validate on (controller joint readings, rad / mm, as for ``calibrate``);
        overrides ``res.validation`` for the report.
    measurements : Measurements, optional
        The calibration poses, for the 3D view (see :func:`build_calibration_report`).

    Returns
    -------
    Path
        ``out_dir/index.html``.

    Raises
    ------
    KincalInputError
        ``out_dir`` cannot be the report folder (a file, a non-empty folder kincal did not make,
        a folder holding an input, or not writable).
    """
    return _publish(out_dir, lambda folder: _build_calibration(folder, res, validation_meas,
                                                               measurements=measurements))
