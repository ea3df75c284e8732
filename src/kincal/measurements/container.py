"""The measurement data set: joint values and measured target poses of a robot.

Units and frames: revolute joint values in rad, prismatic joint values and lengths in mm; target
positions and orientations in the measurement (tracker) frame, orientations as unit quaternions,
scalar first ``(qw, qx, qy, qz)``, of the rotation that maps target-frame coordinates to
measurement-frame coordinates. Reading and writing files is :mod:`kincal.io.measurements`'s job.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from kincal.kinematics.transforms import quat_to_matrix

__all__ = ["Measurements", "as_joint_types"]

@dataclass(frozen=True, eq=False, repr=False)
class Measurements:
    """Measured poses of a robot: joint values and target poses.

    All arrays are copied to read-only ``float`` (``rows``: ``int``) arrays
    on construction.

    Parameters
    ----------
    q : array_like, shape (N, n)
        Joint values of the N poses: rad for revolute, mm for prismatic joints.
    position : array_like, shape (N, 3)
        Measured target position, mm, in the measurement (tracker) frame.
    quaternion : array_like, shape (N, 4), optional
        Measured target orientation relative to the measurement frame, unit
        quaternion, scalar first ``(qw, qx, qy, qz)``.  ``None`` for
        position-only data.
    sigma_p : array_like, shape (N,), optional
        Standard uncertainty of each position, mm.  Must be > 0.
    sigma_r : array_like, shape (N,), optional
        Standard uncertainty of each orientation, rad.  Must be > 0 and
        requires `quaternion`.
    rows : array_like of int, shape (N,), optional
        Line number of each pose in `source` (for error messages and outlier
        reports).  Defaults to the 1-based pose numbers ``1 … N``.
    source : str, optional
        File the data were read from.
    joint_types : sequence of {'R', 'P'}, optional
        Type of each joint, revolute or prismatic.  Default: all revolute.
    names : sequence of str, optional
        Name of each pose's measured point (e.g. the tracker point id), for
        messages and reports; ``""`` where a pose has none.  ``None`` if the
        data carry no names.

    Raises
    ------
    ValueError
        If shapes disagree, a value is not finite, an uncertainty is not
        positive or a name is not a single-line string.
    """

    q: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray | None = None
    sigma_p: np.ndarray | None = None
    sigma_r: np.ndarray | None = None
    rows: np.ndarray | None = None
    source: str | None = None
    joint_types: tuple[str, ...] | None = None
    names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        q = _readonly(self.q, "q", ndim=2)
        n_poses = q.shape[0]
        fields = {
            "q": q,
            "position": _readonly(self.position, "position", shape=(n_poses, 3)),
            "joint_types": as_joint_types(self.joint_types, q.shape[1]),
        }
        if self.quaternion is not None:
            fields["quaternion"] = _readonly(self.quaternion, "quaternion", shape=(n_poses, 4))
        for name in ("sigma_p", "sigma_r"):
            value = getattr(self, name)
            if value is not None:
                value = _readonly(value, name, shape=(n_poses,))
                if np.any(value <= 0):
                    raise ValueError(f"{name} must be positive")
                fields[name] = value
        if self.sigma_r is not None and self.quaternion is None:
            raise ValueError("sigma_r requires quaternion (orientation data)")
        rows = np.arange(1, n_poses + 1) if self.rows is None else np.asarray(self.rows)
        if rows.size == 0:
            rows = rows.astype(np.int64)
        if rows.shape != (n_poses,) or not np.issubdtype(rows.dtype, np.integer):
            raise ValueError(f"rows must be {n_poses} integers, got shape {rows.shape} of {rows.dtype}")
        rows = rows.astype(np.int64)
        rows.setflags(write=False)
        fields["rows"] = rows
        if self.source is not None:
            fields["source"] = str(self.source)
        if self.names is not None:
            fields["names"] = _name_tuple(self.names, n_poses)
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        return (
            f"Measurements(n_poses={self.n_poses}, n_joints={self.n_joints}, "
            f"full_pose={self.full_pose}, source={self.source!r})"
        )

    @property
    def n_poses(self) -> int:
        """int: Number of poses N."""
        return self.q.shape[0]

    @property
    def n_joints(self) -> int:
        """int: Number of joints n."""
        return self.q.shape[1]

    @property
    def full_pose(self) -> bool:
        """bool: True if orientations were measured as well as positions."""
        return self.quaternion is not None

    @property
    def rotation(self) -> np.ndarray | None:
        """numpy.ndarray or None: Target orientations as (N, 3, 3) rotation
        matrices (target frame → measurement frame); None for position-only
        data."""
        return None if self.quaternion is None else quat_to_matrix(self.quaternion)

    def label(self, index: int) -> str:
        """Where pose `index` (0-based) came from, for messages.

        Returns
        -------
        str
            ``"line 12"``, or ``"line 12 (P07)"`` when the pose has a name.
        """
        text = f"line {int(self.rows[index])}"
        if self.names is not None and self.names[index]:
            text += f" ({self.names[index]})"
        return text

    def subset(self, indices: Sequence[int] | np.ndarray) -> Measurements:
        """Return the measurements of a subset of the poses.

        Parameters
        ----------
        indices : array_like of int or bool
            0-based pose indices (in the order wanted), or a boolean mask of
            length N.

        Returns
        -------
        Measurements
            New object with the selected poses; `rows`, `names`, `source`
            and `joint_types` are carried over.

        Raises
        ------
        ValueError
            If `indices` is neither integer nor a boolean mask of length N.
        IndexError
            If an index is out of range.
        """
        idx = np.asarray(indices)
        if idx.dtype == bool:
            if idx.shape != (self.n_poses,):
                raise ValueError(f"boolean mask must have length {self.n_poses}, got shape {idx.shape}")
            idx = np.flatnonzero(idx)
        elif idx.size == 0:
            idx = idx.astype(np.intp)
        elif not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"indices must be integers or a boolean mask, got {idx.dtype}")

        def pick(array):
            return None if array is None else array[idx]

        return Measurements(
            q=self.q[idx],
            position=self.position[idx],
            quaternion=pick(self.quaternion),
            sigma_p=pick(self.sigma_p),
            sigma_r=pick(self.sigma_r),
            rows=self.rows[idx],
            source=self.source,
            joint_types=self.joint_types,
            names=None if self.names is None else tuple(self.names[i] for i in idx.tolist()),
        )


def _readonly(value, name, *, ndim=None, shape=None) -> np.ndarray:
    array = np.array(value, dtype=float)
    if ndim is not None and array.ndim != ndim:
        raise ValueError(f"{name} must be a {ndim}-D array, got shape {array.shape}")
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or infinite values")
    array.setflags(write=False)
    return array


def _name_tuple(names, n_poses: int) -> tuple[str, ...]:
    if isinstance(names, str):
        raise ValueError("names must be a sequence of strings, one per pose, not a single string")
    names = tuple(names)
    if len(names) != n_poses:
        raise ValueError(f"{len(names)} names given for {n_poses} poses")
    for name in names:
        if not isinstance(name, str):
            raise ValueError(f"names must be strings, got {type(name).__name__}")
        if "\n" in name or "\r" in name:
            raise ValueError(f"name {name!r} contains a line break")
    return names


def as_joint_types(joint_types, n_joints: int) -> tuple[str, ...]:
    """Joint types as a tuple of ``'R'`` (revolute) and ``'P'`` (prismatic), checked.

    Parameters
    ----------
    joint_types : sequence of str or None
        One type per joint, any case; None means all revolute.
    n_joints : int
        Number of joints the types must describe.

    Returns
    -------
    tuple of str
        Upper-case types, length `n_joints`.

    Raises
    ------
    ValueError
        If a type is not R or P, or their number is not `n_joints`.
    """
    if joint_types is None:
        return ("R",) * n_joints
    types = tuple(str(t).upper() for t in joint_types)
    if any(t not in ("R", "P") for t in types):
        raise ValueError(f"joint types must be 'R' (revolute) or 'P' (prismatic), got {joint_types!r}")
    if len(types) != n_joints:
        raise ValueError(f"{len(types)} joint types given for {n_joints} joints")
    return types
