"""A kinematic tree in one fit against each chain alone: held-out error per frame, the shared links' σ (issue 19).

Two parts, each a printed Markdown table:

``twin``
    A simulated tree from a URDF (``--urdf``, default the hand-written two-arm torso fixture
    ``tests/reference/two_arm_torso.urdf``; give TALOS's ``talos_full_v2.urdf`` — FIGAROH's
    examples hold it, not redistributed here — with ``--frames gripper_left_base_link
    gripper_right_base_link``): for each seed, :func:`kincal.sim.tree.tree_trial` draws a true
    tree (errors in the torso and in both arms, :func:`kincal.sim.tree.perturb_tree`), measures
    ``--poses`` positions of each frame (σ ``--sigma`` mm) and fits (a) the tree in one fit over
    both files (:func:`kincal.calibration.tree.calibrate_tree`) and (b) each arm alone
    (:func:`kincal.calibration.observe.calibrate_observations`, POE). Scored on ``--val``
    noise-free held-out positions of each frame: RMS position error, mm. Also: the σ of the
    shared coordinates the QR keeps (the base frame; the torso less what the base frame holds) — the
    tree's one estimate, each arm's own —, the error of the torso joints' axis lines against the
    truth (:func:`kincal.sim.tree.line_errors`: the tree's one torso, each arm's own), and the QR
    rank against the tree's complete-model count.
``real``
    With ``--left-data`` (FIGAROH's public ``talos_left_arm_02_10_contact.csv``: positions x1, y1,
    z1 in m, joints by URDF name): that run fitted with the tree API (one frame) and, as control,
    as one chain, by K-fold cross-validation (``--folds``): held-out RMS position error, mm. The
    public left- and right-arm mocap runs of TALOS (FIGAROH's examples,
    ``examples/talos/data/calibration/mocap``) are fitted as one tree by ``bench_talos_tree.py``.

One BLAS thread (``KINCAL_BENCH_BLAS_THREADS`` overrides). Run from the repository root::

    python benchmarks/bench_tree.py                                  # the fixture twin, 10 seeds
    python benchmarks/bench_tree.py --urdf PATH/talos_full_v2.urdf \\
        --frames gripper_left_base_link gripper_right_base_link --poses 61 --sigma 0.3 \\
        --left-data PATH/talos_left_arm_02_10_contact.csv

Results are printed and written to ``benchmarks/results/tree.json``.
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = os.environ.get("KINCAL_BENCH_BLAS_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

try:
    import kincal  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from kincal.calibration.observe import calibrate_observations  # noqa: E402
from kincal.calibration.tree import calibrate_tree  # noqa: E402
from kincal.io.urdf import tree_robots  # noqa: E402
from kincal.measurements import Measurements  # noqa: E402
from kincal.sim.tree import tracker_block, tree_trial  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "reference" / "two_arm_torso.urdf"


def twin(urdf, frames, seeds, poses, val, sigma) -> dict:
    robots = tree_robots(urdf, frames)
    runs = []
    for s in seeds:
        t0 = time.perf_counter()
        out = tree_trial(robots, frames, n_cal=poses, n_val=val, seed=s, sigma_mm=sigma)
        out["seconds"] = time.perf_counter() - t0
        runs.append({k: v for k, v in out.items() if k not in ("tree_result", "alone_results")})
    print(f"\n### twin: {Path(urdf).name}, frames {', '.join(frames)}, {poses} poses per frame, σ {sigma} mm, "
          f"{val} held-out poses per frame, seeds {seeds[0]}–{seeds[-1]}\n")
    print("| seed | rank / complete | " + " | ".join(f"{f}: nominal / alone / tree (mm)" for f in frames)
          + " | s |")
    print("|---|---|" + "---|" * len(frames) + "---|")
    for s, r in zip(seeds, runs):
        cells = [f"{r['nominal'][f]:.3f} / {r['alone'][f]:.4f} / {r['tree'][f]:.4f}" for f in frames]
        print(f"| {s} | {r['rank']} / {r['complete_count']} | " + " | ".join(cells) + f" | {r['seconds']:.1f} |")
    ratio = {f: [r["tree"][f] / r["alone"][f] for r in runs] for f in frames}
    print("\n| frame | mean alone (mm) | mean tree (mm) | tree / alone: mean | worst |")
    print("|---|---|---|---|---|")
    for f in frames:
        print(f"| {f} | {np.mean([r['alone'][f] for r in runs]):.4f} | {np.mean([r['tree'][f] for r in runs]):.4f} | "
              f"{np.mean(ratio[f]):.3f} | {max(ratio[f]):.3f} |")
    names = [n for n, v in runs[0]["shared"].items() if v is not None]
    print("\nthe shared coordinates identified (the base frame, and the torso less what the base frame holds): σ in "
          "the tree fit and in each arm's own fit, mean over seeds\n")
    print("| coordinate | unit | σ tree | " + " | ".join(f"σ {f} alone" for f in frames) + " | σ tree / best alone |")
    print("|---|---|---|" + "---|" * len(frames) + "---|")
    summary = {"frames": list(frames), "ratio": ratio, "torso": {}}
    for n in names:
        unit = "mrad" if n.partition(".")[2].startswith("r") else "mm"
        k = 1e3 if unit == "mrad" else 1.0
        st = np.mean([r["shared"][n] for r in runs]) * k
        sa = [np.mean([r["alone_shared"][f][n] for r in runs]) * k for f in frames]
        print(f"| {n} | {unit} | {st:.3g} | " + " | ".join(f"{x:.3g}" for x in sa) + f" | {st / min(sa):.2f} |")
        summary["torso"][n] = {"unit": unit, "sigma_tree": st, "sigma_alone": dict(zip(frames, sa))}
    joints = runs[0]["shared_joints"]
    print("\nthe shared joints' axis lines against the truth (world frame, at zero), mean over seeds: direction "
          "error (mrad) / distance of the true joint point from the identified line (mm)\n")
    print("| joint | tree | " + " | ".join(f"{f} alone" for f in frames) + " |")
    print("|---|---|" + "---|" * len(frames))
    summary["line_error"] = {}
    for k, j in enumerate(joints):
        cells = []
        for label in ("tree", *frames):
            ang = np.mean([r["line_error"][label][k][0] for r in runs])
            off = np.mean([r["line_error"][label][k][1] for r in runs])
            cells.append(f"{ang:.3f} / {off:.3f}")
            summary["line_error"].setdefault(j, {})[label] = (ang, off)
        print(f"| {j} | " + " | ".join(cells) + " |")
    return {"runs": runs, "summary": summary}


def real(urdf, frame, data, folds, seed=0) -> dict:
    import pandas as pd

    (robot,) = tree_robots(urdf, [frame])
    df = pd.read_csv(data)
    q = df[list(robot.joint_names)].to_numpy(float)
    p = df[["x1", "y1", "z1"]].to_numpy(float) * 1000.0
    idx = np.random.default_rng(seed).permutation(len(q))
    errs = {"rig only": [], "chain": [], "tree (one frame)": []}
    for k in range(folds):
        test = idx[k::folds]
        train = np.setdiff1d(idx, test)
        m = Measurements(q=q[train], position=p[train], sigma_p=np.ones(len(train)))
        chain = calibrate_observations(robot, [tracker_block(m)], method="poe")
        tree = calibrate_tree([robot], [frame], [tracker_block(m)], [frame]).tree.chain(0)
        for name, model in (("rig only", chain.before), ("chain", chain.model), ("tree (one frame)", tree)):
            d = model.fk(q[test])[:, :3, 3] - p[test]
            errs[name].append(np.sum(d * d, axis=1))
    out = {n: float(np.sqrt(np.mean(np.concatenate(v)))) for n, v in errs.items() if v}
    print(f"\n### real: {Path(data).name} ({len(q)} poses), {folds}-fold cross-validation, held-out RMS position "
          "error (mm)\n")
    print("| fit | held-out RMS (mm) |\n|---|---|")
    for n, v in out.items():
        print(f"| {n} | {v:.3f} |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--urdf", default=str(FIXTURE))
    ap.add_argument("--frames", nargs=2, default=["hand_left_link", "hand_right_link"])
    ap.add_argument("--seeds", nargs="+", type=int, default=list(range(1, 11)))
    ap.add_argument("--poses", type=int, default=40)
    ap.add_argument("--val", type=int, default=200)
    ap.add_argument("--sigma", type=float, default=0.05)
    ap.add_argument("--left-data", default=None)
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "tree.json"))
    a = ap.parse_args(argv)
    result = {"urdf": Path(a.urdf).name, "twin": twin(a.urdf, a.frames, a.seeds, a.poses, a.val, a.sigma)}
    if a.left_data:
        result["real"] = real(a.urdf, a.frames[0], a.left_data, a.folds)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(f"\nwrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
