"""The 3D scene of a calibration, a measurement file or a plan: plain numpy geometry, no plotting library.

A :class:`Scene` is a list of layers — polylines (:class:`Lines`) and markers (:class:`Points`) —
in the **robot base frame** (mm), plus the arm's stick figure at each pose it can be shown in
(:class:`ArmPoses`). :mod:`kincal.report.view3d` turns a scene into an interactive HTML page; the
builders here know nothing of it, so they are tested (and could be drawn by any library) on
arrays alone.

The stick figure joins the robot base origin, the origin of each joint's frame (the point of the
joint axis the model's frame sits on: :meth:`kincal.kinematics.chain.Chain.joint_frames`), the
flange and the target (the model's tool point). For a DH-family model a frame's origin may lie
off the casting (on the common normal), so the figure shows the kinematic chain, not the shape of
the links.

Residual colours are the norm of measured − predicted position (mm): after calibration for a
calibration with its measurements, with the nominal geometry and least-squares rig frames
(:func:`kincal.calibration.identify.fit_rig`, as ``calibrate``'s "before") for measurements of a robot that is not a
calibration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..calibration.identify import error_statistics, fit_rig
from ..iso9283.plan import CORNER_FRACTION, CORNER_SIGNS, POSITION_CORNERS, Cube
from ..kinematics.transforms import inv_T
from .arm_meshes import cylinder_link_meshes, urdf_link_meshes

__all__ = ["ARM_DRAWINGS", "ArmPoses", "ArmShape", "Lines", "Points", "Scene", "calibration_scene", "iso_cube",
           "iso_path_scene", "iso_plan_scene", "iso_result_scene", "measurement_scene", "plan_scene"]

#: How the arm can be drawn (``kincal view --arm``): name → the scene builders' ``meshes`` argument.
ARM_DRAWINGS = {"mesh": True, "cylinders": "cylinders", "stick": False}

#: Most poses the arm's pose slider offers (evenly spaced over a longer file).
MAX_ARM_POSES = 120

_ARM = "#34495e"
_TRACKER = "#c0392b"
_CUBE = "#8e44ad"


@dataclass(frozen=True, eq=False)
class Lines:
    """Polylines: ``points`` (M, 3) mm, a row of NaN between two polylines."""

    name: str
    points: np.ndarray
    color: str = _ARM
    width: float = 4.0
    visible: bool = True  # False: listed in the legend, shown when clicked


@dataclass(frozen=True, eq=False)
class Points:
    """Markers at ``points`` (P, 3) mm; coloured by ``values`` (P,) on a scale titled ``unit`` when given."""

    name: str
    points: np.ndarray
    values: np.ndarray | None = None
    unit: str = ""
    text: tuple = ()  # one hover label per point (or none)
    color: str = "#1f77b4"
    size: float = 4.0
    symbol: str = "circle"
    visible: bool = True
    labels: bool = False  # write ``text`` beside the markers (few points only)


@dataclass(frozen=True, eq=False)
class ArmPoses:
    """The stick figure at ``K`` poses: ``points`` (K, S, 3) mm, one ``labels`` entry per pose; with a
    tracker, ``sight`` (K, 2, 3) the line of sight from the tracker to the target."""

    points: np.ndarray
    labels: tuple
    sight: np.ndarray | None = None
    meshes: tuple = ()  # the links' own shapes (:class:`~kincal.report.arm_meshes.LinkMesh`), posed at each pose


@dataclass(frozen=True, eq=False)
class Scene:
    """What a 3D view shows: ``layers`` (:class:`Lines`, :class:`Points`), the arm's poses, a title and notes."""

    title: str
    layers: list = field(default_factory=list)
    arm: ArmPoses | None = None
    notes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)  # what could not be drawn (a URDF mesh not found, ...)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Smallest and largest coordinate (3,) of everything drawn, mm."""
        pts = [lay.points.reshape(-1, 3) for lay in self.layers]
        if self.arm is not None:
            pts.append(self.arm.points.reshape(-1, 3))
            if self.arm.sight is not None:
                pts.append(self.arm.sight.reshape(-1, 3))
            for m in self.arm.meshes:  # the corners of each mesh's box at every pose
                lo, hi = m.vertices.min(axis=0), m.vertices.max(axis=0)
                box = np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]]
                                for i in (0, 1) for j in (0, 1) for k in (0, 1)])
                pts.append((box @ m.poses[:, :3, :3].transpose(0, 2, 1) + m.poses[:, None, :3, 3]).reshape(-1, 3))
        allp = np.concatenate(pts) if pts else np.zeros((1, 3))
        allp = allp[np.isfinite(allp).all(axis=1)]
        if not len(allp):
            allp = np.zeros((1, 3))
        return allp.min(axis=0), allp.max(axis=0)


