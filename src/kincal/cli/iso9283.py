"""``kincal iso9283``: plan an ISO 9283 pose test, evaluate a measured (or simulated) run."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import KincalInputError
from .app import cli
from .common import (
    ANGLE_UNIT,
    FLOOR,
    KEEP_OUT,
    XACRO_ARG,
    LibraryChoice,
    Table,
    arm_space_text,
    console,
    load_robot,
    parse_arm_space,
    replaced,
)
from .values import ANGLE_LIMIT_DEG, LENGTH_LIMIT_MM, number_list

__all__ = ["AP_PLAUSIBLE_MM", "CERTIFICATE", "CONDITIONS", "RESULT_FRAME", "TARGET_FRAME_COLUMN", "build_plan",
           "certificate_date", "certificate_files", "cube_for", "evaluate_cmd", "iso_grp", "parse_backlash",
           "parse_orientation", "plan_cmd", "plan_columns", "simulate_run", "test_conditions", "twin_compliance"]


@cli.group("iso9283")
def iso_grp():
    """ISO 9283 pose accuracy / repeatability and distance tests (docs/iso9283.md)."""


_CUBE_HINT = "choose a smaller cube or one closer to the robot, or use --auto"


def _parse_cube(spec: str):
    import numpy as np

    # One parser: numbers, count, finiteness and magnitude (1e308 overflowed in the IK).
    vals = number_list(spec, 4, "--cube", (LENGTH_LIMIT_MM, "mm"), example="500,0,500,200")
    if vals[3] <= 0:
        raise KincalInputError(f"--cube {spec!r}: the side must be > 0", hint="give CX,CY,CZ,SIDE in mm, base frame")
    return np.array(vals[:3]), vals[3]


def _hint(floor_mm, keep_out) -> str:
    return _CUBE_HINT + (", lower the --floor (or --floor off)" if floor_mm is not None else "") + (
        ", shrink or drop a --keep-out box" if keep_out else "")


def parse_orientation(spec: str | None):
    """``--orientation A,B,C`` (degrees, the standard's angles about x, y, z of the base frame,
    ``R = Rz(c)·Ry(b)·Rx(a)``) as base_R_target, or None."""
    if spec is None:
        return None
    import numpy as np

    from ..kinematics.transforms import rpy_to_matrix

    abc = number_list(spec, 3, "--orientation", (ANGLE_LIMIT_DEG, "deg"), example="180,0,0")
    if abs(abs(abc[1]) - 90.0) < 5.0:
        raise KincalInputError(f"--orientation {spec!r}: b = {abc[1]:g}° is within 5° of ±90°, where the angles a "
                               "and c are ill-conditioned and RP_a, RP_c read as 1/cos b times the arm's",
                               hint="choose a test orientation with |b| well below 90°, e.g. 180,0,0 (tool down)")
    return rpy_to_matrix(np.radians(abc))


def cube_for(robot, cube_spec: str | None, seed: int = 0, floor_mm=0.0, keep_out=(), orientation=None,
             frame_T_base=None):
    """The --cube given, or the largest cube in the workspace, the arm above ``floor_mm`` and out of
    ``keep_out``, at ``orientation`` (base_R_target; None: chosen with |b| ≤ 60°); input errors as
    one line. With ``frame_T_base`` (``--frame world``) the --cube centre is given in that frame."""
    from ..iso9283.plan import cube_from_spec, largest_cube

    try:
        if cube_spec is None:
            return largest_cube(robot, seed=seed, floor_mm=floor_mm, keep_out=keep_out, rotation=orientation)
        centre, side = _parse_cube(cube_spec)
        if frame_T_base is not None:
            centre = frame_T_base[:3, :3].T @ (centre - frame_T_base[:3, 3])
        return cube_from_spec(robot, centre, side, rotation=orientation, seed=seed, floor_mm=floor_mm,
                              keep_out=keep_out)
    except ValueError as exc:
        raise KincalInputError(str(exc), hint=_hint(floor_mm, keep_out)) from None


def build_plan(robot, cube, cycles: int, seed: int = 0, floor_mm=0.0, keep_out=(), multidirectional=False,
               path=None):
    """The unidirectional test (P1 → P5 → P4 → P3 → P2), the multi-directional one (vAP) or a test
    path ("line", "circle": its calculation points, one cycle); input errors as one line."""
    from ..iso9283.multidirectional import make_multidirectional_plan
    from ..iso9283.path import make_path_plan
    from ..iso9283.plan import make_plan

    try:
        if path is not None:
            return make_path_plan(robot, cube, path, seed=seed, floor_mm=floor_mm, keep_out=keep_out)
        make = make_multidirectional_plan if multidirectional else make_plan
        return make(robot, cube, cycles, seed=seed, floor_mm=floor_mm, keep_out=keep_out)
    except ValueError as exc:
        raise KincalInputError(str(exc), hint=_hint(floor_mm, keep_out)) from None


def plan_columns(plan) -> list:
    """The text columns that lead PLAN.csv and a run file: pose_id, cycle, approach_from."""
    return [("pose_id", plan.pose_id), ("cycle", [str(c) for c in plan.cycle]), ("approach_from", plan.approach_from)]


def _cube_line(cube, frame_T_base=None) -> str:
    import numpy as np

    from ..kinematics.transforms import matrix_to_rpy

    F = np.eye(4) if frame_T_base is None else frame_T_base
    c = np.round(F[:3, :3] @ cube.centre + F[:3, 3], 3).tolist()
    abc = np.round(np.degrees(matrix_to_rpy(F[:3, :3] @ cube.rotation)), 2).tolist()
    where = "base frame" if frame_T_base is None else "cell world frame; its edges along the base axes"
    return f"test cube centre {c} mm, side {cube.side:.3f} mm ({where}), test orientation a, b, c = {abc} deg"


_ORIENTATION = click.option("--orientation", default=None, metavar="A,B,C",
                            help="the test orientation: angles a, b, c about the base's x, y, z in degrees "
                                 "(R = Rz(c)·Ry(b)·Rx(a)); default: one the arm reaches with |b| ≤ 60°")


MULTIDIRECTIONAL = click.option("--multidirectional", is_flag=True,
                                help="the multi-directional test (vAP): P1, P2, P4 each reached along the base's "
                                     "x, y and z from an approach point inside the cube")
def path_kinds():
    """The ISO 9283 test paths (kincal.iso9283.path.PATH_KINDS), read when click needs them."""
    from ..iso9283.path import PATH_KINDS

    return PATH_KINDS


PATH = click.option("--path", type=LibraryChoice(path_kinds), default=None,
                    help="a test path instead (clause 8): the line P2 → P4 or the circle about P1 in the test plane")
CERTIFICATE = click.option("--certificate", default=None, type=click.Path(dir_okay=False), metavar="CERT.pdf",
                           help="also write a printable certificate: one A4 PDF page per test (docs/iso9283.md)")

#: ``--frame`` of the evaluate commands: the frame the results are stated in.
RESULT_FRAME = click.option("--frame", type=click.Choice(["base", "world"]), default="base", show_default=True,
                            help="state the results in the robot's base frame or the cell's world frame (--cal of a "
                                 "calibration with --world-points)")


def _world_needs_cal(frame: str, cal_path) -> None:
    """``--frame world`` names the cell's world, which only a calibration's world_T_tracker places."""
    if frame == "world" and not cal_path:
        raise KincalInputError("--frame world needs --cal CAL.json (its world_T_tracker places the cell's world)",
                               key="--frame", hint="give --cal of a calibration with --world-points, or --frame base")


def CONDITIONS(f):
    """The test-condition options (ISO 9283 clause 6; kincal.iso9283.conditions): --load-kg, --speed,
    --temperature-c, --warm-up-min."""
    for opt in reversed((
            click.option("--load-kg", type=float, default=None, metavar="KG",
                         help="test condition: the payload carried, kg (printed with its % of the robot's rated "
                              "payload where the robot file states it)"),
            click.option("--speed", default=None, metavar="PCT%|V mm/s",
                         help="test condition: the speed, % of rated (100%) or the path speed (250mm/s)"),
            click.option("--temperature-c", type=float, default=None, metavar="C",
                         help="test condition: the ambient temperature, °C"),
            click.option("--warm-up-min", type=float, default=None, metavar="MIN",
                         help="test condition: minutes of warm-up before the test"))):
        f = opt(f)
    return f


def test_conditions(load_kg, speed, temperature_c, warm_up_min, planned=None, plan_file=None):
    """The options' test conditions, combined with those a plan (or run) states (one line and exit 2
    when they disagree or a value is out of range)."""
    from ..iso9283.conditions import combine_conditions, conditions_from_options

    given = conditions_from_options(load_kg=load_kg, speed=speed, temperature_c=temperature_c,
                                    warm_up_min=warm_up_min)
    return given if planned is None else combine_conditions(given, planned, plan_file)


test_conditions.__test__ = False  # not a pytest function, despite its name


def certificate_files(*labelled) -> list:
    """(label, path, SHA-256 hex digest) of each (label, path) given whose path is an existing file
    (a built-in robot's name is not one and is left out)."""
    import hashlib

    out = []
    for label, path in labelled:
        if path is not None and Path(path).is_file():
            out.append((label, str(path), hashlib.sha256(Path(path).read_bytes()).hexdigest()))
    return out


def certificate_date() -> str:
    """Now, as a certificate prints its date of issue (UTC)."""
    from datetime import datetime, timezone

    return datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


_CYCLES = click.option("--cycles", default=30, show_default=True, type=click.IntRange(2, 100_000),
                       help="cycles (the standard prescribes 30)")


@iso_grp.command("plan")
@click.argument("robot")
@click.option("--cube", "cube_spec", default=None, metavar="CX,CY,CZ,SIDE",
              help="the test cube (mm, base frame); default: the largest cube found in the workspace")
@click.option("--auto", is_flag=True, help="search the largest cube in the workspace (the default)")
@_CYCLES
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0, None), help="seed of the cube search")
@click.option("--cal", "cal_path", default=None, type=click.Path(dir_okay=False),
              help="CAL.json: command the joints compensated by this calibration (the 'after' test)")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="PLAN.csv to write")
