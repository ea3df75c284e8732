"""``kincal export``: a calibrated (or nominal) robot in the forms controllers and ROS take."""

from __future__ import annotations

import click

from ..errors import KincalInputError
from .app import cli
from .common import XACRO_ARG, console, err_console
from .common import replaced as _replaced


@cli.command("export")
@click.argument("source")
@click.option("--format", "fmt", required=True, metavar="FORMAT",
              help="table (CSV, mm/deg) | robot (kincal robot file) | urdf | ur-kinematics (UR ROS description) | "
                   "tooldata (the calibrated TCP as the controller's tool data; needs --dialect)")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="file to write")
@click.option("--urdf", "original", default=None, type=click.Path(dir_okay=False),
              help="--format urdf: write this URDF (the one the robot was read from) back with calibrated joint "
                   "origins; default the URDF named in SOURCE, if its robot came from one")
@click.option("--dialect", default=None, metavar="rapid|krl|fanuc|val3|urscript",
              help="--format tooldata: the controller language to write the tool data in")
@click.option("--tool", "tool_spec", default=None, metavar="X,Y,Z,ROLL,PITCH,YAW|target+X,Y,Z,ROLL,PITCH,YAW|flange",
              help="--format tooldata: also write this TCP (mm, deg, Rz·Ry·Rx; on the controller's flange, or "
                   "'target+...': offset from the measured target) as kincal compensates with it")
@click.option("--number", default=1, show_default=True, type=click.IntRange(1, 99),
              help="--format tooldata: KRL TOOL_DATA / FANUC UTOOL number of the target (the --tool TCP: the next); "
                   "with --frame world also the BASE_DATA / UFRAME number of the cell's world")
@click.option("--frame", type=click.Choice(["base", "world"]), default="base", show_default=True,
              help="--format tooldata: 'world' also writes the cell's world frame (a calibration with "
                   "--world-points): the robot's base in it as the controller's base frame data (ABB base frame, "
                   "KUKA $ROBROOT) and the world as a frame programs name (wobjdata, BASE_DATA, UFRAME, ...)")
@XACRO_ARG
def export_cmd(source, fmt, output, original, dialect, tool_spec, number, frame):
    """Export SOURCE (a CAL.json, a robot file or a built-in robot) as FORMAT (see docs/exports.md).

    A CAL.json exports its calibrated arm in the robot's base frame, tool = the measured target.
    The written file is read back by its format's rules and its forward kinematics compared.
    A robot read from a URDF is exported as that URDF with only its joint origins changed.
    --format tooldata writes the measured target (and a --tool TCP) as the controller's own tool data.
    """
    if fmt == "tooldata":
        return _export_tooldata(source, output, original, dialect, tool_spec, number, frame)
    for name, value in (("--dialect", dialect), ("--tool", tool_spec), ("--frame", None if frame == "base" else frame)):
        if value is not None:
            raise KincalInputError(f"{name} is for --format tooldata", key=name, hint=f"drop {name}")
    from ..io.exports import (
        READ_BACK_SAMPLES,
        check_destination,
        export,
        load_export_source,
        read_back_discrepancy,
    )
    from ..io.outputs import Outputs

    with Outputs(inputs=[source]) as out:
        dest = out.file(output, option="-o")
        check_destination(fmt, output)
        src = load_export_source(source)
        robot = src.robot
        if original is not None:
            if fmt != "urdf":
                raise KincalInputError("--urdf is for --format urdf", key="--urdf", hint="drop --urdf")
            from dataclasses import replace

            from ..io.urdf import read_urdf, select_chain

            chain = robot.metadata.get("urdf_chain")
            if chain is None:  # a robot not read from a URDF: the URDF's default chain must be its joints
                b, t, _ = select_chain(read_urdf(original))
                chain = f"{b}:{t}"
            robot = replace(robot, metadata={**robot.metadata, "urdf": original, "urdf_chain": chain})
        notes = src.notes + export(robot, fmt, dest, reference=src.nominal)
        dp, dr = read_back_discrepancy(robot, fmt, dest)
    for n in notes:
        err_console.print(f"[yellow]note:[/yellow] {n}", highlight=False)
    what = "calibrated " if src.calibration is not None else ""
    rounding = " (the table's rounding to 1e-9 mm and 1e-9 deg)" if fmt == "table" else ""
    console.print(f"read back: largest FK difference {dp:.2e} mm, {dr:.2e} rad over {READ_BACK_SAMPLES} "
                  f"configurations within the joint limits{rounding}", highlight=False)
    console.print(f"wrote {fmt} of {what}{robot.name} to {output}{_replaced(out)}", highlight=False, markup=False)


