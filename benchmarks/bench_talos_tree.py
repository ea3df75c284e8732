"""TALOS's public left- and right-arm mocap runs fitted as one kinematic tree against each arm alone (issue 19).

The data are FIGAROH's (``github.com/thanhndv212/figaroh-examples``,
``examples/talos/data/calibration/mocap``; not redistributed here): put into one folder

* ``qualisys_2022-03-15-1354_left_static_postures.csv`` (56 postures of the left arm),
* ``qualisys_2022-03-15-1418_right_static_postures.csv`` (39, right arm),
* ``qualisys_2022-03-15-1439_right_static_postures.csv`` (23, right arm),
* ``talos_full_v2.urdf`` (``models/talos_description/robots``: both arms, ``torso_1/2_joint``),

and give its path. Per the authors' ``protocol.yaml`` (v2): the ``waist`` body rides on
``base_link``, the ``endeffector`` body on ``arm_<side>_7_link``; the measurement is the
end-effector body in the waist body's frame (:mod:`figaroh_mocap` converts each file: joints by
URDF name, mm). The end-effector body is sometimes reported with its axes permuted (a marker
relabelling); its *origin* moves with the axes, so such a row's position is wrong too. The rows
are found fit-free as the authors do (:func:`flipped_rows`: the body's rotation relative to the
nominal ``arm_<side>_7_link`` more than 45° from the run's medoid) and left out: 14 of 39 rows of
the 14:18 run, 1 of 23 of the 14:39 run, none of the 13:54 run. Positions only, σ 1 mm.

Fits (chains ``base_link`` → ``arm_<side>_7_link``: torso_1, torso_2, 7 arm joints; POE):

``nominal``   the rig frames only (``waist_T_base_link`` and the body's point on link 7), fitted;
``alone``     one arm's run, :func:`kincal.calibration.observe.calibrate_observations` (its own torso);
``tree``      both runs in one fit, :func:`kincal.calibration.tree.calibrate_tree`: the base frame
              (the waist body on ``base_link``, one body in both runs) and the torso joints are one
              set of coordinates;
``tree, per-run rig``  the same with the right run's rig frame its own (``rigs=[None, "rig_1418"]``,
              the command line's ``--rig-of right.csv=rig_1418``: the right run a
              :class:`kincal.instruments.station.StationObservations` block): only the torso shared; the
              right arm scored with its calibration in its run's rig frame.

Held out (pooled over the folds; the table for seed 0 of the fold assignment, then the mean,
best and worst ratio over ``--seeds`` assignments):

* left — 5 folds of the 13:54 run (seed 0, the authors' k-fold plan ``protocol_1354_kfold.yaml``;
  the fold assignment is our own seeded shuffle). The fold is out of both fits: the tree trains on
  the other 4 folds and the whole right run;
* right — 5 folds of the unflipped 14:18 rows (seed 0), the same way (the tree trains on the
  whole left run);
* right, confirmation — the 14:39 run, scored after re-registering the rig frames on it (the
  geometry carried over). The authors found it 8× worse for every model; here it is reported, not
  judged (a 39-parameter fit to its own rows leaves 20 mm: no kinematic model explains it).

Also: the QR rank against the tree's complete-model count; σ of the shared coordinates the QR
keeps (the base frame and ``S2.r1``, ``S2.t1``, torso_2's axis line less what the base frame
holds) in the tree against each arm alone; and what the runs share, by F tests of nested fits
(one base frame and torso, one torso, one rig frame). Measured 2026-12-22: docs/trees.md.

    python benchmarks/bench_talos_tree.py /path/to/folder      # 10 fold assignments: ~2.5 min

Results are printed and written to ``benchmarks/results/talos_tree.json``.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = os.environ.get("KINCAL_BENCH_BLAS_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

try:
    import kincal  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from figaroh_mocap import convert_file, flipped_rows  # noqa: E402

from kincal.calibration.identify import Weights, fit_rig, levenberg_marquardt  # noqa: E402
from kincal.calibration.observe import calibrate_observations  # noqa: E402
from kincal.calibration.tree import calibrate_tree  # noqa: E402
from kincal.io.urdf import tree_robots  # noqa: E402
from kincal.kinematics.transforms import quat_to_matrix  # noqa: E402
from kincal.measurements import Measurements  # noqa: E402
from kincal.sim.tree import tracker_block  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FRAMES = ("arm_left_7_link", "arm_right_7_link")
RUNS = {"left": "qualisys_2022-03-15-1354_left_static_postures.csv",
        "right": "qualisys_2022-03-15-1418_right_static_postures.csv",
        "confirmation": "qualisys_2022-03-15-1439_right_static_postures.csv"}


def load_runs(folder: Path, robots) -> dict:
    """Each run converted (:func:`figaroh_mocap.convert_file`), its flipped rows found and left out:
    name → ``q`` (rad), ``p`` (mm), ``rows`` (the kept rows' indices), ``flipped`` (their indices)."""
    import pandas as pd

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, file in RUNS.items():
            robot = robots[0 if name == "left" else 1]
            df = convert_file(folder / file, Path(tmp) / f"{name}.csv", pose=True)
            df = pd.read_csv(Path(tmp) / f"{name}.csv")
            q = np.radians(df[[f"q_{j}" for j in robot.joint_names]].to_numpy(float))
            flip = flipped_rows(robot.model, q, quat_to_matrix(df[["qw", "qx", "qy", "qz"]].to_numpy(float)))
            keep = ~flip
            out[name] = {"q": q[keep], "p": df[["x", "y", "z"]].to_numpy(float)[keep], "rows": np.flatnonzero(keep),
                         "flipped": np.flatnonzero(flip).tolist(), "n_file": len(df)}
    return out


def _meas(q, p) -> Measurements:
    return Measurements(q=q, position=p, sigma_p=np.ones(len(q)))


def _sq(model, q, p) -> np.ndarray:
    d = model.fk(q)[:, :3, 3] - p
    return np.sum(d * d, axis=1)


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.concatenate(x) if isinstance(x, list) else x)))