@_ORIENTATION
@MULTIDIRECTIONAL
@PATH
@CONDITIONS
@FLOOR
@KEEP_OUT
@click.option("--frame", type=click.Choice(["base", "world"]), default="base", show_default=True,
              help="the frame of --cube, --orientation and the written target poses: the robot's base or the "
                   "cell's world (--cal of a calibration with --world-points)")
@ANGLE_UNIT
@XACRO_ARG
def plan_cmd(robot, cube_spec, auto, cycles, seed, cal_path, output, orientation, multidirectional, path, load_kg,
             speed, temperature_c, warm_up_min, floor, keep_out, frame, angle_unit):
    """The ISO 9283 pose test of ROBOT: P1 … P5 of the test cube, CYCLES × P1 → P5 → P4 → P3 → P2.

    PLAN.csv: step, pose_id, cycle, approach_from, controller joints q1..qN, and the target pose
    x,y,z (mm), qw..qz in the robot's base frame (tool = the robot file's tool). At every position
    (and every corner of the searched cube) the arm stays above --floor and out of --keep-out. With --cal the
    joints are compensated (kincal.compensation.targets.compensate_joints) so that the real arm
    reaches where the nominal plan puts it: run that plan for the 'after' test. --frame world (with
    --cal): --cube's centre, --orientation and the written target poses are in the cell's world frame
    (the cube's edges stay along the robot's base axes).
    """
    import numpy as np

    from ..io.measurements import write_poses
    from ..io.outputs import Outputs

    if auto and cube_spec:
        raise KincalInputError("--auto and --cube exclude each other", hint="give one of them")
    if path and multidirectional:
        raise KincalInputError("--path and --multidirectional exclude each other", hint="plan one test at a time")
    _world_needs_cal(frame, cal_path)
    conds = test_conditions(load_kg, speed, temperature_c, warm_up_min)
    with Outputs(inputs=[robot, cal_path]) as out:
        dest = out.file(output, "-o")
        r = load_robot(robot)
        floor_mm, avoid = parse_arm_space(floor, keep_out)
        F = None
        if frame == "world":
            from ..io.calfile import load_calibration

            F = load_calibration(cal_path).frame_T_base("world", "plan")
        rot = parse_orientation(orientation)
        if rot is not None and F is not None:
            rot = F[:3, :3].T @ rot  # the test orientation given in the world, the cube planned in the base
        cube = cube_for(r, cube_spec, seed, floor_mm, avoid, rot, F)
        plan = build_plan(r, cube, cycles, seed, floor_mm, avoid, multidirectional, path)
        q = plan.q
        if cal_path:
            q = _compensated(cal_path, r, plan.q)
        steps = [("step", [str(k) for k in range(1, len(plan.pose_id) + 1)])] + plan_columns(plan)
        steps += [(k, [text] * len(plan.pose_id)) for k, text in conds.columns()]  # the test conditions stated
        if F is not None:  # evaluate-path reads the targets back in the frame they were written in
            steps.append((TARGET_FRAME_COLUMN, ["world"] * len(plan.pose_id)))
        columns = write_poses(dest, q, plan.T if F is None else F @ plan.T, joint_types=r.model.joint_types,
                              angle_unit=angle_unit, leading_columns=steps)
    console.print(_cube_line(cube, F) + arm_space_text(floor_mm, avoid), highlight=False)
    for name, p in cube.positions().items():
        p = p if F is None else F[:3, :3] @ p + F[:3, 3]
        console.print(f"  {name}: {np.round(p, 3).tolist()} mm", highlight=False)
    what = f", joints compensated by {cal_path}" if cal_path else ""
    if path:
        console.print(f"wrote the {path} test path as {len(plan.pose_id)} calculation points{what} to {output}"
                      f"{replaced(out)} — {columns}"
                      + ("" if F is None else " (target poses in the cell world frame, marked by its target_frame "
                                              "column)")
                      + f"; program the {path} through them (ISO 9283: 10 cycles) and "
                      "stream the tracker; 'kincal iso9283 evaluate-path' computes AT and RT", highlight=False,
                      markup=False)
        return
    sequence = ("P1, P2, P4 each reached along x, y, z after its approach point (…/approach: move, do not "
                "measure)") if multidirectional else "P1 → P5 → P4 → P3 → P2"
    console.print(f"wrote {len(plan.pose_id)} steps ({cycles} cycles of {sequence}{what}) to {output}"
                  f"{replaced(out)} — {columns}; controller joints, target "
                  f"poses in the {'base' if F is None else 'cell world'} frame", highlight=False, markup=False)


