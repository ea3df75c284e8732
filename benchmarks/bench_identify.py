"""Identification speed and accuracy of kincal, side by side with pybotics, on one seeded twin.

The twin
--------
The truth is the built-in ``kuka-kr6-r900``, whose nominal description is a Craig modified-DH
table, with that table perturbed directly: every ``a``, ``d`` gets a normal error of σ 0.15 mm
and every ``alpha``, ``theta`` one of σ 0.5 mrad. The arm was chosen (rather than, say, the
TX60 in ZRM) because pybotics knows Craig MDH only. With the truth *being* a Craig table, both
tools identify exactly the same parameterisation, and that parameterisation contains the truth,
so any difference in accuracy comes from the solver and the residual, not from one model
being able to represent the arm and the other not. (Craig MDH cannot represent a tilt between
the parallel axes A2 and A3. That does not matter here because the truth is a Craig table, but
on a real arm it would.)

The rig: ``tracker_T_base`` is a seeded random frame 2–3 m from the robot (random yaw, tilt
< 1°); the target sits about 100 mm from the flange (``flange_T_target`` translation
(40, −25, 95) mm, rotated about 0.36 rad). Joint values come from :func:`kincal.robots.workspace.sample_poses`
(within the joint limits, away from singularities). Measurement noise is σ 0.01 mm per position axis and
1e-4 rad per orientation axis. There are two calibration sets, of 50 and of 5,000 poses, and
one validation set of 500 poses, noise-free, from the truth.

What is timed (best of several ``time.perf_counter`` runs after one untimed warm-up)
-----------------------------------------------------------------------------------
* ``kincal LM pose``: :func:`kincal.calibration.identify.levenberg_marquardt` alone, full-pose residuals
  (6 per pose), started from the nominal table with the rig frames from
  :func:`~kincal.calibration.identify.register_rig` and run over the free set that
  :func:`~kincal.calibration.identify.analyze` keeps (29 of 36 coordinates for this arm). Targets: 50
  poses in ≤ 50 ms, 5,000 poses in ≤ 1 s.
* ``kincal LM position``: the same, on the same poses with the orientations dropped and
  position residuals (3 per pose; 26 free coordinates). This is the data pybotics sees.
* ``kincal LM zrm pose`` / ``position``: the same LM in the ZRM (kincal's default model and the
  ``kincal`` row of ``bench_peers.py``), from :func:`~kincal.kinematics.convert.to_zrm` of the nominal
  table with the rig registered the same way, over ``analyze``'s free set.
* ``kincal calibrate zrm``: the whole :func:`kincal.calibration.calibrate.calibrate` pipeline (rig
  registration, rig-only fit, analysis, ZRM identification, statistics, validation) with its
  default method ``zrm``. ZRM represents any serial chain exactly, so it contains the truth too.
* ``pybotics``: ``benchmarks/pybotics_runner.py`` run with the python of a separate
  environment, because pybotics 3.1.2 needs numpy < 2. It calibrates with the approach
  pybotics documents: an ``OptimizationHandler`` with masks, and its ``optimize_accuracy`` cost
  (one residual per pose, the norm of the position error) handed to
  ``scipy.optimize.least_squares`` with default settings. For a fair start it gets the same
  registered ``tracker_T_base`` and ``flange_T_target`` as kincal (pybotics has no registration
  step) and the same free parameters as ``kincal LM position``: the same link-table entries,
  all six world-frame parameters and the three tool translations. Its timing covers only the
  ``least_squares`` call (and building the handler), not starting python or reading the data.

Accuracy is the validation position error ``|p_model(q) − p_true(q)|`` over the 500
noise-free validation poses, in mm, for every row. The BLAS is pinned to one thread
(``OPENBLAS_NUM_THREADS=1``, set below before numpy is imported, and passed on to the pybotics
process): on this 2-core machine these small problems run faster single-threaded.
``KINCAL_BENCH_BLAS_THREADS`` overrides the value.

Run from the repository root::

    python benchmarks/bench_identify.py                 # about 1–2 min, most of it pybotics at 5,000 poses
    python benchmarks/bench_identify.py --no-pybotics   # kincal only, a few seconds
    python benchmarks/bench_identify.py --profile       # also cProfile kincal's LM

pybotics lives in its own venv (default ``benchmarks/.venvs/pybotics``, or ``--pybotics-python``)::

    bash benchmarks/setup_peers.sh pybotics

Results are printed and written to ``benchmarks/results/identify.json``.
"""

