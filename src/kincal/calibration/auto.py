"""``--level auto``: the model the data support, chosen by cross-validation.

The QR (:func:`~kincal.calibration.identify.analyze`) keeps every coordinate the poses determine
*numerically*; it cannot tell a well-determined coordinate from one the data fix only weakly (few
poses, a small region, noisy data). Those weak directions fit noise and may extrapolate badly to
poses outside the measured region. ``auto`` chooses among

* the three levels (:mod:`.levels`): ``registration``, ``joint-offsets``, ``geometric``;
* ``reduced``: the complete model after backward elimination of its joint-zero and geometry
  coordinates with the Bonferroni-corrected t-test of :mod:`.selection` (the coordinates whose
  |t| stays below the critical value go back to nominal; the rig frames are always kept) — only
  when the test drops something, else it is the complete model;
* ``map-τ`` (τ in :data:`MAP_TAUS`): the complete model shrunk toward the nominal, a MAP fit
  (:mod:`.prior`) with σ = τ mm on each length and τ mrad on each angle of its non-rig
  coordinates, scaled to the data's own noise (divided by σ0 of the complete fit: the fit weighs
  residuals by the stated σ, the data's are σ0 times that). Every coordinate of the complete model
  stays free; the weakly determined directions stay near the nominal, the well-determined ones
  follow the data;
* ``ard-<grouping>`` (only for the groupings of :data:`ARD_GROUPINGS`; none by default): the
  complete model under the empirical-Bayes prior of :mod:`.ard`, its variances those that maximise
  the evidence of the training poses (recomputed in each fold). Measured on TIAGo, TALOS, the UR10
  and the twins (``benchmarks/bench_ard.py``, docs/method.md §4): the cross-validation never
  prefers it on the real sets, so it is not on by default;

by K-fold cross-validation (:data:`FOLDS` folds, seed :data:`SEED`). The folds are **posture
clusters** (k-means of the joint vectors, each joint standardised; seeded k-means++): each fold
holds out a region of the joint space, so a candidate is scored on postures away from those it
was fitted on — what its weak directions do when they extrapolate. Where a cluster would leave a
training set too small for the complete model (or over half the poses in one fold), the folds
are a seeded random partition instead. Each fold refits every candidate on the other folds —
``reduced`` runs its elimination afresh on the fold's complete fit, so its score includes the
choice of coordinates — and scores the held-out poses by their position error (mm, the mean
norm, as ``calibrate --cv``). The fold fits of ``registration`` and ``joint-offsets`` start from
their fit to all poses (a step or two each); the complete model's and the shrunk ones' from the
nominal, as on all poses.

Rule: among the contenders (every candidate but the complete model itself when ``reduced``
exists), the best is the one with the lowest mean held-out error; the choice is the *simplest*
contender whose error is within one paired standard error of the best's (the standard error of
its per-pose difference to the best: each pose is held out once by every candidate) — fewest
parameters first, and among the shrunk models the strongest prior (smallest τ) first. The
complete model is no contender against its reduced form: on a TX60 twin with 15 noisy poses in a
150 mm cube its CV error was the lower on 4 of 8 seeds, two of them where it extrapolated 2–3×
worse to the workspace; its CV error is recorded for reference.

Joint-error terms (``--compliance``, ``--transmission``) are no part of the choice: it is made on
the rigid model, and the terms are then identified with the chosen set as usual.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import KincalInputError
from ..kinematics.models import KinematicModel
from ..measurements import Measurements
from .ard import ARD, ard_prior
from .identify import Weights, analyze, error_statistics, fit_rig, get_error_model, levenberg_marquardt
from .levels import AUTO, LEVELS, coordinate_roles
from .prior import Prior
from .selection import backward_elimination

__all__ = ["AUTO", "FOLDS", "SEED", "REDUCED", "Selection", "select_model"]

#: Folds of the cross-validation and the seed of its shuffle.
FOLDS = 5
SEED = 0
#: Name of the reduced complete model in the record.
REDUCED = "reduced"
#: The shrunk complete models: a Gaussian prior about the nominal on every non-rig coordinate, σ = τ
#: (mm for lengths, mrad for angles) scaled to the data's noise (τ / σ0 of the complete fit in the
#: fit's weighting); one candidate per τ, named ``map-<τ>`` (:data:`MAP` prefix).
MAP_TAUS = (3.0, 10.0, 30.0, 100.0)
MAP = "map"
#: The empirical-Bayes candidates (:mod:`.ard`): the complete model with the prior whose variances
#: maximise the evidence of the training data, one candidate per grouping, named ``ard-<grouping>``;
#: empty: none. ARD_ORDER places them in the one-standard-error rule's order among the complete-size
#: candidates: ``first`` (before map-3, the strongest fixed prior) or ``last`` (after map-100).
ARD_GROUPINGS: tuple[str, ...] = ()
ARD_ORDER = "first"
#: The rule, as the record states it.
RULE = ("the simplest of: the levels, the complete model reduced by backward elimination (Bonferroni-corrected "
        "t-test), the complete model shrunk toward the nominal (MAP, σ = τ/σ0), whose held-out error over K "
        "posture-cluster folds is within one paired standard error of the best's")


@dataclass(frozen=True)
class Selection:
    """What :func:`select_model` chose.

    Attributes
    ----------
    chosen : str
        A level name or :data:`REDUCED`.
    level : str
        The level the final fit runs (``geometric`` for ``reduced``).
    dropped : tuple of str
        Coordinates the final fit keeps at nominal on top of the level (``reduced``'s eliminated ones).
    redundant : tuple of str
        ``reduced``: the coordinates the complete model's QR fixed. Held fixed too, so that the QR of
        the reduced set cannot take one of them in place of a dropped coordinate (a direction the
        complete model had in another coordinate, which would only re-parametrise it).
    record : dict
        JSON-ready: the rule, the folds, each candidate's CV error, the chosen set and the reason
        for each dropped coordinate (:meth:`to_dict`).
    prior : Prior or None
        ``map-<τ>``: the prior the final fit takes (a MAP fit of the complete model).
    """

    chosen: str
    level: str
    dropped: tuple[str, ...]
    record: dict
    redundant: tuple[str, ...] = ()
    prior: Prior | None = None

    def to_dict(self) -> dict:
        return dict(self.record)


def _fold_indices(n: int, k: int, seed: int, q: np.ndarray | None = None, min_train: int = 0) -> list[np.ndarray]:
    order = np.random.default_rng(seed).permutation(n)
    random = [np.sort(f) for f in np.array_split(order, k)]
    if FOLDS_BY != "cluster" or q is None:
        return random
    # k-means of the standardised joint vectors, seeded k-means++; a fold is one cluster
    x = np.asarray(q, float)
    x = (x - x.mean(0)) / np.where(x.std(0) > 0, x.std(0), 1.0)
    rng = np.random.default_rng(seed)
    c = [x[rng.integers(n)]]
    for _ in range(1, k):
        d = np.min([np.sum((x - ci) ** 2, 1) for ci in c], axis=0)
        c.append(x[rng.choice(n, p=d / d.sum())] if d.sum() > 0 else x[rng.integers(n)])
    c = np.array(c)
    for _ in range(50):
        lab = np.argmin(((x[:, None, :] - c[None]) ** 2).sum(-1), 1)
        new = np.array([x[lab == j].mean(0) if np.any(lab == j) else c[j] for j in range(k)])
        if np.allclose(new, c):
            break
        c = new
    folds = [np.flatnonzero(lab == j) for j in range(k) if np.any(lab == j)]
    return folds if len(folds) == k and n - max(len(f) for f in folds) >= max(min_train, n - n // 2) else random


#: How the folds are drawn: ``cluster`` (posture clusters, random where they cannot be) or ``random``.
FOLDS_BY = "cluster"


def _held_out(model: KinematicModel, meas: Measurements) -> np.ndarray:
    return np.asarray(error_statistics(model, meas)["pos_norm"], float)


def _non_rig(model: KinematicModel, names) -> list[str]:
    roles = coordinate_roles(model)
    return [n for n in names if roles.get(n) in ("zero", "geometry")]


def select_model(start_for: Callable[[str], KinematicModel], free_for: Callable[[str, KinematicModel], set],
                 meas: Measurements, weights: Weights, error_model: str, rank_tol: float = 1e-7,
                 max_iter: int = 100, loss: str = "linear", k: int = FOLDS, seed: int = SEED) -> Selection:
    """Choose the level (or the reduced complete model) by K-fold cross-validation (module docstring).

    Parameters
    ----------
    start_for : callable
        ``start_for(level)``: the level's starting model (the nominal in the convention it
        identifies in), before the rig fit.
    free_for : callable
        ``free_for(level, model)``: the coordinates the level may move (``--fix`` / ``--free`` applied).
    meas : Measurements
        Model joint values (the controller map already applied) and tracker poses.
    weights, error_model, rank_tol, max_iter, loss
        As for the fit.
    k, seed
        Folds (at most the number of poses) and the seed of their shuffle.

    Returns
    -------
    Selection

    Raises
    ------
    KincalInputError
        Training folds too small for the complete model (fewer equations than its parameters).
    """
    k = int(min(k, meas.n_poses))
    lm = {"max_iter": max_iter, "loss": loss}
    starts, fits, kept, redundant = {}, {}, {}, {}
    rigs = {}  # the rig fit of each convention the levels identify in
    for lv in LEVELS:
        start = start_for(lv)
        if start.convention not in rigs:
            rigs[start.convention] = fit_rig(start, meas, weights, error_model, max_iter=max_iter)[1]
        before = rigs[start.convention]
        free = free_for(lv, before)
        an = analyze(before, meas, weights, error_model, free=free, rank_tol=rank_tol)
        starts[lv], kept[lv], redundant[lv] = before, tuple(an.kept), tuple(an.redundant)
        fits[lv] = levenberg_marquardt(before, meas, an.kept, weights, error_model, **lm)
    geo = "geometric"
    eq = get_error_model(error_model, meas).equations
    need = -(-(len(kept[geo]) + 1) // eq)  # poses whose equations outnumber the complete model's parameters
    folds = _fold_indices(meas.n_poses, k, seed, meas.q, min_train=need)
    trains = [np.setdiff1d(np.arange(meas.n_poses), f) for f in folds]
    smallest = min(len(t) for t in trains)
    if smallest < need:
        raise KincalInputError(f"--level auto: {k}-fold cross-validation trains on {smallest} poses, "
                               f"too few for the complete model's {len(kept[geo])} parameters (at least {need})",
                               file=meas.source, hint=f"measure at least {-(-need * k // (k - 1))} poses, or choose "
                                                      "a --level")
    family = _non_rig(starts[geo], fits[geo].free)
    reduced_fit, elimination = backward_elimination(starts[geo], meas, fits[geo], family, weights, error_model, **lm)
    priors = _map_priors(starts[geo], family, fits[geo].sigma0)
    ards = {f"{ARD}-{g}": ard_prior(starts[geo], meas, kept[geo], family, weights, error_model, grouping=g,
                                    first=fits[geo], **lm) for g in (ARD_GROUPINGS if family else ())}
    names = list(LEVELS) + ([REDUCED] if elimination.dropped else []) + list(priors) + list(ards)
    errors = {name: np.zeros(meas.n_poses) for name in names}
    for test, train in zip(folds, trains):
        tr, te = meas.subset(train), meas.subset(test)
        w_tr = Weights(weights.sigma_p[train], weights.sigma_r[train])
        for lv in LEVELS:
            # the complete model from the nominal (its change is what the elimination tests), the others
            # from their fit to all poses
            f = levenberg_marquardt(starts[lv] if lv == geo else fits[lv].model, tr, kept[lv], w_tr, error_model, **lm)
            errors[lv][test] = _held_out(f.model, te)
            if lv == geo and REDUCED in errors:  # the elimination afresh on the fold's complete fit
                f, _ = backward_elimination(starts[geo], tr, f, family, w_tr, error_model, **lm)
                errors[REDUCED][test] = _held_out(f.model, te)
        for name, prior in priors.items():  # the shrunk complete models, from the nominal as the complete one
            f = levenberg_marquardt(starts[geo], tr, kept[geo], w_tr, error_model, prior=prior, **lm)
            errors[name][test] = _held_out(f.model, te)
        if ards:  # the evidence afresh on the fold: its score includes the choice of the variances
            f0 = levenberg_marquardt(starts[geo], tr, kept[geo], w_tr, error_model, **lm)
            for name in ards:
                prior, _ = ard_prior(starts[geo], tr, kept[geo], family, w_tr, error_model,
                                     grouping=name.removeprefix(ARD + "-"), first=f0, **lm)
                f = levenberg_marquardt(starts[geo], tr, kept[geo], w_tr, error_model, prior=prior, **lm)
                errors[name][test] = _held_out(f.model, te)
    n_par = ({lv: len(fits[lv].free) for lv in LEVELS} | ({REDUCED: len(reduced_fit.free)} if REDUCED in errors else {})
             | {name: len(kept[geo]) for name in (*priors, *ards)})
    mean = {name: float(e.mean()) for name, e in errors.items()}
    # The contenders: the simpler levels and the complete model as the test leaves it (reduced, when it drops any).
    contenders = [nm for nm in names if nm != (geo if REDUCED in errors else None)]
    best = min(contenders, key=lambda nm: (mean[nm], n_par[nm]))
    se = {name: float(np.std(errors[name] - errors[best], ddof=1) / np.sqrt(meas.n_poses)) if name != best else 0.0
          for name in names}
    # One-standard-error rule: the simplest contender whose CV error is within its paired standard
    # error of the best's (fewest parameters first; among the shrunk models the strongest prior).
    order = sorted(contenders, key=lambda nm: (n_par[nm], _tau(nm)))
    chosen = next(nm for nm in order if mean[nm] <= mean[best] + se[nm])
    complete = chosen == REDUCED or chosen in priors or chosen in ards
    level = geo if complete else chosen
    dropped = elimination.dropped_names if chosen == REDUCED else ()
    record = _record(chosen, best, names, contenders, mean, se, n_par, errors, fits, kept, starts, elimination, k, seed,
                     meas.n_poses)
    if priors:
        record["map"] = {"sigma0": float(fits[geo].sigma0), "taus": list(MAP_TAUS),
                         "coordinates": len(family)}
    if ards:
        record["ard"] = {name: rec for name, (_, rec) in ards.items()}
    prior = priors.get(chosen) or (ards[chosen][0] if chosen in ards else None)
    return Selection(chosen, level, tuple(dropped), record, redundant[geo] if complete else (), prior)


def _tau(name: str) -> float:
    """The one-standard-error rule's second key: the shrunk models' τ (the ARD ones per :data:`ARD_ORDER`)."""
    if name.startswith(ARD + "-"):
        return -1.0 if ARD_ORDER == "first" else np.inf
    return float(name.removeprefix(MAP + "-")) if name.startswith(MAP + "-") else 0.0


def _map_priors(start: KinematicModel, coordinates, sigma0: float) -> dict[str, Prior]:
    """One prior per τ of :data:`MAP_TAUS` about ``start`` on ``coordinates`` (the non-rig kept ones).

    The fit weighs the residuals by the stated noise; the data's own is ``sigma0`` times that, so a
    tolerance τ is σ = τ / ``sigma0`` in the fit's weighting (a prior of τ against residuals of the
    data's real size)."""
    if not coordinates:
        return {}
    units = dict(zip(start.error_names, start.error_units))
    s0 = max(float(sigma0), 1e-12)
    return {f"{MAP}-{tau:g}": Prior.from_sigmas({n: (tau if units[n] == "mm" else 1e-3 * tau) / s0
                                                 for n in coordinates}, source=f"--level auto {MAP}-{tau:g}")
            for tau in MAP_TAUS}


