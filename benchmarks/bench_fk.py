"""Batched forward-kinematics throughput of kincal, side by side with the Robotics Toolbox (RTB).

Measures, on the same N seeded random configurations (default 10,000) and in the same process:

* kincal ``model.fk(q)`` for the built-in 6R arms ``puma560`` (standard DH) and
  ``staubli-tx60`` (ZRM), poses/s;
* RTB's ``DHRobot.fkine(q)`` for its zoo ``Puma560`` (the same arm as kincal's ``puma560``),
  and, for information, RTB's compiled ``ETS.fkine(q)`` of the same robot; the ratio
  kincal / RTB for each;
* kincal's analytic parameter Jacobian ``model.jacobian(q)`` (configurations/s) and the joint
  Jacobian ``model.joint_jacobian(q)``.

Each figure is the best of several repeats timed with ``time.perf_counter`` (default 7 for
kincal, 3 for RTB's pure-Python ``DHRobot.fkine``, which takes seconds for 10,000 poses). The
kincal and RTB poses are compared as a sanity check (max position / rotation-element difference).

Run from the repository root::

    python benchmarks/bench_fk.py                 # kincal installed, or found in ./src
    python benchmarks/bench_fk.py --n 100000 --repeats 5

RTB is optional: install it with ``pip install 'kincal[reference]'`` (or
``pip install roboticstoolbox-python``); without it the RTB lines are skipped with a note.

The benchmark is measured as the environment is: numpy's BLAS and its threading, and any
``OPENBLAS_CORETYPE`` / ``OPENBLAS_L2_SIZE`` set on the machine (these select an older OpenBLAS
kernel on some processors and slow batched matrix products), are left untouched; the script
prints them, and the BLAS in use, so results from different machines can be told apart.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np

try:
    import kincal  # noqa: F401
except ImportError:  # running from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from kincal.robots import load_robot  # noqa: E402

SEED = 12345


def best_time(fn, repeats: int) -> float:
    """Best wall time (s) of ``repeats`` calls of ``fn``, after one untimed warm-up call."""
    return best_times(fn, repeats)[0]


def best_times(fn, repeats: int, min_sample: float = 0.05) -> tuple[float, float]:
    """Best wall time and best user CPU time (``resource.getrusage``) per call of ``fn``, s: one
    warm-up call, then ``repeats`` samples of enough calls to last ``min_sample`` seconds each (so
    the CPU clock's resolution does not matter). On a shared machine the CPU time is the better
    estimate of what an idle one would show."""
    fn()
    t0 = time.perf_counter()
    fn()
    calls = max(1, int(min_sample / max(time.perf_counter() - t0, 1e-9)))
    best_wall = best_cpu = float("inf")
    for _ in range(repeats):
        u0, t0 = resource.getrusage(resource.RUSAGE_SELF).ru_utime, time.perf_counter()
        for _ in range(calls):
            fn()
        best_wall = min(best_wall, (time.perf_counter() - t0) / calls)
        best_cpu = min(best_cpu, (resource.getrusage(resource.RUSAGE_SELF).ru_utime - u0) / calls)
    return best_wall, best_cpu


def random_q(robot, n: int, rng: np.random.Generator) -> np.ndarray:
    lim = np.asarray(robot.limits, dtype=float)
    return rng.uniform(lim[:, 0], lim[:, 1], size=(n, lim.shape[0]))


def environment() -> list[str]:
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    lines = [f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, {os.cpu_count()} cpu, "
             f"load average {load}"]
    for var in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
        lines.append(f"  {var}={os.environ.get(var, '(unset)')}")
    try:
        from threadpoolctl import threadpool_info

        for p in threadpool_info():
            lines.append(f"  BLAS: {p.get('internal_api')} {p.get('version')} "
                         f"core={p.get('architecture')} threads={p.get('num_threads')}")
    except ImportError:
        lines.append("  BLAS: (install threadpoolctl to show the BLAS kernel in use)")
    return lines


def row(label: str, n: int, seconds, unit: str = "poses/s") -> float:
    """One result line; ``seconds`` is a wall time or a (wall, user CPU) pair. Returns the wall rate."""
    wall, cpu = seconds if isinstance(seconds, tuple) else (seconds, None)
    rate = n / wall
    extra = "" if cpu is None or cpu <= 0 else f"   (CPU {n / cpu:14,.0f} {unit})"
    print(f"  {label:<64s} {wall * 1e3:10.2f} ms   {rate:14,.0f} {unit}{extra}")
    return rate


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=10_000, help="number of configurations (default 10000)")
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats for kincal (best is kept)")
    ap.add_argument("--rtb-repeats", type=int, default=3, help="timed repeats for RTB DHRobot.fkine")
    ap.add_argument("--no-rtb", action="store_true", help="skip the RTB comparison")
    args = ap.parse_args(argv)
    N = args.n

    print(f"kincal batched FK benchmark: N = {N:,} seeded random configurations (seed {SEED}), "
          f"best of {args.repeats} (RTB DHRobot: {args.rtb_repeats})")
    print("\n".join(environment()))
    rng = np.random.default_rng(SEED)

    robots = {name: load_robot(name) for name in ("puma560", "staubli-tx60")}
    qs = {name: random_q(r, N, rng) for name, r in robots.items()}

    print("\nkincal (wall: best of the repeats; CPU: best user CPU time of the process, per call)")
    from kincal.kinematics import kernel

    rates = {}
    for name, r in robots.items():
        m, q = r.model, qs[name]
        m.fk(q[:1])  # compile the chain outside the timing
        rates[name] = row(f"{name} ({m.convention}) fk", N, best_times(lambda: m.fk(q), args.repeats))  # noqa: B023
    print(f"  (model.fk loads the compiled kernels from {kernel.MIN_POSES:,} poses when numba is installed, and "
          f"then uses them for any size; here: {'kernel' if kernel.use_kernel(qs['puma560']) else 'numpy'})")
    if not kernel.available():
        print("  numba kernels: not available (pip install 'kincal[fast]'; KINCAL_KERNEL=numpy turns them off)")
    # Each method on both paths, forced with KINCAL_KERNEL (read at every call by kernel.use_kernel).
    saved = os.environ.get(kernel.ENV_VAR)
    paths = ["numpy"] + (["always"] if kernel.available() else [])
    try:
        for name, r in robots.items():
            m, q = r.model, qs[name]
            ne = len(m.error_names)
            ref = {}
            for method, label, unit in (("fk", "fk", "poses/s"), ("jacobian", f"jacobian (6x{ne})", "configs/s"),
                                        ("joint_jacobian", f"joint_jacobian (6x{m.n_joints})", "configs/s")):
                fn = getattr(m, method)
                for path in paths:
                    os.environ[kernel.ENV_VAR] = path
                    out = fn(q)
                    note = ""
                    if path == "numpy":
                        ref[method] = out
                    else:
                        diff = np.abs(out - ref[method]).max() / max(1.0, np.abs(ref[method]).max())
                        note = f" (rel diff {diff:.0e})"
                    what = "numpy path" if path == "numpy" else "numba kernel"
                    row(f"{name} {label}, {what}{note}", N, best_times(lambda: fn(q), args.repeats), unit)  # noqa: B023
    finally:
        if saved is None:
            os.environ.pop(kernel.ENV_VAR, None)
        else:
            os.environ[kernel.ENV_VAR] = saved

    if args.no_rtb:
        return 0
    try:
        import roboticstoolbox as rtb
    except ImportError:
        print("\nRTB: roboticstoolbox-python is not importable, so no side-by-side comparison.\n"
              "     Install it with  pip install 'kincal[reference]'  (or pip install roboticstoolbox-python)\n"
              "     and run this script again.")
        return 0

    import warnings

    warnings.filterwarnings("ignore")
    from importlib.metadata import version

    puma = rtb.models.DH.Puma560()
    q = qs["puma560"]  # the very same configurations as kincal's puma560 line above
    print(f"\nRTB roboticstoolbox-python {version('roboticstoolbox-python')} (models.DH.Puma560, same q)")
    rtb_dh = row("DHRobot.fkine (pure Python)", N, best_time(lambda: puma.fkine(q), args.rtb_repeats))
    ets = puma.ets()
    rtb_ets = row("ETS.fkine (compiled)", N, best_time(lambda: ets.fkine(q), args.repeats))

    T_rtb = np.array(puma.fkine(q).A).reshape(N, 4, 4)
    T_rtb[:, :3, 3] *= 1000.0
    T_kin = robots["puma560"].model.fk(q)
    dp = np.abs(T_kin[:, :3, 3] - T_rtb[:, :3, 3]).max()
    dR = np.abs(T_kin[:, :3, :3] - T_rtb[:, :3, :3]).max()
    print(f"  check: kincal puma560 vs RTB Puma560, max |dp| = {dp:.2e} mm, max |dR_ij| = {dR:.2e}")

    k = rates["puma560"]
    print("\nratio (kincal puma560 fk / RTB)")
    print(f"  vs DHRobot.fkine: {k / rtb_dh:8.1f}x")
    print(f"  vs ETS.fkine:     {k / rtb_ets:8.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
