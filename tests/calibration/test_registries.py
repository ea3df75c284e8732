"""Registries: one list of names per kind of variant, and a new variant is one class + one registration.

A toy joint-error term (a scale error of joint 2's angle), a toy error model and a toy method are
registered inside the tests, used through the ordinary pipeline without editing any kincal
module, and unregistered afterwards. The CLI's choice lists are checked against the library's.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import click
import numpy as np
import pytest

from kincal.calibration.calibrate import METHODS, calibrate, cross_validate, joint_error_cv_check
from kincal.calibration.compliance import FORM_CHOICES
from kincal.calibration.identify import (
    ERROR_MODEL_REGISTRY,
    ERROR_MODELS,
    LOSSES,
    ErrorModel,
    Weights,
    analyze,
    fit_rig,
    levenberg_marquardt,
)
from kincal.calibration.joint_errors import (
    JOINT_ERROR_REGISTRY,
    TERM_KINDS,
    JointErrorKind,
    JointErrorModel,
    term_type,
)
from kincal.calibration.levels import level_choices
from kincal.calibration.methods import METHOD_REGISTRY, Method
from kincal.calibration.plan import CRITERIA
from kincal.calibration.prior import THERMAL
from kincal.calibration.quality import QualityWarning
from kincal.calibration.recalibration import DRIFT_SOURCES
from kincal.cli import cli
from kincal.instruments import INSTRUMENTS
from kincal.instruments.camera import MOUNTINGS
from kincal.io.bag import CLOCKS
from kincal.io.images import BOARDS, DICTIONARIES
from kincal.io.programs import DIALECTS
from kincal.io.tracker import EULER_CONVENTIONS
from kincal.iso9283.path import PATH_KINDS
from kincal.kinematics.convert import convert
from kincal.kinematics.models import CONVENTIONS
from kincal.kinematics.transforms import rotation_error
from kincal.registry import Registry
from kincal.report.scene import ARM_DRAWINGS
from kincal.robots import load_robot
from kincal.sim.instrument_scenes import PLANE_READINGS
from kincal.sim.instruments import SIMULATED_INSTRUMENTS
from kincal.sim.simulate import simulate_sets
from kincal.units import LENGTH_UNITS

TX60 = load_robot("staubli-tx60")
SCALE_URAD = 3000.0  # the toy's true value: joint 2 turns 0.3 % more than its encoder says


# -- the toy joint-error term: what a new term module holds -------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class ScaleTerm:
    """Scale error of one joint's angle: ``Δq_j = 1e-6 · θ · q_j`` (θ in µrad/rad)."""

    joint: int = 1
    kind: ClassVar[str] = "scale"

    def names(self, geometry) -> tuple[str, ...]:
        return (f"sc{self.joint + 1}",)

    def units(self, geometry) -> tuple[str, ...]:
        return ("urad/rad",)

    def basis(self, geometry, q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, float))
        B = np.zeros((q.shape[0], 1, geometry.n_joints))
        B[:, 0, self.joint] = 1e-6 * q[:, self.joint]
        return B

    def zero_pose_terms(self, geometry, theta, frame_T_fk=None) -> dict:
        return {"joint": self.joint + 1, "values": [float(v) for v in theta]}

    @classmethod
    def from_zero_pose_terms(cls, geometry, block: dict, fk_T_frame=None):
        return cls(int(block["joint"]) - 1), np.asarray(block["values"], float)


def _scale_warnings(choice: dict) -> list[QualityWarning]:
    out = []
    if choice["bic"] >= choice["bic_without"]:
        out.append(QualityWarning("scale-not-supported", "the joint scale does not pay for itself"))
    cv, cv0 = choice.get("cv_pos_mean"), choice.get("cv_pos_mean_without")
    if cv is not None and cv0 is not None and cv >= cv0:
        out.append(QualityWarning("scale-cv", "cross-validation: no better with the joint scale"))
    return out


SCALE = JointErrorKind(
    kind="scale", term_type=ScaleTerm, option="scale", off={"scale": False},
    build=lambda robot, model, tracker_T_world, options: ScaleTerm() if options.get("scale") else None,
    recorded=lambda term: term is not None, warnings=_scale_warnings,
    checks=lambda res, thresholds: [QualityWarning("scale-checked", "the scale term's own check ran")])


@pytest.fixture
def scale_term():
    JOINT_ERROR_REGISTRY.register(SCALE)
    try:
        yield SCALE
    finally:
        JOINT_ERROR_REGISTRY.unregister("scale")


@pytest.fixture(scope="module")
def scaled_data():
    """TX60 twin, 40 + 30 poses, whose joint 2 stands at (1 + 3e-3) × its reading."""
    (cal, val), _ = simulate_sets(TX60, (40, 30), seed=4)
    factor = 1.0 + 1e-6 * SCALE_URAD

    def read(m):  # the encoder reports q2 / factor while the arm stands at q2
        q = m.q.copy()
        q[:, 1] /= factor
        return dataclasses.replace(m, q=q)

    return read(cal), read(val)