def _compensated(cal_path, robot, q):
    """The plan's joints compensated by CAL.json (one line and exit 2 when it does not fit the robot)."""
    import numpy as np

    from ..compensation.targets import compensate_joints
    from ..io.calfile import load_calibration

    cal = load_calibration(cal_path)
    if cal.nominal_robot is None or cal.nominal_robot.n_joints != robot.n_joints:
        raise KincalInputError(f"the calibration is not of a {robot.n_joints}-joint {robot.name}", file=cal_path,
                               hint="give the CAL.json of this robot")
    comp = compensate_joints(cal, q)
    if not comp.ok.all():
        bad = int(np.flatnonzero(~comp.ok)[0])
        raise KincalInputError(f"step {bad + 1}: the calibrated arm cannot reach the plan's pose ({comp.status[bad]})",
                               file=cal_path, hint="choose a smaller cube, or plan without --cal")
    return comp.q


@iso_grp.command("evaluate")
@click.argument("meas", type=click.Path(dir_okay=False))
@click.option("--cal", "cal_path", default=None, type=click.Path(dir_okay=False),
              help="CAL.json: its frames place the tracker; 'after' = its calibrated arm's command poses")
@click.option("--robot", default=None, help="the robot (default: the CAL.json's); without --cal the MEAS "
                                            "positions must be in its base frame")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="RESULT.json to write")
