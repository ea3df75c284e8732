"""ISO 9283 path characteristics (clause 8 as read here; docs/iso9283.md): path accuracy AT and
path repeatability RT of a measured path.

The command path is a straight line or a circle in the test cube's diagonal plane at the test
orientation. The attained path of each cycle is a stream of measured positions (the tracker's
samples, not synchronised with the controller). At each of m calculation points along the command
path, the plane through the point normal to the path cuts every cycle's attained path (the
crossing nearest the point is taken); over the n cycles those crossings have a barycentre:

* AT_p = max over the points of |barycentre − command point|;
* RT_p = max over the points of l̄ + 3·S_l, with l the crossings' distances to their barycentre.

Where the stream carries orientations (a 6-DoF probe), the attained orientation at a crossing is
interpolated between the two samples around it (along the geodesic), and with the angles a, b, c
of :func:`kincal.iso9283.metrics.orientation_angles` (differences to the command wrapped to
±π):

* AT_a = max over the points of |mean over the cycles of (a_j − a_c)| (likewise b, c);
* RT_a = max over the points of 3·S_a, S_a the sample standard deviation of the a_j there.

Frames: everything in the robot's base frame, mm, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import KincalInputError
from ..io.columns import simple_columns
from ..io.table import parse_groups, read_table
from ..kinematics.ik import solve_ik
from ..kinematics.transforms import exp_so3, inv_T, log_so3, make_T, quat_to_matrix
from ..robots.workspace import FLOOR_MM, arm_clear
from .metrics import orientation_angles, wrap_angle
from .plan import CORNER_SIGNS, DISTANCE_PAIR, IK_MAX_ITER, IK_TOL_MM, IK_TOL_RAD, Cube, Plan, reach_positions

__all__ = ["CALCULATION_POINTS", "CIRCLE_RADIUS_FRACTION", "MAX_CROSSING_MM", "MAX_PATH_STEP_DEG", "PATH_KINDS",
           "PathCharacteristics", "PathStream", "TestPath", "evaluate_path", "make_path_plan", "path_characteristics",
           "QUATERNION_NORM_TOL", "plane_crossing", "read_path_samples", "read_path_stream", "test_path"]

#: Calculation points along the command path.
CALCULATION_POINTS = 100
#: Radius of the circular test path as a fraction of the cube's side (80 % of the side across,
#: centred on P1, in the test plane: as read here, unconfirmed).
CIRCLE_RADIUS_FRACTION = 0.4
#: The test paths.
PATH_KINDS = ("line", "circle")
#: Largest change of a revolute joint between neighbouring points of a planned path, degrees: more
#: is a branch change the controller's interpolation would not make.
MAX_PATH_STEP_DEG = 10.0
#: A crossing farther than this from its calculation point (mm) is another part of the path (the far
#: side of a circle, a gap where a cycle's stream starts and ends), not the attained point.
MAX_CROSSING_MM = 10.0


@dataclass(frozen=True, eq=False)
class TestPath:
    """A command path, base frame, mm: ``kind`` "line" (``start`` to ``end``) or "circle"
    (``centre``, unit ``u`` and ``v`` spanning its plane, ``radius``); ``rotation`` the target's
    orientation along it (base_R_target)."""

    __test__ = False  # not a pytest class, despite its name

    kind: str
    rotation: np.ndarray
    start: np.ndarray | None = None
    end: np.ndarray | None = None
    centre: np.ndarray | None = None
    u: np.ndarray | None = None
    v: np.ndarray | None = None
    radius: float = 0.0

    @property
    def length(self) -> float:
        """Path length, mm."""
        if self.kind == "line":
            return float(np.linalg.norm(self.end - self.start))
        return float(2.0 * np.pi * self.radius)

    def sample(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """``m`` points (m, 3) evenly spaced along the path (a line: both ends included; a circle:
        one turn from its start) and the unit tangents there (m, 3)."""
        if self.kind == "line":
            t = np.linspace(0.0, 1.0, m)
            d = self.end - self.start
            return self.start + t[:, None] * d, np.repeat((d / np.linalg.norm(d))[None], m, axis=0)
        phi = np.linspace(0.0, 2.0 * np.pi, m, endpoint=False)
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        return self.centre + self.radius * (c * self.u + s * self.v), -s * self.u + c * self.v

    def targets(self, m: int) -> np.ndarray:
        """base_T_target (m, 4, 4) at :meth:`sample`'s points."""
        return make_T(np.repeat(self.rotation[None], m, axis=0), self.sample(m)[0])


