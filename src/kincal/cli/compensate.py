"""``kincal compensate``: joint commands (or filtered targets) that make the calibrated arm accurate."""

from __future__ import annotations

import click

from ..errors import KincalInputError
from ..io.outputs import Outputs
from ..units import LENGTH_UNITS
from .app import cli
from .common import ANGLE_UNIT, FRAME, console, err_console, escape
from .values import ANGLE_LIMIT_DEG, LENGTH_LIMIT_MM, number_list

__all__ = ["compensate_cmd"]

EXIT_FLAGGED = 3




@cli.command("compensate")
@click.argument("cal", type=click.Path(dir_okay=False))
@click.argument("targets", type=click.Path(dir_okay=False))
@click.option("-o", "output_path", required=True, type=click.Path(dir_okay=False),
              help="JOINTS.csv (or targets CSV with --output targets) to write")
@click.option("--frame", type=FRAME, default="base", show_default=True,
              help="frame of the x,y,z / qw..qz columns: the robot's base frame, the tracker's, or the cell's "
                   "world (a calibration with --world-points)")
@click.option("--output", "what", type=click.Choice(["joints", "targets"]), default="joints", show_default=True,
              help="write compensated joints, or the filtered targets (nominal pose of those joints, base frame)")
@click.option("--seed-joints", default=None, metavar="A,B,C,...",
              help="without q columns: the configuration to stay nearest (controller joints, --angle-unit); "
                   "default all zero")
@click.option("--tool", "tool_spec", default="target", show_default=True, metavar="X,Y,Z,RX,RY,RZ|flange|target",
              help="TCP as the controller's tool data: x,y,z mm and roll,pitch,yaw deg (Rz·Ry·Rx) in the "
                   "controller's flange frame (ABB tool0, KUKA $FLANGE, UR tool flange), that flange itself, or "
                   "the calibrated target")
@click.option("--payload", default=None, help="payload of the moment with its unit (e.g. 1.2kg), for a calibration "
                                             "with compliance (dynamics form); default the calibration's")
@click.option("--length-unit", type=click.Choice(list(LENGTH_UNITS)), default="mm", show_default=True,
              help="unit of the x,y,z columns (positions plausibly in metres are refused when read as mm)")
@click.option("--tools", "tools_file", default=None, type=click.Path(dir_okay=False), metavar="FILE",
              help="the controller's tools (RAPID user.sys, KRL $config.dat, CSV; as kincal filter --tools): each row "
                   "takes the tool its 'tool' column names (an empty cell: --tool)")
@click.option("--frames", "frames_file", default=None, type=click.Path(dir_okay=False), metavar="FILE",
              help="work objects / bases in the robot's base frame (RAPID wobjdata, KRL BASE_DATA, CSV): each row's "
                   "x,y,z / qw..qz are in the frame its 'frame' column names (an empty cell: --frame)")