@click.option("--report", "report_dir", default=None, type=click.Path(file_okay=False), help="HTML report folder")
@click.option("--min-cycles", default=30, show_default=True, type=click.IntRange(2, None),
              help="fewest cycles per pose accepted (below 30 the test does not conform to the standard)")
@CERTIFICATE
@CONDITIONS
@RESULT_FRAME
@ANGLE_UNIT
@XACRO_ARG
def evaluate_cmd(meas, cal_path, robot, output, report_dir, min_cycles, certificate, load_kg, speed, temperature_c,
                 warm_up_min, frame, angle_unit):
    """AP, RP (position and orientation) per pose and AD/RD per pose pair of the run in MEAS.csv.

    MEAS.csv is a measurement file plus pose_id and cycle columns ('kincal simulate --iso9283'
    writes one). 'before': the nominal arm's command poses; 'after' (with --cal): the calibrated
    arm's. Everything in the robot's base frame (--frame world: the cell's world frame), mm and
    degrees. --certificate CERT.pdf: one A4 page per evaluation (before, after). The test conditions
    (--load-kg, --speed, --temperature-c, --warm-up-min, or the load_kg … columns the plan gave the
    run) go into RESULT.json and onto the certificate.
    """
    import numpy as np

    from ..fileio import atomic_write_text
    from ..io.outputs import Outputs
    from ..iso9283.evaluate import evaluate_run, evaluate_with_calibration, read_run

    if cal_path is None and robot is None:
        raise KincalInputError("give --cal CAL.json (the calibration's frames) or --robot (positions in its base "
                               "frame)")
    _world_needs_cal(frame, cal_path)
    with Outputs(inputs=[meas, cal_path, robot]) as out:
        dest = out.file(output, "-o")
        stage = out.folder(report_dir, "--report") if report_dir else None
        cert = out.file(certificate, "--certificate") if certificate else None
        cal = None
        if cal_path:
            from ..io.calfile import load_calibration

            cal = load_calibration(cal_path)
            if not cal.base_determined:
                raise KincalInputError("--cal: this calibration's instruments do not determine the robot's base "
                                       "frame, so it cannot place the tracker's measurements", file=cal_path,
                                       hint="give --robot with positions in the robot's base frame")
        r = load_robot(robot) if robot else cal.nominal_robot
        if r is None:
            raise KincalInputError("the calibration names no robot kincal can load", file=cal_path,
                                   hint="give --robot")
        run = read_run(meas, r, angle_unit)
        conds = test_conditions(load_kg, speed, temperature_c, warm_up_min, run.conditions, meas)
        if cal is not None:
            result = evaluate_with_calibration(run, cal, r, min_cycles, frame)
            result["calibration"] = str(cal_path)
        else:
            result = evaluate_run(run, r, r.model, np.eye(4), None, min_cycles)
        result["source"] = str(meas)
        result["test_conditions"] = conds.to_dict(r.metadata.get("payload_kg"))
        atomic_write_text(dest, json.dumps(result, indent=2, allow_nan=False) + "\n")
        if stage is not None:
            from ..report import build_iso9283_report

            build_iso9283_report(result, stage)
        if cert is not None:
            from ..report.certificate import write_pose_certificate

            pages = write_pose_certificate(cert, result, certificate_files(
                ("source", meas), ("calibration", cal_path), ("robot file", robot)), certificate_date())
    _print_summary(result)
    _warn_implausible(result, cal_path is not None)
    rep = f"; report {Path(report_dir) / 'index.html'}" if report_dir else ""
    rep += f"; certificate {certificate} ({pages} page{'s' if pages > 1 else ''})" if certificate else ""
    console.print(f"wrote {output}{replaced(out)}{rep}", highlight=False, markup=False)


