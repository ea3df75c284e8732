"""kincal side by side with its peers, in one run: identification (pybotics, FIGAROH) and batched FK
(Robotics Toolbox, Pinocchio).

One command regenerates every number of the README's "Speed" section from scratch::

    bash benchmarks/setup_peers.sh                         # once: the peers' venvs, from PyPI
    python benchmarks/bench_peers.py --update-readme       # ~10 min on a busy 2-core machine

Identification
--------------
For each arm (``staubli-tx60``, ``kuka-kr6-r900``) one seeded digital twin
(:func:`kincal.sim.simulate.simulate_sets`: perturbed arm, random tracker 2–4 m away, tracker noise
and repeatability of the robot's data sheet, no compliance) is measured at 50, 500 and 5,000
random poses, plus 500 validation poses whose noise-free positions come from the truth
(:meth:`~kincal.sim.truth.Truth.true_poses`). Each set is used twice: full pose (position and
orientation) and position only (the same positions, orientations dropped). Every tool gets
exactly these arrays (model joint values, tracker-frame positions in mm) and starts from the same
nominal geometry and the same registered rig frames (:func:`~kincal.calibration.identify.register_rig`).

Rows, per data set:

``kincal``            :func:`~kincal.calibration.identify.levenberg_marquardt` in the ZRM (kincal's
                      default model, which represents any arm exactly) over the free set that
                      :func:`~kincal.calibration.identify.analyze` keeps. Its time is the identification:
                      the LM only, as for the peers (their free set and start are handed to them).
``kincal craig-mdh``  the same LM over pybotics' very parameterisation and free set (position data):
                      the same problem pybotics solves, to separate solver from model.
``kincal calibrate``  the whole :func:`~kincal.calibration.calibrate.calibrate` pipeline (``zrm``): rig
                      registration and fit, analysis, LM, statistics. For information.
``pybotics``          ``benchmarks/pybotics_runner.py`` in ``benchmarks/.venvs/pybotics``: its
                      documented ``OptimizationHandler`` + ``optimize_accuracy`` (one residual per pose,
                      the norm of the position error) in ``scipy.optimize.least_squares``. Craig MDH
                      only, positions only: no full-pose rows.
``figaroh``           ``benchmarks/figaroh_runner.py`` in ``benchmarks/.venvs/figaroh``: FIGAROH's
                      geometric calibration on kincal's URDF export of the same nominal arm.

Each tool: the same untimed warm-up count (``--warmup``), then timed runs until there are at
least ``--repeats`` (up to 500 poses; ``--repeats-large`` at 5,000) and they add up to at least
``--min-time`` seconds; the time is the fastest run (the machine is shared and runs slower in
phases of seconds, see benchmarks/README.md: every tool is sampled over a window of at least
``--min-time``, the peers' runners follow the same rule). Validation error =
``|p_tool(q) − p_true(q)|`` over the 500 validation poses, mm. Ratios are peer time / kincal time
for the same data set and data type in this run.

Accuracy verdict: data sets up to 500 poses are also fitted, untimed, on ``--realisations`` − 1
further twins (seeds ``seed+1 …``, everything drawn afresh, the same data for every tool); the
best peer is the one with the lowest validation mean averaged over the twins, and kincal is "as
accurate" when its paired difference from it (kincal − peer per twin, averaged) is at most two
standard errors of that difference, for the mean and for the max error
(:func:`accuracy_verdict`).

FK
--
10,000 seeded configurations of ``puma560`` within its limits. kincal ``model.fk(q)`` (batched),
RTB's ``DHRobot.fkine`` and compiled ``ETS.fkine`` of its zoo ``Puma560`` (the same arm) in
``benchmarks/.venvs/rtb``, and Pinocchio (``pin``, from the FIGAROH venv) on kincal's URDF export of
``puma560``. Every peer's poses are checked against kincal's (max position and rotation-element
difference); a peer whose poses differ is reported as such, not ranked.

The FK comparison runs after the identification. BLAS is pinned to one thread for every tool
(``OPENBLAS_NUM_THREADS`` = ``OMP_NUM_THREADS`` = ``MKL_NUM_THREADS`` = 1 before numpy is imported,
inherited by the peer processes): on this 2-core machine small problems run faster on one
thread, and no tool gets more cores than another.
``KINCAL_BENCH_BLAS_THREADS`` overrides it. Results: ``benchmarks/results/peers.json``.
"""

from __future__ import annotations

import os

