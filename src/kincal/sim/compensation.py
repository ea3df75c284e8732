"""Compensation checked on the digital twin's TRUE arm: before / after accuracy at targets.

A simulated arm is calibrated from its measurements; targets are poses the *true* arm reaches at
commanded joints spread over the whole joint ranges (a third of them with every joint in the
first or last 10 % of its range). Each target is commanded two ways — the nominal model's joints
("before") and the compensated joints ("after") — and the true arm's target point
(:meth:`Truth.true_poses`, tracker frame) is compared with the target, also in the tracker frame.
"""

from __future__ import annotations

import numpy as np

from ..calibration.calibrate import calibrate
from ..compensation.targets import compensate
from ..kinematics.transforms import inv_T
from .simulate import simulate_sets

__all__ = ["edge_joints", "score_compensation", "compensation_trial"]


def edge_joints(robot, n: int, rng: np.random.Generator, band: float = 0.1, margin: float = np.deg2rad(0.5)):
    """``n`` commanded configurations (n, dof): uniform in the limits, the first third with every joint
    in the first or last ``band`` of its range; ``margin`` (rad / mm) kept from each limit so that a
    compensated command near a limit still fits."""
    lo, hi = robot.limits.T
    lo, hi = lo + margin, hi - margin
    span = hi - lo
    q = rng.uniform(lo, hi, (n, robot.n_joints))
    k = n // 3
    u = rng.uniform(0.0, band, (k, robot.n_joints))
    q[:k] = np.where(rng.random((k, robot.n_joints)) < 0.5, lo + u * span, hi - u * span)
    return q


def score_compensation(truth, res, q_commanded: np.ndarray, orientation: bool = True,
                       use_program: bool = True) -> dict:
    """Compensate the true arm's poses at ``q_commanded`` with calibration ``res``; score on the true arm.

    Parameters
    ----------
    truth : kincal.sim.truth.Truth
    res : Calibration
        The calibration (``calibrate``'s result; a CAL.json read back is the same type).
    q_commanded : (N, n) array
        Commanded joints (rad / mm); the targets are the true arm's target poses there.
    orientation : bool
        Full-pose targets; False: position targets (``position_only``).
    use_program : bool
        Give ``q_commanded`` to the compensation as the program's joints; False: let the nominal
        model's branch finder pick the configuration nearest zero.

    Returns
    -------
    dict
        ``before`` / ``after``: mean true position error at the targets (mm, tracker frame) when
        commanding the nominal model's joints / the compensated joints, over the ``ok`` rows;
        ``after_max``; ``ok_fraction``; ``status`` counts; ``n_targets``.
    """
    tracker_T_target = truth.true_poses(q_commanded)
    base_T_target = inv_T(res.tracker_T_base) @ tracker_T_target
    comp = compensate(res, base_T_target, q_commanded if use_program else None, position_only=not orientation)
    err_after = np.linalg.norm(truth.true_poses(comp.q)[:, :3, 3] - tracker_T_target[:, :3, 3], axis=1)
    err_before = np.linalg.norm(truth.true_poses(comp.q - comp.dq)[:, :3, 3] - tracker_T_target[:, :3, 3], axis=1)
    ok = comp.ok
    statuses, counts = np.unique(comp.status, return_counts=True)
    if not ok.any():  # nothing reached (a 4-axis arm given 6-D targets it cannot meet): say so, with NaNs
        err_before = err_after = np.full(1, np.nan)
        ok = np.ones(1, dtype=bool)
    return {"before": float(err_before[ok].mean()), "after": float(err_after[ok].mean()),
            "after_max": float(err_after[ok].max()), "ok_fraction": float(comp.ok.mean()),
            "status": dict(zip(statuses.tolist(), counts.tolist())), "n_targets": int(len(q_commanded))}


def compensation_trial(robot, seed: int = 1, orientation: bool = True, method: str = "zrm", n_cal: int = 60,
                       n_val: int = 40, n_targets: int = 300, use_program: bool = True) -> dict:
    """Calibrate a simulated ``robot`` (rigid, no compliance), compensate targets, score on the true arm.

    The targets are the true arm's poses at :func:`edge_joints`; see :func:`score_compensation`.

    Returns
    -------
    dict
        :func:`score_compensation`'s numbers, plus ``validation_before`` / ``validation_after``: the
        calibration's own mean position error on its held-out set (mm).
    """
    sets, truth = simulate_sets(robot, (n_cal, n_val), seed=seed, orientation=orientation)
    res = calibrate(robot, sets[0], method=method, validation=sets[1])
    q_cmd = edge_joints(robot, n_targets, np.random.default_rng([seed, 7]))
    out = {"robot": robot.name, "seed": seed, "orientation": orientation, "method": method,
           "validation_before": res.validation["before"]["pos_mean"],
           "validation_after": res.validation["after"]["pos_mean"]}
    out.update(score_compensation(truth, res, q_cmd, orientation, use_program))
    return out
