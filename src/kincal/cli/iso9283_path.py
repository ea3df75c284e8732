"""``kincal iso9283 evaluate-path``: path accuracy AT and repeatability RT of a measured path stream."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import KincalInputError
from .common import ANGLE_UNIT, console, replaced
from .iso9283 import (
    CERTIFICATE,
    CONDITIONS,
    RESULT_FRAME,
    certificate_date,
    certificate_files,
    iso_grp,
    test_conditions,
)

__all__ = ["evaluate_path_cmd", "path_command", "path_command_mm"]


def path_command_mm(cal, plan_file: str, angle_unit: str = "deg"):
    """The measured target's command path (m, 3) mm, base frame, and the path's kind (:func:`path_command`)."""
    T, kind, _ = path_command(cal, plan_file, angle_unit)
    return T[:, :3, 3], kind


def path_command(cal, plan_file: str, angle_unit: str = "deg"):
    """The measured target's command poses base_T_target (m, 4, 4) mm along the path, the path's
    kind, and PATH.csv's table, from PATH.csv (``kincal iso9283 plan --path``: the robot tool's
    targets) and the calibration's measured target on the nominal arm (the same TCP the
    compensation aims with)."""
    import numpy as np

    from ..compensation.targets import tcp_models
    from ..io.measurements import measurements_from_table
    from ..io.table import read_table
    from ..iso9283.path import PATH_KINDS
    from ..kinematics.transforms import inv_T, make_T

    robot = cal.nominal_robot
    table = read_table(plan_file)  # read once: the plan's joints and targets, and its pose_id / step columns
    plan = measurements_from_table(table, robot.n_joints, robot.model.joint_types, angle_unit)
    i_pose = next((i for i, h in enumerate(table.header) if h.strip().lower() == "pose_id"), None)
    kinds = {fields[i_pose].strip() for _, fields in table.records} if i_pose is not None else set()
    has_step = any(h.strip().lower() == "step" for h in table.header)  # the plan's own column, not a stream's
    if len(kinds) != 1 or next(iter(kinds)) not in PATH_KINDS or not has_step:
        raise KincalInputError("the file is not a path plan (a step column, and a pose_id naming one of: "
                               + ", ".join(PATH_KINDS) + ")", file=plan_file, column="pose_id",
                               hint="write it with 'kincal iso9283 plan ROBOT --path line|circle'")
    if not plan.full_pose:
        raise KincalInputError("the path plan has no target orientations (qw, qx, qy, qz)", file=plan_file,
                               hint="write it with 'kincal iso9283 plan ROBOT --path line|circle'")
    _, nominal = tcp_models(cal)
    qm = robot.to_model_joints(plan.q[:2])
    # The plan's targets are the robot file's tool; the stream measures the calibration's target on it.
    tool_T_target = inv_T(robot.model.fk(qm)) @ nominal.fk(qm)
    if not np.allclose(tool_T_target[0], tool_T_target[1], atol=1e-6):
        raise KincalInputError("the path plan is not of this calibration's robot", file=plan_file,
                               hint="plan the path for the calibrated robot")
    base_T_tool = make_T(plan.rotation, plan.position)
    if _target_frame(table) == "world":  # plan --frame world: its targets are in the cell's world
        base_T_tool = inv_T(cal.frame_T_base("world", "read a path plan stated")) @ base_T_tool
    _check_targets(robot, plan.q, base_T_tool, table)
    T = base_T_tool @ tool_T_target[0]
    return T, next(iter(kinds)), table


def _target_frame(table) -> str:
    """The frame PATH.csv's target poses are in: its target_frame column ("base" or "world", one
    value in every row), the base frame without one; one line naming row and column otherwise."""
    from .iso9283 import TARGET_FRAME_COLUMN

    i = next((i for i, h in enumerate(table.header) if h.strip().lower() == TARGET_FRAME_COLUMN), None)
    if i is None:
        return "base"
    first = None
    for line, fields in table.records:
        text = fields[i].strip().lower()
        if text not in ("base", "world"):
            raise KincalInputError(f"{TARGET_FRAME_COLUMN} {fields[i].strip()!r} is not base or world",
                                   file=table.file, row=line, column=table.header[i],
                                   hint="write the plan with 'kincal iso9283 plan ROBOT --path … [--frame world]'")
        if first is not None and text != first:
            raise KincalInputError(f"{TARGET_FRAME_COLUMN} {text!r} differs from the {first!r} of the rows before: "
                                   "one path has its targets in one frame", file=table.file, row=line,
                                   column=table.header[i], hint="write the plan again with kincal iso9283 plan")
        first = text
    return first or "base"


def _check_targets(robot, q, base_T_tool, table) -> None:
    """The plan's target poses where its joints put the robot's tool on the nominal arm, within the
    correction a compensated plan (``plan --path --cal``) makes: a plan stated in another frame
    (a world-frame plan whose target_frame column was dropped) is refused with its row."""
    import numpy as np

    from .iso9283 import AP_PLAUSIBLE_MM

    fk = robot.model.fk(robot.to_model_joints(q))
    off = np.linalg.norm(fk[:, :3, 3] - base_T_tool[:, :3, 3], axis=1)
    bad = np.flatnonzero(~(off <= AP_PLAUSIBLE_MM))
    if len(bad):
        k = int(bad[0])
        raise KincalInputError(f"the target pose is {off[k]:.1f} mm from where the row's joints put the robot's "
                               f"tool (more than the {AP_PLAUSIBLE_MM:g} mm a compensation corrects): the targets "
                               "are not in the robot's base frame", file=table.file, row=table.records[k][0],
                               column="x", hint="give the plan as 'kincal iso9283 plan' wrote it (a plan written "
                                                "with --frame world keeps its target_frame column)")


@iso_grp.command("evaluate-path")
@click.argument("stream", type=click.Path(dir_okay=False))
@click.option("--plan", "plan_file", required=True, type=click.Path(dir_okay=False),
              help="PATH.csv of 'kincal iso9283 plan ROBOT --path line|circle' (the command path)")
@click.option("--cal", "cal_path", required=True, type=click.Path(dir_okay=False),
              help="CAL.json: its frames place the tracker and the measured target")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="RESULT.json to write")
@click.option("--report", "report_dir", default=None, type=click.Path(file_okay=False), help="HTML report folder")
@CERTIFICATE
@CONDITIONS
@RESULT_FRAME
@ANGLE_UNIT
def evaluate_path_cmd(stream, plan_file, cal_path, output, report_dir, certificate, load_kg, speed, temperature_c,
                      warm_up_min, frame, angle_unit):
    """Path accuracy AT and repeatability RT of the path stream in STREAM.csv (ISO 9283 clause 8).

    STREAM.csv: the tracker's samples of the target along the path, columns cycle, x, y, z (mm, tracker
    frame) and, from a 6-DoF probe, qw, qx, qy, qz (other columns are ignored), in time order within
    each cycle ('kincal simulate --iso9283 --path' writes one). The path is judged against the command
    path of PATH.csv: the nominal path whether the robot ran the plain plan or the one compensated
    with --cal. AT_p, RT_p always; AT_a … RT_c where the stream has orientations. Base frame (--frame
    world: the cell's world frame, where AT_p and RT_p are the same), mm, deg. A plan written with
    'plan --path --frame world' is read in the world it states.
    --report DIR: an HTML page (the path, its deviations, the AT/RT table); --certificate CERT.pdf:
    one A4 page. Test conditions: --load-kg … or the plan's load_kg … columns.
    """
    from ..fileio import atomic_write_text
    from ..io.calfile import load_calibration
    from ..io.outputs import Outputs
    from ..iso9283.conditions import conditions_from_table
    from ..iso9283.path import evaluate_path, read_path_samples

    with Outputs(inputs=[stream, plan_file, cal_path]) as out:
        dest = out.file(output, "-o")
        stage = out.folder(report_dir, "--report") if report_dir else None
        cert = out.file(certificate, "--certificate") if certificate else None
        cal = load_calibration(cal_path)
        if not cal.base_determined or cal.nominal_robot is None:
            raise KincalInputError("--cal: this calibration does not determine the robot's base frame (or names no "
                                   "robot), so it cannot place the tracker's stream", file=cal_path,
                                   hint="give a calibration from a tracker")
        command, kind, table = path_command(cal, plan_file, angle_unit)
        conds = test_conditions(load_kg, speed, temperature_c, warm_up_min, conditions_from_table(table), plan_file)
        F = None if frame == "base" else cal.frame_T_base(frame, "evaluate a path")
        samples = read_path_samples(stream)
        try:
            res = evaluate_path(samples.position, samples.cycle, command[:, :3, 3], kind, cal.tracker_T_base,
                                samples.quaternion, command[:, :3, :3], frame_T_base=F)
        except ValueError as exc:
            raise KincalInputError(str(exc), file=stream,
                                   hint="measure the path of this plan, with this calibration's tracker") from None
        robot = cal.nominal_robot
        result = {"format": "kincal-iso9283-path/1", "standard": "ISO 9283:1998, clause 8", "path": kind,
                  "robot": robot.name, "source": str(stream), "plan": str(plan_file), "calibration": str(cal_path),
                  "frame": "robot base" if F is None else "cell world (world_T_base · inv(tracker_T_base) applied "
                                                          "to the stream and the command path)",
                  **({} if F is None else {"world_T_base": F.tolist()}),
                  "units": {"length": "mm", "angle": "deg"},
                  "test_conditions": conds.to_dict(robot.metadata.get("payload_kg")), **res}
        atomic_write_text(dest, json.dumps(result, indent=2, allow_nan=False) + "\n")
        if stage is not None:
            from ..report import build_path_report

            build_path_report(result, stage)
        if cert is not None:
            from ..report.certificate import write_path_certificate

            write_path_certificate(cert, result, robot.name, certificate_files(
                ("stream", stream), ("plan", plan_file), ("calibration", cal_path)), certificate_date())
    orient = (f", AT_a/b/c {res['AT_a_deg']:.4f}/{res['AT_b_deg']:.4f}/{res['AT_c_deg']:.4f} deg, RT_a/b/c "
              f"{res['RT_a_deg']:.4f}/{res['RT_b_deg']:.4f}/{res['RT_c_deg']:.4f} deg" if res["orientation"]
              else "; position-only stream: no orientation characteristics")
    console.print(f"ISO 9283 {kind} path, {res['n']} cycles, {res['calculation_points']} calculation points"
                  + (f" ({res['missed_points']} not crossed by every cycle, left out)" if res["missed_points"] else "")
                  + f": AT_p {res['AT_p_mm']:.4f} mm, RT_p {res['RT_p_mm']:.4f} mm{orient} "
                  + ("(robot base frame)" if F is None else "(cell world frame)"),
                  highlight=False, markup=False)
    rep = f"; report {Path(report_dir) / 'index.html'}" if report_dir else ""
    rep += f"; certificate {certificate} (1 page)" if certificate else ""
    console.print(f"wrote {Path(output)}{replaced(out)}{rep}", highlight=False, markup=False)
