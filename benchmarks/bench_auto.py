"""``calibrate --level auto`` against the complete model (``geometric``) on the simulator's twins.

Two cases, each over seeds, method ``zrm-mdh``, held-out poses over the whole workspace:

* **well-posed**: 50 calibration poses anywhere in the workspace (the AT960 + T-MAC noise of the
  seed paper), 100 held-out poses; TX60, KR6 and Panda. auto must be no worse than geometric.
* **ill-posed**: 15 calibration poses in a 150 mm cube at (500, 0, 550) mm of the TX60 with noisy
  positions (tracker constant 0.5 mm: σ ≈ 0.25 mm), 100 held-out poses anywhere: the complete
  model's weakly determined coordinates extrapolate badly.

Reported: the mean held-out position error of each, the ratio auto / geometric (mean and worst
seed), what auto chose, and the run time of each fit (median over the seeds, one process).

    python benchmarks/bench_auto.py                   # seeds 1-5 well-posed, 1-8 ill-posed (~1 min)
    python benchmarks/bench_auto.py --seeds 1 2 3
    python benchmarks/bench_auto.py --ard unit        # auto with an ARD candidate (calibration/ard.py)
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

try:
    import kincal  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import numpy as np

from kincal.calibration.calibrate import calibrate, validate
from kincal.robots import load_robot
from kincal.robots.workspace import Region, travel_centre
from kincal.sim.rig import random_rig
from kincal.sim.simulate import simulate_sets

WELL_POSED = ("staubli-tx60", "kuka-kr6-r900", "franka-panda")


def _run(robot, meas, val) -> dict:
    out = {}
    for level in ("geometric", "auto"):
        t = time.perf_counter()
        res = calibrate(robot, meas, "zrm-mdh", level=level)
        out[f"t_{level}"] = time.perf_counter() - t
        out[level] = validate(res, val)["after"]["pos_mean"]
        if level == "auto":
            ms = res.options["model_selection"]
            out["chosen"] = ms["chosen"]
            out["dropped"] = len(ms["dropped"])
    return out


def _summary(label: str, rows: list[dict]) -> None:
    g = np.array([r["geometric"] for r in rows])
    a = np.array([r["auto"] for r in rows])
    tg = np.median([r["t_geometric"] for r in rows])
    ta = np.median([r["t_auto"] for r in rows])
    chosen = Counter(r["chosen"] for r in rows)
    print(f"{label:<34} geometric {g.mean():.4f} mm  auto {a.mean():.4f} mm  ratio of means {a.mean() / g.mean():.3f}  "
          f"worst seed {np.max(a / g):.3f}  wins {int(np.sum(a < g))}/{len(g)}  chose {dict(chosen)}  "
          f"time {tg:.2f} s / {ta:.2f} s = {ta / tg:.1f}×", flush=True)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=None)
    p.add_argument("--ard", nargs="+", default=[], choices=["coordinate", "vector", "unit"],
                   help="add these ARD candidates to --level auto")
    args = p.parse_args(argv)
    import kincal.calibration.auto as auto

    auto.ARD_GROUPINGS = tuple(args.ard)
    for name in WELL_POSED:
        robot = load_robot(name)
        rows = []
        for seed in args.seeds or range(1, 6):
            (meas, val), _ = simulate_sets(robot, [50, 100], seed=seed)
            rows.append(_run(robot, meas, val))
        _summary(f"well-posed {name} (50 poses)", rows)
    robot = load_robot("staubli-tx60")
    rows = []
    for seed in args.seeds or range(1, 9):
        rig = random_rig(np.random.default_rng(seed), centre_mm=travel_centre(robot), mpe_const_mm=0.5)
        (meas, val), _ = simulate_sets(robot, [15, 100], seed=seed, region=[Region((500, 0, 550), 150.0), None],
                                       rig=rig)
        rows.append(_run(robot, meas, val))
    _summary("ill-posed staubli-tx60 (15, cube)", rows)


if __name__ == "__main__":
    main()
