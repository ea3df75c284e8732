"""``kincal import``: turn what a rig exports into kincal's measurement CSV."""

from __future__ import annotations

import click

from ..io.outputs import Outputs
from .app import cli
from .common import ANGLE_UNIT, XACRO_ARG, LibraryChoice, console, fail, load_robot, replaced, warn


def _euler_conventions():
    from ..io.tracker import EULER_CONVENTIONS

    return EULER_CONVENTIONS


def _boards():
    from ..io.images import BOARDS

    return BOARDS


def _dictionaries():
    from ..io.images import DICTIONARIES

    return DICTIONARIES


def _clocks():
    from ..io.bag import CLOCKS

    return CLOCKS


def _joint_names(robot):
    """The joint names a reader matches ``q_<joint name>`` columns to: the robot's, None without ``--robot``."""
    if robot is None:
        return None
    from ..io.columns import robot_joint_names

    return robot_joint_names(robot)


def _mountings():
    from ..instruments.camera import MOUNTINGS

    return MOUNTINGS


__all__ = ["import_grp", "import_tracker_cmd", "import_smr_cmd", "import_images_cmd", "import_bag_cmd"]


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
@click.option("--nests-out", default=None, type=click.Path(dir_okay=False),
              help="NESTS.csv to write the reference nests to (the named tracker points no joint row names: id, "
                   "x_mm, y_mm, z_mm, sigma_mm, tracker frame); default MEAS.nests.csv beside -o, when there are any")
@ANGLE_UNIT
@XACRO_ARG
def import_tracker_cmd(tracker_file, joints_file, output, robot, euler, nests_out, angle_unit):
    """A laser-tracker export (X/Y/Z [unit], U(95), Q0..Q3 or Rx/Ry/Rz; CSV or XLSX) joined with a joint file.

    Tracker points that no joint row names (reference nests, REF points) are written to NESTS.csv
    (--nests-out, default MEAS.nests.csv beside MEAS.csv), which calibrate --world-points reads to
    register the calibration to the cell's world frame (docs/world-frame.md).
    """
    from ..io.measurements import write_measurements
    from ..io.tracker import import_tracker_export
    from ..io.world import nests_path_for, write_nests

    with Outputs(inputs=[tracker_file, joints_file, robot]) as out:
        dest = out.file(output, "-o")
        r = load_robot(robot) if robot else None
        result = import_tracker_export(tracker_file, joints_file, n_joints=r.n_joints if r else None,
                                       joint_types=r.model.joint_types if r else None, angle_unit=angle_unit,
                                       euler=euler, joint_names=_joint_names(r))
        m = result.measurements
        names, nest_xyz, nest_sigma = result.nests
        nests_file = nests_out if nests_out is not None else (str(nests_path_for(output)) if names else None)
        if nests_file is not None:
            write_nests(out.file(nests_file, "--nests-out"), names, nest_xyz, nest_sigma)
        columns = write_measurements(dest, m)
    for line in result.warnings():
        warn(line)
    console.print(f"wrote {m.n_poses} {'full' if m.full_pose else 'position-only'} poses to {output}{replaced(out)} "
                  f"(joined by {result.joined_by}) — {columns}; target positions in the tracker frame",
                  highlight=False, markup=False)
    if nests_file is not None:
        console.print(f"wrote {len(names)} reference nest(s) ({', '.join(names[:6])}{', …' if len(names) > 6 else ''}) "
                      f"to {nests_file} (tracker frame; calibrate --world-points REF.csv reads them)",
                      highlight=False, markup=False)