_THREADS = os.environ.get("KINCAL_BENCH_BLAS_THREADS", "1")
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = _THREADS

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
try:
    import kincal  # noqa: F401
except ImportError:  # running from a checkout without installing
    sys.path.insert(0, str(HERE.parent / "src"))

from bench_identify import run_pybotics  # noqa: E402

import kincal  # noqa: E402
from kincal.calibration.calibrate import calibrate  # noqa: E402
from kincal.calibration.identify import Weights, analyze, levenberg_marquardt, register_rig  # noqa: E402
from kincal.io.exports import urdf_text  # noqa: E402
from kincal.kinematics.convert import to_craig_mdh, to_zrm  # noqa: E402
from kincal.measurements import Measurements  # noqa: E402
from kincal.robots import load_robot  # noqa: E402
from kincal.sim.simulate import simulate_sets  # noqa: E402

SEED = 20261214
ARMS = ("staubli-tx60", "kuka-kr6-r900")
SIZES = (50, 500, 5000)
N_VAL = 500
FK_ROBOT = "puma560"
FK_SEED = 12345
VENVS = HERE / ".venvs"
README = HERE.parent / "README.md"
BEGIN, END = "<!-- bench_peers:begin -->", "<!-- bench_peers:end -->"
#: Agreement required of a peer's FK poses with kincal's, mm / rotation-matrix element.
FK_TOL_MM, FK_TOL_R = 1e-6, 1e-9


# --------------------------------------------------------------------------------------------
# Machine and peers
# --------------------------------------------------------------------------------------------


def blas_info() -> list[dict]:
    """The BLAS / OpenMP libraries numpy loaded, their kernel and thread count (threadpoolctl)."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        cfg = np.show_config(mode="dicts") if np.lib.NumpyVersion(np.__version__) >= "2.0.0" else {}
        blas = cfg.get("Build Dependencies", {}).get("blas", {}) if cfg else {}
        return [{"internal_api": blas.get("name"), "version": blas.get("version"), "architecture": None,
                 "num_threads": None, "note": "threadpoolctl not installed: kernel and threads unknown"}]
    keys = ("internal_api", "version", "architecture", "num_threads")
    return [{k: p.get(k) for k in keys} for p in threadpool_info()]


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"cpu": cpu, "cores": os.cpu_count(), "usable_cores": usable, "load_average_1_5_15": load,
            "python": platform.python_version(), "numpy": np.__version__, "kincal": kincal.__version__,
            "blas_threads_env": _THREADS, "blas": blas_info()}


def describe_blas(blas: list[dict]) -> str:
    return "; ".join(f"{b.get('internal_api')} {b.get('version')} kernel {b.get('architecture')} "
                     f"threads {b.get('num_threads')}" for b in blas) or "(none found)"


def peer_python(name: str) -> tuple[str | None, str | None]:
    """(python of the peer's venv, None) or (None, why it is not there)."""
    py = VENVS / name / "bin" / "python"
    failed = VENVS / f"{name}.failed"
    if failed.exists():
        tail = " | ".join(ln.strip() for ln in failed.read_text(errors="replace").splitlines()[-3:] if ln.strip())
        return None, f"installing it failed (benchmarks/setup_peers.sh; log benchmarks/.venvs/{name}.log): {tail}"
    if not py.exists():
        return None, f"no venv at {py.parent.parent}: run  bash benchmarks/setup_peers.sh {name}"
    return str(py), None


def run_json(cmd: list[str], what: str, timeout: float = 3600.0) -> dict:
    """Run a runner script, return the JSON object on its last stdout line; RuntimeError says why not."""
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"{what} did not finish within {timeout:.0f} s") from None
    if proc.returncode != 0:
        err = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        raise RuntimeError(f"{what} failed (exit {proc.returncode}): {err[-1] if err else '(no message)'}")
    lines = proc.stdout.strip().splitlines()
    if not lines:
        raise RuntimeError(f"{what} printed nothing")
    return json.loads(lines[-1])


def timed(fn, warmup: int, repeats: int, min_time: float = 0.0):
    """(min wall time s, all wall times, their CPU times, last result) of timed calls after ``warmup``
    untimed ones: at least ``repeats`` calls, and more until they add up to ``min_time`` s (the rule
    every tool's runner follows, so each is sampled over a window of at least that length)."""
    out = None
    for _ in range(warmup):
        out = fn()
    times, cpu = [], []
    while len(times) < max(repeats, 1) or sum(times) < min_time:
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(times), times, cpu, out


