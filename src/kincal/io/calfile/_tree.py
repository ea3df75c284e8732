"""A kinematic tree's ``OUT.json`` (``kincal calibrate --frame-of``): told apart from a CAL.json, and read.

``kincal calibrate A.csv B.csv --frame-of …`` writes the tree (``"kind": "kincal-tree"``: its
frames, shared coordinates, rank, fit and every global coordinate once) and one ordinary CAL.json
per frame, ``OUT.<frame>.json``. Where a CAL.json is expected, the tree's file is refused in one
line that names the per-frame files (:func:`tree_refusal`, raised by the one CAL.json reader);
``kincal show OUT.json`` reads it with :func:`tree_summary_from_dict`.
"""

from __future__ import annotations

from pathlib import Path

from ...errors import KincalInputError
from ._check import _Check

__all__ = ["TREE_KIND", "is_tree_document", "tree_frame_files", "tree_refusal", "tree_summary_from_dict"]

#: The ``kind`` of a kinematic tree's OUT.json.
TREE_KIND = "kincal-tree"


def is_tree_document(d) -> bool:
    """Whether a parsed JSON document is a kinematic tree's OUT.json."""
    return isinstance(d, dict) and d.get("kind") == TREE_KIND


def tree_frame_files(d: dict, source: str) -> dict[str, str]:
    """Frame → its CAL.json, beside ``source`` (the names the tree recorded, in the tree file's folder)."""
    frames = [str(f) for f in d.get("frames", []) if isinstance(f, str)]
    cals = d.get("calibrations") if isinstance(d.get("calibrations"), dict) else {}
    here = Path(source)
    stem = here.name[:-5] if here.name.lower().endswith(".json") else here.name
    out = {}
    for f in frames:
        name = Path(str(cals[f])).name if isinstance(cals.get(f), str) else f"{stem}.{f}.json"
        out[f] = str(here.with_name(name))
    return out


def tree_refusal(d: dict, source: str) -> KincalInputError:
    """The one-line error for a tree's OUT.json given where one chain's CAL.json is expected."""
    files = tree_frame_files(d, source)
    frames = ", ".join(files) or "none"
    return KincalInputError(f"a kinematic tree's calibration (frames {frames}), not one chain's CAL.json",
                            file=source,
                            hint="give one frame's file: " + " or ".join(files.values()) if files else
                            "give one frame's OUT.<frame>.json")


def tree_summary_from_dict(d, source: str) -> dict:
    """Check what ``kincal show`` reads of a tree's OUT.json and return it (the mapping itself).

    Raises
    ------
    KincalInputError
        Naming ``source`` and the key: not a tree's file, a missing key, a wrong type.
    """
    c = _Check(source)
    if not is_tree_document(d):
        c.fail("kind" if isinstance(d, dict) else None, f"not a kinematic tree's calibration (kind {TREE_KIND})",
               hint="pass the -o file of kincal calibrate --frame-of")
    for i, f in enumerate(c.listof(c.get(d, "frames")[0], "frames")):
        c.string(f, f"frames[{i}]")
    for i, f in enumerate(c.listof(c.get(d, "shared")[0], "shared")):
        c.string(f, f"shared[{i}]")
    for key in ("rank", "complete_count", "unknowns"):
        c.integer(*c.get(d, key))
    fit = c.mapping(c.get(d, "fit")[0], "fit")
    for key in ("cost_initial", "cost", "sigma0"):
        c.number(*c.get(fit, key, "fit"))
    for i, row in enumerate(c.listof(c.get(d, "parameters")[0], "parameters")):
        k = f"parameters[{i}]"
        c.mapping(row, k)
        c.string(*c.get(row, "name", k))
        c.string(*c.get(row, "unit", k), ("mm", "rad"))
        c.string(*c.get(row, "status", k))
        c.number(*c.get(row, "change", k))
        c.number(*c.get(row, "std", k), allow_none=True)
        for j, f in enumerate(c.listof(*c.get(row, "frames", k))):
            c.string(f, f"{k}.frames[{j}]")
    return d