#: PLAN.csv's column naming the frame of its target poses (written by ``plan --frame world`` as
#: "world"; absent: the robot's base frame).
TARGET_FRAME_COLUMN = "target_frame"


#: Largest pose accuracy AP_p an industrial arm shows uncalibrated, mm (a few mm is typical): beyond it
#: the run and the model do not belong together.
AP_PLAUSIBLE_MM = 20.0


def _warn_implausible(result, with_cal: bool) -> None:
    """A run evaluated against the wrong robot, frame or angle unit gives AP_p of metres and would
    otherwise be reported like any other result."""
    from .common import warn

    for k in ("before", "after"):
        if result.get(k) and result[k]["summary"]["AP_p_max_mm"] > AP_PLAUSIBLE_MM:
            check = "--cal, --robot and --angle-unit" if with_cal else \
                "--robot and --angle-unit, and that the positions are in the robot's base frame (else give --cal)"
            warn(f"{k}: AP_p up to {result[k]['summary']['AP_p_max_mm']:.1f} mm is beyond the "
                  f"{AP_PLAUSIBLE_MM:g} mm of any industrial arm: the run does not match the model — check {check}")


def _print_summary(result) -> None:
    keys = ["before"] + (["after"] if result.get("after") else [])
    where = "cell world frame" if "world_T_base" in result else "robot base frame"
    t = Table(title=f"ISO 9283, {result['cycles']} cycles, {where} (mm"
                    + (", deg)" if result["orientation"] else ")"))
    for c in ["pose", *[f"AP_p {k}" for k in keys], "RP_l"] + (["RP_a", "RP_b", "RP_c"] if result["orientation"]
                                                               else []):
        t.add_column(c, justify="right")
    rows = {k: {p["pose_id"]: p for p in result[k]["poses"]} for k in keys}
    for pid, p in rows["before"].items():
        cells = [pid] + [f"{rows[k][pid]['AP_p_mm']:.4f}" for k in keys] + [f"{p['RP_l_mm']:.4f}"]
        if result["orientation"]:
            cells += [f"{p[f'RP_{a}_deg']:.5f}" for a in "abc"]
        t.add_row(*cells)
    console.print(t)
    for k in keys:
        s = result[k]["summary"]
        dist = f", AD_p {s['AD_p_mm']:.4f} mm, RD_p {s['RD_p_mm']:.4f} mm (P2–P4)" if "AD_p_mm" in s else ""
        multi = "".join(f", vAP_p {m['pose_id']} {m['vAP_p_mm']:.4f} mm" for m in result[k].get("multidirectional", []))
        console.print(f"{k}: AP_p up to {s['AP_p_max_mm']:.4f} mm, RP_l up to {s['RP_l_max_mm']:.4f} mm{dist}{multi}",
                      highlight=False)


