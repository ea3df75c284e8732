"""Command-line interface: a thin shell over the Python API.

Every command reads degrees at the edge and works in rad / mm inside. Errors caused by the
user's input print one line (file, line, column, what to do) and exit with status 2.
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import click

from ..errors import KincalError, KincalInputError, StrictQualityError
from ..io.outputs import Outputs
from .term import Console, Table, escape

# numpy, rich and the command modules' own dependencies are imported where they are used, not
# here: `kincal --help` and a command's start-up would otherwise pay for all of them (see
# tests/test_startup.py and benchmarks/bench_startup.py). Output that is not a terminal is written
# without rich altogether (kincal.cli.term).

console = Console()
err_console = Console(stderr=True)


def _table(*columns, **kwargs) -> Table:
    return Table(*columns, **kwargs)


def _fail(msg: str) -> None:
    raise KincalInputError(msg)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _warn(msg: str) -> None:
    """One ``warning:`` line on stderr, never wrapped (rich would break long lines at the width)."""
    err_console.print(f"[yellow]warning:[/yellow] {escape(_one_line(msg))}", soft_wrap=True, highlight=False)


def _note(msg: str) -> None:
    err_console.print(f"note: {escape(_one_line(msg))}", soft_wrap=True, highlight=False)


def _say(text: str, markup: bool = True) -> None:
    """Print one of kincal's own messages on stdout, without rich's repr highlighting: kincal's
    numbers need no colouring, and the highlighter's dozen regular expressions, compiled on first
    use, cost a short command several milliseconds. ``markup=False`` for a line that carries a
    file name and no markup (a name like ``cal[x].json`` must print as it is)."""
    console.print(text, highlight=False, markup=markup)


def _load_robot(spec: str):
    from ..io.robot_spec import robot_from_spec

    return robot_from_spec(spec)


#: Commands that never touch numpy: the group does not load it (nor set its BLAS threads) for them.
_NO_NUMERICS = frozenset({"robots"})


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="kincal")
@click.option("--threads", metavar="N|auto", envvar="KINCAL_THREADS", default=None,
              help="BLAS/LAPACK threads of numpy (env KINCAL_THREADS). Default 1, the fastest for kincal's many small "
                   "products, unless OPENBLAS_NUM_THREADS or the like is set; 'auto': the library's own choice")
@click.pass_context
def cli(ctx, threads):
    """kincal — kinematic calibration of serial industrial robots."""
    # Runs before every command (not for `kincal --help`): numpy's floating-point warnings are
    # turned into Python warnings (printed as one-line `warning:`s by main) and its BLAS threads
    # are set, both for the command's duration only.
    from ..threads import blas_threads, library_threads_set, parse_threads

    if threads is None and library_threads_set():
        n = None  # the user chose with OPENBLAS_NUM_THREADS & co.
    else:
        from_env = ctx.get_parameter_source("threads") == click.core.ParameterSource.ENVIRONMENT
        n = parse_threads(threads, "KINCAL_THREADS" if from_env else "--threads")
    if ctx.invoked_subcommand in _NO_NUMERICS:  # (a bad --threads is still an error above)
        return
    ctx.with_resource(blas_threads(n))  # before numpy's first import: OpenBLAS then starts with n threads
    import numpy as np

    ctx.with_resource(np.errstate(divide="warn", over="warn", invalid="warn", under="ignore"))


@cli.command("robots")
def robots_cmd():
    """List the built-in robots."""
    from ..robots.builtin import summaries  # the files' top-level keys: no numpy, no models

    t = _table("name", "convention", "joints", "description")
    for r in summaries():
        t.add_row(r.name, r.convention, str(r.n_joints), r.description)
    console.print(t)


def _fmt_value(value: float, unit: str) -> tuple[str, str]:
    """A value for a human-facing table: angles in degrees, lengths in mm (one unit per quantity)."""
    import numpy as np

    v, unit = (np.rad2deg(value), "deg") if unit == "rad" else (value, unit)
    text = f"{v:.6f}"
    return (text[1:] if text.startswith("-") and float(text) == 0.0 else text), unit


def _model_table(model, title: str, undetermined: tuple[str, ...] = ()) -> Table:
    t = _table(title=title)
    for col in ("parameter", "value", "unit"):
        t.add_column(col, justify="right" if col == "value" else "left")
    for name, value, unit in model.table():
        if name in undetermined:
            t.add_row(name, "not determined", "")
        else:
            t.add_row(name, *_fmt_value(value, unit))
    return t


def _parameter_table(rows: list[dict], title: str) -> Table:
    """The identification's rows: one per error coordinate (the names ``calibrate --fix`` takes)."""
    import numpy as np

    t = _table(title=title)
    for col in ("coordinate", "value of", "nominal", "identified", "change", "std", "unit", "status"):
        t.add_column(col, justify="right" if col in ("nominal", "identified", "change", "std") else "left")
    for r in rows:
        unit = r["unit"]
        scale = np.rad2deg(1.0) if unit == "rad" else 1.0
        shown = "deg" if unit == "rad" else unit
        cells = [f"{r[k] * scale:.6f}" if r.get(k) is not None else "—" for k in ("nominal", "identified")]
        change = f"{r['change'] * scale:+.6f}" if r.get("change") is not None else "—"
        std = f"{r['std'] * scale:.2g}" if r.get("std") is not None else "—"
        if r["status"] == "undetermined":
            cells, change = ["not determined"] * 2, "—"
        t.add_row(r["name"], r.get("value_of", ""), *cells, change, std, shown, r["status"])
    return t


#: Robot-file parameters that position-only data leave undetermined (the target's orientation in the flange).
_TOOL_ORIENTATION = ("tool.roll", "tool.pitch", "tool.yaw")


