"""Calibration from the observation blocks of any instruments, alone or mixed (issue 18).

:func:`calibrate_observations` is :func:`~kincal.calibration.calibrate.calibrate` for blocks of
:mod:`kincal.instruments` (distances to pivots, plane contacts, fixed points, pixels, tracker
poses — any mix): it starts from the nominal arm, registers the rig frames in closed form on the
blocks that measure frames directly (:meth:`~kincal.instruments.base.Observations.measured_frames`,
a tracker), runs the stacked rank analysis (:func:`~kincal.calibration.stack.analyze_stack`) and
the stacked Levenberg–Marquardt fit (:func:`~kincal.calibration.stack.fit_stack`) over the
model's coordinates and every block's own unknowns, and returns the one result type,
:class:`~kincal.calibration.result.Calibration`. Nothing here names an instrument.

What the result says about the frames:

* every block observes the same frame of the arm, the model's tool (a tracker's SMR seated in the
  ballbar's cup, the probe's tip): ``flange_T_target`` is that frame;
* the model's world is the instruments' common world. When some block determines the base
  frame (the QR keeps all six ``base.*`` coordinates: a tracker in the mix), the world is that
  instrument's (the tracker frame) and ``tracker_T_base`` is identified. When none does
  (distances, contacts, a camera whose pose absorbs the base), the base coordinates stay at the
  nominal's, the world is the robot's own base frame by convention, ``tracker_T_base`` is the
  identity, :attr:`Calibration.base_determined` is False, the six base coordinates have status
  ``undetermined`` and ``options["frame"]`` says so. The arm's own geometry (positions relative to
  its base) is determined all the same;
* ``position_only`` when no block sees the observed frame's orientation (its
  :attr:`~kincal.instruments.base.Observations.orientation`): the tool's rotation is then undetermined.

Each block's contribution is kept on the result (:attr:`Calibration.instruments`): its
observations and rows, its residual RMS before and after in its own units
(:meth:`~kincal.instruments.base.Observations.row_units`: mm, px, rad), the RMS of its weighted
residuals (its σ0: about 1 when its stated σ is right) and its identified unknowns with their σ.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import KincalInputError
from ..fileio import file_sha256
from ..instruments.base import Nuisance, Observations
from ..kinematics.transforms import inv_T
from ..robots import Robot
from .calibrate import _free_set, _term_options, method_model, starting_model
from .identify import FitResult, Weights, error_statistics, fit_rig
from .joint_errors import JOINT_ERROR_REGISTRY, with_joint_errors
from .levels import AUTO, DEFAULT_LEVEL, LEVELS, identification_convention
from .methods import METHOD_REGISTRY, METHODS
from .quality import QualityWarning, block_misfit
from .result import UNDETERMINED_BY_BASE, Calibration
from .stack import StackFit, before_and_analysis, fit_stack, predicted_frames

__all__ = ["calibrate_observations", "block_contribution", "validate_block", "matching_block",
           "block_residuals", "residual_rows_table", "observation_warnings", "BASE_NOT_DETERMINED"]

#: ``options["frame"]`` of a calibration whose instruments do not determine the robot's base frame.
BASE_NOT_DETERMINED = "instrument world, base frame not determined"
#: A block whose weighted residual RMS exceeds this after the fit is named in a warning.
BLOCK_SIGMA0_LIMIT = 3.0


def _source(sources, i: int) -> str | None:
    return None if sources is None else str(sources[i])


def _start(model, blocks: Sequence[Observations], max_iter: int):
    """The starting model: ``model`` with the rig frames registered on the first block that measures
    frames directly (closed form, then the rig-only least squares), else ``model`` itself."""
    for block in blocks:
        meas = block.measured_frames()
        if meas is not None:
            error_model = "pose" if meas.full_pose else "position"
            _, fitted = fit_rig(model, meas, Weights.from_measurements(meas), error_model, max_iter=max_iter)
            return fitted, meas
    return model, None


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else 0.0


def block_contribution(block: Observations, before: StackFit, after: StackFit, i: int,
                       source: str | None = None) -> dict:
    """What block ``i`` of a stacked fit contributed, JSON-ready.

    Keys: ``instrument``, ``file`` (``source``), ``observations``, ``rows``, ``settings``
    (:meth:`~kincal.instruments.base.Observations.settings`), ``units`` (the distinct row units),
    ``rms_before`` / ``rms_after`` (unit → RMS of the unweighted residuals, measured minus
    predicted, at ``before`` (the nominal arm, the block's unknowns fitted) and ``after``),
    ``sigma0`` (RMS of the block's weighted residuals after the fit) and ``nuisance``
    (``names``, ``units``, ``values``, ``std``: the block's identified unknowns, σ None where not finite).
    """
    units = block.row_units()
    sig = block.row_sigma()
    out = {"instrument": block.instrument, "file": source, "observations": int(block.n),
           "rows": int(block.n * block.rows), "settings": block.settings(), "units": list(dict.fromkeys(units))}
    weighted = {}
    for tag, sf in (("before", before), ("after", after)):
        r = block.residuals(predicted_frames(sf.model, block), sf.stack.nuisances[i])
        weighted[tag] = r
        e = r * sig
        out[f"rms_{tag}"] = {u: _rms(e[:, [k for k, ku in enumerate(units) if ku == u]]) for u in out["units"]}
    out["sigma0"] = _rms(weighted["after"])
    nu = after.stack.nuisances[i]
    offset = sum(len(n) for n in after.stack.nuisances[:i])
    fitted = dict(zip(after.fit.free, np.asarray(after.fit.std, dtype=float)))  # a held value has no σ
    std = [fitted.get(n, np.nan) for n in after.stack.nuisance_names[offset:offset + len(nu)]]
    out["nuisance"] = {"names": list(nu.names), "units": list(nu.units), "values": nu.values.tolist(),
                       "std": [float(s) if np.isfinite(s) else None for s in std]}
    return out


def _scores(block: Observations, model, nuisance, units) -> tuple[dict, dict, np.ndarray]:
    """Per unit: RMS of the rows and RMS over observations of the norm of its rows (measured − predicted);
    and the weighted residuals."""
    r = block.residuals(predicted_frames(model, block), nuisance)
    e = r * block.row_sigma()
    all_units = block.row_units()
    rms, norm = {}, {}
    for u in units:
        cols = [k for k, ku in enumerate(all_units) if ku == u]
        rms[u] = _rms(e[:, cols])
        norm[u] = float(np.sqrt(np.mean(np.sum(e[:, cols] ** 2, axis=1)))) if len(e) else 0.0
    return rms, norm, r


def _shared_nuisance(block: Observations, sf: StackFit, i: int):
    """``block``'s unknowns with the values stack block ``i`` has for them (the same pivots, planes, ...):
    that block's own when the names agree; for some of them, taken by name where the values are plain
    coordinates (a :class:`~kincal.instruments.base.Nuisance`, not a chart about a reference such as a
    plane's normal)."""
    own = sf.stack.nuisances[i]
    start = block.nuisance(predicted_frames(sf.model, block))
    if tuple(start.names) == tuple(own.names):
        return own
    if type(own) is not Nuisance:
        raise ValueError(f"the held-out {block.instrument} observations hold {len(start.names)} of the "
                         f"calibration's {len(own.names)} unknowns; this instrument's are scored on the same ids only")
    value = dict(zip(own.names, own.values))
    return start.with_values(np.array([value[n] for n in start.names], dtype=float))


def matching_block(blocks: Sequence[Observations], nuisances, held: Observations, model) -> int:
    """The calibration block whose identified unknowns a held-out block shares: the first of its
    instrument whose nuisance names cover the held-out block's (the same pivots, planes, cones, camera);
    -1 when none does."""
    names = set(held.nuisance(predicted_frames(model, held)).names)
    for i, (b, nu) in enumerate(zip(blocks, nuisances)):
        if b.instrument == held.instrument and names <= set(nu.names):
            return i
    return -1


def validate_block(held: Observations, i: int, before: StackFit, after: StackFit, source: str | None = None) -> dict:
    """Scores of held-out observations ``held`` of calibration block ``i``'s instrument, with that block's
    identified unknowns (its pivots, planes, ...), in the instrument's own quantity, JSON-ready.

    Keys: ``instrument``, ``file``, ``block`` (``i``), ``observations``, ``rows``, ``units``,
    ``rms_before`` / ``rms_after`` (unit → RMS of the rows, measured − predicted, at ``before`` and
    ``after``, each with its own unknowns), ``error_before`` / ``error_after`` (unit → RMS over the
    observations of the norm of their rows: a distance, a tip-to-point distance, a reprojection) and
    ``sigma0`` (RMS of the weighted residuals after).
    """
    units = list(dict.fromkeys(held.row_units()))
    out = {"instrument": held.instrument, "file": source, "block": int(i), "observations": int(held.n),
           "rows": int(held.n * held.rows), "units": units}
    for tag, sf in (("before", before), ("after", after)):
        rms, norm, r = _scores(held, sf.model, _shared_nuisance(held, sf, i), units)
        out[f"rms_{tag}"], out[f"error_{tag}"] = rms, norm
    out["sigma0"] = _rms(r)
    return out


def block_residuals(res: Calibration, blocks: Sequence[Observations], validation: Sequence[Observations] = ()
                    ) -> list[dict]:
    """Per-row residuals (measured − predicted, the rows' units) of a calibration from instruments made
    in memory, before and after, for its blocks and its held-out ones: one dict per block with
    ``set`` (``calibration`` / ``validation``), ``block`` (the calibration block whose unknowns apply),
    ``instrument``, ``units`` (k,), ``sigma``, ``before``, ``after`` (N, k)."""
    before, after = res.stack_fits
    out = []
    held = [v["block"] for v in res.instrument_validation]
    for kind, group, which in (("calibration", blocks, range(len(blocks))), ("validation", validation, held)):
        for b, i in zip(group, which):
            row = {"set": kind, "block": int(i), "instrument": b.instrument, "units": b.row_units(),
                   "sigma": b.row_sigma()}
            for tag, sf in (("before", before), ("after", after)):
                row[tag] = b.residuals(predicted_frames(sf.model, b), _shared_nuisance(b, sf, i)) * row["sigma"]
            out.append(row)
    return out


def residual_rows_table(res: Calibration, blocks: Sequence[Observations], validation: Sequence[Observations] = (),
                        sources: Sequence[str] | None = None, validation_sources: Sequence[str] | None = None,
                        block_columns: dict | None = None) -> dict:
    """:func:`block_residuals` as the columns of one long table (``calibrate --residuals``): one line per
    residual row — ``set``, ``file``, then the ``block_columns`` (name → one value per block, the
    calibration blocks then the held-out ones: a tree's ``frame``), ``instrument``, ``observation``
    (its index in the block), ``row`` (within the observation), ``unit`` (mm, px; mrad for a tracker's
    rotation rows), ``sigma``, ``before``, ``after`` (measured − predicted)."""
    extra = dict(block_columns or {})
    names = ("set", "file", *extra, "instrument", "observation", "row", "unit", "sigma", "before", "after")
    out = {k: [] for k in names}
    n_cal = len(blocks)
    for j, b in enumerate(block_residuals(res, blocks, validation)):
        file = _source(sources, j) if j < n_cal else _source(validation_sources, j - n_cal)
        N, k = b["before"].shape
        scale = np.array([1e3 if u == "rad" else 1.0 for u in b["units"]])
        units = ["mrad" if u == "rad" else u for u in b["units"]]
        for key, values in extra.items():
            out[key] += [values[j]] * (N * k)
        for i in range(N):
            for r in range(k):
                for key, v in (("set", b["set"]), ("file", file or ""), ("instrument", b["instrument"]),
                               ("observation", i), ("row", r), ("unit", units[r]),
                               ("sigma", float(b["sigma"][i, r] * scale[r])),
                               ("before", float(b["before"][i, r] * scale[r])),
                               ("after", float(b["after"][i, r] * scale[r]))):
                    out[key].append(v)
    return out


def _model_fit(sf: StackFit, m: int) -> FitResult:
    """The stacked fit restricted to its first ``m`` free coordinates (the model's): the marginal
    covariance of a subset is the sub-block, so σ and correlations are the stack's."""
    f = sf.fit
    return FitResult(f.model, tuple(f.free[:m]), np.asarray(f.delta)[:m], np.asarray(f.std)[:m],
                     np.asarray(f.correlation)[:m, :m], f.cost, f.cost_initial, f.iterations, f.converged, f.message,
                     (), f.pose_weights, f.sigma0)


def calibrate_observations(robot: Robot, blocks: Sequence[Observations], method: str = "zrm",
                           fixed: set[str] | None = None, loss: str = "linear", rank_tol: float = 1e-7,
                           max_iter: int = 100, sources: Sequence[str] | None = None,
                           validation: Sequence[Observations] = (),
                           validation_sources: Sequence[str] | None = None, level: str = DEFAULT_LEVEL,
                           free: set[str] | None = None, compliance: str | None = None,
                           payload_kg: float | None = None, transmission: bool = False,
                           **term_options) -> Calibration:
    """Calibrate ``robot`` from observation blocks of any instruments (see the module docstring).

    Parameters
    ----------
    robot : Robot
        Nominal robot. The blocks hold model joint values (rad / mm), as
        :func:`kincal.io.observations.read_observations` makes them.
    blocks : sequence of Observations
        One block per data file; all observe the model's tool frame.
    method : str
        A method of :data:`~kincal.calibration.methods.METHODS` that is not the paper's literal
        variant (``zrm``, ``zrm-mdh``, ``hayati-mdh``, ``poe``, ``dh``).
    fixed : set of str, optional
        Error coordinates to keep at their nominal values.
    loss, rank_tol, max_iter
        As for :func:`~kincal.calibration.calibrate.calibrate`.
    sources : sequence of str, optional
        The file of each block, named in errors, the provenance and each block's contribution.
    validation : sequence of Observations
        Held-out blocks of the same instruments (the same pivots, planes, cones, camera: a calibration
        block's identified unknowns apply), scored in their own quantity (:func:`validate_block`) into
        ``instrument_validation``; ``validation_sources`` their files.
    level : {"registration", "joint-offsets", "geometric"}, default "geometric"
        Which coordinates to identify, by role (:mod:`.levels`), as for
        :func:`~kincal.calibration.calibrate.calibrate` (``joint-offsets`` on ZRM / POE identifies in
        the Hayati-MDH table and converts back exactly); what the instruments cannot see stays held
        within it. ``auto`` chooses by cross-validation over tracker poses and is refused here.
    free : set of str, optional
        Error coordinates to identify although ``level`` keeps them (``--free``).
    compliance, payload_kg, transmission, **term_options
        Joint-error terms identified with the geometry, as for ``calibrate``: the chain's Jacobian at
        each observed frame turns every term's joint-error columns into each block's rows. Not run
        here: the lumped compliance's backward elimination (``compliance_alpha`` must be None: every
        coefficient the stacked QR keeps is fitted), the transmission's σ screen of harmonics and the
        with/without model choice, which read tracker poses.

    Returns
    -------
    Calibration
        With ``instruments`` (each block's contribution, :func:`block_contribution`),
        ``base_determined``, ``options["instruments"]`` and ``options["frame"]``; ``fit`` covers the
        model's coordinates (the blocks' unknowns are in ``instruments``); ``fit_stats`` are the
        tracker statistics of the first block that measures frames, else empty.

    Raises
    ------
    KincalInputError
        An unknown or paper method, no blocks, data that cannot place a block's own unknowns (a
        lone pivot, collinear contacts), fewer equations than identifiable parameters, or a held-out
        block of no calibration block's instrument and unknowns.
    """
    if method not in METHODS:
        raise KincalInputError(f"unknown method {method!r}", hint=f"use one of {', '.join(METHODS)}")
    spec = METHOD_REGISTRY[method]
    if spec.paper:
        raise KincalInputError(f"method {method} is the paper's tracker procedure; it does not take instruments",
                               hint="use --method zrm-mdh (or zrm, hayati-mdh, poe, dh)")
    blocks = tuple(blocks)
    if not blocks:
        raise KincalInputError("no observations", hint="give at least one data file")
    for i, b in enumerate(blocks):
        q = b.frame_q()
        if q.shape[-1] != robot.n_joints:
            raise KincalInputError(f"{q.shape[-1]} joint values per observation, robot {robot.name} has "
                                   f"{robot.n_joints} joints", file=_source(sources, i),
                                   hint="check the --robot option")
    if level == AUTO:
        raise KincalInputError("--level auto chooses the model by cross-validation over tracker poses; with "
                               "instrument files it is not available", key="--level",
                               hint=f"use one of {', '.join(LEVELS)}")
    options = _term_options(term_options, compliance=compliance, payload_kg=payload_kg, transmission=transmission)
    if options.pop("compliance_alpha", None) is not None:
        raise KincalInputError("--compliance-alpha (the lumped compliance's backward elimination) needs tracker "
                               "poses; with instrument files every coefficient the QR keeps is fitted",
                               key="--compliance-alpha", hint="drop --compliance-alpha")
    for kind in JOINT_ERROR_REGISTRY.values():
        if kind.check_options is not None:
            kind.check_options(options)
    convention = identification_convention(level, spec.convention)
    start = starting_model(robot.model, convention)
    model0, meas = _start(start, blocks, max_iter)
    rigid0 = model0
    tracker_T_world = model0.base @ inv_T(start.base)
    model0, wrapped = with_joint_errors(robot, model0, tracker_T_world, options)
    freed = set(free or ())
    free = _free_set(spec, model0, set(fixed or ()), level, freed)
    names = set(model0.error_names)
    try:
        before, analysis = before_and_analysis(model0, blocks, free, rank_tol, max_iter)
    except ValueError as exc:  # a block's own unknowns cannot be placed from its data
        i = _failing_block(model0, blocks)
        raise KincalInputError(str(exc), file=_source(sources, i),
                               hint=f"check the {blocks[i].instrument} rows") from None
    kept = [n for n in analysis.kept if n in names]
    equations = sum(b.n * b.equations() for b in blocks)
    n_unknowns = len(analysis.kept)
    if equations <= n_unknowns:
        raise KincalInputError(f"{equations} equations for {n_unknowns} identifiable unknowns "
                               f"({len(kept)} of the arm, {n_unknowns - len(kept)} of the instruments)",
                               file=_source(sources, 0), hint="measure more poses (3× the unknowns is advisable)")
    after = fit_stack(before.model, blocks, free=kept, max_iter=max_iter, loss=loss,
                      nuisance=[n for n in analysis.kept if n not in names])
    identified = after.model
    tracker_T_base = identified.base @ inv_T(start.base)
    model, disc = method_model(spec, robot, identified, convention, tracker_T_base)
    position_only = not any(b.orientation for b in blocks)
    error_model = "position" if position_only else "pose"
    base_determined = not any(n in analysis.redundant for n in UNDETERMINED_BY_BASE)
    # The result's analysis is the arm's: its coordinates, the rank without the instruments' own unknowns
    # (the stack's full figures are in options["stack"]).
    own = [n for n in analysis.names if n not in names]
    model_analysis = replace(analysis, names=tuple(n for n in analysis.names if n in names), kept=tuple(kept),
                             redundant=tuple(n for n in analysis.redundant if n in names),
                             rank=analysis.rank - sum(n in analysis.kept for n in own), error_model=error_model)
    before_model = before.model.geometry if wrapped else before.model  # the fair "before" stays rigid
    res = Calibration.from_models(method, robot, model, tracker_T_base, identified, error_model, nominal=rigid0,
                                  before=before_model, analysis=model_analysis, fit=_model_fit(after, len(kept)),
                                  conversion_discrepancy=disc)
    res.base_determined = base_determined
    res.instruments = [block_contribution(b, before, after, i, _source(sources, i)) for i, b in enumerate(blocks)]
    res.stack_fits = (before, after)
    for j, held in enumerate(validation):
        where = _source(validation_sources, j)
        try:
            i = matching_block(blocks, after.stack.nuisances, held, after.model)
        except ValueError as exc:
            raise KincalInputError(str(exc), file=where, hint=f"check the {held.instrument} rows") from None
        if i < 0:
            raise KincalInputError(f"held-out {held.instrument} observations match no calibration file: none is of "
                                   "that instrument with the same ids (pivots, planes, points)", file=where,
                                   hint="validate on held-out observations of the same instruments, same ids")
        try:
            res.instrument_validation.append(validate_block(held, i, before, after, where))
        except ValueError as exc:
            raise KincalInputError(str(exc), file=where, hint="hold out observations of every id of the "
                                                              "calibration file, or of the same ids") from None
    if meas is not None:
        res.fit_stats = {"before": error_statistics(before_model, meas, frame=tracker_T_base),
                         "after": error_statistics(model, meas, frame=tracker_T_base)}
    res.options = {"method": method, "error_model": error_model, "loss": loss, "rank_tol": rank_tol,
                   "fixed": sorted(fixed or ()), "n_poses": int(sum(b.n for b in blocks)), "level": level,
                   "instruments": [b.instrument for b in blocks],
                   "frame": "tracker" if base_determined else BASE_NOT_DETERMINED,
                   "stack": {"rank": int(analysis.rank), "unknowns": len(analysis.names),
                             "instrument_unknowns": len(own), "summary": analysis.summary(),
                             "gauges": list(analysis.gauges)}}
    if freed:
        res.options["free"] = sorted(freed)
    for kind in JOINT_ERROR_REGISTRY.values():
        t = identified.term(kind.kind) if wrapped else None
        res.options[kind.option] = kind.recorded(None if t is None else t[0])
    files = [str(s) for s in sources] if sources is not None else []
    res.provenance = {"kincal_version": __version__, "created": _dt.datetime.now(_dt.timezone.utc).isoformat(),
                      "input_file": files[0] if files else None, "input_files": files,
                      "input_sha256": [file_sha256(f) if Path(f).exists() else None for f in files],
                      "robot": robot.name}
    res.warnings = observation_warnings(res)
    return res


def _failing_block(model, blocks) -> int:
    """The first block whose own unknowns its data cannot place."""
    for i, b in enumerate(blocks):
        try:
            b.nuisance(predicted_frames(model, b))
        except ValueError:
            return i
    return 0


def observation_warnings(res) -> list[QualityWarning]:
    """The fit-quality warnings of a stacked fit: it did not converge, a block misses the calibrated arm by
    more than :data:`BLOCK_SIGMA0_LIMIT` times its stated σ (``sigma0``), or by far more than that and
    than a real arm's errors (``block-misfit``, a wrong input kincal does not trust:
    :func:`~kincal.calibration.quality.block_misfit`). ``res``: anything with ``fit`` and
    ``instruments`` (:func:`block_contribution`'s), a :class:`Calibration` or a tree's result."""
    out = []
    if not res.fit.converged:
        out.append(QualityWarning("not-converged", f"the fit did not converge ({res.fit.message})"))
    for c in res.instruments:
        where = f" ({c['file']})" if c["file"] else ""
        far = block_misfit(c)
        if far is not None:
            out.append(QualityWarning("block-misfit", f"the {c['instrument']} data{where} miss the calibrated arm "
                                                      f"by {c['sigma0']:.1f} times their stated σ, {far}: "
                                                      "that file, or one fitted with it, is not this robot's "
                                                      "in mm and the stated joints — check its units of x,y,z "
                                                      "and q, its joint columns, its frame and --robot"))
        elif c["sigma0"] > BLOCK_SIGMA0_LIMIT:
            out.append(QualityWarning("sigma0", f"the {c['instrument']} data{where} miss the calibrated arm by "
                                                f"{c['sigma0']:.1f} times their stated σ: check that file's σ "
                                                "columns, its joint columns and that it is this robot's"))
    return out
