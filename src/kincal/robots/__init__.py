"""Robots: the :class:`Robot` type, controller joint maps, the robot file and the built-in arms.

A :class:`Robot` is a kinematic model plus what the model itself does not carry: a name, joint
names and limits, the map between controller joint readings and the model's joint variables
(:class:`kincal.robots.controller.JointMap`), metadata and the source of the numbers.

Modules: :mod:`kincal.robots.robot` (the type), :mod:`kincal.robots.controller` (joint maps),
:mod:`kincal.robots.robotfile` (the robot file, ``docs/robot-format.md``),
:mod:`kincal.robots.safe_load` (bounded YAML/JSON parsing), :mod:`kincal.robots.builtin` (the
shipped arms, listed without numpy), :mod:`kincal.robots.workspace` (regions of the workspace and
pose sampling in them), :mod:`kincal.robots.flange` (the controllers' flange frames).

The names below are loaded on first use (PEP 562), so ``import kincal.robots.builtin`` — what
``kincal robots`` needs — does not import numpy and the models.
"""

from __future__ import annotations

from .._lazy import lazy_face

_HOMES = {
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
    "CHARACTERISTIC_LENGTH_MM": "workspace",
    "Region": "workspace",
    "frozen_transform": "workspace",
    "jacobian_min_singular_value": "workspace",
    "paper_cube": "workspace",
    "paper_regions": "workspace",
    "sample_poses": "workspace",
    "travel_centre": "workspace",
    "controller_flange": "flange",
    "tool_flange": "flange",
}
__all__ = sorted(_HOMES)
__getattr__, __dir__ = lazy_face(__name__, _HOMES, globals())