@cli.command("show")
@click.argument("robot")
def show_cmd(robot):
    """Show ROBOT's parameter table in its own convention (built-in name, robot file or CAL.json)."""
    import numpy as np

    r, cal = _load_any_model(robot)
    undetermined = ()
    if cal is not None:
        r = cal.require_robot("show a robot table")
        console.print(f"calibration by method {cal.method} of {cal.nominal_robot.name} "
                      f"(nominal {cal.nominal_robot.model.convention}); table in the robot's base frame, "
                      "tool = flange_T_target (the measured target)")
        if cal.position_only:
            undetermined = _TOOL_ORIENTATION
            console.print("[yellow]position-only calibration:[/yellow] the target's orientation in the flange "
                          "(tool roll/pitch/yaw) is not determined by the data")
    console.print(f"[bold]{r.name}[/bold] — {escape(r.description)}")  # (free text of the robot file)
    console.print(f"convention: {r.model.convention}; joints: {', '.join(r.joint_names)}")
    lim = _table("joint", "type", "lower", "upper", "unit", title="joint limits")
    for i, nm in enumerate(r.joint_names):
        rev = r.model.joint_types[i] == "R"
        lo, hi = (np.rad2deg(r.limits[i]) if rev else r.limits[i])
        lim.add_row(nm, "revolute" if rev else "prismatic", f"{lo:.3f}", f"{hi:.3f}", "deg" if rev else "mm")
    console.print(lim)
    if not r.controller.is_identity:
        console.print(_controller_table(r))
    console.print(_model_table(r.model, f"{r.name} ({r.model.convention})", undetermined))
    if cal is not None:
        fr = _table("frame", "x", "y", "z", "roll", "pitch", "yaw", title="rig frames (mm, deg)")
        for name, f in cal.data["frames"].items():
            rpy = f["rpy_deg"]
            fr.add_row(name, *[f"{v:.6f}" for v in f["xyz_mm"]],
                       *([f"{v:.6f}" for v in rpy] if rpy is not None else ["not determined"] * 3))
        console.print(fr)
        ident = cal.identified_model.convention
        console.print(_parameter_table(cal.data["parameters"],
                                       f"identified error coordinates ({ident}; the names calibrate --fix takes)"))
    else:
        from ..kinematics.convert import convert

        names = convert(r.model, "zrm").error_names
        console.print(f"calibrate --fix names (the zrm identification of methods zrm-mdh and zrm; other methods: "
                      f"see CAL.json 'parameters'): {', '.join(names)}")
    if r.source:
        console.print(f"[dim]source: {escape(r.source.strip().splitlines()[0])} …[/dim]")


def _payload(text, cal, source) -> float | None:
    """``--payload`` (a mass with its unit) → kg; only a CAL.json with compliance takes one."""
    if text is None:
        return None
    from ..calibration.compliance import parse_mass

    kg = parse_mass(text)
    if cal is None:
        raise KincalInputError("--payload needs a CAL.json calibrated with --compliance", file=source, key="--payload",
                               hint="drop --payload")
    return kg


def _controller_table(robot) -> Table:
    """q_model = coupling · (sign · q_controller) + offset, one row per model joint."""
    import numpy as np

    jm = robot.controller
    t = _table("model joint", *[f"× {n}" for n in robot.joint_names], "offset", "unit",
              title="controller joints: q_model = C · q_controller + offset (limits apply to controller values)")
    for i, nm in enumerate(robot.joint_names):
        rev = robot.model.joint_types[i] == "R"
        t.add_row(nm, *[f"{c:g}" for c in jm.C[i]], f"{np.rad2deg(jm.offset[i]) if rev else jm.offset[i]:.6g}",
                  "deg" if rev else "mm")
    return t


def _check_limits(robot, q, rows, file):
    import numpy as np

    inside = robot.within_limits(q)
    if not inside.all():
        i, j = np.argwhere(~inside)[0]
        n_out = int((~inside.all(axis=1)).sum())
        _warn(f"{file}, line {rows[i]}, column q{j + 1}: {np.rad2deg(q[i, j]):.3f} deg is outside the joint "
              f"limits of {robot.name} ({n_out} row(s) outside limits)")


_ANGLE_UNIT = click.option("--angle-unit", type=click.Choice(["deg", "rad"]), default="deg", show_default=True,
                           help="unit of the revolute q columns (degree columns that look like radians are refused)")


def _replaced(out) -> str:
    """' (replaced)' when the command's single output replaced an existing file."""
    return " (replaced)" if any(was for _, was in out.published) else ""


def _read_joint_file(path, model, angle_unit):
    """Joint values of JOINTS.csv for `model` (count and types checked, radians detected): (q rad/mm, lines)."""
    from ..io.measurements import read_joints

    return read_joints(path, n_joints=model.n_joints, joint_types=model.joint_types, angle_unit=angle_unit)


def _write_pose_file(output, q, T, joint_types, position_only: bool, angle_unit: str = "deg", extra=None) -> str:
    """Write poses and describe the columns; without a determined orientation only q…, x, y, z are written.

    ``extra``: further named columns (e.g. the predicted σ of ``predict --uncertainty``)."""
    from ..io.measurements import Measurements, write_joints, write_measurements, write_poses

    if position_only:
        if extra:
            p = T[:, :3, 3]
            columns = write_joints(output, q, joint_types, extra={"x": p[:, 0], "y": p[:, 1], "z": p[:, 2], **extra},
                                   angle_unit=angle_unit)
        else:
            columns = write_measurements(output, Measurements(q=q, position=T[:, :3, 3], joint_types=joint_types),
                                         angle_unit=angle_unit)
        return (f"{columns}; position columns only: a position-only calibration does not determine the "
                "target's orientation")
    return write_poses(output, q, T, joint_types=joint_types, angle_unit=angle_unit, extra=extra)


@cli.command("fk")
@click.argument("robot")
@click.argument("joints", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="POSES.csv to write")
@click.option("--frame", type=click.Choice(["base", "tracker"]), default="base", show_default=True,
              help="frame of the poses: the robot's base, or (for a CAL.json) the tracker's")
@click.option("--payload", default=None, help="payload of the moment with its unit (e.g. 1.2kg), for a CAL.json with "
                                             "compliance (dynamics form); default the calibration's")
@_ANGLE_UNIT
def fk_cmd(robot, joints, output, frame, payload, angle_unit):
    """Forward kinematics: JOINTS.csv (q1..qN) → POSES.csv (q, x,y,z mm, qw,qx,qy,qz), world_T_tool.

    ROBOT is a built-in name, a robot file or a CAL.json (the calibrated arm, tool = the target).
    q1..qN are the controller's joint readings (ROBOT's controller map gives the model's joints).
    POSES.csv keeps the joint values in the --angle-unit of JOINTS.csv; docs/file-formats.md has the columns.
    """
    with Outputs(inputs=[robot, joints]) as out:
        dest = out.file(output, "-o")
        r, cal = _load_any_model(robot)
        if frame == "tracker" and cal is None:
            raise KincalInputError("--frame tracker needs a CAL.json (a robot file has no tracker frame)",
                                   file=robot, hint="pass the calibration, or use --frame base")
        payload_kg = _payload(payload, cal, robot)
        if cal is not None:
            if frame == "tracker":
                model = cal.measurement_model
            else:
                model = cal.require_robot("give poses in the base frame (use --frame tracker)").model
            if cal.joint_errors is not None or payload_kg is not None:
                model = cal.deflecting_model(payload_kg, frame)  # with the identified joint errors
            r = cal.robot or cal.nominal_robot
        else:
            model = r.model
        q, rows = _read_joint_file(joints, r.model, angle_unit)  # controller readings
        _check_limits(r, q, rows, joints)
        columns = _write_pose_file(dest, q, model.fk(r.to_model_joints(q)), model.joint_types,
                                   cal is not None and cal.position_only, angle_unit)
    if cal is None:
        where = (f"pose of the tool frame in {r.name}'s world frame (world_T_base · base_T_flange(q) · "
                 "flange_T_tool of the robot file)")
    elif frame == "tracker":
        where = (f"pose of the target in the tracker frame of {robot} "
                 "(tracker_T_base · base_T_flange(q) · flange_T_target)")
    else:
        where = f"pose of the target in the base frame of the calibrated {r.name} (base_T_flange(q) · flange_T_target)"
    console.print(f"wrote {len(q)} poses to {output}{_replaced(out)} — {columns}; {where}", highlight=False,
                  markup=False)


