"""Calibration methods: the convention each identifies in, whether it is the paper's literal
variant, and the model it hands back (:mod:`kincal.calibration.calibrate` describes each one).

A method is a :class:`Method` in :data:`METHOD_REGISTRY`; :data:`METHODS` lists their names
(``calibrate --method``, CAL.json ``method``). Another method is one more ``register`` call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..kinematics.convert import paper_cpa, to_hayati_mdh
from ..kinematics.models import HayatiMDHModel, KinematicModel
from ..registry import Registry

__all__ = ["Method", "METHOD_REGISTRY", "METHODS"]


@dataclass(frozen=True)
class Method:
    """What :func:`~kincal.calibration.calibrate.calibrate` does for one method name.

    Attributes
    ----------
    name : str
    convention : str
        The convention the identification runs in (a key of
        :data:`~kincal.kinematics.models.CONVENTIONS`).
    paper : bool
        The seed paper's literal variant: the rig frames (and ZRM's ``b1``) stay at the
        closed-form registration, and the QR takes the paper's column priority.
    convert : callable or None
        ``(geometry, robot, meas) -> KinematicModel``: the model handed back, from the identified
        rigid geometry (fk in the tracker frame) and the model-joint measurements; None hands back
        the identified model itself.
    rigid_base : bool
        Whether the model handed back has a rigid base (False: the paper's CPA fits a general T0).
    """

    name: str
    convention: str
    paper: bool = False
    convert: Callable | None = None
    rigid_base: bool = True


def _exact_mdh(geometry: KinematicModel, robot, meas) -> KinematicModel:
    """The exact conversion to Hayati MDH, each joint in the form (DH or Hayati) of the robot's own table."""
    ref = to_hayati_mdh(robot.model) if not isinstance(robot.model, HayatiMDHModel) else robot.model
    return to_hayati_mdh(geometry, reference=ref)


def _paper_cpa(geometry: KinematicModel, robot, meas) -> KinematicModel:
    """The paper's CPA conversion with a T0 fitted over the measured joints (eq 18)."""
    return paper_cpa(geometry, meas.q)


#: The calibration methods by name, in the order :data:`METHODS` lists them.
METHOD_REGISTRY: Registry[Method] = Registry("method")
METHOD_REGISTRY.register(Method("zrm", "zrm"))
METHOD_REGISTRY.register(Method("hayati-mdh", "hayati-mdh"))
METHOD_REGISTRY.register(Method("zrm-mdh", "zrm", convert=_exact_mdh))
METHOD_REGISTRY.register(Method("poe", "poe"))
METHOD_REGISTRY.register(Method("dh", "dh"))
METHOD_REGISTRY.register(Method("paper-zrm", "zrm", paper=True))
METHOD_REGISTRY.register(Method("paper-mdh", "hayati-mdh", paper=True))
METHOD_REGISTRY.register(Method("paper-zrm-mdh", "zrm", paper=True, convert=_paper_cpa, rigid_base=False))

#: Names of the registered methods (a live view of :data:`METHOD_REGISTRY`).
METHODS = METHOD_REGISTRY.names
