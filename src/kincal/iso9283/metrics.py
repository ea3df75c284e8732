"""ISO 9283:1998 pose characteristics as pure functions over arrays (docs/iso9283.md).

Positions in mm, angles in rad, all in one frame (the standard's base coordinate system). The
orientation of a pose is described by the angles ``a, b, c`` of rotations about x, y, z
(:func:`orientation_angles`); angle differences are wrapped into (−π, π] before they are averaged,
so a cluster that straddles ±180° is handled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.transforms import matrix_to_rpy

__all__ = [
    "MIN_CYCLES",
    "PoseCharacteristics",
    "DistanceCharacteristics",
    "orientation_angles",
    "pose_characteristics",
    "distance_characteristics",
    "multidirectional_variation",
    "repeatability_factor",
    "wrap_angle",
]

#: Cycles the standard prescribes for pose accuracy / repeatability and distance tests (clause 6.9).
MIN_CYCLES = 30


def orientation_angles(R: np.ndarray) -> np.ndarray:
    """Angles ``(a, b, c)`` (…, 3), rad, of rotation matrices about the x, y and z axes.

    ``R = Rz(c) · Ry(b) · Rx(a)`` (roll, pitch, yaw; :func:`kincal.kinematics.transforms.matrix_to_rpy`).
    """
    return matrix_to_rpy(R)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into [−π, π): how the characteristics take differences of angles."""
    return np.remainder(np.asarray(angle, float) + np.pi, 2 * np.pi) - np.pi


_wrap = wrap_angle


def _std(x: np.ndarray, axis=0) -> np.ndarray:
    """Sample standard deviation (n − 1 in the denominator), as the standard uses."""
    return np.std(x, axis=axis, ddof=1)


@dataclass(frozen=True)
class PoseCharacteristics:
    """Pose accuracy and repeatability of one cluster of attained poses (clauses 7.2.1, 7.2.2).

    Attributes
    ----------
    n : int
        Number of cycles (attained poses).
    barycentre : (3,) ndarray
        Mean attained position ``(x̄, ȳ, z̄)``, mm.
    AP_p : float
        Position accuracy: distance from the command position to the barycentre, mm.
    AP_xyz : (3,) ndarray
        ``(APx, APy, APz) = (x̄ − x_c, ȳ − y_c, z̄ − z_c)``, mm.
    RP_l : float
        Position repeatability ``l̄ + 3·S_l``, mm: ``l_j`` the distance of attained position j from the
        barycentre, ``S_l`` their sample standard deviation.
    l_mean, S_l : float
        ``l̄`` and ``S_l``, mm.
    AP_abc : (3,) ndarray or None
        Orientation accuracy ``(ā − a_c, b̄ − b_c, c̄ − c_c)``, rad (None without orientations).
    RP_abc : (3,) ndarray or None
        Orientation repeatability ``3·(S_a, S_b, S_c)``, rad (the standard writes ± in front).
    mean_abc : (3,) ndarray or None
        Mean attained angles ``(ā, b̄, c̄)``, rad.
    """

    n: int
    barycentre: np.ndarray
    AP_p: float
    AP_xyz: np.ndarray
    RP_l: float
    l_mean: float
    S_l: float
    AP_abc: np.ndarray | None = None
    RP_abc: np.ndarray | None = None
    mean_abc: np.ndarray | None = None


