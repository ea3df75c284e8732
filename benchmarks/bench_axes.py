"""Beyond six axes: rank, accuracy against the noise floor and identification time per arm.

For each built-in arm that is not a plain 6R arm (the 7-axis Franka Panda, the TX60 on a 3 m
track, the Cobra 600 SCARA) and the 6-axis TX60 for comparison, one seeded digital twin
(:func:`kincal.sim.simulate.simulate_sets`: a perturbed true arm, a random laser-tracker rig
placed 2–4 m from the middle of the arm's travel, an AT960-like noise model): 100 calibration
poses and 300 validation poses drawn over the whole joint range (on the track: along all of it).

Reported per arm and error model (full pose / position only):

* ``N``: the complete-model count 4R + 2P + 6 (− 3 position only),
  :func:`kincal.calibration.quality.complete_count`; ``rank``: what the QR/SVD analysis of the
  ZRM identification found (must equal N);
* ``val RMS``: 3-D position error RMS of the calibrated model on the validation poses, mm;
* ``floor``: the same RMS for the TRUE arm and rig (the measurement noise itself: nothing can
  do better on average), mm; ``ratio`` = val RMS / floor (the target is ≤ 1.2);
* ``nominal``: the validation RMS of the uncalibrated arm (rig frames fitted), mm;
* ``time``: wall time of one :func:`kincal.calibration.calibrate.calibrate` call (method
  ``zrm-mdh``: ZRM identification, exact conversion to Hayati MDH, statistics), median of 3, s.

A second table: compensation on the TRUE arm with the program's joints given
(:func:`kincal.compensation.targets.compensate`, targets as in ``bench_compensate.py``), and how
far the compensated joints are from the program's (the redundancy kept; the track held).

Run from the repository root: ``python benchmarks/bench_axes.py`` (about a minute on one core).
Timings depend on the machine; the other numbers are seeded and repeatable.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from kincal.calibration.calibrate import calibrate
from kincal.calibration.quality import complete_count
from kincal.robots import load_robot
from kincal.sim.simulate import simulate_sets

ARMS = ("franka-panda", "staubli-tx60-track", "adept-cobra600", "staubli-tx60")
SEED = 20261214
N_CAL, N_VAL = 100, 300


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(a * a, axis=1))))


def run_arm(name: str, orientation: bool, seed: int = SEED) -> dict:
    """One twin of ``name``; the numbers of the table (lengths mm, time s)."""
    robot = load_robot(name)
    (cal, val), truth = simulate_sets(robot, (N_CAL, N_VAL), seed=seed, orientation=orientation)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = calibrate(robot, cal, "zrm-mdh", validation=val)
        times.append(time.perf_counter() - t0)
    em = "pose" if orientation else "position"
    q_val = robot.to_model_joints(val.q)
    predicted = res.model.fk(q_val)[:, :3, 3]
    floor = _rms(truth.true_poses(val.q)[:, :3, 3] - val.position)
    after = _rms(predicted - val.position)
    return {"arm": name, "joints": "".join(robot.model.joint_types), "error_model": em,
            "N": complete_count(robot.model.joint_types, em), "rank": res.analysis.rank,
            "val_rms": after, "floor": floor, "ratio": after / floor,
            "nominal": float(res.validation["before"]["pos_rms"]), "time_s": float(np.median(times)),
            "converged": bool(res.fit.converged), "warnings": [str(w) for w in res.warnings],
            "track_span_mm": float(np.ptp(cal.q[:, 0])) if robot.model.joint_types[0] == "P" else None,
            "tracker_range_m": (float(np.linalg.norm(cal.position, axis=1).min() / 1000),
                                float(np.linalg.norm(cal.position, axis=1).max() / 1000))}


def run_compensation(name: str, orientation: bool, seed: int = SEED, n_targets: int = 300) -> dict:
    """Compensation on the TRUE arm, the program's joints given (kincal.sim.compensation's targets:
    the true arm's poses at joints spread over the ranges, a third near the limits): mean / max
    true position error after compensation (mm), the ok fraction, and how far the compensated
    joints are from the program's (largest revolute change, deg; largest prismatic change, mm;
    the share of rows whose prismatic joints did not move at all)."""
    import os
    import tempfile

    from kincal.compensation.targets import compensate
    from kincal.io.calfile import load_calibration, save_calibration
    from kincal.kinematics.transforms import inv_T
    from kincal.sim.compensation import edge_joints

    robot = load_robot(name)
    (cal_set, val), truth = simulate_sets(robot, (N_CAL, N_VAL), seed=seed, orientation=orientation)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = calibrate(robot, cal_set, "zrm-mdh", validation=val)
        with tempfile.TemporaryDirectory() as tmp:
            save_calibration(res, os.path.join(tmp, "cal.json"))
            cal = load_calibration(os.path.join(tmp, "cal.json"))
    q_prog = edge_joints(robot, n_targets, np.random.default_rng([seed, 7]))
    tracker_T_target = truth.true_poses(q_prog)
    comp = compensate(cal, inv_T(cal.tracker_T_base) @ tracker_T_target, q_prog, position_only=not orientation)
    ok = comp.ok
    err = np.linalg.norm(truth.true_poses(comp.q)[:, :3, 3] - tracker_T_target[:, :3, 3], axis=1)[ok]
    rev = np.array([t == "R" for t in robot.model.joint_types])
    dq = comp.q[ok] - q_prog[ok]
    return {"ok": float(ok.mean()), "after_mean": float(err.mean()) if ok.any() else float("nan"),
            "after_max": float(err.max()) if ok.any() else float("nan"),
            "max_dq_deg": float(np.rad2deg(np.abs(dq[:, rev]).max())) if ok.any() else float("nan"),
            "max_dp_mm": float(np.abs(dq[:, ~rev]).max()) if (~rev).any() and ok.any() else None,
            "p_kept": float(np.mean(np.all(dq[:, ~rev] == 0.0, axis=1))) if (~rev).any() and ok.any() else None}


def main() -> None:
    print("| arm | joints | data | N = 4R+2P+6 | rank | validation RMS (mm) | noise floor (mm) | ratio "
          "| nominal (mm) | time per identification (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    notes = []
    for name in ARMS:
        for orientation in (True, False):
            r = run_arm(name, orientation)
            print(f"| {r['arm']} | {r['joints']} | {r['error_model']} | {r['N']} | {r['rank']} | {r['val_rms']:.4f} "
                  f"| {r['floor']:.4f} | {r['ratio']:.3f} | {r['nominal']:.3f} | {r['time_s']:.2f} |")
            if r["warnings"] or not r["converged"]:
                notes.append(f"{name} {r['error_model']}: converged={r['converged']} {r['warnings']}")
            if r["track_span_mm"] is not None and orientation:
                notes.append(f"{name}: calibration poses span {r['track_span_mm']:.0f} mm of the track")
            if orientation:
                notes.append(f"{name}: tracker-to-target range {r['tracker_range_m'][0]:.2f}–"
                             f"{r['tracker_range_m'][1]:.2f} m")
    for n in notes:
        print("*", n)
    print()
    print("| arm | data | ok | mean error after compensation, true arm (mm) | max (mm) | largest revolute change "
          "from the program (deg) | largest prismatic change (mm) | rows with prismatic joints unmoved |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in ARMS:
        for orientation in (True, False):
            c = run_compensation(name, orientation)
            p = "–" if c["max_dp_mm"] is None else f"{c['max_dp_mm']:.4f}"
            k = "–" if c["p_kept"] is None else f"{100 * c['p_kept']:.1f} %"
            print(f"| {name} | {'pose' if orientation else 'position'} | {100 * c['ok']:.1f} % | {c['after_mean']:.4f} "
                  f"| {c['after_max']:.4f} | {c['max_dq_deg']:.4f} | {p} | {k} |")


if __name__ == "__main__":
    main()
