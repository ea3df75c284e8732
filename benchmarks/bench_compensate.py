"""Compensation before / after on the simulator's TRUE arm, for every built-in robot (seeded).

For each robot and seed: a digital twin (rigid, no compliance) is measured — 60 calibration and 40
validation poses — and calibrated (``zrm``, through CAL.json); then targets are drawn as the poses
the *true* arm reaches at commanded joints spread over the whole joint ranges (a third with every
joint in the first or last 10 % of its range, 0.5° kept from the limits). Each target is commanded
with the nominal model's joints ("before") and with the compensated joints ("after"), and the true
arm's target point is compared with the target in the tracker frame
(:func:`kincal.sim.compensation.compensation_trial`). Means are over the rows with status ``ok``;
``ok`` is the fraction of such rows (the others sit at a singularity or need a joint past a limit,
and are flagged, never silently wrong). ``val`` is the calibration's own mean position error on its
validation poses (which include the tracker noise).

    python benchmarks/bench_compensate.py                    # 3 seeds, 300 targets each
    python benchmarks/bench_compensate.py --seeds 1 --targets 100 --robot ur5e
    python benchmarks/bench_compensate.py --branch            # no program joints: branch finder
    python benchmarks/bench_compensate.py --branch-time       # time of the branch finder alone
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

try:
    import kincal  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import numpy as np

from kincal.robots import builtin_names, load_robot
from kincal.sim.compensation import compensation_trial


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="twins per robot and data kind (seeds 1..N)")
    ap.add_argument("--targets", type=int, default=300, help="targets per twin")
    ap.add_argument("--robot", action="append", help="robot(s) to run (default: every built-in)")
    ap.add_argument("--branch", action="store_true",
                    help="compensate without the program's joints (nominal branch nearest zero)")
    ap.add_argument("--branch-time", action="store_true",
                    help="time kinematics.ik.ik_nearest alone (seed zero, nominal model, --targets targets, best of 3)")
    args = ap.parse_args(argv)
    names = args.robot or builtin_names()
    if args.branch_time:
        return _branch_time(names, args.targets)
    print(f"compensation on the true arm: {args.seeds} seed(s) × {args.targets} targets, "
          f"{'branch finder' if args.branch else 'program joints given'}; mean position error, mm")
    print(f"{'robot':19s} {'data':9s} {'before':>8s} {'after':>8s} {'max':>7s} {'val':>7s} "
          f"{'after/val':>9s} {'ok':>6s} {'time':>6s}")
    for name in names:
        robot = load_robot(name)
        for orientation in (True, False):
            t0 = time.perf_counter()
            rows = [compensation_trial(robot, seed=s, orientation=orientation, n_targets=args.targets,
                                       use_program=not args.branch) for s in range(1, args.seeds + 1)]
            dt = (time.perf_counter() - t0) / len(rows)
            before = np.mean([r["before"] for r in rows])
            after = np.mean([r["after"] for r in rows])
            val = np.mean([r["validation_after"] for r in rows])
            worst = max(r["after_max"] for r in rows)
            ok = np.mean([r["ok_fraction"] for r in rows])
            print(f"{name:19s} {'pose' if orientation else 'position':9s} {before:8.3f} {after:8.4f} "
                  f"{worst:7.3f} {val:7.4f} {after / val:9.2f} {100 * ok:5.1f}% {dt:5.1f}s")
    return 0


def _branch_time(names, n_targets) -> int:
    """Seconds per call of the branch finder, its iterations and a checksum of its solutions."""
    import os
    import resource

    from kincal.kinematics.ik import ik_nearest
    from kincal.sim.compensation import edge_joints

    print(f"branch finder (ik_nearest from zero, {n_targets} targets over the joint ranges), best of 3; "
          f"load average {os.getloadavg()[0]:.1f}, KINCAL_KERNEL={os.environ.get('KINCAL_KERNEL', '(unset)')}")
    print(f"{'robot':19s} {'time':>7s} {'ok':>6s} {'iterations':>10s} {'checksum sum|q|':>18s}")
    for name in names:
        robot = load_robot(name)
        q = edge_joints(robot, n_targets, np.random.default_rng(3))
        T = robot.model.fk(robot.to_model_joints(q))
        times, cpu = [], []
        for _ in range(3):
            u0, t0 = resource.getrusage(resource.RUSAGE_SELF).ru_utime, time.perf_counter()
            res = ik_nearest(robot.model, T, np.zeros(robot.n_joints), limits=robot.limits, joint_map=robot.controller)
            times.append(time.perf_counter() - t0)
            cpu.append(resource.getrusage(resource.RUSAGE_SELF).ru_utime - u0)
        print(f"{name:19s} {min(times):6.2f}s {100 * res.ok.mean():5.1f}% {res.iterations.sum():10d} "
              f"{np.abs(res.q).sum():18.9f}   user CPU {min(cpu):6.2f}s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
