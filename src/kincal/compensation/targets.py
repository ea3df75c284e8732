"""Compensation: joint commands that make the real (calibrated) arm reach the targets.

A controller moves its joints by its *nominal* model; the calibrated model says where the arm
really goes. :func:`compensate` solves the calibrated model's inverse kinematics for each target,
so that commanding the returned joints puts the real tool on the target; :func:`compensate_joints`
does it for a program given as joints ("go where the nominal model puts these joints").

Frames (see ``docs/compensation.md``):

* Targets are ``base_T_tool`` in the calibrated robot's base frame (``Calibration.robot``; the
  tracker frame is ``tracker_T_base`` times it).
* The TCP defaults to the calibrated target ``flange_T_target`` — the point the tracker measured.
  A user TCP ``flange_T_tool`` is defined on the real flange and put on both chains. A calibrated
  chain's last frame is a frame of its own convention (ZRM: parallel to the base at q = 0; MDH:
  set by the conversion), not the nominal model's flange, so the two are aligned by the constant
  :func:`flange_alignment` (least squares over the joint ranges) before the TCP is attached.
* Joints in and out are controller joints: both IK solves run in them (Jacobian ``J_model · C`` for
  ``q_model = C · q + offset``, ``Robot.controller``), so the limits are boxes where the controller
  enforces them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..calibration.quality import Thresholds, arm_reach
from ..errors import KincalInputError
from ..kinematics.ik import IKResult, ik_nearest, joint_scale, pose_error, redundancy_weights, refine_ik, solve_ik
from ..kinematics.models import KinematicModel, frame_from_xyz_rpy
from ..kinematics.transforms import inv_T, is_rigid, make_T
from ..robots.flange import tool_flange
from ..units import ANGLE_LIMIT_DEG, LENGTH_LIMIT_MM, number_list

__all__ = ["Compensation", "CompensationWarning", "compensate", "compensate_joints", "compensation_robots",
           "flange_alignment", "tcp_models", "parse_tool", "controller_tcp", "check_length_unit",
           "merge_compensations"]

_ALIGNMENT_SAMPLES = 256
_MAX_CORRECTION_RAD = np.deg2rad(5.0)  # a joint correction beyond this is a singular swing, not a calibration's
_TOL_MM = 1e-6  # the IK's default position tolerance, the one every compensated row is held to


@dataclass(frozen=True, eq=False)
class CompensationWarning:
    """A warning about some rows of a :class:`Compensation`.

    Attributes
    ----------
    kind : str
        ``"flagged"`` (rows not compensated) or ``"foreign-joints"`` (program joints that are not a
        solution of their target on this robot and TCP).
    text : str
        The message, without the rows it is about.
    rows : (k,) ndarray of int
        0-based rows.
    """

    kind: str
    text: str
    rows: np.ndarray

    def message(self, labels=None, noun: str = "row") -> str:
        """The message naming its rows by ``labels[row]`` (default: 1-based row numbers), at most ten."""
        labels = self.rows + 1 if labels is None else np.asarray(labels)[self.rows]
        where = ", ".join(str(v) for v in labels[:10]) + (" …" if len(labels) > 10 else "")
        return f"{self.text} ({noun}(s) {where})"

    def __str__(self) -> str:
        return self.message()


@dataclass(frozen=True, eq=False)
class Compensation:
    """Compensated joint commands for a batch of targets.

    Attributes
    ----------
    q : (N, n) ndarray
        Controller joints to command (rad / mm).
    status : (N,) ndarray of str
        Per row, one of :data:`kincal.kinematics.ik.STATUSES`; only ``ok`` rows reach the target.
    position_residual_mm, rotation_residual_rad : (N,) ndarray
        Remaining error of the calibrated model at ``q`` (mm, rad).
    dq : (N, n) ndarray
        Joint correction applied: ``q`` minus the nominal model's solution (controller units; its
        best attempt where the nominal model cannot reach the target).
    nominal_T_commanded : (N, 4, 4) ndarray
        Nominal ``base_T_tool`` of ``q``: the filtered target to send to a controller that keeps
        its nominal model (mm).
    warnings : tuple of CompensationWarning
        What to check before using the answer (rows not compensated, program joints of another
        robot or tool); ``str(w)`` is the message. ``kincal compensate`` prints exactly these.
    """

    q: np.ndarray
    status: np.ndarray
    position_residual_mm: np.ndarray
    rotation_residual_rad: np.ndarray
    dq: np.ndarray
    nominal_T_commanded: np.ndarray
    warnings: tuple[CompensationWarning, ...] = field(default=())

    @property
    def ok(self) -> np.ndarray:
        """Boolean (N,): rows whose command reaches the target on the calibrated model."""
        return self.status == "ok"


def merge_compensations(parts, n: int) -> Compensation:
    """One :class:`Compensation` of ``n`` rows from ``parts``: ``(rows, Compensation)`` pairs, each the
    answer for those 0-based rows (e.g. the rows of one tool each), together covering every row once."""
    parts = [(np.asarray(rows, int), c) for rows, c in parts]
    first = parts[0][1]

    def full(attr):
        a = getattr(first, attr)
        out = np.empty((n,) + a.shape[1:], dtype=a.dtype if attr != "status" else object)
        for rows, c in parts:
            out[rows] = getattr(c, attr)
        return out

    status = full("status").astype(str)  # the longest status of any part fits
    warnings = tuple(replace(w, rows=rows[w.rows]) for rows, c in parts for w in c.warnings)
    return Compensation(full("q"), status, full("position_residual_mm"), full("rotation_residual_rad"), full("dq"),
                        full("nominal_T_commanded"), warnings)


def compensation_robots(calibration):
    """``(calibrated, nominal)`` robots of a calibration, or the input error saying why it cannot
    be compensated (no rigid base, no embedded nominal robot, joint counts differ)."""
    calibration.require_robot("be compensated")
    if calibration.nominal_robot is None:
        raise KincalInputError("the calibration file does not contain its nominal robot", file=calibration.source,
                               key="nominal_robot_file", hint="recalibrate with a current kincal")
    if calibration.nominal_robot.n_joints != calibration.robot.n_joints:
        raise KincalInputError(f"nominal robot has {calibration.nominal_robot.n_joints} joints, calibrated robot "
                               f"{calibration.robot.n_joints}", file=calibration.source, key="nominal_robot_file")
    return calibration.robot, calibration.nominal_robot


def _chain_only(model: KinematicModel) -> KinematicModel:
    return model.with_frames(tool=np.eye(4))


def flange_alignment(calibrated: KinematicModel, nominal: KinematicModel, limits: np.ndarray,
                     joint_map=None) -> np.ndarray:
    """``calflange_T_flange``: the nominal flange in the calibrated chain's last frame (4, 4), mm.

    The rigid ``C`` minimising ``Σ ‖F_cal(q) C − F_nom(q)‖²`` (rotation and position, Frobenius)
    over a fixed spread of configurations within ``limits`` (controller joints through ``joint_map``,
    a :class:`~kincal.robots.controller.JointMap`, when given), where ``F`` are the chains' flange
    poses (tools removed). Its rotation is the convention difference of the two last frames (a
    multiple of 90° for the built-ins); its residual part is a constant flange offset, which no
    target measurement can tell from the target's own offset, so it is set to agree with the
    nominal model on average about and along the last axis, while the flange keeps the nominal's
    relation to that axis: the least-squares frame is moved least (the smallest rotation, a shift
    normal to the axis) so that the calibrated last axis line sits in it where the nominal's sits
    in the nominal flange. A flange tilted off the last axis by the fit would be an artefact of the
    other joints' errors, and no controller's kinematic table could carry it: with this flange the
    exported ``table`` (:mod:`kincal.io.exports`) types in as the controller's joint zeros and
    flange, and a user TCP on it lands where compensation puts it.
    """
    lo = np.where(np.isfinite(limits[:, 0]), limits[:, 0], -np.pi)
    hi = np.where(np.isfinite(limits[:, 1]), limits[:, 1], np.pi)
    q = np.random.default_rng(7).uniform(lo, hi, (_ALIGNMENT_SAMPLES, len(lo)))
    if joint_map is not None:
        q = joint_map.to_model(q)
    Fc = _chain_only(calibrated).fk(q)
    Fn = _chain_only(nominal).fk(q)
    Rc, Rn = Fc[:, :3, :3], Fn[:, :3, :3]
    M = np.einsum("kji,kjl->il", Rc, Rn)  # Σ Rcᵀ Rn
    U, _, Vt = np.linalg.svd(M)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    t = np.einsum("kji,kj->i", Rc, Fn[:, :3, 3] - Fc[:, :3, 3]) / len(q)
    return make_T(R, t) @ _onto_last_axis(calibrated, nominal, make_T(R, t))


def _last_axis_in_flange(model: KinematicModel, calflange_T_flange: np.ndarray | None = None):
    """The last joint's axis line (point, unit direction) in the model's flange frame (or in the frame
    ``calflange_T_flange`` on it), constant since the flange turns with the last joint."""
    p, u = model.joint_axes()
    F = model.flange_zero() if calflange_T_flange is None else model.flange_zero() @ calflange_T_flange
    Fi = inv_T(F)
    return Fi[:3, :3] @ p[-1] + Fi[:3, 3], Fi[:3, :3] @ u[-1]


def _onto_last_axis(calibrated: KinematicModel, nominal: KinematicModel, C: np.ndarray) -> np.ndarray:
    """The least rigid move ``D`` of the frame ``C`` on the calibrated flange after which the calibrated
    last axis line (direction only, for a prismatic joint) is where the nominal's is in its flange."""
    p_n, u_n = _last_axis_in_flange(nominal)
    p_c, u_c = _last_axis_in_flange(calibrated, C)
    u_n, u_c = u_n / np.linalg.norm(u_n), u_c / np.linalg.norm(u_c)
    axis, c = np.cross(u_n, u_c), float(np.clip(u_n @ u_c, -1.0, 1.0))
    s = np.linalg.norm(axis)
    if s < 1e-15:
        R = np.eye(3)
    else:  # the smallest rotation taking u_n to u_c (Rodrigues)
        k = axis / s
        K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        R = np.eye(3) + s * K + (1.0 - c) * K @ K
    if nominal.joint_types[-1] != "R":
        return make_T(R)
    g = p_c - R @ p_n
    return make_T(R, g - (g @ u_c) * u_c)