# ----------------------------------------------------------------------------------------------
# Pieces
# ----------------------------------------------------------------------------------------------


def _polylines(parts) -> np.ndarray:
    """Join (k_i, 3) arrays into one (M, 3) array, a NaN row between two parts."""
    gap = np.full((1, 3), np.nan)
    out = []
    for p in parts:
        if out:
            out.append(gap)
        out.append(np.asarray(p, float).reshape(-1, 3))
    return np.concatenate(out) if out else np.zeros((0, 3))


def stick_points(model, q_model) -> np.ndarray:
    """The stick figure of ``model`` (frame of its FK) at joint values ``q_model`` (N, n): (N, n + 3, 3) mm.

    Base origin, each joint frame's origin, the flange and the tool point.
    """
    q = np.atleast_2d(np.asarray(q_model, float))
    frames = model.chain.joint_frames(q)  # (N, n, 4, 4)
    T = model.fk(q)
    flange = T @ inv_T(model.tool)
    origin = np.broadcast_to(np.zeros(3), (len(q), 1, 3))
    return np.concatenate([origin, frames[:, :, :3, 3], flange[:, None, :3, 3], T[:, None, :3, 3]], axis=1)


def _axis_segments(model, q_model, length: float) -> np.ndarray:
    """Each joint's axis at ``q_model`` (one pose) as a segment of ``length`` mm centred on the frame origin."""
    F = model.chain.joint_frames(np.atleast_2d(q_model))[0]
    return _polylines([np.stack([f[:3, 3] - 0.5 * length * f[:3, 2], f[:3, 3] + 0.5 * length * f[:3, 2]])
                       for f in F])


def _reach(model) -> float:
    """A length scale of the arm (mm): the distance of the tool point from the base at zero joints, ≥ 100."""
    return max(100.0, float(np.linalg.norm(model.fk(np.zeros((1, model.n_joints)))[0, :3, 3])))


def _pick(n: int, most: int = MAX_ARM_POSES) -> np.ndarray:
    """Indices of at most ``most`` of ``n`` poses, evenly spread, the first and the last included."""
    if n <= most:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, most)).astype(int))


def _home(robot) -> np.ndarray:
    """Controller joints of the pose shown without data: zeros, moved inside the joint limits."""
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    return np.clip(np.zeros(robot.n_joints), lo, hi)


def _arm(model, q_model, labels, tracker=None, shape=None) -> ArmPoses:
    """The arm at each pose; ``shape`` (:class:`ArmShape`) adds the URDF's link meshes (its warnings on it)."""
    pts = stick_points(model, q_model)
    sight = None
    if tracker is not None:
        sight = np.stack([np.broadcast_to(tracker, (len(pts), 3)), pts[:, -1]], axis=1)
    meshes = ()
    if shape is not None and shape.meshes == "cylinders":
        meshes = tuple(cylinder_link_meshes(model, q_model))
    elif shape is not None and shape.meshes:
        got, warnings = urdf_link_meshes(shape.robot, model, q_model, shape.package_paths, shape.face_budget)
        meshes = tuple(got)
        shape.warnings.extend(warnings)
    return ArmPoses(pts, tuple(labels), sight, meshes)