def reregistered(model, q, p):
    """``model`` with its rig frames (base, tool point) refitted to positions ``p``: the geometry carried."""
    m = _meas(q, p)
    free = {n for n in model.error_names if n.startswith(("base.", "tool."))} - {"tool.rx", "tool.ry", "tool.rz"}
    return levenberg_marquardt(model, m, free, Weights.from_measurements(m), "position", max_iter=100).model


def fits(robots, left, right):
    """The nominal (rig only), alone and tree fits of training positions ``left``, ``right`` ((q, p) each);
    the tree twice: one rig frame for both runs, and the right run's own (its rig ``rig_1418``)."""
    blocks = [tracker_block(_meas(*left)), tracker_block(_meas(*right))]
    alone = [calibrate_observations(r, [b], method="poe") for r, b in zip(robots, blocks)]
    tree = calibrate_tree(robots, FRAMES, blocks, FRAMES)
    own = calibrate_tree(robots, FRAMES, blocks, FRAMES, rigs=[None, "rig_1418"])
    nominal = [fit_rig(r.model, _meas(*d), None, "position")[1] for r, d in zip(robots, (left, right))]
    return nominal, alone, tree, own


def in_own_rig(own, c: int):
    """Chain ``c`` of the per-run-rig tree in the frame of its run's data: its calibration (the right
    arm's in the right run's rig, its ``tracker_T_base`` that rig's)."""
    return own.calibrations[FRAMES[c]].model


def folds(n: int, k: int, seed: int = 0) -> list[np.ndarray]:
    return [np.sort(f) for f in np.array_split(np.random.default_rng(seed).permutation(n), k)]


