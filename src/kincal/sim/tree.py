"""The digital twin of a kinematic tree: a true tree, its frames measured, the tree fit against each chain alone.

:func:`perturb_tree` draws a true tree near a nominal one — one random step of its global error
coordinates (:class:`~kincal.kinematics.tree.TreeModel`), so the shared joints (a torso) carry one
error for every chain; :func:`measure_frame` measures one frame's positions with a tracker's
noise; :func:`tree_trial` calibrates the tree from every frame's data in one fit and each chain
alone from its own, and scores both on held-out poses of every frame against the noise-free
truth (the numbers of ``benchmarks/bench_tree.py`` and of docs/trees.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..calibration.identify import get_error_model
from ..calibration.observe import calibrate_observations
from ..calibration.tree import calibrate_tree, tree_of
from ..instruments import RelativePoses, TrackerObservations
from ..kinematics.transforms import exp_so3, make_T
from ..kinematics.tree import TreeModel
from ..measurements import Measurements
from ..robots import Robot

__all__ = ["perturb_tree", "measure_frame", "sample_joints", "tracker_block", "line_errors", "tree_trial",
           "perturb_mounts", "measure_relative"]


def perturb_tree(tree: TreeModel, rng=None, axis_rad: float = 5e-4, position_mm: float = 0.15,
                 base_mm: float = 500.0, base_rad: float = 0.3, tool_mm: float = 50.0) -> TreeModel:
    """A random true tree: every axis-line coordinate of ``tree`` (rotations σ ``axis_rad``, shifts
    σ ``position_mm``) and every ``M`` (the same σ) moved once, the base frame (the tracker's place)
    by σ ``base_mm`` / ``base_rad`` and each frame's tool (a marker) by σ ``tool_mm``."""
    rng = np.random.default_rng(rng)
    delta = np.zeros(len(tree.error_names))
    for i, (n, u) in enumerate(zip(tree.error_names, tree.error_units)):
        head = n.partition("@")[0]
        if head.startswith("base."):
            s = base_mm if u == "mm" else base_rad
        elif head.startswith("tool."):
            s = tool_mm if u == "mm" else 0.0
        else:
            s = position_mm if u == "mm" else axis_rad
        delta[i] = s * rng.standard_normal()
    return tree.retract(delta)


def sample_joints(robot: Robot, n: int, rng=None, margin: float = 0.1) -> np.ndarray:
    """``n`` joint vectors drawn uniformly inside ``robot``'s limits (shrunk by ``margin`` of the range)."""
    rng = np.random.default_rng(rng)
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    span = hi - lo
    return rng.uniform(lo + margin * span, hi - margin * span, (n, len(lo)))


def measure_frame(truth: TreeModel, frame: str, q: np.ndarray, rng=None, sigma_mm: float = 0.05
                  ) -> Measurements:
    """Positions of ``frame`` at chain joint values ``q`` (N, n_chain) in the true tree's world, with
    isotropic tracker noise σ ``sigma_mm`` (0: noise-free)."""
    rng = np.random.default_rng(rng)
    p = truth.chain(frame).fk(q)[:, :3, 3]
    noise = sigma_mm * rng.standard_normal(p.shape)
    return Measurements(q=q, position=p + noise, sigma_p=np.full(len(q), max(sigma_mm, 1e-6)))


def tracker_block(meas: Measurements) -> TrackerObservations:
    """The tracker's position rows of ``meas`` (its σ), an observation block."""
    return TrackerObservations(meas, np.asarray(meas.sigma_p), np.ones(meas.n_poses), get_error_model("position"))


def perturb_mounts(tree: TreeModel, frames: Sequence[str], rng=None, mm: float = 50.0, rad: float = 0.3) -> TreeModel:
    """``tree`` with the tool (a camera's, a board's mount) of each of ``frames`` moved by a random step
    (σ ``mm`` per coordinate, a rotation vector σ ``rad`` per coordinate)."""
    rng = np.random.default_rng(rng)
    chains = list(tree.chains)
    for f in frames:
        c = tree.frame_index(f)
        step = make_T(exp_so3(rad * rng.standard_normal(3)), mm * rng.standard_normal(3))
        chains[c] = chains[c].with_frames(tool=chains[c].tool @ step)
    return tree.with_chains(chains)


def measure_relative(truth: TreeModel, sensor: str, target: str, Q: np.ndarray, rng=None, sigma_mm: float = 0.05,
                     sigma_rad: float = 1e-4, position_only: bool = False) -> RelativePoses:
    """The pose (or position) of ``target`` in ``sensor`` at whole-robot joint values ``Q`` (N, n_tree) of
    the true tree, with isotropic noise σ ``sigma_mm`` / ``sigma_rad`` (a small rotation in the sensor
    frame; 0: noise-free, the σ recorded then 1 µm / 1 µrad)."""
    rng = np.random.default_rng(rng)
    rows = np.stack([truth.frame_rows(sensor, Q), truth.frame_rows(target, Q)], axis=1)
    T = truth.fk(rows.reshape(-1, truth.n_joints + 1)).reshape(len(Q), 2, 4, 4)
    P = np.linalg.inv(T[:, 0]) @ T[:, 1]
    p = P[:, :3, 3] + sigma_mm * rng.standard_normal((len(Q), 3))
    R = None if position_only else exp_so3(sigma_rad * rng.standard_normal((len(Q), 3))) @ P[:, :3, :3]
    return RelativePoses(rows, p, R, np.full(len(Q), max(sigma_mm, 1e-3)),
                         None if position_only else np.full(len(Q), max(sigma_rad, 1e-6)))


def _rms_error(model, meas: Measurements) -> float:
    d = model.fk(meas.q)[:, :3, 3] - meas.position
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def line_errors(model, truth, joints: Sequence[int]) -> dict[int, tuple[float, float]]:
    """Joint ``k`` (0-based, of ``joints``) → (direction error, mrad; distance of the true joint point from
    the identified axis line, mm) of ``model``'s axis lines at zero against ``truth``'s, both world frame."""
    p, a = model.joint_axes()
    pt, at = truth.joint_axes()
    out = {}
    for k in joints:
        ang = float(np.arccos(np.clip(abs(a[k] @ at[k]) / np.linalg.norm(a[k]) / np.linalg.norm(at[k]), -1, 1)))
        d = pt[k] - p[k]
        u = a[k] / np.linalg.norm(a[k])
        out[k] = (1e3 * ang, float(np.linalg.norm(d - (d @ u) * u)))
    return out


def tree_trial(robots: Sequence[Robot], frames: Sequence[str], n_cal: int = 40, n_val: int = 100, seed=0,
               sigma_mm: float = 0.05, shared_prefix: str = "S") -> dict:
    """Fit a simulated tree in one fit and each chain alone; score both on held-out poses.

    Parameters
    ----------
    robots, frames
        The tree's chains (:func:`kincal.io.urdf.tree_robots`) and their measured frames.
    n_cal, n_val : int
        Calibration and held-out poses per frame.
    seed
        Random source of the truth, the poses and the noise.
    sigma_mm : float
        Tracker noise.

    Returns
    -------
    dict
        ``frames``; ``tree`` / ``alone``: frame → held-out RMS position error (mm, noise-free
        truth); ``nominal``: frame → the nominal's (rig registered) error; ``shared``: the shared
        coordinates' σ in the tree fit (name → σ, None where held) and, per frame, alone (``alone_shared``:
        frame → name → σ); ``change`` / ``alone_change``: their identified steps, the tree's one and each
        chain's own estimate; ``shared_joints`` (the joints every chain passes through) and ``line_error``:
        ``tree`` / frame → joint index → (axis direction error mrad, axis position error mm) of the tree fit
        and of each chain alone against the truth (:func:`line_errors`);
        ``rank`` / ``complete_count`` of the tree fit; the calibrations (``tree_result``, ``alone_results``).
    """
    rng = np.random.default_rng(seed)
    nominal = tree_of(robots, frames)
    truth = perturb_tree(nominal, rng)
    cal, val = {}, {}
    for r, f in zip(robots, frames):
        cal[f] = measure_frame(truth, f, sample_joints(r, n_cal, rng), rng, sigma_mm)
        val[f] = measure_frame(truth, f, sample_joints(r, n_val, rng), rng, 0.0)
    res = calibrate_tree(robots, frames, [tracker_block(cal[f]) for f in frames], frames)
    out = {"frames": list(frames), "tree": {}, "alone": {}, "nominal": {}, "shared": {}, "alone_shared": {},
           "alone_change": {},
           "rank": res.model_rank, "complete_count": res.complete_count, "tree_result": res, "alone_results": {}}
    shared_joints = [k for k in range(min(len(j) for j in nominal.joints))
                     if len({j[:k + 1] for j in nominal.joints}) == 1]
    out["shared_joints"] = [nominal.joints[0][k] for k in shared_joints]
    out["line_error"] = {"tree": line_errors(res.tree.chains[0], truth.chains[0], shared_joints)}
    rows = {row["name"]: row for row in res.table()}
    out["shared"] = {n: rows[n]["std"] for n in nominal.shared}
    out["change"] = {n: rows[n]["change"] for n in out["shared"]}
    for r, f in zip(robots, frames):
        out["tree"][f] = _rms_error(res.tree.chain(f), val[f])
        out["nominal"][f] = _rms_error(res.before.chain(f), val[f])
        alone = calibrate_observations(r, [tracker_block(cal[f])], method="poe")
        out["alone"][f] = _rms_error(alone.model, val[f])
        s = dict(zip(alone.fit.free, np.asarray(alone.fit.std, dtype=float)))
        v = dict(zip(alone.fit.free, np.asarray(alone.fit.delta, dtype=float)))
        out["alone_shared"][f] = {n: s.get(n) for n in out["shared"]}
        out["alone_change"][f] = {n: v.get(n) for n in out["shared"]}
        out["alone_results"][f] = alone
        out["line_error"][f] = line_errors(alone.identified_model, truth.chain(f), shared_joints)
    return out

