"""The files of ``examples/world_cell/``: a simulated IRB 1600 in a cell with four reference nests.

:func:`example_files` makes them from the twin (``simulate_sets(abb-irb1600, [40, 10], seed=22)``),
the robot's base placed in the cell's world at :data:`WORLD_T_BASE` and the nests at
:data:`NESTS_WORLD_MM` (round survey coordinates). ``tests/cli/test_world_example.py`` checks the
committed files against it and runs the docs' commands on them.
"""

from __future__ import annotations

import numpy as np

from kincal.kinematics.transforms import inv_T, make_T, matrix_to_quat, rpy_to_matrix
from kincal.robots import load_robot
from kincal.sim.simulate import simulate_sets

ROBOT, SEED = "abb-irb1600", 22
#: The true robot base in the cell's world: turned 90° about the world's z, 3 m / 1.5 m out, on the floor.
WORLD_T_BASE = make_T(rpy_to_matrix(np.deg2rad([0.0, 0.0, 90.0])), np.array([3000.0, 1500.0, 0.0]))
#: The reference nests' surveyed world coordinates, mm: floor and pillar seats 1.7–1.9 m around the robot.
NESTS_WORLD_MM = np.array([[4400.0, 2700.0, 0.0], [4200.0, 300.0, 250.0], [1800.0, 200.0, 900.0],
                           [1700.0, 2800.0, 60.0]])
NEST_SIGMA_MM = 0.01


def example_files():
    """``{file name: text}`` of the example and the twin's truth (``truth``, ``world_T_tracker``)."""
    robot = load_robot(ROBOT)
    (meas, held), truth = simulate_sets(robot, [40, 10], seed=SEED)
    W = WORLD_T_BASE @ inv_T(truth.rig.tracker_T_base)  # true world_T_tracker
    rng = np.random.default_rng([SEED, 4])
    nests = NESTS_WORLD_MM @ inv_T(W)[:3, :3].T + inv_T(W)[:3, 3]
    nests = nests + rng.normal(0.0, NEST_SIGMA_MM, nests.shape)
    lines = ["Point,X [mm],Y [mm],Z [mm],U(95) [mm],Q0,Q1,Q2,Q3"]
    lines += [f"REF{i + 1},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f},{2 * NEST_SIGMA_MM:.4f},,,," for i, p in enumerate(nests)]
    for k in range(meas.n_poses):
        p, qt = meas.position[k], meas.quaternion[k]
        lines.append(f"P{k + 1:02d},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f},0.0300," + ",".join(f"{v:.8f}" for v in qt))
    files = {"tracker_export.csv": "\n".join(lines) + "\n"}
    files["joints.csv"] = ("# Joint angles (degrees) of the poses of tracker_export.csv (REF rows are nests).\n"
                           "Point,q1,q2,q3,q4,q5,q6\n" + "".join(
                               f"P{k + 1:02d}," + ",".join(f"{v:.6f}" for v in row) + "\n"
                               for k, row in enumerate(np.rad2deg(meas.q))))
    files["ref.csv"] = ("# The reference nests' surveyed coordinates in the cell's world frame, mm.\n"
                        "id,x,y,z\n" + "".join(f"REF{i + 1},{w[0]:.3f},{w[1]:.3f},{w[2]:.3f}\n"
                                               for i, w in enumerate(NESTS_WORLD_MM)))
    # Ten targets in the cell's world: where the real target is at ten held-out joint readings.
    T = W @ truth.true_poses(held.q)
    qt = matrix_to_quat(T[:, :3, :3])
    files["targets_world.csv"] = ("# Ten targets (the measured target's pose) in the cell's world frame, mm.\n"
                                  "x,y,z,qw,qx,qy,qz\n" + "".join(
                                      ",".join([*(f"{v:.4f}" for v in T[k, :3, 3]), *(f"{v:.8f}" for v in qt[k])])
                                      + "\n" for k in range(len(T))))
    return files, {"truth": truth, "world_T_tracker": W, "held_q": held.q, "targets_world": T}


if __name__ == "__main__":  # rewrite the example: python -m tests.cli.world_example
    from tests import paths

    for name, text in example_files()[0].items():
        (paths.EXAMPLES / "world_cell" / name).write_text(text)