@dataclass(eq=False)
class ArmShape:
    """How the arm is drawn: ``meshes`` — True: the links' URDF visuals (when ``robot`` was read from a URDF)
    besides the stick figure, ``"cylinders"``: a cylinder per link (any robot), False: the stick figure
    alone; ``package_paths`` resolve ``package://`` names. ``warnings`` collects what could not be drawn."""

    robot: object = None
    meshes: bool | str = True
    package_paths: dict | None = None
    face_budget: int | None = None
    warnings: list = field(default_factory=list)


def _shape(robot, meshes, package_paths) -> ArmShape:
    return ArmShape(robot, meshes, package_paths)


def _arm_layers(model, q_model) -> list:
    """The arm's base marker and joint axes at one pose (the stick figure itself is :class:`ArmPoses`)."""
    r = _reach(model)
    return [Lines("joint axes", _axis_segments(model, q_model, 0.15 * r), color="#95a5a6", width=3.0),
            Points("robot base", np.zeros((1, 3)), text=("robot base frame origin",), color=_ARM, size=6.0,
                   symbol="square")]


def _tracker_layers(base_T_tracker: np.ndarray, scale: float) -> list:
    """The tracker head (a marker) and its axes (segments of ``scale`` mm), in the robot base frame."""
    o = base_T_tracker[:3, 3]
    axes = _polylines([np.stack([o, o + scale * base_T_tracker[:3, k]]) for k in range(3)])
    return [Points("tracker", o[None, :], text=("tracker (measurement frame origin)",), color=_TRACKER, size=7.0,
                   symbol="diamond"),
            Lines("tracker axes", axes, color=_TRACKER, width=3.0)]


def _pose_text(rows, values, unit: str, prefix: str = "line") -> tuple:
    return tuple(f"{prefix} {r}: {v:.4f} {unit}" for r, v in zip(rows, values))


def iso_cube(positions: dict) -> Cube | None:
    """The ISO 9283 test cube whose P1 … P5 are ``positions`` (name → (3,) mm, base frame); None when
    they are not the five positions of an axis-parallel cube (to 1e-3 mm)."""
    if not all(k in positions for k in ("P1", *POSITION_CORNERS)):
        return None
    c = np.asarray(positions["P1"], float)
    half = np.abs(np.asarray(positions["P2"], float) - c).max() / (1.0 - 2.0 * CORNER_FRACTION)
    if not np.isfinite(half) or half <= 0:
        return None
    cube = Cube(centre=c, side=2.0 * half, rotation=np.eye(3))
    expected = cube.positions()
    if any(np.abs(expected[k] - np.asarray(positions[k], float)).max() > 1e-3 for k in POSITION_CORNERS):
        return None
    return cube


def _cube_layers(cube: Cube) -> list:
    C = cube.corners
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8)
             if np.count_nonzero(CORNER_SIGNS[i] != CORNER_SIGNS[j]) == 1]
    plane = C[[0, 1, 6, 7, 0]]  # the test plane C1–C2–C7–C8
    pos = cube.positions()
    return [Lines("ISO cube", _polylines([C[[i, j]] for i, j in edges]), color=_CUBE, width=2.0),
            Lines("ISO test plane", plane, color=_CUBE, width=4.0),
            Points("P1 … P5", np.stack(list(pos.values())), text=tuple(pos), color=_CUBE, size=5.0, labels=True)]


# ----------------------------------------------------------------------------------------------
# Scenes
# ----------------------------------------------------------------------------------------------


def _drawing_model(cal):
    """The calibrated chain in the robot base frame (tool = the measured target)."""
    if cal.robot is not None:
        return cal.robot.model
    m = cal.measurement_model  # no rigid base (the paper's T0): take the tracker frame out as it stands
    return m.with_frames(base=np.linalg.inv(cal.tracker_T_base) @ m.base)