def tcp_models(calibration, flange_T_tool: np.ndarray | None = None,
               payload_kg: float | None = None) -> tuple[KinematicModel, KinematicModel]:
    """The calibrated and nominal models with the compensation's TCP, both in the robot base frame.

    Parameters
    ----------
    calibration : kincal.calibration.result.Calibration
    flange_T_tool : (4, 4) array, optional
        User TCP on the real flange (mm). Default: the calibrated target ``flange_T_target``.
    payload_kg : float, optional
        Payload of the moment, kg, for a calibration with compliance (``dynamics`` form).

    Returns
    -------
    calibrated, nominal : KinematicModel
        ``base_T_tool(q)`` of the calibrated arm (with its identified joint errors: gravity
        deflection, transmission harmonics) and of the nominal model (its file's tool replaced).
    """
    robot, nominal = compensation_robots(calibration)
    cal_model, nom_model = robot.model, nominal.model
    C = flange_alignment(cal_model, nom_model, robot.limits, robot.controller)
    if flange_T_tool is None:
        calflange_T_tool = cal_model.tool
    else:
        flange_T_tool = np.asarray(flange_T_tool, dtype=float)
        if flange_T_tool.shape != (4, 4) or not np.all(np.isfinite(flange_T_tool)) or not is_rigid(flange_T_tool):
            raise ValueError(f"flange_T_tool must be a finite rigid (4, 4) transform, got {flange_T_tool.tolist()}")
        calflange_T_tool = C @ flange_T_tool
    if calibration.joint_errors is not None or payload_kg is not None:
        cal_model = calibration.deflecting_model(payload_kg, frame="base")
    return cal_model.with_frames(tool=calflange_T_tool), nom_model.with_frames(tool=inv_T(C) @ calflange_T_tool)


