"""``kincal fk`` (forward kinematics of a joint file) and ``kincal convert`` (exact model conversion)."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import KincalInputError
from ..io.outputs import Outputs
from .app import cli
from .common import (
    ANGLE_UNIT,
    CHAIN,
    CONVENTION,
    FRAME,
    TOOL_ORIENTATION,
    XACRO_ARG,
    check_limits,
    console,
    load_any_model,
    model_table,
    parse_payload,
    read_joint_file,
    replaced,
    write_pose_file,
)

__all__ = ["fk_cmd", "convert_cmd"]


@cli.command("fk")
@click.argument("robot")
@click.argument("joints", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="POSES.csv to write")
@click.option("--frame", type=FRAME, default="base", show_default=True,
              help="frame of the poses: the robot's base, or (for a CAL.json) the tracker's or the cell's world "
                   "(a calibration with --world-points)")
@click.option("--payload", default=None, help="payload of the moment with its unit (e.g. 1.2kg), for a CAL.json with "
                                             "compliance (dynamics form); default the calibration's")
@ANGLE_UNIT
@CHAIN
@XACRO_ARG
def fk_cmd(robot, joints, output, frame, payload, angle_unit, chain):
    """Forward kinematics: JOINTS.csv (q1..qN) → POSES.csv (q, x,y,z mm, qw,qx,qy,qz), world_T_tool.

    ROBOT is a built-in name, a robot file, a URDF or a CAL.json (the calibrated arm, tool = the target).
    q1..qN (or q_<joint name>) are the controller's joint readings (ROBOT's controller map gives the model's joints).
    POSES.csv keeps the joint values in the --angle-unit of JOINTS.csv; docs/file-formats.md has the columns.
    """
    with Outputs(inputs=[robot, joints]) as out:
        dest = out.file(output, "-o")
        r, cal = load_any_model(robot, chain)
        if frame in ("tracker", "world") and cal is None:
            raise KincalInputError(f"--frame {frame} needs a CAL.json (a robot file has no {frame} frame)",
                                   file=robot, hint="pass the calibration, or use --frame base")
        frame_T_base = cal.frame_T_base(frame, "give poses") if cal is not None else None
        payload_kg = parse_payload(payload, cal, robot)
        if cal is not None:
            if frame == "tracker":
                model = cal.measurement_model
            else:
                model = cal.require_robot(f"give poses in the {frame} frame (use --frame tracker)").model
            if cal.joint_errors is not None or payload_kg is not None:
                # with the identified joint errors
                model = cal.deflecting_model(payload_kg, "tracker" if frame == "tracker" else "base")
            if frame == "world":
                model = model.with_frames(base=frame_T_base @ model.base)
            r = cal.robot or cal.nominal_robot
        else:
            model = r.model
        q, rows = read_joint_file(joints, r.model, angle_unit, r)  # controller readings
        check_limits(r, q, rows, joints)
        columns = write_pose_file(dest, q, model.fk(r.to_model_joints(q)), model.joint_types,
                                   cal is not None and cal.position_only, angle_unit)
    if cal is None:
        where = (f"pose of the tool frame in {r.name}'s world frame (world_T_base · base_T_flange(q) · "
                 "flange_T_tool of the robot file)")
    elif frame == "tracker":
        where = (f"pose of the target in the tracker frame of {robot} "
                 "(tracker_T_base · base_T_flange(q) · flange_T_target)")
    elif frame == "world":
        where = (f"pose of the target in the cell's world frame of {robot} "
                 "(world_T_tracker · tracker_T_base · base_T_flange(q) · flange_T_target)")
    else:
        where = f"pose of the target in the base frame of the calibrated {r.name} (base_T_flange(q) · flange_T_target)"
    console.print(f"wrote {len(q)} poses to {output}{replaced(out)} — {columns}; {where}", highlight=False,
                  markup=False)


@cli.command("convert")
@click.argument("model_file")
@click.option("--to", "to", required=True,
              type=CONVENTION, help="target convention")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="OUT.yaml (a robot file) or OUT.json (a CAL.json when converting one, else a JSON robot file)")
@click.option("--samples", default=5000, show_default=True, type=click.IntRange(1, 1_000_000),
              help="random configurations for the check")
@CHAIN
@XACRO_ARG
def convert_cmd(model_file, to, output, samples, chain):
    """Convert a robot file, built-in robot, URDF or CAL.json to another convention, exactly.

    For a CAL.json the output's extension decides the form: .json writes a converted CAL.json (every
    part consistent), .yaml/.yml a robot file of the calibrated arm in its base frame.
    """
    from ..io.calfile import save_converted_calibration
    from ..kinematics.convert import convert, fk_discrepancy
    from ..kinematics.transforms import is_rigid
    from ..robots import save_robot

    with Outputs(inputs=[model_file]) as outputs:
        dest = outputs.file(output, "-o")
        robot, cal = load_any_model(model_file, chain)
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
    console.print(model_table(out, f"{before.convention} → {to}",
                               TOOL_ORIENTATION if cal is not None and cal.position_only else ()))
    console.print(f"largest FK discrepancy over {samples} random configurations: "
                  f"{dp:.3e} mm, {dr:.3e} rad")
    console.print(f"wrote {output} ({form})", markup=False)