def kfold(robots, runs, k: int, seed: int = 0) -> dict:
    """Held-out squared errors per arm: each arm's folds out of its own training in both fits."""
    L, R = ((runs[s]["q"], runs[s]["p"]) for s in ("left", "right"))
    out = {arm: {"nominal": [], "alone": [], "tree": [], "tree, per-run rig": []} for arm in ("left", "right")}
    for arm, (data, other) in (("left", (L, R)), ("right", (R, L))):
        c = 0 if arm == "left" else 1
        for test in folds(len(data[0]), k, seed):
            train = np.setdiff1d(np.arange(len(data[0])), test)
            mine = (data[0][train], data[1][train])
            nominal, alone, tree, own = fits(robots, *((mine, other) if c == 0 else (other, mine)))
            qt, pt = data[0][test], data[1][test]
            out[arm]["nominal"].append(_sq(nominal[c], qt, pt))
            out[arm]["alone"].append(_sq(alone[c].model, qt, pt))
            out[arm]["tree"].append(_sq(tree.tree.chain(c), qt, pt))
            out[arm]["tree, per-run rig"].append(_sq(in_own_rig(own, c), qt, pt))
    return {arm: {f: _rms(v) for f, v in d.items()} for arm, d in out.items()}


def f_test(rss_small: float, p_small: int, rss_big: float, p_big: int, n: int) -> dict:
    """F test of a nested model with ``p_small`` coordinates against one with ``p_big`` (``n`` equations)."""
    d1, d2 = p_big - p_small, n - p_big
    F = ((rss_small - rss_big) / d1) / (rss_big / d2)
    try:
        from scipy.stats import f as fdist

        pval = float(fdist.sf(F, d1, d2))
    except ImportError:  # scipy is optional here
        pval = None
    return {"F": float(F), "dof": [d1, d2], "p_value": pval}