def parse_tool(calibration, spec: str, option: str = "--tool") -> np.ndarray:
    """A user TCP given as the controller shows it → ``flange_T_tool`` on the nominal model's flange (4, 4), mm.

    Parameters
    ----------
    calibration : kincal.calibration.result.Calibration
    spec : str
        ``x,y,z,roll,pitch,yaw`` (mm, deg; ``Rz·Ry·Rx``): the tool data relative to the
        controller's flange frame (:func:`kincal.robots.flange.tool_flange` of the nominal
        robot: ABB tool0, KUKA $FLANGE, UR tool flange); ``flange``: that frame itself;
        ``target``: the calibrated target ``flange_T_target`` (the point the tracker measured).
    option : str
        Option name for error messages.

    Returns
    -------
    (4, 4) ndarray
        ``model_flange_T_tool``, the ``flange_T_tool`` :func:`compensate` and
        :func:`tcp_models` take (the nominal model's flange frame). Every command that takes a
        ``--tool`` (``compensate``, ``filter``) interprets it through this function.

    Raises
    ------
    KincalInputError
        Not 6 finite numbers, ``flange`` or ``target``; or the controller's flange frame cannot be
        placed on the robot's model.
    """

    text = spec.strip()
    _, nominal = compensation_robots(calibration)
    if text == "target":
        return tcp_models(calibration)[1].tool
    model_T_ctrl = _controller_flange(calibration, nominal, option)
    if text == "flange":
        return model_T_ctrl
    v = number_list(text, 6, option, [(LENGTH_LIMIT_MM, "mm")] * 3 + [(ANGLE_LIMIT_DEG, "deg")] * 3,
                    example="0,0,150,0,0,0")
    return model_T_ctrl @ frame_from_xyz_rpy(v[:3], np.deg2rad(v[3:]))


