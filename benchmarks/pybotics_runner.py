"""pybotics side of ``bench_identify.py``: calibrate one data set with pybotics, print JSON.

Standalone on purpose: it runs in its own virtual environment (pybotics 3.1.2 requires
numpy < 2, kincal's environment has numpy 2), so it imports neither kincal nor anything from
this repository. ``bench_identify.py`` writes the data, runs this script with that
environment's python and reads the JSON it prints on stdout::

    benchmarks/.venvs/pybotics/bin/python benchmarks/pybotics_runner.py DATA.npz [--repeats 3] [--warmup 1]

``DATA.npz`` holds (lengths mm, angles rad):

==================  ===========================================================================
``q``               (N, 6) calibration joint values
``position``        (N, 3) measured target positions in the tracker frame
``q_val``           (M, 6) validation joint values
``mdh``             (6, 4) nominal Craig modified-DH table in pybotics' column order
                    (alpha, a, theta, d); link i is ``Rx(alpha) Tx(a) Rz(theta + q_i) Tz(d)``
``world``           (4, 4) initial ``tracker_T_base`` (kincal's closed-form registration)
``tool``            (4, 4) initial ``flange_T_target`` (same registration)
``kc_mask``         (24,) bool, free kinematic-chain parameters, pybotics' vector order
``world_mask``      (6,) bool, free world-frame parameters (x, y, z, Euler ZYX angles)
``tool_mask``       (6,) bool, free tool parameters (same layout)
``check_q``         (K, 6) joint values whose nominal FK is compared with ``check_position``
``check_position``  (K, 3) kincal's FK of the same nominal model and frames, for the check
==================  ===========================================================================

The calibration is the one pybotics documents: an ``OptimizationHandler`` holding a copy of
the robot and the masks, and pybotics' own ``optimize_accuracy`` cost (one residual per pose,
the norm of the position error) handed to ``scipy.optimize.least_squares`` with its defaults
(trust-region reflective, finite-difference Jacobian, ftol = xtol = gtol = 1e-8).

Output (one JSON object): best and all wall times of ``least_squares`` (``time.perf_counter``,
handler construction included), its status, message, number of cost evaluations, the final
cost, the number of free parameters, the nominal-FK check (max position difference, mm), the
calibrated FK positions on ``q_val`` and versions.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import pybotics
import scipy
import scipy.optimize
from pybotics.kinematic_chain import MDHKinematicChain
from pybotics.optimization import OptimizationHandler, optimize_accuracy
from pybotics.robot import Robot
from pybotics.tool import Tool


def build_robot(mdh: np.ndarray, world: np.ndarray, tool: np.ndarray) -> Robot:
    """A pybotics robot from a Craig MDH table (alpha, a, theta, d) and the rig frames."""
    chain = MDHKinematicChain(np.array(mdh, dtype=float))
    return Robot(chain, tool=Tool(matrix=np.array(tool, dtype=float)), world_frame=np.array(world, dtype=float))


def positions(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Target positions (M, 3) by pybotics' per-pose FK."""
    return np.array([robot.fk(qi)[:3, 3] for qi in q])


def calibrate_once(d) -> tuple[float, object, OptimizationHandler]:
    t0 = time.perf_counter()
    handler = OptimizationHandler(
        robot=build_robot(d["mdh"], d["world"], d["tool"]),
        kinematic_chain_mask=[bool(b) for b in d["kc_mask"]],
        tool_mask=[bool(b) for b in d["tool_mask"]],
        world_mask=[bool(b) for b in d["world_mask"]],
    )
    x0 = handler.generate_optimization_vector()
    result = scipy.optimize.least_squares(optimize_accuracy, x0, args=(handler, d["q"], d["position"]))
    elapsed = time.perf_counter() - t0
    handler.apply_optimization_vector(result.x)
    return elapsed, result, handler


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", help="npz written by bench_identify.py")
    ap.add_argument("--repeats", type=int, default=1, help="calibrations to time; the best is reported")
    ap.add_argument("--warmup", type=int, default=0, help="untimed calibrations before the timed ones")
    ap.add_argument("--min-time", type=float, default=0.0, help="keep timing until the timed calibrations cover "
                    "this many seconds (and --repeats are done)")
    args = ap.parse_args(argv)
    with np.load(args.data) as f:
        d = {k: f[k] for k in f.files}

    nominal = build_robot(d["mdh"], d["world"], d["tool"])
    fk_check = float(np.abs(positions(nominal, d["check_q"]) - d["check_position"]).max())

    for _ in range(args.warmup):
        calibrate_once(d)
    times, result, handler = [], None, None
    while len(times) < max(args.repeats, 1) or sum(times) < args.min_time:
        t, result, handler = calibrate_once(d)
        times.append(t)
    p_val = positions(handler.robot, d["q_val"])
    out = {
        "tool": "pybotics",
        "pybotics_version": getattr(pybotics, "__version__", None) or _dist_version("pybotics"),
        "numpy_version": np.__version__,
        "scipy_version": scipy.__version__,
        "python": sys.version.split()[0],
        "n_poses": int(len(d["q"])),
        "n_free": int(len(result.x)),
        "time_s": min(times),
        "times_s": times,
        "warmup": args.warmup,
        "status": int(result.status),
        "success": bool(result.success),
        "message": str(result.message),
        "nfev": int(result.nfev),  # cost evaluations by the solver, finite-difference ones not included
        "njev": int(result.njev) if result.njev is not None else None,  # Jacobians (n_free evaluations each)
        "cost": float(2.0 * result.cost),  # sum of squared position-error norms, mm²
        "fk_check_mm": fk_check,
        "val_position": p_val.tolist(),
    }
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")
    return 0


def _dist_version(name: str):
    try:
        from importlib.metadata import version

        return version(name)
    except Exception:
        return None


if __name__ == "__main__":
    sys.exit(main())