def timing(times: list[float], cpu: list[float] | None = None) -> dict:
    """The row fields of a timing: best (the reported time), all runs, median, and CPU time of the best run."""
    out = {"time_s": min(times), "times_s": times, "n_runs": len(times), "median_s": float(np.median(times))}
    if cpu:
        out["cpu_s"] = cpu[int(np.argmin(times))]
    return out


def errors_mm(p: np.ndarray, p_true: np.ndarray) -> dict:
    e = np.linalg.norm(np.asarray(p) - p_true, axis=1)
    return {"mean_mm": float(e.mean()), "max_mm": float(e.max())}


# --------------------------------------------------------------------------------------------
# Identification
# --------------------------------------------------------------------------------------------


def position_only(meas: Measurements) -> Measurements:
    return Measurements(q=meas.q, position=meas.position, sigma_p=meas.sigma_p, rows=meas.rows,
                        joint_types=meas.joint_types)


def arm_data(name: str, seed: int, sizes=SIZES):
    """The robot, its calibration sets {size: Measurements (model joints)}, validation q and true positions."""
    robot = load_robot(name)
    sets, truth = simulate_sets(robot, [*sizes, N_VAL], seed=seed)
    cal = {n: robot.model_measurements(m) for n, m in zip(sizes, sets)}
    val = robot.model_measurements(sets[-1])
    p_true = truth.true_poses(sets[-1].q)[:, :3, 3]
    return robot, cal, val.q, p_true, truth


def kincal_rows(robot, meas: Measurements, data: str, qv, p_true, warmup: int, repeats: int, min_time: float = 0.0,
                pipeline: bool = True) -> tuple[list, dict]:
    """kincal's rows for one data set (``pipeline``: with the ``calibrate`` row); also the Craig-MDH
    registration and free set pybotics is given."""
    em = data
    w = Weights.from_measurements(meas)
    rows = []
    zrm = register_rig(to_zrm(robot.model), meas)
    an = analyze(zrm, meas, w, em)
    *tm, fit = timed(lambda: levenberg_marquardt(zrm, meas, an.kept, w, em), warmup, repeats, min_time)
    rows.append({"tool": "kincal", "model": "zrm", "n_free": len(fit.free), **timing(*tm[1:]),
                 "converged": bool(fit.converged), "iterations": fit.iterations,
                 "validation": errors_mm(fit.model.fk(qv)[:, :3, 3], p_true)})
    craig = register_rig(to_craig_mdh(robot.model), meas)
    an_c = analyze(craig, meas, w, em)
    *tm, fit = timed(lambda: levenberg_marquardt(craig, meas, an_c.kept, w, em), warmup, repeats, min_time)
    rows.append({"tool": "kincal craig-mdh", "model": "craig-mdh", "n_free": len(fit.free), **timing(*tm[1:]),
                 "converged": bool(fit.converged), "iterations": fit.iterations,
                 "validation": errors_mm(fit.model.fk(qv)[:, :3, 3], p_true)})
    cal_meas = meas if robot.controller.is_identity and pipeline else None
    if cal_meas is not None:
        *tm, res = timed(lambda: calibrate(robot, cal_meas, "zrm"), warmup, repeats, min_time)
        rows.append({"tool": "kincal calibrate", "model": "zrm", "n_free": len(res.fit.free), **timing(*tm[1:]),
                     "converged": bool(res.fit.converged), "iterations": res.fit.iterations,
                     "validation": errors_mm(res.model.fk(qv)[:, :3, 3], p_true)})
    return rows, {"craig": craig, "craig_kept": an_c.kept, "zrm": zrm, "zrm_kept": an.kept}


def pybotics_row(py, start, meas, qv, p_true, warmup, repeats, workdir, min_time: float = 0.0) -> dict:
    val = Measurements(q=qv, position=p_true)
    r = run_pybotics(py, start["craig"], meas, val, start["craig_kept"], repeats, workdir, warmup=warmup,
                     min_time=min_time)
    return {"tool": "pybotics", "model": "craig-mdh", "n_free": r["n_free"], **timing(r["times_s"]),
            "converged": bool(r["success"]), "iterations": None, "nfev": r["nfev"],
            "message": r["message"], "fk_check_mm": r["fk_check_mm"],
            "version": f"pybotics {r['pybotics_version']}, numpy {r['numpy_version']}",
            "validation": {"mean_mm": r["validation"]["mean_mm"], "max_mm": r["validation"]["max_mm"]}}


