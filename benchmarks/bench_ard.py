"""Empirical Bayes / ARD (``calibration/ard.py``) on its own: the complete model under the prior whose
variances maximise the evidence of the training data, against the complete model (issue 20).

For each grouping of the precisions (``coordinate``, ``vector``, ``unit``, and ``unit>vector``: the
vector grouping's fixed point started from the unit grouping's), the prior is computed on the training
poses (the rig fit, the QR's kept coordinates, the ML fit, then rounds of fixed point and MAP fit) and
the MAP fit with it (``calibrate(..., prior=...)``, method ``zrm-mdh``) is scored on the held-out poses:

* the three public real sets of ``bench_real.py`` on the authors' splits (validation RMS of the
  position norm, mm; TIAGo also by the authors' posture groups), when the folder is given;
* the twins of ``bench_auto.py`` (well-posed: TX60, KR6, Panda, 50 poses, seeds 1-5; ill-posed: TX60,
  15 noisy poses in a 150 mm cube, seeds 1-8): the mean held-out error, ratio to the complete model.

Also printed: the log evidence at the fixed point (on the last fold), the effective number of
parameters Σγ and the pruned coordinates.

    python benchmarks/bench_ard.py --real /path/to/folder      # real sets and twins (~3 min)
    python benchmarks/bench_ard.py --groupings unit            # twins only, one grouping
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench_real
try:
    import kincal  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import numpy as np

from kincal.calibration.ard import ard_prior
from kincal.calibration.calibrate import calibrate, validate
from kincal.calibration.identify import Weights, analyze, fit_rig, levenberg_marquardt
from kincal.calibration.levels import coordinate_roles
from kincal.calibration.start import starting_model
from kincal.robots import load_robot
from kincal.robots.workspace import Region, travel_centre
from kincal.sim.rig import random_rig
from kincal.sim.simulate import simulate_sets

GROUPINGS = ("coordinate", "vector", "unit", "unit>vector")


def standalone_prior(robot, meas, grouping: str):
    """The ARD prior of ``calibrate``'s complete model on ``meas`` (``a>b``: b's fixed point from a's),
    its record, and the coordinates the complete model's QR fixed: ``calibrate(..., prior=, fixed=)``
    must hold them, as ``--level auto`` does (the prior's pruned rows would let the QR take one of them
    in place of a pruned coordinate, the same direction re-parametrised)."""
    m = robot.model_measurements(meas)
    em = "pose" if m.full_pose else "position"
    w = Weights.from_measurements(m)
    before = fit_rig(starting_model(robot.model, "zrm"), m, w, em)[1]
    an = analyze(before, m, w, em, free=set(before.error_names))
    fit = levenberg_marquardt(before, m, an.kept, w, em)
    roles = coordinate_roles(before)
    family = [n for n in fit.free if roles[n] in ("zero", "geometry")]
    prior, rec = None, None
    for g in grouping.split(">"):
        prior, rec = ard_prior(before, m, fit.free, family, w, em, grouping=g, first=fit, init=prior)
    return prior, rec, tuple(an.redundant)


def _real(folder: Path, groupings) -> None:
    import bench_real as br
    import pandas as pd

    from kincal.cli.calibrate import _read_meas
    from kincal.io.robot_spec import robot_from_spec

    for name, spec in br.SETS.items():
        robot = robot_from_spec(f"{folder / spec['urdf']}#{spec['chain']}", None)
        if "val" in spec:
            raw_tr, raw_va = pd.read_csv(folder / spec["train"]), pd.read_csv(folder / spec["val"])
            splits = [(br.convert(raw_tr, spec), br.convert(raw_va, spec))]
            groups = br.posture_groups(raw_tr, raw_va, spec["joints"])
        else:
            data = br.convert(pd.read_csv(folder / spec["data"]), spec)
            order = np.random.default_rng(spec["seed"]).permutation(len(data))
            splits = [(data.iloc[np.setdiff1d(order, f)], data.iloc[np.sort(f)])
                      for f in np.array_split(order, spec["k"])]
            groups = None
        errs = {g: [] for g in ("geometric", *groupings)}
        recs = {}
        with tempfile.TemporaryDirectory() as tmp:
            for tr, te in splits:
                tr.to_csv(Path(tmp) / "tr.csv", index=False)
                te.to_csv(Path(tmp) / "te.csv", index=False)
                mtr, mte = (_read_meas(Path(tmp) / f, robot, "deg") for f in ("tr.csv", "te.csv"))
                geo = calibrate(robot, mtr, "zrm-mdh", validation=mte)
                errs["geometric"].append(geo.validation["after"]["pos_norm"])
                for g in groupings:
                    prior, recs[g], held = standalone_prior(robot, mtr, g)
                    res = calibrate(robot, mtr, "zrm-mdh", validation=mte, prior=prior, fixed=held)
                    errs[g].append(res.validation["after"]["pos_norm"])
        print(f"\n### {name} (target {br.TARGET[name]} mm)\n")
        print("| model | validation RMS (mm) | " + ("repeated / new / out of range | " if groups is not None else "")
              + "log evidence | Σγ | pruned (last fold) |")
        for g, e in errs.items():
            e = np.concatenate([np.asarray(x, float) for x in e])
            row = f"| {g} | {np.sqrt(np.mean(e * e)):.3f} | "
            if groups is not None:
                row += " / ".join(f"{np.sqrt(np.mean(e[groups == k] ** 2)):.3f}"
                                  for k in ("repeated", "new", "out of range")) + " | "
            r = recs.get(g)
            row += (f"{r['log_evidence']:.2f} | {r['effective_parameters']:.1f} | {', '.join(r['pruned']) or '–'} |"
                    if r else "– | – | – |")
            print(row, flush=True)


def _twins(groupings) -> None:
    cases = []
    for name in ("staubli-tx60", "kuka-kr6-r900", "franka-panda"):
        robot = load_robot(name)
        cases.append((f"well-posed {name}", robot,
                      [simulate_sets(robot, [50, 100], seed=s)[0] for s in range(1, 6)]))
    robot = load_robot("staubli-tx60")
    sets = []
    for seed in range(1, 9):
        rig = random_rig(np.random.default_rng(seed), centre_mm=travel_centre(robot), mpe_const_mm=0.5)
        sets.append(simulate_sets(robot, [15, 100], seed=seed, region=[Region((500, 0, 550), 150.0), None],
                                  rig=rig)[0])
    cases.append(("ill-posed staubli-tx60 (15, cube)", robot, sets))
    for label, robot, sets in cases:
        geo = np.array([validate(calibrate(robot, m, "zrm-mdh"), v)["after"]["pos_mean"] for m, v in sets])
        out = []
        for g in groupings:
            e = []
            for m, v in sets:
                prior, _, held = standalone_prior(robot, m, g)
                e.append(validate(calibrate(robot, m, "zrm-mdh", prior=prior, fixed=held), v)["after"]["pos_mean"])
            e = np.array(e)
            out.append(f"{g} {e.mean():.4f} (×{e.mean() / geo.mean():.3f}, worst {np.max(e / geo):.3f})")
        print(f"{label:<34} geometric {geo.mean():.4f} mm  " + "  ".join(out), flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--real", type=Path, default=None, help="the folder of bench_real.py's files")
    ap.add_argument("--groupings", nargs="+", default=list(GROUPINGS))
    ap.add_argument("--no-twins", action="store_true")
    a = ap.parse_args(argv)
    if a.real is not None:
        _real(a.real, a.groupings)
    if not a.no_twins:
        _twins(a.groupings)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