def test_path(cube: Cube, kind: str) -> TestPath:
    """The line from P2 to P4 (the diagonal of the distance test) or the circle of radius
    :data:`CIRCLE_RADIUS_FRACTION` × side about P1, both in the test plane C1–C2–C7–C8, at the
    cube's test orientation. ValueError for another ``kind``."""
    if kind == "line":
        pos = cube.positions()
        return TestPath("line", np.asarray(cube.rotation, float), start=pos[DISTANCE_PAIR[0]],
                        end=pos[DISTANCE_PAIR[1]])
    if kind == "circle":
        u = CORNER_SIGNS[0] - CORNER_SIGNS[1]  # C1 − C2: the base's y
        v = CORNER_SIGNS[0] - CORNER_SIGNS[7]  # C1 − C8: x + z
        return TestPath("circle", np.asarray(cube.rotation, float), centre=np.asarray(cube.centre, float),
                        u=u / np.linalg.norm(u), v=v / np.linalg.norm(v), radius=CIRCLE_RADIUS_FRACTION * cube.side)
    raise ValueError(f"unknown test path {kind!r}; known: {', '.join(PATH_KINDS)}")


test_path.__test__ = False  # not a pytest function, despite its name


def _crossing(path_xyz: np.ndarray, point: np.ndarray, normal: np.ndarray, max_mm: float):
    """(crossing (3,), segment index k, weight w in [0, 1]) of the crossing of ``path_xyz`` with the
    plane nearest ``point``; (NaN (3,), −1, NaN) where none lies within ``max_mm``."""
    s = (path_xyz - point) @ normal
    k = np.flatnonzero(((s[:-1] <= 0.0) & (s[1:] > 0.0)) | ((s[:-1] >= 0.0) & (s[1:] < 0.0)))
    if len(k) == 0:
        return np.full(3, np.nan), -1, np.nan
    w = s[k] / (s[k] - s[k + 1])
    x = path_xyz[k] + w[:, None] * (path_xyz[k + 1] - path_xyz[k])
    d = np.linalg.norm(x - point, axis=1)
    i = int(np.argmin(d))
    if d[i] > max_mm:
        return np.full(3, np.nan), -1, np.nan
    return x[i], int(k[i]), float(w[i])


def plane_crossing(path_xyz: np.ndarray, point: np.ndarray, normal: np.ndarray,
                   max_mm: float = MAX_CROSSING_MM) -> np.ndarray:
    """Where the polyline ``path_xyz`` (k, 3) crosses the plane through ``point`` with unit
    ``normal``, the crossing nearest ``point`` (3,); NaN where it does not cross within ``max_mm``."""
    return _crossing(path_xyz, point, normal, max_mm)[0]


@dataclass(frozen=True, eq=False)
class PathCharacteristics:
    """AT_p and RT_p (mm), their values at each calculation point used (m,), the cycles ``n``, and
    ``missed``: calculation points left out because some cycle's path does not cross their plane.

    With orientations: ``AT_abc``, ``RT_abc`` (3,) rad, the path orientation accuracy and
    repeatability AT_a, AT_b, AT_c and RT_a, RT_b, RT_c, and their values at each point used,
    ``at_abc``, ``rt_abc`` (m, 3) rad; None for a position-only stream. ``barycentre`` (m, 3) mm,
    the crossings' barycentre at each point used, and ``used`` (M,) bool, which of the command's
    points were used."""

    AT_p: float
    RT_p: float
    at: np.ndarray
    rt: np.ndarray
    n: int
    missed: int
    AT_abc: np.ndarray | None = None
    RT_abc: np.ndarray | None = None
    at_abc: np.ndarray | None = None
    rt_abc: np.ndarray | None = None
    barycentre: np.ndarray | None = None
    used: np.ndarray | None = None


