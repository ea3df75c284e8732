"""Tracker data measured in a frame of their own: a second tracker station, a re-taped reference body.

A tracker block (:class:`~kincal.instruments.tracker.TrackerObservations`) measures in the model's
world frame: the rig frame ``world_T_base`` is the model's ``base``. When several runs share the
robot's geometry but not necessarily that frame — the tracker was moved between them, the
motion-capture reference body on the robot was taken off and put back — each further run is a
:class:`StationObservations` block: the same rows, predicted as ``station_T_world · world_T_frame``,
with ``station_T_world`` its own unknown pose (a nuisance: translation ``{station}.tx, ty, tz``
(mm), rotation vector ``{station}.rx, ry, rz`` (rad)), registered in closed form on the block's
first prediction and refined with the geometry. One block that sees the world (a plain tracker
block) then fixes the model's base for all; a stack of station blocks alone leaves it a gauge.

Whether one frame serves both runs is a question for the data: fit both ways and compare the
costs (an F test of the nested fits, as ``benchmarks/bench_talos_tree.py`` does on TALOS's runs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..kinematics.transforms import exp_so3, log_so3, make_T, skew
from ..measurements import Measurements
from .base import Nuisance
from .tracker import TrackerObservations

__all__ = ["StationObservations", "rigid_fit", "station_pose"]


def rigid_fit(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """The rigid transform (4, 4) minimising ``Σ |T·P_i − Q_i|²`` (``P``, ``Q``: (N, 3); Kabsch by SVD)."""
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    cp, cq = P.mean(axis=0), Q.mean(axis=0)
    U, _, Vt = np.linalg.svd((P - cp).T @ (Q - cq))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return make_T(R, cq - R @ cp)


def station_pose(values: np.ndarray) -> np.ndarray:
    """``station_T_world`` (4, 4) of a station block's nuisance values (``tx, ty, tz`` mm, ``rx, ry, rz`` rad)."""
    values = np.asarray(values, dtype=float)
    return make_T(exp_so3(values[3:6]), values[:3])


_pose = station_pose


@dataclass(frozen=True, eq=False)
class StationObservations(TrackerObservations):
    """Tracker rows (as :class:`~kincal.instruments.tracker.TrackerObservations`) measured in the
    frame of ``station``, whose pose in the model's world is the block's nuisance (module description).

    Parameters
    ----------
    meas, sigma_p, sigma_r, error_model
        As for :class:`~kincal.instruments.tracker.TrackerObservations`.
    station : str
        Names the nuisance pose (``station.tx`` … ``station.rz``); blocks of different runs need
        different names.
    """

    station: str = "station"
    #: The station's pose is unknown: its data do not tie the arm to the model's world frame.
    sees_world: ClassVar[bool] = False

    @classmethod
    def joined(cls, blocks: Sequence[TrackerObservations], station: str) -> StationObservations:
        """One station block of tracker ``blocks`` measured in one frame (one rig's files, one pose of
        ``station`` for all): their rows in order, each with its σ.

        Raises
        ------
        ValueError
            No blocks, blocks of different error models (poses and positions) or joint-value widths.
        """
        blocks = tuple(blocks)
        if not blocks:
            raise ValueError("no tracker blocks to join")
        em = blocks[0].error_model
        if any(b.error_model.name != em.name for b in blocks):
            raise ValueError("one station's blocks have one error model, not "
                             + ", ".join(dict.fromkeys(b.error_model.name for b in blocks)))
        if len({b.q.shape[1] for b in blocks}) > 1:
            raise ValueError("one station's blocks have joint values of one width (a tree's rows)")
        ms = [b.meas for b in blocks]
        pose = all(m.quaternion is not None for m in ms)
        cat = np.concatenate
        meas = Measurements(q=cat([m.q for m in ms]), position=cat([m.position for m in ms]),
                            quaternion=cat([m.quaternion for m in ms]) if pose else None,
                            sigma_p=cat([b.sigma_p for b in blocks]),
                            sigma_r=cat([b.sigma_r for b in blocks]) if pose else None,
                            rows=cat([m.rows for m in ms]), source="+".join(str(m.source) for m in ms if m.source)
                            or None)
        return cls(meas, cat([b.sigma_p for b in blocks]), cat([b.sigma_r for b in blocks]), em, station=station)

    def measured_frames(self):
        """None: the block's frame is not the model's world, so it does not register the rig."""
        return None

    def nuisance(self, T: np.ndarray) -> Nuisance:
        """``station_T_world``, fitted in closed form to the measured positions of the predicted frames ``T``."""
        pose = rigid_fit(T[:, :3, 3], self.meas.position)
        names = tuple(f"{self.station}.{a}" for a in ("tx", "ty", "tz", "rx", "ry", "rz"))
        return Nuisance(names, ("mm",) * 3 + ("rad",) * 3, np.concatenate([pose[:3, 3], log_so3(pose[:3, :3])]))

    def retract_nuisance(self, nuisance: Nuisance, step: np.ndarray) -> Nuisance:
        """``pose ← (exp(ω), v) · pose``: a step ``(v, ω)`` (mm, rad) of the station frame, in its own axes."""
        step = np.asarray(step, dtype=float)
        pose = make_T(exp_so3(step[3:]), step[:3]) @ _pose(nuisance.values)
        return nuisance.with_values(np.concatenate([pose[:3, 3], log_so3(pose[:3, :3])]))

    def _seen(self, T: np.ndarray, nuisance: Nuisance) -> np.ndarray:
        return _pose(nuisance.values) @ T

    def residuals(self, T: np.ndarray, nuisance: Nuisance | None = None) -> np.ndarray:
        return super().residuals(self._seen(T, nuisance))

    def frame_jacobian(self, T: np.ndarray, nuisance: Nuisance | None = None):
        R = _pose(nuisance.values)[:3, :3]
        A_p, A_r = super().frame_jacobian(self._seen(T, nuisance))
        # a world-frame step (δp, δθ) of the frame is (R δp, R δθ) in the station's frame
        return A_p @ R, (None if A_r is None else A_r @ R)

    def nuisance_jacobian(self, T: np.ndarray, nuisance: Nuisance) -> np.ndarray:
        """Derivatives by the step of :meth:`retract_nuisance` at 0: ``δp' = v + ω × p'``, ``δθ' = ω``."""
        S = self._seen(T, nuisance)
        A_p, A_r = super().frame_jacobian(S)
        J = np.zeros((self.n, self.rows, 6))
        J[:, :, :3] = A_p
        J[:, :, 3:] = -A_p @ skew(S[:, :3, 3])
        if A_r is not None:
            J[:, :, 3:] += A_r
        return J