def _controller_flange(calibration, nominal, option: str) -> np.ndarray:
    """``model_T_ctrl``: the controller's flange frame on the nominal model's flange (:func:`tool_flange`),
    or one line naming the robot file when it cannot be placed."""
    try:
        return tool_flange(nominal)
    except ValueError as exc:
        raise KincalInputError(f"{option}: robot {nominal.name}: {exc}, so the controller's flange frame cannot be "
                               "placed", file=calibration.source, key="nominal_robot_file",
                               hint="check the robot file's flange frame") from None


def controller_tcp(calibration, spec: str = "target", option: str = "--tool") -> np.ndarray:
    """The TCP the compensation uses, as tool data on the controller's own flange frame (4, 4), mm.

    ``controller_flange_T_tool``: the frame :func:`kincal.robots.flange.tool_flange` of the nominal
    robot (ABB tool0, KUKA $FLANGE, FANUC faceplate, Stäubli / UR flange) carrying the TCP that
    :func:`tcp_models` puts on the nominal chain, so a controller given these values and kincal's
    filtered targets agree on the tool.

    Parameters
    ----------
    calibration : kincal.calibration.result.Calibration
    spec : str
        As :func:`parse_tool` (``target``: the measured target; ``flange``; ``x,y,z,roll,pitch,yaw``
        on the controller's flange), or ``target+x,y,z,roll,pitch,yaw``: a TCP at that offset (mm,
        deg, ``Rz·Ry·Rx``) from the measured target, in the target's frame — the tool the
        calibration corrects, e.g. a probe tip with a known offset from the SMR nest it carries.

    Raises
    ------
    KincalInputError
        A spec :func:`parse_tool` refuses; ``target+`` of a position-only calibration (the target's
        orientation is not determined); a flange frame that cannot be placed.
    """
    text = spec.strip()
    _, nominal = compensation_robots(calibration)
    model_T_ctrl = _controller_flange(calibration, nominal, option)
    if text.startswith("target+"):
        if calibration.position_only:
            raise KincalInputError(f"{option} {text}: the calibration is from positions only, so the target's "
                                   "orientation (the frame of the offset) is not determined", key=option,
                                   hint="give the TCP on the flange (x,y,z,roll,pitch,yaw) instead")
        v = number_list(text[len("target+"):], 6, option,
                        [(LENGTH_LIMIT_MM, "mm")] * 3 + [(ANGLE_LIMIT_DEG, "deg")] * 3, example="target+0,0,35,0,0,0")
        model_T_tool = tcp_models(calibration)[1].tool @ frame_from_xyz_rpy(v[:3], np.deg2rad(v[3:]))
    else:
        model_T_tool = parse_tool(calibration, text, option)
    return inv_T(model_T_ctrl) @ tcp_models(calibration, model_T_tool)[1].tool


