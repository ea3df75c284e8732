"""Identification from a stack of observation blocks of any instruments (:mod:`kincal.instruments`).

The unknowns are the model's free error coordinates followed by every block's nuisance values
(pivot centres, planes, ...). Each block gives weighted residual rows and their derivatives by
its observed frame ``(A_p, A_r)`` and by its nuisance; the chain's Jacobian ``(Jp, Jr)`` turns
the former into columns of the error coordinates: ``A_p Jp + A_r Jr``, summed over the frames of
an observation that involves several (``frames_per_observation``). Nothing here names an
instrument: what no block can see is read from the blocks' declared
:attr:`~kincal.instruments.base.Observations.sees_world` / ``sees_scale``
(:func:`gauge_directions`); the rank analysis (:func:`~kincal.calibration.identify.rank_analysis`) and the
Levenberg–Marquardt iteration (:func:`~kincal.calibration.identify.lm_iterate`) are the ones the
tracker pipeline uses.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..instruments.base import Nuisance, Observations
from ..kinematics.models import KinematicModel
from .identify import (
    FitResult,
    Identifiability,
    _priority,
    column_scale,
    covariance_summary,
    lm_iterate,
    rank_analysis,
    unit_columns,
)

__all__ = ["Stack", "StackFit", "predicted_frames", "block_rows", "gauge_directions", "gauge_steps", "analyze_stack",
           "fit_stack", "before_and_analysis",
           "WORLD_GAUGES", "SCALE_GAUGE", "GAUGE_TOL"]

#: The generators of a rigid motion of the world: translations along and rotations about its axes.
WORLD_GAUGES = ("world.tx", "world.ty", "world.tz", "world.rx", "world.ry", "world.rz")
#: The generator of a change of size about the world origin.
SCALE_GAUGE = "scale"
#: A gauge the model cannot follow to this relative accuracy is none of its gauges (its
#: parameterisation has no such motion, so neither has the fit).
GAUGE_TOL = 1e-6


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


def _frame_motion(model: KinematicModel, stack: Stack, generators: Sequence[str], coords=None) -> np.ndarray:
    """The error-coordinate steps (m, g) that move every observed frame of ``model`` as each of
    ``generators`` moves the world (least squares over the frames, with the coordinates ``coords``
    (indices; default all) alone; a column is NaN where they cannot follow to :data:`GAUGE_TOL`)."""
    q = np.concatenate([b.frame_q() for b in stack.blocks])
    p = model.fk(q)[:, :3, 3]
    m = len(model.error_names)
    coords = np.arange(m) if coords is None else np.asarray(coords, dtype=int)
    Jp, Jr = model.jacobian_rows(q, coords)
    ell = max(float(np.sqrt(np.mean(np.sum(p * p, axis=1)))), 1.0)  # mm per rad: the rows weigh alike
    A = np.concatenate([Jp, ell * Jr], axis=1).reshape(-1, Jp.shape[-1])
    targets = []
    for g in generators:
        dp, dth = np.zeros_like(p), np.zeros_like(p)
        if g == SCALE_GAUGE:
            dp = p.copy()
        else:
            e = np.eye(3)[WORLD_GAUGES.index(g) % 3]
            if g.startswith("world.t"):
                dp[:] = e
            else:
                dp, dth[:] = np.cross(e, p), e
        targets.append(np.concatenate([dp[:, :, None], ell * dth[:, :, None]], axis=1).reshape(-1))
    b = np.column_stack(targets)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    miss = np.linalg.norm(A @ x - b, axis=0) > GAUGE_TOL * np.linalg.norm(b, axis=0)
    v = np.zeros((m, len(targets)))
    v[coords] = x
    v[:, miss] = np.nan
    return v


def gauge_directions(model: KinematicModel, stack: Stack, J: np.ndarray | None = None, coords=None
                     ) -> tuple[tuple[str, ...], np.ndarray]:
    """The motions of the stack's unknowns that no block can see: ``(names, G)``, G (m + n_nuisance, g)
    in the coordinates of :func:`_jacobian` (all error coordinates, then the nuisance values).

    A rigid motion of the world (:data:`WORLD_GAUGES`) when no block
    :attr:`~kincal.instruments.base.Observations.sees_world`, a change of size about its origin
    (:data:`SCALE_GAUGE`) when none ``sees_scale``. The model's part of each motion is the step
    that moves every observed frame so; the nuisance's part, the step of the blocks' unknowns that
    keeps the residuals (least squares). Both are exact where the residuals vanish, and only
    there for some (a scale; a rotation of fixed points' residual vectors): at a model that does
    not yet fit the data these directions are merely weak, and a QR would keep them. ``J``: the
    stack's Jacobian, if at hand; ``coords``: the model coordinates (indices) that may move — with
    the others held a gauge they cannot follow is none.
    """
    generators = (WORLD_GAUGES if not any(b.sees_world for b in stack.blocks) else ()) + (
        (SCALE_GAUGE,) if not any(b.sees_scale for b in stack.blocks) else ())
    return gauge_steps(model, stack, generators, J, coords)


def gauge_steps(model: KinematicModel, stack: Stack, generators: Sequence[str], J: np.ndarray | None = None,
                coords=None) -> tuple[tuple[str, ...], np.ndarray]:
    """:func:`gauge_directions` for the named ``generators`` (of :data:`WORLD_GAUGES` and
    :data:`SCALE_GAUGE`), whatever the blocks declare; those the model cannot follow are left out."""
    m = len(model.error_names)
    if not generators:
        return (), np.zeros((m + sum(len(nu) for nu in stack.nuisances), 0))
    v = _frame_motion(model, stack, generators, coords)
    keep = ~np.isnan(v).any(axis=0)
    generators, v = tuple(g for g, k in zip(generators, keep) if k), v[:, keep]
    if J is None:
        _, J = _jacobian(model, stack, None)
    Jn = J[:, m:]
    u = np.linalg.lstsq(Jn, -(J[:, :m] @ v), rcond=None)[0] if Jn.shape[1] else np.zeros((0, v.shape[1]))
    return generators, np.vstack([v, u])


def analyze_stack(model: KinematicModel, blocks: Sequence[Observations], free: set[str] | None = None,
                  rank_tol: float = 1e-7, stack: Stack | None = None) -> Identifiability:
    """Identifiability of ``model``'s error coordinates and the blocks' nuisance values.

    The QR's priority puts the nuisance values first (an instrument's own unknowns absorb what
    they can, like the tracker's rig frames), then the model's coordinates in the tracker
    pipeline's order; what the data cannot see comes out redundant (e.g. the base frame for
    distances to unknown pivots). The rank and the coordinates held are decided with the
    stack's gauges (:func:`gauge_directions`) projected out, so that motions no observation can
    see are held even where, at a model that does not fit the data yet, they are merely weak;
    they are named in the result's ``gauges``. ``free``: the model coordinates that may be
    identified (default all); every nuisance value is free.
    """
    stack = stack or Stack.start(model, blocks)
    names = model.error_names
    free = set(names) if free is None else set(free)
    _, J = _jacobian(model, stack, None)
    nu_names = stack.nuisance_names
    all_names = tuple(names) + nu_names
    order = list(range(len(names), len(all_names))) + _priority(names, free, model.joint_types)
    labels = "+".join(dict.fromkeys(b.instrument for b in stack.blocks))
    A = J[:, order]
    As = unit_columns(A)
    gauges, G = gauge_directions(model, stack, J, [i for i in order if i < len(names)])
    structure = None
    if gauges:
        # the gauge steps in the unit-column coordinates of As (As x_s = A x for x_s = |A_j| x_j); a step
        # of coordinates no row sees (zero columns: the base frame for distances) vanishes there
        norms, zero = column_scale(A)
        norms = np.where(zero, 0.0, norms)
        Gs = G[order] * norms[:, None]
        U, s, _ = np.linalg.svd(Gs, full_matrices=False)
        Q = U[:, s > 1e-9 * norms.max() * np.linalg.norm(G, axis=0).max()]
        if Q.shape[1]:
            # the null space to decide on: what the rows cannot see now, and the gauges. Projecting the
            # gauges alone out of As would lose a null vector of As that overlaps a gauge not yet exact.
            _, sa, Vt = np.linalg.svd(As)
            null = Vt[int(np.sum(sa > rank_tol * max(sa.max(initial=0.0), 1e-300))):].T
            U, s, _ = np.linalg.svd(np.column_stack([null, Q]), full_matrices=False)
            N = U[:, s > 1e-6]
            structure = As - (As @ N) @ N.T
    return replace(rank_analysis(As, all_names, order, len(J), labels, rank_tol, structure), gauges=gauges)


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
              tol: float = 1e-10, loss: str = "linear", loss_scale: float = 3.0,
              nuisance: Sequence[str] | None = None) -> StackFit:
    """Levenberg–Marquardt over the free model coordinates and every block's nuisance values.

    ``free`` defaults to what :func:`analyze_stack` keeps, model coordinates and nuisance values
    (the redundant ones and those that hold the gauges stay at their values); given, it names
    the model coordinates, and ``nuisance`` the nuisance values to fit (names of
    :attr:`Stack.nuisance_names`, e.g. an analysis's kept ones; default every one). Observations
    are weighted as whole rows-per-observation groups by a robust ``loss``, as the tracker
    pipeline weights poses.
    """
    stack = Stack.start(model, blocks)
    names = model.error_names
    nu_names = stack.nuisance_names
    nu_free = list(range(len(nu_names)))
    if free is None:
        kept = set(analyze_stack(model, blocks, stack=stack).kept)
        free = [n for n in names if n in kept]
        nu_free = [i for i, n in enumerate(nu_names) if n in kept]
    elif nuisance is not None:
        nu_free = [i for i, n in enumerate(nu_names) if n in set(nuisance)]
    free = tuple(n for n in names if n in set(free))
    cols = np.array([names.index(n) for n in free], dtype=int)
    m_model = len(cols)
    n_nu = len(nu_free)
    J_cols = np.concatenate([np.arange(m_model), m_model + np.array(nu_free, dtype=int)])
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
        J = J[:, J_cols]
        sw = np.repeat(np.sqrt(w), k)
        Jw = J * sw[:, None]
        return Jw.T @ Jw, Jw.T @ (r * sw)

    def retract(state, step):
        mdl, st = state
        delta = np.zeros(len(names))
        delta[cols] = step[:m_model]
        nu_step = np.zeros(len(nu_names))
        nu_step[nu_free] = step[m_model:]
        return mdl.retract(delta), st.retract(nu_step)

    lm = lm_iterate((model, stack), evaluate, normal_equations, retract, m_model + n_nu, k, loss, loss_scale,
                    max_iter, tol)
    mdl, st = lm.state
    JtJ = lm.JtJ if lm.JtJ is not None else normal_equations(lm.state, lm.w, None)[0]
    sigma0, std, corr = covariance_summary(JtJ, lm.cost, int(k.sum()) - m_model - n_nu)
    fit = FitResult(mdl, free + tuple(nu_names[i] for i in nu_free), lm.total, std, corr, lm.cost, lm.cost0,
                    lm.steps, lm.converged, lm.message, (), lm.w, sigma0)
    return StackFit(fit, st)


def before_and_analysis(model: KinematicModel, blocks: Sequence[Observations], free: set[str], rank_tol: float,
                        max_iter: int) -> tuple[StackFit, Identifiability]:
    """The "before" fit and the rank analysis at it, as every stacked calibration starts: the nominal
    geometry with the rig frames the data determine (and every block's own unknowns) fitted — the fair
    baseline — then the QR over ``free`` there (at the nominal's tool, the flange centre when a ball
    sits 120 mm out, the wrist's coordinates would look redundant).

    Raises
    ------
    ValueError
        A block's own unknowns cannot be placed from its data.
    """
    names = set(model.error_names)
    rig = analyze_stack(model, blocks, free={n for n in free if n.startswith(("base.", "tool."))}, rank_tol=rank_tol)
    before = fit_stack(model, blocks, free=[n for n in rig.kept if n in names], max_iter=max_iter,
                       nuisance=[n for n in rig.kept if n not in names])
    return before, analyze_stack(before.model, blocks, free=free, rank_tol=rank_tol)
