"""The calibration pipeline: register the rig, analyse, identify, convert, validate.

Methods
-------
``zrm``            the paper's ZRM identification, complete: tracker_T_base, unit axes, b vectors,
                   flange_T_target identified jointly, redundant coordinates fixed by QR.
``hayati-mdh``     direct Hayati-MDH identification (the paper's baseline), complete.
``zrm-mdh``        ``zrm`` then the exact conversion to Hayati MDH (the table a controller takes).
``poe``, ``dh``    the same pipeline in those conventions (DH is incomplete for parallel axes).
``paper-zrm``      the text literally: ZRM axes and b_2…b_{n+1} only, rig frames fixed at the
                   closed-form registration (no base / tool refinement).
``paper-mdh``      the paper's MDH baseline literally: MDH table only, rig frames fixed.
``paper-zrm-mdh``  ``paper-zrm`` then the paper's CPA conversion with a fitted T0 (eq 18).

Each is a :class:`~kincal.calibration.methods.Method` in
:data:`~kincal.calibration.methods.METHOD_REGISTRY`; the joint-error terms the pipeline can add
are :data:`~kincal.calibration.joint_errors.JOINT_ERROR_REGISTRY`'s.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import KincalInputError
from ..fileio import file_sha256
from ..kinematics.convert import convert, fk_discrepancy, to_poe, to_zrm
from ..kinematics.models import KinematicModel
from ..kinematics.transforms import inv_T
from ..measurements import Measurements
from ..robots import Robot
from .auto import select_model
from .compliance import information_criteria
from .identify import (
    ERROR_MODEL_REGISTRY,
    Identifiability,
    Weights,
    analyze,
    error_statistics,
    fit_rig,
    get_error_model,
    levenberg_marquardt,
)
from .joint_errors import JOINT_ERROR_REGISTRY, JointErrorModel, with_joint_errors
from .levels import AUTO, DEFAULT_LEVEL, LEVELS, identification_convention, level_fixed
from .methods import METHOD_REGISTRY, METHODS, Method
from .prior import Prior
from .quality import check_fit
from .result import UNDETERMINED_BY_POSITIONS, Calibration, CalibrationResult, coordinate_values
from .start import starting_model

__all__ = ["METHODS", "UNDETERMINED_BY_POSITIONS", "Calibration", "CalibrationResult", "calibrate", "coordinate_values",
           "validate", "minimum_poses", "cross_validate", "compliance_cv_check", "joint_error_cv_check",
           "check_coordinates"]


def _free_set(method: Method, model: KinematicModel, fixed: set[str], level: str = DEFAULT_LEVEL,
              free: set[str] = frozenset()) -> set[str]:
    names = set(model.error_names)
    fixed = level_fixed(model, level, fixed, free, _where(method, model, level))  # names checked: one line
    if method.paper:
        names = {n for n in names if not n.startswith(("base.", "tool.", "b1."))}
    return names - fixed


def _paper_priority(model: KinematicModel) -> list[str]:
    """The column order that reproduces the paper's Table 2: axes first, then b from the tool back.

    With it the QR of the TX60's ZRM fixes exactly the paper's b2y, b3y, b5y, b4z, b6z.
    """
    geo = [n for n in model.error_names if not n.startswith(("base.", "tool."))]
    lengths = [n for n in geo if n.startswith("b") and n[1].isdigit()]
    return [n for n in geo if n not in lengths] + lengths[::-1]


def _check_joint_count(robot: Robot, meas: Measurements, what: str = "the measurements"):
    if meas.n_joints != robot.n_joints:
        raise KincalInputError(f"{what} have {meas.n_joints} joint columns, robot {robot.name} has "
                               f"{robot.n_joints} joints", file=meas.source, hint="check the --robot option")


def minimum_poses(n_parameters: int, error_model: str) -> int:
    """Fewest poses whose equations outnumber ``n_parameters`` (one redundant equation for σ0).

    A pose gives :attr:`~kincal.calibration.identify.ErrorModel.equations` independent equations:
    6 with orientation (``pose``, ``paper12``), 3 without.
    """
    k = ERROR_MODEL_REGISTRY[error_model].equations
    return (n_parameters + 1 + k - 1) // k


def _check_data(meas: Measurements, error_model: str, analysis: Identifiability, prior_rows: int = 0):
    k = ERROR_MODEL_REGISTRY[error_model].equations
    if meas.n_poses < minimum_poses(max(len(analysis.kept) - prior_rows, 0), error_model):
        raise KincalInputError(f"{meas.n_poses} poses give {meas.n_poses * k} equations for "
                               f"{len(analysis.kept)} identifiable parameters", file=meas.source,
                               hint="measure more poses (at least 3× the parameter count is advisable)")
    spread = np.ptp(meas.q, axis=0)
    if np.all(spread < np.deg2rad(1.0)):
        raise KincalInputError("all poses are nearly identical (every joint varies by less than 1°)",
                               file=meas.source, hint="measure poses spread over the workspace")


def calibrate(robot: Robot, meas: Measurements, method: str = "zrm", error_model: str | None = None,
              weights: Weights | None = None, loss: str = "linear", fixed: set[str] | None = None,
              validation: Measurements | None = None, rank_tol: float = 1e-7, max_iter: int = 100,
              input_file: str | None = None, compliance: str | None = None,
              payload_kg: float | None = None, model_choice: bool = True,
              transmission: bool = False, compliance_alpha: float | None = 0.05,
              level: str = DEFAULT_LEVEL, free: set[str] | None = None, prior: Prior | None = None,
              **term_options: Any) -> Calibration:
    """Calibrate ``robot`` from ``meas`` with ``method`` (see the module docstring).

    Parameters
    ----------
    robot : Robot
        Nominal robot; its controller map turns ``meas.q`` into model joint values.
    meas : Measurements
        ``q`` = the controller's joint readings (rad / mm), as in every kincal CSV.
    error_model : {"pose", "position", "paper12"}, optional
        Default: ``pose`` for full-pose data, ``position`` otherwise.
    fixed : set of str, optional
        Error coordinates to keep at their nominal values (``--fix``), on top of ``level``.
    level : {"registration", "joint-offsets", "geometric", "auto"}, default "geometric"
        Which coordinates to identify, by role (:mod:`.levels`): the rig frames only, with the joint
        zeros, or the complete model; ``auto`` chooses among these and the complete model reduced by
        backward elimination, by 5-fold cross-validation (:mod:`.auto`; the record in
        ``result.options["model_selection"]``, the coordinates it drops kept at nominal).
        ``joint-offsets`` on a ZRM / POE method identifies in the
        arm's Hayati-MDH table and converts the result (exactly) to the method's convention.
    free : set of str, optional
        Error coordinates to identify although ``level`` keeps them at nominal (``--free``).
    validation : Measurements, optional
        Held-out poses; their statistics before and after land in ``result.validation``.
    compliance : {"auto", "dynamics", "lumped"}, optional
        Identify joint compliance under gravity with the geometry (:mod:`.compliance`); ``auto``
        takes ``dynamics`` when the robot file has link masses. ``result.model`` then deflects the
        joints (a :class:`~kincal.calibration.joint_errors.JointErrorModel` with a gravity term).
    payload_kg : float, optional
        Payload during the measurements, kg (the ``dynamics`` form; default the robot file's).
    model_choice : bool, default True
        With ``compliance`` / ``transmission``: also fit without each and compare (BIC/AIC, a
        warning when the extra parameters do not pay). Cross-validation folds skip it: only their
        held-out error is used.
    transmission : bool, default False
        Identify the first harmonic of each revolute joint's transmission error (gear
        eccentricity, :mod:`.transmission`) with the geometry; the QR drops the harmonics these
        data cannot tell from the geometry. ``result.model`` then applies them.
    compliance_alpha : float or None, default 0.05
        ``lumped`` form: family-wise level of the backward elimination of insignificant
        coefficients (:mod:`.selection`; ``result.elimination``); None keeps every coefficient
        the QR keeps.
    prior : Prior, optional
        A prior on the geometry about the robot's model (:mod:`.prior`: tolerances, or an earlier
        calibration passed as ``robot``): a MAP fit, whose covariance is the posterior's. Its rig-frame
        coordinates are dropped (a new measurement set registers its own tracker and target), its
        ``hold`` coordinates fixed; a prior of another convention than the identification's is
        refused (:func:`~kincal.calibration.prior.prior_from_calibration`).
    **term_options
        The keywords of further registered joint-error terms (their
        :attr:`~kincal.calibration.joint_errors.JointErrorKind.off` keys), e.g. ``scale=True``
        for a term whose ``option`` is ``scale``.

    Raises
    ------
    KincalInputError
        Data that cannot identify the model (too few or degenerate poses, wrong joint count);
        ``paper-zrm-mdh`` on an arm where its conversion loses more than a real arm's error.

    Notes
    -----
    ``result.warnings`` holds the fit-quality warnings of :func:`kincal.calibration.quality.check_fit`.
    """
    if method not in METHODS:
        raise KincalInputError(f"unknown method {method!r}", hint=f"use one of {', '.join(METHODS)}")
    spec = METHOD_REGISTRY[method]
    if level not in (*LEVELS, AUTO) or (spec.paper and level != DEFAULT_LEVEL):
        check_coordinates(robot, method, level)  # raises: one line
    options = _term_options(term_options, compliance=compliance, payload_kg=payload_kg, transmission=transmission,
                            compliance_alpha=compliance_alpha)
    for kind in JOINT_ERROR_REGISTRY.values():
        if kind.check_options is not None:
            kind.check_options(options)
    _check_joint_count(robot, meas)
    meas = robot.model_measurements(meas)  # controller readings → the model's joint variables
    error_model = error_model or ("pose" if meas.full_pose else "position")
    weights = weights or Weights.from_measurements(meas)
    asked, user_fixed, selection = level, set(fixed or ()), None
    if level == AUTO:  # the level (or the reduced complete model) the data support: .auto
        check_coordinates(robot, method, level, fixed, free, **options)
        selection = select_model(lambda lv: starting_model(robot.model, identification_convention(lv, spec.convention)),
                                 lambda lv, mdl: _free_set(spec, mdl, user_fixed & set(mdl.error_names), lv,
                                                           set(free or ()) & set(mdl.error_names)),
                                 meas, weights, error_model, rank_tol=rank_tol, max_iter=max_iter, loss=loss)
        level, fixed = selection.level, user_fixed | set(selection.dropped) | set(selection.redundant)
        if prior is None and selection.prior is not None:  # a shrunk complete model: its MAP fit
            prior = selection.prior
    convention = identification_convention(level, spec.convention)
    start = starting_model(robot.model, convention)
    # "Before": nominal geometry with the best rig frames — the fair baseline.
    nominal, before = fit_rig(start, meas, weights, error_model, max_iter=max_iter)
    before_rigid = before
    tracker_T_world = before.base @ inv_T(start.base)
    before, wrapped = with_joint_errors(robot, before, tracker_T_world, options)
    terms = before.terms if wrapped else ()
    before_wrapped = before
    freed = set(free or ())  # --free: on top of the level
    if prior is not None and prior.convention not in (None, before.convention):
        raise KincalInputError(f"the prior {prior.source} is of a {prior.convention} identification; this one "
                               f"identifies in {before.convention}", hint="use the earlier calibration's --method "
                                                                           "(and --level)")
    free = _free_set(spec, before, set(fixed or ()) | set(prior.hold if prior is not None else ()), level, freed)
    priority = _paper_priority(before) if spec.paper else None
    if prior is not None:
        prior.check_names(before.error_names)
        prior = prior.without(("base.", "tool."))
    analysis = analyze(before, meas, weights, error_model, free=free, rank_tol=rank_tol, priority=priority,
                       prior=prior)
    # Coordinates the QR keeps but these poses cannot determine (e.g. transmission harmonics over a
    # short joint travel): fixed at 0 as well.
    unsupported = {t.kind: list(JOINT_ERROR_REGISTRY[t.kind].unsupported(before, meas, weights, error_model,
                                                                         analysis.kept))
                   for t in terms if JOINT_ERROR_REGISTRY[t.kind].unsupported is not None}
    weak = [n for names in unsupported.values() for n in names]
    if weak:
        analysis = analyze(before, meas, weights, error_model, free=free - set(weak), rank_tol=rank_tol,
                           priority=priority, prior=prior)
        analysis = replace(analysis, names=analysis.names + tuple(weak), redundant=analysis.redundant + tuple(weak))
    if selection is not None and selection.redundant:  # held by the choice: redundant, as the complete model's QR said
        held = tuple(n for n in selection.redundant if n not in analysis.names)
        analysis = replace(analysis, names=analysis.names + held, redundant=analysis.redundant + held)
    _check_data(meas, error_model, analysis, 0 if prior is None else len(prior.rows(analysis.kept)))
    # Every method starts from the best rig fit; the paper's variants keep those rig frames frozen
    # (their free set has no base/tool coordinates), as the paper set its base up in the tracker software.
    fit = levenberg_marquardt(before, meas, analysis.kept, weights, error_model, max_iter=max_iter, loss=loss,
                              prior=prior)
    fit, analysis = _hold_lost_substitutes(before, meas, fit, analysis, weights, error_model, rank_tol, priority, prior,
                                           max_iter, loss)
    elimination = None
    for t in terms:
        refine = JOINT_ERROR_REGISTRY[t.kind].refine
        step = None if refine is None else refine(before, meas, fit, weights, error_model, max_iter, loss, options)
        if step is not None:
            fit, elimination = step
    identified = fit.model
    tracker_T_base = identified.base @ inv_T(start.base)
    model, disc = method_model(spec, robot, identified, convention, tracker_T_base, meas)
    before = before_rigid  # the fair "before" stays the rigid nominal arm
    res = Calibration.from_models(method, robot, model, tracker_T_base, identified, error_model, nominal=nominal,
                                  before=before, analysis=analysis, fit=fit, conversion_discrepancy=disc,
                                  elimination=elimination)
    res.fit_stats = {"before": error_statistics(before, meas, frame=tracker_T_base),
                     "after": error_statistics(model, meas, frame=tracker_T_base)}
    if validation is not None:
        res.validation = validate(res, validation)
    res.options = {"method": method, "error_model": error_model, "loss": loss, "rank_tol": rank_tol,
                   "fixed": sorted(user_fixed), "n_poses": meas.n_poses, "level": asked}
    if selection is not None:
        res.options["model_selection"] = selection.to_dict()
    if freed:
        res.options["free"] = sorted(freed)
    if prior is not None:
        res.options["prior"] = {"source": prior.source, "coordinates": len(prior.names)}
    for kind in JOINT_ERROR_REGISTRY.values():
        t = identified.term(kind.kind) if wrapped else None
        res.options[kind.option] = kind.recorded(None if t is None else t[0])
    for kind, names in unsupported.items():
        res.options[f"{kind}_unsupported"] = names
    res.provenance = {"kincal_version": __version__, "created": _dt.datetime.now(_dt.timezone.utc).isoformat(),
                      "input_file": input_file or meas.source,
                      "input_sha256": file_sha256(input_file or meas.source) if (input_file or meas.source)
                      and Path(input_file or meas.source).exists() else None,
                      "robot": robot.name}
    res.warnings = check_fit(res, meas, weights)
    if wrapped and model_choice:
        for t in before_wrapped.terms:
            kind = JOINT_ERROR_REGISTRY[t.kind]
            choice = _term_choice(res, before_wrapped.without(t.kind), meas, weights, error_model, max_iter, loss,
                                  free)
            choice = choice if kind.choice_record is None else kind.choice_record(res, choice)
            res.options[kind.choice_key] = choice
            if kind.warnings is not None:
                res.warnings.extend(kind.warnings(choice))
    return res


def _hold_lost_substitutes(before, meas, fit, analysis, weights, error_model, rank_tol, priority, prior,
                           max_iter, loss, rounds: int = 3):
    """The fit again without the coordinates its QR kept at the start but the fitted model cannot determine.

    The QR decides the free set at the starting model. A coordinate it takes in place of a fixed one
    (``--fix`` of a member of a redundant group: the group's last member is then kept) is independent
    there only by the nominal's special structure when the fitted geometry no longer has it; the
    fit's normal matrix is then singular along that direction and its covariance meaningless
    (σ of 1e5 mm on a TX60 with ``--fix u4.w2``). So the rank analysis is repeated at the fitted
    model on the kept set; coordinates it finds redundant are held at their start values (they are
    recorded as redundant) and the fit is repeated, until the fitted model determines every free
    coordinate (at most ``rounds`` times). A fit whose free set stays determined is returned as is.
    """
    lost: set[str] = set()
    for _ in range(rounds):
        again = analyze(fit.model, meas, weights, error_model, free=set(analysis.kept), rank_tol=rank_tol,
                        priority=priority, prior=prior)
        gone = [n for n in analysis.kept if n not in set(again.kept)]
        if not gone:
            break
        lost |= set(gone)
        new = analyze(before, meas, weights, error_model, free=set(analysis.kept) - lost, rank_tol=rank_tol,
                      priority=priority, prior=prior)
        held = tuple(n for n in analysis.names if n not in set(new.names))  # the earlier redundant and the lost
        analysis = replace(new, names=new.names + held, redundant=new.redundant + held)
        fit = levenberg_marquardt(before, meas, analysis.kept, weights, error_model, max_iter=max_iter, loss=loss,
                                  prior=prior)
    return fit, analysis


def check_coordinates(robot: Robot, method: str = "zrm", level: str = DEFAULT_LEVEL, fixed=None, free=None,
                      **options: Any) -> None:
    """Check ``method``, ``level`` and the ``fixed`` / ``free`` names against the coordinates
    :func:`calibrate` will identify (the rigid model of the level's convention and the joint-error
    terms ``options`` ask for), before any data are fitted.

    Raises
    ------
    KincalInputError
        An unknown method or level, a level the method does not take, or a name that is not an
        error coordinate (one line with the close matches and the valid names).
    """
    if method not in METHODS:
        raise KincalInputError(f"unknown method {method!r}", hint=f"use one of {', '.join(METHODS)}")
    spec = METHOD_REGISTRY[method]
    if level not in (*LEVELS, AUTO) or (spec.paper and level != DEFAULT_LEVEL):
        level_fixed(robot.model, level)  # an unknown level: one line with the close match
        raise KincalInputError(f"method {method} is the paper's geometric identification; --level {level} does "
                               "not apply to it", key="--level", hint="use --method zrm-mdh (or zrm, hayati-mdh, poe)")
    start = starting_model(robot.model, identification_convention(level, spec.convention))
    names = {k for kind in JOINT_ERROR_REGISTRY.values() for k in kind.off}
    term_options = {k: v for k, v in options.items() if k in names}
    model, _ = with_joint_errors(robot, start, np.eye(4), term_options)
    level_fixed(model, level, fixed or (), free or (), _where(spec, model, level))


def _where(method: Method, model: KinematicModel, level: str) -> str:
    """Which model a coordinate name must belong to, for the one-line refusal of a wrong one."""
    why = f"--level {level}" if model.convention != method.convention else f"method {method.name}"
    return f"the {model.convention} model {why} identifies in"


def method_model(spec, robot, identified, convention: str, tracker_T_base: np.ndarray, meas=None):
    """The identified model (identified in ``convention``; a JointErrorModel keeps its terms) in the
    method's own form — its ``convert`` or, when it was identified in another convention, exactly in
    its convention — and the FK discrepancy of that conversion (mm; None when none was needed)."""
    if spec.convert is None and convention == spec.convention:
        return identified, None
    wrapped = isinstance(identified, JointErrorModel)
    geometry = identified.geometry if wrapped else identified
    model = (spec.convert(geometry, robot, meas) if spec.convert is not None
             else _in_convention(geometry, starting_model(robot.model, spec.convention), tracker_T_base))
    disc = fk_discrepancy(geometry, model, limits=robot.limits)
    return (identified.with_geometry(model) if wrapped else model), disc


def _in_convention(geometry: KinematicModel, own_start: KinematicModel, tracker_T_base: np.ndarray) -> KinematicModel:
    """``geometry`` (identified in another convention, fk in the tracker frame) exactly in the
    convention of ``own_start`` (the method's starting model), its lines in the same base frame."""
    if own_start.convention in ("zrm", "poe"):
        return (to_zrm if own_start.convention == "zrm" else to_poe)(geometry, base=tracker_T_base @ own_start.base)
    return convert(geometry, own_start.convention, reference=own_start)


def _term_options(extra: dict, **builtin) -> dict:
    """The joint-error terms' ``calibrate`` keywords: the built-in ones and those of further
    registered terms (any other keyword is refused as Python refuses an unknown one)."""
    known = {key for kind in JOINT_ERROR_REGISTRY.values() for key in kind.off}
    for key in extra:
        if key not in known or key in builtin:
            raise TypeError(f"calibrate() got an unexpected keyword argument {key!r}")
    return builtin | extra


def _term_choice(res, reduced, meas: Measurements, weights: Weights, error_model: str, max_iter: int, loss: str,
                 free: set[str]) -> dict:
    """BIC / AIC of the fit against the same fit with the ``reduced`` model (one joint-error term
    fewer; same data, weights, free geometry). Keys ``n_parameters`` (extra free coordinates),
    ``kept`` (their names), ``bic``/``aic``/``cost`` and the same ``…_without``."""
    names = set(reduced.error_names)
    an = analyze(reduced, meas, weights, error_model, free={n for n in free if n in names},
                 rank_tol=res.options["rank_tol"])
    fit0 = levenberg_marquardt(reduced, meas, an.kept, weights, error_model, max_iter=max_iter, loss=loss)
    L = meas.n_poses * get_error_model(error_model, meas).rows
    with_t = information_criteria(res.fit.cost, L, len(res.fit.free))
    without = information_criteria(fit0.cost, L, len(fit0.free))
    return {"n_parameters": int(len(res.fit.free) - len(fit0.free)),
            "kept": [n for n in res.fit.free if n not in names],
            "bic": with_t["bic"], "bic_without": without["bic"], "aic": with_t["aic"], "aic_without": without["aic"],
            "cost": float(res.fit.cost), "cost_without": float(fit0.cost)}


def compliance_cv_check(res, cv_with: dict, cv_without: dict) -> None:
    """Add the k-fold verdict (same folds with and without compliance) to ``res``'s model choice and warnings."""
    joint_error_cv_check(res, "compliance", cv_with, cv_without)


def joint_error_cv_check(res, kind: str, cv_with: dict, cv_without: dict) -> None:
    """Add the k-fold verdict (the same folds with and without the ``kind`` term) to ``res``'s model
    choice and warnings."""
    spec = JOINT_ERROR_REGISTRY[kind]
    mc = res.options[spec.choice_key]
    mc["cv_pos_mean"], mc[spec.cv_without_key] = cv_with["total"]["pos_mean"], cv_without["total"]["pos_mean"]
    if spec.warnings is not None:
        res.warnings.extend(w for w in spec.warnings(mc) if w.code == f"{kind}-cv")


def validate(res: Calibration, meas: Measurements) -> dict:
    """Before / after statistics of a calibration on held-out measurements (robot base axes).

    ``meas.q`` are controller readings, as for :func:`calibrate`.
    """
    _check_joint_count(res.nominal_robot, meas, "the validation data")
    meas = res.nominal_robot.model_measurements(meas)
    return {"before": error_statistics(res.before, meas, frame=res.tracker_T_base),
            "after": error_statistics(res.model, meas, frame=res.tracker_T_base)}


def residual_table(res: Calibration, meas: Measurements,
                   validation: Measurements | list[Measurements] | None = None) -> dict:
    """Per-pose errors before and after calibration, one row per pose, as named columns.

    Columns: ``set`` (``calibration`` / ``validation``), ``line`` (line of the pose in its file), ``name``
    (the pose's name, when the data have names),
    ``dx_before_mm`` … ``dp_before_mm`` (measured − predicted position in the robot base axes and its
    norm), ``rot_before_mrad`` (norm of the orientation error; full-pose data only), the same
    ``…_after…``, and ``outlier`` (1 where the robust fit flagged the pose). ``meas`` and
    ``validation`` hold the controller's joint readings, as given to :func:`calibrate`. With several
    validation sets (a list) the ``set`` of each is ``validation:`` and its file.
    """
    vals = validation if isinstance(validation, list) else [] if validation is None else [validation]
    sets = [("calibration", meas)] + ([("validation", vals[0])] if len(vals) == 1 else
                                      [(f"validation:{v.source}", v) for v in vals])
    full = all(m.full_pose for _, m in sets)
    named = any(m.names is not None for _, m in sets)
    cols: dict[str, list] = {"set": [], "line": []} | ({"name": []} if named else {})
    for tag in ("before", "after"):
        for k in ("dx", "dy", "dz", "dp"):
            cols[f"{k}_{tag}_mm"] = []
        if full:
            cols[f"rot_{tag}_mrad"] = []
    cols["outlier"] = []
    outliers = set(res.fit.outlier_rows)
    for name, m in sets:
        m = res.nominal_robot.model_measurements(m)  # controller readings → model joints, as calibrate did
        cols["set"] += [name] * m.n_poses
        cols["line"] += [int(r) for r in m.rows]
        if named:
            cols["name"] += list(m.names) if m.names is not None else [""] * m.n_poses
        for tag, model in (("before", res.before), ("after", res.model)):
            s = error_statistics(model, m, frame=res.tracker_T_base)
            e = np.asarray(s["pos_error"])
            for j, k in enumerate(("dx", "dy", "dz")):
                cols[f"{k}_{tag}_mm"] += e[:, j].tolist()
            cols[f"dp_{tag}_mm"] += list(s["pos_norm"])
            if full:
                cols[f"rot_{tag}_mrad"] += (np.asarray(s["rot_norm"]) * 1e3).tolist()
        cols["outlier"] += [int(name == "calibration" and int(r) in outliers) for r in m.rows]
    return cols


def cross_validate(robot: Robot, meas: Measurements, k: int, seed: int = 0, **options) -> dict:
    """k-fold cross-validation by pose: calibrate on k − 1 folds, score the held-out one, k times.

    Poses are dealt into ``k`` folds of near-equal size after a seeded shuffle (so a file measured
    along a path does not put one region in one fold). Every fold is calibrated with the same
    ``options`` as :func:`calibrate` (method, error model, loss, fixed coordinates, …) and scored
    by :func:`validate` (robot base axes).

    Returns
    -------
    dict
        ``k``, ``seed``, ``folds``: per fold ``n_train``, ``n_test``, ``rows`` (file lines held out),
        ``pos_mean``, ``pos_rms``, ``pos_max`` (mm) and, with orientation, ``rot_mean``, ``rot_rms``
        (rad); ``total``: the same statistics pooled over every held-out pose (each pose is held
        out exactly once).

    Raises
    ------
    KincalInputError
        ``k`` < 2 or more than the poses, or a training fold too small to identify the model.
    """
    n = meas.n_poses
    if not isinstance(k, (int, np.integer)) or k < 2 or k > n:
        raise KincalInputError(f"--cv {k}: needs 2 ≤ K ≤ {n} (the number of poses)", file=meas.source,
                               hint="use e.g. --cv 5 (each fold holds out a fifth of the poses)")
    check_coordinates(robot, **options)  # a wrong --level / --fix / --free name is no fold's fault
    order = np.random.default_rng(seed).permutation(n)
    folds = np.array_split(order, k)
    out_folds, pos, rot = [], [], []
    for i, test_idx in enumerate(folds):
        train_idx = np.sort(np.concatenate([f for j, f in enumerate(folds) if j != i]))
        test_idx = np.sort(test_idx)
        try:
            res = calibrate(robot, meas.subset(train_idx), **options, model_choice=False)
        except KincalInputError as exc:
            raise KincalInputError(f"--cv {k}: fold {i + 1} trains on {len(train_idx)} poses, too few ({exc.message})",
                                   file=meas.source, hint="use fewer folds or measure more poses") from None
        st = validate(res, meas.subset(test_idx))["after"]
        row = {"fold": i + 1, "n_train": int(len(train_idx)), "n_test": int(len(test_idx)),
               "rows": [int(r) for r in meas.rows[test_idx]],
               **{key: st[key] for key in ("pos_mean", "pos_rms", "pos_max")}}
        pos.extend(st["pos_norm"])
        if "rot_mean" in st:
            row.update(rot_mean=st["rot_mean"], rot_rms=st["rot_rms"])
            rot.extend(st["rot_norm"])
        out_folds.append(row)
    pos = np.asarray(pos)
    total = {"n": int(n), "pos_mean": float(pos.mean()), "pos_rms": float(np.sqrt((pos**2).mean())),
             "pos_max": float(pos.max())}
    if rot:
        rot = np.asarray(rot)
        total.update(rot_mean=float(rot.mean()), rot_rms=float(np.sqrt((rot**2).mean())))
    return {"k": int(k), "seed": int(seed), "folds": out_folds, "total": total}