def _export_tooldata(source, output, original, dialect, tool_spec, number, frame="base"):
    """``--format tooldata``: see :mod:`kincal.io.tooldata`."""
    from pathlib import Path

    import numpy as np

    from ..compensation.targets import controller_tcp
    from ..io.calfile import calibration_if_file
    from ..io.outputs import Outputs
    from ..io.tooldata import (
        TOOLDATA_DIALECTS,
        ToolEntry,
        check_tooldata_destination,
        vendor_mismatch,
        world_entry,
        write_tooldata,
    )

    if original is not None:
        raise KincalInputError("--urdf is for --format urdf", key="--urdf", hint="drop --urdf")
    with Outputs(inputs=[source]) as out:
        dest = out.file(output, option="-o")
        check_tooldata_destination(dialect, output)
        cal = calibration_if_file(source)
        if cal is None:
            raise KincalInputError("--format tooldata exports a calibration's TCP: give a CAL.json", file=source,
                                   hint="kincal calibrate ... -o CAL.json")
        cal.require_robot("be exported")
        nominal = cal.nominal_robot
        if vendor_mismatch(dialect, nominal.manufacturer):
            raise KincalInputError(f"--dialect {dialect}: the calibration is of {nominal.name} "
                                   f"({nominal.manufacturer}), whose controller does not take {dialect} tool data",
                                   key="--dialect", hint="use the dialect of this robot's controller")
        if tool_spec is not None and dialect in ("krl", "fanuc") and number >= 99:
            raise KincalInputError("--number 99 leaves no number for the --tool TCP", key="--number",
                                   hint="use --number 98 or lower")
        ur = dialect == "urscript"
        entries = [ToolEntry("tcp_cal_target" if ur else "CalTarget" if dialect == "krl" else "tCalTarget", number,
                             controller_tcp(cal, "target"), "the measured target (the point the tracker measured)")]
        if tool_spec is not None:
            entries.append(ToolEntry("tcp_cal_tool" if ur else "CalTool" if dialect == "krl" else "tCalTool",
                                     number + 1, controller_tcp(cal, tool_spec), f"--tool {tool_spec.strip()}"))
        world = None
        if frame == "world":
            world = world_entry(dialect, cal.frame_T_base("world", "export the cell's world frame"), nominal, number)
        write_tooldata(dialect, dest, entries, Path(source).name, world)
    if cal.position_only:
        err_console.print(f"[yellow]note:[/yellow] {Path(source).name} was calibrated from positions only: the "
                          "target's orientation is not determined (written as the nominal flange's)", highlight=False)
    for e in entries:
        p = e.T[:3, 3]
        console.print(f"{e.name}: TCP at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) mm on the "
                      f"{TOOLDATA_DIALECTS[dialect][0]} frame, {np.linalg.norm(p):.3f} mm from its origin",
                      highlight=False, markup=False)
    if world is not None:
        p = world.world_T_base[:3, 3]
        console.print(f"the robot's base in the cell's world at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) mm "
                      f"(world_T_base), written with the cell's world as a frame programs name",
                      highlight=False, markup=False)
    console.print(f"wrote {dialect} tool data to {output}{_replaced(out)}", highlight=False, markup=False)
