"""The tracker frames ("rigs") of a tree's runs: one for all files, or one per named rig (``--rig-of FILE=NAME``).

A tracker block measures in a rig frame: the tracker's (or a motion-capture reference body's) frame,
whose pose relative to the robot's base is ``tracker_T_base``. By default every tracker file of a
tree fit shares one rig (:data:`DEFAULT_RIG`): the tree's ``base`` is its ``tracker_T_base``. Runs
between which the tracker was moved (the reference body taken off and put back) are each given a
rig name; the rig of the first tracker file is the **reference** — the tree's world, its base the
tree's base — and the files of every other rig become one
:class:`~kincal.instruments.station.StationObservations` block (their rows joined, in tree rows),
whose nuisance ``NAME.tx … NAME.rz`` is that rig's pose in the reference, ``rig_T_reference``: 6
unknowns per further rig. That rig's ``tracker_T_base`` is then ``rig_T_reference · base``.

A rig is a tracker's frame: only tracker-measurement blocks have one (an instrument whose own
unknowns carry its frame — pivots, planes, a camera, relative poses that see no world — does not).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import KincalInputError
from ..instruments.base import Observations
from ..instruments.station import StationObservations, station_pose
from ..instruments.tracker import TrackerObservations

__all__ = ["DEFAULT_RIG", "on_rigs", "held_on_rigs", "rig_table", "rig_pose"]

#: The rig of a tracker file no ``--rig-of`` names.
DEFAULT_RIG = "tracker"


def _rig_names(blocks, rigs, sources, what: str) -> list:
    rigs = [None] * len(blocks) if rigs is None else list(rigs)
    if len(rigs) != len(blocks):
        raise ValueError(f"{len(blocks)} blocks but {len(rigs)} rigs")
    out = []
    for b, r, s in zip(blocks, rigs, sources):
        tracker = type(b) is TrackerObservations
        if r is not None and not tracker:
            seen = "it sees no world" if not b.sees_world else "its own unknowns place it"
            raise KincalInputError(f"rig {r!r} for a {what} file of {b.instrument} observations: a rig is a tracker's "
                                   f"frame, and {seen}", file=None if s is None else str(s),
                                   hint="give --rig-of to tracker-measurement files only")
        if r is not None and (not str(r).strip() or "=" in str(r)):
            raise KincalInputError(f"rig name {r!r}: expected a plain name", file=None if s is None else str(s),
                                   hint="e.g. --rig-of right.csv=moved")
        out.append((str(r).strip() if r is not None else DEFAULT_RIG) if tracker else None)
    return out


def on_rigs(blocks: Sequence[Observations], rigs: Sequence[str | None] | None, sources: Sequence | None,
            what: str = "calibration") -> tuple[list, list, list, str | None]:
    """The blocks (in tree rows) with each further rig's files joined into one station block.

    Returns
    -------
    blocks, sources, block_rigs, reference
        The blocks (a further rig's block where its first file was; its source the files joined by
        ``+``), each one's rig (None: an instrument without), and the reference rig (None: no tracker).

    Raises
    ------
    KincalInputError
        A rig for a block that is not tracker measurements, a rig's files of poses and of positions.
    """
    sources = [None] * len(blocks) if sources is None else list(sources)
    names = _rig_names(blocks, rigs, sources, what)
    reference = next((n for n in names if n is not None), None)
    groups: dict[str, list[int]] = {}
    for i, n in enumerate(names):
        if n is not None and n != reference:
            groups.setdefault(n, []).append(i)
    out_b, out_s, out_r = [], [], []
    for i, (b, n) in enumerate(zip(blocks, names)):
        if n is None or n == reference:
            out_b.append(b), out_s.append(sources[i]), out_r.append(n)
        elif groups[n][0] == i:
            members = groups[n]
            try:
                out_b.append(StationObservations.joined([blocks[j] for j in members], n))
            except ValueError as exc:
                raise KincalInputError(f"rig {n!r}: {exc}", file=None if sources[i] is None else str(sources[i]),
                                       hint="give --error-model position, or the poses of every file") from None
            out_s.append(None if all(sources[j] is None for j in members)
                         else "+".join(str(sources[j]) for j in members))
            out_r.append(n)
    return out_b, out_s, out_r, reference


def held_on_rigs(blocks: Sequence[Observations], rigs: Sequence[str | None] | None, sources: Sequence | None,
                 calibration_rigs: Sequence[str | None], reference: str | None) -> list:
    """Held-out blocks each in its rig: a further rig's a station block of that name (scored with the
    rig's fitted pose). Raises :class:`~kincal.errors.KincalInputError` for a rig no calibration file has."""
    sources = [None] * len(blocks) if sources is None else list(sources)
    names = _rig_names(blocks, rigs, sources, "held-out")
    known = set(r for r in calibration_rigs if r is not None)
    out = []
    for b, n, s in zip(blocks, names, sources):
        if n is not None and n not in known and not (n == DEFAULT_RIG and reference is None):
            raise KincalInputError(f"held-out file is in rig {n!r}, which no calibration file is "
                                   f"({', '.join(sorted(known)) or 'none'})", file=None if s is None else str(s),
                                   hint="give it the --rig-of of the calibration files measured in its frame")
        plain = n is None or n == reference or (reference is None and n == DEFAULT_RIG)
        out.append(b if plain else StationObservations.joined([b], n))
    return out


def rig_table(after, block_rigs, reference, sources, held_on, frames) -> dict[str, dict]:
    """Rig name → JSON-ready ``{"reference", "files", "frames", "tracker_T_base"}`` (4 × 4, mm) and, for a
    further rig, ``rig_T_reference`` (4 × 4) with ``rig_T_reference_std`` (``tx, ty, tz`` mm, ``rx, ry, rz``
    rad: the σ of its nuisance coordinates). ``after``: the stacked fit; ``block_rigs`` each of its blocks' rig."""
    base = np.asarray(after.model.base)
    std = dict(zip(after.fit.free, np.asarray(after.fit.std, dtype=float)))
    names = after.stack.nuisance_names
    out: dict[str, dict] = {}
    start = 0
    for i, r in enumerate(block_rigs):
        nu = after.stack.nuisances[i]
        k = len(nu.names)
        if r is not None:
            d = out.setdefault(r, {"reference": r == reference, "files": [], "frames": []})
            d["files"] += [] if sources[i] is None else str(sources[i]).split("+")
            d["frames"] = list(dict.fromkeys([*d["frames"], *(frames[c] for c in held_on[i])]))
            if r == reference:
                d["tracker_T_base"] = base.tolist()
            else:
                S = station_pose(nu.values)
                s = [std.get(n) for n in names[start:start + k]]
                d["rig_T_reference"] = S.tolist()
                d["rig_T_reference_std"] = [None if v is None or not np.isfinite(v) else float(v) for v in s]
                d["tracker_T_base"] = (S @ base).tolist()
        start += k
    return out


def rig_pose(stack_fit, block_rigs, rig: str) -> np.ndarray:
    """``rig_T_reference`` (4, 4) of a further rig in a stacked fit (the identity for the reference)."""
    for i, r in enumerate(block_rigs):
        if r == rig and isinstance(stack_fit.stack.blocks[i], StationObservations):
            return station_pose(stack_fit.stack.nuisances[i].values)
    return np.eye(4)
