"""Automatic relevance determination: a Gaussian prior per coordinate (group) from the data's evidence.

Empirical Bayes (MacKay 1992; Tipping 2001): each non-rig error coordinate ``i`` of the complete
model gets a normal prior about the nominal with its own precision ``α_i`` (or one per group of
coordinates, :data:`GROUPINGS`), and the precisions and the noise variance ``s²`` are those that
maximise the marginal likelihood (the evidence) of the training data under the model linearised
at the fit. The fixed point of the evidence is

    γ_i = 1 − α_i Σ_ii,     α_i = γ_i / m_i²,     s² = ‖r(m)‖² / (n − Σ γ)

(``Σ`` the posterior covariance, ``m`` the posterior mean — the MAP fit's step from the nominal —,
``n`` the residual rows, ``γ_i`` how well the data determine coordinate ``i``: 1 when the data alone
fix it, 0 when the prior does; rig coordinates have no prior and count 1). A group takes
``α_g = Σ_g γ_i / Σ_g m_i²``. Coordinates the data support poorly get ``α → ∞`` (held at the
nominal: *pruned*, capped at :data:`CAP` times their data information); the well-supported ones get a
weak prior and follow the data.

The fixed point is iterated on a quadratic model of the data term about the current MAP fit
(:func:`evidence_fixed_point`, exact for a linear model), then the MAP fit is redone with the new
prior (:func:`ard_prior`, the MAP machinery of :mod:`.prior`), for at most :data:`OUTER` rounds.

In the fit's weighting (residuals divided by the stated σ) the MAP cost is ``‖r‖² + δᵀPδ`` with
``P = s² diag(α)``; everything below is in ``P`` (the :class:`~kincal.calibration.prior.Prior`'s
information), which makes ``s²`` cancel from ``γ``.

Measured (``benchmarks/bench_ard.py``, docs/method.md §4): one precision per unit keeps the complete
model on well-posed twins and beats it (and ``--level auto``) where it extrapolates badly, but loses
to auto on the UR10 set; the finer groupings have the higher evidence and validate worse on TIAGo.
It is a candidate of ``--level auto`` only when :data:`kincal.calibration.auto.ARD_GROUPINGS` names
a grouping (none by default). The outer rounds may stop at :data:`OUTER` before the fixed point
settles: on TIAGo's training set ``unit`` converges in 7 rounds and ``coordinate`` in 10, while
``vector`` still moves after 30 (its validation error 3.92 mm after 8 rounds, 3.88 after 30).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..kinematics.models import KinematicModel
from ..measurements import Measurements
from .identify import FitResult, Weights, _normal_equations, get_error_model, levenberg_marquardt
from .prior import Prior

__all__ = ["ARD", "CAP", "GROUPINGS", "OUTER", "Evidence", "ard_prior", "evidence_fixed_point", "groups_of"]

#: Name of the ARD candidate of ``--level auto``.
ARD = "ard"
#: A pruned coordinate's prior information is capped at CAP × its data information (``(JᵀJ)_ii``):
#: it then moves CAP⁻¹ of what the data alone would move it — held at the nominal.
CAP = 1e6
#: Rounds of (MAP fit, relinearise, fixed point) at most.
OUTER = 8
#: Iterations of the fixed point on one linearisation at most, and its tolerance on log α.
INNER = 2000
TOL = 1e-6
#: How coordinates share a precision: each its own (``coordinate``), or per ZRM / DH-family
#: vector of one joint and unit (``vector``: ``u3.w1, u3.w2`` share one, ``b3.x, b3.y, b3.z`` another), or
#: one for all lengths and one for all angles (``unit``: two hyperparameters, a τ per unit chosen by the evidence).
GROUPINGS = ("coordinate", "vector", "unit")

_VECTOR = re.compile(r"^([a-z]+\d+)\.")


def groups_of(names, units, grouping: str = "coordinate") -> np.ndarray:
    """The group index of each coordinate (``grouping`` of :data:`GROUPINGS`; a group never mixes units)."""
    if grouping not in GROUPINGS:
        raise ValueError(f"unknown ARD grouping {grouping!r}; use one of {', '.join(GROUPINGS)}")
    keys = []
    for n, u in zip(names, units):
        m = _VECTOR.match(n) if grouping == "vector" else None
        keys.append(("" if grouping == "unit" else m.group(1) if m else n, u))
    index = {k: i for i, k in enumerate(dict.fromkeys(keys))}
    return np.array([index[k] for k in keys], dtype=int)


@dataclass(frozen=True)
class Evidence:
    """The evidence fixed point on one quadratic data term.

    Attributes
    ----------
    information : ndarray (m,)
        ``P_i = s² α_i`` per coordinate (0 where there is no prior).
    mean : ndarray (m,)
        The MAP step under that prior.
    gamma : ndarray (m,)
        How well the data determine each coordinate (1: the data, 0: the prior).
    s2 : float
        The noise variance in the fit's weighting (σ0²).
    iterations : int
    converged : bool
    log_evidence : float
        log p(data | α, s²) of the quadratic model at the fixed point, up to a constant that depends
        on the data term and the flat coordinates only (the same for every grouping and start):
        ``−(‖r(m)‖² + mᵀPm)/(2s²) − ½ log|H + P| + ½ Σ log P_i − ½ (n − m_flat) log s²``.
    """

    information: np.ndarray
    mean: np.ndarray
    gamma: np.ndarray
    s2: float
    iterations: int
    converged: bool
    log_evidence: float = float("nan")

    @property
    def pruned(self) -> np.ndarray:
        """Coordinates held by the prior (γ < 1e-3)."""
        return self.gamma < 1e-3


def evidence_fixed_point(H: np.ndarray, b: np.ndarray, c: float, n: int, prior_mask, groups=None,
                         P0=None, max_iter: int = INNER, tol: float = TOL) -> Evidence:
    """MacKay's fixed point for the data term ``‖r(δ)‖² = c − 2bᵀδ + δᵀHδ`` (a linear model ``y = Xδ + e``:
    ``H = XᵀX``, ``b = Xᵀy``, ``c = yᵀy``; ``n`` residual rows).

    Parameters
    ----------
    H, b, c, n
        The quadratic data term and the number of residual rows.
    prior_mask : array of bool (m,)
        The coordinates with a prior (the rest are flat: rig frames).
    groups : array of int (m,), optional
        Group of each prior coordinate (one shared precision); default one each.
    P0 : array (m,), optional
        Starting information; default the ML start (``γ = 1``, ``α_i = 1 / m_i²``).

    Returns
    -------
    Evidence
    """
    H = np.asarray(H, float)
    b = np.asarray(b, float)
    m = len(b)
    mask = np.asarray(prior_mask, bool)
    g = np.arange(m) if groups is None else np.asarray(groups, int)
    cap = CAP * np.maximum(np.diag(H), 1e-300)
    P = np.zeros(m) if P0 is None else np.where(mask, np.asarray(P0, float), 0.0)
    converged, it = False, 0
    ids = np.unique(g[mask])
    for it in range(1, max_iter + 1):
        Hinv = np.linalg.inv(H + np.diag(P))
        mu = Hinv @ b
        rss = max(float(c - 2 * b @ mu + mu @ H @ mu), 0.0)
        gamma = np.where(mask, 1.0 - P * np.diag(Hinv), 1.0)
        gamma = np.clip(gamma, 0.0, 1.0)
        s2 = rss / max(n - gamma.sum(), 1.0)
        new = np.zeros(m)
        for k in ids:
            sel = mask & (g == k)
            m2 = float(np.sum(mu[sel] ** 2))
            alpha = gamma[sel].sum() / m2 if m2 > 0 else np.inf
            new[sel] = s2 * alpha
        new = np.where(mask, np.minimum(new, cap), 0.0)
        new = np.where(mask, np.maximum(new, 1e-300), 0.0)
        if P0 is not None or it > 1:
            change = np.abs(np.log(new[mask]) - np.log(np.maximum(P[mask], 1e-300)))
            if change.size == 0 or change.max() < tol:
                P = new
                converged = True
                break
        P = new
    Hinv = np.linalg.inv(H + np.diag(P))
    mu = Hinv @ b
    rss = max(float(c - 2 * b @ mu + mu @ H @ mu), 0.0)
    gamma = np.clip(np.where(mask, 1.0 - P * np.diag(Hinv), 1.0), 0.0, 1.0)
    s2 = max(rss / max(n - gamma.sum(), 1.0), 1e-300)
    logev = (-(rss + mu @ (P * mu)) / (2 * s2) - 0.5 * np.linalg.slogdet(H + np.diag(P))[1]
             + 0.5 * np.sum(np.log(P[mask])) - 0.5 * (n - np.sum(~mask)) * np.log(s2))
    return Evidence(P, mu, gamma, s2, it, converged, float(logev))


def ard_prior(start: KinematicModel, meas: Measurements, free, coordinates, weights: Weights, error_model: str,
              grouping: str = "coordinate", first: FitResult | None = None, outer: int = OUTER,
              init: Prior | None = None, **lm_options) -> tuple[Prior, dict]:
    """The ARD prior on ``coordinates`` (among ``free``) about ``start`` from ``meas`` (module docstring).

    Parameters
    ----------
    start : KinematicModel
        The complete model's start (the nominal after the rig fit); the prior is about it.
    free : iterable of str
        The complete model's free coordinates (the QR's kept ones).
    coordinates : iterable of str
        Those that get a prior (joint zeros and geometry; the rig frames stay flat).
    weights, error_model
        As for the fit.
    grouping : {"coordinate", "vector"}
        :data:`GROUPINGS`.
    first : FitResult, optional
        The complete (ML) fit of ``start`` on ``meas``, when already computed.
    outer : int
        Rounds of MAP fit and fixed point at most.
    init : Prior, optional
        Where the fixed point starts (its diagonal; e.g. a coarser grouping's result); default the
        ML start (``α_i = 1 / m_i²``).
    **lm_options
        ``max_iter``, ``loss``.

    Returns
    -------
    (Prior, dict)
        The prior (information ``P = s² α``, capped) and a JSON-ready record: the rounds, σ0, the
        effective number of parameters ``Σγ``, the pruned coordinates and each prior σ (mm / mrad).
    """
    names = start.error_names
    free = tuple(n for n in names if n in set(free))
    cset = set(coordinates)
    mask = np.array([n in cset for n in free])
    units = dict(zip(names, start.error_units))
    groups = groups_of(free, [units[n] for n in free], grouping)
    cols = np.array([names.index(n) for n in free], dtype=int)
    em = get_error_model(error_model, meas)
    n_rows = meas.n_poses * em.rows
    fit = first if first is not None else levenberg_marquardt(start, meas, free, weights, error_model, **lm_options)
    P_old, P, ev, rounds = np.zeros(len(free)), None, None, 0
    if init is not None:
        P = np.where(mask, np.diag(init.block(free)), 0.0)
        P = np.where(mask & (P <= 0), 1e-300, P)
    source = f"--level auto {ARD} ({grouping})"
    for _ in range(outer):
        rounds += 1
        w = fit.pose_weights if fit.pose_weights is not None else np.ones(meas.n_poses)
        H, _ = _normal_equations(fit.model, meas, weights, em, cols, w, None)
        d = np.asarray(fit.delta, float)
        # the data term about the fit: its gradient there balances the prior's, g = −P_old d
        rss_fit = float(fit.cost - d @ (P_old * d))
        b = (H + np.diag(P_old)) @ d
        c = rss_fit + 2 * (P_old * d) @ d + d @ H @ d
        ev = evidence_fixed_point(H, b, c, n_rows, mask, groups, P0=None if P is None else P)
        moved = P is None or np.max(np.abs(np.log(ev.information[mask]) - np.log(P[mask]))) > 1e-3
        P = ev.information
        prior = Prior(tuple(np.array(free)[mask]), np.diag(P[mask]), source)
        fit = levenberg_marquardt(start, meas, free, weights, error_model, prior=prior, **lm_options)
        P_old = P.copy()
        if not moved:
            break
    s = np.sqrt(ev.s2)
    sig = {n: float(s / np.sqrt(p)) * (1e3 if units[n] == "rad" else 1.0)
           for n, p in zip(np.array(free)[mask], P[mask])}
    record = {"grouping": grouping, "rounds": rounds, "sigma0": float(s), "log_evidence": ev.log_evidence,
              "effective_parameters": float(ev.gamma.sum()),
              "pruned": [n for n, pr in zip(free, ev.pruned) if pr and n in cset],
              "prior_sigma": sig}
    return prior, record
