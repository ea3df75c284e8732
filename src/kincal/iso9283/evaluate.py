"""A measured ISO 9283 run: read and checked cycle by cycle, then evaluated against command poses.

A run is the measurement CSV (docs/file-formats.md) plus a ``pose_id`` column (P1 … P5) and a
``cycle`` column (1 … n); ``approach_from`` is optional and informative. Frames: the measured
target poses are in the tracker frame; every characteristic is computed in the robot's base frame
(the standard's base coordinate system) after ``base_T_target = inv(tracker_T_base) · tracker_T_target``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compensation.targets import tcp_models
from ..errors import KincalInputError
from ..io.columns import robot_joint_names
from ..io.measurements import measurements_from_table
from ..io.table import name_key, read_table
from ..kinematics.transforms import inv_T
from ..measurements import Measurements
from .conditions import TestConditions, conditions_from_table
from .metrics import (
    MIN_CYCLES,
    distance_characteristics,
    multidirectional_variation,
    orientation_angles,
    pose_characteristics,
)
from .multidirectional import is_motion_step, split_step
from .plan import DISTANCE_PAIR

__all__ = ["IsoRun", "read_run", "check_run", "evaluate_model", "evaluate_run", "FORMAT",
           "SPREAD_LIMIT_MM", "JOINT_SPREAD_LIMIT_DEG", "NO_SCATTER_MM", "COMMANDED_TOL_MM",
           "nominal_in_tracker", "evaluate_with_calibration"]

FORMAT = "kincal-iso9283/1"
#: Largest distance (mm) of one cycle's position from the median of its pose's cycles. A robot
#: returning to one commanded pose scatters by micrometres; millimetres mean a value in other units
#: (m, inch) or a wrong pose_id.
SPREAD_LIMIT_MM = 5.0
#: Largest difference of a commanded joint value from the median of its pose's cycles, degrees
#: (mm for prismatic joints): the same pose is commanded with the same joints every cycle.
JOINT_SPREAD_LIMIT_DEG = 0.5
#: Largest scatter (mm) of a pose's cycles that counts as none: every cycle repeats one position to
#: the last digit written. A measured run never does (a tracker resolves ~1e-3 mm and the arm
#: scatters by micrometres); the commanded plan (``kincal iso9283 plan``'s file) always does.
NO_SCATTER_MM = 1e-9
#: Measured positions closer than this (mm) at every row to the command pose of the row's own joints are
#: the commands themselves.
COMMANDED_TOL_MM = 1e-6
_PLAN_HINT = ("run the plan on the robot and evaluate the tracker's readings of it (pose_id, cycle, q1..qN, x, y, z "
              "…), or 'kincal simulate --iso9283' for a twin's run")


@dataclass(frozen=True, eq=False)
class IsoRun:
    """Measured cycles of an ISO 9283 pose test.

    Attributes
    ----------
    meas : Measurements
        Joint values (controller joints, rad / mm) and measured target poses (tracker frame, mm).
    pose_id : tuple of str
        Test position of each row.
    cycle : (N,) int ndarray
        Cycle number of each row.
    approach_from : tuple of str or None
    step_column : bool
        The file has the ``step`` column of ``kincal iso9283 plan``'s output (named in the error
        when the run turns out to be that plan).
    conditions : TestConditions or None
        The test conditions the file states (its plan's ``load_kg`` … columns), None if not read.
    """

    meas: Measurements
    pose_id: tuple
    cycle: np.ndarray
    approach_from: tuple | None = None
    step_column: bool = False
    conditions: TestConditions | None = None

    @property
    def poses(self) -> list[str]:
        """Test positions in order of first appearance."""
        return list(dict.fromkeys(self.pose_id))

    def test_poses_only(self) -> IsoRun:
        """The run without its motion steps (approach points of the multi-directional test,
        ``…/approach``: moved through, not test poses)."""
        keep = np.array([not is_motion_step(p) for p in self.pose_id], bool)
        if keep.all():
            return self
        idx = np.flatnonzero(keep)
        return IsoRun(meas=self.meas.subset(idx), pose_id=tuple(self.pose_id[i] for i in idx), cycle=self.cycle[idx],
                      approach_from=None if self.approach_from is None else tuple(self.approach_from[i] for i in idx),
                      step_column=self.step_column, conditions=self.conditions)

    def rows_of(self, pose: str) -> np.ndarray:
        """Row indices of ``pose``, ordered by cycle."""
        idx = np.flatnonzero(np.array(self.pose_id) == pose)
        return idx[np.argsort(self.cycle[idx], kind="stable")]


def _text_column(table, key: str, required: bool):

    for i, name in enumerate(table.header):
        if name_key(name) == key.replace("_", ""):
            return i, name
    if required:
        raise KincalInputError(f"missing required column {key} (the ISO 9283 test position of each row)"
                               if key == "pose_id" else f"missing required column {key} (the cycle number of each row)",
                               file=table.file, row=table.header_line, column=key,
                               hint="write the run with 'kincal simulate --iso9283' or add the column "
                                    "(pose_id P1..P5, cycle 1..n)")
    return None


def read_run(path, robot, angle_unit: str = "deg") -> IsoRun:
    """Read an ISO 9283 run file for ``robot`` (joint count and types checked).

    Raises
    ------
    KincalInputError
        Malformed file (see :func:`kincal.io.measurements.read_measurements`), a missing ``pose_id`` or
        ``cycle`` column, an empty pose_id or a cycle that is not a positive integer.
    """

    table = read_table(path)  # read once: the measurements and the pose_id / cycle columns
    meas = measurements_from_table(table, robot.n_joints, robot.model.joint_types, angle_unit,
                                   robot_joint_names(robot))
    i_pose, _ = _text_column(table, "pose_id", True)
    i_cyc, cyc_name = _text_column(table, "cycle", True)
    app = _text_column(table, "approach_from", False)
    ids, cycles = [], []
    for line, fields in table.records:
        pid = fields[i_pose].strip()
        if not pid:
            raise KincalInputError("pose_id is empty", file=table.file, row=line, column=table.header[i_pose],
                                   hint="name the test position of every row (P1 … P5)")
        text = fields[i_cyc].strip()
        if not text.isdigit() or int(text) < 1:
            raise KincalInputError(f"cycle {text!r} is not a positive whole number", file=table.file, row=line,
                                   column=cyc_name, hint="number the cycles 1, 2, … n")
        ids.append(pid)
        cycles.append(int(text))
    approach = None if app is None else tuple(f[app[0]].strip() for _, f in table.records)
    return IsoRun(meas=meas, pose_id=tuple(ids), cycle=np.array(cycles, dtype=np.int64), approach_from=approach,
                  step_column=_text_column(table, "step", False) is not None,
                  conditions=conditions_from_table(table))


def check_run(run: IsoRun, robot, min_cycles: int = MIN_CYCLES) -> int:
    """Check that every pose has the cycles 1 … n once each, n ≥ ``min_cycles``, that no row
    looks like a value in other units, and that the positions scatter (a pose whose cycles all
    repeat one position, :data:`NO_SCATTER_MM`, is a plan of commanded poses, not a measurement). Returns n.

    Raises
    ------
    KincalInputError
        Naming the file, the line and the column of the first problem.
    """
    m = run.meas
    file = m.source
    seen: dict[tuple[str, int], int] = {}
    for i, key in enumerate(zip(run.pose_id, run.cycle.tolist())):
        if key in seen:
            raise KincalInputError(f"pose {key[0]} cycle {key[1]} appears twice (also at line {seen[key]})",
                                   file=file, row=int(m.rows[i]), column="cycle",
                                   hint="each pose is measured once per cycle; fix the cycle number or remove the row")
        seen[key] = int(m.rows[i])
    n = int(run.cycle.max())
    for pose in run.poses:
        have = set(run.cycle[run.rows_of(pose)].tolist())
        missing = [k for k in range(1, n + 1) if k not in have]
        if missing:
            more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
            raise KincalInputError(f"pose {pose} has no cycle {missing[0]}{more}, although the run has cycles "
                                   f"1 … {n}", file=file, column="cycle",
                                   hint="every pose must be measured in every cycle; add the missing rows or "
                                        "remove the incomplete cycles")
    if n < min_cycles:
        raise KincalInputError(f"the run has {n} cycle(s) per pose; ISO 9283 (clause 6.9) prescribes "
                               f"{MIN_CYCLES}" + ("" if min_cycles == MIN_CYCLES else f" (--min-cycles {min_cycles})"),
                               file=file, column="cycle",
                               hint=f"measure {MIN_CYCLES} cycles, or pass --min-cycles for a shorter test that "
                                    "does not conform to the standard")
    if n < 2:
        raise KincalInputError("a repeatability needs at least 2 cycles per pose", file=file, column="cycle")
    qm = robot.to_model_joints(m.q)
    rev = np.array([t == "R" for t in robot.model.joint_types])
    for pose in run.poses:
        idx = run.rows_of(pose)
        d = np.linalg.norm(m.position[idx] - np.median(m.position[idx], axis=0), axis=1)
        if d.max() > SPREAD_LIMIT_MM:
            j = idx[int(np.argmax(d))]
            ratio = np.linalg.norm(np.median(m.position[idx], axis=0)) / max(np.linalg.norm(m.position[j]), 1e-12)
            unit = next((u for u, f in (("m", 1000.0), ("cm", 10.0), ("inch", 25.4)) if abs(ratio / f - 1) < 0.05),
                        None)
            why = f" (about {ratio:.4g} times smaller: {unit} among mm?)" if unit else ""
            raise KincalInputError(f"pose {pose} cycle {run.cycle[j]} lies {d.max():.4g} mm from the median of its "
                                   f"pose's {len(idx)} cycles{why}; mixed units or a wrong pose_id",
                                   file=file, row=int(m.rows[j]), column="x",
                                   hint="give every position in mm in one frame, and check the pose_id")
        dq = np.abs(qm[idx] - np.median(qm[idx], axis=0))
        dq_shown = np.where(rev, np.rad2deg(dq), dq)
        if dq_shown.max() > JOINT_SPREAD_LIMIT_DEG:
            r, c = np.unravel_index(int(np.argmax(dq_shown)), dq_shown.shape)
            unit = "deg" if rev[c] else "mm"
            raise KincalInputError(f"pose {pose} cycle {run.cycle[idx[r]]}: joint q{c + 1} differs by "
                                   f"{dq_shown[r, c]:.4g} {unit} from the other cycles of the pose (a pose is "
                                   "commanded with the same joints every cycle); mixed units (radians among "
                                   "degrees?) or a wrong pose_id", file=file, row=int(m.rows[idx[r]]),
                                   column=f"q{c + 1}", hint="give all joint values in one unit and check the pose_id")
    for pose in run.poses:
        idx = run.rows_of(pose)
        if np.ptp(m.position[idx], axis=0).max() <= NO_SCATTER_MM:
            marker = " (it has the plan's 'step' column)" if run.step_column else ""
            raise KincalInputError(f"pose {pose}: all {len(idx)} cycles repeat the same position to the last digit "
                                   f"(no scatter at all): the file looks like the commanded plan "
                                   f"('kincal iso9283 plan'){marker}, not a measured run", file=file,
                                   row=int(m.rows[idx[0]]), column="x", hint=_PLAN_HINT)
    return n


def _angles_deg(v):
    return None if v is None else np.rad2deg(v).tolist()


def evaluate_model(run: IsoRun, robot, command_model, tracker_T_base, frame_T_base=None) -> dict:
    """AP/RP per pose and AD/RD per pose pair, attained against ``command_model``'s command poses.

    Parameters
    ----------
    run : IsoRun
        Checked run (:func:`check_run`).
    robot : kincal.robots.Robot
        Its controller map turns the file's joints into model joints.
    command_model : KinematicModel
        Predicts ``tracker_T_target`` (mm) from model joints: the model whose poses the controller
        commands (nominal, or calibrated).
    tracker_T_base : (4, 4) array
        The robot base frame in the tracker frame, mm.
    frame_T_base : (4, 4) array, optional
        The robot base in the frame the results are stated in (the cell's world:
        ``Calibration.frame_T_base("world")``); default the base frame itself. AP_p, RP_l, AD_p and
        RD_p do not depend on it; positions, components and angles are in that frame.

    Returns
    -------
    dict
        ``poses``: per test position, n, the command and barycentre (base frame, mm / deg),
        ``AP_p_mm``, ``APx_mm`` …, ``RP_l_mm``, ``l_mean_mm``, ``S_l_mm`` and with orientations
        ``AP_a_deg`` …, ``RP_a_deg`` …; ``distances``: per pair of positions, ``AD_p_mm`` …,
        ``RD_p_mm`` … (``standard_pair`` marks P2–P4); ``summary``: worst values over the poses.
    """
    m = run.meas
    base_T_tracker = inv_T(np.asarray(tracker_T_base, float))
    if frame_T_base is not None:
        base_T_tracker = np.asarray(frame_T_base, float) @ base_T_tracker  # "base": the frame reported in
    p_att = m.position @ base_T_tracker[:3, :3].T + base_T_tracker[:3, 3]
    R_att = None if m.rotation is None else base_T_tracker[:3, :3] @ m.rotation
    qm = robot.to_model_joints(m.q)
    poses, cmd, mean_abc = [], {}, {}
    for pose in run.poses:
        idx = run.rows_of(pose)
        Tc = base_T_tracker @ command_model.fk(qm[idx].mean(axis=0)[None])[0]
        cmd[pose] = (idx, Tc)
        pc = pose_characteristics(p_att[idx], Tc[:3, 3], None if R_att is None else R_att[idx],
                                  None if R_att is None else Tc[:3, :3])
        mean_abc[pose] = pc.mean_abc
        row = {"pose_id": pose, "n": pc.n,
               "command_mm": Tc[:3, 3].tolist(), "command_abc_deg": _angles_deg(orientation_angles(Tc[:3, :3])),
               "barycentre_mm": pc.barycentre.tolist(),
               "AP_p_mm": pc.AP_p, "APx_mm": pc.AP_xyz[0], "APy_mm": pc.AP_xyz[1], "APz_mm": pc.AP_xyz[2],
               "RP_l_mm": pc.RP_l, "l_mean_mm": pc.l_mean, "S_l_mm": pc.S_l,
               "cycles": run.cycle[idx].tolist(), "attained_minus_command_mm": (p_att[idx] - Tc[:3, 3]).tolist()}
        if pc.AP_abc is not None:
            row.update({f"AP_{k}_deg": float(np.rad2deg(v)) for k, v in zip("abc", pc.AP_abc)})
            row.update({f"RP_{k}_deg": float(np.rad2deg(v)) for k, v in zip("abc", pc.RP_abc)})
        poses.append(row)
    names = [p for p in run.poses if split_step(p)[1] is None]  # AD/RD between unidirectional poses
    distances = []
    for i in range(len(names)):
        for k in range(i + 1, len(names)):
            (i1, T1), (i2, T2) = cmd[names[i]], cmd[names[k]]
            orient = R_att is not None
            dc = distance_characteristics(p_att[i1], p_att[i2], T1[:3, 3], T2[:3, 3],
                                          R_att[i1] if orient else None, R_att[i2] if orient else None,
                                          T1[:3, :3] if orient else None, T2[:3, :3] if orient else None)
            row = {"poses": [names[i], names[k]], "standard_pair": {names[i], names[k]} == set(DISTANCE_PAIR),
                   "n": dc.n, "D_c_mm": dc.D_c, "D_mean_mm": dc.D_mean, "AD_p_mm": dc.AD_p,
                   "ADx_mm": dc.AD_xyz[0], "ADy_mm": dc.AD_xyz[1], "ADz_mm": dc.AD_xyz[2], "RD_p_mm": dc.RD_p,
                   "RDx_mm": dc.RD_xyz[0], "RDy_mm": dc.RD_xyz[1], "RDz_mm": dc.RD_xyz[2]}
            if dc.AD_abc is not None:
                row.update({f"AD_{k2}_deg": float(np.rad2deg(v)) for k2, v in zip("abc", dc.AD_abc)})
                row.update({f"RD_{k2}_deg": float(np.rad2deg(v)) for k2, v in zip("abc", dc.RD_abc)})
            distances.append(row)
    # Every row at the command model's pose of its own joints: computed poses (a plan), not measured ones.
    gap = float(np.abs((base_T_tracker @ command_model.fk(qm))[:, :3, 3] - p_att).max())
    if gap < COMMANDED_TOL_MM:
        raise KincalInputError(f"every measured position equals the command pose of its row's joints to {gap:.1g} mm: "
                               "the file holds commanded poses (a plan), not measurements", file=m.source, column="x",
                               hint=_PLAN_HINT)
    summary = {"AP_p_max_mm": max(r["AP_p_mm"] for r in poses), "RP_l_max_mm": max(r["RP_l_mm"] for r in poses)}
    std = [d for d in distances if d["standard_pair"]]
    if std:
        summary.update({"AD_p_mm": std[0]["AD_p_mm"], "RD_p_mm": std[0]["RD_p_mm"]})
    multi = _multidirectional(poses, mean_abc)
    if multi:
        summary["vAP_p_max_mm"] = max(r["vAP_p_mm"] for r in multi)
    return {"poses": poses, "distances": distances, "multidirectional": multi, "summary": summary}


def _multidirectional(poses, mean_abc) -> list:
    """vAP of every pose reached along two or more axes (``P@axis`` clusters), base frame, from the
    clusters' barycentres and mean angles (``mean_abc``: pose_id → rad, None without orientations)."""
    groups: dict[str, list] = {}
    for row in poses:
        pose, axis = split_step(row["pose_id"])
        if axis is not None:
            groups.setdefault(pose, []).append((axis, row))
    out = []
    for pose, members in groups.items():
        if len(members) < 2:
            continue
        bary = np.array([r["barycentre_mm"] for _, r in members])
        abc = [mean_abc[r["pose_id"]] for _, r in members]
        vp, vabc = multidirectional_variation(bary, None if abc[0] is None else np.array(abc))
        row = {"pose_id": pose, "axes": [a for a, _ in members], "vAP_p_mm": vp}
        if vabc is not None:
            row.update({f"vAP_{k}_deg": float(np.rad2deg(v)) for k, v in zip("abc", vabc)})
        out.append(row)
    return out


def evaluate_run(run: IsoRun, robot, nominal_model, tracker_T_base, calibrated_model=None, min_cycles=MIN_CYCLES,
                 source: str | None = None, frame_T_base=None) -> dict:
    """The RESULT.json mapping: the run checked, then evaluated "before" (``nominal_model``'s command
    poses) and, when given, "after" (``calibrated_model``'s), both predicting tracker_T_target (mm).

    Angles are reported in degrees, lengths in mm, in the robot's base frame, or with
    ``frame_T_base`` (the cell's world: ``world_T_base``) in that frame (``frame`` says which).
    """
    run = run.test_poses_only()
    n = check_run(run, robot, min_cycles)
    return {
        "format": FORMAT,
        "standard": "ISO 9283:1998",
        "source": source or run.meas.source,
        "robot": robot.name,
        "cycles": n,
        "conforming_cycle_count": n >= MIN_CYCLES,
        "orientation": run.meas.full_pose,
        "frame": ("robot base (tracker_T_base applied to the measurements)" if frame_T_base is None else
                  "cell world (world_T_base · inv(tracker_T_base) applied to the measurements)"),
        "tracker_T_base": np.asarray(tracker_T_base, float).tolist(),
        **({} if frame_T_base is None else {"world_T_base": np.asarray(frame_T_base, float).tolist()}),
        "units": {"length": "mm", "angle": "deg"},
        "before": evaluate_model(run, robot, nominal_model, tracker_T_base, frame_T_base),
        "after": None if calibrated_model is None else evaluate_model(run, robot, calibrated_model, tracker_T_base,
                                                                      frame_T_base),
    }


def nominal_in_tracker(robot, tracker_T_base, flange_T_target):
    """The nominal arm seen from the tracker: ``tracker_T_base · robot.model · flange_T_target``, the
    model whose poses an uncompensated controller commands, in a calibration's frames."""
    m = robot.model
    return m.with_frames(base=np.asarray(tracker_T_base, float) @ m.base, tool=np.asarray(flange_T_target, float))


def evaluate_with_calibration(run: IsoRun, calibration, robot=None, min_cycles=MIN_CYCLES, frame: str = "base") -> dict:
    """:func:`evaluate_run` in a calibration's frames: "before" the nominal arm, "after" the calibrated.

    Both arms carry the measured target: the calibrated one as identified (``flange_T_target`` on its
    own last frame), the nominal one on its flange through the constant flange alignment of
    :func:`kincal.compensation.targets.tcp_models` — the same TCP compensation uses, so a plan
    compensated with this calibration is judged against the pose it was compensated for.

    ``calibration`` is a :class:`kincal.calibration.result.Calibration` (made by ``calibrate`` or read
    from a CAL.json). ``frame="world"`` states the results in the cell's world frame
    (:meth:`~kincal.calibration.result.Calibration.frame_T_base`).
    """

    cal = calibration
    robot = robot if robot is not None else cal.nominal_robot
    _, nominal = tcp_models(cal)  # robot base frame, TCP = the measured target
    before = nominal.with_frames(base=cal.tracker_T_base @ nominal.base)
    # "After" predicts with every identified joint error (gravity deflection, transmission harmonics):
    # the pose a compensation with this calibration aimed for.
    F = None if frame == "base" else cal.frame_T_base(frame, "evaluate")
    out = evaluate_run(run, robot, before, cal.tracker_T_base, cal.deflecting_model(), min_cycles, frame_T_base=F)
    out["flange_T_target"] = np.asarray(cal.flange_T_target, float).tolist()
    return out