def calibration_scene(cal, measurements=None, validation=None, title: str | None = None, meshes: bool = True,
                      package_paths: dict | None = None) -> Scene:
    """The calibrated arm, the tracker and (given) the measured poses coloured by their residual after calibration.

    Parameters
    ----------
    cal : Calibration
        A fresh :func:`~kincal.calibration.calibrate.calibrate` result or a loaded CAL.json.
    measurements, validation : Measurements, optional
        The calibration poses and held-out poses (controller joint readings, tracker frame), as
        given to ``calibrate``.
    title : str, optional
        Default: the robot and method.
    meshes : bool or "cylinders"
        Draw the links' URDF visuals (a robot read from a URDF) besides the stick figure; ``"cylinders"``:
        a cylinder per link instead (any robot); False: the stick figure alone.
    package_paths : dict, optional
        ``package://`` name → directory, for the URDF's mesh files.
    """
    model = _drawing_model(cal)
    robot = cal.robot or cal.nominal_robot
    base_T_tracker = np.linalg.inv(cal.tracker_T_base)
    tracker = base_T_tracker[:3, 3] if cal.base_determined else None
    layers, notes = [], []
    q_show = None
    for label, m in (("calibration poses", measurements), ("validation poses", validation)):
        if m is None:
            continue
        mm = cal.nominal_robot.model_measurements(m)
        after = np.asarray(error_statistics(cal.model, mm, frame=cal.tracker_T_base)["pos_norm"])
        p = (mm.position @ base_T_tracker[:3, :3].T) + base_T_tracker[:3, 3]
        layers.append(Points(f"{label} (residual after)", p, after, "mm", _pose_text(mm.rows, after, "mm"),
                             symbol="circle" if label.startswith("cal") else "diamond", size=4.5))
        if cal.before is not None:
            before = np.asarray(error_statistics(cal.before, mm, frame=cal.tracker_T_base)["pos_norm"])
            layers.append(Points(f"{label} (residual before)", p, before, "mm", _pose_text(mm.rows, before, "mm"),
                                 visible=False, size=4.5))
        if q_show is None:
            q_show, rows = mm.q, mm.rows
        notes.append(f"{label}: {mm.n_poses}, residual after calibration mean {after.mean():.4f} mm, "
                     f"max {after.max():.4f} mm")
    if q_show is None:
        notes.append("no measured poses given: the arm at zero joints "
                     "(kincal view MEAS.csv --robot CAL.json shows them)")
        q_show = np.atleast_2d(robot.to_model_joints(_home(robot)[None, :]))
        labels = ("zero joints",)
    else:
        pick = _pick(len(q_show))
        q_show, labels = q_show[pick], tuple(f"line {r}" for r in np.asarray(rows)[pick])
    layers += _arm_layers(model, q_show[0])
    if tracker is not None:
        layers += _tracker_layers(base_T_tracker, 0.15 * _reach(model))
    else:
        notes.append("the instruments of this calibration do not determine the base frame: no tracker is shown")
    title = title or f"{cal.nominal_robot.name} calibrated ({cal.method}) — robot base frame, mm"
    shape = _shape(cal.nominal_robot, meshes, package_paths)
    return Scene(title, layers, _arm(model, q_show, labels, tracker, shape), notes, shape.warnings)


