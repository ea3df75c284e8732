"""Peak memory of the calibration pipeline on many poses.

A seeded digital twin of the built-in ``staubli-tx60`` (full poses, the paper's cube) is
simulated once in a child process and saved as ``.npz``; then each measurement runs
:func:`kincal.calibration.calibrate.calibrate` (default method ``zrm``) in a fresh child
process and reports that child's peak resident set size (``resource.getrusage(RUSAGE_SELF)
.ru_maxrss``, Linux: KiB), together with the RSS right after loading the data, so the
pipeline's own share can be told from the input arrays. Wall time and the child's CPU time
(user + system of the calibration, ``time.process_time``; the better figure on a shared machine)
are printed, and whether the compiled kernels ran (``kernel``) or the numpy path (``numpy``,
e.g. with ``KINCAL_KERNEL=numpy``).

Run from the repository root::

    python benchmarks/bench_memory.py                       # 1,000,000 poses (about 1–2 min)
    python benchmarks/bench_memory.py --poses 100000 200000 # several sizes
    python benchmarks/bench_memory.py --method hayati-mdh
    python benchmarks/bench_memory.py --kernel auto numpy   # compiled kernels vs numpy path, same data

Target: 1,000,000 poses within 3 GB peak.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


_SIMULATE = """
import sys, numpy as np
from kincal.robots import load_robot
from kincal.sim.simulate import simulate_sets
from kincal.robots.workspace import paper_cube
import time
n, path = int(sys.argv[1]), sys.argv[2]
c = time.process_time()
(m,), _ = simulate_sets(load_robot("staubli-tx60"), [n], seed=7, region=paper_cube(), max_tries=10 * n + 10**6)
print(time.process_time() - c)
np.savez(path, q=m.q, position=m.position, quaternion=m.quaternion, sigma_p=m.sigma_p, sigma_r=m.sigma_r)
"""

_CALIBRATE = """
import resource, sys, time, numpy as np
from kincal.measurements import Measurements
from kincal.robots import load_robot
from kincal.calibration.calibrate import calibrate
d = np.load(sys.argv[1])
m = Measurements(q=d["q"], position=d["position"], quaternion=d["quaternion"], sigma_p=d["sigma_p"],
                 sigma_r=d["sigma_r"])
del d
loaded = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t, c = time.perf_counter(), time.process_time()
res = calibrate(load_robot("staubli-tx60"), m, sys.argv[2])
dt, dc = time.perf_counter() - t, time.process_time() - c
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
from kincal.kinematics import kernel
print(loaded, peak, dt, res.fit.converged, res.fit.iterations, res.fit.sigma0, len(res.warnings), dc,
      "kernel" if kernel.loaded() else "numpy")
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, nargs="+", default=[1_000_000])
    ap.add_argument("--method", default="zrm")
    ap.add_argument("--kernel", nargs="+", default=["auto"], choices=["auto", "numpy", "always"],
                    help="KINCAL_KERNEL of the calibration child, one run each on the same data (default auto)")
    args = ap.parse_args(argv)
    print(f"kincal calibrate --method {args.method}, staubli-tx60 twin, full poses; OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS')}; load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"{'poses':>10} {'data MiB':>9} {'peak MiB':>9} {'pipeline MiB':>13} {'wall s':>7} {'CPU s':>7}  path  fit")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.poses:
            path = str(Path(tmp) / f"meas{n}.npz")
            sim_cpu = float(subprocess.run([sys.executable, "-c", _SIMULATE, str(n), path], check=True, env=_env(),
                                           capture_output=True, text=True).stdout.split()[-1])
            print(f"{n:>10} simulated (simulate_sets, fresh process, KINCAL_KERNEL="
                  f"{os.environ.get('KINCAL_KERNEL', '(unset)')}): {sim_cpu:.1f} s CPU", flush=True)
            for mode in args.kernel:
                env = _env()
                env.pop("KINCAL_KERNEL", None)
                if mode != "auto":
                    env["KINCAL_KERNEL"] = mode
                out = subprocess.run([sys.executable, "-c", _CALIBRATE, path, args.method], check=True, env=env,
                                     capture_output=True, text=True).stdout.split()
                loaded, peak = int(out[0]) / 1024, int(out[1]) / 1024
                print(f"{n:>10} {loaded:>9.0f} {peak:>9.0f} {peak - loaded:>13.0f} {float(out[2]):>7.1f} "
                      f"{float(out[7]):>7.1f}  {out[8]:<7}converged={out[3]} iterations={out[4]} "
                      f"σ0={float(out[5]):.3f} warnings={out[6]}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
