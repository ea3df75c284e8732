"""Backlash (lost motion) of the twin's joints: a direction-dependent lag of each joint behind its command.

A gear with play ``b`` (rad) between motor and output turns its output only once the motor has
crossed the play: moving up, the output lags ``b/2`` below the commanded angle, moving down ``b/2``
above it, and a reversal smaller than ``b`` leaves the output where it was. This is the play (or
"backlash") operator, applied step by step along the commanded sequence of a test run::

    y_k = clip(y_(k−1), x_k − b/2, x_k + b/2),     lag_k = y_k − x_k ∈ [−b/2, b/2]

``x_k`` the commanded model joint at step ``k``. Before the first step the arm is taken to have
arrived moving in the positive direction of every joint (``y_0 = x_0 − b/2``): the first pose is
approached from below. The lag depends on the sequence of the commands, not on one pose alone, so
it is a term of a simulated run (:func:`kincal.sim.iso9283.measure_iso9283`), not of the pose
sets a calibration draws in random order. It draws no random numbers: a run with ``b = 0`` is the
run without it, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MAX_BACKLASH_RAD", "Backlash"]

#: Largest backlash accepted per joint, rad (50 mrad ≈ 2.9°: far more than any industrial gear's
#: lost motion, a few arc-minutes).
MAX_BACKLASH_RAD = 0.05


@dataclass(frozen=True)
class Backlash:
    """Per-joint backlash of the twin.

    Attributes
    ----------
    rad : tuple of float
        Full play ``b`` of each model joint, rad (0 for none; prismatic joints must be 0).
    """

    rad: tuple[float, ...]

    def __post_init__(self):
        b = tuple(float(x) for x in np.atleast_1d(self.rad))
        if not all(np.isfinite(b)) or any(x < 0 or x > MAX_BACKLASH_RAD for x in b):
            raise ValueError(f"Backlash.rad must be finite, in [0, {MAX_BACKLASH_RAD:g}] rad")
        object.__setattr__(self, "rad", b)

    @classmethod
    def of_joints(cls, n: int, per_joint: dict[int, float]) -> Backlash:
        """``per_joint`` {0-based joint: rad} on an ``n``-joint arm, the others 0."""
        b = np.zeros(n)
        for j, v in per_joint.items():
            if not 0 <= j < n:
                raise ValueError(f"joint {j + 1} is not one of the arm's {n}")
            b[j] = v
        return cls(tuple(b))

    def lag(self, joint_types, q_model: np.ndarray) -> np.ndarray:
        """The lag ``y − x`` (N, n), rad, of each model joint along the commanded sequence ``q_model``
        (N, n) (rows in the order they are commanded)."""
        q = np.atleast_2d(np.asarray(q_model, float))
        b = np.asarray(self.rad, float)
        if len(b) != q.shape[1]:
            raise ValueError(f"Backlash has {len(b)} values, the arm has {q.shape[1]} joints")
        if np.any((b != 0) & np.array([t != "R" for t in joint_types])):
            raise ValueError("Backlash: give a prismatic joint 0 (its play would be mm, not rad)")
        half = b / 2.0
        y = q[0] - half
        out = np.empty_like(q)
        for k in range(len(q)):
            y = np.clip(y, q[k] - half, q[k] + half)
            out[k] = y - q[k]
        return out