def shared_rig(runs, alone, tree, own) -> dict:
    """What the runs share, tested: the tree (one base frame, one torso) and the per-run-rig tree (one
    torso) against the two separate fits, and the tree against the per-run-rig tree (one rig frame)."""
    L, R = ((runs[s]["q"], runs[s]["p"]) for s in ("left", "right"))
    n = 3 * (len(L[0]) + len(R[0]))
    rss = {"alone": float(_sq(alone[0].model, *L).sum() + _sq(alone[1].model, *R).sum()),
           "tree": float(_sq(tree.tree.chain(0), *L).sum() + _sq(tree.tree.chain(1), *R).sum()),
           "tree, per-run rig": float(_sq(in_own_rig(own, 0), *L).sum() + _sq(in_own_rig(own, 1), *R).sum())}
    par = {"alone": len(alone[0].fit.free) + len(alone[1].fit.free), "tree": len(tree.fit.free),
           "tree, per-run rig": len(own.fit.free)}
    dbase = alone[1].model.base @ np.linalg.inv(alone[0].model.base)
    drig = np.asarray(own.rigs["rig_1418"]["rig_T_reference"])
    return {"rig_offset_mm": float(np.linalg.norm(drig[:3, 3])),
            "rig_offset_mrad": float(1e3 * np.arccos(np.clip((np.trace(drig[:3, :3]) - 1) / 2, -1, 1))),
            "equations": n, "rss": rss, "coordinates": par,
            "one base and torso vs separate": f_test(rss["tree"], par["tree"], rss["alone"], par["alone"], n),
            "one torso vs separate": f_test(rss["tree, per-run rig"], par["tree, per-run rig"], rss["alone"],
                                            par["alone"], n),
            "one rig frame vs per run": f_test(rss["tree"], par["tree"], rss["tree, per-run rig"],
                                               par["tree, per-run rig"], n),
            "base_difference_mm": float(np.linalg.norm(dbase[:3, 3])),
            "base_difference_mrad": float(1e3 * np.arccos(np.clip((np.trace(dbase[:3, :3]) - 1) / 2, -1, 1)))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="folder with the three FIGAROH mocap files and talos_full_v2.urdf")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=10, help="fold assignments (seeds 0 … N-1); the table is seed 0's")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "talos_tree.json")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    robots = tree_robots(a.folder / "talos_full_v2.urdf", FRAMES, base="base_link")
    runs = load_runs(a.folder, robots)
    print("\n### TALOS mocap 2022-03-15: rows kept (flipped rows left out, fit-free)\n")
    print("| run | arm | rows | flipped (file rows) | kept |\n|---|---|---|---|---|")
    for name, r in runs.items():
        print(f"| {RUNS[name][9:24]} | {'left' if name == 'left' else 'right'} | {r['n_file']} | "
              f"{len(r['flipped'])} ({', '.join(map(str, r['flipped'])) or '–'}) | {len(r['q'])} |")
    L, R, C = ((runs[s]["q"], runs[s]["p"]) for s in ("left", "right", "confirmation"))
    by_seed = [kfold(robots, runs, a.folds, s) for s in range(a.seeds)]
    held = by_seed[0]
    nominal, alone, tree, own = fits(robots, L, R)
    conf = {"nominal": _rms(_sq(fit_rig(robots[1].model, _meas(*C), None, "position")[1], *C)),
            "alone": _rms(_sq(reregistered(alone[1].model, *C), *C)),
            "tree": _rms(_sq(reregistered(tree.tree.chain(1), *C), *C)),
            "tree, per-run rig": _rms(_sq(reregistered(own.tree.chain(1), *C), *C))}
    self_fit = calibrate_observations(robots[1], [tracker_block(_meas(*C))], method="poe")
    conf["own 39-parameter fit (training RMS)"] = _rms(_sq(self_fit.model, *C))
    print(f"\n### held-out RMS position error (mm), {a.folds}-fold by pose, seed 0\n")
    print("| arm | held out | nominal (rig only) | alone | tree | tree / alone | tree, per-run rig |\n"
          "|---|---|---|---|---|---|---|")
    for arm, d in held.items():
        what = "13:54 run, folds" if arm == "left" else "14:18 run (unflipped), folds"
        print(f"| {arm} | {what} | {d['nominal']:.3f} | {d['alone']:.3f} | {d['tree']:.3f} | "
              f"{d['tree'] / d['alone']:.3f} | {d['tree, per-run rig']:.3f} |")
    print(f"| right | 14:39 run, rig re-registered | {conf['nominal']:.2f} | {conf['alone']:.2f} | "
          f"{conf['tree']:.2f} | {conf['tree'] / conf['alone']:.3f} | {conf['tree, per-run rig']:.2f} |")
    ratio = {f"{fit} / alone": {arm: [h[arm][fit] / h[arm]["alone"] for h in by_seed] for arm in held}
             for fit in ("tree", "tree, per-run rig")}
    print(f"\nover {a.seeds} fold assignments (seeds 0–{a.seeds - 1}), held-out RMS against alone:\n")
    print("| fit | arm | mean nominal (mm) | mean alone (mm) | mean fit (mm) | ratio: mean | best | worst |\n"
          "|---|---|---|---|---|---|---|---|")
    for fit in ("tree", "tree, per-run rig"):
        for arm, v in ratio[f"{fit} / alone"].items():
            print(f"| {fit} | {arm} | {np.mean([h[arm]['nominal'] for h in by_seed]):.3f} | "
                  f"{np.mean([h[arm]['alone'] for h in by_seed]):.3f} | "
                  f"{np.mean([h[arm][fit] for h in by_seed]):.3f} | {np.mean(v):.3f} | {min(v):.3f} | {max(v):.3f} |")
    print(f"\n(14:39: a 39-parameter fit to its own {len(C[0])} rows leaves "
          f"{conf['own 39-parameter fit (training RMS)']:.1f} mm — not a test of the geometry)")
    train = {"left": {"alone": _rms(_sq(alone[0].model, *L)), "tree": _rms(_sq(tree.tree.chain(0), *L))},
             "right": {"alone": _rms(_sq(alone[1].model, *R)), "tree": _rms(_sq(tree.tree.chain(1), *R))}}
    rows = {r["name"]: r for r in tree.table()}
    sigma = {}
    own_rows = {r["name"]: r for r in own.table()}
    print(f"\n### the whole runs: QR rank {tree.model_rank} / complete count {tree.complete_count} (per-run rig: "
          f"{own.model_rank} + {len(own.analysis.kept) - own.model_rank} rig coordinates); "
          f"σ0 tree {tree.fit.sigma0:.3f}, alone {alone[0].fit.sigma0:.3f} (left), {alone[1].fit.sigma0:.3f} "
          "(right); training RMS (mm) alone / tree: "
          + ", ".join(f"{arm} {v['alone']:.3f} / {v['tree']:.3f}" for arm, v in train.items()) + "\n")
    print("| shared coordinate | unit | σ tree | σ left alone | σ right alone | tree / best alone | "
          "σ tree, per-run rig |\n|---|---|---|---|---|---|---|")
    for n in tree.tree.shared:
        if rows[n]["status"] != "identified":
            continue
        k = 1e3 if n.partition(".")[2].startswith("r") else 1.0
        unit = "mrad" if k > 1 else "mm"
        st = rows[n]["std"] * k
        sa = [dict(zip(al.fit.free, np.asarray(al.fit.std, float))).get(n, np.nan) * k for al in alone]
        so = own_rows[n]["std"] * k if own_rows[n]["std"] is not None else float("nan")
        sigma[n] = {"unit": unit, "tree": st, "left": sa[0], "right": sa[1], "tree, per-run rig": so}
        print(f"| {n} | {unit} | {st:.3g} | {sa[0]:.3g} | {sa[1]:.3g} | {st / min(sa):.2f} | {so:.3g} |")
    held_out = [n for n in tree.tree.shared if rows[n]["status"] != "identified"]
    print(f"\n(held by the base frame, as in any chain: {', '.join(held_out)})")
    rig = shared_rig(runs, alone, tree, own)
    print(f"\n### what the two runs share, tested ({rig['equations']} equations; RSS in mm², σ 1 mm)\n")
    print("| fit | coordinates | RSS |\n|---|---|---|")
    for k in rig["rss"]:
        print(f"| {k} | {rig['coordinates'][k]} | {rig['rss'][k]:.1f} |")
    print("\n| hypothesis | F | dof | p |\n|---|---|---|---|")
    for k in ("one base and torso vs separate", "one torso vs separate", "one rig frame vs per run"):
        t = rig[k]
        pv = "–" if t["p_value"] is None else f"{t['p_value']:.3f}"
        print(f"| {k} | {t['F']:.2f} | {t['dof'][0]}, {t['dof'][1]} | {pv} |")
    print(f"\n(the per-run-rig tree puts the right run's rig frame {rig['rig_offset_mm']:.2f} mm, "
          f"{rig['rig_offset_mrad']:.2f} mrad from the left run's; the separate fits' base frames differ by "
          f"{rig['base_difference_mm']:.2f} mm, {rig['base_difference_mrad']:.2f} mrad)")
    result = {"runs": {n: {"rows": r["n_file"], "flipped": r["flipped"], "kept": len(r["q"])} for n, r in runs.items()},
              "held_out": held, "held_out_by_seed": by_seed, "ratio_by_seed": ratio, "confirmation": conf,
              "training": train, "rank": tree.model_rank,
              "complete_count": tree.complete_count, "sigma0": {"tree": tree.fit.sigma0, "left": alone[0].fit.sigma0,
                                                               "right": alone[1].fit.sigma0},
              "shared_sigma": sigma, "shared_rig": rig, "seconds": time.perf_counter() - t0}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(f"\nwrote {a.out} ({result['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
