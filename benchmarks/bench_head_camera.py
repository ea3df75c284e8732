"""TIAGo's head camera seeing a chessboard in its hand, calibrated as a kinematic tree (issue 19).

The data are FIGAROH's public examples (``github.com/thanhndv212/figaroh-examples``), not
redistributed here: export into one folder, from ``examples/tiago/data/calibration/head_camera/``,
the pairs ``camera_<session>_joints.csv`` (posture, torso_lift_joint, arm_1..7_joint,
head_1/2_joint: m, rad; the torso is *assumed* 0.30 m in every session) and
``camera_<session>_chessboard_in_camera.csv`` (posture, x, y, z in m and phix, phiy, phiz: the
roll-pitch-yaw of the board in the camera's optical frame, ``R = Rz(phiz) Ry(phiy) Rx(phix)``, as
PAL's eye-hand calibration tool writes it), and ``examples/tiago/urdf/tiago_48_hey5.urdf``.

Each session is converted (:func:`convert`, also ``--write DIR``) to a kincal relative-pose file:
``q_<joint>`` by URDF name (torso in mm, revolute joints in degrees), ``x, y, z`` (mm),
``qw, qx, qy, qz``, ``sigma_p`` (mm), ``sigma_r`` (rad) — what

    kincal calibrate camera_TRAIN.csv --robot tiago_48_hey5.urdf \\
        --frame-of camera_TRAIN.csv=arm_7_link --sensor-frame camera_TRAIN.csv=xtion_optical_frame \\
        --validate camera_VAL.csv --frame-of camera_VAL.csv=arm_7_link \\
        --sensor-frame camera_VAL.csv=xtion_optical_frame -o head.json

takes. The benchmark reads the files as that command does (:func:`kincal.io.read_tree_data`), fits
the tree on the training session (:func:`kincal.calibration.calibrate_tree`: the camera on
``head_2_link``'s ``xtion_optical_frame``, the board on ``arm_7_link``, every axis line of the
chain between them, both mounts), and scores it on the held-out sessions two ways:

* *direct*: the calibrated tree, mounts as fitted on training;
* *re-registered* (FIGAROH's metric): leave-one-posture-out on the held-out session, the camera
  and board mounts refitted (12 coordinates) on its other postures and the left-out one predicted —
  the board is re-grasped between sessions.

Both against the nominal URDF with its mounts fitted the same way (FIGAROH's "B0"). Errors are
the RMS over postures of the position error's norm (mm) and of the rotation error's angle (mrad).
Splits: FIGAROH's note (protocol v2) trains on 2023-11-27-center and validates on
2023-11-23-distortion_original; 2023-11-27-topleft and 2023-11-07-camera are diagnostic.

    python benchmarks/bench_head_camera.py /path/to/folder [--write DIR]

Results are written to ``benchmarks/results/head_camera.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from kincal.calibration import calibrate_tree  # noqa: E402
from kincal.calibration.stack import fit_stack, predicted_frames  # noqa: E402
from kincal.instruments import RelativePoses  # noqa: E402
from kincal.io import read_tree_data  # noqa: E402
from kincal.kinematics.transforms import log_so3, matrix_to_quat, rpy_to_matrix  # noqa: E402

CAMERA, BOARD = "xtion_optical_frame", "arm_7_link"
URDF = "tiago_48_hey5.urdf"
TRAIN, VALIDATION = "2023-11-27-center", "2023-11-23-distortion_original"
DIAGNOSTIC = ("2023-11-27-topleft", "2023-11-07-camera", "2023-10-24-test1")
JOINTS = ("torso_lift_joint", "arm_1_joint", "arm_2_joint", "arm_3_joint", "arm_4_joint", "arm_5_joint",
          "arm_6_joint", "arm_7_joint", "head_1_joint", "head_2_joint")
#: FIGAROH's note, section 12 (LOO re-registered, validation 2023-11-23-distortion_original): mm, mrad.
FIGAROH = {"B0 (nominal)": (29.19, 97.6), "B1 (PAL offsets)": (24.69, 85.6),
           "trained (arm_1..6 offsets)": (20.13, 63.7)}


def _csv(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().split("\n")
    head = lines[0].strip().split(",")
    rows = [ln.split(",") for ln in lines[1:] if ln.strip()]
    return head, rows


def convert(folder: Path, session: str, sigma_mm: float, sigma_rad: float) -> str:
    """FIGAROH's two files of ``session`` as one kincal relative-pose CSV (text)."""
    jh, jrows = _csv(folder / f"camera_{session}_joints.csv")
    ph, prows = _csv(folder / f"camera_{session}_chessboard_in_camera.csv")
    poses = {r[ph.index("posture")]: r for r in prows}
    out = ["posture," + ",".join(f"q_{j}" for j in JOINTS) + ",x,y,z,qw,qx,qy,qz,sigma_p,sigma_r"]
    for r in jrows:
        k = r[jh.index("posture")]
        if k not in poses:
            continue
        q = [float(r[jh.index(j)]) for j in JOINTS]
        q = [1000.0 * v if j == "torso_lift_joint" else float(np.degrees(v)) for j, v in zip(JOINTS, q)]
        p = poses[k]
        xyz = [1000.0 * float(p[ph.index(c)]) for c in ("x", "y", "z")]
        quat = matrix_to_quat(rpy_to_matrix(np.array([float(p[ph.index(c)]) for c in ("phix", "phiy", "phiz")])))
        out.append(",".join([k, *(f"{v:.6f}" for v in q), *(f"{v:.4f}" for v in xyz), *(f"{v:.9f}" for v in quat),
                             f"{sigma_mm:g}", f"{sigma_rad:g}"]))
    return "\n".join(out) + "\n"


