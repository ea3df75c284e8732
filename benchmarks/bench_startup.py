"""Whole-process wall time of kincal commands, as a user at a shell sees it.

Each command runs in a fresh process (the installed ``kincal`` script, as a user types it, or
``python -m kincal`` with ``--launcher module``), ``--repeats`` times after one warm-up run
(which also fills the OS file cache and Python's bytecode cache); the median and the minimum
wall time are printed, and the median CPU time (user + system) of the process. The median wall
time is what a user on this (possibly busy) machine sees; the minimum and the CPU time estimate
an idle machine (with one BLAS thread, CPU time ≈ wall time when nothing else runs).

The measurement files are simulated once up front (``kincal simulate``, seeded) and are not timed.

Run from the repository root::

    python benchmarks/bench_startup.py                    # --help, robots, calibrate 50 / 5,000 poses
    python benchmarks/bench_startup.py --repeats 21
    python benchmarks/bench_startup.py --threads 1 2      # calibrate with kincal --threads N as well
    python benchmarks/bench_startup.py --no-short --sizes 50 5000 100000 --threads 1 2 auto --no-default --repeats 5
    python benchmarks/bench_startup.py --importtime       # also the 12 slowest imports of --help
    git archive COMMIT src | tar -x -C /tmp/before && python benchmarks/bench_startup.py --src /tmp/before/src
    python benchmarks/bench_startup.py --before /tmp/before/src --sizes 50   # both trees, run in turn

With ``--before SRC`` every command is also timed on the kincal tree ``SRC`` (an older commit),
the two trees alternating run by run, so that the machine's changing load falls on both alike.

Targets (idle machine): ``kincal --help`` and ``kincal robots`` ≤ 0.15 s; 50-pose ``kincal
calibrate`` ≤ 0.2 s (issue 17's budget for the whole process: ≤ 0.3 s); 5,000-pose ``kincal
calibrate`` ≤ 0.6 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _env(pycache: str, src: Path) -> dict:
    """The children's environment: kincal from ./src, and byte-code caching on (into ``pycache``,
    not the source tree) even where PYTHONDONTWRITEBYTECODE is set — an installed kincal has its
    .pyc files, and compiling two dozen modules from source would add ~50 ms to every run."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPYCACHEPREFIX"] = pycache
    return env


def _launcher(how: str) -> list[str]:
    """The command that starts kincal: the ``kincal`` script pip installs beside this Python (what
    a user types; it imports ``kincal.cli`` directly), or ``python -m kincal`` (which also pays for
    runpy, ~4 ms). ``how``: ``script``, ``module`` or ``auto`` (the script where it exists)."""
    script = Path(sys.executable).parent / ("kincal.exe" if os.name == "nt" else "kincal")
    if how == "script" or (how == "auto" and script.is_file()):
        if not script.is_file():
            raise SystemExit(f"no kincal script at {script}: pip install -e . first, or use --launcher module")
        return [sys.executable, str(script)]
    return [sys.executable, "-m", "kincal"]


def _kincal(launcher: list[str], args: list[str], env: dict) -> tuple[float, float]:
    """Wall time and CPU time (user + system, s) of one ``python -m kincal ARGS`` process; fails
    loudly on a non-zero exit. On a busy machine the CPU time is the better estimate of the wall
    time an idle one would show (a one-thread process waits for a core, but its CPU time does not grow)."""
    t = time.perf_counter()
    proc = subprocess.Popen([*launcher, *args], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    dt = time.perf_counter() - t
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"kincal {' '.join(args)} exited {proc.returncode}:\n{err.decode(errors='replace')}")
    return dt, usage.ru_utime + usage.ru_stime


def _blas() -> str:
    """numpy's BLAS library and its default thread count, as a fresh process sees them."""
    code = ("import numpy; from threadpoolctl import threadpool_info; print('; '.join("
            "f\"{b['internal_api']} {b['version']} ({b['architecture']}), {b['num_threads']} threads by default\" "
            "for b in threadpool_info() if b['user_api'] == 'blas') or 'not found')")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    return p.stdout.strip() or p.stderr.strip().splitlines()[-1]


