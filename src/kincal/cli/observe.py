"""``kincal calibrate`` from instruments' data files: one file of any instrument, or several mixed.

The command (:mod:`kincal.cli.calibrate`) comes here when a file is an instrument's
(:func:`kincal.io.observations.holds_observations`), when several files are given, or when an
instrument option is set; a single tracker file keeps the tracker pipeline. Each file becomes one
block (its instrument from its columns or ``--instrument``; a tracker file in a mix a tracker
block, its world the model's), and :func:`kincal.calibration.observe.calibrate_observations` fits them.
"""

from __future__ import annotations

from ..errors import KincalInputError
from .common import Table, console, quality_gate, say

__all__ = ["calibrate_files", "instrument_per_file", "instrument_context", "print_blocks", "print_validation",
           "read_blocks"]

#: The instrument name that reads a file as tracker measurements (``--instrument tracker``).
TRACKER = "tracker"


def instrument_per_file(paths, instruments) -> list:
    """``--instrument`` values per file: none (each from its columns), one for all, or one per file."""
    names = list(instruments or ())
    if not names:
        return [None] * len(paths)
    if len(names) == 1:
        return names * len(paths)
    if len(names) != len(paths):
        raise KincalInputError(f"{len(names)} --instrument values for {len(paths)} files", key="--instrument",
                               hint="give one --instrument per file, in file order, or one for all of them")
    return names


def instrument_context(camera, markers, bar_length) -> dict:
    """The settings a data file does not hold, from the command's --camera, --markers, --bar-length."""
    from ..io.camera import read_camera, read_markers

    out = {}
    if camera is not None:
        out["camera"] = read_camera(camera)
    if markers is not None:
        out["markers"] = read_markers(markers)
    if bar_length is not None:
        if not bar_length > 0:
            raise KincalInputError(f"--bar-length {bar_length:g}: a bar's length is positive (mm)",
                                   key="--bar-length", hint="e.g. --bar-length 150")
        out["bar_length_mm"] = float(bar_length)
    return out


_OPTION_OF = {"camera": "--camera", "markers": "--markers", "bar_length_mm": "--bar-length"}


def read_blocks(paths, robot, instruments, context: dict, error_model, angle_unit, held_out: bool = False) -> list:
    """One observation block per file (model joints), in file order (``held_out``: --validate files,
    which need not use every setting of the command)."""
    from ..calibration.identify import Weights, get_error_model
    from ..instruments import TrackerObservations
    from ..io.columns import robot_joint_names, simple_columns
    from ..io.measurements import measurements_from_table
    from ..io.observations import holds_observations, instrument_of, observations_from_table
    from ..io.table import read_table

    blocks = []
    for path, name in zip(paths, instrument_per_file(paths, instruments)):
        table = read_table(path)
        if name is None and not holds_observations(table) and "x" not in simple_columns(table):
            instrument_of(table)  # neither tracker measurements nor an instrument's: its error lists both
        if name == TRACKER or (name is None and not holds_observations(table)):
            m = robot.model_measurements(measurements_from_table(table, robot.n_joints, robot.model.joint_types,
                                                                 angle_unit, robot_joint_names(robot)))
            em = error_model or ("pose" if m.full_pose else "position")
            w = Weights.from_measurements(m)
            try:
                blocks.append(TrackerObservations(m, w.sigma_p, w.sigma_r, get_error_model(em)))
            except ValueError as exc:
                raise KincalInputError(str(exc), file=path, hint="use --error-model position") from None
        else:
            blocks.append(observations_from_table(table, robot, name, angle_unit, **context))
    used = {k for b in blocks for k in type(b).context_keys}
    for key in () if held_out else context:
        if key not in used:
            raise KincalInputError(f"{_OPTION_OF[key]} is given but no file is of an instrument that takes it",
                                   key=_OPTION_OF[key], hint=f"remove {_OPTION_OF[key]}, or check --instrument")
    return blocks


def _fmt(v: float) -> str:
    return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.6g}"


def print_blocks(res) -> None:
    """The per-instrument table and each one's identified unknowns (a calibration made or read back)."""
    t = Table("instrument", "file", "observations", "rows", "unit", "RMS before", "RMS after", "σ0",
              title="what each instrument contributed (residuals: measured − predicted; before: the nominal arm, "
                    "each instrument's own unknowns fitted)")
    for c in res.instruments:
        for j, u in enumerate(c["units"]):
            scale, shown = (1e3, "mrad") if u == "rad" else (1.0, u)
            first = j == 0
            t.add_row(c["instrument"] if first else "", str(c["file"] or "") if first else "",
                      str(c["observations"]) if first else "", str(c["rows"]) if first else "", shown,
                      _fmt(c["rms_before"][u] * scale), _fmt(c["rms_after"][u] * scale),
                      f"{c['sigma0']:.3f}" if first else "")
    console.print(t)
    for c in res.instruments:
        nu = c["nuisance"]
        if not nu["names"]:
            continue
        cells = [f"{n} = {v:.4f}" + (f" ± {s:.2g}" if s is not None else "") + f" {u}"
                 for n, v, s, u in zip(nu["names"], nu["values"], nu["std"], nu["units"])]
        shown = "; ".join(cells[:9]) + (f"; … ({len(cells)} in all, in the CAL.json)" if len(cells) > 9 else "")
        say(f"{c['instrument']} unknowns: {shown}", markup=False)


