"""Each ``calibrate --level`` on three public real data sets, on their authors' splits (issue 20).

The data are FIGAROH's examples (``github.com/thanhndv212/figaroh-examples``), not redistributed
here: export the files named below into one folder and give its path. Each run converts the
authors' CSV (metres, radians, joints by URDF name) to a kincal measurement file (mm, degrees,
``q_<joint>`` columns; a prismatic joint in mm) and runs the real CLI, ``python -m kincal
calibrate --robot URDF#BASE:TIP --level LEVEL --accept-bad-fit``, one process per fit.

===========  =====================================================  ==============================
set          files in the folder                                    split (the authors')
===========  =====================================================  ==============================
``tiago``    ``tiago.urdf`` (``examples/tiago/urdf``);              training 2021-11-30 (37
             ``qualisys_2021-11-30_static_postures.csv``,           postures), validation
             ``qualisys_2021-11-26_static_postures.csv``            2021-11-26 (62): their
             (``examples/tiago/data/calibration/mocap``)            ``protocol.yaml`` v1
                                                                    (``tiago-mocap-heldout``).
                                                                    Marker BL (x1, y1, z1) in
                                                                    the base body, torso lift +
                                                                    7R arm to ``arm_7_link``.
``talos``    ``talos_full_v2.urdf``                                 5-fold by pose, seed 0 (the
             (``models/talos_description/robots``);                 authors' k-fold plan of their
             ``talos_left_arm_02_10_contact.csv``                   TALOS study: k 5, seed 0; the
             (``examples/talos/data``)                              fold assignment here is our own
                                                                    seeded shuffle). Positions,
                                                                    torso + left arm to
                                                                    ``gripper_left_base_link``.
``ur10``     ``ur10_robot.urdf`` (``examples/ur10/urdf``);          5-fold by pose, seed 0 (their
             ``calibration.csv`` (``examples/ur10/data``)           ``hand_eye_protocol.yaml`` v1;
                                                                    fold assignment our own).
                                                                    6D camera poses (rpy,
                                                                    R = Rz·Ry·Rx) to
                                                                    ``wrist_3_link``; scored on
                                                                    position.
===========  =====================================================  ==============================

Reported per set and level: the held-out position error over the validation postures (pooled
over the folds for k-fold sets), RMS and mean of the per-pose norm (mm), the maximum, and for
``auto`` what it chose; for the session split also the RMS by the authors' posture groups
(``repeated``, ``new`` inside the training ranges, ``out of range``). The authors' reference
numbers (their norm RMSE) are printed beside.

    python benchmarks/bench_real.py /path/to/folder              # all sets, all levels (~2 min)
    python benchmarks/bench_real.py /path/to/folder --sets tiago --levels geometric auto
    python benchmarks/bench_real.py /path/to/folder --levels auto --ard unit   # auto with an ARD candidate

Results are written to ``benchmarks/results/real.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LEVELS = ("registration", "joint-offsets", "geometric", "auto")

#: What the issue asks of the default calibration (norm RMSE on the validation postures, mm).
TARGET = {"tiago": 3.07, "talos": 1.45, "ur10": 4.16}

SETS = {
    "tiago": {
        "urdf": "tiago.urdf", "chain": "base_footprint:arm_7_link",
        "train": "qualisys_2021-11-30_static_postures.csv", "val": "qualisys_2021-11-26_static_postures.csv",
        "joints": ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 8)],
        "prismatic": {"torso_lift_joint"}, "pose": False,
        "authors": "registration 4.87, joint_offset 4.23, full_params 3.07 (31 parameters; their protocol v1 "
                   "table, 3.68 before figaroh-plus#110)",
    },
    "talos": {
        "urdf": "talos_full_v2.urdf", "chain": "base_link:gripper_left_base_link",
        "data": "talos_left_arm_02_10_contact.csv", "k": 5, "seed": 0,
        "joints": ["torso_1_joint", "torso_2_joint"] + [f"arm_left_{i}_joint" for i in range(1, 8)],
        "prismatic": set(), "pose": False, "authors": "5.39 (issue 20)",
    },
    "ur10": {
        "urdf": "ur10_robot.urdf", "chain": "base_link:wrist_3_link",
        "data": "calibration.csv", "k": 5, "seed": 0,
        "joints": ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
                   "wrist_3_joint"],
        "prismatic": set(), "pose": True,
        "authors": "registration 4.125, joint_offset 4.090, full structural 4.152, best 3.953 (their k-fold table)",
    },
}


def _rpy_to_quat(rpy: np.ndarray) -> np.ndarray:
    """Scalar-first unit quaternions of R = Rz(yaw)·Ry(pitch)·Rx(roll), one row per pose."""
    r, p, y = (rpy[:, i] / 2 for i in range(3))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    q = np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                  cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=1)
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def convert(df, spec) -> "object":
    """The authors' rows as a kincal measurement table (mm, degrees, ``q_<joint>`` columns)."""
    import pandas as pd

    out = pd.DataFrame({"x": df["x1"] * 1e3, "y": df["y1"] * 1e3, "z": df["z1"] * 1e3})
    if spec["pose"]:
        quat = _rpy_to_quat(df[["phix1", "phiy1", "phiz1"]].to_numpy(float))
        for i, c in enumerate(("qw", "qx", "qy", "qz")):
            out[c] = quat[:, i]
    for j in spec["joints"]:
        v = df[j].to_numpy(float)
        out[f"q_{j}"] = v * 1e3 if j in spec["prismatic"] else np.degrees(v)
    return out