@import_grp.command("smr")
@click.argument("smr_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="MEAS.csv to write")
@click.option("--robot", default=None, help="check the joint count against this robot")
@ANGLE_UNIT
@XACRO_ARG
def import_smr_cmd(smr_file, output, robot, angle_unit):
    """Three SMR positions per pose (p1x..p3z) turned into a target frame (origin p1, x → p2)."""
    from ..io.measurements import write_measurements
    from ..io.smr import read_three_smr

    with Outputs(inputs=[smr_file, robot]) as out:
        dest = out.file(output, "-o")
        r = load_robot(robot) if robot else None
        m = read_three_smr(smr_file, n_joints=r.n_joints if r else None,
                           joint_types=r.model.joint_types if r else None, angle_unit=angle_unit,
                           joint_names=_joint_names(r))
        columns = write_measurements(dest, m)
    console.print(f"wrote {m.n_poses} full poses to {output}{replaced(out)} — {columns}; target frame "
                  "(origin p1, x → p2) in the tracker frame", highlight=False, markup=False)


@import_grp.command("bag")
@click.argument("bag", type=click.Path())
@click.option("--joints", "topic", required=True, metavar="TOPIC",
              help="the sensor_msgs/JointState topic, e.g. /joint_states")
@click.option("--measurements", "measurement_file", required=True, type=click.Path(dir_okay=False),
              help="the measured poses: a time column (t, time, stamp or timestamp; s, the bag's clock), x, y, z "
                   "(mm), optionally qw..qz, sigma_p, sigma_r, name")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="MEAS.csv to write")
@click.option("--robot", required=True, help="the robot: its joint names pick the message's entries")
@click.option("--max-skew-ms", type=float, default=5.0, show_default=True,
              help="largest time between a row and the nearest JointState it takes, ms")
@click.option("--joint-names", default=None, metavar="NAME,...",
              help="the bag's names of the robot's joints 1..N, in order (default: the robot's joint names)")
@click.option("--clock", type=LibraryChoice(_clocks), default="header", show_default=True,
              help="a message's time: its header stamp, or the time the bag recorded it")
@XACRO_ARG
def import_bag_cmd(bag, topic, measurement_file, output, robot, max_skew_ms, joint_names, clock):
    """Joint angles from a ROS 1 or ROS 2 bag paired by time with measured poses.

    Each row of --measurements takes the JointState on TOPIC nearest to its time, if it is within
    --max-skew-ms (no interpolation); rows without one are left out and listed. Needs rosbags:
    pip install 'kincal[bag]'. Details: docs/file-formats.md.
    """
    from ..io.bag import import_bag
    from ..io.measurements import write_measurements

    names = None
    if joint_names is not None:
        names = [n.strip() for n in joint_names.split(",")]
        if not all(names):
            fail(f"--joint-names {joint_names!r}: give the names separated by commas, none empty")
    with Outputs(inputs=[bag, measurement_file, robot]) as out:
        dest = out.file(output, "-o")
        r = load_robot(robot)
        result = import_bag(bag, topic, measurement_file, r, max_skew_ms, names, clock)
        m = result.measurements
        columns = write_measurements(dest, m)
    for line in result.warnings():
        warn(line)
    skew = abs(result.skew_ms).max()
    console.print(f"wrote {m.n_poses} {'full' if m.full_pose else 'position-only'} poses to {output}{replaced(out)} "
                  f"(joints from {result.n_messages} JointState messages on {topic}, largest skew {skew:.3f} ms; "
                  f"q1..q{r.n_joints} = {', '.join(names or r.joint_names)}) — {columns}",
                  highlight=False, markup=False)


@import_grp.command("images")
@click.argument("joints_file", type=click.Path(dir_okay=False))
@click.argument("images", nargs=-1, type=click.Path())
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="the camera data file to write (q1..qN, u_px, v_px, marker[, sigma_px])")
@click.option("--markers-out", required=True, type=click.Path(dir_okay=False),
              help="MARKERS.csv to write: the board's corners (id, x, y, z mm, board frame)")
@click.option("--board", "kind", required=True, type=LibraryChoice(_boards), help="the board photographed")
@click.option("--squares", required=True, metavar="COLSxROWS",
              help="squares across x down (markers for an ArUco grid), e.g. 9x6")
@click.option("--square-mm", required=True, type=float,
              help="side of a square, mm (ArUco grid: the pitch from one marker to the next)")
