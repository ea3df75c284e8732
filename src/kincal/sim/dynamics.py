"""A robot file's ``dynamics`` section as a CAD model would give it, for the digital twin.

The twin's compliance (:class:`~kincal.sim.gravity.Compliance`) puts each link's mass midway
between its joint point and the next one on the *true* (perturbed) arm. A user's CAD model knows
the masses but not the calibration errors, so :func:`cad_dynamics` puts the same masses midway
between the *nominal* joint points: the ``dynamics`` form is then tested with the small lever
errors a real cell has, not with the truth.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.convert import convert
from .gravity import Compliance

__all__ = ["cad_dynamics"]


def cad_dynamics(robot, flange_T_target: np.ndarray, compliance: Compliance | None = None) -> dict:
    """``Robot.dynamics`` for ``robot`` from its nominal geometry and the twin's masses.

    Parameters
    ----------
    robot : kincal.robots.Robot
        Nominal robot.
    flange_T_target : (4, 4) ndarray
        The target in the flange frame, mm (``Truth.rig.flange_T_target``): the payload's centre.
    compliance : Compliance, optional
        The twin's masses and gravity; default :meth:`Compliance.for_robot` (the robot's payload).

    Returns
    -------
    dict
        ``gravity`` (m/s², world frame), ``links`` (``mass_kg``, ``com_mm`` in the world frame at
        zero joints: the midpoint of the nominal joint points, the last one midway to the target)
        and ``payload`` (``mass_kg``, ``com_mm`` in the flange frame).
    """
    comp = compliance if compliance is not None else Compliance.for_robot(robot)
    n = robot.n_joints
    z = convert(robot.model, "zrm")
    q0 = np.zeros((1, n))
    o = z.chain.joint_frames(q0)[0][:, :3, 3]
    tip = z.with_frames(tool=z.tool @ np.asarray(flange_T_target, float)).fk(q0)[0][:3, 3]
    com = 0.5 * (o + np.vstack([o[1:], tip]))
    masses = comp.masses_for(n)
    g = comp.gravity_vector(robot.model)  # world (fk) frame, as the dynamics section states it
    return {"gravity": g.tolist(),
            "links": [{"mass_kg": float(m), "com_mm": c.tolist()} for m, c in zip(masses[:n], com)],
            "payload": {"mass_kg": float(masses[n]), "com_mm": np.asarray(flange_T_target, float)[:3, 3].tolist()}}