@ANGLE_UNIT
def compensate_cmd(cal, targets, output_path, frame, what, seed_joints, tool_spec, payload, length_unit, angle_unit,
                   tools_file, frames_file):
    """Compensate TARGETS.csv with the calibration CAL.json: commands the real arm follows accurately.

    TARGETS.csv has x,y,z (mm) and optionally qw,qx,qy,qz (unit quaternion, scalar first) in the
    --frame (world: the cell's, through the calibration's world_T_tracker), and optionally the
    program's joints q1..qN (controller convention), which pick the configuration; a file with
    only q1..qN is a joint program ("reach where the nominal model puts
    these joints"). Without orientation columns only positions are compensated (the orientation the
    arm has at the nominal solution is kept).

    JOINTS.csv: q1..qN, status, pos_residual_mm, rot_residual_mrad (on the calibrated model) and the
    correction dq1..dqN applied. --output targets writes x,y,z,qw,qx,qy,qz = the nominal model's pose
    of the compensated joints in the robot base frame (the target to give a controller that keeps its
    nominal model), with the same status and residual columns.

    With --tools / --frames, a 'tool' / 'frame' column names each row's tool and work object
    (multi-tool programs in one file; see docs/compensation.md).

    Exit status: 0 every row ok; 3 some rows flagged (status unreachable, limit, singular or
    no-convergence: their values are the best found, not a solution); 2 bad input, nothing written.
    """
    import numpy as np

    from ..calibration.compliance import parse_mass
    from ..calibration.quality import arm_reach
    from ..compensation.targets import (
        check_length_unit,
        compensate,
        compensate_joints,
        merge_compensations,
        parse_tool,
    )
    from ..io.calfile import load_calibration
    from ..io.columns import robot_joint_names
    from ..io.measurements import joint_table_columns, read_targets, write_table
    from ..kinematics.transforms import inv_T, make_T, matrix_to_quat, quat_to_matrix

    payload_kg = None if payload is None else parse_mass(payload)
    with Outputs(inputs=[cal, targets, tools_file, frames_file]) as out:
        dest = out.file(output_path, "-o")
        calib = load_calibration(cal)
        calib.deflecting_model(payload_kg)  # a --payload this calibration cannot take fails here
        calib.require_robot("be compensated")
        frame_T_base = calib.frame_T_base(frame, "compensate")
        flange_T_tool = None if tool_spec.strip() == "target" else parse_tool(calib, tool_spec)
        robot = calib.robot
        jt = robot.model.joint_types
        rev = np.array([t == "R" for t in jt])
        tg = read_targets(targets, n_joints=robot.n_joints, joint_types=jt, angle_unit=angle_unit,
                          joint_names=robot_joint_names(robot))
        if seed_joints is not None and tg.q is not None:
            raise KincalInputError("--seed-joints has no effect when the file has joint columns (they pick the "
                                   "configuration)", file=targets, hint="remove --seed-joints or the q columns")
        tools, frames = _row_cells(calib, targets, tg.rows, tools_file, frames_file, frame, tg.position is None)
        groups = _tool_groups(tools, flange_T_tool, len(tg.rows))
        if tg.position is None:
            comp = merge_compensations([(rows, compensate_joints(calib, tg.q[rows], flange_T_tool=tool,
                                                                 payload_kg=payload_kg)) for rows, tool in groups],
                                       len(tg.rows))
        else:
            position = tg.position * LENGTH_UNITS[length_unit]
            # compensate() checks base-frame targets too; here the file is named, in the frame it is in.
            check_length_unit(position, arm_reach(robot.model, robot.limits), f"the targets ({frame} frame)",
                              targets)
            T = make_T(None if tg.quaternion is None else quat_to_matrix(tg.quaternion), position)
            T = inv_T(frame_T_base) @ T
            if frames is not None:
                T = frames @ T
            seed = None
            if seed_joints is not None:
                angle_limit = (ANGLE_LIMIT_DEG, "deg") if angle_unit == "deg" else (np.deg2rad(ANGLE_LIMIT_DEG), "rad")
                seed = number_list(seed_joints, robot.n_joints, "--seed-joints",
                                   [angle_limit if t == "R" else (LENGTH_LIMIT_MM, "mm") for t in jt])
                seed = np.where(rev, np.deg2rad(seed) if angle_unit == "deg" else seed, seed)
            comp = merge_compensations([(rows, compensate(calib, T[rows], None if tg.q is None else tg.q[rows],
                                                          seed_joints=seed, position_only=tg.quaternion is None,
                                                          flange_T_tool=tool, payload_kg=payload_kg))
                                        for rows, tool in groups], len(tg.rows))
        # Residuals are written to 1e-9 (mm, mrad): below that they are round-off.
        status_cols = [("status", comp.status, None), ("pos_residual_mm", comp.position_residual_mm, "length"),
                       ("rot_residual_mrad", comp.rotation_residual_rad * 1e3, "length")]
        if what == "joints":
            cols = joint_table_columns(comp.q, jt, angle_unit) + status_cols
            cols += joint_table_columns(comp.dq, jt, angle_unit, name="dq{j}_{unit}")
        else:
            Tn = comp.nominal_T_commanded
            qt = matrix_to_quat(Tn[:, :3, :3])  # sign-canonical (qw ≥ 0), as the other writers
            cols = [(c, Tn[:, k, 3], "length") for k, c in enumerate("xyz")]
            cols += [(c, qt[:, k], "quaternion") for k, c in enumerate(("qw", "qx", "qy", "qz"))]
            cols += status_cols
        write_table(dest, cols)
    n, n_ok = len(comp.status), int(comp.ok.sum())
    if n_ok and rev.any():
        largest = f"largest joint correction {np.rad2deg(np.abs(comp.dq[comp.ok][:, rev]).max()):.4f} deg"
    else:
        largest = "no joint correction (no target compensated)" if not n_ok else "no revolute joint"
    console.print(f"compensated {n} target(s) with {cal}: {n_ok} ok, {n - n_ok} flagged; {largest}; wrote "
                  f"{output_path}", markup=False)
    for w in comp.warnings:  # the library's warnings, rows named by their lines in TARGETS
        err_console.print(f"[yellow]warning:[/yellow] {escape(targets)}: {escape(w.message(tg.rows, 'line'))}",
                          soft_wrap=True)
    return 0 if n_ok == n else EXIT_FLAGGED