def figaroh_row(py, robot, start, meas, data, qv, p_true, warmup, repeats, workdir, min_time: float = 0.0) -> dict:
    """FIGAROH's geometric calibration of the same data, driven by ``figaroh_runner.py``."""
    reg = start["zrm"]
    tag = f"{robot.name}_{data}_{meas.n_poses}"
    urdf = workdir / f"{robot.name}.urdf"
    if not urdf.exists():
        urdf.write_text(urdf_text(robot), encoding="utf-8")
    path = workdir / f"figaroh_{tag}.npz"
    quat = meas.quaternion if data == "pose" else np.zeros((0, 4))
    w = Weights.from_measurements(meas)  # the σ kincal weights with; FIGAROH takes one number each
    sigma_p, sigma_r = float(np.median(w.sigma_p)), float(np.median(w.sigma_r))
    np.savez(path, q=meas.q, position=meas.position, quaternion=quat, sigma_p=sigma_p, sigma_r=sigma_r, q_val=qv,
             check_q=qv[:20], check_position=reg.fk(qv[:20])[:, :3, 3])
    r = run_json([py, str(HERE / "figaroh_runner.py"), str(path), str(urdf), "--data", data,
                  "--warmup", str(warmup), "--repeats", str(repeats), "--min-time", str(min_time)],
                 "figaroh_runner.py")
    return {"tool": "figaroh", "model": r.get("model", "figaroh"), "n_free": r["n_free"], **timing(r["times_s"]),
            "converged": bool(r["converged"]), "iterations": r.get("iterations"),
            "message": r.get("message"), "fk_check_mm": r["fk_check_mm"], "version": r["version"],
            "param_names": r.get("param_names"), "nfev": r.get("nfev"),
            "validation": errors_mm(np.array(r["val_position"]), p_true)}


def peer_rows(peers: dict, robot, start, meas, data, qv, p_true, warmup, repeats, min_time, workdir) -> list[dict]:
    """pybotics' and FIGAROH's rows for one data set (a peer that fails gets a row saying why)."""
    rows = []
    if data == "position" and peers["pybotics"]:
        try:
            rows.append(pybotics_row(peers["pybotics"], start, meas, qv, p_true, warmup, repeats, workdir, min_time))
        except (RuntimeError, ValueError, KeyError) as exc:
            rows.append({"tool": "pybotics", "error": str(exc)})
    elif data == "pose":
        rows.append({"tool": "pybotics", "error": "pybotics' calibration (optimize_accuracy) fits "
                     "positions only", "not_applicable": True})
    if peers["figaroh"]:
        try:
            rows.append(figaroh_row(peers["figaroh"], robot, start, meas, data, qv, p_true, warmup, repeats, workdir,
                                    min_time))
        except (RuntimeError, ValueError, KeyError) as exc:
            rows.append({"tool": "figaroh", "error": str(exc)})
    return rows


def accuracy_of(rows: list[dict]) -> dict:
    """{tool: validation} of the rows that ran, for the accuracy verdict (kincal, pybotics, figaroh)."""
    return {r["tool"]: r["validation"] for r in rows if r["tool"] in ("kincal", "pybotics", "figaroh")
            and "validation" in r}


def identification(args, workdir: Path, notes: list[str]) -> list[dict]:
    peers = {}
    for name in ("pybotics", "figaroh"):
        py, why = peer_python(name)
        if name in args.skip:
            py, why = None, "skipped (--skip)"
        peers[name] = py
        if why:
            notes.append(f"{name}: not run: {why}")
            print(f"  {name}: not run: {why}", flush=True)
    cases = []
    for arm in args.arms:
        robot, cal, qv, p_true, truth = arm_data(arm, args.seed)
        # Further twins for the accuracy verdict: new seeds, everything drawn afresh (arm errors, tracker,
        # noise, poses), the same data for every tool; untimed.
        small = [n for n in args.sizes if n <= MAX_REALISATION_POSES]
        extra = [arm_data(arm, args.seed + r, small) for r in range(1, args.realisations)] if small else []
        for N in args.sizes:
            for data in args.data:
                meas = cal[N] if data == "pose" else position_only(cal[N])
                reps = args.repeats if N <= 500 else args.repeats_large
                rows, start = kincal_rows(robot, meas, data, qv, p_true, args.warmup, reps, args.min_time)
                rows += peer_rows(peers, robot, start, meas, data, qv, p_true, args.warmup, reps, args.min_time,
                                  workdir)
                case = {"arm": arm, "n_poses": N, "data": data, "warmup": args.warmup, "repeats": reps,
                        "min_time_s": args.min_time, "rows": rows,
                        "realisations": [{"seed": args.seed, **accuracy_of(rows)}]}
                if N in small:
                    for r, (rob, cal_r, qv_r, pt_r, _) in enumerate(extra, start=1):
                        m_r = cal_r[N] if data == "pose" else position_only(cal_r[N])
                        k_rows, st = kincal_rows(rob, m_r, data, qv_r, pt_r, 0, 1, pipeline=False)
                        p_rows = peer_rows(peers, rob, st, m_r, data, qv_r, pt_r, 0, 1, 0.0, workdir)
                        case["realisations"].append({"seed": args.seed + r, **accuracy_of(k_rows + p_rows)})
                add_ratios(case)
                cases.append(case)
                print_case(case, flush=True)
    return cases


