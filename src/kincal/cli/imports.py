"""``kincal import``: turn what a rig exports into kincal's measurement CSV."""

from __future__ import annotations

import click

from ..io.outputs import Outputs
from .app import cli
from .common import ANGLE_UNIT, LibraryChoice, console, load_robot, replaced, warn


def _euler_conventions():
    from ..io.tracker import EULER_CONVENTIONS

    return EULER_CONVENTIONS

__all__ = ["import_grp", "import_tracker_cmd", "import_smr_cmd"]


@cli.group("import")
def import_grp():
    """Turn what a rig exports into kincal's measurement CSV."""


@import_grp.command("tracker")
@click.argument("tracker_file", type=click.Path(dir_okay=False))
@click.argument("joints_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="MEAS.csv to write")
@click.option("--robot", default=None, help="check the joint count against this robot")
@click.option("--euler", type=LibraryChoice(_euler_conventions), default=None,
              help="convention of Rx/Ry/Rz orientation columns: fixed-xyz R = Rz·Ry·Rx (about the tracker's "
                   "axes, roll-pitch-yaw), moving-xyz R = Rx·Ry·Rz (about the target's moving axes), ignore "
                   "(import positions only); required when the export has Rx/Ry/Rz and no Q0..Q3")
@ANGLE_UNIT
def import_tracker_cmd(tracker_file, joints_file, output, robot, euler, angle_unit):
    """A laser-tracker export (X/Y/Z [unit], U(95), Q0..Q3 or Rx/Ry/Rz; CSV or XLSX) joined with a joint file."""
    from ..io.measurements import write_measurements
    from ..io.tracker import import_tracker_export

    with Outputs(inputs=[tracker_file, joints_file, robot]) as out:
        dest = out.file(output, "-o")
        r = load_robot(robot) if robot else None
        result = import_tracker_export(tracker_file, joints_file, n_joints=r.n_joints if r else None,
                                       joint_types=r.model.joint_types if r else None, angle_unit=angle_unit,
                                       euler=euler)
        m = result.measurements
        columns = write_measurements(dest, m)
    for line in result.warnings():
        warn(line)
    console.print(f"wrote {m.n_poses} {'full' if m.full_pose else 'position-only'} poses to {output}{replaced(out)} "
                  f"(joined by {result.joined_by}) — {columns}; target positions in the tracker frame",
                  highlight=False, markup=False)


@import_grp.command("smr")
@click.argument("smr_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="MEAS.csv to write")
@click.option("--robot", default=None, help="check the joint count against this robot")
@ANGLE_UNIT
def import_smr_cmd(smr_file, output, robot, angle_unit):
    """Three SMR positions per pose (p1x..p3z) turned into a target frame (origin p1, x → p2)."""
    from ..io.measurements import write_measurements
    from ..io.smr import read_three_smr

    with Outputs(inputs=[smr_file, robot]) as out:
        dest = out.file(output, "-o")
        r = load_robot(robot) if robot else None
        m = read_three_smr(smr_file, n_joints=r.n_joints if r else None,
                           joint_types=r.model.joint_types if r else None, angle_unit=angle_unit)
        columns = write_measurements(dest, m)
    console.print(f"wrote {m.n_poses} full poses to {output}{replaced(out)} — {columns}; target frame "
                  "(origin p1, x → p2) in the tracker frame", highlight=False, markup=False)
