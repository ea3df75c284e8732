"""Joint compliance on the digital twin: validation error with and without ``--compliance``.

For each robot, seed and twin (with gravity compliance, and rigid): 50 calibration and 40
validation poses (the seed's AT960 + T-MAC noise), calibrated ``zrm`` geometry only, with the
``dynamics`` form (the twin's link masses at the midpoints of the *nominal* joint points, as a CAD
model would give them: :func:`kincal.sim.dynamics.cad_dynamics`) and with the ``lumped`` form (no
masses). ``floor`` is the mean distance of the validation measurements from the noise-free truth.
Reported per form: the mean validation position error, and

* on the compliant twin the share of the gap ``geometry only − floor`` the form closes;
* on the rigid twin the relative change against geometry only (the cost of switching it on when
  the arm does not sag), and how often the ``compliance-not-supported`` warning fired;
* for ``lumped``: compliance coefficients kept by the QR, and kept after the significance-based
  elimination; ``lumped, all`` is the same form keeping every QR-kept coefficient
  (``compliance_alpha=None``, kincal before issue 9).

    python benchmarks/bench_compliance.py                      # 4 robots, seeds 1-5 (~2 min)
    python benchmarks/bench_compliance.py --robot ur5e --seeds 1 2 3
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

try:
    import kincal  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import numpy as np

from kincal.calibration.calibrate import calibrate
from kincal.robots import load_robot
from kincal.sim.dynamics import cad_dynamics
from kincal.sim.simulate import simulate_sets

ROBOTS = ("staubli-tx60", "kuka-kr6-r900", "abb-irb1600", "ur5e")
#: The fits compared on each twin: geometry only, the two forms, and the lumped form keeping every
#: coefficient the QR keeps (kincal before the backward elimination, issue 9).
FITS = {"geometry": {}, "dynamics": {"compliance": "dynamics"}, "lumped": {"compliance": "lumped"},
        "lumped-all": {"compliance": "lumped", "compliance_alpha": None}}


def trial(name: str, seed: int, compliant: bool, n_cal: int = 50, n_val: int = 40) -> dict:
    """One twin, three calibrations; mean validation errors (mm) and the lumped form's bookkeeping."""
    robot = load_robot(name)
    (cal, val), truth = simulate_sets(robot, (n_cal, n_val), seed=seed, compliance=compliant)
    robot = dataclasses.replace(robot, dynamics=cad_dynamics(robot, truth.rig.flange_T_target))
    floor = float(np.linalg.norm(val.position - truth.true_poses(val.q)[:, :3, 3], axis=1).mean())
    out = {"floor": floor}
    for key, options in FITS.items():
        res = calibrate(robot, cal, validation=val, **options)
        out[key] = res.validation["after"]["pos_mean"]
        out[f"{key}_warned"] = any(w.code == "compliance-not-supported" for w in res.warnings)
        if key == "lumped":
            names = set(res.identified_model.compliance_names)
            out["lumped_qr"] = sum(n in names for n in res.analysis.kept)
            out["lumped_kept"] = sum(n in names for n in res.fit.free)
    return out


def _range(v) -> str:
    v = 100 * np.asarray(v)
    return f"{v.mean():+.1f} % ({v.min():+.1f} … {v.max():+.1f})"


def _closed(v) -> str:
    v = 100 * np.asarray(v)
    return f"{v.mean():.1f} % ({v.min():.1f} … {v.max():.1f})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", nargs="+", default=list(ROBOTS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3, 4, 5])
    args = ap.parse_args(argv)
    print(f"seeds {args.seeds[0]}…{args.seeds[-1]}, 50 calibration + 40 validation poses, means over seeds "
          "(range in brackets)\n")
    forms = ("dynamics", "lumped", "lumped-all")
    print("| robot | twin | floor mm | geometry only mm | `dynamics` mm | `lumped` mm | `dynamics` | `lumped` "
          "| `lumped`, all QR-kept coefficients | lumped coefficients (QR → kept) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.robot:
        for compliant in (True, False):
            rows = [trial(name, s, compliant) for s in args.seeds]
            col = {k: np.array([r[k] for r in rows]) for k in rows[0]}
            geo, floor = col["geometry"], col["floor"]
            if compliant:
                effect = {f: _closed((geo - col[f]) / (geo - floor)) + " closed" for f in forms}
            else:
                effect = {f: _range(col[f] / geo - 1) + f", warned {int(col[f + '_warned'].sum())}/{len(rows)}"
                          for f in forms}
            print(f"| {name} | {'compliant' if compliant else 'rigid'} | {floor.mean():.4f} | {geo.mean():.4f} "
                  f"| {col['dynamics'].mean():.4f} | {col['lumped'].mean():.4f} | {effect['dynamics']} "
                  f"| {effect['lumped']} | {effect['lumped-all']} "
                  f"| {col['lumped_qr'].mean():.0f} → {col['lumped_kept'].mean():.1f} "
                  f"({col['lumped_kept'].min()}–{col['lumped_kept'].max()}) |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