#: Largest data set evaluated on several twins (``--realisations``); the peers take minutes at 5,000.
MAX_REALISATION_POSES = 500


def accuracy_verdict(realisations: list[dict]) -> dict | None:
    """Is kincal at least as accurate as the best peer, over the twins of ``realisations``?

    The best peer is the one with the lowest validation mean error averaged over the twins (only
    peers that ran on every twin compete). For the mean and for the max error, the paired
    difference ``d = kincal − best peer`` per twin gives ``mean(d)`` and a tolerance of two standard
    errors, ``2·sd(d)/√R`` (R twins): kincal is "as accurate" when ``mean(d) ≤`` that tolerance for
    both, i.e. when it is not worse by more than the twin-to-twin spread explains. With one twin
    the tolerance is 0 (a strict comparison).
    """
    have = [t for t in ("kincal", "pybotics", "figaroh") if all(t in r for r in realisations)]
    peers = [t for t in have if t != "kincal"]
    if "kincal" not in have or not peers:
        return None
    R = len(realisations)
    avg = {t: {s: float(np.mean([r[t][s] for r in realisations])) for s in ("mean_mm", "max_mm")} for t in have}
    best = min(peers, key=lambda t: avg[t]["mean_mm"])
    out = {"n_realisations": R, "best_peer": best, "peer_mm": avg[best], "kincal_mm": avg["kincal"], "ok": True}
    for s in ("mean_mm", "max_mm"):
        d = np.array([r["kincal"][s] - r[best][s] for r in realisations])
        tol = float(2.0 * d.std(ddof=1) / np.sqrt(R)) if R > 1 else 0.0
        out[f"diff_{s}"], out[f"tol_{s}"] = float(d.mean()), tol
        out["ok"] = out["ok"] and bool(d.mean() <= tol)
    return out


def add_ratios(case: dict) -> None:
    """Peer time / kincal time within this case (same data, same run), and the accuracy verdict over
    the case's twins (:func:`accuracy_verdict`)."""
    k = next(r for r in case["rows"] if r["tool"] == "kincal")
    for r in case["rows"]:
        if "time_s" in r:
            r["time_over_kincal"] = r["time_s"] / k["time_s"]
    peers = [r for r in case["rows"] if r["tool"] in ("pybotics", "figaroh") and "time_s" in r]
    if peers:
        fastest = min(peers, key=lambda r: r["time_s"])
        case["fastest_peer"] = {"tool": fastest["tool"], "ratio": fastest["time_s"] / k["time_s"]}
    verdict = accuracy_verdict(case.get("realisations") or [{"seed": None, **accuracy_of(case["rows"])}])
    if verdict:
        case["accuracy"] = verdict
        case["kincal_at_least_as_accurate"] = verdict["ok"]


def fmt_time(t: float) -> str:
    return f"{t * 1e3:.1f} ms" if t < 1 else f"{t:.2f} s"