def _check_poses(T, n_rows=None):
    T = np.asarray(T, dtype=float)
    if T.ndim == 2:
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"targets must have shape (N, 4, 4), got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError("targets contain non-finite values")
    if n_rows is not None and len(T) != n_rows:
        raise ValueError(f"{len(T)} targets but {n_rows} rows of program joints")
    return T


# Every target this close to its frame's origin (a fraction of the reach) is a file in metres; every
# one this far (a multiple of the reach) a file in micrometres: no real program looks like either.
_METRES_FRACTION = 0.01
_MICROMETRES_FACTOR = 100.0


def check_length_unit(positions_mm: np.ndarray, reach_mm: float, where: str = "the targets",
                      file: str | None = None) -> None:
    """Refuse target positions that are plausibly in another unit than mm.

    Parameters
    ----------
    positions_mm : (N, 3) array
        The positions as read (mm), in the frame they are given in.
    reach_mm : float
        The arm's reach (:func:`kincal.calibration.quality.arm_reach`).

    Raises
    ------
    KincalInputError
        Every position within 1 % of the reach of the frame's origin (metres read as mm: an arm's
        targets are not all inside its base, nor a tracker's inside the tracker), or every one
        farther than 100 × the reach (micrometres).
    """
    p = np.atleast_2d(np.asarray(positions_mm, float))
    if not len(p) or not np.all(np.isfinite(p)):
        return
    d = np.linalg.norm(p, axis=1)
    if d.max() <= _METRES_FRACTION * reach_mm:
        raise KincalInputError(
            f"every position of {where} is within {d.max():.3g} mm of the frame's origin, {d.max() / reach_mm:.2%} "
            f"of the arm's reach ({reach_mm:.0f} mm)", file=file, column="x",
            hint="positions look like metres; kincal expects mm (kincal compensate --length-unit m reads metres)")
    if d.min() >= _MICROMETRES_FACTOR * reach_mm:
        raise KincalInputError(
            f"every position of {where} is {d.min() / reach_mm:.0f} × the arm's reach ({reach_mm:.0f} mm) or more "
            "from the frame's origin", file=file, column="x",
            hint="positions look like micrometres; kincal expects mm (divide by 1000)")


def _joints(q, n, what):
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.ndim != 2 or q.shape[1] != n:
        raise KincalInputError(f"{what} have {q.shape[-1]} joint values per row, the robot has {n} joints",
                               hint="give one value per joint")
    if not np.all(np.isfinite(q)):
        raise KincalInputError(f"{what} contain non-finite values", hint="give finite joint values")
    return q