from __future__ import annotations

import os

# Before numpy is imported: a single BLAS thread (see the module docstring).
os.environ["OPENBLAS_NUM_THREADS"] = os.environ.get("KINCAL_BENCH_BLAS_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

try:
    import kincal  # noqa: F401
except ImportError:  # running from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import kincal  # noqa: E402
from kincal.calibration.calibrate import calibrate  # noqa: E402
from kincal.calibration.identify import Weights, analyze, levenberg_marquardt, register_rig  # noqa: E402
from kincal.kinematics.convert import to_zrm  # noqa: E402
from kincal.kinematics.transforms import exp_so3, make_T, matrix_to_quat, rotx, roty, rotz  # noqa: E402
from kincal.measurements import Measurements  # noqa: E402
from kincal.robots import load_robot  # noqa: E402
from kincal.robots.workspace import sample_poses  # noqa: E402

HERE = Path(__file__).resolve().parent
SEED = 20261213
ROBOT = "kuka-kr6-r900"
SIGMA_P = 0.01  # mm, per axis
SIGMA_R = 1e-4  # rad, per axis
GEOM_SIGMA_LEN = 0.15  # mm
GEOM_SIGMA_ANG = 0.5e-3  # rad
TARGET_OFFSET = np.array([40.0, -25.0, 95.0])  # mm, |t| ≈ 106 mm
DEFAULT_PYBOTICS_PYTHON = str(HERE / ".venvs" / "pybotics" / "bin" / "python")  # benchmarks/setup_peers.sh
VENV_HINT = "bash benchmarks/setup_peers.sh pybotics"
TARGETS_S = {50: 0.050, 5000: 1.0}  # kincal LM (pose) targets
_PYB_ORDER = ("alpha", "a", "theta", "d")  # pybotics' per-link parameter order


# --------------------------------------------------------------------------------------------
# The twin
# --------------------------------------------------------------------------------------------


def build_twin(seed: int, sizes: tuple[int, ...], n_val: int):
    """Truth model, nominal model and the measurement sets, all from ``seed``."""
    ss = np.random.SeedSequence(seed)
    rng_truth, rng_val, *rng_sets = [np.random.default_rng(s) for s in ss.spawn(2 + len(sizes))]
    robot = load_robot(ROBOT)
    nominal = robot.model
    n = nominal.n_joints
    true_geom = replace(
        nominal,
        a=nominal.a + rng_truth.normal(0.0, GEOM_SIGMA_LEN, n),
        d=nominal.d + rng_truth.normal(0.0, GEOM_SIGMA_LEN, n),
        alpha=nominal.alpha + rng_truth.normal(0.0, GEOM_SIGMA_ANG, n),
        theta=nominal.theta + rng_truth.normal(0.0, GEOM_SIGMA_ANG, n),
    )
    dist = rng_truth.uniform(2000.0, 3000.0)
    az = rng_truth.uniform(-np.pi, np.pi)
    yaw = rng_truth.uniform(-np.pi, np.pi)
    tilt = rng_truth.uniform(-np.deg2rad(1.0), np.deg2rad(1.0), 2)
    height = rng_truth.uniform(-500.0, 0.0)
    horiz = np.sqrt(dist**2 - height**2)
    tracker_T_base = make_T(rotz(yaw) @ roty(tilt[0]) @ rotx(tilt[1]),
                            np.array([horiz * np.cos(az), horiz * np.sin(az), height]))
    flange_T_target = make_T(rotx(0.3) @ roty(-0.2), TARGET_OFFSET)
    truth = true_geom.with_frames(base=tracker_T_base, tool=flange_T_target)

    def measure(q, rng):
        T = truth.fk(q)
        p = T[:, :3, 3] + rng.normal(0.0, SIGMA_P, (len(q), 3))
        R = exp_so3(rng.normal(0.0, SIGMA_R, (len(q), 3))) @ T[:, :3, :3]
        return Measurements(q=q, position=p, quaternion=matrix_to_quat(R),
                            sigma_p=np.full(len(q), SIGMA_P), sigma_r=np.full(len(q), SIGMA_R))

    sets = {}
    for N, rng in zip(sizes, rng_sets):
        q = sample_poses(robot, N, rng)
        sets[N] = measure(q, rng)
    q_val = sample_poses(robot, n_val, rng_val)
    T_val = truth.fk(q_val)
    val = Measurements(q=q_val, position=T_val[:, :3, 3], quaternion=matrix_to_quat(T_val[:, :3, :3]))
    info = {"robot": ROBOT, "seed": seed, "tracker_distance_mm": float(np.linalg.norm(tracker_T_base[:3, 3])),
            "target_offset_mm": float(np.linalg.norm(TARGET_OFFSET)), "sigma_p_mm": SIGMA_P, "sigma_r_rad": SIGMA_R,
            "geometry_sigma_mm": GEOM_SIGMA_LEN, "geometry_sigma_rad": GEOM_SIGMA_ANG, "n_validation": n_val}
    return robot, nominal, truth, sets, val, info


def position_only(meas: Measurements) -> Measurements:
    return Measurements(q=meas.q, position=meas.position, sigma_p=meas.sigma_p, rows=meas.rows,
                        joint_types=meas.joint_types)


def val_errors(model, val: Measurements) -> dict:
    return pos_errors(model.fk(val.q)[:, :3, 3], val)


def pos_errors(p, val: Measurements) -> dict:
    e = np.linalg.norm(np.asarray(p) - val.position, axis=1)
    return {"mean_mm": float(e.mean()), "max_mm": float(e.max()), "rms_mm": float(np.sqrt((e * e).mean()))}


# --------------------------------------------------------------------------------------------
# Timing helpers
# --------------------------------------------------------------------------------------------


#: Best user CPU time (``resource.getrusage``, s) of the last :func:`best_time` call: on a shared
#: machine the better estimate of an idle machine's wall time.
LAST_CPU = [0.0]


def best_time(fn, repeats: int, *args, **kwargs):
    """(best wall time in s, all times, last result) of ``repeats`` calls ``fn(*args, **kwargs)`` after
    one warm-up call; the best user CPU time goes to ``LAST_CPU[0]``."""
    import resource

    out = fn(*args, **kwargs)
    times, cpu = [], []
    for _ in range(max(repeats, 1)):
        u0, t0 = resource.getrusage(resource.RUSAGE_SELF).ru_utime, time.perf_counter()
        out = fn(*args, **kwargs)
        times.append(time.perf_counter() - t0)
        cpu.append(resource.getrusage(resource.RUSAGE_SELF).ru_utime - u0)
    LAST_CPU[0] = min(cpu)
    return min(times), times, out


def environment() -> dict:
    env = {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
           "kincal": kincal.__version__, "machine": platform.machine(), "cpus": os.cpu_count(),
           "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")}
    for var in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OMP_NUM_THREADS"):
        if var in os.environ:
            env[var] = os.environ[var]
    return env