def path_characteristics(cycles, command: np.ndarray, tangents: np.ndarray, rotations=None,
                         command_R: np.ndarray | None = None) -> PathCharacteristics:
    """AT_p and RT_p of the attained paths ``cycles`` (a sequence of (k_j, 3) arrays, one per cycle,
    base frame, mm) against the command points (m, 3) with unit tangents (m, 3).

    ``rotations`` (a sequence of (k_j, 3, 3) attained orientations, one per cycle, sample for
    sample) with ``command_R`` (m, 3, 3), the command orientations at the points, add the
    orientation characteristics AT_a … RT_c.

    Raises ValueError with fewer than 2 cycles, or when no calculation plane is crossed by every cycle.
    """
    cycles = [np.asarray(c, float) for c in cycles]
    if len(cycles) < 2:
        raise ValueError("a path repeatability needs at least 2 cycles")
    hits = [[_crossing(c, p, t, MAX_CROSSING_MM) for p, t in zip(command, tangents)] for c in cycles]
    X = np.array([[h[0] for h in row] for row in hits])  # (n, m, 3)
    ok = np.isfinite(X).all(axis=(0, 2))
    if not ok.any():
        raise ValueError("no calculation plane is crossed by every cycle: is the measured path the command path's?")
    X, command = X[:, ok], np.asarray(command, float)[ok]
    bary = X.mean(axis=0)
    at = np.linalg.norm(bary - command, axis=1)
    lengths = np.linalg.norm(X - bary, axis=2)
    rt = lengths.mean(axis=0) + 3.0 * lengths.std(axis=0, ddof=1)
    orient = {}
    if rotations is not None and command_R is not None:
        idx = np.flatnonzero(ok)
        R = np.empty((len(cycles), len(idx), 3, 3))
        for j, (Rc, row) in enumerate(zip(rotations, hits)):
            Rc = np.asarray(Rc, float)
            k = np.array([row[i][1] for i in idx])
            w = np.array([row[i][2] for i in idx])
            # Along the geodesic from sample k to sample k + 1, the fraction w of the way.
            step = log_so3(np.swapaxes(Rc[k], -1, -2) @ Rc[k + 1])
            R[j] = Rc[k] @ exp_so3(w[:, None] * step)
        d = wrap_angle(orientation_angles(R) - orientation_angles(np.asarray(command_R, float)[ok])[None])  # (n, m, 3)
        at_abc, rt_abc = np.abs(d.mean(axis=0)), 3.0 * d.std(axis=0, ddof=1)
        orient = {"AT_abc": at_abc.max(axis=0), "RT_abc": rt_abc.max(axis=0), "at_abc": at_abc, "rt_abc": rt_abc}
    return PathCharacteristics(AT_p=float(at.max()), RT_p=float(rt.max()), at=at, rt=rt, n=len(cycles),
                               missed=int((~ok).sum()), barycentre=bary, used=ok, **orient)


def _centred_turns(robot, q: np.ndarray) -> np.ndarray:
    """``q`` (controller joints) with every revolute joint whose range spans more than a turn moved
    by whole turns to the value nearest the middle of its range: the same pose, the most room on
    both sides (a wrist at 260° of ±270° has 10° left one way, at −100° 170° both ways)."""
    q = np.array(q, float)
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    rev = np.array([t == "R" for t in robot.model.joint_types]) & robot.controller.is_identity
    turns = np.round(((lo + hi) / 2.0 - q) / (2.0 * np.pi))
    wide = rev & (hi - lo > 2.0 * np.pi)
    q[wide] += 2.0 * np.pi * turns[wide]
    return np.clip(q, lo, hi)


def make_path_plan(robot, cube: Cube, kind: str, points: int = CALCULATION_POINTS, seed: int = 0,
                   floor_mm: float | None = FLOOR_MM, keep_out=()) -> Plan:
    """The command path of ``kind`` (:func:`test_path`) as ``points`` controller joint sets along it
    (one cycle; ``pose_id`` the kind), solved on the nominal model as a controller interpolates a
    Cartesian path: each point from the previous one, starting from P1's solution, so the whole
    path is on one arm branch, above ``floor_mm`` and out of ``keep_out``. ValueError (naming the
    point) where the arm cannot follow it."""
    path = test_path(cube, kind)
    q_at = reach_positions(robot, cube, seed, floor_mm, keep_out)
    T = path.targets(points)
    # Every point from P1's solution (the cube's branch), then each again from its neighbour's: the
    # path is followed on one branch without a joint jump, as a controller's interpolation would.
    res = solve_ik(robot.model, T, np.repeat(_centred_turns(robot, q_at["P1"])[None], points, axis=0),
                   limits=robot.limits,
                   joint_map=robot.controller, tol_mm=IK_TOL_MM, tol_rad=IK_TOL_RAD, max_iter=IK_MAX_ITER)
    q = res.q
    ok = res.ok & arm_clear(robot, q, floor_mm, keep_out)
    rev = np.array([t == "R" for t in robot.model.joint_types])
    closed = kind == "circle"
    step = np.abs(np.diff(np.concatenate([q, q[:1]]) if closed else q, axis=0))[:, rev]
    jump = step.max(axis=1, initial=0.0) > np.deg2rad(MAX_PATH_STEP_DEG)
    # jump[k]: between point k and the next (the last to the first on a closed path): blame the later one.
    into = np.concatenate([jump[-1:], jump[:-1]]) if closed else np.concatenate([[False], jump])
    bad = np.flatnonzero(~ok | into)
    if len(bad):
        k = int(bad[0])
        raise ValueError(f"the {kind} test path leaves the reach of {robot.name} at point {k + 1} of {points} "
                         f"({np.round(T[k, :3, 3], 1).tolist()} mm): a joint limit or jump, the floor or a keep-out "
                         "box — choose a smaller cube or another test orientation")
    return Plan(cube=cube, pose_id=(kind,) * points, cycle=np.ones(points, dtype=np.int64),
                approach_from=("",) * points, q=q, T=T)