def _row_cells(calib, targets, lines, tools_file, frames_file, frame, joints_only):
    """Per row (``lines``: the rows' line numbers): the model ``flange_T_tool`` its ``tool`` column names
    (None: the --tool default) and the ``base_T_frame`` its ``frame`` column names; (None, None) without
    --tools / --frames. Names not in the files are refused with the row's line."""
    import numpy as np

    from ..compensation.targets import parse_tool
    from ..io.programs import load_cell
    from ..io.programs.cell import names_by_line

    cell = load_cell(tools_file, frames_file)
    if cell is None:
        return None, None
    tools = frames = None
    for kind, given in (("tool", tools_file), ("frame", frames_file)):
        if given is None:
            continue
        names = names_by_line(targets, kind)
        if names is None:
            raise KincalInputError(f"--{kind}s is given but the targets have no '{kind}' column", file=targets,
                                   hint=f"add a '{kind}' column naming each row's {kind} (empty: the default)")
        if kind == "frame" and joints_only:
            raise KincalInputError("--frames: a joint program has no frames", file=targets, hint="drop --frames")
        if kind == "frame" and frame in ("tracker", "world"):
            raise KincalInputError(f"--frames with --frame {frame}: a row's work object is in the robot's base frame",
                                   file=targets, hint="give the targets with --frame base")
        out = []
        for line in lines:
            name = names.get(int(line), "")
            if not name:
                out.append(None)
                continue
            entry = cell.tool(name) if kind == "tool" else cell.frame(name)
            if entry is None:
                raise KincalInputError(f"{kind} {name!r} is {cell.missing(kind + 's', name)}", file=targets,
                                       row=int(line), column=kind, hint=f"add it to the {kind}s file")
            out.append((name, parse_tool(calib, "flange", "--tools") @ entry.T) if kind == "tool" else entry.T)
        if kind == "tool":
            tools = out
        else:
            frames = np.stack([np.eye(4) if T is None else T for T in out])
    return tools, frames


def _tool_groups(tools, default, n):
    """``[(rows, flange_T_tool)]``: the rows of each tool (all rows with ``default`` without --tools)."""
    import numpy as np

    if tools is None:
        return [(np.arange(n), default)]
    keys = {}
    for i, t in enumerate(tools):
        keys.setdefault(None if t is None else t[0].lower(), []).append(i)
    return [(np.array(rows), default if key is None else tools[rows[0]][1]) for key, rows in keys.items()]
