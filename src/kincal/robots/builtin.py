"""The built-in robot files: where they are and what ``kincal robots`` lists, without numpy.

The built-in arms are robot files (``docs/robot-format.md``) shipped in ``kincal/robots/data``.
:func:`kincal.robots.robotfile.load_robot` reads and validates one completely (numpy model included);
listing them needs only four top-level entries of each file, so :func:`summaries` reads just
those (no numpy, no models), which keeps ``kincal robots`` a fast command.
``tests/robots/test_builtin_robots.py`` checks that every summary agrees with the full load, so the
two cannot drift apart.

The YAML files are the source (they carry the comments that say where each number comes from);
``index.json`` beside them holds the same documents already parsed, with each file's size and
CRC-32, because parsing YAML (importing PyYAML included) costs a short command ~15 ms where
JSON costs well under one. :func:`builtin_document` uses a file's index entry only while the
file still has the size and checksum recorded there, and parses the YAML otherwise, so an edited
built-in file is never read stale. ``python -m kincal.robots.builtin`` rewrites the index; the
test suite fails when the committed index is out of date.

This module imports neither numpy nor the models (the package face :mod:`kincal.robots` loads
its names on first use), so ``kincal robots`` stays fast.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DATA_DIR", "INDEX", "RobotSummary", "builtin_document", "builtin_names", "builtin_path", "index_entry",
           "summaries", "write_index"]

#: Folder of the built-in robot files, ``<name>.yaml`` each.
DATA_DIR = Path(__file__).resolve().parent / "data"
#: The built-in files already parsed: ``{"format", "robots": {name: {"bytes", "crc32", "document"}}}``.
INDEX = DATA_DIR / "index.json"
_INDEX_FORMAT = "kincal-builtin-index/1"


@dataclass(frozen=True)
class RobotSummary:
    """What ``kincal robots`` shows of one built-in robot file."""

    name: str
    convention: str
    n_joints: int
    description: str


def builtin_names() -> list[str]:
    """Names of the built-in robots, sorted (each is ``DATA_DIR / f"{name}.yaml"``)."""
    return sorted(p.name[:-5] for p in DATA_DIR.iterdir() if p.name.endswith(".yaml"))


def builtin_path(name: str) -> Path:
    """The file of the built-in robot ``name`` (which must be one of :func:`builtin_names`)."""
    return DATA_DIR / f"{name}.yaml"


def index_entry(raw: bytes, document) -> dict:
    """The index record of one built-in file: its size (bytes), CRC-32 and parsed document."""
    return {"bytes": len(raw), "crc32": zlib.crc32(raw), "document": document}


def _read_index() -> dict:
    try:
        index = json.loads(INDEX.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    robots = index.get("robots") if isinstance(index, dict) and index.get("format") == _INDEX_FORMAT else None
    return robots if isinstance(robots, dict) else {}  # anything else: no index, the YAML files are read


def builtin_document(name: str, raw: bytes | None = None, index: dict | None = None):
    """The parsed document of the built-in robot file ``name`` from the index, or None when the
    index has no entry for the file as it is now (missing, or the file's size or CRC-32 differ).

    Parameters
    ----------
    raw : bytes, optional
        The file's content, if already read.
    index : dict, optional
        The index's ``robots`` table, if already read (one read serves every file).
    """
    raw = builtin_path(name).read_bytes() if raw is None else raw
    entry = (_read_index() if index is None else index).get(name)
    if not isinstance(entry, dict) or entry.get("bytes") != len(raw) or entry.get("crc32") != zlib.crc32(raw):
        return None
    return entry.get("document")


def summaries() -> list[RobotSummary]:
    """Name, convention, joint count and description of every built-in robot, in name order.

    Read from the files' top-level keys only (the files are kincal's own, validated in full by
    the test suite through :func:`kincal.robots.robotfile.load_robot`).
    """
    index = _read_index()
    out = []
    for name in builtin_names():
        raw = builtin_path(name).read_bytes()
        data = builtin_document(name, raw, index)
        if data is None:  # not in the index as the file is now: parse it
            import yaml

            data = yaml.load(raw.decode("utf-8"), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
        out.append(RobotSummary(name=data["name"], convention=data["convention"], n_joints=len(data["joints"]),
                                description=data.get("description", "")))
    return out


def write_index(path: Path = INDEX) -> Path:
    """Parse every built-in file with kincal's robot-file reader and write the index (atomically).

    Run ``python -m kincal.robots.builtin`` after editing a file in ``kincal/robots/data``.
    """
    from ..fileio import atomic_write_text  # here, not at import: only the maintenance command writes
    from .safe_load import parse_yaml

    robots = {}
    for name in builtin_names():
        raw = builtin_path(name).read_bytes()
        robots[name] = index_entry(raw, parse_yaml(raw.decode("utf-8"), f"built-in:{name}"))
    atomic_write_text(path, json.dumps({"format": _INDEX_FORMAT, "robots": robots}, indent=1, ensure_ascii=False,
                                       allow_nan=False) + "\n")
    return path


if __name__ == "__main__":
    print(f"wrote {write_index()}")
