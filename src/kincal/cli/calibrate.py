"""``kincal analyze`` (identifiability), ``kincal calibrate`` and ``kincal predict``."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import KincalInputError
from ..io.outputs import Outputs
from .app import cli
from .common import (
    ANGLE_UNIT,
    CONVENTION,
    XACRO_ARG,
    LibraryChoice,
    Table,
    check_limits,
    console,
    load_robot,
    note,
    parse_payload,
    quality_gate,
    read_joint_file,
    replaced,
    say,
    warn,
    write_pose_file,
)

__all__ = ["analyze_cmd", "calibrate_cmd", "predict_cmd"]


def _read_meas(path, robot, angle_unit):
    from ..io.columns import robot_joint_names
    from ..io.measurements import read_measurements

    return read_measurements(path, n_joints=robot.n_joints, joint_types=robot.model.joint_types,
                             angle_unit=angle_unit, joint_names=robot_joint_names(robot))


def _error_models():
    from ..calibration.identify import ERROR_MODELS

    return ERROR_MODELS


def _methods():
    from ..calibration.calibrate import METHODS

    return METHODS


def _levels():
    from ..calibration.levels import level_choices

    return level_choices()


def _thermal():
    from ..calibration.prior import THERMAL

    return THERMAL


def _drift_sources():
    from ..calibration.recalibration import DRIFT_SOURCES

    return DRIFT_SOURCES


def _compliance_forms():
    from ..calibration.compliance import FORMS

    return ("auto", *FORMS)


_ERROR_MODEL = click.option("--error-model", type=LibraryChoice(_error_models), default=None,
                            help="residuals (default: pose with orientation data, else position)")


def _instruments():
    """Every registered instrument: those with a data file of their own, and ``tracker`` (the file
    read as tracker measurements)."""
    from ..instruments import INSTRUMENTS

    return [name for name, _ in INSTRUMENTS.items()]


@cli.command("analyze")
@click.argument("meas", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--robot", required=True, help="built-in name, robot file or CAL.json")
@click.option("--model", "convention", default="zrm", show_default=True,
              type=CONVENTION)
@_ERROR_MODEL
@click.option("--instrument", type=LibraryChoice(_instruments), default=None,
              help="the instrument of the data file (default: from its columns; tracker: tracker measurements)")
@click.option("--camera", type=click.Path(dir_okay=False), default=None,
              help="CAMERA.yaml (intrinsics, mounting), for a camera file")
@click.option("--markers", type=click.Path(dir_okay=False), default=None,
              help="MARKERS.csv (id, x, y, z mm), for a camera file")
@click.option("--frame-of", "frame_of", multiple=True, metavar="FILE=LINK",
              help="a kinematic tree (--robot ROBOT.urdf): the URDF link FILE observes (repeatable; or a 'frame' "
                   "column per row): the tree's rank against its complete-model count (docs/trees.md)")
@click.option("--rig-of", "rig_of", multiple=True, metavar="FILE=NAME",
              help="a kinematic tree: FILE's tracker measurements are in the rig (tracker frame) NAME, 6 unknowns of "
                   "its own (repeatable)")
@ANGLE_UNIT
@XACRO_ARG
def analyze_cmd(meas, robot, convention, error_model, instrument, camera, markers, frame_of, rig_of, angle_unit):
    """Identifiability of MODEL's parameters from the poses in MEAS.csv (QR + SVD): tracker
    measurements, or any instrument's data file (docs/instruments.md). Several files, each naming
    the URDF link it observes (--frame-of), are analyzed as one kinematic tree."""
    from .tree import analyze_tree_cmd, frame_files

    if frame_files(robot, meas, frame_of) or rig_of:
        others = {"--model": convention != "zrm", "--instrument": instrument, "--camera": camera, "--markers": markers}
        given = [k for k, v in others.items() if v]
        if given:
            raise KincalInputError(f"{given[0]} is not available for a tree (--frame-of) yet", key=given[0],
                                   hint=f"drop {given[0]} (a tree is analyzed as POE chains)")
        analyze_tree_cmd(meas, robot, frame_of, error_model, angle_unit, rig_of)
        return
    if len(meas) > 1:
        raise KincalInputError(f"{len(meas)} data files: analyze takes one, or several of a kinematic tree",
                               hint="give one file, or --robot ROBOT.urdf with --frame-of FILE=LINK for each")
    (meas,) = meas
    from ..calibration.calibrate import starting_model
    from ..calibration.identify import analyze, fit_rig
    from ..io.columns import robot_joint_names
    from ..io.measurements import measurements_from_table
    from ..io.observations import holds_observations
    from ..io.table import read_table

    r = load_robot(robot)
    table = read_table(meas)  # read once: it is tracker measurements or an instrument's data
    if instrument == "tracker":  # the file read as tracker measurements, as without --instrument
        instrument = None
    elif holds_observations(table, instrument):
        from .observe import instrument_context

        _analyze_observations(table, r, starting_model(r.model, convention), convention, instrument, angle_unit,
                              instrument_context(camera, markers, None))
        return
    m = measurements_from_table(table, r.n_joints, r.model.joint_types, angle_unit, robot_joint_names(r))
    check_limits(r, m.q, m.rows, meas)
    m = r.model_measurements(m)  # controller readings → the model's joint variables
    em = error_model or ("pose" if m.full_pose else "position")
    _, model = fit_rig(starting_model(r.model, convention), m, error_model=em)  # as calibrate starts
    a = analyze(model, m, error_model=em)
    console.print(f"[bold]{r.name}[/bold], {convention}, {m.n_poses} poses, {em} residuals ({a.n_rows} rows)")
    console.print(a.summary())
    console.print(f"redundant (fixed at nominal): {', '.join(a.redundant) or 'none'}")
    from ..calibration.quality import complete_count

    expected = complete_count(r.model.joint_types, em)
    console.print(f"complete-model count N = 4R + 2P + 6{' − 3' if em == 'position' else ''} = {expected}; "
                  f"found {a.rank}" + ("" if a.rank == expected else " [yellow](the model is not complete here, "
                                                                      "or the poses do not excite it)[/yellow]"))


def _analyze_observations(table, robot, model, convention, instrument, angle_unit, context=None) -> None:
    """``kincal analyze`` of an instrument's data file (its table): the stacked QR of the model's
    coordinates and the instrument's own unknowns (the observed point is the robot's tool point)."""
    from ..calibration.stack import analyze_stack
    from ..io.observations import observations_from_table

    obs = observations_from_table(table, robot, instrument, angle_unit, **(context or {}))
    try:
        a = analyze_stack(model, [obs])
    except ValueError as exc:  # the data cannot place the instrument's own unknowns (too few, collinear contacts)
        raise KincalInputError(str(exc), file=table.file, hint=f"check the {obs.instrument} rows") from None
    own = [n for n in a.names if n not in model.error_names]
    say(f"[bold]{robot.name}[/bold], {convention}, {obs.n} {obs.instrument} observations ({a.n_rows} rows)")
    say(a.summary())
    say(f"the instrument's own unknowns: {len(own)} ({', '.join(own[:6])}{', …' if len(own) > 6 else ''})",
        markup=False)
    say(f"redundant (not determined by this instrument and these poses): {', '.join(a.redundant) or 'none'}",
        markup=False)


def _print_stats(title, stats):
    t = Table(title=title)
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
    t = Table(title=f"{cvr['k']}-fold cross-validation by pose (held-out poses, after calibration)")
    for c in ("fold", "train", "test", "pos mean (mm)", "pos RMS (mm)", "pos max (mm)") + (
            ("rot mean (mrad)",) if rot else ()):
        t.add_column(c, justify="right")
    for f in cvr["folds"] + [dict(cvr["total"], fold="total", n_train="", n_test=cvr["total"]["n"])]:
        t.add_row(str(f["fold"]), str(f["n_train"]), str(f["n_test"]), f"{f['pos_mean']:.4f}", f"{f['pos_rms']:.4f}",
                  f"{f['pos_max']:.4f}", *((f"{f['rot_mean'] * 1e3:.4f}",) if rot else ()))
    console.print(t)


@cli.command("calibrate")
@click.argument("meas", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--robot", default=None, help="built-in name, robot file or CAL.json (required unless --prior CAL.json)")
@click.option("--instrument", "instruments", multiple=True, type=LibraryChoice(_instruments),
              help="the instrument of each file (repeatable, in file order, or one for all; default: from its "
                   "columns; 'tracker' reads tracker measurements)")
@click.option("--camera", type=click.Path(dir_okay=False), default=None,
              help="CAMERA.yaml: intrinsics and mounting, for camera files (u_px, v_px, marker)")
@click.option("--markers", type=click.Path(dir_okay=False), default=None,
              help="MARKERS.csv: id, x, y, z (mm, board frame), for camera files")
@click.option("--bar-length", type=float, default=None, metavar="MM",
              help="a fixed ballbar's nominal length (mm): pivot-distance rows outside its travel are refused")
@click.option("--method", default="zrm-mdh", show_default=True,
              type=LibraryChoice(_methods))
@click.option("--frame-of", "frame_of", multiple=True, metavar="FILE=LINK",
              help="a kinematic tree (--robot ROBOT.urdf): the URDF link FILE observes (repeatable; or a 'frame' "
                   "column per row). One fit over every file, shared links identified once (docs/trees.md)")
@click.option("--sensor-frame", "sensor_frame", multiple=True, metavar="FILE=LINK",
              help="a kinematic tree: FILE's poses (x, y, z[, qw..qz]) are of its --frame-of link measured in LINK's "
                   "frame, a sensor on the robot (a head camera seeing the hand; repeatable; docs/trees.md)")
@click.option("--rig-of", "rig_of", multiple=True, metavar="FILE=NAME",
              help="a kinematic tree: FILE's tracker measurements are in the rig (tracker frame) NAME, its own "
                   "tracker_T_base (the tracker moved between runs; repeatable; files of one NAME share it; default: "
                   "one rig for all, the first file's the tree's; docs/trees.md)")
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False), help="CAL.json to write (required)")
@click.option("--validate", "val", type=click.Path(dir_okay=False), multiple=True,
              help="held-out VAL.csv (repeatable: each set is reported on its own)")
# (kincal.calibration.identify has no public list of its losses yet: its _ROBUST keys.)
@click.option("--loss", type=click.Choice(["linear", "huber", "soft_l1", "cauchy"]), default="linear",
              show_default=True, help="robust loss; outlier poses are reported by line")
@click.option("--level", type=LibraryChoice(_levels), default="geometric", show_default=True,
              help="what to identify: registration (the rig frames only: tracker_T_base, flange_T_target), "
                   "joint-offsets (+ the joint zeros: mastering), geometric (the complete model), auto (the simplest "
                   "of the levels, the complete model reduced by a corrected significance test or shrunk toward the "
                   "nominal, within a standard error of the best 5-fold posture-cluster cross-validation error)")
@click.option("--prior", default=None, metavar="OLD.json|tolerances",
              help="a MAP fit: OLD.json (an earlier calibration: start from its arm, its covariance plus the drift "
                   "allowance as prior; --robot may then be left out) or 'tolerances' (the robot file's)")
@click.option("--drift-mm", type=float, default=None, metavar="MM",
              help="with --prior OLD.json: σ of each link's length change since (default 0.1 mm)")
@click.option("--drift-mrad", type=float, default=None, metavar="MRAD",
              help="with --prior OLD.json: σ of each joint zero's change since (default 1 mrad)")
@click.option("--drift-thermal", type=LibraryChoice(_thermal), default=None,
              help="with --prior OLD.json: link lengths change each on its own (per-link, the default), all by "
                   "one strain (uniform: one temperature; --drift-mm is then the longest link's σ), or both; "
                   "with --drift-sources all")
@click.option("--drift-sources", type=LibraryChoice(_drift_sources), default=None,
              help="with --prior OLD.json: the drift allowance only along the changes the new poses show, as "
                   "`kincal check` names them (auto, the default), or along every joint zero and link (all)")
@click.option("--fix", multiple=True, help="error coordinate to keep at nominal, as named in the parameter table "
                                           "of show / analyze / CAL.json (repeatable; on top of --level)")
@click.option("--free", "free", multiple=True, help="error coordinate to identify although --level keeps it at "
                                                    "nominal (repeatable)")
@click.option("--report", type=click.Path(file_okay=False), default=None, help="write an HTML report here")
@click.option("--residuals", type=click.Path(dir_okay=False), default=None,
              help="write per-pose errors before/after (calibration and validation poses) to this CSV")
@click.option("--max-iter", default=100, show_default=True, type=click.IntRange(1, 10_000),
              help="Levenberg–Marquardt iteration limit")
@click.option("--strict", is_flag=True,
              help="treat every fit-quality warning as a failure: exit status 3 and no output written")
@click.option("--accept-bad-fit", is_flag=True,
              help="write CAL.json (exit status 0, with the warnings) even for a fit kincal does not trust: "
                   "data in another length or angle unit, of another robot, or that the calibrated arm "
                   "misses by more than a real arm's errors")
@click.option("--cv", type=int, default=None, help="K-fold cross-validation by pose (K ≥ 2), reported per fold "
                                                  "and in total")
@click.option("--compliance", is_flag=True, help="identify joint compliance under gravity with the geometry")
@click.option("--compliance-form", type=LibraryChoice(_compliance_forms), default="auto",
              show_default=True, help="dynamics: masses from the robot file's dynamics section; lumped: unknown "
                                      "mass·lever products; auto: dynamics when the robot file has link masses")
@click.option("--payload", default=None, help="payload during the measurements, with its unit (e.g. 1.2kg, 800g)")
@click.option("--compliance-alpha", default=None, metavar="ALPHA|off",
              help="lumped form: family-wise significance level below which mass·lever products are dropped "
                   "(Bonferroni backward elimination; default 0.05); off keeps every one the QR keeps")
@click.option("--transmission", is_flag=True, help="identify each revolute joint's transmission error (first "
                                                   "harmonic: gear eccentricity) with the geometry")
@click.option("--world-points", default=None, type=click.Path(dir_okay=False), metavar="REF.csv",
              help="nominal world coordinates of >= 3 reference nests (id, x, y, z mm[, sigma]): registers the "
                   "calibration to the cell's world frame (world_T_tracker, docs/world-frame.md)")
@click.option("--nests", default=None, type=click.Path(dir_okay=False), metavar="NESTS.csv",
              help="with --world-points: the nests measured in the tracker frame (import tracker writes them); "
                   "default MEAS.nests.csv beside MEAS.csv")
@_ERROR_MODEL
@ANGLE_UNIT
@XACRO_ARG
def calibrate_cmd(meas, robot, instruments, camera, markers, bar_length, method, frame_of, sensor_frame, rig_of, output,
                  val,
                  loss, level,
                  prior, drift_mm, drift_mrad, drift_thermal, drift_sources, fix, free, report, residuals, max_iter,
                  strict, accept_bad_fit, cv, compliance, compliance_form, payload, compliance_alpha, transmission,
                  world_points, nests, error_model, angle_unit):
    """Identify ROBOT's geometry, base and tool frames from MEAS.csv [MORE.csv ...].

    MEAS.csv is tracker measurements or any instrument's data file (docs/instruments.md): the
    instrument is read from its columns, or named with --instrument (one per file, or one for all).
    Several files are fitted together, each weighed by its σ; all observe the same point or frame
    on the flange. Instruments that do not see the base frame (distances, contacts, a camera) give
    a calibration in the robot's own base frame, its base marked undetermined.

    ROBOT may be an earlier CAL.json: the calibration then starts from that result (the rig frames
    are registered afresh from the data), e.g. to add poses. --prior OLD.json also takes its
    covariance as prior, widened by a drift allowance (--drift-mm per link length, --drift-mrad
    per joint zero): a re-calibration from a few new poses (docs/method.md, "Priors").

    After the fit kincal checks its quality (residuals against the stated noise, geometry against
    the nominal arm, rank against the complete-model count, conversion loss, joint limits,
    outliers) and prints one 'warning: [code] ...' line per problem, naming the likely cause
    (length or angle unit, wrong --robot) where the data show it; CAL.json lists them too.
    With --cv K it also cross-validates: K fits, each scored on the poses it left out.

    A fit kincal does not trust — a warning that names a wrong input (length-unit, angle-unit,
    wrong-robot) or a calibrated arm that still misses the data by more than a real arm's errors
    (misfit) — writes nothing and exits with status 3; --accept-bad-fit writes it anyway.

    Exit status: 0 success (possibly with warnings); 2 bad input, or a method whose conversion
    cannot represent this arm (the paper's CPA on arms it was not designed for); 3 a fit kincal
    does not trust (without --accept-bad-fit), or with --strict when any fit-quality warning was
    raised — then no file is written.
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
    robot, prior_spec = _prior_robot(robot, prior, drift_mm, drift_mrad, drift_thermal, drift_sources)
    from .tree import frame_files

    if frame_files(robot, meas, frame_of) or sensor_frame or rig_of:
        _tree(meas, robot, frame_of, output, val, method,
              dict(loss=loss, fix=fix, max_iter=max_iter, error_model=error_model, angle_unit=angle_unit, level=level,
                   free=free, sensor_frame=sensor_frame, rig_of=rig_of, report=report, residuals=residuals,
                   strict=strict,
                   accept_bad_fit=accept_bad_fit),
              {"--instrument": instruments, "--camera": camera, "--markers": markers, "--bar-length": bar_length,
               "--prior": prior, "--cv": cv, "--compliance": compliance, "--transmission": transmission,
               "--world-points": world_points})
        return
    files = dict(instruments=instruments, camera=camera, markers=markers, bar_length=bar_length)
    tracker_only = {"--cv": cv, "--prior": prior, "--level auto": level == "auto", "--world-points": world_points}
    if nests is not None and world_points is None:
        raise KincalInputError("--nests is for --world-points", key="--nests", hint="add --world-points REF.csv")
    if len(meas) > 1 or instruments or camera or markers or bar_length is not None:
        _tracker_only(tracker_only)
    world = None
    if world_points is not None:
        from ..io.world import nests_path_for

        world = (world_points, nests if nests is not None else str(nests_path_for(meas[0])))
    with Outputs(inputs=[*meas, *val, robot, camera, markers, *(world or ())]) as out:
        report_stage = out.folder(report, "--report") if report else None
        dest = out.file(output, "-o")
        res_dest = out.file(residuals, "--residuals") if residuals else None
        wrote = _calibrate(meas, robot, method, output, val, loss, fix, report, max_iter, strict, error_model,
                           angle_unit, dest, report_stage, residuals, res_dest, cv, comp, accept_bad_fit, files,
                           tracker_only, level=level, free=free, prior=prior_spec, world=world)
    # Said once the outputs are published: a write that fails at the end leaves no "wrote" line behind.
    was = {str(f) for f, replaced_ in out.published if replaced_}
    for path, text in wrote:
        say(text + (" (replaced)" if str(Path(path).expanduser().absolute()) in was else ""), markup=False)


def tracker_only_options(cv, compliance, transmission, level, free) -> dict:
    """The options only the one-tracker-file calibration takes (name → whether given)."""
    return {"--cv": cv, "--compliance": compliance, "--transmission": transmission,
            "--level": level != "geometric", "--free": free}


def _tree(meas, robot, frame_of, output, val, method, options: dict, others: dict) -> None:
    """``kincal calibrate`` of a kinematic tree (:mod:`kincal.cli.tree`): ``options`` are
    :func:`~kincal.cli.tree.calibrate_tree_cmd`'s keywords, ``others`` the options a tree does not take
    (name → value: refused when given)."""
    from .tree import calibrate_tree_cmd

    given = [k for k, v in others.items() if v]
    if method not in ("zrm-mdh", "poe"):
        given.insert(0, "--method")
    if given:
        raise KincalInputError(f"{given[0]} is not available for a tree calibration (--frame-of) yet", key=given[0],
                               hint=f"drop {given[0]} (a tree is fitted as POE chains)")
    with Outputs(inputs=[*meas, *val, robot]) as out:
        wrote = calibrate_tree_cmd(meas, robot, frame_of, output, val, out=out, **options)
    was = {str(f) for f, replaced_ in out.published if replaced_}
    for path, text in wrote:
        say(text + (" (replaced)" if str(Path(path).expanduser().absolute()) in was else ""), markup=False)


class _PriorSpec:
    """What --prior asked for, read before the fit: the earlier calibration (or 'tolerances') and the drift."""

    def __init__(self, kind, cal=None, drift=None, sources="all"):
        self.kind, self.cal, self.drift, self.sources = kind, cal, drift, sources
        self.record = ({"drift_mm": drift.link_mm, "drift_mrad": drift.zero_mrad, "drift_thermal": drift.thermal,
                        "drift_sources": sources} if drift is not None else {})


def _prior_robot(robot, prior, drift_mm, drift_mrad, drift_thermal=None, drift_sources=None):
    """``--robot`` and ``--prior``: the robot to start from and what the prior will be made of."""
    if prior is None:
        if drift_mm is not None or drift_mrad is not None or drift_thermal is not None or drift_sources is not None:
            raise KincalInputError("--drift-mm / --drift-mrad / --drift-thermal are for --prior CAL.json",
                                   key="--drift-mm",
                                   hint="add --prior OLD.json")
        if robot is None:
            raise KincalInputError("missing option --robot", key="--robot", hint="add --robot NAME|FILE|CAL.json")
        return robot, None
    if prior == "tolerances":
        if drift_mm is not None or drift_mrad is not None or drift_thermal is not None or drift_sources is not None:
            raise KincalInputError("--drift-* are for --prior CAL.json (tolerances are a robot "
                                   "file's own σ)", key="--drift-mm", hint="drop them")
        if robot is None:
            raise KincalInputError("--prior tolerances needs --robot (the robot file with the tolerances)",
                                   key="--robot", hint="add --robot ROBOT.yaml")
        return robot, _PriorSpec("tolerances")
    from ..calibration.prior import DRIFT_MM, DRIFT_MRAD, Drift
    from ..io.calfile import load_calibration

    cal = load_calibration(prior)
    if robot is not None and Path(robot).expanduser().resolve() != Path(prior).expanduser().resolve():
        raise KincalInputError(f"--prior {prior} starts from that calibration's arm; --robot {robot} names another",
                               key="--robot", hint="leave --robot out (or give the same CAL.json)")
    sources = drift_sources or "auto"
    if sources == "auto" and drift_thermal is not None:
        raise KincalInputError("--drift-thermal is for --drift-sources all (auto opens the shapes `kincal check` "
                               "names: a link's length or one strain of all)", key="--drift-thermal",
                               hint="add --drift-sources all, or drop --drift-thermal")
    drift = Drift(DRIFT_MM if drift_mm is None else drift_mm, DRIFT_MRAD if drift_mrad is None else drift_mrad,
                  drift_thermal or ("both" if sources == "auto" else "per-link"))
    return prior, _PriorSpec("calibration", cal, drift, sources)


def _make_prior(spec, robot, method, level, meas=None):
    """The Prior of a --prior spec for the robot the calibration starts from (None without --prior)."""
    if spec is None:
        return None
    if spec.kind == "tolerances":
        from ..calibration.levels import identification_convention
        from ..calibration.methods import METHOD_REGISTRY
        from ..calibration.prior import prior_from_tolerances

        return prior_from_tolerances(robot, identification_convention(level, METHOD_REGISTRY[method].convention))
    if spec.sources == "auto":
        from ..calibration.recalibration import recalibration_prior

        prior, found = recalibration_prior(spec.cal, meas, spec.drift)
        spec.record["drift_changes"] = [c.name for c in found.changes]
        return prior
    from ..calibration.prior import prior_from_calibration

    return prior_from_calibration(spec.cal, spec.drift)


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


#: Why an option needs one tracker file: its folds, prior or model choice are made of tracker poses.
_TRACKER_ONLY_WHY = {"--cv": "its folds are tracker poses (folds of each instrument's observations are not made yet)",
                     "--prior": "the prior's coordinates are carried over on tracker poses",
                     "--level auto": "it chooses the model by cross-validation over tracker poses",
                     "--world-points": "the reference nests are registered in one tracker file's frame"}


def _tracker_only(options: dict) -> None:
    """Refuse, in one line, an option the calibration from instruments does not take."""
    given = [k for k, v in options.items() if v]
    if given:
        why = _TRACKER_ONLY_WHY.get(given[0])
        raise KincalInputError(f"{given[0]} is for a calibration from one tracker file" + (f" ({why})" if why else "")
                               + "; with instrument files it is not available", key=given[0].split()[0],
                               hint=f"drop {given[0]}" + ("; use --level registration, joint-offsets or geometric"
                                                          if given[0] == "--level auto" else ""))


def _calibrate(meas, robot, method, output, val, loss, fix, report, max_iter, strict, error_model, angle_unit, dest,
               report_stage, residuals, res_dest, cv=None, comp=None, accept_bad_fit=False, files=None,
               tracker_only=None, level="geometric", free=(), prior=None, world=None):
    from ..calibration.pipeline import run_calibration
    from ..io.calfile import save_calibration
    from ..io.columns import robot_joint_names
    from ..io.measurements import measurements_from_table
    from ..io.observations import holds_observations
    from ..io.table import read_table

    r = load_robot(robot)
    paths, files = (meas, files) if isinstance(meas, tuple) else ((meas,), {})
    options = bool(files.get("instruments")) or any(files.get(k) is not None
                                                    for k in ("camera", "markers", "bar_length"))
    table = read_table(paths[0]) if len(paths) == 1 and not options else None
    if table is None or holds_observations(table):  # instrument files, or several files: the stacked fit
        from .observe import calibrate_files

        _tracker_only(tracker_only or {})
        return calibrate_files(paths, r, **(files or dict(instruments=(), camera=None, markers=None, bar_length=None)),
                               method=method, output=output, loss=loss, fix=fix, max_iter=max_iter, strict=strict,
                               accept_bad_fit=accept_bad_fit, error_model=error_model, angle_unit=angle_unit,
                               dest=dest, validate=val, report=report, report_stage=report_stage,
                               residuals=residuals, res_dest=res_dest, level=level, free=free, comp=comp)
    meas = paths[0]
    registration = None
    if world is not None:  # read and fitted before the calibration: a bad file stops here, nothing written
        from ..io.world import register_from_files

        registration = register_from_files(*world)
    m = measurements_from_table(table, r.n_joints, r.model.joint_types, angle_unit, robot_joint_names(r))
    vs = [_read_meas(f, r, angle_unit) for f in val]
    v = vs[0] if vs else None
    res = run_calibration(r, m, method=method, validation=vs or None, cv=cv, error_model=error_model, loss=loss,
                          fixed=fix, max_iter=max_iter, input_file=meas, level=level, free=free, **(comp or {}),
                          prior=_make_prior(prior, r, method, level, m))
    if prior is not None:
        res.options["prior"].update(prior.record)
    res.world = registration
    cvr = res.cross_validation if cv is not None else None
    a = res.analysis
    say(f"[bold]{r.name}[/bold] — method {method}, {m.n_poses} poses, {res.options['error_model']} residuals"
        + ("" if level == "geometric" else f", level {level}"))
    say(a.summary())
    if res.options.get("model_selection"):
        _print_selection(res.options["model_selection"])
    if prior is not None and "drift_changes" in prior.record:
        changes = prior.record["drift_changes"]
        say(f"prior {res.options['prior']['source']}: drift allowance along "
            + (", ".join(changes) + " (the changes these poses show)" if changes else
               "nothing (these poses show no change: the earlier covariance alone)"), markup=False)
    say(f"LM: {res.fit.message}; cost {res.fit.cost_initial:.4g} → {res.fit.cost:.4g}, "
                  f"σ0 = {res.fit.sigma0:.3f}")
    if comp and comp.get("compliance"):
        mc = res.options["model_choice"]
        say(f"compliance ({mc['form']} form): {len(mc['compliance_kept'])} coordinates identified; "
                      f"BIC {mc['bic']:.1f} with, {mc['bic_rigid']:.1f} without (lower is better)")
        if res.elimination is not None and res.elimination.dropped:
            el = res.elimination
            say(f"  {len(el.dropped)} of {len(el.candidates)} dropped as insignificant (|t| < "
                          f"{el.t_critical:.2f}, Bonferroni {el.alpha:.0%}): {', '.join(el.dropped_names)}")
    if comp and comp.get("transmission"):
        _print_transmission(res)
    corr = sorted(res.fit.high_correlations(), key=lambda c: -abs(c[2]))
    if corr:  # information, not a fault: the standard deviations account for it
        top = "; ".join(f"{a}~{b} {c:+.3f}" for a, b, c in corr[:4])
        note(f"{len(corr)} parameter pairs correlate above 0.95 (strongest: {top}); all are listed in {output}")
    quality_gate(res.warnings, output, strict, accept_bad_fit)
    if res.conversion_discrepancy:
        say(f"conversion to {res.model.convention}: largest FK discrepancy "
                      f"{res.conversion_discrepancy[0]:.3e} mm, {res.conversion_discrepancy[1]:.3e} rad")
    _print_stats("calibration poses", res.fit_stats)
    for f, stats in ([(s["file"], s) for s in res.validation_sets] if res.validation_sets
                     else [(val[0], res.validation)] if res.validation else []):
        _print_stats(f"validation poses ({f})", stats)
    if cvr is not None:
        _print_cv(cvr)
    if registration is not None:
        _print_world(registration)
    if res.analysis.error_model == "position":
        say("position-only data: the target's orientation in the flange is not determined "
             f"(marked so in {output})", markup=False)
    save_calibration(res, dest)
    wrote = [(output, f"wrote {output}")]
    if res_dest is not None:
        from ..calibration.calibrate import residual_table
        from ..io.residuals import write_residuals

        write_residuals(res_dest, residual_table(res, m, vs or None))
        wrote.append((residuals, f"wrote per-pose residuals (robot base axes; mm, mrad) to {residuals}"))
    if report_stage is not None:
        from ..report import build_calibration_report

        build_calibration_report(res, report_stage, accuracy_map=_report_accuracy_map(res, r, m, v), measurements=m,
                                 validation_poses=v)
        wrote.append((report, f"wrote report {report}/index.html"))
    return wrote


def _print_world(reg) -> None:
    """The world registration: residual RMS and largest, σ of the frame, and a warning if the nests disagree."""
    import numpy as np

    say(f"world frame: world_T_tracker from {len(reg.ids)} nests ({reg.world_points_file} ↔ {reg.nests_file}): "
        f"residual RMS {reg.rms_mm:.4f} mm, largest {reg.max_mm:.4f} mm; σ translation "
        f"{np.linalg.norm(reg.sigma_translation_mm):.4f} mm, rotation "
        f"{np.linalg.norm(reg.sigma_rotation_rad) * 1e3:.4f} mrad; σ at the nests' centre "
        f"{reg.sigma_at(reg.world_mm.mean(0))[0]:.4f} mm", markup=False)
    if reg.sigma0 > 3.0:
        worst = int(np.argmax(np.linalg.norm(reg.residuals_mm, axis=1)))
        warn(f"{reg.world_points_file}: the nests miss their world coordinates by {reg.sigma0:.1f}× their stated "
             f"noise (largest residual: {reg.ids[worst]}, {np.linalg.norm(reg.residuals_mm[worst]):.4f} mm) — a nest "
             "moved, or an id names another nest")


def _print_selection(ms: dict) -> None:
    """``--level auto``: the choice, each candidate's held-out error and the dropped coordinates."""
    cv = ", ".join(f"{c['name']} {c['cv_pos_mean']:.4f}" for c in ms["candidates"])
    say(f"--level auto: {ms['chosen']} ({ms['k']}-fold held-out position error, mm: {cv})", markup=False)
    if ms["dropped"]:
        say(f"  {len(ms['dropped'])} coordinates kept at nominal: {', '.join(d['name'] for d in ms['dropped'])}",
            markup=False)


def _print_transmission(res) -> None:
    """The identified transmission harmonics: amplitude ± σ and phase per joint, dropped ones named."""
    from ..calibration.transmission import harmonic_table

    mc = res.options["transmission_choice"]
    t = Table("joint", "A (µrad)", "σ_A (µrad)", "phase (deg)", "status",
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
@ANGLE_UNIT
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
        model = c.deflecting_model(parse_payload(payload, c, cal))  # with the identified joint errors, if any
        # The joint columns are controller readings; the embedded robot holds the controller map.
        robot_ = c.robot or c.nominal_robot
        q, rows = read_joint_file(joints, model, angle_unit)
        check_limits(robot_, q, rows, joints)
        q_model = robot_.to_model_joints(q)
        extra, unseen = None, {}
        if uncertainty:
            from ..calibration.uncertainty import from_calibration, predicted_sigma, undetermined_quantities

            unseen = undetermined_quantities(c)
            sig = predicted_sigma(from_calibration(c), q_model)
            keys = (() if "position" in unseen else ("sigma_pos_mm", "sigma_x_mm", "sigma_y_mm", "sigma_z_mm")) + (
                () if "orientation" in unseen else ("sigma_rot_mrad",))
            extra = {k: sig[k] for k in keys} or None
        columns = write_pose_file(dest, q, model.fk(q_model), model.joint_types, c.position_only, angle_unit,
                                   extra=extra)
    console.print(f"wrote {len(q)} predicted poses to {output}{replaced(out)} — {columns}; pose of the target "
                  f"in the tracker (measurement) frame of {cal} (tracker_T_base · base_T_flange(q) · flange_T_target)",
                  highlight=False, markup=False)
    for what, why in unseen.items() if c.instruments else ():  # (a tracker's position-only file says so above)
        console.print(f"predicted σ of the {what}: undetermined ({why}); no sigma columns for it", highlight=False,
                      markup=False)
    if not c.base_determined:
        console.print("the instruments of this calibration do not determine the base frame: the poses (and their σ) "
                      "are in the robot's own base frame (tracker_T_base = identity); where the base is in a "
                      "measurement world is undetermined", highlight=False, markup=False)
