"""Robots: the :class:`Robot` type, controller joint maps, the robot file and the built-in arms.

A :class:`Robot` is a kinematic model plus what the model itself does not carry: a name, joint
names and limits, the map between controller joint readings and the model's joint variables
(:class:`~kincal.robots.controller.JointMap`), metadata and the source of the numbers.

Modules: :mod:`~kincal.robots.robot` (the type), :mod:`~kincal.robots.controller` (joint maps),
:mod:`~kincal.robots.robotfile` (the robot file, ``docs/robot-format.md``),
:mod:`~kincal.robots.safe_load` (bounded YAML/JSON parsing), :mod:`~kincal.robots.builtin` (the
shipped arms, listed without numpy).

The names below are loaded on first use (PEP 562), so ``import kincal.robots.builtin`` — what
``kincal robots`` needs — does not import numpy and the models.
"""

from __future__ import annotations

import importlib

__all__ = ["JOINT_NAME_RULE", "NAME_RULE", "JointMap", "Robot", "builtin_names", "controller_from_dict",
           "controller_to_dict", "load_robot", "robot_from_dict", "robot_to_dict", "save_robot"]

_HOME = {
    "Robot": "robot",
    "JointMap": "controller",
    "builtin_names": "builtin",
    "JOINT_NAME_RULE": "robotfile",
    "NAME_RULE": "robotfile",
    "controller_from_dict": "robotfile",
    "controller_to_dict": "robotfile",
    "load_robot": "robotfile",
    "robot_from_dict": "robotfile",
    "robot_to_dict": "robotfile",
    "save_robot": "robotfile",
}


def __getattr__(name: str):
    try:
        module = _HOME[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
