"""``kincal view FILE``: an 3D view (one self-contained HTML page) of a calibration, plan or measurements."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import KincalInputError
from .app import cli
from .common import ANGLE_UNIT, check_limits, console, load_robot, replaced, warn

__all__ = ["view_cmd"]

_TABLES = (".csv", ".tsv", ".txt", ".xlsx")
_KINDS = ("a CAL.json, a plan CSV (q1..qN), a measurement CSV (q1..qN, x, y, z) or an ISO 9283 plan "
          "(kincal iso9283 plan)")


def _kind(path: str) -> str:
    """``calibration``, ``iso-plan``, ``measurements`` or ``plan``, from the file's suffix and header."""
    suffix = Path(path).suffix.lower()
    if not Path(path).is_file():
        raise KincalInputError("no such file", file=path, hint=f"give {_KINDS}")
    if suffix == ".json":
        from ..io.calfile import is_calibration_file

        if is_calibration_file(path):
            return "calibration"
        raise KincalInputError("a .json file that is not a CAL.json (no 'format': 'kincal-calibration/1')", file=path,
                               hint=f"kincal view takes {_KINDS}")
    if suffix not in _TABLES:
        raise KincalInputError(f"unknown file type {suffix or '(no suffix)'!r}", file=path,
                               hint=f"kincal view takes {_KINDS}")
    from ..io.table import read_table

    written = [h.strip() for h in read_table(path).header]
    header = {h.lower() for h in written}
    joints = any(h == "q1" or h.startswith("q_") for h in written)  # (a tracker's Q0..Q3 are a quaternion)
    if {"x", "y", "z"} <= header and {"step", "pose_id"} <= header:
        return "iso-plan"
    if {"x", "y", "z"} <= header and joints:
        return "measurements"
    if joints:
        return "plan"
    raise KincalInputError("neither joint columns (q1..qN) nor a CAL.json: not a file kincal view knows", file=path,
                           hint=f"kincal view takes {_KINDS}")


def _package_paths(items) -> dict[str, str]:
    """``--package-path NAME=DIR`` items as a mapping; a missing directory is one error line."""
    from ..io.urdf_visuals import parse_package_paths

    try:
        paths = parse_package_paths(items)
    except ValueError as exc:
        raise KincalInputError(str(exc), key="--package-path",
                               hint="write it as NAME=DIR, e.g. --package-path ur_description=/opt/ros/share/"
                                    "ur_description") from None
    for name, d in paths.items():
        if not Path(d).is_dir():
            raise KincalInputError(f"--package-path {name}={d}: no such directory", key="--package-path",
                                   hint="give the package's own directory (the one holding its package.xml)")
    return paths


def _needs_robot(path: str, what: str, robot) -> None:
    if robot is None:
        raise KincalInputError(f"{what}: the robot is needed to draw it", file=path,
                               hint=f"add --robot NAME|ROBOT.yaml|CAL.json, e.g. kincal view {path} --robot "
                                    "staubli-tx60")


def _iso_plan(path: str, robot, angle_unit: str):
    """(positions (N, 3) mm, pose ids, controller joints or None, lines) of an ISO 9283 PLAN.csv."""
    from ..io.columns import robot_joint_names
    from ..io.measurements import read_targets
    from ..io.table import read_table

    table = read_table(path)
    col = [h.strip().lower() for h in table.header].index("pose_id")
    ids = [fields[col].strip() for _, fields in table.records]
    n = robot.n_joints if robot is not None else sum(1 for h in table.header if h.strip().lower()[:1] == "q"
                                                     and h.strip()[1:].isdigit())
    t = read_targets(path, n_joints=max(n, 1), joint_types=None if robot is None else robot.model.joint_types,
                     angle_unit=angle_unit, joint_names=None if robot is None else robot_joint_names(robot))
    return t.position, ids, t.q, t.rows


@cli.command("view")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--robot", default=None, help="the robot of a plan or measurement file (built-in name, robot file or "
                                            "CAL.json: with a CAL.json, measured poses are coloured by their residual "
                                            "after calibration)")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="VIEW.html to write")