def compensate(calibration, base_T_tool_desired: np.ndarray, q_program: np.ndarray | None = None, *,
               seed_joints: np.ndarray | None = None, position_only: bool = False,
               flange_T_tool: np.ndarray | None = None, payload_kg: float | None = None) -> Compensation:
    """Controller joints that put the calibrated arm's TCP on each desired pose.

    Parameters
    ----------
    calibration : kincal.calibration.result.Calibration
    base_T_tool_desired : (N, 4, 4) array
        Desired TCP poses in the calibrated robot's base frame (mm).
    q_program : (N, n) array, optional
        The program's own controller joints (rad / mm): they pick the configuration (branch) and
        seed both solves.
    seed_joints : (n,) or (N, n) array, optional
        Without ``q_program``: the nominal model's solution nearest these controller joints is
        used (multi-start over shoulder / elbow / wrist branches). Default: all zero.
    position_only : bool
        Only the positions of the targets matter: the nominal solution solves the position (3
        equations, minimum change from the seed), and the calibrated solve keeps the orientation
        the calibrated arm has at that nominal solution — the orientation the real arm would have
        had without compensation. Where that cannot be met (a wrist singularity, a joint limit),
        the smallest move reaching the position is taken; ``rotation_residual_rad`` then says how
        far the orientation moved.
    flange_T_tool : (4, 4) array, optional
        User TCP on the real flange (mm), put on both the nominal and the calibrated chain.
        Default: the calibrated target ``flange_T_target``.
    payload_kg : float, optional
        Payload of the moment, kg (a calibration with compliance, ``dynamics`` form).

    Returns
    -------
    Compensation
        Rows the calibrated model cannot reach to 1e-6 mm / 1e-6 rad keep their best joints and a
        status other than ``ok``; ``warnings`` says what to check.

    Raises
    ------
    KincalInputError
        Targets plausibly not in mm (:func:`check_length_unit`).
    """
    robot, nominal = compensation_robots(calibration)
    n = robot.n_joints
    T_d = _check_poses(base_T_tool_desired)
    check_length_unit(T_d[:, :3, 3], arm_reach(nominal.model, robot.limits), "the targets (base frame)")
    cal_model, nom_model = tcp_models(calibration, flange_T_tool, payload_kg)
    # Both solves run in controller joints: the limits are the controller's, and so are q in and out.
    opts = {"limits": robot.limits, "joint_map": robot.controller}
    # On a redundant arm both solves keep the program's redundancy (kinematics.ik.redundancy_weights:
    # the self-motion nearest the program's joints; a track or lift held unless the target needs it).
    if q_program is not None:
        qp = _joints(q_program, n, "program joints")
        if len(qp) != len(T_d):
            raise ValueError(f"{len(T_d)} targets but {len(qp)} rows of program joints")
        nom = solve_ik(nom_model, T_d, qp, position_only=position_only, reference=qp,
                       weights=redundancy_weights(nom_model, qp, position_only, robot.controller), **opts)
        far = np.abs((nom.q - qp) * joint_scale(nom_model)).max(axis=1) > _MAX_CORRECTION_RAD
        # Program joints the nominal model puts within a calibration's size of their target are its
        # solution, up to the calibration. Where the nominal solve from them fails or ends far away
        # anyway — the real arm's target a hair inside a joint limit the nominal arm would need to
        # pass, or next to a singularity, where a small correction is a large joint move — the
        # calibrated solve starts from them instead of jumping to another branch.
        program_solves = _within_calibration(nom_model, robot.limits, T_d, qp, robot, position_only)
        keep_program = (~nom.ok | far) & program_solves
        astray = (~nom.ok | far) & ~program_solves
        if astray.any():
            # Program joints that are not (nearly) a solution of their target — another tool, a
            # taught point moved — seed a local solve that can end on any branch and 2π turn:
            # take the branch finder's solution nearest the program's joints instead.
            rows = np.flatnonzero(astray)
            alt = ik_nearest(nom_model, T_d[rows], qp[rows], position_only=position_only, **opts)
            nom = nom.with_rows(rows[alt.ok], alt, alt.ok)
    else:
        seed = _joints(np.zeros(n) if seed_joints is None else seed_joints, n, "seed joints")
        nom = ik_nearest(nom_model, T_d, seed, position_only=position_only, **opts)
    q_nom = nom.q if q_program is None else np.where(keep_program[:, None], qp, nom.q)
    q_ref = qp if q_program is not None else q_nom
    if position_only:
        R_keep = cal_model.fk(robot.to_model_joints(q_nom))[:, :3, :3]
        T_d = np.concatenate([np.concatenate([R_keep, T_d[:, :3, 3:]], axis=2), T_d[:, 3:]], axis=1)
    cal = solve_ik(cal_model, T_d, q_nom, reference=q_ref,
                   weights=redundancy_weights(cal_model, q_ref, False, robot.controller), **opts)
    wander = np.abs((cal.q - q_nom) * joint_scale(cal_model)).max(axis=1) > _MAX_CORRECTION_RAD
    if not cal.ok.all() or wander.any():
        # At (or next to) a singularity — a wrist with A5 = 0 — the damped iteration swings along
        # the singular direction (A4 against A6), stuck or to an exact solution far away. The
        # correction a calibration asks for is small: take the least joint motion from the
        # nominal solution that corrects every direction the arm can move in there (position
        # first); the row is ok if that meets the tolerances, flagged singular otherwise.
        bad = np.flatnonzero(~cal.ok | wander)
        near = refine_ik(cal_model, T_d[bad], q_nom[bad], **opts)
        if position_only:
            # The kept orientation is a preference, the position the requirement (below).
            reached = near.position_error_mm <= _TOL_MM
            near = near.with_rows(np.flatnonzero(reached), near, reached, status="ok")
        use = near.ok | (cal.status[bad] == "singular") | wander[bad]
        cal = cal.with_rows(bad[use], near, use)
    if position_only and not cal.ok.all():
        # The kept orientation is a preference, the position the requirement: where the full pose
        # cannot be met (e.g. at a wrist singularity), take the smallest move reaching the position.
        bad = np.flatnonzero(~cal.ok)
        pos = solve_ik(cal_model, T_d[bad], q_nom[bad], position_only=True, reference=q_ref[bad],
                       weights=redundancy_weights(cal_model, q_ref[bad], True, robot.controller), **opts)
        cal = _merge(cal, pos, bad[pos.ok], pos.ok, cal_model, T_d, robot)
    warnings = ()
    if q_program is not None and not program_solves.all():
        # Program joints farther from their target than a real arm can be from its nominal: the
        # data is another robot's, tool's or frame's (at a singularity a nominal solution can be
        # degrees away from the joints the arm has, so the test is on the pose, not the joints).
        away = np.flatnonzero(~program_solves)
        e = pose_error(nom_model, T_d[away], robot.to_model_joints(qp[away]))
        off = f"up to {np.linalg.norm(e[:, :3], axis=1).max():.1f} mm"
        if not position_only:
            off += f", {np.rad2deg(np.linalg.norm(e[:, 3:], axis=1).max()):.1f} deg"
        warnings = (CompensationWarning(
            "foreign-joints", f"the joints given with {away.size} target(s) do not put {nominal.name} with this "
            f"TCP on their target ({off} away); the nominal solution nearest them was used — are the targets "
            "for this robot, tool and frame?", away),)
    comp = Compensation(q=cal.q, status=cal.status, position_residual_mm=cal.position_error_mm,
                        rotation_residual_rad=cal.rotation_error_rad, dq=cal.q - q_nom,
                        nominal_T_commanded=nom_model.fk(robot.to_model_joints(cal.q)), warnings=warnings)
    return _with_flagged_warning(comp)


