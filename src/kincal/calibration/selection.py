"""Significance-based backward elimination of error coordinates.

The QR (:func:`~kincal.calibration.identify.analyze`) removes the coordinates the poses cannot
tell apart at all; it keeps every coordinate that is *numerically* independent, however weakly
the data determine it. For a large family of candidate coordinates whose true values may well be
zero — the ``lumped`` compliance form's ~30 mass·lever products on a 6R arm — that leaves many
estimates that are pure noise, and each of them adds its variance to every prediction (on a
rigid twin, +6 … +19 % validation error).

Backward elimination (standard in regression and in calibration practice) drops them one at a
time: at the fit, the coordinate with the smallest ``|t| = |θ̂| / σ(θ̂)`` goes back to its
starting value (0 for compliance) while ``|t|`` is below the critical value, the remaining
coordinates are re-estimated, and the next smallest is tested. The level is Bonferroni-corrected
over the whole family of ``m`` candidates — a two-sided Student-t test at ``α / m`` — so that on
data with no effect at all the probability that *any* coefficient survives is at most ``α``
(5 %): without the correction about ``m · 5 %`` of the coefficients would survive by chance,
and those few carry the whole over-fit.

Each pass works on the linearisation at the current fit (dropping coordinate ``j`` is a rank-one
downdate of the covariance: ``θ ← θ − C[:, j] θ_j / C_jj``, cost ``+ θ_j² / C_jj``), then the
Levenberg–Marquardt refits the reduced set from the starting model, and the test is repeated on
that fit until nothing more is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..measurements import Measurements
from .identify import FitResult, Weights, _normal_equations, get_error_model, levenberg_marquardt

__all__ = ["Dropped", "Elimination", "critical_t", "backward_elimination"]

#: Family-wise significance level of the elimination.
ALPHA = 0.05


def critical_t(n_candidates: int, dof: int, alpha: float = ALPHA) -> float:
    """Two-sided Student-t critical value at the Bonferroni level ``alpha / n_candidates``.

    A coefficient is significant when ``|θ̂| / σ(θ̂)`` exceeds it; ``dof`` is the residual degrees
    of freedom (equations − free coordinates). E.g. 30 candidates, 240 dof, α = 5 %: 3.18.
    """
    from scipy.special import stdtrit  # scipy.stats would add ~0.3 s to the command's start

    m = max(int(n_candidates), 1)
    return float(stdtrit(max(int(dof), 1), 1.0 - alpha / (2.0 * m)))


@dataclass(frozen=True)
class Dropped:
    """One eliminated coordinate: its estimate ``value`` and ``t = value / std`` when it was tested
    (``value`` in the coordinate's unit), and the refit ``round`` (1-based) that dropped it."""

    name: str
    value: float
    std: float
    t: float
    round: int


@dataclass(frozen=True)
class Elimination:
    """What :func:`backward_elimination` did.

    Attributes
    ----------
    candidates : names tested (the free ones of the family, in the fit's order).
    kept : candidates still free, significant at the final fit.
    dropped : eliminated coordinates, in the order they were dropped.
    alpha : family-wise level; ``t_critical`` the final critical |t| (:func:`critical_t`).
    rounds : Levenberg–Marquardt refits it took.
    """

    candidates: tuple[str, ...]
    kept: tuple[str, ...]
    dropped: tuple[Dropped, ...]
    alpha: float
    t_critical: float
    rounds: int

    @property
    def dropped_names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.dropped)

    def to_dict(self) -> dict:
        """JSON-ready: ``method``, ``alpha``, ``t_critical``, ``rounds``, ``n_candidates``, ``kept``
        and ``dropped`` (``name``, ``value``, ``std``, ``t``, ``round``)."""
        return {"method": "backward elimination, Bonferroni-corrected two-sided t-test",
                "alpha": self.alpha, "t_critical": self.t_critical, "rounds": self.rounds,
                "n_candidates": len(self.candidates), "kept": list(self.kept),
                "dropped": [{"name": d.name, "value": d.value, "std": d.std, "t": d.t, "round": d.round}
                            for d in self.dropped]}