def _time_group(cases: list[tuple], launcher: list[str], envs: list[tuple[str, dict]], repeats: int) -> list[tuple]:
    """(label, median wall, min wall, median CPU) of each case on each ``(prefix, environment)``,
    seconds: one warm-up run each, then ``repeats`` rounds that run every case once in turn, so
    that a change of the machine's load falls on all the cases of a group alike (the variants of
    one size, and the trees of ``--before``, are compared within a group)."""
    cases = [(prefix + label, args, env) for label, args in cases for prefix, env in envs]
    for _, args, env in cases:
        _kincal(launcher, args, env)  # warm-up (and byte-code compilation)
    runs = {label: [] for label, _, _ in cases}
    for _ in range(repeats):
        for label, args, env in cases:
            runs[label].append(_kincal(launcher, args, env))
    out = []
    for label, r in runs.items():
        wall, cpu = [w for w, _ in r], [c for _, c in r]
        out.append((label, statistics.median(wall), min(wall), statistics.median(cpu)))
    return out


def _importtime(launcher: list[str], env: dict, top: int) -> list[tuple[int, str]]:
    p = subprocess.run([launcher[0], "-X", "importtime", *launcher[1:], "--help"], env=env,
                       capture_output=True, text=True)
    rows = []
    for line in p.stderr.splitlines():
        if line.startswith("import time:") and "|" in line:
            _, cum, name = line[len("import time:"):].split("|")
            if cum.strip().isdigit():
                rows.append((int(cum), name.rstrip()))
    return sorted(rows, reverse=True)[:top]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=11, help="timed runs per command (after one warm-up)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 5000], help="poses of the calibrate runs")
    ap.add_argument("--robot", default="staubli-tx60")
    ap.add_argument("--threads", nargs="*", default=[], help="also time calibrate with --threads N (N or 'auto')")
    ap.add_argument("--no-default", action="store_true", help="with --threads: skip the run without --threads")
    ap.add_argument("--no-short", action="store_true", help="skip --help and robots")
    ap.add_argument("--importtime", action="store_true", help="print the slowest imports of `kincal --help`")
    ap.add_argument("--src", type=Path, default=ROOT / "src",
                    help="kincal source tree to time (default ./src; an extracted older commit: before/after)")
    ap.add_argument("--before", type=Path, default=None,
                    help="also time this kincal source tree (an older commit), alternating with --src run by run")
    ap.add_argument("--launcher", choices=["auto", "script", "module"], default="auto",
                    help="start kincal as the installed `kincal` script (auto: where it exists) or `python -m kincal`")
    a = ap.parse_args(argv)
    launcher = _launcher(a.launcher)

    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}; median / min of {a.repeats} runs after 1 warm-up "
          "(byte code cached, as installed)")
    started = " ".join([Path(launcher[0]).name, *launcher[1:]])
    print(f"kincal from {a.src}" + (f" (and 'before': {a.before})" if a.before else "")
          + f", started as `{started}`; BLAS: " + _blas())
    with tempfile.TemporaryDirectory() as tmp:
        env = _env(str(Path(tmp) / "pycache"), a.src)
        envs = [("", env)]
        if a.before:
            envs = [("before: ", _env(str(Path(tmp) / "pycache-before"), a.before)), ("after:  ", env)]
        meas = {}
        for n in a.sizes:
            meas[n] = str(Path(tmp) / f"meas{n}.csv")
            _kincal(launcher, ["simulate", "--robot", a.robot, "--poses", str(n), "--seed", "3", "-o", meas[n]], env)
        groups = [] if a.no_short else [[("kincal --help", ["--help"])], [("kincal robots", ["robots"])]]
        for n in a.sizes:
            cal = ["calibrate", meas[n], "--robot", a.robot, "-o", str(Path(tmp) / "cal.json")]
            group = [] if a.threads and a.no_default else [(f"kincal calibrate, {n} poses", cal)]
            group += [(f"kincal --threads {t} calibrate, {n} poses", ["--threads", str(t), *cal]) for t in a.threads]
            groups.append(group)
        for group in groups:
            for label, med, best, cpu in _time_group(group, launcher, envs, a.repeats):
                print(f"{label:<52} wall median {med * 1e3:7.1f} ms  min {best * 1e3:7.1f} ms   CPU median "
                      f"{cpu * 1e3:7.1f} ms", flush=True)
    if a.importtime:
        print("\nslowest imports of `kincal --help` (cumulative µs, one run):")
        for us, name in _importtime(launcher, env, 12):
            print(f"{us:>10}  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