def parse_backlash(specs, robot):
    """``--backlash-mrad J=VALUE[,J=VALUE…]`` (repeatable; J = 1 … n or ``all``) as a
    :class:`kincal.sim.backlash.Backlash` of ``robot`` (rad), or None when not given; one line and
    exit 2 for a bad entry."""
    if not specs:
        return None
    from ..sim.backlash import MAX_BACKLASH_RAD, Backlash

    n = robot.n_joints
    hint = f"give --backlash-mrad J=VALUE with J one of 1 … {n} (or all) and VALUE in mrad, e.g. 2=0.3"
    per: dict[int, float] = {}
    for spec in specs:
        for item in spec.split(","):
            key, eq, text = item.partition("=")
            key = key.strip().lower()
            if not eq or not (key == "all" or key.isdigit()):
                raise KincalInputError(f"--backlash-mrad {item.strip()!r} is not J=VALUE", hint=hint)
            joints = range(n) if key == "all" else [int(key) - 1]
            if key != "all" and not 0 <= joints[0] < n:
                raise KincalInputError(f"--backlash-mrad {item.strip()!r}: {robot.name} has joints 1 … {n}",
                                       hint=hint)
            try:
                v = float(text)
            except ValueError:
                raise KincalInputError(f"--backlash-mrad {item.strip()!r}: {text.strip()!r} is not a number",
                                       hint=hint) from None
            if not (0.0 <= v <= 1e3 * MAX_BACKLASH_RAD):  # NaN fails too
                raise KincalInputError(f"--backlash-mrad {item.strip()!r}: the backlash must be in [0, "
                                       f"{1e3 * MAX_BACKLASH_RAD:g}] mrad", hint=hint)
            for j in joints:
                if robot.model.joint_types[j] != "R" and v > 0:
                    raise KincalInputError(f"--backlash-mrad {item.strip()!r}: joint {j + 1} of {robot.name} is "
                                           "prismatic (a backlash in mrad is a revolute joint's)", hint=hint)
                per[j] = 1e-3 * v
    return Backlash.of_joints(n, per)


def twin_compliance(robot, load_kg: float | None = None):
    """The twin's gravity compliance (``simulate --compliance``: kincal.sim.gravity.Compliance.for_robot)
    carrying ``load_kg`` instead of the rated payload, its link masses those of the rated payload
    (a lighter or heavier tool does not change the arm); one line and exit 2 for a load out of range
    or an arm the default model does not fit."""
    from dataclasses import replace

    from ..sim.gravity import Compliance

    try:
        c = Compliance.for_robot(robot)
    except ValueError as exc:
        raise KincalInputError(f"--compliance: {exc}", hint="simulate this arm's test without --compliance") from None
    if load_kg is None:
        return c
    load = test_conditions(load_kg, None, None, None).load_kg  # the range check of --load-kg, one line
    return replace(c, link_masses_kg=tuple(float(m) for m in c.masses_for(robot.n_joints)[:-1]), payload_kg=load)