def pose_characteristics(attained_p, command_p, attained_R=None, command_R=None) -> PoseCharacteristics:
    """AP and RP of one pose from its ``n`` cycles (ISO 9283 clauses 7.2.1 and 7.2.2).

    Parameters
    ----------
    attained_p : (n, 3) array
        Attained (measured) positions, mm, n ≥ 2.
    command_p : (3,) array
        Command position, mm, same frame.
    attained_R : (n, 3, 3) array, optional
        Attained orientations; with ``command_R`` gives the orientation characteristics.
    command_R : (3, 3) array, optional
        Command orientation.

    Returns
    -------
    PoseCharacteristics
    """
    p = np.asarray(attained_p, float)
    c = np.asarray(command_p, float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise ValueError(f"attained_p must be (n ≥ 2, 3), got {p.shape}")
    bary = p.mean(axis=0)
    ap = bary - c
    l = np.linalg.norm(p - bary, axis=1)
    l_mean, s_l = float(l.mean()), float(_std(l))
    abc = rp_abc = mean_abc = None
    if attained_R is not None and command_R is not None:
        a_c = orientation_angles(np.asarray(command_R, float))
        d = _wrap(orientation_angles(np.asarray(attained_R, float)) - a_c)  # per cycle, relative to the command
        abc = d.mean(axis=0)
        rp_abc = 3.0 * _std(d)
        mean_abc = _wrap(a_c + abc)
    return PoseCharacteristics(n=len(p), barycentre=bary, AP_p=float(np.linalg.norm(ap)), AP_xyz=ap,
                               RP_l=l_mean + 3.0 * s_l, l_mean=l_mean, S_l=s_l, AP_abc=abc, RP_abc=rp_abc,
                               mean_abc=mean_abc)


@dataclass(frozen=True)
class DistanceCharacteristics:
    """Distance accuracy and repeatability between two poses (clause 7.4).

    Attributes
    ----------
    n : int
        Cycles (pairs of attained poses).
    D_c : float
        Command distance ``|P_c1 − P_c2|``, mm.
    D_mean : float
        Mean attained distance ``D̄``, mm.
    AD_p : float
        ``D̄ − D_c``, mm (signed: negative when the robot moves short).
    AD_xyz : (3,) ndarray
        Per axis ``mean|x_1j − x_2j| − |x_c1 − x_c2|`` etc., mm.
    RD_p : float
        ``3·S_D``, mm (sample standard deviation of the attained distances).
    RD_xyz : (3,) ndarray
        ``3·S`` of the per-axis distances, mm.
    AD_abc, RD_abc : (3,) ndarray or None
        The same for the angle differences ``a_1j − a_2j`` etc., rad.
    """

    n: int
    D_c: float
    D_mean: float
    AD_p: float
    AD_xyz: np.ndarray
    RD_p: float
    RD_xyz: np.ndarray
    AD_abc: np.ndarray | None = None
    RD_abc: np.ndarray | None = None


def distance_characteristics(p1, p2, c1, c2, R1=None, R2=None, Rc1=None, Rc2=None) -> DistanceCharacteristics:
    """AD and RD between two poses from ``n`` cycles (ISO 9283 clause 7.4).

    Parameters
    ----------
    p1, p2 : (n, 3) array
        Attained positions of the two poses, cycle by cycle (row j of both from cycle j), mm.
    c1, c2 : (3,) array
        Their command positions, mm.
    R1, R2 : (n, 3, 3) array, optional
        Attained orientations; with ``Rc1``, ``Rc2`` (3, 3) the orientation characteristics.
    """
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    c1, c2 = np.asarray(c1, float), np.asarray(c2, float)
    if p1.shape != p2.shape or p1.ndim != 2 or p1.shape[1] != 3 or len(p1) < 2:
        raise ValueError(f"p1, p2 must both be (n ≥ 2, 3), got {p1.shape} and {p2.shape}")
    D = np.linalg.norm(p1 - p2, axis=1)
    D_c = float(np.linalg.norm(c1 - c2))
    Dxyz = np.abs(p1 - p2)
    ad_abc = rd_abc = None
    if all(x is not None for x in (R1, R2, Rc1, Rc2)):
        d = _wrap(orientation_angles(np.asarray(R1, float)) - orientation_angles(np.asarray(R2, float)))
        d_c = _wrap(orientation_angles(np.asarray(Rc1, float)) - orientation_angles(np.asarray(Rc2, float)))
        dev = _wrap(d - d_c)
        ad_abc, rd_abc = dev.mean(axis=0), 3.0 * _std(dev)
    return DistanceCharacteristics(n=len(p1), D_c=D_c, D_mean=float(D.mean()), AD_p=float(D.mean() - D_c),
                                   AD_xyz=Dxyz.mean(axis=0) - np.abs(c1 - c2), RD_p=float(3.0 * _std(D)),
                                   RD_xyz=3.0 * _std(Dxyz), AD_abc=ad_abc, RD_abc=rd_abc)


def multidirectional_variation(barycentres, mean_abc=None) -> tuple[float, np.ndarray | None]:
    """Multi-directional pose accuracy variation vAP (clause 7.3) of one pose.

    Parameters
    ----------
    barycentres : (k, 3) array
        Barycentres of the clusters reached from the k approach directions, mm.
    mean_abc : (k, 3) array, optional
        Their mean angles, rad.

    Returns
    -------
    vAP_p : float
        Largest distance between two of the barycentres, mm.
    vAP_abc : (3,) ndarray or None
        Largest difference of the mean angles a, b, c between two directions, rad.
    """
    b = np.asarray(barycentres, float)
    vp = float(np.linalg.norm(b[:, None] - b[None], axis=-1).max()) if len(b) else 0.0
    if mean_abc is None:
        return vp, None
    m = np.asarray(mean_abc, float)
    return vp, np.abs(_wrap(m[:, None] - m[None])).max(axis=(0, 1))


def repeatability_factor() -> float:
    """Expected ``RP_l / σ`` for isotropic Gaussian scatter of σ per coordinate (mm/mm).

    ``l`` then has the Maxwell distribution: mean ``2σ·√(2/π)``, standard deviation
    ``σ·√(3 − 8/π)``, so ``E[RP_l] ≈ (2√(2/π) + 3√(3 − 8/π))·σ ≈ 3.616·σ`` (ignoring the small bias
    of the sample statistics). The simulator uses it to turn a stated RP into a σ.
    """
    return float(2.0 * np.sqrt(2.0 / np.pi) + 3.0 * np.sqrt(3.0 - 8.0 / np.pi))