def calibrate_files(paths, robot, *, instruments, camera, markers, bar_length, method, output, loss, fix, max_iter,
                    strict, accept_bad_fit, error_model, angle_unit, dest, validate=(), report=None,
                    report_stage=None, residuals=None, res_dest=None, level="geometric", free=(), comp=None) -> list:
    """Fit ``robot`` (loaded) to the files ``paths`` and write CAL.json to ``dest``, scored on the
    held-out files ``validate``, with the per-row residuals to ``res_dest`` and the report to
    ``report_stage``; returns the ``(path, "wrote …")`` lines, as :func:`kincal.cli.calibrate._calibrate` does.
    ``level``, ``free`` and ``comp`` (the joint-error keywords) are :func:`calibrate_observations`'s."""
    from ..calibration.observe import calibrate_observations
    from ..io.calfile import save_calibration

    context = instrument_context(camera, markers, bar_length)
    blocks = read_blocks(paths, robot, instruments, context, error_model, angle_unit)
    one = list(instruments) if len(instruments or ()) == 1 else None  # one --instrument names them all
    held = read_blocks(validate, robot, one, context, error_model, angle_unit, held_out=True) if validate else []
    res = calibrate_observations(robot, blocks, method=method, fixed=set(fix), loss=loss, max_iter=max_iter,
                                 sources=[str(p) for p in paths], validation=held,
                                 validation_sources=[str(v) for v in validate], level=level,
                                 free=set(free or ()), **(comp or {}))
    files = ", ".join(f"{p} ({b.n} {b.instrument})" for p, b in zip(paths, blocks))
    say(f"[bold]{robot.name}[/bold] — method {method}, {len(blocks)} file(s):")
    say(f"  {files}", markup=False)
    say(res.options["stack"]["summary"], markup=False)
    say(f"redundant (not determined by these instruments and poses): {', '.join(res.analysis.redundant) or 'none'}",
        markup=False)
    say(f"LM: {res.fit.message}; cost {res.fit.cost_initial:.4g} → {res.fit.cost:.4g}, σ0 = {res.fit.sigma0:.3f}")
    print_blocks(res)
    print_validation(res)
    quality_gate(res.warnings, output, strict, accept_bad_fit)
    if res.conversion_discrepancy:
        say(f"conversion to {res.model.convention}: largest FK discrepancy "
            f"{res.conversion_discrepancy[0]:.3e} mm, {res.conversion_discrepancy[1]:.3e} rad")
    if not res.base_determined:
        say("these instruments do not determine the robot's base frame: the calibration's world is the robot's "
            f"own base frame (tracker_T_base = identity), base coordinates marked undetermined in {output}; "
            "the arm's own geometry is determined", markup=False)
    if res.position_only:
        say("no instrument sees the observed frame's orientation: the tool's orientation in the flange is not "
            f"determined (marked so in {output})", markup=False)
    save_calibration(res, dest)
    wrote = [(output, f"wrote {output}")]
    if res_dest is not None:
        from ..calibration.observe import residual_rows_table
        from ..io.residuals import write_residuals

        write_residuals(res_dest, residual_rows_table(res, blocks, held, [str(p) for p in paths],
                                                      [str(v) for v in validate]))
        wrote.append((residuals, f"wrote per-row residuals (measured − predicted, each row's unit) to {residuals}"))
    if report_stage is not None:
        from ..report import build_instrument_report

        build_instrument_report(res, report_stage, blocks, held)
        wrote.append((report, f"wrote report {report}/index.html"))
    return wrote


def print_validation(res) -> None:
    """The held-out instrument files' scores (a calibration made or read back)."""
    if not res.instrument_validation:
        return
    t = Table("instrument", "file", "observations", "unit", "error before", "error after", "σ0",
              title="held-out observations (RMS over observations of each one's error: a distance, a tip to its "
                    "point, a reprojection; the calibration's own unknowns)")
    for v in res.instrument_validation:
        for j, u in enumerate(v["units"]):
            scale, shown = (1e3, "mrad") if u == "rad" else (1.0, u)
            first = j == 0
            t.add_row(v["instrument"] if first else "", str(v["file"] or "") if first else "",
                      str(v["observations"]) if first else "", shown, _fmt(v["error_before"][u] * scale),
                      _fmt(v["error_after"][u] * scale), f"{v['sigma0']:.3f}" if first else "")
    console.print(t)