def _with_flagged_warning(c: Compensation) -> Compensation:
    """``c`` with its ``flagged`` warning (rows not ``ok``) made from its status."""
    kept = tuple(w for w in c.warnings if w.kind != "flagged")
    bad = np.flatnonzero(~c.ok)
    if bad.size:
        kinds = ", ".join(f"{k} {v}" for k, v in zip(*np.unique(c.status[bad], return_counts=True)))
        kept += (CompensationWarning("flagged", f"{bad.size} target(s) not compensated ({kinds}): their joints are "
                                     "the best found, not a solution — see the status", bad),)
    return replace(c, warnings=kept)


def _within_calibration(model, limits, T_d, q, robot, position_only: bool) -> np.ndarray:
    """Boolean (N,): ``model`` at controller joints ``q`` is within a calibration's size of ``T_d``.

    The size is what a real arm can differ from its nominal (:meth:`quality.Thresholds.length_limit`
    at the arm's reach), in position and, over the reach, in orientation.
    """

    reach = arm_reach(model, limits)
    limit = Thresholds().length_limit(reach)
    e = pose_error(model, T_d, robot.to_model_joints(q))
    ok = np.linalg.norm(e[:, :3], axis=1) <= limit
    return ok if position_only else ok & (np.linalg.norm(e[:, 3:], axis=1) <= limit / max(reach, 1.0))


def _merge(res, alt, rows, pick, model, T_d, robot):
    """``res`` with ``rows`` replaced by the picked rows of ``alt`` (errors re-evaluated on the full pose)."""
    q = res.q.copy()
    q[rows] = alt.q[pick]
    e = pose_error(model, T_d, robot.to_model_joints(q))
    return IKResult(q=q, status=np.where(np.isin(np.arange(len(q)), rows), "ok", res.status),
                    position_error_mm=np.linalg.norm(e[:, :3], axis=1),
                    rotation_error_rad=np.linalg.norm(e[:, 3:], axis=1), iterations=res.iterations)