def print_case(case: dict, flush: bool = False) -> None:
    print(f"\n  {case['arm']}, {case['n_poses']} poses, {case['data']}", flush=flush)
    for r in case["rows"]:
        if "error" in r:
            print(f"    {r['tool']:<18s} not run: {r['error']}", flush=flush)
            continue
        v = r["validation"]
        cpu = f" (cpu {fmt_time(r['cpu_s'])}, {r['n_runs']} runs)" if "cpu_s" in r else f" ({r['n_runs']} runs)"
        print(f"    {r['tool']:<18s} {r['model']:<10s} {r['n_free']:>3d} free  {fmt_time(r['time_s']):>10s}{cpu}  "
              f"val {v['mean_mm']:.4f} / {v['max_mm']:.4f} mm  converged {r['converged']!s:<5s} "
              f"x{r['time_over_kincal']:.1f}", flush=flush)
    a = case.get("accuracy")
    if a:
        print(f"    accuracy over {a['n_realisations']} twin(s): kincal {a['kincal_mm']['mean_mm']:.4f} / "
              f"{a['kincal_mm']['max_mm']:.4f} mm, best peer {a['best_peer']} {a['peer_mm']['mean_mm']:.4f} / "
              f"{a['peer_mm']['max_mm']:.4f} mm; kincal − peer {a['diff_mean_mm']:+.4f} (tol {a['tol_mean_mm']:.4f}) / "
              f"{a['diff_max_mm']:+.4f} (tol {a['tol_max_mm']:.4f}) mm: as accurate {'yes' if a['ok'] else 'no'}",
              flush=flush)


# --------------------------------------------------------------------------------------------
# FK
# --------------------------------------------------------------------------------------------


def fk_benchmark(args, workdir: Path, notes: list[str]) -> dict:
    robot = load_robot(FK_ROBOT)
    lim = np.asarray(robot.limits, float)
    q = np.random.default_rng(FK_SEED).uniform(lim[:, 0], lim[:, 1], (args.fk_n, lim.shape[0]))
    m = robot.model
    t, times, _, T_kin = timed(lambda: m.fk(q), args.fk_warmup, args.fk_repeats)
    rows = [{"tool": "kincal", "what": f"{FK_ROBOT} ({m.convention}) model.fk, batched", "time_s": t,
             "times_s": times, "poses_per_s": len(q) / t, "version": f"kincal {kincal.__version__}"}]
    data = workdir / "fk_q.npz"
    np.savez(data, q=q)
    urdf = workdir / f"{FK_ROBOT}.urdf"
    urdf.write_text(urdf_text(robot), encoding="utf-8")
    peers = [("rtb-dh", "rtb", "RTB DHRobot.fkine (models.DH.Puma560)"),
             ("rtb-ets", "rtb", "RTB ETS.fkine, compiled (Puma560().ets())"),
             ("pinocchio", "figaroh", "Pinocchio forwardKinematics + updateFramePlacement, per pose, URDF export")]
    for tool, venv, what in peers:
        py, why = peer_python(venv)
        if venv in args.skip or tool in args.skip:
            py, why = None, "skipped (--skip)"
        if py is None:
            rows.append({"tool": tool, "what": what, "error": why})
            continue
        out = workdir / f"fk_{tool}.npz"
        cmd = [py, str(HERE / "peer_fk_runner.py"), tool, str(data), str(out), "--warmup", str(args.fk_warmup),
               "--repeats", str(args.fk_repeats), "--urdf", str(urdf)]
        try:
            r = run_json(cmd, f"peer_fk_runner.py {tool}")
        except RuntimeError as exc:
            rows.append({"tool": tool, "what": what, "error": str(exc)})
            continue
        with np.load(out) as f:
            T = f["T"]
        dp = float(np.abs(T[:, :3, 3] - T_kin[:, :3, 3]).max())
        dR = float(np.abs(T[:, :3, :3] - T_kin[:, :3, :3]).max())
        row = {"tool": tool, "what": what, "time_s": r["time_s"], "times_s": r["times_s"],
               "poses_per_s": len(q) / r["time_s"], "version": r["peer"], "numpy": r["numpy"], "blas": r["blas"],
               "max_dp_mm": dp, "max_dR": dR, "equal": bool(dp <= FK_TOL_MM and dR <= FK_TOL_R)}
        row["kincal_over_this"] = rows[0]["poses_per_s"] / row["poses_per_s"]
        if not row["equal"]:
            notes.append(f"FK {tool}: poses differ from kincal's (max |dp| {dp:.2e} mm, |dR| {dR:.2e})")
        rows.append(row)
    for r in rows:
        if "error" in r:
            print(f"  {r['tool']:<10s} not run: {r['error']}")
        else:
            chk = "" if r["tool"] == "kincal" else (f"  max |dp| {r['max_dp_mm']:.1e} mm, |dR| {r['max_dR']:.1e}, "
                                                    f"kincal x{r['kincal_over_this']:.1f}")
            print(f"  {r['tool']:<10s} {r['poses_per_s']:14,.0f} poses/s ({fmt_time(r['time_s'])}){chk}")
    return {"robot": FK_ROBOT, "n": len(q), "seed": FK_SEED, "warmup": args.fk_warmup, "repeats": args.fk_repeats,
            "rows": rows}


