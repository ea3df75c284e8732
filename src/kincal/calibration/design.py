"""Optimal experimental design on per-pose Jacobian blocks: the selection engine of :mod:`.plan`.

Selection works on per-pose Jacobian blocks ``A_i`` (k × m, k = 6 with orientation, 3 without)
and the information matrix ``M = Σ A_iᵀA_i``:

* a greedy start adds, one at a time, the candidate with the largest determinant gain
  ``det(M + A_cᵀA_c)/det(M) = det(I_k + A_c M⁻¹ A_cᵀ)`` (matrix determinant lemma; ``M`` starts as a
  small ridge so the first poses can be ranked);
* DETMAX-style exchange (Mitchell 1974, excursions of one pose) then adds the best candidate and
  removes the design pose whose removal costs least, until the pose removed is the one just added;
* ``M⁻¹`` and every candidate's ``G_c = A_c M⁻¹ A_cᵀ`` follow each change by a rank-k Woodbury
  update, so a step costs O(M k² m), not a factorisation per candidate.

O1 and D rank designs identically at fixed N (O1 is the m-th root of √det over √L), so both use
that engine. O3 (σ_min) and O4 (σ_min²/σ_max) have no rank-k shortcut: after the D-optimal design,
their exchange evaluates the exact eigenvalues of ``M ± A_iᵀA_i`` for a shortlist of the
candidates with the largest determinant gain (:data:`SHORTLIST`) and for every design pose.

:func:`i_optimal_bound` certifies how good any plan of N of the candidates can be: the optimum of
the convex relaxation (pose weights instead of a choice) bounds every N-pose plan's predicted
variance from below, so a plan's distance from it shows what a better search could still gain.

``MSE`` adds to ``I``'s variance the predicted squared bias of what the fit's model leaves out
(:class:`~kincal.calibration.robust.SagBias`: a geometric fit of an arm that sags); its exchange
(:func:`_mse_exchange`) starts from the I-optimal design and evaluates every candidate's add and
every design pose's removal exactly by the same rank-k updates.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CRITERIA", "SHORTLIST", "select_poses", "i_optimal_bound"]

#: Criteria the planner maximises (names as in :func:`~kincal.calibration.identify.observability_indices`).
CRITERIA = ("O1", "D", "O3", "O4", "I", "MSE")
#: Candidates (largest determinant gain first) whose exact O3 / O4 is evaluated per exchange step.
SHORTLIST = 64



def _criterion(lam: np.ndarray, criterion: str) -> np.ndarray:
    """Criterion value(s) from eigenvalues ``lam`` (..., m) of the information matrix (larger is better)."""
    lam = np.maximum(lam, 1e-300)
    if criterion in ("O1", "D"):
        return np.sum(np.log(lam), axis=-1)
    smin, smax = np.sqrt(lam.min(axis=-1)), np.sqrt(lam.max(axis=-1))
    return smin if criterion == "O3" else smin * smin / smax


class _Design:
    """The information matrix of a design and, for every candidate, ``G_c = A_c M⁻¹ A_cᵀ``."""

    def __init__(self, A: np.ndarray, idx: list[int], ridge: float, prior: np.ndarray | None = None):
        self.A = A
        self.idx = list(idx)
        self.ridge = ridge
        self.prior = np.zeros((A.shape[2], A.shape[2])) if prior is None else np.asarray(prior, float)
        self.refresh()

    def refresh(self):
        A, m = self.A, self.A.shape[2]
        sel = A[self.idx].reshape(-1, m)
        self.M = sel.T @ sel + self.ridge * np.eye(m) + self.prior
        self.Minv = np.linalg.inv(self.M)
        self.G = (A.reshape(-1, m) @ self.Minv).reshape(A.shape) @ A.transpose(0, 2, 1)

    def _update(self, c: int, sign: float):
        A = self.A
        Ac = A[c]
        P = self.Minv @ Ac.T  # m × k
        S = np.eye(Ac.shape[0]) + sign * Ac @ P
        Sinv = np.linalg.inv(S)
        C = (A.reshape(-1, A.shape[2]) @ P).reshape(A.shape[0], A.shape[1], -1)
        self.G -= sign * C @ Sinv @ C.transpose(0, 2, 1)
        self.Minv -= sign * P @ Sinv @ P.T
        self.M += sign * Ac.T @ Ac

    def add(self, c: int):
        self.idx.append(int(c))
        self._update(c, +1.0)

    def remove(self, c: int):
        self.idx.remove(int(c))
        self._update(c, -1.0)

    def gains(self) -> np.ndarray:
        """log det(I + G_c): the log-determinant gain of adding each candidate (−inf for design poses)."""
        k = self.A.shape[1]
        g = np.linalg.slogdet(np.eye(k) + self.G)[1]
        g[self.idx] = -np.inf
        return g

    def losses(self) -> np.ndarray:
        """log det(I − G_r) for the design poses, in ``idx`` order: the log-determinant change of removing each."""
        k = self.A.shape[1]
        sign, val = np.linalg.slogdet(np.eye(k) - self.G[self.idx])
        return np.where(sign > 0, val, -np.inf)


def _value(design: _Design, criterion: str, weight) -> float:
    if criterion == "I":
        return -float(np.trace(weight @ design.Minv))
    return float(_criterion(np.linalg.eigvalsh(design.M), criterion))


def select_poses(blocks: np.ndarray, n: int, criterion: str = "O1", max_exchanges: int | None = None,
                 ridge: float = 1e-6, weight: np.ndarray | None = None, bias=None,
                 start=None, prior: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
    """Choose ``n`` of the candidate poses maximising an observability criterion.

    Parameters
    ----------
    blocks : (M, k, m) array
        Scaled identification-Jacobian block of each candidate (k rows per pose, m identifiable
        parameters), e.g. weighted and divided by the pool's column norms.
    n : int
        Poses wanted (n ≤ M).
    criterion : {"O1", "D", "O3", "O4", "I", "MSE"}
        ``I``: minimise ``trace(W M⁻¹)`` (I-optimality: the mean prediction variance over the
        configurations ``W`` averages), by the same DETMAX exchange from the D-optimal design, the
        trace change of adding / removing a pose by the Woodbury identity; the design returned is the
        best seen (the greedy start, the determinant-exchanged one or an I exchange step). ``MSE``: minimise that
        variance plus ``bias``'s mean squared bias, exchanging from the I-optimal design.
    weight : (m, m) array
        ``W`` for ``I`` and ``MSE``, e.g. the mean of ``A_iᵀA_i`` over the position rows of the candidates.
    bias : SagBias, optional
        For ``MSE`` (:class:`~kincal.calibration.robust.SagBias` in the blocks' scaling).
    start : sequence of n int, optional
        A design to exchange from instead of the greedy, determinant-exchanged one (``I``, ``MSE``).
    max_exchanges : int, optional
        Exchange steps at most (default ``10 n``).
    ridge : float
        Ridge added to the information matrix, relative to its mean diagonal per pose, so the
        greedy start can rank poses before the design has full rank. Removed for the exchange
        when the design is of full rank.
    prior : (m, m) array, optional
        Information the design starts from, in the blocks' coordinates (a Bayesian design: an earlier
        calibration's, :func:`kincal.calibration.recalibration.plan_recalibration`); it stays in ``M``.
        Not with ``MSE``.

    Returns
    -------
    indices : (n,) ndarray of int
        Chosen candidates, in the order the design holds them.
    info : dict
        ``greedy`` and ``final`` criterion values (from the eigenvalues of M; −trace(W M⁻¹) for
        ``I``; −(trace(W M⁻¹) + bias²) for ``MSE``, whose ``greedy`` is its I-optimal start's), ``exchanges``.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"unknown criterion {criterion!r}; use one of {', '.join(CRITERIA)}")
    if criterion in ("I", "MSE") and weight is None:
        raise ValueError(f"criterion {criterion} needs the weight matrix W")
    if criterion == "MSE":
        if prior is not None:
            raise ValueError("criterion MSE takes no prior")
        if bias is None:
            raise ValueError("criterion MSE needs the bias terms (SagBias)")
        A = np.asarray(blocks, float)
        idx, info = select_poses(A, n, "I", max_exchanges, ridge, weight, start=start)
        start = info["final"] - bias.bias2(A, idx, weight)  # the I-optimal start's −(σ² + bias²)
        idx, f, steps = _mse_exchange(A, idx, weight, bias, 10 * n if max_exchanges is None else max_exchanges)
        return idx, {"greedy": start, "final": -f, "exchanges": info["exchanges"] + steps}
    A = np.asarray(blocks, float)
    M_c, k, m = A.shape
    if not 0 < n <= M_c:
        raise ValueError(f"cannot choose {n} of {M_c} candidates")
    scale = float(np.einsum("ckm,ckm->", A, A)) / (M_c * m)
    given = start is not None and criterion == "I"
    if given and len(set(int(i) for i in start)) != n:
        raise ValueError(f"start must hold {n} distinct candidates")
    design = _Design(A, [int(i) for i in start] if given else [], ridge * scale, prior)
    for _ in range(0 if given else n):
        design.add(int(np.argmax(design.gains())))
    held = A[design.idx].reshape(-1, m) if prior is None else design.M - design.ridge * np.eye(m)
    if np.linalg.matrix_rank(held) == m:
        design.ridge = 0.0
        design.refresh()
    greedy, greedy_idx = _value(design, criterion, weight), list(design.idx)
    max_exchanges = 10 * n if max_exchanges is None else max_exchanges
    steps = 0
    # DETMAX on the determinant: add the best candidate, drop the cheapest design pose.
    for steps in range(1, 0 if given else max_exchanges + 1):
        c = int(np.argmax(design.gains()))
        design.add(c)
        r = design.idx[int(np.argmax(design.losses()))]
        design.remove(r)
        if r == c:
            break
        if steps % 25 == 0:
            design.refresh()
    if criterion in ("O3", "O4"):
        design.refresh()
        best = float(_criterion(np.linalg.eigvalsh(design.M), criterion))
        for _ in range(max_exchanges):
            shortlist = np.argsort(design.gains())[::-1][:SHORTLIST]
            trial = design.M[None] + np.einsum("ckm,ckn->cmn", A[shortlist], A[shortlist])
            c = int(shortlist[int(np.argmax(_criterion(np.linalg.eigvalsh(trial), criterion)))])
            design.add(c)
            rows = np.array(design.idx)
            trial = design.M[None] - np.einsum("ckm,ckn->cmn", A[rows], A[rows])
            vals = _criterion(np.linalg.eigvalsh(trial), criterion)
            j = int(np.argmax(vals))
            r = int(rows[j])
            design.remove(r)
            steps += 1
            if r == c or vals[j] <= best * (1 + 1e-12):
                break
            best = float(vals[j])
    if criterion == "I":
        design.refresh()
        eye = np.eye(k)
        A2 = A.reshape(-1, m)
        # The determinant exchange before (and a step's rounding) can leave a design worse in I than the
        # greedy start: the best design seen is kept.
        best_idx, best_val = (list(design.idx), _value(design, criterion, weight))
        best_idx, best_val = (greedy_idx, greedy) if greedy > best_val else (best_idx, best_val)
        for _ in range(max_exchanges):
            # trace(W M⁻¹) falls by trace((I + G_c)⁻¹ A_c B A_cᵀ) on adding c, B = M⁻¹ W M⁻¹.
            B = design.Minv @ weight @ design.Minv
            H = (A2 @ B).reshape(A.shape) @ A.transpose(0, 2, 1)
            gain = np.einsum("cij,cji->c", np.linalg.inv(eye + design.G), H)
            gain[design.idx] = -np.inf
            c = int(np.argmax(gain))
            design.add(c)
            rows = np.array(design.idx)
            B = design.Minv @ weight @ design.Minv
            Hr = A[rows] @ B @ A[rows].transpose(0, 2, 1)
            rise = np.einsum("cij,cji->c", np.linalg.inv(eye - design.G[rows]), Hr)
            r = int(rows[int(np.argmin(rise))])
            design.remove(r)
            steps += 1
            if steps % 25 == 0:
                design.refresh()
            if (v := _value(design, criterion, weight)) > best_val:
                best_idx, best_val = list(design.idx), v
            if r == c:
                break
        if best_idx != design.idx:
            design.idx = best_idx
    design.refresh()
    final = _value(design, criterion, weight)
    return np.array(design.idx, dtype=int), {"greedy": greedy, "final": final, "exchanges": steps}


def _mse_exchange(A: np.ndarray, idx, W: np.ndarray, bias, max_exchanges: int) -> tuple[np.ndarray, float, int]:
    """DETMAX exchange on ``f = trace(W M⁻¹) + δᵀWδ − 2δᵀX + y`` (``δ = M⁻¹ Σ A_iᵀ b_i``) from design ``idx``.

    Adding a candidate ``c`` (``sign = +1``) or removing a design pose (``−1``) changes ``M⁻¹`` by
    ``−sign P S⁻¹ Pᵀ`` (``P = M⁻¹A_cᵀ``, ``S = I + sign A_c P``) and ``δ`` by ``P h`` with
    ``h = sign (b_c − S⁻¹(A_c δ + sign G_c b_c))``, ``G_c = A_c P``; both changes of ``f`` follow in
    closed form for every candidate at once. Returns the design, its ``f`` and the steps taken.
    """
    C, k, m = A.shape
    b, X, y = bias.b, bias.X, bias.y
    eye = np.eye(k)

    def state(sel):
        S = A[sel].reshape(-1, m)
        Minv = np.linalg.inv(S.T @ S)
        return Minv, Minv @ np.einsum("ckm,ckr->mr", A[sel], b[sel])

    def value(Minv, d):
        return float(np.trace(W @ Minv) + np.trace(d.T @ W @ d) - 2.0 * np.trace(d.T @ X) + y)

    def change(Minv, d, cand, sign):
        Ac, bc = A[cand], b[cand]
        P = np.einsum("mn,ckn->cmk", Minv, Ac)
        G = Ac @ P
        Si = np.linalg.inv(eye + sign * G)
        h = sign * (bc - Si @ (Ac @ d + sign * (G @ bc)))
        PWP = P.transpose(0, 2, 1) @ (W @ P)
        g = P.transpose(0, 2, 1) @ (W @ d - X)
        return (-sign * np.einsum("cij,cji->c", Si, PWP) + 2.0 * np.einsum("ckr,ckr->c", h, g)
                + np.einsum("ckr,ckr->c", h, PWP @ h))

    idx = [int(i) for i in idx]
    Minv, d = state(idx)
    f = value(Minv, d)
    steps = 0
    for step in range(1, max_exchanges + 1):
        steps = step
        cand = np.setdiff1d(np.arange(C), idx)
        c = int(cand[int(np.argmin(change(Minv, d, cand, +1.0)))])
        trial = idx + [c]
        Minv2, d2 = state(trial)
        r = trial[int(np.argmin(change(Minv2, d2, np.array(trial), -1.0)))]
        if r == c:
            break
        new = [i for i in trial if i != r]
        Minv_n, d_n = state(new)
        f_n = value(Minv_n, d_n)
        if f_n >= f:
            break
        idx, Minv, d, f = new, Minv_n, d_n, f_n
    return np.array(idx, dtype=int), f, steps


def _design_value(A: np.ndarray, idx, criterion: str, weight) -> float:
    """The criterion of the design ``idx`` of candidate blocks ``A`` (log det for O1 / D, −trace(W M⁻¹) for I)."""
    sel = A[np.asarray(idx, int)].reshape(-1, A.shape[2])
    M = sel.T @ sel
    if criterion == "I":
        return -float(np.trace(weight @ np.linalg.pinv(M)))
    return float(_criterion(np.linalg.eigvalsh(M), criterion))


def i_optimal_bound(blocks: np.ndarray, weight: np.ndarray, tol: float = 0.01, max_iter: int = 1000,
                    start: np.ndarray | None = None, working: int = 2000, rng=None) -> tuple[float, float, np.ndarray]:
    """The least ``trace(W M⁻¹)`` per pose any design drawn from these candidates can have.

    The continuous relaxation of I-optimal selection: pose weights ``w ≥ 0``, ``Σw = 1``,
    ``M(w) = Σ w_i A_iᵀA_i``, minimise ``φ(w) = trace(W M(w)⁻¹)``, a convex problem. Convexity gives
    for *any* ``w`` the certificate ``φ* ≥ 2φ(w) − max_i d_i(w)``, ``d_i = trace(A_i M⁻¹ W M⁻¹ A_iᵀ)``
    over all candidates (the tangent plane at ``w`` evaluated at the optimum), so the result is a
    bracket whatever the iteration does. The iteration is the multiplicative algorithm
    ``w_i ← w_i d_i / φ`` on a working set — ``working`` random candidates and ``start`` — that
    grows by the candidates the certificate finds most violating (``d_i > φ``), as in column
    generation, so each step costs ``working`` candidates, not all of them.

    Any plan of N poses, repeats included, is the design with weight 1/N on each of its poses, so
    its ``trace(W M_N⁻¹) = φ / N ≥ φ* / N``: no choice of N of these candidates predicts a lower
    mean position variance than ``lower / N``.

    Parameters
    ----------
    blocks : (M, k, m) array
        Per-candidate blocks of the weighted identification Jacobian (any column scaling).
    weight : (m, m) array
        ``W`` in the same column scaling, as for :func:`select_poses` criterion ``I``.
    tol : float
        Stop when ``(upper − lower) / upper < tol``.
    max_iter : int
        Multiplicative steps at most.
    start : array of int, optional
        Candidates to include in the working set (e.g. a plan).
    working : int
        Random candidates in the initial working set.
    rng : numpy.random.Generator, int or None
        Draws the working set.

    Returns
    -------
    lower, upper : float
        ``lower ≤ φ* ≤ upper`` (per unit total weight).
    w : (M,) ndarray
        The approximate design reached (``upper = φ(w)``).
    """
    A = np.asarray(blocks, float)
    M_c, k, m = A.shape
    A2 = A.reshape(-1, m)
    rng = np.random.default_rng(rng)
    active = rng.choice(M_c, min(M_c, working), replace=False)
    if start is not None:
        active = np.union1d(active, np.asarray(start, int))
    w = np.zeros(M_c)
    w[active] = 1.0 / len(active)
    lower, upper = -np.inf, np.inf

    def step(idx):
        X = (A[idx] * np.sqrt(w[idx])[:, None, None]).reshape(-1, m)
        Minv = np.linalg.inv(X.T @ X)
        return Minv @ weight @ Minv, float(np.trace(weight @ Minv))

    def leverage(X, B):
        return np.einsum("rm,rm->r", X @ B, X).reshape(-1, k).sum(axis=1)

    for it in range(max_iter):
        B, phi = step(active)
        if it % 25 == 0 or it == max_iter - 1:
            d = leverage(A2, B)
            lower, upper = max(lower, 2 * phi - float(d.max())), phi
            if upper - lower < tol * upper:
                break
            out = np.setdiff1d(np.flatnonzero(d > phi), active)
            new = out[np.argsort(d[out])[::-1][:100]]
            if len(new):
                w[new] = 0.1 / len(active)
                w /= w.sum()
                active = np.union1d(active, new)
                B, phi = step(active)
        d = leverage(A[active].reshape(-1, m), B)
        w[active] *= np.maximum(d, 0.0) / phi
        w /= w.sum()
        drop = w[active] < 1e-3 / len(active)
        w[active[drop]] = 0.0
        active = active[~drop]
    return lower, upper, w