def _load_any_model(spec: str):
    """Resolve a robot argument: returns ``(robot, calibration)``.

    A CAL.json gives its calibrated robot (``None`` without a rigid base) and the
    :class:`~kincal.io.calfile.Calibration`; a built-in name or robot file gives ``(robot, None)``.
    """
    from ..io.calfile import calibration_if_file

    cal = calibration_if_file(spec)
    if cal is not None:
        return cal.robot, cal
    return _load_robot(spec), None


@cli.command("convert")
@click.argument("model_file")
@click.option("--to", "to", required=True,
              type=click.Choice(["hayati-mdh", "dh", "craig-mdh", "zrm", "poe"]), help="target convention")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="OUT.yaml (a robot file) or OUT.json (a CAL.json when converting one, else a JSON robot file)")
@click.option("--samples", default=5000, show_default=True, type=click.IntRange(1, 1_000_000),
              help="random configurations for the check")
def convert_cmd(model_file, to, output, samples):
    """Convert a robot file, built-in robot or CAL.json to another convention, exactly.

    For a CAL.json the output's extension decides the form: .json writes a converted CAL.json (every
    part consistent), .yaml/.yml a robot file of the calibrated arm in its base frame.
    """
    from ..io.calfile import save_converted_calibration
    from ..kinematics.convert import convert, fk_discrepancy
    from ..kinematics.transforms import is_rigid
    from ..robots import save_robot

    with Outputs(inputs=[model_file]) as outputs:
        dest = outputs.file(output, "-o")
        robot, cal = _load_any_model(model_file)
        ext = Path(output).suffix.lower()
        if ext not in (".json", ".yaml", ".yml"):
            raise KincalInputError(f"unknown output type {ext or '(no extension)'!r}", file=output,
                                   hint="use .yaml for a robot file or .json")
        # Conversion warnings (e.g. near-parallel axes in DH) reach the terminal through main.
        if cal is not None:
            cal.require_robot("be converted exactly to another convention")
            before = cal.robot.model
            out, (dp, dr) = save_converted_calibration(cal, to, dest, samples=samples)
            form = "converted CAL.json" if ext == ".json" else "robot file of the calibrated arm (base frame)"
        else:
            if not is_rigid(robot.model.base):
                raise KincalInputError("the model's base is not a rigid transform, so it has no exact "
                                       "equivalent in another convention", file=model_file)
            before = robot.model
            out = convert(robot.model, to, reference=None)
            dp, dr = fk_discrepancy(robot.model, out, n=samples, limits=robot.limits)
            save_robot(robot.with_model(out), dest)
            form = "robot file"
    console.print(_model_table(out, f"{before.convention} → {to}",
                               _TOOL_ORIENTATION if cal is not None and cal.position_only else ()))
    console.print(f"largest FK discrepancy over {samples} random configurations: "
                  f"{dp:.3e} mm, {dr:.3e} rad")
    console.print(f"wrote {output} ({form})", markup=False)


def _read_meas(path, robot, angle_unit):
    from ..io.measurements import read_measurements

    return read_measurements(path, n_joints=robot.n_joints, joint_types=robot.model.joint_types,
                             angle_unit=angle_unit)


_ERROR_MODEL = click.option("--error-model", type=click.Choice(["pose", "position", "paper12"]), default=None,
                            help="residuals (default: pose with orientation data, else position)")


@cli.command("analyze")
@click.argument("meas", type=click.Path(dir_okay=False))
@click.option("--robot", required=True, help="built-in name, robot file or CAL.json")
@click.option("--model", "convention", default="zrm", show_default=True,
              type=click.Choice(["zrm", "hayati-mdh", "dh", "craig-mdh", "poe"]))
@_ERROR_MODEL
@_ANGLE_UNIT
def analyze_cmd(meas, robot, convention, error_model, angle_unit):
    """Identifiability of MODEL's parameters from the poses in MEAS.csv (QR + SVD)."""
    from ..calibration.identify import analyze, fit_rig
    from ..kinematics.convert import convert

    r = _load_robot(robot)
    m = _read_meas(meas, r, angle_unit)
    _check_limits(r, m.q, m.rows, meas)
    m = r.model_measurements(m)  # controller readings → the model's joint variables
    em = error_model or ("pose" if m.full_pose else "position")
    _, model = fit_rig(convert(r.model, convention), m, error_model=em)
    a = analyze(model, m, error_model=em)
    console.print(f"[bold]{r.name}[/bold], {convention}, {m.n_poses} poses, {em} residuals ({a.n_rows} rows)")
    console.print(a.summary())
    console.print(f"redundant (fixed at nominal): {', '.join(a.redundant) or 'none'}")
    from ..calibration.quality import complete_count

    expected = complete_count(r.model.joint_types, em)
    console.print(f"complete-model count N = 4R + 2P + 6{' − 3' if em == 'position' else ''} = {expected}; "
                  f"found {a.rank}" + ("" if a.rank == expected else " [yellow](the model is not complete here, "
                                                                      "or the poses do not excite it)[/yellow]"))


def _print_stats(title, stats):
    t = _table(title=title)
    for c in ("", "x", "y", "z", "mean", "RMS", "max", "std"):
        t.add_column(c, justify="right")
    for key in ("before", "after"):
        s = stats[key]
        t.add_row(f"position {key} (mm)", *[f"{v:.4f}" for v in s["pos_mean_abs"]], f"{s['pos_mean']:.4f}",
                  f"{s['pos_rms']:.4f}", f"{s['pos_max']:.4f}", f"{s['pos_std']:.4f}")
        if "rot_mean" in s:
            t.add_row(f"orientation {key} (mrad)", *[f"{v * 1e3:.4f}" for v in s["rot_mean_abs"]],
                      f"{s['rot_mean'] * 1e3:.4f}", f"{s['rot_rms'] * 1e3:.4f}", f"{s['rot_max'] * 1e3:.4f}", "")
    console.print(t)