def measurement_scene(robot, meas, title: str | None = None, meshes: bool = True,
                      package_paths: dict | None = None) -> Scene:
    """Measurements of ``robot`` (its nominal geometry): the tracker registered to them, each pose coloured by
    its residual with the nominal geometry (least-squares rig frames: what calibration starts from)."""
    mm = robot.model_measurements(meas)
    # Tracker frame: base = tracker_T_base, tool = the target; the closed-form start refined by least squares.
    _, model = fit_rig(robot.model, mm, error_model="pose" if mm.full_pose else "position")
    tracker_T_base = model.base @ np.linalg.inv(robot.model.base)
    base_T_tracker = np.linalg.inv(tracker_T_base)
    drawing = model.with_frames(base=robot.model.base)
    res = np.asarray(error_statistics(model, mm, frame=tracker_T_base)["pos_norm"])
    p = (mm.position @ base_T_tracker[:3, :3].T) + base_T_tracker[:3, 3]
    pick = _pick(mm.n_poses)
    layers = [Points("measured poses (residual, nominal arm)", p, res, "mm", _pose_text(mm.rows, res, "mm"),
                     size=4.5)]
    layers += _arm_layers(drawing, mm.q[0]) + _tracker_layers(base_T_tracker, 0.15 * _reach(drawing))
    notes = [f"{mm.n_poses} poses; residual with the nominal geometry and registered rig frames: mean "
             f"{res.mean():.4f} mm, max {res.max():.4f} mm (before calibration)"]
    shape = _shape(robot, meshes, package_paths)
    arm = _arm(drawing, mm.q[pick], tuple(f"line {r}" for r in mm.rows[pick]), base_T_tracker[:3, 3], shape)
    return Scene(title or f"{robot.name}: measurements {meas.source} — robot base frame, mm", layers, arm, notes,
                 shape.warnings)


def plan_scene(robot, q_controller, rows=None, title: str | None = None, meshes: bool = True,
               package_paths: dict | None = None) -> Scene:
    """Planned configurations of ``robot`` (controller joints (N, n)): the target at each, numbered in order."""
    q = robot.to_model_joints(np.atleast_2d(q_controller))
    rows = np.arange(1, len(q) + 1) if rows is None else np.asarray(rows)
    T = robot.model.fk(q)
    order = np.arange(1, len(q) + 1, dtype=float)
    layers = [Points("planned poses (order)", T[:, :3, 3], order, "pose #",
                     tuple(f"pose {k} (line {r})" for k, r in zip(range(1, len(q) + 1), rows)), size=4.5)]
    layers += _arm_layers(robot.model, q[0])
    pick = _pick(len(q))
    shape = _shape(robot, meshes, package_paths)
    arm = _arm(robot.model, q[pick], tuple(f"pose {k + 1}" for k in pick), shape=shape)
    return Scene(title or f"{robot.name}: {len(q)} planned poses — robot base frame, mm", layers, arm,
                 [f"{len(q)} planned configurations; the target of each is the robot file's tool point"],
                 shape.warnings)


def iso_plan_scene(positions, pose_ids, robot=None, q_controller=None, title: str | None = None,
                   meshes: bool = True, package_paths: dict | None = None) -> Scene:
    """An ISO 9283 plan: the test cube, P1 … P5 and each step's target; the arm when ``robot`` and its joints are given.

    Parameters
    ----------
    positions : (N, 3) array
        Target of each step, robot base frame, mm.
    pose_ids : sequence of str
        P1 … P5 of each step.
    robot : Robot, optional
    q_controller : (N, n) array, optional
        The steps' controller joints.
    meshes, package_paths
        As :func:`calibration_scene`.
    """
    positions = np.asarray(positions, float)
    first = {}
    for pid, p in zip(pose_ids, positions):
        first.setdefault(str(pid), p)
    cube = iso_cube(first)
    layers, notes = [], []
    if cube is not None:
        layers += _cube_layers(cube)
        notes.append(f"test cube centre {np.round(cube.centre, 3).tolist()} mm, side {cube.side:.3f} mm")
    else:
        notes.append("P1 … P5 are not the positions of an axis-parallel test cube: no cube drawn")
    steps = np.arange(1, len(positions) + 1, dtype=float)
    layers.append(Points("steps (order)", positions, steps, "step #",
                         tuple(f"step {k}: {pid}" for k, pid in zip(range(1, len(positions) + 1), pose_ids)),
                         size=3.5))
    arm = None
    shape = _shape(robot, meshes, package_paths)
    if robot is not None and q_controller is not None:
        q = robot.to_model_joints(np.atleast_2d(q_controller))
        layers += _arm_layers(robot.model, q[0])
        pick = _pick(len(q))
        arm = _arm(robot.model, q[pick], tuple(f"step {k + 1}: {pose_ids[k]}" for k in pick), shape=shape)
    else:
        notes.append("no robot given: the arm is not shown (kincal view PLAN.csv --robot ROBOT)")
    return Scene(title or f"ISO 9283 plan: {len(positions)} steps — robot base frame, mm", layers, arm, notes,
                 shape.warnings)