def run_level(robot: str, train_csv: Path, val_csv: Path, level: str, work: Path, ard=()) -> dict:
    """One ``kincal calibrate`` process; the per-pose validation errors and what auto chose. ``ard``:
    groupings of ARD candidates added to ``--level auto`` (``calibration.auto.ARD_GROUPINGS``, set in
    the process before the CLI runs)."""
    out, res = work / f"{level}.json", work / f"{level}_res.csv"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    kincal = ["-m", "kincal"] if not ard else [
        "-c", f"import sys, kincal.calibration.auto as a; a.ARD_GROUPINGS = {tuple(ard)!r}; "
              "from kincal.cli import main; sys.argv[0] = 'kincal'; main()"]
    cmd = [sys.executable, *kincal, "calibrate", str(train_csv), "--robot", robot, "--level", level,
           "--validate", str(val_csv), "-o", str(out), "--residuals", str(res), "--accept-bad-fit"]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {p.returncode}\n{p.stderr[-2000:]}")
    import pandas as pd

    r = pd.read_csv(res)
    val = r[r["set"] != "calibration"]["dp_after_mm"].to_numpy(float)
    cal = json.loads(out.read_text())
    sel = cal.get("model_selection") or {}
    return {"val": val, "chosen": sel.get("chosen"), "kept": len(sel.get("kept", [])) or None,
            "n_par": len(cal.get("analysis", {}).get("kept", []) or []) or None}


def posture_groups(train, val, joints, tol: float = 0.01, margin: float = 0.05) -> np.ndarray:
    """The authors' posture groups of each validation row against the training rows (their units):
    ``repeated`` (every joint within ``tol`` of one training posture), ``out of range`` (a joint
    beyond the training range by more than ``margin``), else ``new``."""
    a, b = train[joints].to_numpy(float), val[joints].to_numpy(float)
    rep = (np.abs(b[:, None, :] - a[None]) <= tol).all(-1).any(1)
    out = ((b < a.min(0) - margin) | (b > a.max(0) + margin)).any(1)
    return np.where(rep, "repeated", np.where(out, "out of range", "new"))


def run_set(name: str, folder: Path, levels, ard=()) -> dict:
    import pandas as pd

    spec = SETS[name]
    robot = f"{folder / spec['urdf']}#{spec['chain']}"
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        groups = None
        if "val" in spec:
            raw_tr, raw_va = pd.read_csv(folder / spec["train"]), pd.read_csv(folder / spec["val"])
            splits = [(convert(raw_tr, spec), convert(raw_va, spec))]
            groups = posture_groups(raw_tr, raw_va, spec["joints"])
        else:
            data = convert(pd.read_csv(folder / spec["data"]), spec)
            order = np.random.default_rng(spec["seed"]).permutation(len(data))
            splits = [(data.iloc[np.setdiff1d(order, f)], data.iloc[np.sort(f)])
                      for f in np.array_split(order, spec["k"])]
        for lv in levels:
            errs, chosen = [], []
            for i, (tr, te) in enumerate(splits):
                work = tmp / f"{lv}_{i}"
                work.mkdir()
                tr.to_csv(work / "train.csv", index=False)
                te.to_csv(work / "val.csv", index=False)
                r = run_level(robot, work / "train.csv", work / "val.csv", lv, work, ard)
                errs.append(r["val"])
                if r["chosen"]:
                    chosen.append(r["chosen"] + (f" ({r['kept']} kept)" if r["kept"] else ""))
            e = np.concatenate(errs)
            rows[lv] = {"rms": float(np.sqrt(np.mean(e * e))), "mean": float(e.mean()), "max": float(e.max()),
                        "n": int(e.size), "chosen": chosen}
            if groups is not None:
                rows[lv]["groups"] = {g: {"n": int(np.sum(groups == g)),
                                          "rms": float(np.sqrt(np.mean(e[groups == g] ** 2)))}
                                      for g in ("repeated", "new", "out of range") if np.any(groups == g)}
    return {"split": "sessions" if "val" in spec else f"{spec['k']}-fold seed {spec['seed']}",
            "authors": spec["authors"], "target": TARGET[name], "levels": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="folder holding the exported FIGAROH files (module docstring)")
    ap.add_argument("--sets", nargs="+", default=list(SETS), choices=list(SETS))
    ap.add_argument("--levels", nargs="+", default=list(LEVELS), choices=list(LEVELS))
    ap.add_argument("--ard", nargs="+", default=[], choices=["coordinate", "vector", "unit"],
                    help="add these ARD candidates (calibration/ard.py) to --level auto")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "real.json")
    a = ap.parse_args(argv)
    result = {}
    for name in a.sets:
        result[name] = r = run_set(name, a.folder, a.levels, a.ard)
        print(f"\n### {name}: {r['split']}; the authors: {r['authors']}; target {r['target']} mm\n")
        print("| level | validation RMS (mm) | mean (mm) | max (mm) | poses | auto chose |")
        print("|---|---|---|---|---|---|")
        for lv, v in r["levels"].items():
            print(f"| {lv} | {v['rms']:.3f} | {v['mean']:.3f} | {v['max']:.2f} | {v['n']} | "
                  f"{'; '.join(v['chosen']) or '–'} |")
        if any("groups" in v for v in r["levels"].values()):
            print("\nvalidation RMS (mm) by the authors' posture groups (poses):\n")
            gs = next(iter(r["levels"].values()))["groups"]
            print("| level | " + " | ".join(f"{g} ({v['n']})" for g, v in gs.items()) + " |")
            print("|---|" + "---|" * len(gs))
            for lv, v in r["levels"].items():
                print(f"| {lv} | " + " | ".join(f"{v['groups'][g]['rms']:.3f}" for g in gs) + " |")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