def _print_cv(cvr: dict) -> None:
    rot = "rot_mean" in cvr["total"]
    t = _table(title=f"{cvr['k']}-fold cross-validation by pose (held-out poses, after calibration)")
    for c in ("fold", "train", "test", "pos mean (mm)", "pos RMS (mm)", "pos max (mm)") + (
            ("rot mean (mrad)",) if rot else ()):
        t.add_column(c, justify="right")
    for f in cvr["folds"] + [dict(cvr["total"], fold="total", n_train="", n_test=cvr["total"]["n"])]:
        t.add_row(str(f["fold"]), str(f["n_train"]), str(f["n_test"]), f"{f['pos_mean']:.4f}", f"{f['pos_rms']:.4f}",
                  f"{f['pos_max']:.4f}", *((f"{f['rot_mean'] * 1e3:.4f}",) if rot else ()))
    console.print(t)


@cli.command("calibrate")
@click.argument("meas", type=click.Path(dir_okay=False))
@click.option("--robot", required=True, help="built-in name, robot file or CAL.json")
@click.option("--method", default="zrm-mdh", show_default=True,
              type=click.Choice(["zrm", "hayati-mdh", "zrm-mdh", "poe", "dh", "paper-zrm", "paper-mdh",
                                 "paper-zrm-mdh"]))
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False), help="CAL.json to write (required)")
@click.option("--validate", "val", type=click.Path(dir_okay=False), default=None, help="held-out VAL.csv")
@click.option("--loss", type=click.Choice(["linear", "huber", "soft_l1", "cauchy"]), default="linear",
              show_default=True, help="robust loss; outlier poses are reported by line")
@click.option("--fix", multiple=True, help="error coordinate to keep at nominal, as named in the parameter table "
                                           "of show / analyze / CAL.json (repeatable)")
@click.option("--report", type=click.Path(file_okay=False), default=None, help="write an HTML report here")
@click.option("--residuals", type=click.Path(dir_okay=False), default=None,
              help="write per-pose errors before/after (calibration and validation poses) to this CSV")
@click.option("--max-iter", default=100, show_default=True, type=click.IntRange(1, 10_000),
              help="Levenberg–Marquardt iteration limit")
@click.option("--strict", is_flag=True,
              help="treat every fit-quality warning as a failure: exit status 3 and no output written")
@click.option("--cv", type=int, default=None, help="K-fold cross-validation by pose (K ≥ 2), reported per fold "
                                                  "and in total")
@click.option("--compliance", is_flag=True, help="identify joint compliance under gravity with the geometry")
@click.option("--compliance-form", type=click.Choice(["auto", "dynamics", "lumped"]), default="auto",
              show_default=True, help="dynamics: masses from the robot file's dynamics section; lumped: unknown "
                                      "mass·lever products; auto: dynamics when the robot file has link masses")
@click.option("--payload", default=None, help="payload during the measurements, with its unit (e.g. 1.2kg, 800g)")
@click.option("--compliance-alpha", default=None, metavar="ALPHA|off",
              help="lumped form: family-wise significance level below which mass·lever products are dropped "
                   "(Bonferroni backward elimination; default 0.05); off keeps every one the QR keeps")
@click.option("--transmission", is_flag=True, help="identify each revolute joint's transmission error (first "
                                                   "harmonic: gear eccentricity) with the geometry")
@_ERROR_MODEL
@_ANGLE_UNIT
def calibrate_cmd(meas, robot, method, output, val, loss, fix, report, residuals, max_iter, strict, cv, compliance,
                  compliance_form, payload, compliance_alpha, transmission, error_model, angle_unit):
    """Identify ROBOT's geometry, base and tool frames from MEAS.csv.

    ROBOT may be an earlier CAL.json: the calibration then starts from that result (the rig frames
    are registered afresh from the data), e.g. to add poses.

    After the fit kincal checks its quality (residuals against the stated noise, geometry against
    the nominal arm, rank against the complete-model count, conversion loss, joint limits,
    outliers) and prints one 'warning: [code] ...' line per problem, naming the likely cause
    (length or angle unit, wrong --robot) where the data show it; CAL.json lists them too.
    With --cv K it also cross-validates: K fits, each scored on the poses it left out.

    Exit status: 0 success (possibly with warnings); 2 bad input, or a method whose conversion
    cannot represent this arm (the paper's CPA on arms it was not designed for); 3 with --strict
    when any fit-quality warning was raised — then no file is written.
    """
    if cv is not None and cv < 2:
        raise KincalInputError(f"--cv {cv}: needs K ≥ 2 folds", hint="use e.g. --cv 5")
    comp = None
    if compliance or payload is not None:
        from ..calibration.compliance import parse_mass

        if not compliance:
            raise KincalInputError("--payload is for --compliance", key="--payload", hint="add --compliance")
        comp = {"compliance": compliance_form, "payload_kg": None if payload is None else parse_mass(payload)}
    if compliance_alpha is not None:
        if not compliance:
            raise KincalInputError("--compliance-alpha is for --compliance", key="--compliance-alpha",
                                   hint="add --compliance (lumped form)")
        comp["compliance_alpha"] = _significance(compliance_alpha)
    if transmission:
        comp = (comp or {}) | {"transmission": True}
    if output is None:
        raise KincalInputError("missing option -o CAL.json", key="-o", hint="add -o CAL.json")
    with Outputs(inputs=[meas, val, robot]) as out:
        report_stage = out.folder(report, "--report") if report else None
        dest = out.file(output, "-o")
        res_dest = out.file(residuals, "--residuals") if residuals else None
        _calibrate(meas, robot, method, output, val, loss, fix, report, max_iter, strict, error_model, angle_unit,
                   dest, report_stage, residuals, res_dest, cv, comp)


def _significance(text: str) -> float | None:
    """``--compliance-alpha``: a level in (0, 1), or ``off`` (None: keep every coefficient)."""
    if text.strip().lower() == "off":
        return None
    from .values import number_list

    (alpha,) = number_list(text, 1, "--compliance-alpha", (1e9, ""), example="0.05")
    if not 0.0 < alpha < 1.0:
        raise KincalInputError(f"--compliance-alpha {text}: a significance level lies strictly between 0 and 1",
                               hint="e.g. --compliance-alpha 0.05, or off to keep every coefficient")
    return float(alpha)