def _subset(b: RelativePoses, idx) -> RelativePoses:
    return RelativePoses(b.q[idx], b.position_mm[idx], b.rotation[idx], b.sigma_mm[idx], b.sigma_rad[idx])


def _errors(tree, b: RelativePoses) -> tuple[np.ndarray, np.ndarray]:
    """Per-posture position error norm (mm) and rotation angle (rad) of ``tree`` on ``b``."""
    P = b.relative(predicted_frames(tree, b))
    dp = np.linalg.norm(b.position_mm - P[:, :3, 3], axis=1)
    dr = np.linalg.norm(log_so3(b.rotation @ np.swapaxes(P[:, :3, :3], 1, 2)), axis=1)
    return dp, dr


def _mounts(tree) -> list[str]:
    return [n for n in tree.error_names if n.startswith("tool.")]


def reregistered(tree, b: RelativePoses) -> tuple[float, float]:
    """Leave-one-posture-out RMS (mm, mrad): the two mounts refitted on the other postures."""
    dps, drs = [], []
    for i in range(b.n):
        rest = _subset(b, [j for j in range(b.n) if j != i])
        fitted = fit_stack(tree, [rest], free=_mounts(tree), max_iter=50).model
        dp, dr = _errors(fitted, _subset(b, [i]))
        dps.append(dp[0])
        drs.append(dr[0])
    return float(np.sqrt(np.mean(np.square(dps)))), 1e3 * float(np.sqrt(np.mean(np.square(drs))))


def direct(tree, b: RelativePoses) -> tuple[float, float]:
    dp, dr = _errors(tree, b)
    return float(np.sqrt(np.mean(dp**2))), 1e3 * float(np.sqrt(np.mean(dr**2)))