def _linear_pass(fit: FitResult, JtJ: np.ndarray, L: int, candidates: list[int], m_family: int, alpha: float,
                 round_no: int) -> tuple[list[Dropped], float]:
    """Drop candidates (indices into ``fit.free``) on the linearisation at ``fit``; returns the
    dropped ones and the critical |t| at the last test."""
    try:
        C = np.linalg.inv(JtJ)  # covariance / σ0²
    except np.linalg.LinAlgError:  # the QR kept independent columns; a singular matrix is rounding
        C = np.linalg.pinv(JtJ)
    theta = np.array(fit.delta, float)  # change from the starting value, the tested hypothesis
    cost = float(fit.cost)
    p = len(fit.free)
    active = list(candidates)
    dropped = []
    t_crit = critical_t(m_family, L - p, alpha)
    while active:
        sigma2 = cost / max(L - p, 1)
        var = np.array([C[i, i] for i in active]) * sigma2
        t = np.array([theta[i] for i in active]) / np.sqrt(np.maximum(var, 1e-300))
        j = int(np.argmin(np.abs(t)))
        t_crit = critical_t(m_family, L - p, alpha)
        if abs(t[j]) >= t_crit:
            break
        i = active.pop(j)
        dropped.append(Dropped(fit.free[i], float(theta[i]), float(np.sqrt(var[j])), float(t[j]), round_no))
        cost += theta[i] ** 2 / C[i, i]
        theta = theta - C[:, i] * (theta[i] / C[i, i])
        C = C - np.outer(C[:, i], C[i, :]) / C[i, i]  # row and column i vanish: coordinate i is fixed
        p -= 1
    return dropped, t_crit


def backward_elimination(model, meas: Measurements, fit: FitResult, candidates, weights: Weights,
                         error_model: str = "pose", alpha: float = ALPHA,
                         **lm_options) -> tuple[FitResult, Elimination]:
    """Drop the insignificant ``candidates`` from ``fit`` and refit (see the module docstring).

    Parameters
    ----------
    model : KinematicModel or ComplianceModel
        The starting model ``fit`` was computed from (dropped coordinates stay at its values).
    fit : FitResult
        :func:`~kincal.calibration.identify.levenberg_marquardt` of ``model`` on ``meas``.
    candidates : iterable of str
        The family to test (e.g. the compliance coordinates); other free coordinates are always kept.
    alpha : float
        Family-wise significance level (Bonferroni over the free candidates of ``fit``).
    **lm_options
        ``max_iter``, ``loss``: as for the fit.

    Returns
    -------
    (FitResult, Elimination)
        The refit on the reduced set (``fit`` itself when nothing is dropped) and the record.
    """
    cand = set(candidates)
    family = tuple(n for n in fit.free if n in cand)
    em = get_error_model(error_model, meas)
    L = meas.n_poses * em.rows
    names = model.error_names
    dropped: list[Dropped] = []
    t_crit = critical_t(len(family), L - len(fit.free), alpha)
    rounds = 0
    while True:
        idx = [i for i, n in enumerate(fit.free) if n in cand]
        if not idx:
            break
        cols = np.array([names.index(n) for n in fit.free], dtype=int)
        w = fit.pose_weights if fit.pose_weights is not None else np.ones(meas.n_poses)
        JtJ, _ = _normal_equations(fit.model, meas, weights, em, cols, w, None)
        new, t_crit = _linear_pass(fit, JtJ, L, idx, len(family), alpha, rounds + 1)
        if not new:
            break
        rounds += 1
        dropped += new
        gone = {d.name for d in new}
        fit = levenberg_marquardt(model, meas, [n for n in fit.free if n not in gone], weights, error_model,
                                  **lm_options)
    kept = tuple(n for n in fit.free if n in cand)
    return fit, Elimination(family, kept, tuple(dropped), float(alpha), float(t_crit), rounds)