def _tangents(points: np.ndarray, closed: bool) -> np.ndarray:
    """Unit tangents (m, 3) of a sampled path by central differences (around the loop when ``closed``)."""
    d = np.roll(points, -1, axis=0) - np.roll(points, 1, axis=0) if closed else np.gradient(points, axis=0)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def evaluate_path(position_tracker: np.ndarray, cycle: np.ndarray, command_mm: np.ndarray, kind: str,
                  tracker_T_base, quaternion_tracker: np.ndarray | None = None,
                  command_R: np.ndarray | None = None, frame_T_base=None) -> dict:
    """AT / RT of a measured path stream against the command path of the measured target.

    Parameters
    ----------
    position_tracker : (N, 3) array
        Measured target positions, tracker frame, mm, in time order within each cycle.
    cycle : (N,) int array
        Cycle of each sample (1 … n).
    command_mm : (m, 3) array
        The target's command path at the calculation points, base frame, mm.
    kind : str
        "line" or "circle" (a circle is closed).
    tracker_T_base : (4, 4) array
        Places the base frame in the tracker's.
    quaternion_tracker : (N, 4) array, optional
        Measured target orientations (qw, qx, qy, qz), tracker frame; with ``command_R`` the
        orientation characteristics are computed.
    command_R : (m, 3, 3) array, optional
        The target's command orientations at the calculation points, base frame.
    frame_T_base : (4, 4) array, optional
        The robot base in the frame the results are stated in (the cell's world:
        ``Calibration.frame_T_base("world")``); default the base frame itself. The measurements and
        the command are carried into it: AT_p and RT_p do not depend on it, the positions and the
        angles a, b, c (hence AT_a … RT_c) are that frame's.

    Returns
    -------
    dict
        ``AT_p_mm``, ``RT_p_mm``, ``n`` (cycles), ``calculation_points`` (used), ``missed_points``,
        per point ``AT_mm``, ``RT_mm``, ``command_mm`` and ``barycentre_mm`` (base frame, or
        ``frame_T_base``'s), and
        ``orientation`` (bool). With orientations: ``AT_a_deg`` … ``RT_c_deg`` and per point
        ``AT_abc_deg``, ``RT_abc_deg``; without them ``orientation_note`` says so.
    """
    base_T_tracker = inv_T(np.asarray(tracker_T_base, float))
    command_mm = np.asarray(command_mm, float)
    if frame_T_base is not None:  # "base" below: the frame the results are stated in
        F = np.asarray(frame_T_base, float)
        base_T_tracker = F @ base_T_tracker
        command_mm = command_mm @ F[:3, :3].T + F[:3, 3]
        command_R = None if command_R is None else F[:3, :3] @ np.asarray(command_R, float)
    p = np.asarray(position_tracker, float) @ base_T_tracker[:3, :3].T + base_T_tracker[:3, 3]
    cycle = np.asarray(cycle)
    sel = [cycle == c for c in np.unique(cycle)]
    with_orientation = quaternion_tracker is not None and command_R is not None
    rotations = None
    if with_orientation:
        R = base_T_tracker[:3, :3] @ quat_to_matrix(np.asarray(quaternion_tracker, float))
        rotations = [R[s] for s in sel]
    pc = path_characteristics([p[s] for s in sel], command_mm, _tangents(command_mm, closed=kind == "circle"),
                              rotations, command_R)
    out = {"AT_p_mm": pc.AT_p, "RT_p_mm": pc.RT_p, "n": pc.n, "calculation_points": len(command_mm) - pc.missed,
           "missed_points": pc.missed, "AT_mm": pc.at.tolist(), "RT_mm": pc.rt.tolist(),
           "command_mm": command_mm[pc.used].tolist(), "barycentre_mm": pc.barycentre.tolist(),
           "orientation": with_orientation}
    if with_orientation:
        for name, v in (("AT", pc.AT_abc), ("RT", pc.RT_abc)):
            out.update({f"{name}_{a}_deg": float(np.degrees(x)) for a, x in zip("abc", v)})
        out["AT_abc_deg"] = np.degrees(pc.at_abc).tolist()
        out["RT_abc_deg"] = np.degrees(pc.rt_abc).tolist()
    else:
        out["orientation_note"] = ("position-only stream (no qw, qx, qy, qz): the path orientation "
                                   "characteristics AT_a … RT_c are not computed")
    return out


