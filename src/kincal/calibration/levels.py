"""Calibration levels: which of a model's error coordinates a calibration identifies, by role.

A level names a set of coordinate *roles*, the same for every arm and convention:

``registration``   the rig frames only — ``tracker_T_base`` (``base.*``) and ``flange_T_target``
                   (``tool.*``); the arm keeps its nominal geometry.
``joint-offsets``  the rig frames and each joint's zero (the "mastering" most controllers take:
                   θ_i of a revolute joint, d_i of a prismatic one).
``geometric``      the complete model (every error coordinate the data determine): the default.

:func:`coordinate_roles` tells each error coordinate's role from its name, the one place that
knows how the conventions name them (:mod:`kincal.kinematics.models`: ``base.*`` / ``tool.*`` for
the rig frames in every convention; the DH family's ``theta{i}`` / ``d{i}`` for the joint zeros).
ZRM and POE have no joint-zero coordinate — a zero offset turns every later axis — so a level
that identifies zeros but not the geometry runs in the arm's Hayati-MDH table
(:func:`identification_convention`) and the result is converted back, exactly. Joint-error terms
(``--compliance``, ``--transmission``) are no part of a level: their own options decide them.

``calibrate(..., level=…, fixed=…, free=…)``: ``fixed`` (``--fix``) keeps coordinates at nominal
and ``free`` (``--free``) identifies coordinates the level would keep, on top of the level
(:func:`level_fixed`); every name is checked first (:func:`check_names`), before any fit or fold.
A level is a :class:`Level` in :data:`LEVEL_REGISTRY`; :data:`LEVELS` lists the names.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable
from dataclasses import dataclass

from ..errors import KincalInputError
from ..kinematics.models import KinematicModel
from ..kinematics.tree import ZERO_PREFIX
from ..registry import Registry

__all__ = ["AUTO", "DEFAULT_LEVEL", "LEVELS", "LEVEL_REGISTRY", "Level", "ROLES", "ZERO_CONVENTIONS", "check_names",
           "coordinate_roles", "identification_convention", "level_choices", "level_fixed"]

#: The roles of error coordinates: rig frames, joint zeros, the rest of the geometry, joint-error terms.
ROLES = ("rig", "zero", "geometry", "joint-error")
#: Conventions whose error coordinates include each joint's zero (θ_i revolute, d_i prismatic).
ZERO_CONVENTIONS = ("dh", "craig-mdh", "hayati-mdh")


@dataclass(frozen=True)
class Level:
    """One calibration level.

    Attributes
    ----------
    name : str
        ``calibrate --level`` / CAL.json ``options.level``.
    roles : frozenset of str
        The roles (of :data:`ROLES`, joint-error terms aside) whose coordinates it identifies.
    description : str
        One line for help texts and ``kincal show``.
    """

    name: str
    roles: frozenset
    description: str


LEVEL_REGISTRY: Registry[Level] = Registry("calibration level")
LEVEL_REGISTRY.register(Level("registration", frozenset({"rig"}),
                              "the rig frames only (tracker_T_base, flange_T_target); nominal geometry"))
LEVEL_REGISTRY.register(Level("joint-offsets", frozenset({"rig", "zero"}),
                              "the rig frames and the joint zeros (mastering)"))
LEVEL_REGISTRY.register(Level("geometric", frozenset({"rig", "zero", "geometry"}),
                              "the complete geometric model"))
#: Names of the registered levels (a live view of :data:`LEVEL_REGISTRY`).
LEVELS = LEVEL_REGISTRY.names
DEFAULT_LEVEL = "geometric"
#: ``--level auto``: the level (or the reduced complete model) chosen by cross-validation
#: (:mod:`kincal.calibration.auto`); its names are checked against the complete model's.
AUTO = "auto"


def level_choices() -> tuple[str, ...]:
    """What ``--level`` takes: the registered levels and :data:`AUTO`."""
    return (*LEVELS, AUTO)

_INDEXED = re.compile(r"([a-z]+)(\d+)$")


def coordinate_roles(model: KinematicModel) -> dict[str, str]:
    """The role (of :data:`ROLES`) of each of ``model``'s error coordinates, in their order.

    ``base.*`` / ``tool.*``: ``rig``; a kinematic tree's ``zero.<joint>``: ``zero``; in the DH family
    ``theta{i}`` of a revolute joint and ``d{i}`` of a prismatic one: ``zero``; the coordinates of a
    :class:`~kincal.calibration.joint_errors.JointErrorModel`'s terms: ``joint-error``; the rest
    (link lengths, twists, axis directions, ZRM's ``b``, POE's twists and ``M``): ``geometry``.
    """
    extra = set(getattr(model, "joint_error_names", ()))
    zeros = model.convention in ZERO_CONVENTIONS
    jt = model.joint_types
    out = {}
    for name in model.error_names:
        role = "geometry"
        if name in extra:
            role = "joint-error"
        elif name.startswith(("base.", "tool.")):
            role = "rig"
        elif name.startswith(ZERO_PREFIX):  # a kinematic tree's joint zero (kinematics.tree.TreeModel)
            role = "zero"
        elif zeros and (m := _INDEXED.fullmatch(name)) and 1 <= int(m.group(2)) <= len(jt):
            kind = jt[int(m.group(2)) - 1]
            if (m.group(1), kind) in (("theta", "R"), ("d", "P")):
                role = "zero"
        out[name] = role
    return out


def _level(level: str) -> Level:
    if level == AUTO:  # at most the complete model
        return LEVEL_REGISTRY[DEFAULT_LEVEL]
    if level not in LEVEL_REGISTRY:
        close = difflib.get_close_matches(str(level), level_choices(), n=1, cutoff=0.5)
        raise KincalInputError(f"unknown calibration level {level!r}" + (f" (did you mean {close[0]!r}?)" if close
                                                                        else ""),
                               key="--level", hint=f"use one of {', '.join(level_choices())}")
    return LEVEL_REGISTRY[level]


def identification_convention(level: str, convention: str) -> str:
    """The convention ``level`` identifies in when the method's is ``convention``: the method's own,
    except for a level with joint zeros but no other geometry on ZRM / POE, which have no zero
    coordinate — then ``hayati-mdh``."""
    roles = _level(level).roles
    if "zero" in roles and "geometry" not in roles and convention not in ZERO_CONVENTIONS:
        return "hayati-mdh"
    return convention


def check_names(names: Iterable[str], model: KinematicModel, option: str, where: str = "") -> None:
    """Refuse a name that is not one of ``model``'s error coordinates: one line, with the close matches.

    ``option`` is the flag for the message (``--fix``, ``--free``); ``where`` describes the model
    (default: "the {convention} model").
    """
    valid = model.error_names
    bad = [n for n in names if n not in valid]
    if not bad:
        return
    close = difflib.get_close_matches(bad[0], valid, n=3, cutoff=0.6)
    verb = {"--fix": "fix", "--free": "free"}.get(option, option)
    where = where or f"the {model.convention} model"
    raise KincalInputError(f"cannot {verb} {bad[0]!r}: no such error coordinate in {where}"
                           + (f" (did you mean {', '.join(close)}?)" if close else ""), key=option,
                           hint=f"choose from {', '.join(valid)}")


def level_fixed(model: KinematicModel, level: str = DEFAULT_LEVEL, fixed: Iterable[str] = (),
                free: Iterable[str] = (), where: str = "") -> set[str]:
    """The error coordinates of ``model`` to keep at nominal: those ``level`` leaves out, plus
    ``fixed``, minus ``free``.

    Raises
    ------
    KincalInputError
        An unknown level, a name that is not one of ``model``'s error coordinates (one line with the
        close matches), or a name both fixed and freed.
    """
    lv = _level(level)
    fixed, free = set(fixed), set(free)
    check_names(sorted(fixed), model, "--fix", where)
    check_names(sorted(free), model, "--free", where)
    both = sorted(fixed & free)
    if both:
        raise KincalInputError(f"{both[0]!r} is both fixed and freed", key="--free",
                               hint="name it in one of --fix / --free")
    out = {n for n, role in coordinate_roles(model).items() if role != "joint-error" and role not in lv.roles}
    return (out | fixed) - free