# --------------------------------------------------------------------------------------------
# pybotics
# --------------------------------------------------------------------------------------------


def pybotics_masks(nominal, kept_position: tuple[str, ...]):
    """pybotics masks equal to kincal's free set for position residuals."""
    kept = set(kept_position)
    kc = np.zeros(4 * nominal.n_joints, dtype=bool)
    for i in range(nominal.n_joints):
        for j, c in enumerate(_PYB_ORDER):
            kc[4 * i + j] = f"{c}{i + 1}" in kept

    def frame_mask(prefix):
        groups = []
        for part in (("tx", "ty", "tz"), ("rx", "ry", "rz")):
            flags = [f"{prefix}.{s}" in kept for s in part]
            if any(flags) and not all(flags):
                # kincal's frame coordinates are a twist, pybotics' x, y, z and Euler ZYX angles:
                # only whole groups correspond.
                raise RuntimeError(f"{prefix}: partial free set {flags} has no pybotics equivalent")
            groups += [all(flags)] * 3
        return np.array(groups, dtype=bool)

    return kc, frame_mask("base"), frame_mask("tool")


def craig_table_pybotics(model) -> np.ndarray:
    """kincal CraigMDHModel → pybotics' (n, 4) table (alpha, a, theta, d), same link transforms."""
    # kincal: Tx(a) Rx(alpha) Rz(theta + q) Tz(d); pybotics: Rx(alpha) Tx(a) Rz(theta + q) Tz(d);
    # Tx and Rx commute, so the two are the same transform.
    return np.column_stack([model.alpha, model.a, model.theta, model.d])