def test_a_registered_term_is_listed_and_read_back(scale_term):
    assert TERM_KINDS == ("compliance", "transmission", "scale") and term_type("scale") is ScaleTerm
    geo = convert(TX60.model, "zrm")
    m = JointErrorModel(geo, (ScaleTerm(),), [SCALE_URAD])
    assert m.error_names[-1] == "sc2" and m.joint_error_kinds == ("scale",)
    back = JointErrorModel.from_zero_pose_terms(geo, m.zero_pose_terms())
    assert isinstance(back.terms[0], ScaleTerm) and back.terms[0].joint == 1
    np.testing.assert_array_equal(back.theta, [SCALE_URAD])
    q = np.random.default_rng(0).uniform(-2, 2, (5, 6))
    np.testing.assert_allclose(back.fk(q), geo.fk(q + m.deflection(q)), atol=1e-12)


def test_a_registered_term_is_gone_after_unregistering(scale_term):
    JOINT_ERROR_REGISTRY.unregister("scale")
    try:
        assert "scale" not in TERM_KINDS and TERM_KINDS == ("compliance", "transmission")
        with pytest.raises(ValueError, match="unknown joint-error kind 'scale'"):
            term_type("scale")
        with pytest.raises(TypeError, match="unexpected keyword argument 'scale'"):
            calibrate(TX60, simulate_sets(TX60, (10,), seed=1)[0][0], scale=True)
    finally:
        JOINT_ERROR_REGISTRY.register(SCALE)  # the fixture unregisters it


def test_a_registered_term_is_fitted_by_the_pipeline(scale_term, scaled_data):
    cal, val = scaled_data
    rigid = calibrate(TX60, cal, validation=val)
    res = calibrate(TX60, cal, validation=val, scale=True)
    # identified where it is, and it predicts the held-out poses better than the rigid geometry can
    (term, theta), = [res.model.term("scale")]
    std = dict(zip(res.fit.free, res.fit.std))["sc2"]
    assert isinstance(term, ScaleTerm) and abs(theta[0] - SCALE_URAD) < 5 * std and std < 0.1 * SCALE_URAD
    assert res.validation["after"]["pos_mean"] < 0.1 * rigid.validation["after"]["pos_mean"]
    # every place that switches on terms took it from the registry
    row = {r["name"]: r for r in res.parameter_rows()}["sc2"]
    assert row["value_of"] == "scale" and row["status"] == "identified" and row["unit"] == "urad/rad"
    assert res.options["scale"] is True and rigid.options["scale"] is False
    assert res.options["compliance"] is None and res.options["transmission"] is False
    choice = res.options["scale_choice"]
    assert choice["n_parameters"] == 1 and choice["kept"] == ["sc2"] and choice["bic"] < choice["bic_without"]
    codes = [w.code for w in res.warnings]
    assert "scale-checked" in codes and "scale-not-supported" not in codes  # check_fit ran the term's check
    # the cross-validation verdict goes through the term's description too
    cv_with = cross_validate(TX60, cal, 2, scale=True)
    cv_without = cross_validate(TX60, cal, 2, **SCALE.off)
    joint_error_cv_check(res, "scale", cv_with, cv_without)
    assert choice["cv_pos_mean"] < choice["cv_pos_mean_without"] and "scale-cv" not in [w.code for w in res.warnings]
    joint_error_cv_check(res, "scale", cv_without, cv_with)  # a worse held-out error warns
    assert "scale-cv" in [w.code for w in res.warnings]


def test_a_registered_error_model_drives_residuals_jacobian_and_fit():
    # the pose residuals with the rotation rows counted twice: the pose model with σ_r halved
    em = ErrorModel("pose-2r", 6, 6, lambda Rm, R: 2.0 * rotation_error(Rm, R), lambda model, q, Jr: [2.0 * Jr])
    ERROR_MODEL_REGISTRY.register(em)
    try:
        assert ERROR_MODELS[-1] == "pose-2r"
        (meas,), _ = simulate_sets(TX60, (30,), seed=2)
        _, rig = fit_rig(convert(TX60.model, "zrm"), meas)
        w = Weights.from_measurements(meas)
        w2 = Weights(w.sigma_p, w.sigma_r / 2)
        a, b = analyze(rig, meas, w, "pose-2r"), analyze(rig, meas, w2, "pose")
        assert a.kept == b.kept and a.n_rows == b.n_rows
        np.testing.assert_allclose(a.singular_values, b.singular_values, rtol=1e-9)
        fa = levenberg_marquardt(rig, meas, a.kept, w, "pose-2r")
        fb = levenberg_marquardt(rig, meas, b.kept, w2, "pose")
        assert fa.converged and fa.cost == pytest.approx(fb.cost, rel=1e-8)
    finally:
        ERROR_MODEL_REGISTRY.unregister("pose-2r")
    assert ERROR_MODELS == ("pose", "position", "paper12")


