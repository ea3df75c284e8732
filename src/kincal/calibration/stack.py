"""Identification from a stack of observation blocks of any instruments (:mod:`kincal.instruments`).

The unknowns are the model's free error coordinates followed by every block's nuisance values
(pivot centres, planes, ...). Each block gives weighted residual rows and their derivatives by
its observed frame ``(A_p, A_r)`` and by its nuisance; the chain's Jacobian ``(Jp, Jr)`` turns
the former into columns of the error coordinates: ``A_p Jp + A_r Jr``, summed over the frames of
an observation that involves several (``frames_per_observation``). Nothing here names an
instrument: the rank analysis (:func:`~kincal.calibration.identify.rank_analysis`) and the
Levenberg–Marquardt iteration (:func:`~kincal.calibration.identify.lm_iterate`) are the ones the
tracker pipeline uses.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..instruments.base import Nuisance, Observations
from ..kinematics.models import KinematicModel
from .identify import (
    FitResult,
    Identifiability,
    _priority,
    covariance_summary,
    lm_iterate,
    rank_analysis,
    unit_columns,
)

__all__ = ["Stack", "StackFit", "predicted_frames", "block_rows", "analyze_stack", "fit_stack"]


@dataclass(frozen=True)
class Stack:
    """Observation blocks and their nuisance values: the state identification moves.

    Attributes
    ----------
    blocks : tuple of Observations
    nuisances : tuple of Nuisance
        One per block, in the same order.
    """

    blocks: tuple[Observations, ...]
    nuisances: tuple[Nuisance, ...]

    @classmethod
    def start(cls, model: KinematicModel, blocks: Sequence[Observations]) -> Stack:
        """The blocks with each one's nuisance initialised from ``model``'s predicted frames."""
        blocks = tuple(blocks)
        if not blocks:
            raise ValueError("no observations")
        return cls(blocks, tuple(b.nuisance(predicted_frames(model, b)) for b in blocks))

    @property
    def nuisance_names(self) -> tuple[str, ...]:
        """Every block's nuisance names; repeated names are told apart by their block (``#2.``)."""
        out = []
        for i, nu in enumerate(self.nuisances):
            out += [n if len(self.nuisances) == 1 else f"#{i + 1}.{n}" for n in nu.names]
        return tuple(out)

    @property
    def n_rows(self) -> int:
        """Residual rows of all blocks."""
        return sum(b.n * b.rows for b in self.blocks)

    def retract(self, step: np.ndarray) -> Stack:
        """The nuisance values moved by ``step``, each block's by its
        :meth:`~kincal.instruments.base.Observations.retract_nuisance` (additive unless the block says)."""
        out, s = [], 0
        for block, nu in zip(self.blocks, self.nuisances):
            out.append(block.retract_nuisance(nu, step[s:s + len(nu)]))
            s += len(nu)
        return Stack(self.blocks, tuple(out))


def predicted_frames(model: KinematicModel, block: Observations) -> np.ndarray:
    """``model``'s frames at ``block``'s joint values: (N, 4, 4), or (N, F, 4, 4) when the block's
    observations involve F > 1 frames."""
    F = block.frames_per_observation
    if F == 1:
        return model.fk(block.q)
    return model.fk(block.frame_q()).reshape(block.n, F, 4, 4)


def block_rows(model: KinematicModel, block: Observations, nuisance: Nuisance, cols=None):
    """``(r, J_model, J_nuisance)`` of one block: weighted residuals (N·k,), their Jacobian by the
    model's error coordinates ``cols`` (indices into ``error_names``, default all) (N·k, m) and by
    the block's nuisance values (N·k, len(nuisance)). An observation of F > 1 frames sums the
    frames' terms ``A_p^(f) Jp^(f) + A_r^(f) Jr^(f)``."""
    if block.frames_per_observation > 1:
        return _multi_frame_rows(model, block, nuisance, cols)
    T = model.fk(block.q)
    r = block.residuals(T, nuisance)
    A_p, A_r = block.frame_jacobian(T, nuisance)
    Jp, Jr = model.jacobian_rows(block.q, cols)
    J = A_p @ Jp
    if A_r is not None:
        J = J + A_r @ Jr
    k = r.shape[1]
    return r.reshape(-1), J.reshape(len(T) * k, -1), block.nuisance_jacobian(T, nuisance).reshape(len(T) * k, -1)


def _multi_frame_rows(model: KinematicModel, block: Observations, nuisance: Nuisance, cols):
    """:func:`block_rows` of a block whose observations involve F > 1 frames."""
    N, F = block.n, block.frames_per_observation
    T = predicted_frames(model, block)
    r = block.residuals(T, nuisance)
    A_p, A_r = block.frame_jacobian(T, nuisance)
    Jp, Jr = model.jacobian_rows(block.frame_q(), cols)
    Jp = Jp.reshape(N, F, 3, -1)
    Jr = Jr.reshape(N, F, 3, -1)
    J = sum(A_p[:, f] @ Jp[:, f] for f in range(F))
    if A_r is not None:
        J = J + sum(A_r[:, f] @ Jr[:, f] for f in range(F))
    k = r.shape[1]
    return r.reshape(-1), J.reshape(N * k, -1), block.nuisance_jacobian(T, nuisance).reshape(N * k, -1)


