"""The compensator :func:`~kincal.io.programs.filter_program` uses with a calibration.

Cartesian targets with configuration data (RAPID confdata, KRL S/T) are first solved on the
nominal model on the branch the configuration names: the nominal IK is run from the shoulder /
elbow / wrist flips of a few seeds, and the first solution the dialect's ``resolve`` accepts (after
moving joints by whole turns into the program's quadrants / signs) becomes the program's joints,
``q_program`` for :func:`kincal.compensation.targets.compensate`. Targets without
configuration (URScript, KRL without S/T) take the nominal solution reached continuously from
their seed (the joints of the target before them), as the controller moves on from where it is;
the branch finder's solution nearest the seed where that fails.
"""

from __future__ import annotations

import numpy as np

from ...compensation.targets import compensate, compensate_joints, tcp_models
from ...kinematics.ik import branch_seeds, solve_ik
from ...kinematics.transforms import inv_T
from .base import CompensatorAnswer

__all__ = ["CalibrationCompensator", "NO_BRANCH"]

NO_BRANCH = "no-branch"  # no nominal solution with the program's configuration


def _groups(tools: np.ndarray):
    """Row indices grouped by identical tool (the compensation takes one TCP per call)."""
    keys: dict[bytes, list[int]] = {}
    for i, T in enumerate(tools):
        keys.setdefault(np.round(T, 12).tobytes(), []).append(i)
    return [np.array(v) for v in keys.values()]


class CalibrationCompensator:
    """Compensates program targets with a :class:`~kincal.calibration.result.Calibration`.

    Parameters
    ----------
    calibration : kincal.calibration.result.Calibration
    position_only : bool, optional
        Compensate positions only (default: the calibration's own ``position_only``): the TCP
        orientation stays what the real arm had without compensation.
    root_T_base : (4, 4) array, optional
        The robot base frame in the frame the program's targets are stated in (the controller's
        world), mm; default the identity (world = base). ``kincal filter --frame world`` gives
        :meth:`Calibration.frame_T_base("world") <kincal.calibration.result.Calibration.frame_T_base>`:
        targets arrive in the cell's world, are compensated in the base frame, and the commanded
        pose goes back to the world, as a controller whose base frame is set to ``world_T_base``
        converts it.
    """

    def __init__(self, calibration, position_only: bool | None = None, root_T_base: np.ndarray | None = None):
        self.calibration = calibration
        self.position_only = calibration.position_only if position_only is None else bool(position_only)
        self.root_T_base = np.eye(4) if root_T_base is None else np.asarray(root_T_base, float)

    def _branch_joints(self, nom_model, T: np.ndarray, resolve, seed) -> np.ndarray:
        """Nominal controller joints (N, n) of T on each row's configured branch; NaN rows where there is none.

        Solved (in controller joints, within the controller's limits) from the shoulder / elbow /
        wrist flips of the row's seeds (the dialect's guesses from the configuration data) and of a
        few fixed postures, all rows in one batch.
        """
        robot = self.calibration.nominal_robot
        lim, n = robot.limits, robot.n_joints
        mid = np.where(np.isfinite(lim).all(axis=1), lim.mean(axis=1), 0.0)
        fixed = np.array([np.zeros(n), mid, 0.5 * mid])
        fixed[:, 4] = np.where(np.abs(fixed[:, 4]) < 0.3, 0.6, fixed[:, 4])  # off the wrist singularity
        common = np.vstack([branch_seeds(s, nom_model.joint_types, lim) for s in fixed])
        seeds = []
        for s in seed:
            s = fixed[:1] if s is None else np.atleast_2d(s)
            seeds.append(np.vstack([branch_seeds(s[0], nom_model.joint_types, lim), s[1:], common]))
        if len({len(s) for s in seeds}) > 1:
            raise ValueError("every target needs the same number of seeds")
        S = len(seeds[0])
        res = solve_ik(nom_model, np.repeat(T, S, axis=0), np.concatenate(seeds), limits=lim,
                       position_only=self.position_only, joint_map=robot.controller)
        Q = res.q.reshape(len(T), S, -1)
        ok = res.status.reshape(len(T), S) == "ok"
        out = np.full((len(T), n), np.nan)
        for i in range(len(T)):
            cand = resolve[i](Q[i][ok[i]])
            good = cand[~np.isnan(cand).any(axis=1)]
            if len(good):
                out[i] = good[0]
        return out

    def cartesian(self, base_T_tool, flange_T_tool, resolve, seed) -> CompensatorAnswer:
        F = self.root_T_base
        T = inv_T(F) @ np.asarray(base_T_tool, float)  # the program's world → the robot base
        N = len(T)
        robot = self.calibration.nominal_robot
        n = robot.n_joints
        pose, q = np.full((N, 4, 4), np.nan), np.full((N, n), np.nan)
        status = np.array(["pending"] * N, dtype=object)
        for rows in _groups(np.asarray(flange_T_tool)):
            tool = flange_T_tool[rows[0]]
            conf = np.array([resolve[i] is not None for i in rows])
            if conf.any():
                r = rows[conf]
                _, nom_model = tcp_models(self.calibration, tool)
                q_prog = self._branch_joints(nom_model, T[r], [resolve[i] for i in r], [seed[i] for i in r])
                found = ~np.isnan(q_prog).any(axis=1)
                status[r[~found]] = NO_BRANCH
                if found.any():
                    c = compensate(self.calibration, T[r[found]], q_prog[found], position_only=self.position_only,
                                   flange_T_tool=tool)
                    pose[r[found]], q[r[found]], status[r[found]] = c.nominal_T_commanded, c.q, c.status
            if (~conf).any():
                r = rows[~conf]
                seeds = np.array([np.zeros(n) if seed[i] is None else np.atleast_2d(seed[i])[0] for i in r])
                # The controller moves on from the joints it is at: the nominal solution reached
                # continuously from the seed is the program's; the branch finder only where that fails.
                _, nom_model = tcp_models(self.calibration, tool)
                local = solve_ik(nom_model, T[r], seeds, position_only=self.position_only, limits=robot.limits,
                                 joint_map=robot.controller)
                near = local.status == "ok"
                if near.any():
                    c = compensate(self.calibration, T[r[near]], local.q[near],
                                   position_only=self.position_only, flange_T_tool=tool)
                    pose[r[near]], q[r[near]], status[r[near]] = c.nominal_T_commanded, c.q, c.status
                if (~near).any():
                    c = compensate(self.calibration, T[r[~near]], seed_joints=seeds[~near],
                                   position_only=self.position_only, flange_T_tool=tool)
                    pose[r[~near]], q[r[~near]], status[r[~near]] = c.nominal_T_commanded, c.q, c.status
        return CompensatorAnswer(F @ pose, q, status)

    def joints(self, q_program, flange_T_tool) -> CompensatorAnswer:
        qp = np.asarray(q_program, float)
        q, status = np.full_like(qp, np.nan), np.array(["pending"] * len(qp), dtype=object)
        for rows in _groups(np.asarray(flange_T_tool)):
            c = compensate_joints(self.calibration, qp[rows], flange_T_tool=flange_T_tool[rows[0]])
            q[rows], status[rows] = c.q, c.status
        return CompensatorAnswer(np.full((len(qp), 4, 4), np.nan), q, status)