def _calibrate(meas, robot, method, output, val, loss, fix, report, max_iter, strict, error_model, angle_unit, dest,
               report_stage, residuals, res_dest, cv=None, comp=None):
    from ..calibration.calibrate import calibrate, cross_validate
    from ..io.calfile import save_calibration

    r = _load_robot(robot)
    m = _read_meas(meas, r, angle_unit)
    v = _read_meas(val, r, angle_unit) if val else None
    opts = {"method": method, "error_model": error_model, "loss": loss, "fixed": set(fix), "max_iter": max_iter}
    # Cross-validation first: a K the data cannot take fails before the main fit.
    cvr = cross_validate(r, m, cv, **opts, **(comp or {})) if cv is not None else None
    res = calibrate(r, m, validation=v, input_file=meas, **opts, **(comp or {}))
    if cvr is not None:
        res.cross_validation = cvr
        if comp:  # the model-choice guard: the same folds without each joint-error term
            from ..calibration.calibrate import joint_error_cv_check

            for kind, off in (("compliance", {"compliance": None, "payload_kg": None, "compliance_alpha": None}),
                              ("transmission", {"transmission": False})):
                if comp.get(kind):
                    joint_error_cv_check(res, kind, cvr, cross_validate(r, m, cv, **opts, **(comp | off)))
    a = res.analysis
    _say(f"[bold]{r.name}[/bold] — method {method}, {m.n_poses} poses, {res.options['error_model']} residuals")
    _say(a.summary())
    _say(f"LM: {res.fit.message}; cost {res.fit.cost_initial:.4g} → {res.fit.cost:.4g}, "
                  f"σ0 = {res.fit.sigma0:.3f}")
    if comp and comp.get("compliance"):
        mc = res.options["model_choice"]
        _say(f"compliance ({mc['form']} form): {len(mc['compliance_kept'])} coordinates identified; "
                      f"BIC {mc['bic']:.1f} with, {mc['bic_rigid']:.1f} without (lower is better)")
        if res.elimination is not None and res.elimination.dropped:
            el = res.elimination
            _say(f"  {len(el.dropped)} of {len(el.candidates)} dropped as insignificant (|t| < "
                          f"{el.t_critical:.2f}, Bonferroni {el.alpha:.0%}): {', '.join(el.dropped_names)}")
    if comp and comp.get("transmission"):
        _print_transmission(res)
    corr = sorted(res.fit.high_correlations(), key=lambda c: -abs(c[2]))
    if corr:  # information, not a fault: the standard deviations account for it
        top = "; ".join(f"{a}~{b} {c:+.3f}" for a, b, c in corr[:4])
        _note(f"{len(corr)} parameter pairs correlate above 0.95 (strongest: {top}); all are listed in {output}")
    for w in res.warnings:
        _warn(str(w))
    if strict and res.warnings:  # raised inside the Outputs block: nothing is published
        raise StrictQualityError(f"--strict: {len(res.warnings)} fit-quality warning(s); {output} not written")
    if res.conversion_discrepancy:
        _say(f"conversion to {res.model.convention}: largest FK discrepancy "
                      f"{res.conversion_discrepancy[0]:.3e} mm, {res.conversion_discrepancy[1]:.3e} rad")
    _print_stats("calibration poses", res.fit_stats)
    if res.validation:
        _print_stats(f"validation poses ({val})", res.validation)
    if cvr is not None:
        _print_cv(cvr)
    if res.analysis.error_model == "position":
        _say("position-only data: the target's orientation in the flange is not determined "
             f"(marked so in {output})", markup=False)
    save_calibration(res, dest)
    _say(f"wrote {output}", markup=False)
    if res_dest is not None:
        from ..calibration.calibrate import residual_table
        from ..io.residuals import write_residuals

        write_residuals(res_dest, residual_table(res, m, v))
        _say(f"wrote per-pose residuals (robot base axes; mm, mrad) to {residuals}", markup=False)
    if report_stage is not None:
        from ..report import build_calibration_report

        build_calibration_report(res, report_stage, accuracy_map=_report_accuracy_map(res, r, m, v))
        _say(f"wrote report {report}/index.html", markup=False)


def _print_transmission(res) -> None:
    """The identified transmission harmonics: amplitude ± σ and phase per joint, dropped ones named."""
    from ..calibration.transmission import harmonic_table

    mc = res.options["transmission_choice"]
    t = _table("joint", "A (µrad)", "σ_A (µrad)", "phase (deg)", "status",
               title="transmission error Δq = A sin(q + φ) (first harmonic, model joint angle)")
    for r in harmonic_table(res.model, res.fit):
        sig = r["amplitude_std_urad"]
        t.add_row(f"{r['joint']}", f"{r['amplitude_urad']:.1f}", "" if sig is None else f"{sig:.1f}",
                  f"{r['phase_deg']:.1f}", r["status"])
    console.print(t)
    console.print(f"transmission: {mc['n_parameters']} harmonic coordinates identifiable; BIC {mc['bic']:.1f} with, "
                  f"{mc['bic_without']:.1f} without (lower is better)")


def _report_accuracy_map(res, robot, meas, val) -> dict | None:
    """Predicted accuracy at the measured configurations (calibration and validation poses), for the report."""
    import numpy as np

    from ..calibration.uncertainty import ParameterCovariance, accuracy_map, predicted_mean_error

    cov = ParameterCovariance.from_fit(res.fit)
    if cov is None:
        return None
    q = meas.q if val is None else np.concatenate([meas.q, val.q])
    amap = accuracy_map(cov, robot.to_model_joints(q), res.tracker_T_base)
    amap["label"] = "measured configurations (calibration" + (" and validation" if val is not None else "") + " poses)"
    if val is not None and res.validation:
        sp = val.sigma_p if val.sigma_p is not None else 0.02  # the weights' default σ_p
        amap["predicted_validation_mm"] = predicted_mean_error(cov, robot.to_model_joints(val.q), sp)
        amap["measured_validation_mm"] = res.validation["after"]["pos_mean"]
    return amap


@cli.command("predict")
@click.argument("cal", type=click.Path(dir_okay=False))
@click.argument("joints", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="POSES.csv to write")
@_ANGLE_UNIT
@click.option("--uncertainty", is_flag=True, help="add the predicted σ of each pose (sigma_pos_mm, sigma_x/y/z_mm in "
                                                  "tracker axes, sigma_rot_mrad): parameter uncertainty only")
@click.option("--payload", default=None, help="payload of the moment with its unit (e.g. 1.2kg), for a CAL.json with "
                                             "compliance (dynamics form); default the calibration's")
def predict_cmd(cal, joints, output, angle_unit, uncertainty, payload):
    """Predicted target pose in the measurement frame for each row of JOINTS.csv.

    POSES.csv (q, x,y,z mm, qw,qx,qy,qz: tracker_T_target) keeps the joint values in the --angle-unit of
    JOINTS.csv; --uncertainty appends the predicted standard deviations of each pose.
    """
    from ..io.calfile import load_calibration

    with Outputs(inputs=[cal, joints]) as out:
        dest = out.file(output, "-o")
        c = load_calibration(cal)
        model = c.deflecting_model(_payload(payload, c, cal))  # with the identified joint errors, if any
        # The joint columns are controller readings; the embedded robot holds the controller map.
        robot_ = c.robot or c.nominal_robot
        q, rows = _read_joint_file(joints, model, angle_unit)
        _check_limits(robot_, q, rows, joints)
        q_model = robot_.to_model_joints(q)
        extra = None
        if uncertainty:
            from ..calibration.uncertainty import from_calibration, predicted_sigma

            sig = predicted_sigma(from_calibration(c), q_model)
            extra = {k: sig[k] for k in ("sigma_pos_mm", "sigma_x_mm", "sigma_y_mm", "sigma_z_mm")
                     + (() if c.position_only else ("sigma_rot_mrad",))}
        columns = _write_pose_file(dest, q, model.fk(q_model), model.joint_types, c.position_only, angle_unit,
                                   extra=extra)
    console.print(f"wrote {len(q)} predicted poses to {output}{_replaced(out)} — {columns}; pose of the target "
                  f"in the tracker (measurement) frame of {cal} (tracker_T_base · base_T_flange(q) · flange_T_target)",
                  highlight=False, markup=False)


