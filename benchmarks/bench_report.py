"""Time of ``kincal calibrate --report``: the report alone, and the whole command as a user runs it.

A 50-pose measurement file of the staubli-tx60 (and, with ``--validation N``, N held-out poses)
is simulated once with ``kincal simulate`` (seeded, not timed). Then:

* **report, in process**: a fresh Python process calibrates (not timed), then times
  :func:`kincal.report.build_calibration_report` with the predicted-accuracy map, as ``kincal
  calibrate --report`` calls it: the first call (matplotlib imported and set up inside it, what
  the command pays) and a second call in the same process (matplotlib warm). The process is
  started ``--repeats`` times; the medians are printed.
* **whole process**: ``kincal calibrate MEAS --robot staubli-tx60 -o CAL.json`` with and without
  ``--report DIR``, ``--repeats`` runs each after one warm-up (byte code cached), the two
  commands alternating so that a change of the machine's load falls on both alike; median and
  minimum wall time and the median CPU time (user + system) of the process and its workers.

The CPU time of the report counts the forked figure workers too; that of the calling process
alone is the report's critical path where each worker finds a free core (on an idle machine the
wall time is close to it). The first ``kincal`` process and the first report process are untimed
warm-ups (byte code, OS file cache). The machine may be shared: the CPU times and the minimum
estimate an idle machine best. ``--against SRC`` times a second source tree's whole process in
turn with this one's, so that both see the same load.

Run from the repository root::

    python benchmarks/bench_report.py                 # 50 poses, 3 repeats
    python benchmarks/bench_report.py --repeats 5 --validation 25
    python benchmarks/bench_report.py --profile 30    # also the 30 costliest functions of one report (cProfile)
    python benchmarks/bench_report.py --without-view  # also the whole process without the 3D view (plotly hidden)
    git archive COMMIT src | tar -x -C /tmp/before && python benchmarks/bench_report.py --against /tmp/before/src

Target (idle machine): the 50-pose ``kincal calibrate --report`` ≤ 1.5 s.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Run in a fresh process: calibrate as `kincal calibrate` does, then time the report twice.
_IN_PROCESS = r"""
import json, os, sys, time, tempfile, cProfile, pstats, io
from pathlib import Path
meas_path, val_path, profile = sys.argv[1], sys.argv[2] or None, int(sys.argv[3])
t0 = time.perf_counter()
from kincal.calibration.pipeline import run_calibration
from kincal.cli.calibrate import _read_meas, _report_accuracy_map
from kincal.robots import load_robot
r = load_robot("staubli-tx60")
m = _read_meas(meas_path, r, "deg")
v = _read_meas(val_path, r, "deg") if val_path else None
res = run_calibration(r, m, method="zrm-mdh", validation=v, input_file=meas_path)
t_cal = time.perf_counter() - t0
out = {"calibrate_s": t_cal}
from kincal.report import build_calibration_report
with tempfile.TemporaryDirectory() as tmp:
    for k in ("first", "second"):
        folder = Path(tmp) / k
        folder.mkdir()
        prof = cProfile.Profile() if (profile and k == "first") else None
        t, c, ch = time.perf_counter(), time.process_time(), os.times()
        if prof:
            prof.enable()
        build_calibration_report(res, folder, accuracy_map=_report_accuracy_map(res, r, m, v), measurements=m,
                                 validation_poses=v)
        if prof:
            prof.disable()
        out[k + "_s"] = time.perf_counter() - t
        ch2 = os.times()  # CPU time of the forked figure workers too
        out[k + "_own"] = time.process_time() - c
        out[k + "_cpu"] = (out[k + "_own"] + ch2.children_user - ch.children_user
                           + ch2.children_system - ch.children_system)
        out[k + "_files"] = len(list(folder.iterdir()))
        out[k + "_bytes"] = sum(f.stat().st_size for f in folder.iterdir())
        if prof:
            s = io.StringIO()
            pstats.Stats(prof, stream=s).sort_stats("cumulative").print_stats(profile)
            out["profile"] = s.getvalue()
