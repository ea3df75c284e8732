"""Calibration of a kinematic tree: one fit over several measured frames that share links (issue 19).

A robot with several measured frames — a humanoid's two hands, a mobile manipulator's hand and a
marker on its torso — is one :class:`~kincal.kinematics.tree.TreeModel`: a POE chain per frame
from the same base, the base frame and the joints the chains pass through in common (the torso)
one set of error coordinates. Every data file (an observation block of any instrument,
:mod:`kincal.instruments`) names the frame it observes; :func:`calibrate_tree` puts each block's
rows on its chain (:meth:`~kincal.kinematics.tree.TreeModel.tree_q`) and runs the stacked rank
analysis and Levenberg–Marquardt fit (:mod:`kincal.calibration.stack`) over the tree's global
vector and every block's own unknowns, so what the chains share is identified once, from every
file, with one covariance.

The result, :class:`TreeCalibration`, holds the global fit (names, values, σ, which frames hold
each coordinate, the QR's rank against the tree's complete-model count) and one ordinary
:class:`~kincal.calibration.result.Calibration` per frame: that chain's calibrated model, in its
own coordinate names, with σ and correlations from the tree's covariance — what
``kincal export``, ``compensate`` and a CAL.json take. The shared coordinates have the same value
and σ in every frame's calibration.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import KincalInputError
from ..fileio import file_sha256
from ..instruments.base import Observations
from ..instruments.relative_pose import RelativePoses
from ..kinematics.transforms import inv_T
from ..kinematics.tree import ZERO_PREFIX, TreeModel
from ..robots import Robot
from .calibrate import starting_model
from .identify import FitResult, Identifiability, Weights, fit_rig
from .joint_errors import JOINT_ERROR_REGISTRY
from .levels import AUTO, DEFAULT_LEVEL, LEVELS, identification_convention, level_fixed
from .observe import (
    BASE_NOT_DETERMINED,
    block_contribution,
    matching_block,
    observation_warnings,
    residual_rows_table,
    validate_block,
)
from .result import UNDETERMINED_BY_BASE, Calibration
from .stack import StackFit, before_and_analysis, fit_stack, predicted_frames
from .tree_rigs import held_on_rigs, on_rigs, rig_pose, rig_table

__all__ = ["TreeCalibration", "tree_of", "analyze_tree", "calibrate_tree", "tree_free", "tree_needs_zeros",
           "zero_table", "TREE_METHOD"]

#: The convention of a tree's chains (a POE coordinate moves its own joint only, so joints are shared exactly).
TREE_METHOD = "poe"


def tree_of(robots: Sequence[Robot], frames: Sequence[str]) -> TreeModel:
    """The tree of serial robots (one per measured frame, from one base; joints named as in the URDF):
    chains whose first joints have the same names share them.

    Raises
    ------
    KincalInputError
        Robots that are not one tree (shared joints, or base frames, that differ in geometry).
    """
    chains = [starting_model(r.model, TREE_METHOD) for r in robots]
    try:
        return TreeModel(tuple(chains), tuple(frames), tuple(tuple(r.joint_names) for r in robots))
    except ValueError as exc:
        raise KincalInputError(str(exc), hint="the chains of a tree come from one URDF, one base link") from None


@dataclass
class TreeCalibration:
    """The result of :func:`calibrate_tree`.

    Attributes
    ----------
    tree : TreeModel
        The calibrated tree (world = the instruments' world).
    nominal, before : TreeModel
        The starting tree (rig frames registered) and the nominal geometry with the rig frames fitted.
    analysis : Identifiability
        The stacked QR of the global coordinates and the blocks' own unknowns.
    fit : FitResult
        The global fit (free coordinates, then the blocks' unknowns).
    complete_count : int
        The tree's complete, minimal parameter count (:meth:`TreeModel.complete_count`).
    calibrations : dict
        Frame → :class:`~kincal.calibration.result.Calibration` of its chain.
    frames_of_blocks : list of str
        The frame each block observes (as given; a further rig's blocks are one block of :attr:`blocks`).
    instruments : list of dict
        Each block's contribution (:func:`~kincal.calibration.observe.block_contribution`) with its ``frame``.
    validation : list of dict
        Each held-out block's scores (:func:`~kincal.calibration.observe.validate_block`) with its ``frame``.
    level : str
        The calibration level (:func:`tree_free`).
    stack_fits : (StackFit, StackFit) or None
        The stacked fits before (the nominal, rig frames fitted) and after: what the residuals are made of.
    blocks, held : tuple of Observations
        The calibration and held-out blocks, in tree rows (:meth:`TreeModel.tree_q`).
    warnings : list of QualityWarning
        The fit-quality warnings (:func:`~kincal.calibration.observe.observation_warnings`).
    rigs : dict
        Rig name → its files, frames and ``tracker_T_base`` (:func:`~.tree_rigs.rig_table`); empty
        without tracker blocks.
    """

    tree: TreeModel
    nominal: TreeModel
    before: TreeModel
    analysis: Identifiability
    fit: FitResult
    complete_count: int
    calibrations: dict
    frames_of_blocks: list
    instruments: list = field(default_factory=list)
    validation: list = field(default_factory=list)
    level: str = DEFAULT_LEVEL
    stack_fits: tuple | None = None
    blocks: tuple = ()
    held: tuple = ()
    warnings: list = field(default_factory=list)
    rigs: dict = field(default_factory=dict)

    @property
    def instrument_validation(self) -> list:
        """:attr:`validation` under the name a calibration from instruments gives it (the residual table reads it)."""
        return self.validation

    def residual_table(self) -> dict:
        """Per-row residuals of every block, before and after, as the columns of one long table
        (:func:`~kincal.calibration.observe.residual_rows_table` with a ``frame`` column: the frame, or
        frames joined by ``+``, each block observes)."""
        frames = [c["frame"] for c in self.instruments] + [v["frame"] for v in self.validation]
        return residual_rows_table(self, self.blocks, self.held, [c["file"] for c in self.instruments],
                                   [v["file"] for v in self.validation], block_columns={"frame": frames})

    @property
    def model_rank(self) -> int:
        """Global coordinates of the arm the QR keeps."""
        names = set(self.tree.error_names)
        return sum(n in names for n in self.analysis.kept)

    def table(self) -> list[dict]:
        """One row per global coordinate: ``name``, ``unit``, ``frames`` (the chains holding it),
        ``status`` (identified / redundant / fixed), ``change`` (identified − nominal step) and ``std``."""
        free = dict(zip(self.fit.free, range(len(self.fit.free))))
        red = set(self.analysis.redundant)
        out = []
        for n, u in zip(self.tree.error_names, self.tree.error_units):
            i = free.get(n)
            out.append({"name": n, "unit": u, "frames": list(self.tree.holders(n)),
                        "status": "identified" if i is not None else ("redundant" if n in red else "fixed"),
                        "change": float(self.fit.delta[i]) if i is not None else 0.0,
                        "std": float(self.fit.std[i]) if i is not None and np.isfinite(self.fit.std[i]) else None})
        return out

    def summary(self) -> dict:
        """JSON-ready: frames, files, rank and counts, and :meth:`table`."""
        return {"frames": list(self.tree.frames), "shared": list(self.tree.shared), "level": self.level,
                "rank": self.model_rank, "complete_count": self.complete_count,
                "unknowns": len(self.tree.error_names), "stack_rank": int(self.analysis.rank),
                "gauges": list(self.analysis.gauges),
                "fit": {"converged": bool(self.fit.converged), "cost_initial": float(self.fit.cost_initial),
                        "cost": float(self.fit.cost), "sigma0": float(self.fit.sigma0)},
                "blocks": [{"frame": c["frame"], "file": c["file"], "instrument": c["instrument"],
                            "observations": c["observations"], "rms_before": c["rms_before"],
                            "rms_after": c["rms_after"]} for c in self.instruments],
                "validation": [{"frame": v["frame"], "file": v["file"], "error_before": v["error_before"],
                                "error_after": v["error_after"]} for v in self.validation],
                "parameters": self.table()} | ({"zeros": zero_table(self)} if self.tree.zeros is not None else {}) \
            | ({"rigs": self.rigs} if self.rigs else {})


def zero_table(res: TreeCalibration) -> dict[str, dict]:
    """Joint → ``{"value", "std", "unit"}`` of the identified joint zeros (``--level joint-offsets``); empty without."""
    t = res.tree
    if t.zeros is None:
        return {}
    rows = {r["name"]: r for r in res.table()}
    return {j: {"value": float(z), "std": rows[ZERO_PREFIX + j]["std"], "unit": rows[ZERO_PREFIX + j]["unit"]}
            for j, z in zip(t.tree_joints, t.zeros)}


def _start(tree: TreeModel, blocks: Sequence[Observations], frames: Sequence[int], max_iter: int) -> TreeModel:
    """The rig registered on the first block that measures frames (its chain's base and tool, the
    base then every chain's), then each relative-pose block's target mount on its measurements.
    ``blocks`` are in tree rows; a block of several chains registers on the rows of ``frames``'s."""
    for block, c in zip(blocks, frames):
        meas = block.measured_frames()
        if meas is None:
            continue
        rows, q = tree.chain_rows(c, block.q)  # the block's rows of chain c, in its joint values
        meas = replace(meas.subset(rows), q=q, joint_types=None)
        chain = tree.chains[c]
        em = "pose" if meas.full_pose else "position"
        _, fitted = fit_rig(chain, meas, Weights.from_measurements(meas), em, max_iter=max_iter)
        tree = tree.with_chains([fitted if d == c else m.with_frames(base=fitted.base)
                                 for d, m in enumerate(tree.chains)])
        break
    return _register_targets(tree, blocks)


def _register_targets(tree: TreeModel, blocks: Sequence[Observations]) -> TreeModel:
    """Each :class:`~kincal.instruments.relative_pose.RelativePoses` block's target mount (its chain's
    tool) registered in closed form at the current tree: a board held by a hand starts anywhere."""
    for block in blocks:
        if isinstance(block, RelativePoses):
            c = int(round(block.q[0, 1, -1]))
            C = block.target_registration(predicted_frames(tree, block))
            tree = tree.with_chains([m.with_frames(tool=m.tool @ C) if d == c else m
                                     for d, m in enumerate(tree.chains)])
    return tree


def _complete_count(tree: TreeModel, blocks: Sequence[Observations], held_on, position_only) -> int:
    """The tree's complete count; for relative poses of one sensor–target pair alone (no block sees
    a world), the count of the chain between them (:meth:`TreeModel.relative_count`)."""
    pairs = set(held_on)
    if len(pairs) == 1 and all(isinstance(b, RelativePoses) for b in blocks):
        (sensor, target), = pairs
        return tree.relative_count(sensor, target, all(b.position_only for b in blocks))
    return tree.complete_count(position_only)


def tree_free(tree: TreeModel, level: str = DEFAULT_LEVEL, fixed=(), free=()) -> set[str]:
    """The global coordinates a tree fit at ``level`` identifies (before the QR): the level's roles
    (:mod:`.levels`: rig frames; joint zeros, which the tree must carry; the lines and ``M``), minus
    ``fixed`` (``--fix``), plus ``free`` (``--free``).

    Raises
    ------
    KincalInputError
        ``auto`` (it chooses by cross-validation over one tracker file's poses), an unknown level, a
        name that is none of the tree's coordinates.
    """
    if level == AUTO:
        raise KincalInputError("--level auto chooses the model by cross-validation over one tracker file's poses; "
                               "a tree fit takes a level by name", key="--level",
                               hint=f"use one of {', '.join(LEVELS)}")
    return set(tree.error_names) - level_fixed(tree, level, set(fixed or ()), set(free or ()), "the tree")


def tree_needs_zeros(level: str) -> bool:
    """Whether a tree fit at ``level`` carries joint-zero coordinates (zeros but no other geometry: POE has
    none, so the tree adds one per joint, :meth:`~kincal.kinematics.tree.TreeModel.with_zeros`)."""
    return level != AUTO and identification_convention(level, TREE_METHOD) != TREE_METHOD


def _chain_part(tree: TreeModel, c: int, analysis: Identifiability, sf: StackFit, w_rows) -> tuple:
    """Chain ``c``'s analysis and fit, in its own coordinate names, from the tree's (its joint zeros, if
    any, folded into its lines: :meth:`~kincal.kinematics.tree.TreeModel.folded`)."""
    chain = sf.model.folded().chains[c]
    local = dict(zip((tree.error_names[i] for i in tree.index(c)), chain.error_names))
    kept = tuple(local[n] for n in analysis.kept if n in local)
    an = replace(analysis, names=tuple(local[n] for n in analysis.names if n in local), kept=kept,
                 redundant=tuple(local[n] for n in analysis.redundant if n in local), rank=len(kept))
    f = sf.fit
    pick = [i for i, n in enumerate(f.free) if n in local]
    fit = FitResult(chain, tuple(local[f.free[i]] for i in pick), np.asarray(f.delta)[pick],
                    np.asarray(f.std)[pick], np.asarray(f.correlation)[np.ix_(pick, pick)], f.cost, f.cost_initial,
                    f.iterations, f.converged, f.message, (), w_rows, f.sigma0)
    return an, fit


def _frames_of(tree: TreeModel, block: Observations, frame) -> tuple[int, ...]:
    """The chains (indices) a tree block observes, in order of first appearance."""
    if frame is not None:
        return (tree.frames.index(frame),)
    return tuple(dict.fromkeys(int(round(c)) for c in block.frame_q()[:, -1]))


def _check_blocks(tree: TreeModel, blocks, block_frames, sources, what="calibration"):
    out = []
    for i, (b, f) in enumerate(zip(blocks, block_frames)):
        where = None if sources is None else str(sources[i])
        if f is None:  # the block's rows are the tree's already (several frames per observation: each its own)
            if b.q.shape[-1] != tree.n_joints + 1:
                raise KincalInputError(f"{b.q.shape[-1]} values per row; a tree's rows have its {tree.n_joints} "
                                       "joints and the frame", file=where, hint="make them with TreeModel.tree_q")
            out.append(b)
            continue
        if f not in tree.frames:
            raise KincalInputError(f"{what} file observes frame {f!r}, which is none of the tree's "
                                   f"({', '.join(tree.frames)})", file=where, hint="check --frame-of")
        c = tree.frames.index(f)
        q = b.q
        n = len(tree.joints[c])
        if q.shape[-1] != n:
            raise KincalInputError(f"{q.shape[-1]} joint values per observation; the chain to {f} has {n} joints",
                                   file=where, hint="check --frame-of and the joint columns")
        out.append(b.with_q(tree.tree_q(c, q)))
    return out


def _prepare(robots, frames, blocks, block_frames, fixed, free, level, rank_tol, max_iter, sources, rigs=None
             ) -> tuple:
    """What a tree fit and a tree's rank analysis share: the tree (with zeros at ``joint-offsets``), the
    blocks in tree rows (each further rig's joined: :func:`~.tree_rigs.on_rigs`), the chains each
    observes, the start (rig registered), the "before" fit (the nominal with the rig frames and the
    blocks' unknowns fitted), the stacked QR there, and ``(sources, block_rigs, reference)`` of the
    blocks."""
    blocks, block_frames = tuple(blocks), tuple(block_frames)
    if not blocks:
        raise KincalInputError("no observations", hint="give at least one data file")
    if len(block_frames) != len(blocks):
        raise ValueError(f"{len(blocks)} blocks but {len(block_frames)} frames")
    tree0 = tree_of(robots, frames)
    if tree_needs_zeros(level):
        tree0 = tree0.with_zeros(np.zeros(tree0.n_joints))
    free = tree_free(tree0, level, fixed, free)  # names checked before any fit
    tblocks = _check_blocks(tree0, blocks, block_frames, sources)
    tblocks, sources, block_rigs, reference = on_rigs(tblocks, rigs, sources)
    held_on = [_frames_of(tree0, b, None) for b in tblocks]  # chains each block observes (its tree rows)
    model0 = _start(tree0, tblocks, [h[0] for h in held_on], max_iter)
    try:
        before, analysis = before_and_analysis(model0, tblocks, free, rank_tol, max_iter)
    except ValueError as exc:
        raise KincalInputError(str(exc), file=None if sources[0] is None else str(sources[0])) from None
    return tree0, tblocks, held_on, model0, before, analysis, (sources, block_rigs, reference)


def analyze_tree(robots: Sequence[Robot], frames: Sequence[str], blocks: Sequence[Observations],
                 block_frames: Sequence[str], level: str = DEFAULT_LEVEL, rank_tol: float = 1e-7,
                 max_iter: int = 100, sources: Sequence[str] | None = None,
                 rigs: Sequence[str | None] | None = None) -> dict:
    """Identifiability of a tree from observation blocks (``kincal analyze --frame-of``): the stacked QR at
    the nominal tree with its rig frames fitted, as :func:`calibrate_tree` runs it before its fit.

    Returns
    -------
    dict
        JSON-ready: ``frames``, ``shared``, ``rank`` (the tree's coordinates the QR keeps),
        ``complete_count`` (:meth:`~kincal.kinematics.tree.TreeModel.complete_count`), ``unknowns``,
        ``stack_rank``, ``n_rows``, ``condition``, ``gauges``, ``summary`` (the QR's text) and
        ``parameters`` (per global coordinate: ``name``, ``unit``, ``frames``, ``status`` identifiable /
        redundant / fixed).

    Raises
    ------
    KincalInputError
        As :func:`calibrate_tree` before its fit.
    """
    tree0, tblocks, held_on, model0, before, an, _ = _prepare(robots, frames, blocks, block_frames, (), (), level,
                                                              rank_tol, max_iter, sources, rigs)
    kept, red = set(an.kept), set(an.redundant)
    position_only = [not any(b.orientation for b, h in zip(tblocks, held_on) if k in h) for k in range(len(frames))]
    return {"frames": list(model0.frames), "shared": list(model0.shared), "level": level,
            "rank": sum(n in kept for n in model0.error_names),
            "complete_count": _complete_count(tree0, tblocks, held_on, position_only),
            "unknowns": len(model0.error_names), "stack_rank": int(an.rank), "n_rows": int(an.n_rows),
            "condition": float(an.condition), "gauges": list(an.gauges), "summary": an.summary(),
            "parameters": [{"name": n, "unit": u, "frames": list(model0.holders(n)),
                            "status": "identifiable" if n in kept else "redundant" if n in red else "fixed"}
                           for n, u in zip(model0.error_names, model0.error_units)]}


def calibrate_tree(robots: Sequence[Robot], frames: Sequence[str], blocks: Sequence[Observations],
                   block_frames: Sequence[str], fixed: set[str] | None = None, loss: str = "linear",
                   rank_tol: float = 1e-7, max_iter: int = 100, sources: Sequence[str] | None = None,
                   validation: Sequence[Observations] = (), validation_frames: Sequence[str] = (),
                   validation_sources: Sequence[str] | None = None, level: str = DEFAULT_LEVEL,
                   free: set[str] | None = None, rigs: Sequence[str | None] | None = None,
                   validation_rigs: Sequence[str | None] | None = None) -> TreeCalibration:
    """Calibrate a tree of chains from observation blocks of any instruments (see the module docstring).

    Parameters
    ----------
    robots : sequence of Robot
        One serial robot per measured frame, from the same base link, joints named as in the URDF
        (:func:`kincal.io.urdf.tree_robots`).
    frames : sequence of str
        The measured frame of each robot (its tip link).
    blocks : sequence of Observations
        The data, each in its chain's model joint values (rad / mm).
    block_frames : sequence of str or None
        The frame each block observes; None for a block whose joint values are the tree's rows already
        (:meth:`~kincal.kinematics.tree.TreeModel.tree_q` of each frame, the tree :func:`tree_of` makes):
        an observation of several frames (``frames_per_observation``), each on its own chain — a bar
        held between the two hands, a camera on the head seeing the hand.
    fixed : set of str, optional
        Global error coordinates (:attr:`TreeModel.error_names`) to keep at nominal.
    loss, rank_tol, max_iter
        As for :func:`~kincal.calibration.observe.calibrate_observations`.
    sources : sequence of str, optional
        Each block's file.
    validation, validation_frames, validation_sources
        Held-out blocks, the frame each observes, their files: each scored in its own quantity.
    level : {"registration", "joint-offsets", "geometric"}, default "geometric"
        What to identify, by role (:mod:`.levels`): the rig frames (base, each frame's tool); and the
        joint zeros, one ``zero.<joint>`` per tree joint shared by the chains through it (each frame's
        CAL.json has them folded into its lines, exactly); or the complete tree (:func:`tree_free`).
    free : set of str, optional
        Global coordinates to identify although ``level`` keeps them (``--free``).
    rigs, validation_rigs : sequence of str or None, optional
        The rig (tracker frame) each tracker block was measured in (``--rig-of``; None: the default
        rig). The first tracker block's rig is the tree's world; each other rig's blocks are one
        :class:`~kincal.instruments.station.StationObservations` block, its pose 6 unknowns
        (:mod:`.tree_rigs`). Default: one rig for all.

    Raises
    ------
    KincalInputError
        No blocks, a block of a frame the tree does not have or with another joint count, robots that
        are not one tree, a block's unknowns that its data cannot place, fewer equations than unknowns.
    """
    block_frames = tuple(block_frames)
    free_given = set(free or ())
    tree0, tblocks, held_on, model0, before, analysis, (sources, block_rigs, reference) = _prepare(
        robots, frames, blocks, block_frames, fixed, free_given, level, rank_tol, max_iter, sources, rigs)
    held = _check_blocks(tree0, validation, validation_frames, validation_sources, "held-out")
    held = held_on_rigs(held, validation_rigs, validation_sources, block_rigs, reference)
    cidx = [h[0] for h in held_on]
    names = model0.error_names
    name_set = set(names)
    kept = [n for n in analysis.kept if n in name_set]
    equations = sum(b.n * b.equations() for b in tblocks)
    if equations <= len(analysis.kept):
        raise KincalInputError(f"{equations} equations for {len(analysis.kept)} identifiable unknowns",
                               hint="measure more poses (3× the unknowns is advisable)")
    after = fit_stack(before.model, tblocks, free=kept, max_iter=max_iter, loss=loss,
                      nuisance=[n for n in analysis.kept if n not in name_set])
    tree = after.model
    position_only = [not any(b.orientation for b, h in zip(tblocks, held_on) if k in h) for k in range(len(frames))]
    contributions = []
    for i, b in enumerate(tblocks):
        c = block_contribution(b, before, after, i, None if sources[i] is None else str(sources[i]))
        c["frame"] = "+".join(tree.frames[k] for k in held_on[i])
        contributions.append(c)
    val = []
    for j, hb in enumerate(held):
        where = None if validation_sources is None else str(validation_sources[j])
        i = matching_block(tblocks, after.stack.nuisances, hb, tree)
        if i < 0:
            raise KincalInputError(f"held-out {hb.instrument} observations match no calibration file", file=where,
                                   hint="validate on held-out observations of the same instruments, same ids")
        v = validate_block(hb, i, before, after, where)
        v["frame"] = "+".join(tree.frames[k] for k in _frames_of(tree0, hb, validation_frames[j]))
        val.append(v)
    base_determined = not any(n in analysis.redundant for n in UNDETERMINED_BY_BASE)
    result = TreeCalibration(tree, model0, before.model, analysis, after.fit,
                             _complete_count(tree0, tblocks, held_on, position_only), {}, list(block_frames),
                             contributions, val, level, (before, after), tuple(tblocks), tuple(held))
    result.rigs = rig_table(after, block_rigs, reference, sources, held_on, tree.frames)
    result.warnings = observation_warnings(result)
    summary = result.summary()
    k_obs = np.concatenate([np.full(b.n, c) for b, c in zip(tblocks, cidx)])  # (a weight per observation)
    w = np.asarray(after.fit.pose_weights) if after.fit.pose_weights is not None else np.ones(len(k_obs))
    folded = tree.folded()  # the joint zeros (joint-offsets) in each chain's lines: what a CAL.json holds
    zeros = zero_table(result)
    for c, frame in enumerate(frames):
        an, fit = _chain_part(tree, c, analysis, after, w[k_obs == c])
        em = "position" if position_only[c] else "pose"
        an = replace(an, error_model=em)
        start = tree0.chains[c]
        # a frame seen only through a further rig: its calibration in that rig's frame (its tracker_T_base)
        seen = {r for r, h in zip(block_rigs, held_on) if c in h and r is not None}
        rig = seen.pop() if len(seen) == 1 else reference
        S0, S1 = (rig_pose(sf, block_rigs, rig) for sf in (before, after))
        identified = folded.chains[c].with_frames(base=S1 @ folded.chains[c].base)
        was = before.model.folded().chains[c]
        nom = model0.chains[c]
        res = Calibration.from_models(TREE_METHOD, robots[c], identified, identified.base @ inv_T(start.base),
                                      identified, em, nominal=nom.with_frames(base=S0 @ nom.base),
                                      before=was.with_frames(base=S0 @ was.base), analysis=an, fit=fit,
                                      conversion_discrepancy=None)
        res.base_determined = base_determined
        res.instruments = [{k: v for k, v in ct.items() if k != "frame"} for ct, h in zip(contributions, held_on)
                           if c in h]
        res.options = {"method": TREE_METHOD, "error_model": em, "loss": loss, "rank_tol": rank_tol, "level": level,
                       "fixed": sorted(n for n in (fixed or ()) if n in set(tree.error_names[i]
                                                                              for i in tree.index(c))),
                       "n_poses": int(sum(b.n for b, h in zip(tblocks, held_on) if c in h)),
                       "instruments": [b.instrument for b, h in zip(tblocks, held_on) if c in h],
                       "frame": "tracker" if base_determined else BASE_NOT_DETERMINED,
                       "tree": {key: summary[key] for key in ("frames", "shared", "rank", "complete_count",
                                                              "unknowns", "stack_rank")} | {"frame": frame}
                                | ({"zeros": {j: z for j, z in zeros.items() if j in robots[c].joint_names}}
                                   if zeros else {})}
        if rig is not None:
            res.options["rig"] = rig  # the rig (tracker frame) its base is in; the tree's is in the reference
            res.options["reference_rig"] = reference
        if free_given:
            res.options["free"] = sorted(free_given)
        for kind in JOINT_ERROR_REGISTRY.values():
            res.options[kind.option] = kind.recorded(None)
        mine = [f for s, h in zip(sources, held_on) if c in h and s is not None for f in str(s).split("+")]
        res.provenance = {"kincal_version": __version__, "created": _dt.datetime.now(_dt.timezone.utc).isoformat(),
                          "input_file": mine[0] if mine else None, "input_files": mine,
                          "input_sha256": [file_sha256(f) if Path(f).exists() else None for f in mine],
                          "robot": robots[c].name}
        res.warnings = observation_warnings(res)  # its own blocks' (and the fit's)
        result.calibrations[frame] = res
    return result