@cli.group("import")
def import_grp():
    """Turn what a rig exports into kincal's measurement CSV."""


@import_grp.command("tracker")
@click.argument("tracker_file", type=click.Path(dir_okay=False))
@click.argument("joints_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="MEAS.csv to write")
@click.option("--robot", default=None, help="check the joint count against this robot")
@_ANGLE_UNIT
def import_tracker_cmd(tracker_file, joints_file, output, robot, angle_unit):
    """A laser-tracker export (X/Y/Z [unit], U(95), Q0..Q3; CSV or XLSX) joined with a joint file."""
    from ..io.measurements import import_tracker_export, write_measurements

    with Outputs(inputs=[tracker_file, joints_file, robot]) as out:
        dest = out.file(output, "-o")
        r = _load_robot(robot) if robot else None
        result = import_tracker_export(tracker_file, joints_file, n_joints=r.n_joints if r else None,
                                       joint_types=r.model.joint_types if r else None, angle_unit=angle_unit)
        m = result.measurements
        columns = write_measurements(dest, m)
    for line in result.warnings():
        _warn(line)
    console.print(f"wrote {m.n_poses} {'full' if m.full_pose else 'position-only'} poses to {output}{_replaced(out)} "
                  f"(joined by {result.joined_by}) — {columns}; target positions in the tracker frame",
                  highlight=False, markup=False)


@import_grp.command("smr")
@click.argument("smr_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="MEAS.csv to write")
@click.option("--robot", default=None, help="check the joint count against this robot")
@_ANGLE_UNIT
def import_smr_cmd(smr_file, output, robot, angle_unit):
    """Three SMR positions per pose (p1x..p3z) turned into a target frame (origin p1, x → p2)."""
    from ..io.measurements import read_three_smr, write_measurements

    with Outputs(inputs=[smr_file, robot]) as out:
        dest = out.file(output, "-o")
        r = _load_robot(robot) if robot else None
        m = read_three_smr(smr_file, n_joints=r.n_joints if r else None,
                           joint_types=r.model.joint_types if r else None, angle_unit=angle_unit)
        columns = write_measurements(dest, m)
    console.print(f"wrote {m.n_poses} full poses to {output}{_replaced(out)} — {columns}; target frame "
                  "(origin p1, x → p2) in the tracker frame", highlight=False, markup=False)


def _parse_region(spec: str | None, boxes=None, option: str = "--region"):
    """``--region`` (or ``option``): ``cube:CX,CY,CZ,SIDE`` (mm, base frame) or a named box; the named
    boxes and the default are the paper's, or those of ``boxes``, an arm's
    :func:`kincal.sim.workspace.experiment_regions` (the paper's on the TX60)."""
    from ..sim.simulate import Region, paper_cube, paper_regions
    from .values import LENGTH_LIMIT_MM, number_list

    if boxes is not None and (spec is None or spec in boxes.regions):
        return boxes.cube if spec is None else boxes.regions[spec]
    if spec is None:
        return paper_cube()
    if spec in paper_regions():
        return paper_regions()[spec]
    kind, _, rest = spec.partition(":")
    if kind != "cube" or not rest:
        names = boxes.regions if boxes is not None else paper_regions()
        raise KincalInputError(f"{option} {spec!r}: expected cube:CX,CY,CZ,SIDE (mm) or one of {', '.join(names)}")
    cx, cy, cz, side = number_list(rest, 4, option, (LENGTH_LIMIT_MM, "mm"), example="cube:500,0,500,400")
    if side <= 0.0:
        raise KincalInputError(f"{option} {spec!r}: the side must be > 0 mm",
                               hint="give CX,CY,CZ,SIDE in mm, base frame")
    return Region(centre=(float(cx), float(cy), float(cz)), side=float(side))


#: Random joint configurations the pose sampler may draw for one simulate run (~300 000 a second).
_MAX_DRAWS = 100_000_000


def _check_compliance(robot) -> None:
    """--compliance needs the simulator's default stiffness and masses to fit the arm: one clear line if not."""
    from ..sim.simulate import Compliance

    try:
        Compliance.for_robot(robot)
    except ValueError as exc:
        raise KincalInputError(f"--compliance: {exc}",
                               hint="simulate this arm without --compliance, or its compliance through the Python "
                                    "API (kincal.sim.simulate.Compliance with stiffness= and link_masses_kg=)"
                               ) from None


def _sampler_budget(robot, region, n_poses: int) -> int:
    """Draws the sampler needs for ``n_poses`` in ``region``, from a pilot batch; fails before any work
    with a clear line when the region yields no or too few poses."""
    import numpy as np

    from ..sim.simulate import sample_poses

    pilot = 16384
    try:
        _, stats = sample_poses(robot, 1, np.random.default_rng(0), region=region, max_tries=pilot, batch=pilot,
                                return_stats=True)
    except ValueError:
        raise KincalInputError(f"--region: {region.describe()} yields no valid pose of {robot.name} in {pilot} "
                               "random configurations (out of reach, or only near singularities)",
                               hint="move the --region closer to the robot or enlarge it") from None
    rate = stats["accepted"] / stats["tries"]
    need = int(np.ceil(2.0 * n_poses / rate)) + pilot  # 2×: the pilot has no probe offset and is a sample
    if need > _MAX_DRAWS:
        most = int((_MAX_DRAWS - pilot) * rate / 2.0)
        raise KincalInputError(f"{n_poses} poses (--poses plus --validation) in {region.describe()}: only "
                               f"{100 * rate:.2g} % of random configurations of {robot.name} land there, so with "
                               f"the sampler's 2× safety margin about {need:.3g} random draws would be needed, more "
                               f"than the limit of {_MAX_DRAWS:.0e}",
                               hint=f"ask for at most {most} poses in all, or enlarge the region")
    return max(need, 1_000_000)


@cli.command("simulate")
@click.option("--robot", required=True, help="built-in name, robot file or CAL.json")
@click.option("--poses", type=click.IntRange(1, 10_000_000), help="number of poses (not with --iso9283)")
@click.option("--seed", default=1, show_default=True, type=click.IntRange(0, None), help="random seed (≥ 0)")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="MEAS.csv to write")
@click.option("--truth", type=click.Path(dir_okay=False), default=None, help="write the ground truth (JSON)")
@click.option("--region", default=None, help="cube:CX,CY,CZ,SIDE in mm (base frame), or centre/up/down/left/right;"
                                             " default the paper's 1000 mm cube at (550, 0, 550) on the TX60, "
                                             "the arm's own box on other arms (spanning a track)")
@click.option("--no-orientation", is_flag=True, help="position-only data (a single SMR)")
@click.option("--compliance", is_flag=True, help="add gravity-induced joint deflection")
@click.option("--transmission", is_flag=True, help="add joint transmission errors (gear eccentricity: 30–80 µrad first "
                                                   "harmonic per revolute joint, 5–10 µrad second harmonic)")
@click.option("--validation", type=click.IntRange(0, 10_000_000), default=0,
              help="also write this many held-out poses of the same arm to OUTPUT's '-val' sibling")
@click.option("--iso9283", is_flag=True, help="an ISO 9283 pose test run instead (pose_id, cycle columns) of the "
                                              "--region cube or the largest cube; same arm and rig as the seed's")
@click.option("--cycles", default=30, show_default=True, type=click.IntRange(2, 100_000), help="--iso9283 cycles")
def simulate_cmd(robot, poses, seed, output, truth, region, no_orientation, compliance, transmission, validation,
                 iso9283, cycles):
    """Simulate laser-tracker measurements of a perturbed ROBOT (the digital twin)."""
    if iso9283:
        if poses is not None or validation or compliance or transmission:
            _fail("--iso9283 takes --cycles, not --poses, --validation, --compliance or --transmission")
        from .iso9283 import simulate_run

        return simulate_run(robot, seed, output, truth, region, no_orientation, cycles)
    if poses is None:
        _fail("missing option --poses (the number of poses to simulate)")
    from ..fileio import atomic_write_text
    from ..io.measurements import write_measurements
    from ..sim.simulate import simulate_sets
    from ..sim.workspace import experiment_regions, twin_rig

    p = Path(output)
    vpath = p.with_name(p.stem + "-val" + p.suffix) if validation else None
    with Outputs(inputs=[robot]) as out:
        dest = out.file(output, "-o")
        vdest = out.file(vpath, "-o (its '-val' sibling for --validation)") if vpath else None
        tdest = out.file(truth, "--truth") if truth else None
        r = _load_robot(robot)
        if compliance:
            _check_compliance(r)
        boxes = experiment_regions(r)
        reg = _parse_region(region, boxes)
        sizes = [poses] + ([validation] if validation else [])
        budget = _sampler_budget(r, reg, sum(sizes))
        if transmission:
            from ..sim.simulate import Transmission

            transmission = Transmission.for_robot(r)
        try:
            sets, tr = simulate_sets(r, sizes, seed, region=reg, orientation=not no_orientation,
                                     compliance=compliance, transmission=transmission or None, max_tries=budget,
                                     rig=twin_rig(r, seed, boxes))
        except ValueError as exc:  # e.g. a region the arm cannot reach
            raise KincalInputError(str(exc).split(";")[0],
                                   hint="move the --region closer to the robot or enlarge it") from None
        columns = write_measurements(dest, sets[0])
        if vdest:
            write_measurements(vdest, sets[1])
        if tdest:
            atomic_write_text(tdest, json.dumps(tr.to_dict(), indent=2) + "\n")
    replaced = {str(f) for f, was in out.published if was}
    msg = (f"wrote {poses} simulated poses of {r.name} (seed {seed}, {reg.describe()}; tracker frame) "
           f"to {output}")
    if vpath:
        msg += f"; {validation} held-out poses to {vpath}" + (" (replaced)" if str(vpath.absolute()) in replaced
                                                               else "")
    if truth:
        msg += f"; truth to {truth}"
    console.print(msg + f" — {columns}; target poses in the tracker frame", highlight=False, markup=False)


@cli.command("demo")
@click.option("--seed", default=1, show_default=True, type=click.IntRange(0, None), help="random seed (≥ 0)")
@click.option("--trials", default=1, show_default=True, type=click.IntRange(1, 100_000),
              help="Monte Carlo over this many seeded twins (mean ± std)")
@click.option("--compliance", is_flag=True, help="also run with gravity compliance (non-geometric error)")
@click.option("--transmission", is_flag=True, help="also calibrate a twin with joint transmission errors, with and "
                                                   "without --transmission")
@click.option("--report", "report_dir", default="kincal-demo-report", show_default=True,
              type=click.Path(file_okay=False), help="report folder (HTML + PNG)")
@click.option("--workers", default=2, show_default=True, type=click.IntRange(1, 256), help="local processes")
@click.option("--scheduler", default=None, help="dask.distributed scheduler address, tcp://host:port")
@click.option("--robot", default="staubli-tx60", show_default=True,
              help="built-in name or robot file: the arm of the simulated experiment (the paper's is the TX60; "
                   "other arms get sampling boxes and a tracker placement from their own workspace)")
def demo_cmd(seed, trials, compliance, transmission, report_dir, workers, scheduler, robot):
    """The seed paper's experiment (§5) on a simulated Stäubli TX60 (or --robot) + laser tracker."""
    import time

    t0 = time.perf_counter()
    with Outputs(inputs=[robot]) as out:
        stage = out.folder(report_dir, "--report")
        r = _load_robot(robot)
        if compliance:
            _check_compliance(r)
        exp = _demo(seed, trials, compliance, workers, scheduler, r, transmission)
        from ..report import build_experiment_report

        build_experiment_report(exp, stage)
    console.print(f"report: {Path(report_dir) / 'index.html'} (whole demo {time.perf_counter() - t0:.1f} s)",
                  markup=False)


def _demo(seed, trials, compliance, workers, scheduler, robot, transmission=False) -> dict:
    from rich.console import Console as RichConsole
    from rich.progress import Progress

    from ..sim.experiment import run_experiment, summary_table

    with Progress(console=err_console.real, transient=True) as prog:
        task = prog.add_task("calibrating twins", total=trials * (2 if compliance else 1))
        done = [0]

        def tick(k, n):
            done[0] += 1
            prog.update(task, completed=done[0])

        exp = run_experiment(seed=seed, trials=trials, robot=robot, scheduler=scheduler, workers=workers,
                             progress=tick, iso9283=True)
        if compliance:
            exp_c = run_experiment(seed=seed, trials=trials, robot=robot, compliance=True, scheduler=scheduler,
                                   workers=workers, progress=tick)
            by = {m["key"]: m for m in exp_c["methods"]}
            geo = {m["key"]: m for m in exp["methods"]}["zrm-mdh"]["test"]["pos_mean"]
            exp["compliance"] = {"geometric_only": geo, "with_compliance": by["zrm-mdh"]["test"]["pos_mean"]}
    if transmission:
        from ..sim.experiment import transmission_study

        st = transmission_study(seed, robot)
        exp["transmission"] = {k: v for k, v in st.items() if k != "results"}
    wide = RichConsole(width=max(console.width, 132))
    wide.print(summary_table(exp, "position"))
    wide.print(summary_table(exp, "orientation"))
    for s in (exp.get("skipped") or {}).values():
        console.print(f"{s['label']}: not applicable to {robot.name} — {s['reason']}", highlight=False)
    if "noise_floor" in exp:
        console.print(f"noise floor (complete model fitted from the true parameters): "
                      f"{exp['noise_floor']['pos_mean']:.4f} mm")
    paper_cpa = exp["conversion"].get("paper-zrm-mdh")
    console.print(f"exact conversion loss (zrm-mdh): {exp['conversion'].get('zrm-mdh', float('nan')):.2e} mm"
                  + (f"; paper CPA + T0: {paper_cpa:.3f} mm" if paper_cpa is not None else "")
                  + " (largest FK difference)")
    if "compensation" in exp:
        c = exp["compensation"]
        what = " (positions: fewer than six joints)" if c.get("targets") == "position" else ""
        console.print(f"compensation ({c['method']}) on the true arm at the {c['n_targets']} test targets{what}: "
                      f"{c['before']:.4f} mm with the nominal joints → {c['after']:.4f} mm compensated "
                      f"({100 * c['ok_fraction']:.0f} % of targets ok)")
    if "compliance" in exp:
        c = exp["compliance"]
        console.print(f"with gravity compliance: {c['with_compliance']:.4f} mm vs {c['geometric_only']:.4f} mm "
                      f"geometric-only — {c['with_compliance'] - c['geometric_only']:.4f} mm is non-geometric")
    if "transmission" in exp:
        t = exp["transmission"]
        console.print(f"with transmission errors (seed {t['seed']}, validation poses): {t['geometric_only']:.4f} mm "
                      f"geometric-only → {t['with_transmission']:.4f} mm with --transmission (floor "
                      f"{t['floor']:.4f} mm: {100 * t['gap_closed']:.0f} % of the gap closed); on the twin without "
                      f"them --transmission changes the error by {100 * t['null_change']:+.1f} %")
    console.print(exp.get("winner_line", ""))
    iso = exp.get("iso9283")
    if iso:
        b, a = iso["before"]["summary"], iso["after"]["summary"]
        console.print(f"ISO 9283 (P1–P5 × {iso['cycles']} cycles of the twin): AP_p up to {b['AP_p_max_mm']:.4f} mm "
                      f"before, {a['AP_p_max_mm']:.4f} mm after calibration (compensated commands); RP_l up to "
                      f"{a['RP_l_max_mm']:.4f} mm", highlight=False)
    return exp


class Terminated(BaseException):
    """Raised in the main thread when the process gets SIGTERM, so it unwinds like Ctrl-C: every
    ``with Outputs`` block removes its staged files and worker pools are shut down."""


def _raise_terminated(signum, frame):
    raise Terminated()


_WARNINGS_PER_PLACE = 3


def _run_capturing_warnings(argv):
    """Run the command with every Python warning (numpy/scipy RuntimeWarnings included) printed
    once per distinct text as a one-line ``warning:``, never as raw warning output."""
    seen: set[tuple[type, str]] = set()
    per_place: dict[tuple[str, int], int] = {}

    def show(message, category, filename, lineno, file=None, line=None):
        text = _one_line(message)
        if (category, text) in seen:
            return
        seen.add((category, text))
        # The same place warning with ever-changing numbers (e.g. an rcond) would flood the terminal.
        n = per_place[filename, lineno] = per_place.get((filename, lineno), 0) + 1
        if n <= _WARNINGS_PER_PLACE:
            more = " (further warnings from the same place are not shown)" if n == _WARNINGS_PER_PLACE else ""
            _warn((text if issubclass(category, UserWarning) else f"{text} ({category.__name__})") + more)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        return cli.main(args=argv, prog_name="kincal", standalone_mode=False)


def main(argv=None) -> int:
    """Entry point: run the CLI and return its exit status.

    0 success; 1 a kincal error that is not the input's fault; 2 bad input or usage (one line, no
    traceback, nothing written); 3 the command ran but flagged its result (e.g. ``--strict``
    warnings, compensation rows that failed); 130 interrupted (Ctrl-C); 143 terminated (SIGTERM).
    """
    import signal
    import threading

    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if in_main else None
    try:
        rv = _run_capturing_warnings(argv)
    except KincalInputError as exc:
        print(f"kincal: error: {exc}", file=sys.stderr)
        return 2
    except StrictQualityError as exc:
        print(f"kincal: error: {exc}", file=sys.stderr)
        return 3
    except KincalError as exc:
        print(f"kincal: error: {exc}", file=sys.stderr)
        return 1
    except click.exceptions.Abort:
        err_console.print("aborted")
        return 130
    except Terminated:
        print("kincal: terminated (SIGTERM); nothing was written", file=sys.stderr)
        return 143
    except click.ClickException as exc:
        # One line like every other input error (click would print a usage block).
        ctx = getattr(exc, "ctx", None)
        hint = f" — see '{ctx.command_path} --help'" if ctx is not None else ""
        print(" ".join(f"kincal: error: {exc.format_message()}{hint}".split()), file=sys.stderr)
        return exc.exit_code if exc.exit_code else 2
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)
    return rv if isinstance(rv, int) else 0