def joint_sigma(res) -> dict[str, tuple[float, float]]:
    """URDF joint → the largest σ of its axis-line coordinates (mrad, mm) in the fit; held ones left out."""
    tree = res.tree
    out: dict[str, list[float]] = {}
    for r in res.table():
        head, _, frame = r["name"].partition("@")
        k = head.partition(".")[0]
        if r["std"] is None or not (k.startswith("S") and k[1:].isdigit()):
            continue
        joint = tree.joints[tree.frame_index(frame or tree.frames[0])][int(k[1:]) - 1]
        v = out.setdefault(joint, [0.0, 0.0])
        i = 0 if r["unit"] == "rad" else 1
        v[i] = max(v[i], r["std"] * (1e3 if i == 0 else 1.0))
    return {j: (v[0], v[1]) for j, v in out.items()}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--write", type=Path, default=None, help="also keep the converted kincal files here")
    ap.add_argument("--sigma-mm", type=float, default=2.0, help="σ of a position coordinate (FIGAROH's level)")
    ap.add_argument("--sigma-mrad", type=float, default=4.8, help="σ of a rotation coordinate (FIGAROH's tilt)")
    ap.add_argument("--train", default=TRAIN, help=f"the training session (default {TRAIN}; protocol v1: "
                                                   "2023-10-24-test1)")
    args = ap.parse_args(argv)
    urdf = str(args.folder / URDF)
    train = args.train
    sessions = [train, *(s for s in (VALIDATION, *DIAGNOSTIC, TRAIN) if s != train
                         and (args.folder / f"camera_{s}_joints.csv").exists())]
    with tempfile.TemporaryDirectory() as tmp:
        where = args.write or Path(tmp)
        where.mkdir(parents=True, exist_ok=True)
        files = {}
        for s in sessions:
            files[s] = str(where / f"camera_{s}.csv")
            Path(files[s]).write_text(convert(args.folder, s, args.sigma_mm, 1e-3 * args.sigma_mrad))
        frame_of = {f: BOARD for f in files.values()}
        sensor_of = {f: CAMERA for f in files.values()}
        data = read_tree_data(urdf, [files[train]], frame_of, angle_unit="deg", sensor_of=sensor_of)
        held = read_tree_data(urdf, [files[s] for s in sessions[1:]], frame_of, angle_unit="deg",
                              frames=data.frames, sensor_of=sensor_of)
    res = calibrate_tree(data.robots, data.frames, data.blocks, data.block_frames, sources=[files[train]])
    an = res.analysis
    out = {"frames": list(data.frames), "train": train, "postures": int(data.blocks[0].n),
           "unknowns": len(res.tree.error_names), "rank": res.model_rank, "complete_count": res.complete_count,
           "tree_complete_count": res.tree.complete_count(), "gauges": list(an.gauges),
           "redundant": list(an.redundant), "sigma0": float(res.fit.sigma0),
           "train_rms": {k: direct(m, data.blocks[0]) for k, m in (("nominal", res.before), ("calibrated", res.tree))},
           "sessions": {}}
    table = {r["name"]: r for r in res.table()}
    stds = [(n, r["std"], r["unit"]) for n, r in table.items() if r["std"] is not None]
    out["largest_sigma"] = sorted(stds, key=lambda t: -(t[1] * (1e3 if t[2] == "rad" else 1.0)))[:6]
    print(f"tree {' + '.join(data.frames)}: {out['unknowns']} coordinates, rank {res.model_rank} of "
          f"{res.complete_count} (the chain camera → hand); σ0 {res.fit.sigma0:.2f} at σ = {args.sigma_mm} mm / "
          f"{args.sigma_mrad} mrad; gauges {', '.join(an.gauges)}")
    print(f"training {train} ({data.blocks[0].n} postures): RMS nominal {out['train_rms']['nominal'][0]:.2f} mm / "
          f"{out['train_rms']['nominal'][1]:.1f} mrad → calibrated {out['train_rms']['calibrated'][0]:.2f} mm / "
          f"{out['train_rms']['calibrated'][1]:.1f} mrad")
    out["joint_sigma"] = joint_sigma(res)
    print("largest σ of each joint's axis line: " + ", ".join(f"{j} {v[0]:.2g} mrad / {v[1]:.2g} mm"
                                                             for j, v in out["joint_sigma"].items()))
    print("largest σ: " + ", ".join(f"{n} {s * (1e3 if u == 'rad' else 1):.3g} {'mrad' if u == 'rad' else u}"
                                    for n, s, u in out["largest_sigma"]))
    print(f"\n{'session':34s} {'n':>3s}  {'direct: nominal → calibrated':>32s}  {'re-registered (LOO)':>32s}")
    for s, b in zip(sessions[1:], held.blocks):
        row = {"postures": int(b.n), "direct": {k: direct(m, b) for k, m in (("nominal", res.before),
                                                                             ("calibrated", res.tree))},
               "reregistered": {k: reregistered(m, b) for k, m in (("nominal", res.before),
                                                                   ("calibrated", res.tree))}}
        out["sessions"][s] = row
        d, r = row["direct"], row["reregistered"]
        tag = " (validation)" if s == VALIDATION and train == TRAIN else ""
        print(f"{s + tag:34s} {b.n:3d}  "
              f"{d['nominal'][0]:6.2f} mm {d['nominal'][1]:5.1f} mrad → {d['calibrated'][0]:6.2f} mm "
              f"{d['calibrated'][1]:5.1f} mrad  {r['nominal'][0]:6.2f} mm {r['nominal'][1]:5.1f} mrad → "
              f"{r['calibrated'][0]:6.2f} mm {r['calibrated'][1]:5.1f} mrad")
    print("\nFIGAROH's note (validation, LOO re-registered): "
          + "; ".join(f"{k} {v[0]} mm / {v[1]} mrad" for k, v in FIGAROH.items()))
    out["figaroh"] = FIGAROH
    dest = ROOT / "benchmarks" / "results" / ("head_camera.json" if train == TRAIN else f"head_camera.{train}.json")
    dest.parent.mkdir(exist_ok=True)
    dest.write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    main()