print(json.dumps(out))
"""


# `kincal ARGS` with plotly hidden from importlib (the report's 3D view section then says how to get it).
_NO_VIEW = r"""
import importlib.util, sys
_find = importlib.util.find_spec
importlib.util.find_spec = lambda name, *a, **k: None if name == "plotly" else _find(name, *a, **k)
from kincal.cli import run
sys.argv = ["kincal", *sys.argv[1:]]
run()
"""


def _env(pycache: str, src: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPYCACHEPREFIX"] = pycache  # byte code cached (as installed), outside the source tree
    return env


def _run(args: list[str], env: dict) -> bytes:
    """Standard output of one process; fails loudly on a non-zero exit."""
    proc = subprocess.run(args, env=env, capture_output=True)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} exited {proc.returncode}:\n{proc.stderr.decode(errors='replace')}")
    return proc.stdout


def _run_cpu(args: list[str], env: dict) -> tuple[float, float]:
    """Like :func:`_run` for a command whose output is not needed, with its CPU time from wait4."""
    t = time.perf_counter()
    proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    dt = time.perf_counter() - t
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise SystemExit(f"{' '.join(args)} exited {code}:\n{err.decode(errors='replace')}")
    return dt, usage.ru_utime + usage.ru_stime


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of each measurement (median reported)")
    ap.add_argument("--poses", type=int, default=50)
    ap.add_argument("--validation", type=int, default=0, help="also simulate and validate on N held-out poses")
    ap.add_argument("--profile", type=int, default=0, help="print the N costliest functions (cumulative) of one report")
    ap.add_argument("--no-process", action="store_true", help="skip the whole-process timing")
    ap.add_argument("--without-view", action="store_true",
                    help="also time the whole `calibrate --report` process with plotly hidden (the report then "
                         "writes no 3D view): the 3D scene's cost")
    ap.add_argument("--src", type=Path, default=ROOT / "src", help="kincal source tree to time (default ./src)")
    ap.add_argument("--against", type=Path, default=None,
                    help="another kincal source tree: its whole `calibrate --report` process is timed in turn with "
                         "this one's (e.g. an extracted older commit), so that both see the same machine load")
    a = ap.parse_args(argv)
    py = sys.executable
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}; kincal from {a.src}; median of {a.repeats}")
    with tempfile.TemporaryDirectory() as tmp:
        env = _env(str(Path(tmp) / "pycache"), a.src)
        meas = str(Path(tmp) / "meas.csv")
        sim = [py, "-m", "kincal", "simulate", "--robot", "staubli-tx60", "--poses", str(a.poses), "--seed", "3",
               "-o", meas]
        if a.validation:
            sim += ["--validation", str(a.validation)]
        _run(sim, env)
        val = str(Path(tmp) / "meas-val.csv") if a.validation else ""
        if a.validation and not Path(val).is_file():
            raise SystemExit(f"kincal simulate --validation wrote no {val}")

        _run([py, "-c", _IN_PROCESS, meas, val, "0"], env)  # warm-up: byte code of matplotlib too
        runs = []
        for _ in range(a.repeats):
            out = _run([py, "-c", _IN_PROCESS, meas, val, str(a.profile)], env)
            runs.append(json.loads(out))
        med = {k: statistics.median(r[k] for r in runs)
               for k in ("calibrate_s", "first_s", "second_s", "first_cpu", "second_cpu", "first_own", "second_own")}
        print(f"{a.poses} poses{f' + {a.validation} validation' if a.validation else ''}: calibration "
              f"{med['calibrate_s']:.3f} s (incl. imports); report {runs[0]['first_files']} files, "
              f"{runs[0]['first_bytes'] / 1e3:.0f} kB")
        for k, label in (("first", "first (matplotlib imported in it)"), ("second", "second (same process)")):
            print(f"report, in process, {label:<34} wall median {med[k + '_s']:6.3f} s   CPU median "
                  f"{med[k + '_cpu']:6.3f} s, of it the calling process {med[k + '_own']:6.3f} s   (wall runs "
                  + ", ".join(f"{r[k + '_s']:.3f}" for r in runs) + ")")
        if a.profile:
            print(runs[0]["profile"])

        if not a.no_process:
            cal = [py, "-m", "kincal", "calibrate", meas, "--robot", "staubli-tx60", "-o", str(Path(tmp) / "cal.json")]
            if a.validation:
                cal += ["--validate", val]
            report = [*cal, "--report", str(Path(tmp) / "rep")]
            cases = [("kincal calibrate", cal, env), ("kincal calibrate --report DIR", report, env)]
            if a.without_view:
                cases.append(("  the same, no 3D view", [py, "-c", _NO_VIEW, *report[3:]], env))
            if a.against:
                env_b = _env(str(Path(tmp) / "pycache-against"), a.against)
                cases.append((f"  the same, kincal from {a.against}", report, env_b))
            for _, args, e in cases:
                _run_cpu(args, e)  # warm-up: byte code, OS file cache, matplotlib's font cache
            res = {label: [] for label, _, _ in cases}
            for _ in range(a.repeats):
                for label, args, e in cases:
                    res[label].append(_run_cpu(args, e))
            for label, r in res.items():
                wall, cpu = [w for w, _ in r], [c for _, c in r]
                print(f"{label:<32} wall median {statistics.median(wall):6.3f} s  min {min(wall):6.3f} s   "
                      f"CPU median {statistics.median(cpu):6.3f} s (all processes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