def run() -> None:
    """The ``kincal`` program (console script and ``python -m kincal``): :func:`main` on the
    process's arguments, then the process ends with its status.

    It ends without CPython's interpreter teardown, which frees every object of every loaded module
    one by one — 30–50 ms after a short command with numpy loaded, a fifth of a 50-pose calibrate
    (``benchmarks/bench_startup.py``). What teardown would do that matters is done first: stdout
    and stderr are flushed and the ``atexit`` handlers run (logging, coverage, weak-reference
    finalizers); kincal's own files are complete by then (every output is closed and published
    inside its command). Where any of that cannot be ensured — a flush that fails (a closed pipe),
    a thread still running, no ``atexit._run_exitfuncs`` — it falls back to ``sys.exit``.
    """
    import atexit
    import os
    import threading

    status = main()
    # A failed flush (a closed pipe) goes to Python's own shutdown, which reports it as it always did.
    if not _flushed():
        sys.exit(status)
    run_exitfuncs = getattr(atexit, "_run_exitfuncs", None)
    if run_exitfuncs is None or threading.active_count() > 1:
        sys.exit(status)
    run_exitfuncs()
    if not _flushed():  # what the handlers printed
        sys.exit(status)
    os._exit(status)


def _flushed() -> bool:
    """Flush stdout and stderr; False if either fails."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        return False
    return True