# --------------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------------


def _num(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}f}"


def markdown(result: dict) -> str:
    m = result["machine"]
    a = result["args"]
    load = m["load_average_1_5_15"]
    out = [f"Measured by `python benchmarks/bench_peers.py --update-readme` on {result['date']} "
           f"(one run, every ratio within it). Machine: {m['cpu']}, {m['cores']} cores "
           f"({m['usable_cores']} usable), load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} "
           f"at the start (shared with other work: times are the minimum of the repeats); BLAS "
           f"{describe_blas(m['blas'])}, pinned to {m['blas_threads_env']} thread(s) for every tool; "
           f"python {m['python']}, numpy {m['numpy']}, kincal {m['kincal']}. Every tool: {a['warmup']} "
           f"untimed warm-up, then timed runs until there are at least {a['repeats']} (up to 500 poses; "
           f"{a['repeats_large']} at 5,000) and they add up to at least {a['min_time']:g} s; the time is the "
           f"fastest run.", ""]
    fk = result.get("fk")
    if fk:
        out += [f"**Batched forward kinematics**, {fk['robot']}, {fk['n']:,} seeded configurations "
                f"({fk['warmup']} warm-up, best of {fk['repeats']}; every peer's poses checked against kincal's):", "",
                "| tool | poses/s | kincal / this | max \\|Δp\\| (mm) | max \\|ΔR\\| |", "|---|---|---|---|---|"]
        for r in fk["rows"]:
            if "error" in r:
                out.append(f"| {r['what']} | not run: {r['error']} | | | |")
            elif r["tool"] == "kincal":
                out.append(f"| {r['what']} | {r['poses_per_s']:,.0f} | 1 | | |")
            else:
                eq = "" if r["equal"] else " (poses differ!)"
                out.append(f"| {r['what']} ({r['version']}) | {r['poses_per_s']:,.0f} | {r['kincal_over_this']:.1f}×"
                           f"{eq} | {r['max_dp_mm']:.1e} | {r['max_dR']:.1e} |")
        out.append("")
    cases = result.get("identification", [])
    if cases:
        out += ["**Identification** on the same seeded twin data (validation: 500 noise-free poses, "
                "|p − p_true| mean / max in mm; time: the identification alone (kincal, pybotics: from kincal's "
                "closed-form rig registration; FIGAROH: from its own closed-form frame estimate, the same method); "
                "ratio: this tool's time / kincal's on the same data set and data type):", "",
                "| arm | data | poses | tool (model) | parameters | converged | time | ratio "
                "| validation mean / max (mm) |",
                "|---|---|---|---|---|---|---|---|---|"]
        for c in cases:
            for r in c["rows"]:
                head = f"| {c['arm']} | {c['data']} | {c['n_poses']:,} | {r['tool']}"
                if "error" in r:
                    if r.get("not_applicable"):
                        continue
                    out.append(f"{head} | not run: {r['error']} | | | | |")
                    continue
                v = r["validation"]
                ratio = "1" if r["tool"] == "kincal" else f"{r['time_over_kincal']:.1f}×"
                out.append(f"{head} ({r['model']}) | {r['n_free']} | {'yes' if r['converged'] else 'no'} | "
                           f"{fmt_time(r['time_s'])} | {ratio} | {_num(v['mean_mm'])} / {_num(v['max_mm'])} |")
        out.append("")
        summary = [c for c in cases if "fastest_peer" in c and "accuracy" in c]
        if summary:
            out += ["**Targets**: ≥ 20× faster than the fastest peer at 50 poses, ≥ 50× at 5,000; kincal at least "
                    "as accurate as the best peer. Accuracy is judged over several seeded twins (the timed one and "
                    f"{a['realisations'] - 1} more, up to {MAX_REALISATION_POSES} poses; each twin drawn afresh: "
                    "arm errors, tracker, noise, poses; the same data for every tool): mean / max validation "
                    "error averaged over the twins, the best peer the one with the lowest mean, and kincal "
                    "\"as accurate\" when its paired difference from that peer (kincal − peer, per twin, averaged) "
                    "is at most two standard errors of that difference (2·sd/√R), for the mean and for the max. "
                    "At 5,000 poses one twin: a strict comparison.", "",
                    "| arm | data | poses | fastest peer | its time / kincal's | twins | best peer mean / max (mm) | "
                    "kincal mean / max (mm) | kincal − peer, mean / max (tolerance) (mm) | as accurate |",
                    "|---|---|---|---|---|---|---|---|---|---|"]
            for c in summary:
                f, acc = c["fastest_peer"], c["accuracy"]
                target = {50: 20.0, 5000: 50.0}.get(c["n_poses"])
                met = "" if target is None else (" (target met)" if f["ratio"] >= target else
                                                 f" (target {target:.0f}× missed)")
                pk, kk = acc["peer_mm"], acc["kincal_mm"]
                out.append(f"| {c['arm']} | {c['data']} | {c['n_poses']:,} | {f['tool']} | {f['ratio']:.1f}×{met} | "
                           f"{acc['n_realisations']} | {acc['best_peer']} {_num(pk['mean_mm'])} / "
                           f"{_num(pk['max_mm'])} | {_num(kk['mean_mm'])} / {_num(kk['max_mm'])} | "
                           f"{acc['diff_mean_mm']:+.4f} ({acc['tol_mean_mm']:.4f}) / {acc['diff_max_mm']:+.4f} "
                           f"({acc['tol_max_mm']:.4f}) | {'yes' if acc['ok'] else 'no'} |")
            out.append("")
    if result["notes"]:
        out += ["Not measured in this run:", ""] + [f"* {n}" for n in result["notes"]] + [""]
    return "\n".join(out)


