"""Joint transmission error of the twin (gear eccentricity): harmonics of the revolute joints' angles, rad."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["DEFAULT_TRANSMISSION_URAD", "DEFAULT_TRANSMISSION_PHASE_DEG", "Transmission"]

#: Default first-harmonic transmission error of a 6-axis arm, µrad, joints 1…6: assumed values of
#: the order an eccentric output stage gives (tens of µrad: 20–30 arc-seconds on the main axes),
#: not manufacturer data. At a 0.7 m lever 80 µrad is 0.056 mm.
DEFAULT_TRANSMISSION_URAD = (60.0, 80.0, 70.0, 40.0, 40.0, 30.0)
#: Their phases, degrees: arbitrary, spread so no two joints are alike.
DEFAULT_TRANSMISSION_PHASE_DEG = (30.0, 110.0, 200.0, 290.0, 60.0, 150.0)


@dataclass(frozen=True)
class Transmission:
    """Joint transmission error of the twin: each revolute joint's actual angle differs from the
    commanded one by

        ``Δq_i = 1e-6 · (A1_i sin(q_i + φ1_i) + A2_i sin(2 q_i + φ2_i))`` rad,

    ``q_i`` the true joint angle before the error (controller map and zero offset applied). The
    second harmonic (default none) is a part the identification's first-harmonic model does not
    have. Prismatic joints get none (the amplitudes there must be 0).

    Attributes
    ----------
    amplitude_urad, phase_deg : tuple of float, optional
        First harmonic per joint, µrad and degrees. Default for a 6-joint arm:
        :data:`DEFAULT_TRANSMISSION_URAD`, :data:`DEFAULT_TRANSMISSION_PHASE_DEG`.
    second_urad, second_phase_deg : tuple of float, optional
        Second harmonic per joint (default 0 µrad, 0°).
    """

    amplitude_urad: tuple[float, ...] | None = None
    phase_deg: tuple[float, ...] | None = None
    second_urad: tuple[float, ...] | None = None
    second_phase_deg: tuple[float, ...] | None = None

    def __post_init__(self):
        for name in ("amplitude_urad", "phase_deg", "second_urad", "second_phase_deg"):
            v = getattr(self, name)
            if v is not None:
                v = tuple(float(x) for x in np.atleast_1d(v))
                if not all(np.isfinite(v)):
                    raise ValueError(f"Transmission.{name} must be finite")
                object.__setattr__(self, name, v)

    @classmethod
    def for_robot(cls, robot, second: bool = True) -> "Transmission":
        """Typical errors for any arm: the 6-axis defaults repeated along the revolute joints (none on
        prismatic ones) and, with ``second``, a second harmonic of 10 µrad on the first three joints
        and 5 µrad on the others (phases 0°, 45°, 90°, …), which a first-harmonic model cannot fit."""
        rev = np.array([t == "R" for t in robot.model.joint_types], float)
        k = np.arange(robot.n_joints)
        a1 = rev * np.take(DEFAULT_TRANSMISSION_URAD, k % 6)
        p1 = np.take(DEFAULT_TRANSMISSION_PHASE_DEG, k % 6)
        a2 = rev * np.where(k < 3, 10.0, 5.0) * float(second)
        return cls(tuple(a1), tuple(p1), tuple(a2), tuple(45.0 * k))

    def harmonics(self, n: int) -> np.ndarray:
        """(4, n): first amplitude (rad), first phase (rad), second amplitude (rad), second phase (rad)."""
        defaults = {"amplitude_urad": DEFAULT_TRANSMISSION_URAD, "phase_deg": DEFAULT_TRANSMISSION_PHASE_DEG,
                    "second_urad": (0.0,) * n, "second_phase_deg": (0.0,) * n}
        out = []
        for name, scale in (("amplitude_urad", 1e-6), ("phase_deg", np.pi / 180), ("second_urad", 1e-6),
                            ("second_phase_deg", np.pi / 180)):
            v = getattr(self, name)
            if v is None:
                v = defaults[name]
                if len(v) != n:
                    raise ValueError(f"default transmission errors are defined for 6-joint arms; give "
                                     f"Transmission({name}=...) with {n} values")
            if len(v) != n:
                raise ValueError(f"Transmission.{name} has {len(v)} values, the arm has {n} joints")
            out.append(np.asarray(v, float) * scale)
        return np.array(out)

    def error(self, joint_types: Sequence[str], q: np.ndarray) -> np.ndarray:
        """``Δq`` (N, n), rad (0 for prismatic joints), at true joint angles ``q`` (N, n)."""
        q = np.atleast_2d(np.asarray(q, float))
        a1, p1, a2, p2 = self.harmonics(q.shape[1])
        prismatic = np.array([t != "R" for t in joint_types])
        if np.any((a1 != 0) & prismatic) or np.any((a2 != 0) & prismatic):
            raise ValueError("Transmission: a prismatic joint has no harmonic transmission error (give it 0)")
        return a1 * np.sin(q + p1) + a2 * np.sin(2.0 * q + p2)