def test_a_registered_method_runs_through_calibrate():
    METHOD_REGISTRY.register(Method("zrm-poe", "zrm", convert=lambda geometry, robot, meas: convert(geometry, "poe")))
    try:
        assert "zrm-poe" in METHODS
        (meas,), _ = simulate_sets(TX60, (40,), seed=5)
        res = calibrate(TX60, meas, method="zrm-poe")
        assert res.identified_model.convention == "zrm" and res.model.convention == "poe"
        assert res.conversion_discrepancy[0] < 1e-6 and res.options["method"] == "zrm-poe"
    finally:
        METHOD_REGISTRY.unregister("zrm-poe")
    assert "zrm-poe" not in METHODS


def test_registry_refuses_a_second_entry_under_one_name_and_names_follow_it():
    reg: Registry = Registry("thing")
    names = reg.names
    reg.register(Method("a", "zrm"))
    with pytest.raises(ValueError, match="thing 'a' is already registered"):
        reg.register(Method("a", "poe"))
    reg.register(Method("b", "poe"))
    assert names == ("a", "b") and names[:1] == ("a",) and names + ("c",) == ("a", "b", "c")
    assert ", ".join(names) == "a, b" and repr(names) == "('a', 'b')" and names.index("b") == 1
    assert reg["b"].convention == "poe" and list(reg) == ["a", "b"]
    reg.unregister("a")
    assert names == ("b",) and "a" not in names


# -- one list of names: the CLI's choices are the library's --------------------------------------
#: Library constant of each choice option of the CLI (same option name: the same list everywhere).
LIBRARY_LISTS = {
    "--method": METHODS, "--error-model": ERROR_MODELS, "--loss": LOSSES, "--compliance-form": FORM_CHOICES,
    "--to": tuple(CONVENTIONS), "--model": tuple(CONVENTIONS), "--criterion": CRITERIA, "--dialect": tuple(DIALECTS),
    "--length-unit": tuple(LENGTH_UNITS), "--euler": tuple(EULER_CONVENTIONS),
    # every registered instrument: those with a data file of their own, and the tracker (tracker measurements)
    "--instrument": tuple(n for n, _ in INSTRUMENTS.items()),
    "--level": level_choices(), "--drift-thermal": THERMAL, "--drift-sources": DRIFT_SOURCES,
    "--board": BOARDS, "--dictionary": DICTIONARIES, "--mounting": MOUNTINGS, "--path": PATH_KINDS, "--clock": CLOCKS,
    "--arm": tuple(ARM_DRAWINGS),
}
#: Options whose list is another one on some commands: simulate / demo --instrument take the tracker
#: and every simulated instrument (kincal.sim.instruments), the camera included; so does plan --instrument.
COMMAND_LISTS = {(c, "--instrument"): ("tracker", *SIMULATED_INSTRUMENTS) for c in ("simulate", "demo", "plan")}
COMMAND_LISTS |= {(c, "--plane-reading"): PLANE_READINGS for c in ("simulate", "demo", "plan")}
#: Choice options with no library constant yet (frames, output kinds, angle units).
NO_LIBRARY_CONSTANT = {"--angle-unit", "--frame", "--output"}


def _cli_choices() -> dict[tuple[str, str], tuple[str, ...]]:
    out = {}

    def walk(cmd, path):
        for p in cmd.params:
            if isinstance(p.type, click.Choice):
                out[(path, max(p.opts, key=len))] = tuple(p.type.choices)
        if isinstance(cmd, click.Group):
            ctx = click.Context(cmd)
            for name in cmd.list_commands(ctx):
                walk(cmd.get_command(ctx, name), f"{path} {name}".strip())

    walk(cli, "")
    return out


def test_every_cli_choice_list_is_a_library_list():
    choices = _cli_choices()
    assert ("calibrate", "--method") in choices and ("analyze", "--error-model") in choices
    unexplained = {key for key in choices
                   if key[1] not in LIBRARY_LISTS and key[1] not in NO_LIBRARY_CONSTANT and key not in COMMAND_LISTS}
    assert not unexplained, f"CLI choice lists with no library constant: {sorted(unexplained)}"
    for (command, option), values in choices.items():
        if (command, option) in COMMAND_LISTS:
            assert set(values) == set(COMMAND_LISTS[command, option]), f"kincal {command} {option}"
        elif option in LIBRARY_LISTS:
            assert set(values) == set(LIBRARY_LISTS[option]), f"kincal {command} {option}"