def simulate_run(robot_spec, seed, output, truth, region, no_orientation, cycles, floor_mm=0.0, keep_out=(),
                 multidirectional=False, path=None, backlash_specs=(), compliance=False, load_kg=None) -> None:
    """``kincal simulate --iso9283``: the twin executes the ISO plan of ROBOT's test cube (with
    ``compliance`` its gravity sag, carrying ``load_kg`` where given)."""
    import numpy as np

    from ..fileio import atomic_write_text
    from ..io.measurements import write_measurements
    from ..io.outputs import Outputs
    from ..iso9283.multidirectional import is_motion_step
    from ..sim.iso9283 import simulate_iso9283, simulate_path
    from ..sim.workspace import twin_rig

    cube_spec = None
    if region is not None:
        if not region.startswith("cube:"):
            raise KincalInputError(f"--region {region!r}: with --iso9283 give the test cube as cube:CX,CY,CZ,SIDE")
        cube_spec = region.split(":", 1)[1]
    with Outputs(inputs=[robot_spec]) as out:
        dest = out.file(output, "-o")
        tdest = out.file(truth, "--truth") if truth else None
        r = load_robot(robot_spec)
        backlash = parse_backlash(backlash_specs, r)
        comp = twin_compliance(r, load_kg) if compliance else None
        cube = cube_for(r, cube_spec, floor_mm=floor_mm, keep_out=keep_out)
        if path is not None:
            try:
                sim, cycle = simulate_path(r, cube, path, cycles, seed, rig=twin_rig(r, seed),
                                           orientation=not no_orientation, backlash=backlash, compliance=comp)
            except ValueError as exc:
                raise KincalInputError(str(exc), hint=_hint(floor_mm, keep_out)) from None
            columns = write_measurements(dest, sim.meas, leading_columns=[("pose_id", [path] * len(cycle)),
                                                                          ("cycle", [str(c) for c in cycle])])
        else:
            plan = build_plan(r, cube, cycles, floor_mm=floor_mm, keep_out=keep_out, multidirectional=multidirectional)
            sim = simulate_iso9283(r, plan.q, seed, orientation=not no_orientation, rig=twin_rig(r, seed),
                                   backlash=backlash, compliance=comp)
            # The arm moves through every step; the tracker reads the test poses only.
            keep = np.array([not is_motion_step(p) for p in plan.pose_id])
            lead = [(k, [v for v, ok in zip(vals, keep) if ok]) for k, vals in plan_columns(plan)]
            if load_kg is not None:  # the test condition the run was made at, for evaluate to state
                lead.append(("load_kg", [f"{comp.payload_kg:g}"] * int(keep.sum())))
            columns = write_measurements(dest, sim.meas.subset(np.flatnonzero(keep)), leading_columns=lead)
        if tdest:
            record = sim.truth.to_dict()
            if backlash is not None:  # a term of this run, not of the twin's arm: recorded beside it
                record["backlash_rad"] = list(backlash.rad)
            atomic_write_text(tdest, json.dumps(record, indent=2) + "\n")
    console.print(_cube_line(cube), highlight=False)
    if path is not None:
        sag = "" if comp is None else f", gravity compliance with a {comp.payload_kg:g} kg payload"
        console.print(f"wrote {len(cycle)} simulated samples of the {path} test path of {r.name} ({cycles} cycles, "
                      f"seed {seed}{sag}) to {output}{replaced(out)} — {columns}; tracker frame", highlight=False,
                      markup=False)
        return
    lost = "" if backlash is None else ", backlash " + (", ".join(
        f"J{j + 1} {1e3 * b:g} mrad" for j, b in enumerate(backlash.rad) if b > 0) or "0")
    if comp is not None:
        lost += f", gravity compliance with a {comp.payload_kg:g} kg payload"
    console.print(f"wrote {int(keep.sum())} simulated ISO 9283 steps of {r.name} ({cycles} cycles, seed {seed}, "
                  f"repeatability {sim.repeatability_mm:g} mm{lost}) to {output}{replaced(out)}"
                  + (f"; truth to {truth}" if truth else "")
                  + f" — {columns}; target poses in the tracker frame",
                  highlight=False, markup=False)
