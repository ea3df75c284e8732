"""The built-in robot files: where they are and what ``kincal robots`` lists, without numpy.

The built-in arms are robot files (``docs/robot-format.md``) shipped in ``kincal/robots/data``.
:func:`kincal.robots.load_robot` reads and validates one completely (numpy model included);
listing them needs only four top-level entries of each file, so :func:`summaries` reads just
those (YAML parsing only: no numpy, no models), which keeps ``kincal robots`` a fast command.
``tests/test_builtin_robots.py`` checks that every summary agrees with the full load, so the
two cannot drift apart.

This module lives outside :mod:`kincal.robots` on purpose: importing anything inside that
package runs its ``__init__``, which imports numpy and the kinematic models.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["DATA_DIR", "RobotSummary", "builtin_names", "builtin_path", "summaries"]

#: Folder of the built-in robot files, ``<name>.yaml`` each.
DATA_DIR = Path(__file__).resolve().parent / "robots" / "data"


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


def summaries() -> list[RobotSummary]:
    """Name, convention, joint count and description of every built-in robot, in name order.

    Read from the files' top-level keys only (the files are kincal's own, validated in full by
    the test suite through :func:`kincal.robots.load_robot`).
    """
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    out = []
    for name in builtin_names():
        data = yaml.load(builtin_path(name).read_text(encoding="utf-8"), Loader=loader)
        out.append(RobotSummary(name=data["name"], convention=data["convention"], n_joints=len(data["joints"]),
                                description=data.get("description", "")))
    return out