@click.option("--arm", "arm", type=click.Choice(["mesh", "cylinders", "stick"]),  # kincal.report.scene.ARM_DRAWINGS
              default="mesh", show_default=True,
              help="mesh: a URDF robot's link visuals (box, cylinder, sphere, STL/OBJ/DAE meshes) besides the stick "
                   "figure; cylinders: a cylinder per link (any robot, the built-in ones too); stick: the stick "
                   "figure only")
@click.option("--package-path", "package_path", multiple=True, metavar="NAME=DIR",
              help="where package://NAME/... mesh files of the URDF are (the package's directory; repeatable; "
                   "default: ROS_PACKAGE_PATH)")
@ANGLE_UNIT
def view_cmd(file, robot, output, arm, package_path, angle_unit):
    """An interactive 3D view of FILE as one self-contained HTML page (docs/view.md).

    FILE is a CAL.json (the calibrated arm and the tracker), a plan CSV (q1..qN: the planned poses;
    needs --robot), a measurement CSV (q1..qN, x, y, z: the measured poses coloured by their
    residual, the tracker and its line of sight; needs --robot) or an ISO 9283 plan (the test cube,
    P1 … P5 and the steps; with --robot the arm too). Everything is drawn in the robot base frame
    (mm); the arm is a stick figure through the joint frames and, for a URDF robot, its links' own
    visuals (--arm mesh; package:// files found with --package-path), and a slider puts it in each
    pose of the file. plotly.js is embedded: the page works offline (needs the plotly package: kincal[view]).
    """
    from ..io.outputs import Outputs

    packages = _package_paths(package_path)
    kind = _kind(file)
    if kind in ("measurements", "plan"):
        _needs_robot(file, "a measurement file" if kind == "measurements" else "a plan (joint values only)", robot)
    if kind == "calibration" and robot is not None:
        raise KincalInputError("--robot is for plan and measurement files: a CAL.json carries its robot",
                               hint=f"drop --robot, or view measurements: kincal view MEAS.csv --robot {file}")
    from ..report.scene import ARM_DRAWINGS, calibration_scene, iso_plan_scene, measurement_scene, plan_scene
    from ..report.view3d import scene_html

    shape = {"meshes": ARM_DRAWINGS[arm], "package_paths": packages}

    with Outputs(inputs=[file, robot]) as out:
        dest = out.file(output, "-o")
        cal = None
        if robot is not None:
            from ..io.calfile import calibration_if_file

            cal = calibration_if_file(robot)
        r = None if robot is None else (cal.require_robot("be viewed") if cal is not None else load_robot(robot))
        if kind == "calibration":
            from ..io.calfile import load_calibration

            scene = calibration_scene(load_calibration(file), **shape)
        elif kind == "measurements":
            from ..io.columns import robot_joint_names
            from ..io.measurements import read_measurements

            m = read_measurements(file, n_joints=r.n_joints, joint_types=r.model.joint_types, angle_unit=angle_unit,
                                  joint_names=robot_joint_names(r))
            check_limits(r, m.q, m.rows, file)
            scene = calibration_scene(cal, m, **shape) if cal is not None else measurement_scene(r, m, **shape)
        elif kind == "plan":
            from .common import read_joint_file

            q, rows = read_joint_file(file, r.model, angle_unit, robot=r)
            check_limits(r, q, rows, file)
            scene = plan_scene(r, q, rows, **shape)
        else:
            pos, ids, q, rows = _iso_plan(file, r, angle_unit)
            if r is not None:
                check_limits(r, q, rows, file)
            scene = iso_plan_scene(pos, ids, r, q if r is not None else None, **shape)
        page = scene_html(scene)
        Path(dest).write_text(page, encoding="utf-8")
    console.print(f"wrote the 3D view of {file} ({kind}) to {output}{replaced(out)} — open it in a browser",
                  highlight=False, markup=False)
    for note in scene.notes:
        console.print(f"  {note}", highlight=False, markup=False)
    for w in scene.warnings:
        warn(w)