def compensate_joints(calibration, q_program: np.ndarray, *, flange_T_tool: np.ndarray | None = None,
                      payload_kg: float | None = None, position_only: bool = False) -> Compensation:
    """Controller joints that make the calibrated arm reach where the nominal model puts ``q_program``.

    Parameters
    ----------
    calibration : kincal.calibration.result.Calibration
    q_program : (N, n) array
        Program joints (controller convention, rad / mm).
    flange_T_tool : (4, 4) array, optional
        User TCP on the real flange (mm); default: the calibrated target.
    position_only : bool
        Reach the nominal TCP positions only (as :func:`compensate`): for an arm of fewer than six
        joints (a SCARA), whose calibrated, slightly tilted axes cannot meet the nominal orientation.

    Returns
    -------
    Compensation
        ``dq`` is the change from ``q_program``.
    """
    robot, _ = compensation_robots(calibration)
    qp = _joints(q_program, robot.n_joints, "program joints")
    cal_model, nom_model = tcp_models(calibration, flange_T_tool, payload_kg)
    T_d = nom_model.fk(robot.to_model_joints(qp))
    c = compensate(calibration, T_d, qp, flange_T_tool=flange_T_tool, payload_kg=payload_kg,
                   position_only=position_only)
    swing = np.abs(c.dq * joint_scale(cal_model)).max(axis=1) > _MAX_CORRECTION_RAD
    redo = np.flatnonzero((c.status == "singular") | swing)
    if position_only or redo.size == 0:
        return c
    return _keep_split(c, redo, cal_model, nom_model, T_d, qp, robot)


_SPLIT_RCONDS = (1e-3, 1e-2, 5e-2)  # refine_ik's singular-value cuts tried, smallest first


def _keep_split(c: Compensation, rows: np.ndarray, cal_model, nom_model, T_d, qp, robot) -> Compensation:
    """``c`` with ``rows`` (joint targets at or next to a wrist singularity) solved keeping the
    programmed split of the redundant pair.

    There (A5 ≈ 0: A4 and A6 turn about one line) the exact solution, when there is one, swings
    A4 against A6 by far more than any calibration's correction, and the Cartesian pose alone does
    not say how to share A4 + A6. The program's joints do: the least joint motion from them that
    puts the calibrated TCP on the position and corrects the orientation in every direction the
    wrist can turn there (:func:`~kincal.kinematics.ik.refine_ik`, its singular-value cut raised
    until the correction stays a calibration's size). The row is ``ok`` when the position is met
    and the orientation left about the lost axis is within a calibration's size; its
    ``rotation_residual_rad`` says how much is left.
    """
    opts = {"limits": robot.limits, "joint_map": robot.controller}
    reach = arm_reach(nom_model, robot.limits)
    rot_limit = Thresholds().length_limit(reach) / max(reach, 1.0)
    q, status = c.q.copy(), c.status.copy()
    pos, rot = c.position_residual_mm.copy(), c.rotation_residual_rad.copy()
    todo = rows
    for rcond in _SPLIT_RCONDS:
        if todo.size == 0:
            break
        r = refine_ik(cal_model, T_d[todo], qp[todo], rcond=rcond, **opts)
        small = np.abs((r.q - qp[todo]) * joint_scale(cal_model)).max(axis=1) <= _MAX_CORRECTION_RAD
        good = small & (r.position_error_mm <= _TOL_MM) & (r.rotation_error_rad <= rot_limit)
        g = todo[good]
        q[g], status[g], pos[g], rot[g] = r.q[good], "ok", r.position_error_mm[good], r.rotation_error_rad[good]
        todo = todo[~good]
    return _with_flagged_warning(Compensation(
        q=q, status=status, position_residual_mm=pos, rotation_residual_rad=rot, dq=q - qp,
        nominal_T_commanded=nom_model.fk(robot.to_model_joints(q)), warnings=c.warnings))
