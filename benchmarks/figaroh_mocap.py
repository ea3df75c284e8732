"""A FIGAROH motion-capture posture file as a kincal measurement CSV.

FIGAROH's mocap files (e.g. the TALOS Qualisys sessions of ``thanhndv212/figaroh-examples``,
``examples/talos/data/calibration/mocap``) hold one row per static posture: the robot's joint
angles, one column per URDF joint (``<joint>_joint``, radians), and the pose of each tracked rigid
body in the motion-capture world, seven columns per body — ``<body>_x, _y, _z`` (metres) and
``<body>_qx, _qy, _qz, _qw`` (a unit quaternion, scalar last) — with bookkeeping columns
(``plateau``, ``t_start_robot``, ``n_<body>``, ``<body>_std_mm``).

The mocap world of those files is not the robot's: the reference body (TALOS: ``waist``, taped
on ``base_link``) moves with the robot. The measurement is therefore the target body (``endeffector``,
on the arm's last link) in the reference body's frame, ``inverse(reference) * target``:

    p = R_refᵀ (p_target − p_ref)            (mm in the output)
    R = R_refᵀ R_target                      (with --pose)

Written columns: ``q_<joint>`` (degrees, kincal's default ``--angle-unit deg``; a joint column
is any column ending in ``_joint``), ``x, y, z`` (mm, the target in the reference body's frame),
with ``--pose`` also ``qw, qx, qy, qz`` (scalar first, ``qw >= 0``), with ``--sigma-p MM`` a
``sigma_p`` column (each position's σ), with ``--frame LINK`` a ``frame`` column (the link the
rows observe, for a kinematic tree's files). Rows keep the input's order (the ``plateau`` numbers
are not written: kincal refuses columns it does not know).

    python benchmarks/figaroh_mocap.py qualisys_..._right_static_postures.csv right.csv \\
        [--reference waist] [--target endeffector] [--pose] [--sigma-p 1] [--frame arm_right_7_link] \\
        [--drop-flipped talos_full_v2.urdf#base_link:arm_right_7_link]

Flipped rows. The TALOS files' end-effector body is sometimes reported with its axes permuted (a
marker relabelling; FIGAROH's ``protocol.yaml``: 14 of 39 rows of the 14:18 run, 1 of 23 of the
14:39 run). The body's origin moves with its axes, so such a row's *position* is wrong as well
(by tens of mm on TALOS: a rig-only fit of the 14:18 run leaves 51.6 mm with them, 3.85 mm
without). ``--drop-flipped ROBOT`` finds them fit-free, as the authors do (:func:`flipped_rows`:
the body's rotation relative to the nominal last link of ``ROBOT``'s chain more than
:data:`FLIP_DEG` from the run's medoid) and leaves them out, naming them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

try:
    import kincal  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

__all__ = ["FLIP_DEG", "body_columns", "joint_columns", "quat_xyzw_to_matrix", "relative_measurements", "convert_file",
           "flipped_rows"]

_POSE_SUFFIXES = ("x", "y", "z", "qx", "qy", "qz", "qw")
#: A row whose body rotation is this far (deg) from the run's medoid is a relabelled (flipped) body.
FLIP_DEG = 45.0


def body_columns(columns, body: str) -> list[str]:
    """The seven pose columns of ``body`` (``<body>_x … <body>_qw``); ValueError naming the missing ones."""
    want = [f"{body}_{s}" for s in _POSE_SUFFIXES]
    missing = [c for c in want if c not in set(columns)]
    if missing:
        bodies = sorted({c[: -len("_qw")] for c in columns if str(c).endswith("_qw")})
        raise ValueError(f"no body {body!r}: columns {', '.join(missing)} missing (bodies in the file: "
                         f"{', '.join(bodies) or 'none'})")
    return want


def joint_columns(columns) -> list[str]:
    """The joint columns (names ending in ``_joint``), in file order."""
    return [c for c in columns if str(c).endswith("_joint")]


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of quaternions (N, 4) given scalar last ``(x, y, z, w)``, normalised."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], axis=1)


def relative_measurements(df, reference: str = "waist", target: str = "endeffector"):
    """``(p_mm (N, 3), R (N, 3, 3))``: the target body in the reference body's frame, row by row."""
    ref, tgt = body_columns(df.columns, reference), body_columns(df.columns, target)
    pr, pt = df[ref[:3]].to_numpy(float), df[tgt[:3]].to_numpy(float)
    Rr, Rt = quat_xyzw_to_matrix(df[ref[3:]].to_numpy(float)), quat_xyzw_to_matrix(df[tgt[3:]].to_numpy(float))
    p = np.einsum("nji,nj->ni", Rr, pt - pr) * 1000.0
    return p, np.einsum("nji,njk->nik", Rr, Rt)


