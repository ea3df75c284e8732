"""FIGAROH side of ``bench_peers.py``: geometric calibration of one data set with FIGAROH, print JSON.

Standalone on purpose: it runs with the python of ``benchmarks/.venvs/figaroh`` (FIGAROH and
Pinocchio, PyPI ``figaroh`` and ``pin``), so it imports nothing from kincal::

    benchmarks/.venvs/figaroh/bin/python benchmarks/figaroh_runner.py DATA.npz ARM.urdf \\
        --data pose|position [--warmup 1] [--repeats 3] [--min-time 1.0]

``ARM.urdf`` is kincal's URDF export of the nominal arm (``kincal export ROBOT --format urdf``):
``world`` → joints → ``flange`` → ``tool0``, metres. ``DATA.npz`` holds (mm, rad)

==================  ==========================================================================
``q``               (N, n) calibration joint values (the URDF's joint variables)
``position``        (N, 3) measured target positions in the tracker frame
``quaternion``      (N, 4) measured target orientations, scalar first; (0, 4) for positions only
``sigma_p``         position noise σ, mm (one number: FIGAROH weights all rows alike)
``sigma_r``         orientation noise σ, rad
``q_val``           (M, n) validation joint values
``check_q``, ``check_position``  kincal's nominal FK with its registered rig frames, to report
                    how far FIGAROH's own closed-form start frames put the nominal arm (mm)
==================  ==========================================================================

The calibration follows FIGAROH's documented workflow: a unified YAML configuration
(``tasks.calibration``: ``full_params`` level, base and tool frames unknown, markers measuring
x, y, z (and the three orientations for full poses)), a ``BaseCalibration`` subclass whose
``cost_function`` is FIGAROH's SE(3) log-map residual (``_compute_logmap_residuals``, position
error in the world, i.e. tracker, frame as kincal's) weighted by 1/σ
(``apply_measurement_weighting``), ``initialize()`` (data, FIGAROH's structural QR selection of
the identifiable parameters) and ``solve_optimisation(method="lm")`` (its closed-form frame start,
then ``scipy.optimize.least_squares`` with Levenberg–Marquardt and finite differences). Only
``solve_optimisation`` is timed, as kincal's identification is timed without its analysis. One
fit (``max_iterations=1``): no outlier rounds, as kincal's fit has none.

Output (one JSON object): best and all wall times, success and message of ``least_squares``,
its number of function evaluations, the number of parameters, the calibrated FK positions on
``q_val`` (mm) and versions.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
import time
import warnings
from importlib.metadata import version
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore")
logging.disable(logging.CRITICAL)

import pinocchio as pin  # noqa: E402
from figaroh.calibration.base_calibration import BaseCalibration  # noqa: E402
from figaroh.calibration.calibration_tools import calc_updated_fkm  # noqa: E402

DOF = ("x1", "y1", "z1", "phix1", "phiy1", "phiz1")


class TrackerCalibration(BaseCalibration):
    """Laser-tracker calibration: world-frame position error, angle-axis orientation error, 1/σ weights."""

    def cost_function(self, var):
        est = calc_updated_fkm(self.model, self.data, var, self.q_measured, self.calib_config)
        res = self._compute_logmap_residuals(self.PEE_measured, est, position_frame="world")
        return self.apply_measurement_weighting(res)


class ArmWrapper:
    """The ``model`` / ``data`` / ``q0`` a FIGAROH calibration needs, from a URDF."""

    def __init__(self, urdf: str):
        self.model = pin.buildModelFromUrdf(urdf)
        self.data = self.model.createData()
        self.q0 = pin.neutral(self.model)


def write_config(path: Path, data_csv: Path, joints: list[str], full_pose: bool, n: int) -> None:
    import yaml

    cfg = {
        "schema_version": "2.0",
        "robot": {"name": "arm", "properties": {"joints": {"active_joints": joints}}},
        "tasks": {"calibration": {
            "type": "kinematic_calibration",
            "parameters": {"calibration_level": "full_params", "include_non_geometric": False,
                           "outlier_threshold": 1.0},
            "kinematics": {"base_frame": "universe", "tool_frame": "tool0"},
            "measurements": {
                "markers": [{"name": "target", "measurable_dof": [True] * 3 + [full_pose] * 3}],
                "poses": {"base_pose": [0.0] * 6, "tool_pose": [0.0] * 6},
            },
            "data": {"source_file": str(data_csv), "validation_data_file": "", "sample_configurations_file": "",
                     "number_of_samples": n},
        }},
    }
    path.write_text(yaml.safe_dump(cfg, sort_keys=False), encoding="utf-8")


def write_data(path: Path, joints: list[str], q, position_m, rpy) -> None:
    cols = {"x1": position_m[:, 0], "y1": position_m[:, 1], "z1": position_m[:, 2]}
    if rpy is not None:
        cols.update({"phix1": rpy[:, 0], "phiy1": rpy[:, 1], "phiz1": rpy[:, 2]})
    for j, name in enumerate(joints):
        cols[name] = q[:, j]
    names = list(cols)
    rows = np.column_stack([cols[c] for c in names])
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(names) + "\n")
        for r in rows:
            f.write(",".join(repr(float(x)) for x in r) + "\n")


def quat_to_rpy(quat) -> np.ndarray:
    out = np.empty((len(quat), 3))
    for i, (w, x, y, z) in enumerate(quat):
        R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        out[i] = pin.rpy.matrixToRpy(R)
    return out


def predict_positions_mm(cal: TrackerCalibration, var, q) -> np.ndarray:
    """Calibrated target positions (M, 3), mm, at joint values ``q`` (M, n)."""
    cfg = cal.calib_config
    q_full = np.tile(cal.robot.q0, (len(q), 1))
    q_full[:, cfg["config_idx"]] = q
    saved = cfg["NbSample"]
    cfg["NbSample"] = len(q)
    try:
        flat = calc_updated_fkm(cal.model, cal.data, var, q_full, cfg)
    finally:
        cfg["NbSample"] = saved
    n_dof = cfg["calibration_index"]
    return flat.reshape(n_dof, len(q))[:3].T * 1000.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data")
    ap.add_argument("urdf")
    ap.add_argument("--data", dest="kind", choices=("pose", "position"), required=True)
    ap.add_argument("--warmup", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--min-time", type=float, default=0.0, help="keep timing until the timed runs cover this "
                    "many seconds (and --repeats runs are done)")
    args = ap.parse_args(argv)
    with np.load(args.data) as f:
        d = {k: f[k] for k in f.files}
    full_pose = args.kind == "pose"
    arm = ArmWrapper(args.urdf)
    joints = [arm.model.names[i] for i in range(1, arm.model.njoints)]
    if len(joints) != d["q"].shape[1]:
        raise SystemExit(f"the URDF has {len(joints)} joints, the data {d['q'].shape[1]}")
    with tempfile.TemporaryDirectory(prefix="figaroh_runner_") as tmp:
        csv, yml = Path(tmp) / "data.csv", Path(tmp) / "config.yaml"
        write_data(csv, joints, d["q"], d["position"] / 1000.0, quat_to_rpy(d["quaternion"]) if full_pose else None)
        write_config(yml, csv, joints, full_pose, len(d["q"]))
        # apply_measurement_weighting reads these (m, rad); the unified YAML has no key that reaches them
        std = {"position": float(d["sigma_p"]) / 1000.0, "orientation": float(d["sigma_r"])}

        def setup() -> TrackerCalibration:
            cal = TrackerCalibration(arm, str(yml))
            cal.calib_config["known_baseframe"] = False
            cal.calib_config["known_tipframe"] = False
            cal.calib_config["measurement_std"] = std
            cal.initialize()
            return cal

        def fit(cal):
            return cal.solve_optimisation(method="lm", max_iterations=1, enable_logging=False)

        for _ in range(args.warmup):
            fit(setup())
        times = []
        while len(times) < max(args.repeats, 1) or sum(times) < args.min_time:
            cal = setup()
            t0 = time.perf_counter()
            result, _ = fit(cal)
            times.append(time.perf_counter() - t0)
        names = list(cal.calib_config["param_name"])
        start = cal.initial_frame_guess()
        var0 = np.array([start.get(n, 0.0) for n in names])
        p_start = predict_positions_mm(cal, var0, d["check_q"])
        p_val = predict_positions_mm(cal, result.x, d["q_val"])
    out = {
        "tool": "figaroh",
        "version": f"figaroh {version('figaroh')}, pin {version('pin')}, numpy {np.__version__}",
        "model": "figaroh full_params",
        "n_free": len(names),
        "param_names": names,
        "time_s": min(times),
        "times_s": times,
        "warmup": args.warmup,
        "converged": bool(result.success),
        "status": int(result.status),
        "message": str(result.message),
        "nfev": int(result.nfev),
        "iterations": None,
        "fk_check_mm": float(np.abs(p_start - d["check_position"]).max()),
        "val_position": p_val.tolist(),
        "python": sys.version.split()[0],
    }
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