def run_pybotics(python: str, registered, meas: Measurements, val: Measurements, kept_position, repeats: int,
                 workdir: Path, warmup: int = 0, min_time: float = 0.0) -> dict:
    kc_mask, world_mask, tool_mask = pybotics_masks(registered, kept_position)
    path = workdir / f"pybotics_{meas.n_poses}.npz"
    np.savez(path, q=meas.q, position=meas.position, q_val=val.q, mdh=craig_table_pybotics(registered),
             world=registered.base, tool=registered.tool, kc_mask=kc_mask, world_mask=world_mask,
             tool_mask=tool_mask, check_q=val.q[:20], check_position=registered.fk(val.q[:20])[:, :3, 3])
    env = dict(os.environ)
    cmd = [python, str(HERE / "pybotics_runner.py"), str(path), "--repeats", str(repeats), "--warmup", str(warmup),
           "--min-time", str(min_time)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"pybotics runner failed ({proc.returncode}):\n{proc.stderr}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = wall
    out["n_free_masks"] = int(kc_mask.sum() + world_mask.sum() + tool_mask.sum())
    out["validation"] = pos_errors(np.array(out.pop("val_position")), val)
    return out


# --------------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------------


def profile_lm(registered, meas, kept, weights, label: str, top: int = 14) -> str:
    pr = cProfile.Profile()
    pr.enable()
    levenberg_marquardt(registered, meas, kept, weights, "pose")
    pr.disable()
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(top)
    lines = [ln for ln in s.getvalue().splitlines() if ln.strip()]
    return f"\ncProfile of kincal LM (pose), {label} (sorted by own time):\n" + "\n".join(lines[:top + 8])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 5000], help="calibration set sizes")
    ap.add_argument("--n-val", type=int, default=500, help="validation poses")
    ap.add_argument("--repeats", type=int, default=15, help="timed kincal repeats for ≤ 500 poses (best kept)")
    ap.add_argument("--repeats-large", type=int, default=5, help="timed kincal repeats above 500 poses")
    ap.add_argument("--pyb-repeats", type=int, default=3, help="timed pybotics repeats for ≤ 500 poses")
    ap.add_argument("--pyb-repeats-large", type=int, default=1, help="timed pybotics repeats above 500 poses")
    ap.add_argument("--pybotics-python", default=os.environ.get("PYBOTICS_PYTHON", DEFAULT_PYBOTICS_PYTHON))
    ap.add_argument("--no-pybotics", action="store_true", help="skip the pybotics column")
    ap.add_argument("--profile", action="store_true", help="cProfile kincal's LM at each size")
    ap.add_argument("--out", default=str(HERE / "results" / "identify.json"))
    args = ap.parse_args(argv)

    env = environment()
    print("kincal identification benchmark vs pybotics")
    print(f"  python {env['python']}, numpy {env['numpy']}, scipy {env['scipy']}, kincal {env['kincal']}, "
          f"{env['machine']}, {env['cpus']} cpu")
    print(f"  OPENBLAS_NUM_THREADS={env['OPENBLAS_NUM_THREADS']} (set by this script before importing numpy: "
          f"these small problems run faster on one BLAS thread on a 2-core machine; the pybotics process "
          f"inherits it)")

    robot, nominal, truth, sets, val, info = build_twin(args.seed, tuple(args.sizes), args.n_val)
    print(f"  twin: {ROBOT} Craig-MDH table perturbed (σ {GEOM_SIGMA_LEN} mm, {GEOM_SIGMA_ANG * 1e3} mrad), "
          f"tracker {info['tracker_distance_mm'] / 1000:.2f} m away, target offset "
          f"{info['target_offset_mm']:.0f} mm, noise σ {SIGMA_P} mm / {SIGMA_R:g} rad; "
          f"{args.n_val} noise-free validation poses; seed {args.seed}")

    pyb_python = None
    if not args.no_pybotics:
        if Path(args.pybotics_python).exists():
            pyb_python = args.pybotics_python
        else:
            print(f"\n  pybotics: no python at {args.pybotics_python}; skipping the pybotics column. Create it with\n"
                  f"      {VENV_HINT}\n  (or pass --pybotics-python / set PYBOTICS_PYTHON).")

    rows, cases, profiles = [], [], []
    with tempfile.TemporaryDirectory(prefix="kincal_bench_identify_") as tmp:
        for N in args.sizes:
            meas = sets[N]
            small = N <= 500
            reps = args.repeats if small else args.repeats_large
            w = Weights.from_measurements(meas)
            t_reg, _, registered = best_time(register_rig, reps, nominal, meas)
            t_an, _, an = best_time(analyze, reps, registered, meas, w, "pose")
            t_lm, times_lm, fit = best_time(
                levenberg_marquardt, reps, registered, meas, an.kept, w, "pose")
            cpu_lm = LAST_CPU[0]
            mpos = position_only(meas)
            wpos = Weights.from_measurements(mpos)
            an_p = analyze(registered, mpos, wpos, "position")
            t_lmp, times_lmp, fit_p = best_time(
                levenberg_marquardt, reps, registered, mpos, an_p.kept, wpos, "position")
            # kincal's default model, as bench_peers.py's "kincal" row: ZRM from the same registration
            zrm = {d: register_rig(to_zrm(nominal), m) for d, m in (("pose", meas), ("position", mpos))}
            zrm_rows = []
            for d, m, wd in (("pose", meas, w), ("position", mpos, wpos)):
                kept = analyze(zrm[d], m, wd, d).kept
                t_z, times_z, fit_z = best_time(levenberg_marquardt, reps, zrm[d], m, kept, wd, d)
                zrm_rows.append({"tool": f"kincal LM zrm {d}", "n_poses": N, "data": d, "n_free": len(fit_z.free),
                                 "time_s": t_z, "times_s": times_z, "cpu_s": LAST_CPU[0],
                                 "iterations": fit_z.iterations, "converged": bool(fit_z.converged),
                                 "sigma0": fit_z.sigma0, "validation": val_errors(fit_z.model, val)})
            t_cal, times_cal, res = best_time(calibrate, max(reps // 3, 1) if small else 1,
                                              robot, meas, "zrm", validation=val)
            case = {
                "n_poses": N,
                "before": val_errors(registered, val),
                "register_rig_s": t_reg, "analyze_s": t_an,
                "analysis": {"kept": list(an.kept), "redundant": list(an.redundant), "rank": an.rank,
                             "condition": an.condition},
                "analysis_position": {"kept": list(an_p.kept), "redundant": list(an_p.redundant)},
            }
            rows.append({"tool": "kincal LM pose", "n_poses": N, "data": "pose", "n_free": len(fit.free),
                         "time_s": t_lm, "times_s": times_lm, "cpu_s": cpu_lm, "iterations": fit.iterations,
                         "converged": bool(fit.converged), "sigma0": fit.sigma0,
                         "target_s": TARGETS_S.get(N), "validation": val_errors(fit.model, val)})
            rows.append({"tool": "kincal LM position", "n_poses": N, "data": "position", "n_free": len(fit_p.free),
                         "time_s": t_lmp, "times_s": times_lmp, "iterations": fit_p.iterations,
                         "converged": bool(fit_p.converged), "sigma0": fit_p.sigma0,
                         "validation": val_errors(fit_p.model, val)})
            rows += zrm_rows
            rows.append({"tool": "kincal calibrate zrm", "n_poses": N, "data": "pose", "n_free": len(res.fit.free),
                         "time_s": t_cal, "times_s": times_cal, "iterations": res.fit.iterations,
                         "converged": bool(res.fit.converged), "sigma0": res.fit.sigma0,
                         "validation": val_errors(res.model, val),
                         "validation_kincal_report_mean_mm": res.validation["after"]["pos_mean"]})
            if pyb_python:
                pr = run_pybotics(pyb_python, registered, meas, val, an_p.kept,
                                  args.pyb_repeats if small else args.pyb_repeats_large, Path(tmp))
                rows.append({"tool": "pybotics", "n_poses": N, "data": "position", "n_free": pr["n_free"],
                             "time_s": pr["time_s"], "times_s": pr["times_s"], "iterations": None,
                             "nfev": pr["nfev"], "njev": pr["njev"], "converged": pr["success"],
                             "message": pr["message"],
                             "fk_check_mm": pr["fk_check_mm"], "pybotics_version": pr["pybotics_version"],
                             "numpy_version": pr["numpy_version"], "process_wall_s": pr["process_wall_s"],
                             "validation": pr["validation"]})
            cases.append(case)
            if args.profile:
                profiles.append(profile_lm(registered, meas, an.kept, w, f"{N} poses"))

    # Ratio: pybotics' time over each row's time, same number of poses.
    pyb_t = {r["n_poses"]: r["time_s"] for r in rows if r["tool"] == "pybotics"}
    for r in rows:
        r["pybotics_over_this"] = pyb_t[r["n_poses"]] / r["time_s"] if r["n_poses"] in pyb_t else None

    print()
    hdr = (f"  {'tool':<22s} {'data':<8s} {'poses':>6s} {'free':>5s} {'time':>11s} {'val mean':>10s} "
           f"{'val max':>9s} {'pybotics/this':>14s}")
    print(hdr)
    print("  " + "-" * (len(hdr) - 2))
    for case in cases:
        N = case["n_poses"]
        b = case["before"]
        print(f"  {'(nominal, registered)':<22s} {'':<8s} {N:>6d} {'':>5s} {'':>11s} {b['mean_mm']:8.4f}mm "
              f"{b['max_mm']:7.4f}mm")
        for r in (r for r in rows if r["n_poses"] == N):
            t = r["time_s"]
            ts = f"{t * 1e3:8.1f} ms" if t < 1 else f"{t:8.2f} s "
            ratio = f"{r['pybotics_over_this']:13.1f}x" if r["pybotics_over_this"] else f"{'–':>14s}"
            v = r["validation"]
            print(f"  {r['tool']:<22s} {r['data']:<8s} {N:>6d} {r['n_free']:>5d} {ts:>11s} {v['mean_mm']:8.4f}mm "
                  f"{v['max_mm']:7.4f}mm {ratio}")
        print()
    print("  time: best wall time (time.perf_counter) of several runs after a warm-up; val: |p − p_true| over "
          f"{args.n_val} noise-free validation poses.")
    print("  kincal LM: levenberg_marquardt alone from the registered nominal over analyze()'s free set; "
          "calibrate zrm: the whole pipeline.")
    print("  pybotics: least_squares over its masked parameter vector with its position-norm residual "
          "(positions only), same start and free set as 'kincal LM position'.")
    for r in rows:
        if r["tool"] == "pybotics":
            print(f"  pybotics {r['n_poses']} poses: {r['nfev']} cost evaluations + {r['njev']} finite-difference "
                  f"Jacobians ({r['n_free']} evaluations each), {r['message']!r}, "
                  f"nominal FK check vs kincal {r['fk_check_mm']:.1e} mm")
        if r.get("target_s"):
            ok = "meets" if r["time_s"] <= r["target_s"] else "MISSES"
            print(f"  kincal LM pose {r['n_poses']} poses: {r['time_s'] * 1e3:.1f} ms (user CPU "
                  f"{r['cpu_s'] * 1e3:.1f} ms), {ok} the {r['target_s'] * 1e3:.0f} ms target ({r['iterations']} "
                  f"iterations, {r['n_free']} free; KINCAL_KERNEL={os.environ.get('KINCAL_KERNEL', '(unset)')})")
    for p in profiles:
        print(p)

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = {"benchmark": "identify", "environment": env, "twin": info, "cases": cases, "rows": rows,
               "pybotics": "skipped" if pyb_python is None else pyb_python}
    out.write_text(json.dumps(payload, indent=2, default=float) + "\n", encoding="utf-8")
    print(f"\n  results written to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