def convert_file(src, dst, reference: str = "waist", target: str = "endeffector", pose: bool = False,
                 frame: str | None = None, drop_flipped: str | None = None, sigma_p: float | None = None):
    """Write the kincal measurement CSV ``dst`` of the FIGAROH mocap file ``src``; returns its DataFrame
    (with ``attrs["flipped"]``: the input rows left out by ``drop_flipped``, a robot ``FILE.urdf#BASE:TIP``).
    ``sigma_p``: a ``sigma_p`` column of that σ (mm) on every row."""
    import pandas as pd

    df = pd.read_csv(src)
    joints = joint_columns(df.columns)
    if not joints:
        raise ValueError(f"{src}: no joint columns (names ending in _joint)")
    p, R = relative_measurements(df, reference, target)
    flipped = []
    if drop_flipped:
        from kincal.io.urdf import robot_from_urdf

        robot = robot_from_urdf(*drop_flipped.split("#", 1))
        missing = [j for j in robot.joint_names if j not in joints]
        if missing:
            raise ValueError(f"{src}: no column for the joints {', '.join(missing)} of {drop_flipped}")
        bad = flipped_rows(robot.model, df[list(robot.joint_names)].to_numpy(float), R)  # the file: radians
        flipped = np.flatnonzero(bad).tolist()
        df, p, R = df[~bad].reset_index(drop=True), p[~bad], R[~bad]
    out = pd.DataFrame({f"q_{j}": np.degrees(df[j].to_numpy(float)) for j in joints})
    out["x"], out["y"], out["z"] = p[:, 0], p[:, 1], p[:, 2]
    if pose:
        from kincal.kinematics.transforms import matrix_to_quat

        q = matrix_to_quat(R)
        q = q * np.where(q[:, :1] < 0, -1.0, 1.0)
        for i, c in enumerate(("qw", "qx", "qy", "qz")):
            out[c] = q[:, i]
    if sigma_p is not None:
        out["sigma_p"] = float(sigma_p)
    if frame:
        out.insert(0, "frame", frame)
    out.to_csv(dst, index=False, float_format="%.10g")
    out.attrs["flipped"] = flipped
    return out


def _angles(R: np.ndarray, R0: np.ndarray) -> np.ndarray:
    """Rotation angles (deg) between each of ``R`` (N, 3, 3) and ``R0`` (3, 3)."""
    c = (np.einsum("nji,jk->nik", R, R0).trace(axis1=1, axis2=2) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def flipped_rows(model, q: np.ndarray, R_meas: np.ndarray, limit_deg: float = FLIP_DEG) -> np.ndarray:
    """Rows whose measured body orientation is relabelled (bool (N,)), fit-free: the body's rotation
    relative to the nominal last link, ``R_fk(q)ᵀ R_meas`` (the waist rotation taken as identity), more
    than ``limit_deg`` from the run's medoid (the row within ``limit_deg`` of the most others)."""
    rel = np.einsum("nji,njk->nik", model.fk(q)[:, :3, :3], R_meas)
    A = np.stack([_angles(rel, r) for r in rel])
    medoid = int(np.argmax((A <= limit_deg).sum(axis=1)))
    return A[medoid] > limit_deg


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", type=Path, help="FIGAROH mocap CSV (body columns <body>_x … <body>_qw, joints <name>_joint)")
    ap.add_argument("dst", type=Path, help="kincal measurement CSV to write")
    ap.add_argument("--reference", default="waist", help="the body whose frame the measurement is in")
    ap.add_argument("--target", default="endeffector", help="the measured body")
    ap.add_argument("--pose", action="store_true", help="also write the orientation (qw, qx, qy, qz)")
    ap.add_argument("--frame", default=None, help="write a frame column naming this link (tree files)")
    ap.add_argument("--drop-flipped", default=None, metavar="ROBOT",
                    help="leave out the rows whose target body is relabelled, by ROBOT's nominal chain "
                         "(FILE.urdf#BASE:TIP)")
    ap.add_argument("--sigma-p", type=float, default=None, metavar="MM",
                    help="write a sigma_p column: each position's σ (mm; kincal's default without it is 0.02)")
    a = ap.parse_args(argv)
    try:
        out = convert_file(a.src, a.dst, a.reference, a.target, a.pose, a.frame, a.drop_flipped, a.sigma_p)
    except Exception as exc:  # one line, as kincal's own commands
        print(f"error: {exc}", file=sys.stderr)
        return 2
    flipped = out.attrs["flipped"]
    print(f"wrote {a.dst}: {len(out)} rows, {sum(c.startswith('q_') for c in out.columns)} joints"
          + (f"; left out {len(flipped)} flipped rows (input rows {', '.join(map(str, flipped))})" if flipped else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
