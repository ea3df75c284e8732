"""Generate ``axes_fk.npz``: FK reference poses of the three beyond-six-axes built-ins.

Independent of kincal (never imported here):

* ``franka-panda``: ``panda_arm.urdf`` (the joint origins of franka_description's Panda URDF,
  transcribed) evaluated by ``yourdfpy``: ``panda_link0_T_panda_link8`` (the flange).
* ``adept-cobra600``: the published standard-DH table (Corke's RTB ``mdl_cobra600`` / MathWorks'
  eCobra 600 table: d1 0.387, a1 0.325, a2 0.275, alpha2 pi, J3 prismatic) multiplied out
  here with plain numpy, ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` per link.
* ``staubli-tx60-track``: ``tx60_track.urdf`` evaluated by ``yourdfpy``: ``world_T_tool0``. Its
  TX60 is transcribed from the ROS-Industrial ``staubli_tx60_support`` URDF
  (``urdf/tx60_macro.xacro`` of github.com/ros-industrial/staubli_experimental: joint origins,
  axes, limits and the flange / tool0 frames), behind a prismatic track joint along x, 0–3 m.
  Nothing of kincal's TX60 file is used.

Joint values: 40 seeded draws uniform within each arm's published limits. Run from the
repository root: ``python tests/reference/make_axes_fixture.py``. Lengths stored in mm.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yourdfpy

SEED = 20261214
N = 40
HERE = Path(__file__).parent
OUT = HERE / "axes_fk.npz"


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _tr(x, y, z):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def panda(q):
    robot = yourdfpy.URDF.load(str(HERE / "panda_arm.urdf"), load_meshes=False, build_scene_graph=True)
    out = []
    for qi in q:
        robot.update_cfg({f"panda_joint{i + 1}": v for i, v in enumerate(qi)})
        T = robot.get_transform("panda_link8", "panda_link0").copy()
        T[:3, 3] *= 1000.0
        out.append(T)
    return np.array(out)


def cobra(q):
    """q: J1, J2 rad, J3 m, J4 rad."""
    out = []
    for q1, q2, q3, q4 in q:
        T = (_rz(q1) @ _tr(0, 0, 0.387) @ _tr(0.325, 0, 0) @ _rx(0.0)
             @ _rz(q2) @ _tr(0.275, 0, 0) @ _rx(np.pi)
             @ _tr(0, 0, q3)
             @ _rz(q4))
        T[:3, 3] *= 1000.0
        out.append(T)
    return np.array(out)


def tx60_track(q):
    """q: T1 mm, J1..J6 rad; world_T_tool0 of ``tx60_track.urdf`` in mm."""
    robot = yourdfpy.URDF.load(str(HERE / "tx60_track.urdf"), load_meshes=False, build_scene_graph=True)
    out = []
    for t1, *j in q:
        robot.update_cfg({"track": t1 / 1000.0} | {f"joint_{i + 1}": v for i, v in enumerate(j)})
        T = robot.get_transform("tool0", "world").copy()
        T[:3, 3] *= 1000.0
        out.append(T)
    return np.array(out)


LIMITS = {
    "franka-panda": np.array([[-2.8973, 2.8973], [-1.7628, 1.7628], [-2.8973, 2.8973], [-3.0718, -0.0698],
                              [-2.8973, 2.8973], [-0.0175, 3.7525], [-2.8973, 2.8973]]),
    "adept-cobra600": np.array([np.deg2rad([-105, 105]), np.deg2rad([-157.5, 157.5]), [0.0, 0.21],
                                np.deg2rad([-180, 180])]),
    "staubli-tx60-track": np.array([[0.0, 3000.0]] + [list(np.deg2rad(v)) for v in
                                   ([-180, 180], [-127.5, 127.5], [-142.5, 142.5], [-270, 270],
                                    [-122.5, 132.5], [-270, 270])]),
}


def main() -> None:
    rng = np.random.default_rng(SEED)
    arrays = {}
    for name, fk in (("franka-panda", panda), ("adept-cobra600", cobra), ("staubli-tx60-track", tx60_track)):
        lim = LIMITS[name]
        q = rng.uniform(lim[:, 0], lim[:, 1], size=(N, len(lim)))
        key = name.replace("-", "_")
        arrays[f"{key}_q"] = q  # Cobra J3 in m here, as its table
        arrays[f"{key}_T"] = fk(q)
    meta = {"seed": SEED, "n": N, "yourdfpy": yourdfpy.__version__, "numpy": np.__version__,
            "cobra_q3_unit": "m", "track_q1_unit": "mm"}
    np.savez_compressed(OUT, meta=np.array(json.dumps(meta)), **arrays)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