@dataclass(frozen=True, eq=False)
class PathStream:
    """A measured path stream: ``position`` (N, 3) mm and ``quaternion`` (N, 4) (qw, qx, qy, qz, unit;
    None for a position-only stream), tracker frame, and the ``cycle`` (N,) of each sample."""

    position: np.ndarray
    cycle: np.ndarray
    quaternion: np.ndarray | None = None


#: Largest departure of a stream's quaternion from unit length accepted (a rounding, not another unit).
QUATERNION_NORM_TOL = 1e-3


def read_path_samples(path) -> PathStream:
    """A measured path stream: ``cycle`` and ``x, y, z`` (tracker frame, mm) columns, and the target's
    orientation ``qw, qx, qy, qz`` where the probe measures it (a 6-DoF probe); rows in time order
    within each cycle; any other column (joints, σ) is ignored.

    Raises
    ------
    KincalInputError
        A missing column, a cell that is not a finite number, a cycle that is not a positive whole
        number, fewer than 2 cycles or a cycle of fewer than 3 samples, some but not all of the
        quaternion columns, a quaternion that is not of unit length — naming file, line, column.
    """
    table = read_table(path)
    cols = simple_columns(table)
    missing = [k for k in ("cycle", "x", "y", "z") if k not in cols]
    if missing:
        raise KincalInputError(f"missing required column {missing[0]} (a path stream has cycle, x, y, z)",
                               file=table.file, row=table.header_line, column=missing[0],
                               hint="write the tracker's stream of each cycle with its cycle number and the "
                                    "target's position in mm (tracker frame)")
    qkeys = ("qw", "qx", "qy", "qz")
    have_q = [k for k in qkeys if k in cols]
    if have_q and len(have_q) < 4:
        absent = next(k for k in qkeys if k not in cols)
        raise KincalInputError(f"the stream has {', '.join(have_q)} but no {absent}: an orientation needs all four "
                               "of qw, qx, qy, qz", file=table.file, row=table.header_line, column=absent,
                               hint="add the missing quaternion column, or drop the others for a position-only "
                                    "stream")
    xyz, cyc, quat = parse_groups(table, table.records, [cols[k] for k in "xyz"], [cols["cycle"]],
                                  [cols[k] for k in qkeys] if have_q else None)
    cyc = cyc[:, 0]
    bad = np.flatnonzero((cyc < 1) | (cyc != np.round(cyc)))
    if len(bad):
        raise KincalInputError(f"cycle {cyc[bad[0]]:g} is not a positive whole number", file=table.file,
                               row=table.records[int(bad[0])][0], column=cols["cycle"].name,
                               hint="number the cycles 1, 2, … n")
    if quat is not None:
        norm = np.linalg.norm(quat, axis=1)
        off = np.flatnonzero(np.abs(norm - 1.0) > QUATERNION_NORM_TOL)
        if len(off):
            i = int(off[0])
            raise KincalInputError(f"the quaternion has length {norm[i]:.6g}, not 1", file=table.file,
                                   row=table.records[i][0], column=cols["qw"].name,
                                   hint="write the target's orientation as a unit quaternion qw, qx, qy, qz")
        quat = quat / norm[:, None]
    cyc = cyc.astype(np.int64)
    counts = {int(c): int((cyc == c).sum()) for c in np.unique(cyc)}
    if len(counts) < 2:
        raise KincalInputError(f"the stream has {len(counts)} cycle(s); a path repeatability needs at least 2 "
                               "(ISO 9283 prescribes 10)", file=table.file, column=cols["cycle"].name)
    short = next((c for c, k in counts.items() if k < 3), None)
    if short is not None:
        raise KincalInputError(f"cycle {short} has {counts[short]} sample(s); a path needs the tracker's stream "
                               "along it", file=table.file, column=cols["cycle"].name)
    return PathStream(position=xyz, cycle=cyc, quaternion=quat)


def read_path_stream(path) -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, 3) mm, cycles (N,) int) of :func:`read_path_samples` (its checks included)."""
    s = read_path_samples(path)
    return s.position, s.cycle