def update_readme(text: str, path: Path = README) -> None:
    from kincal.fileio import atomic_write_text

    src = path.read_text(encoding="utf-8")
    pat = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if not pat.search(src):
        raise SystemExit(f"{path}: markers {BEGIN} … {END} not found; add them where the tables go")
    atomic_write_text(path, pat.sub(lambda _: f"{BEGIN}\n{text}\n{END}", src))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--arms", nargs="+", default=list(ARMS))
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--data", nargs="+", choices=("pose", "position"), default=["pose", "position"])
    ap.add_argument("--warmup", type=int, default=1, help="untimed identification runs per tool and data set")
    ap.add_argument("--repeats", type=int, default=3, help="timed identification runs per tool, data sets "
                    "up to 500 poses")
    ap.add_argument("--repeats-large", type=int, default=1, help="timed identification runs per tool, 5,000 "
                    "poses (the peers take minutes there)")
    ap.add_argument("--min-time", type=float, default=1.0, help="every tool's timed runs continue until they add "
                    "up to this many seconds (s): each tool is sampled over a window at least this long")
    ap.add_argument("--realisations", type=int, default=10, help="seeded twins the accuracy verdict averages over, "
                    f"data sets up to {MAX_REALISATION_POSES} poses (the first is the timed one)")
    ap.add_argument("--fk-n", type=int, default=10_000)
    ap.add_argument("--fk-warmup", type=int, default=1)
    ap.add_argument("--fk-repeats", type=int, default=5)
    ap.add_argument("--skip", nargs="*", default=[], help="peers or parts to leave out: pybotics figaroh rtb "
                    "pinocchio fk identification")
    ap.add_argument("--update-readme", action="store_true", help="replace the README's tables with this run's")
    ap.add_argument("--out", default=str(HERE / "results" / "peers.json"))
    args = ap.parse_args(argv)
    if not set(args.sizes) <= set(SIZES):
        ap.error(f"--sizes must be among {SIZES} (the twin's data sets)")

    result = {"benchmark": "peers", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": machine(),
              "args": vars(args), "notes": []}
    m = result["machine"]
    print(f"kincal vs peers: {m['cpu']}, {m['cores']} cores ({m['usable_cores']} usable), load "
          f"{' / '.join(f'{x:.1f}' for x in m['load_average_1_5_15'])}; BLAS {describe_blas(m['blas'])}; "
          f"BLAS threads pinned to {_THREADS} for every tool", flush=True)
    with tempfile.TemporaryDirectory(prefix="kincal_bench_peers_") as tmp:
        if "identification" not in args.skip:
            print("\nIdentification", flush=True)
            result["identification"] = identification(args, Path(tmp), result["notes"])
        if "fk" not in args.skip:  # last: nothing of the FK comparison runs before an identification timing
            print(f"\nBatched FK, {FK_ROBOT}, {args.fk_n:,} configurations", flush=True)
            result["fk"] = fk_benchmark(args, Path(tmp), result["notes"])
    text = markdown(result)
    print("\n" + text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2, default=float) + "\n", encoding="utf-8")
    print(f"results written to {out}")
    if args.update_readme:
        update_readme(text)
        print(f"README tables updated: {README}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
