"""Typed access to a parsed CAL.json: every failure names the file and the key path."""

from __future__ import annotations

import numpy as np

from ...errors import KincalInputError
from ...kinematics.transforms import is_rigid

__all__ = ["GEOMETRY_LIMIT"]

#: Largest model parameter or frame entry accepted (mm or rad): 1000 km, as for measurement CSVs. A
#: hand-edited 1e308 is finite but overflows in the kinematics (numpy warnings, then a misleading line).
GEOMETRY_LIMIT = 1e9


class _Check:
    """Typed access to a parsed CAL.json: every failure names the file and the key."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, key: str | None, msg: str, hint: str | None = None):
        raise KincalInputError(msg, file=self.file, key=key or None,
                               hint=hint or "restore the file kincal wrote, or re-run kincal calibrate")

    def get(self, d: dict, key: str, where: str = ""):
        full = f"{where}.{key}" if where else key
        if not isinstance(d, dict) or key not in d:
            self.fail(full, "missing (the file is truncated or was edited)")
        return d[key], full

    def mapping(self, v, key):
        if not isinstance(v, dict):
            self.fail(key, f"expected a mapping, got {_kind(v)}")
        return v

    def listof(self, v, key, n: int | None = None):
        if not isinstance(v, list) or (n is not None and len(v) != n):
            self.fail(key, f"expected a list{'' if n is None else f' of {n}'}, got {_kind(v)}"
                           + (f" of length {len(v)}" if isinstance(v, list) else ""))
        return v

    def string(self, v, key, choices=None):
        if not isinstance(v, str):
            self.fail(key, f"expected a string, got {_kind(v)}")
        if choices is not None and v not in choices:
            self.fail(key, f"unknown value {v!r}", hint=f"use one of {', '.join(choices)}")
        return v

    def boolean(self, v, key):
        if not isinstance(v, bool):
            self.fail(key, f"expected true or false, got {_kind(v)}")
        return v

    def integer(self, v, key):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            self.fail(key, f"expected a non-negative integer, got {_kind(v)}")
        return v

    def number(self, v, key, allow_none: bool = False, limit: float | None = None):
        if v is None and allow_none:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            self.fail(key, f"expected a finite number, got {_kind(v)}")
        if limit is not None and abs(v) > limit:
            self.fail(key, f"{v:g} is beyond ±{limit:g}, larger than any robot's geometry",
                      hint="restore the value kincal wrote (mm, rad)")
        return float(v)

    def vector(self, v, key, n: int):
        self.listof(v, key, n)
        return np.array([self.number(x, f"{key}[{i}]") for i, x in enumerate(v)])

    def matrix(self, v, key, rigid: bool = True) -> np.ndarray:
        if not (isinstance(v, list) and len(v) == 4 and all(isinstance(r, list) and len(r) == 4 for r in v)):
            self.fail(key, f"expected a 4×4 matrix (4 rows of 4 numbers), got {_shape(v)}")
        T = np.array([[self.number(x, f"{key}[{i}][{j}]", limit=GEOMETRY_LIMIT) for j, x in enumerate(r)]
                      for i, r in enumerate(v)])
        if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-12):
            self.fail(key, f"last row must be [0, 0, 0, 1], got {T[3].tolist()}")
        if rigid and not is_rigid(T):
            R = T[:3, :3]
            self.fail(key, f"not a rigid transform (|RᵀR − I| = {np.abs(R.T @ R - np.eye(3)).max():.3g}, "
                           f"det R = {np.linalg.det(R):.6g})",
                      hint="its rotation part must be orthonormal with determinant +1")
        return T


def _kind(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return repr(v) if len(v) < 40 else "a string"
    return {"list": "a list", "dict": "a mapping"}.get(type(v).__name__, type(v).__name__)


def _shape(v) -> str:
    if isinstance(v, list):
        inner = {len(r) if isinstance(r, list) else "x" for r in v}
        return f"{len(v)} rows" + (f" of {'/'.join(map(str, sorted(inner, key=str)))}" if inner else "")
    return _kind(v)