def _record(chosen, best, names, contenders, mean, se, n_par, errors, fits, kept, starts, elimination, k, seed,
            n) -> dict:
    """The JSON-ready record of the choice (see :func:`select_model`)."""
    geo = "geometric"
    kept_chosen = (list(fits[chosen].free) if chosen in fits else list(fits[geo].free) if chosen.startswith((MAP, ARD))
                   else [m for m in fits[geo].free if m not in set(elimination.dropped_names)])
    dropped = []
    if chosen == REDUCED:
        for d in elimination.dropped:
            why = (f"insignificant: |t| = {abs(d.t):.2f} < {elimination.t_critical:.2f} (Bonferroni "
                   f"{elimination.alpha:.0%} over {len(elimination.candidates)})")
            dropped.append({"name": d.name, "reason": why, "value": d.value, "std": d.std, "t": d.t})
    elif chosen != geo and not chosen.startswith((MAP, ARD)):
        model = REDUCED if REDUCED in names else geo
        what = "the reduced complete model's" if model == REDUCED else "the complete model's"
        why = (f"level {chosen}: the lowest held-out error, {mean[chosen]:.4g} mm against {what} {mean[model]:.4g} mm "
               f"(paired standard error of the difference {se[model]:.2g} mm)")
        for m in fits[geo].free:
            if m not in kept_chosen:
                dropped.append({"name": m, "reason": why})
    cands = []
    for nm in names:
        e = errors[nm]
        cands.append({"name": nm, "n_parameters": int(n_par[nm]), "cv_pos_mean": mean[nm],
                      "cv_pos_rms": float(np.sqrt((e * e).mean())), "cv_pos_max": float(e.max()),
                      "se_vs_best": se[nm], "contender": nm in contenders})
    return {"rule": RULE,
            "k": int(k), "seed": int(seed), "n_poses": int(n), "chosen": chosen, "best": best,
            "level": geo if chosen == REDUCED or chosen.startswith((MAP, ARD)) else chosen, "candidates": cands,
            "kept": kept_chosen, "dropped": dropped, "elimination": elimination.to_dict()}