def _jacobian(model: KinematicModel, stack: Stack, cols) -> tuple[np.ndarray, np.ndarray]:
    """Stacked residuals (L,) and Jacobian (L, m + n_nuisance) of all blocks."""
    n_nu = sum(len(nu) for nu in stack.nuisances)
    rs, Js, s = [], [], 0
    for block, nu in zip(stack.blocks, stack.nuisances):
        r, Jm, Jn = block_rows(model, block, nu, cols)
        Jfull = np.zeros((len(r), Jm.shape[1] + n_nu))
        Jfull[:, :Jm.shape[1]] = Jm
        Jfull[:, Jm.shape[1] + s:Jm.shape[1] + s + len(nu)] = Jn
        s += len(nu)
        rs.append(r)
        Js.append(Jfull)
    return np.concatenate(rs), np.vstack(Js)


def analyze_stack(model: KinematicModel, blocks: Sequence[Observations], free: set[str] | None = None,
                  rank_tol: float = 1e-7, stack: Stack | None = None) -> Identifiability:
    """Identifiability of ``model``'s error coordinates and the blocks' nuisance values.

    The QR's priority puts the nuisance values first (an instrument's own unknowns absorb what
    they can, like the tracker's rig frames), then the model's coordinates in the tracker
    pipeline's order; what the data cannot see comes out redundant (e.g. the base frame for
    distances to unknown pivots). ``free``: the model coordinates that may be identified
    (default all); every nuisance value is free.
    """
    stack = stack or Stack.start(model, blocks)
    names = model.error_names
    free = set(names) if free is None else set(free)
    _, J = _jacobian(model, stack, None)
    nu_names = stack.nuisance_names
    all_names = tuple(names) + nu_names
    order = list(range(len(names), len(all_names))) + _priority(names, free, model.joint_types)
    labels = "+".join(dict.fromkeys(b.instrument for b in stack.blocks))
    return rank_analysis(unit_columns(J[:, order]), all_names, order, len(J), labels, rank_tol)


@dataclass(frozen=True)
class StackFit:
    """Outcome of :func:`fit_stack`: the fit (coordinates then nuisance values in ``fit.free``)
    and the identified nuisance."""

    fit: FitResult
    stack: Stack

    @property
    def model(self) -> KinematicModel:
        return self.fit.model


def fit_stack(model: KinematicModel, blocks: Sequence[Observations], free=None, max_iter: int = 100,
              tol: float = 1e-10, loss: str = "linear", loss_scale: float = 3.0) -> StackFit:
    """Levenberg–Marquardt over the free model coordinates and every block's nuisance values.

    ``free`` defaults to the model coordinates :func:`analyze_stack` keeps (the redundant ones
    stay at their values). Observations are weighted as whole rows-per-observation groups by a
    robust ``loss``, as the tracker pipeline weights poses.
    """
    stack = Stack.start(model, blocks)
    names = model.error_names
    if free is None:
        kept = set(analyze_stack(model, blocks, stack=stack).kept)
        free = [n for n in names if n in kept]
    free = tuple(n for n in names if n in set(free))
    cols = np.array([names.index(n) for n in free], dtype=int)
    m_model = len(cols)
    n_nu = sum(len(nu) for nu in stack.nuisances)
    k = np.concatenate([np.full(b.n, b.rows) for b in stack.blocks])

    def evaluate(state):
        mdl, st = state
        per = []
        for block, nu in zip(st.blocks, st.nuisances):
            r = block.residuals(predicted_frames(mdl, block), nu)
            per.append(np.sum(r * r, axis=1))
        return None, np.concatenate(per)

    def normal_equations(state, w, _r):
        mdl, st = state
        r, J = _jacobian(mdl, st, cols)
        sw = np.repeat(np.sqrt(w), k)
        Jw = J * sw[:, None]
        return Jw.T @ Jw, Jw.T @ (r * sw)

    def retract(state, step):
        mdl, st = state
        delta = np.zeros(len(names))
        delta[cols] = step[:m_model]
        return mdl.retract(delta), st.retract(step[m_model:])

    lm = lm_iterate((model, stack), evaluate, normal_equations, retract, m_model + n_nu, k, loss, loss_scale,
                    max_iter, tol)
    mdl, st = lm.state
    JtJ = lm.JtJ if lm.JtJ is not None else normal_equations(lm.state, lm.w, None)[0]
    sigma0, std, corr = covariance_summary(JtJ, lm.cost, int(k.sum()) - m_model - n_nu)
    fit = FitResult(mdl, free + st.nuisance_names, lm.total, std, corr, lm.cost, lm.cost0, lm.steps, lm.converged,
                    lm.message, (), lm.w, sigma0)
    return StackFit(fit, st)