def iso_result_scene(result: dict, title: str | None = None) -> Scene:
    """An ISO 9283 pose test's result (RESULT.json of ``kincal iso9283 evaluate``): the test cube and
    P1 … P5 where the commands are its five positions, the command positions, and every cycle's
    attained position coloured by its distance from the command (mm) — "before" and, shown when
    clicked, "after". Robot base frame, mm; the attained points at scale (they lie within a
    millimetre of their command: hover for the distance)."""
    keys = [k for k in ("before", "after") if result.get(k)]
    poses = result["before"]["poses"]
    commands = {p["pose_id"]: np.asarray(p["command_mm"], float) for p in poses}
    cube = iso_cube(commands)
    layers, notes = [], []
    if cube is not None:
        layers += _cube_layers(cube)
        notes.append(f"test cube centre {np.round(cube.centre, 3).tolist()} mm, side {cube.side:.3f} mm")
    else:
        notes.append("the poses are not the five positions of an axis-parallel test cube (a multi-directional run "
                     "has P1, P2, P4 only): no cube drawn")
        layers.append(Points("command poses", np.stack(list(commands.values())), text=tuple(commands),
                             color=_CUBE, size=5.0, labels=True))
    for k in keys:
        pts, dist, text = [], [], []
        for p in result[k]["poses"]:
            d = np.asarray(p["attained_minus_command_mm"], float).reshape(-1, 3)
            pts.append(np.asarray(p["command_mm"], float) + d)
            dist.append(np.linalg.norm(d, axis=1))
            text += [f"{p['pose_id']} cycle {c}: {v:.4f} mm from the command ({k})"
                     for c, v in zip(p["cycles"], dist[-1])]
        layers.append(Points(f"attained, {k}", np.concatenate(pts), np.concatenate(dist), f"mm from command ({k})",
                             tuple(text), size=3.5, visible=k == keys[0]))
    notes.append("the attained positions are drawn at scale, coloured by their distance from the command (mm); "
                 "'after' is listed in the legend (click to show)" if len(keys) > 1 else
                 "the attained positions are drawn at scale, coloured by their distance from the command (mm)")
    return Scene(title or f"ISO 9283 evaluation: {len(poses)} poses, {result.get('cycles', '?')} cycles — robot "
                          "base frame, mm", layers, None, notes)


def iso_path_scene(result: dict, title: str | None = None) -> Scene:
    """An ISO 9283 path test's result (RESULT.json of ``kincal iso9283 evaluate-path``): the command
    path through its calculation points and the crossings' barycentre at each, coloured by AT (mm).
    Robot base frame, mm, at scale."""
    command = np.asarray(result["command_mm"], float)
    bary = np.asarray(result["barycentre_mm"], float)
    at = np.asarray(result["AT_mm"], float)
    path = np.vstack([command, command[:1]]) if result.get("path") == "circle" else command
    layers = [Lines(f"command path ({result.get('path', 'path')})", path, color=_CUBE, width=3.0),
              Points("attained (barycentres of the crossings)", bary, at, "AT mm",
                     tuple(f"point {i + 1}: AT {v:.4f} mm, RT {r:.4f} mm" for i, (v, r) in
                           enumerate(zip(at, result["RT_mm"]))), size=3.5)]
    return Scene(title or f"ISO 9283 {result.get('path', '')} path: {result.get('n', '?')} cycles — robot base "
                          "frame, mm", layers, None,
                 [f"AT_p {result['AT_p_mm']:.4f} mm, RT_p {result['RT_p_mm']:.4f} mm; the barycentres at scale, "
                  "coloured by AT (hover for AT and RT at each calculation point)"])