@click.option("--marker-mm", type=float, default=None, help="side of a marker, mm (charuco, aruco)")
@click.option("--dictionary", type=LibraryChoice(_dictionaries), default="DICT_4X4_50", show_default=True,
              metavar="DICT_NxN_K",
              help="the markers' OpenCV dictionary (charuco, aruco)")
@click.option("--legacy-charuco", is_flag=True, help="a ChArUco board made by OpenCV before 4.6")
@click.option("--sigma-px", type=float, default=None, help="write this sigma_px (px) on every row")
@click.option("--camera-out", type=click.Path(dir_okay=False), default=None,
              help="also calibrate the camera (OpenCV calibrateCamera) and write CAMERA.yaml")
@click.option("--mounting", type=LibraryChoice(_mountings), default=None,
              help="for --camera-out: world (a fixed camera sees the board on the flange) or flange (the camera "
                   "on the flange sees a fixed board)")
@click.option("--robot", default=None, help="check the joint count against this robot")
@XACRO_ARG
def import_images_cmd(joints_file, images, output, markers_out, kind, squares, square_mm, marker_mm, dictionary,
                      legacy_charuco, sigma_px, camera_out, mounting, robot):
    """Photographs of a checkerboard, ChArUco or ArUco board, one per pose, joined with a joint file.

    JOINTS_FILE has q1..qN and, optionally, an 'image' column naming each row's photograph
    (relative to the joints file's folder, or matched by file name among IMAGES). Without it,
    its rows are the IMAGES in the order given (a folder's images sorted by name). Needs OpenCV:
    pip install 'kincal[images]'.
    """
    from ..io.images import Board, calibrate_intrinsics, import_images, opencv, parse_squares

    if sigma_px is not None and not (sigma_px > 0 and sigma_px < float("inf")):
        fail(f"--sigma-px {sigma_px!r} is not a positive number of pixels")
    if camera_out is not None and mounting is None:
        fail("--camera-out needs --mounting world or flange: a camera file says where the camera is")
    cols, rows = parse_squares(squares)
    board = Board(kind, cols, rows, square_mm, marker_mm, dictionary, legacy_charuco)
    opencv()
    with Outputs(inputs=[joints_file, *images, robot]) as out:
        dest = out.file(output, "-o")
        dest_markers = out.file(markers_out, "--markers-out")
        dest_camera = out.file(camera_out, "--camera-out") if camera_out else None
        r = load_robot(robot) if robot else None
        result = import_images(joints_file, images, board, n_joints=r.n_joints if r else None,
                               joint_names=_joint_names(r))
        camera_line = _write_images(result, dest, dest_markers, dest_camera, mounting, sigma_px,
                                    calibrate_intrinsics, camera_out)
    for line in result.warnings():
        warn(line)
    seen = len({int(i) for d in result.detections for i in d.ids})
    console.print(f"wrote {result.n_sightings} corner sightings from {len(result.detections)} images to "
                  f"{output}{replaced(out)} (joined by {result.joined_by}); {board.n_corners} corners of the "
                  f"{kind} board ({seen} seen) to {markers_out}" + camera_line,
                  highlight=False, markup=False)


def _write_images(result, dest, dest_markers, dest_camera, mounting, sigma_px, calibrate_intrinsics,
                  camera_name) -> str:
    """Write the outputs of ``import images``; returns the camera file's part of the summary."""
    from ..instruments.camera import Camera
    from ..io.camera import camera_text
    from ..io.images import write_image_observations, write_markers

    write_image_observations(dest, result, sigma_px)
    write_markers(dest_markers, result.board)
    if dest_camera is None:
        return ""
    k, rms = calibrate_intrinsics(result)
    camera = Camera(k, mounting, *result.image_size)
    views = sum(len(d.ids) >= 6 for d in result.detections)
    with open(dest_camera, "w", encoding="utf-8") as fh:
        fh.write(camera_text(camera, f"OpenCV calibrateCamera on {views} photographs: RMS reprojection "
                                     f"{rms:.3f} px"))
    return f"; camera intrinsics (fx {k[0]:.1f} px, RMS {rms:.3f} px over {views} images) to {camera_name}"
