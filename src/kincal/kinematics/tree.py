"""Kinematic trees: several serial chains from one base link that share their first joints.

A robot with several measured frames — both hands of a humanoid, a marker on the torso and one on
the hand, two tips of one arm — is one :class:`TreeModel`: one product-of-exponentials chain
(:class:`~kincal.kinematics.models.POEModel`) per measured frame, all from the same base, and one
flat vector of error coordinates in which what the chains share is one coordinate:

* the base frame (``base.*``), in every chain;
* each joint that several chains pass through: the coordinates of joint ``k`` of a chain (POE
  ``S{k}.*``, the joint's axis line in the base frame) are shared by the chains whose first ``k``
  joints are the same joints (the same path from the base, named alike);
* each chain's own joints, its ``M`` and its ``tool`` are its own.

Global names: a coordinate every chain has keeps its chain name (``base.x``, ``S1.r1``); any other
carries the frame of the first chain that has it (``S3.r1@arm_left_7_link``, ``tool.x@head``).
Because a POE coordinate moves its own axis line only, a step of the global vector is the same
step in every chain that holds it, so the shared joints stay one geometry.

Joint zeros (``zeros``, optional): one offset per tree joint, ``zero.<joint>`` (rad / mm), shared by
every chain through that joint — the arm stands at ``q + zeros``. POE has no joint-zero coordinate
(a zero offset turns every later axis line, which the complete model absorbs), so a tree carries
them only when asked (``calibrate --level joint-offsets``: the rig frames and the zeros, the lines
nominal); :meth:`TreeModel.folded` puts them into the chains' lines and ``M``, exactly.

The tree's joint values are the union of the chains' joints (in order of first appearance) and
one more column, the index of the chain (frame) a row observes: ``q`` (N, n_tree + 1).
:meth:`TreeModel.fk` and :meth:`TreeModel.jacobian_rows` take such rows and answer with the frame
each row names, the Jacobian's columns those of the global vector — so the stacked identification
(:mod:`kincal.calibration.stack`), its rank analysis, Levenberg–Marquardt and covariance run on a
tree as on one chain. :meth:`TreeModel.tree_q` makes the rows of one chain's joint values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .models import KinematicModel
from .transforms import exp_so3, make_T

__all__ = ["TreeModel", "SHARED_TOL_MM", "ZERO_PREFIX"]

#: The prefix of a joint-zero coordinate of a tree: ``zero.<joint name>``.
ZERO_PREFIX = "zero."

#: Shared joints must have the same axis line in every chain to this tolerance (mm; rad ×1000).
SHARED_TOL_MM = 1e-6


def _joint_of(name: str) -> int | None:
    """The 1-based joint of a POE error coordinate (``S3.r1`` → 3), None for base / M / tool."""
    head = name.partition(".")[0]
    return int(head[1:]) if head.startswith("S") and head[1:].isdigit() else None


@dataclass(frozen=True, eq=False)
class TreeModel:
    """Serial chains from one base with shared joints: see the module's description.

    Parameters
    ----------
    chains : sequence of KinematicModel
        One POE chain per measured frame, all with the same base frame.
    frames : sequence of str
        The measured frame of each chain (its tip link), unique; they label the chains' own coordinates.
    joints : sequence of sequence of str
        Each chain's moving joints, base to tip (URDF names): chains whose first ``k`` names agree share
        those joints.
    zeros : (n_tree,) array, optional
        Joint zero offsets of :attr:`tree_joints` (rad / mm): with them the coordinates end with one
        ``zero.<joint>`` per tree joint. None (the default): no zero coordinates.

    Raises
    ------
    ValueError
        A chain that is not POE, frames not unique, joint names that disagree with a chain's joint
        count, chains whose shared joints (or base frames) differ in geometry.
    """

    chains: tuple[KinematicModel, ...]
    frames: tuple[str, ...]
    joints: tuple[tuple[str, ...], ...]
    zeros: np.ndarray | None = None
    _index: tuple[np.ndarray, ...] = field(init=False, repr=False)
    _names: tuple[str, ...] = field(init=False, repr=False)
    _joint_cols: tuple[np.ndarray, ...] = field(init=False, repr=False)
    _tree_joints: tuple[str, ...] = field(init=False, repr=False)
    _types: tuple[str, ...] = field(init=False, repr=False)

    def __post_init__(self):
        chains, frames = tuple(self.chains), tuple(str(f) for f in self.frames)
        joints = tuple(tuple(j) for j in self.joints)
        object.__setattr__(self, "chains", chains)
        object.__setattr__(self, "frames", frames)
        object.__setattr__(self, "joints", joints)
        if not chains or not (len(chains) == len(frames) == len(joints)):
            raise ValueError(f"a tree needs one frame and joint list per chain: {len(chains)} chains, "
                             f"{len(frames)} frames, {len(joints)} joint lists")
        if len(set(frames)) != len(frames):
            raise ValueError(f"the frames of a tree are unique: {', '.join(frames)}")
        for m, f, js in zip(chains, frames, joints):
            if m.convention != "poe":
                raise ValueError(f"chain {f}: a tree is made of POE chains, not {m.convention}")
            if len(js) != m.n_joints:
                raise ValueError(f"chain {f}: {len(js)} joint names for {m.n_joints} joints")
        tree_joints, types = [], []
        for m, js in zip(chains, joints):
            for j, t in zip(js, m.joint_types):
                if j not in tree_joints:
                    tree_joints.append(j)
                    types.append(t)
        names: list[str] = []
        where: dict[str, int] = {}
        index = []
        for c, m in enumerate(chains):
            idx = []
            for n in m.error_names:
                g = self._global_name(c, n)
                if g not in where:
                    where[g] = len(names)
                    names.append(g)
                idx.append(where[g])
            index.append(np.array(idx, dtype=int))
        for g, i in where.items():  # shared coordinates must start from one geometry
            holders = [c for c, ix in enumerate(index) if i in ix]
            if len(holders) > 1:
                self._check_shared(g, holders)
        if self.zeros is not None:
            z = np.array(self.zeros, dtype=float)
            if z.shape != (len(tree_joints),):
                raise ValueError(f"{z.shape} joint zeros for the tree's {len(tree_joints)} joints")
            z.setflags(write=False)
            object.__setattr__(self, "zeros", z)
            names += [ZERO_PREFIX + j for j in tree_joints]
        object.__setattr__(self, "_tree_joints", tuple(tree_joints))
        object.__setattr__(self, "_types", tuple(types))
        object.__setattr__(self, "_names", tuple(names))
        object.__setattr__(self, "_index", tuple(index))
        object.__setattr__(self, "_joint_cols", tuple(np.array([tree_joints.index(j) for j in js], dtype=int)
                                                      for js in joints))

    # -- sharing -----------------------------------------------------------------------------
    def _sharers(self, c: int, name: str) -> list[int]:
        """The chains that hold chain ``c``'s coordinate ``name`` (itself included)."""
        if name.startswith("base."):
            return list(range(len(self.chains)))
        k = _joint_of(name)
        if k is None:
            return [c]
        path = self.joints[c][:k]
        return [d for d, js in enumerate(self.joints) if js[:k] == path]

    def _global_name(self, c: int, name: str) -> str:
        holders = self._sharers(c, name)
        return name if len(holders) == len(self.chains) else f"{name}@{self.frames[holders[0]]}"

    def _check_shared(self, g: str, holders: list[int]) -> None:
        ref = self.chains[holders[0]]
        k = _joint_of(g.partition("@")[0])
        for c in holders[1:]:
            m = self.chains[c]
            if k is None:
                bad = np.abs(m.base - ref.base).max() > SHARED_TOL_MM
            else:
                bad = (np.abs(m.axis[k - 1] - ref.axis[k - 1]).max() * 1000 > SHARED_TOL_MM
                       or np.abs(m.point[k - 1] - ref.point[k - 1]).max() > SHARED_TOL_MM
                       or m.joint_types[k - 1] != ref.joint_types[k - 1])
            if bad:
                what = "base frame" if k is None else f"joint {self.joints[c][k - 1]!r}"
                raise ValueError(f"chains {self.frames[holders[0]]} and {self.frames[c]} share the {what} but "
                                 "disagree on its geometry")

    # -- the flat vector ---------------------------------------------------------------------
    @property
    def error_names(self) -> tuple[str, ...]:
        """The global error coordinates (shared ones once)."""
        return self._names

    @property
    def error_units(self) -> tuple[str, ...]:
        """Units of :attr:`error_names` (``mm`` or ``rad``)."""
        out = [""] * len(self._names)
        for m, idx in zip(self.chains, self._index):
            for i, u in zip(idx, m.error_units):
                out[i] = u
        if self.zeros is not None:
            out[self._n_geometry:] = ["rad" if t == "R" else "mm" for t in self._types]
        return tuple(out)

    @property
    def _n_geometry(self) -> int:
        """Coordinates of the chains (the zeros, if any, follow them)."""
        return len(self._names) - (0 if self.zeros is None else len(self._tree_joints))

    def index(self, c: int) -> np.ndarray:
        """Positions in :attr:`error_names` of chain ``c``'s error coordinates (its own order)."""
        return self._index[c]

    def holders(self, name: str) -> tuple[str, ...]:
        """The frames whose chains hold the global coordinate ``name``."""
        i = self._names.index(name)
        if i >= self._n_geometry:
            j = name[len(ZERO_PREFIX):]
            return tuple(f for f, js in zip(self.frames, self.joints) if j in js)
        return tuple(f for f, idx in zip(self.frames, self._index) if i in idx)

    @property
    def shared(self) -> tuple[str, ...]:
        """The global coordinates held by more than one chain."""
        return tuple(n for n in self._names if len(self.holders(n)) > 1)

    @property
    def tree_joints(self) -> tuple[str, ...]:
        """The tree's moving joints (every chain's, once), the first columns of its rows."""
        return self._tree_joints

    @property
    def joint_types(self) -> tuple[str, ...]:
        """Types of :attr:`tree_joints` (the first chain's come first: its first two joints lead the QR's gauge)."""
        return self._types

    @property
    def n_joints(self) -> int:
        """Joints of the tree (its rows have one more column, the frame)."""
        return len(self._tree_joints)

    @property
    def convention(self) -> str:
        return "poe-tree"

    @property
    def base(self) -> np.ndarray:
        """``world_T_base``, shared by the chains."""
        return self.chains[0].base

    def chain(self, frame: str | int) -> KinematicModel:
        """The chain of a frame (name or index)."""
        return self.chains[frame if isinstance(frame, (int, np.integer)) else self.frames.index(frame)]

    def frame_index(self, frame: str) -> int:
        """The index of a frame (its chain)."""
        try:
            return self.frames.index(frame)
        except ValueError:
            raise ValueError(f"no frame {frame!r} in the tree ({', '.join(self.frames)})") from None

    def tree_q(self, frame: str | int, q: np.ndarray) -> np.ndarray:
        """The tree rows (N, n_tree + 1) of chain joint values ``q`` (N, n_chain) observing ``frame``;
        the other chains' joints are 0 (they move no frame of this chain)."""
        c = frame if isinstance(frame, (int, np.integer)) else self.frame_index(frame)
        q = np.asarray(q, dtype=float)
        lead = q.shape[:-1]
        q = q.reshape(-1, q.shape[-1])
        if q.shape[1] != len(self._joint_cols[c]):
            raise ValueError(f"frame {self.frames[c]}: {q.shape[1]} joint values for its {len(self._joint_cols[c])} "
                             "joints")
        out = np.zeros((len(q), self.n_joints + 1))
        out[:, self._joint_cols[c]] = q
        out[:, -1] = c
        return out.reshape(*lead, self.n_joints + 1)

    def frame_rows(self, frame: str | int, q_tree: np.ndarray) -> np.ndarray:
        """The tree rows (N, n_tree + 1) of whole-robot joint values ``q_tree`` (N, n_tree, in
        :attr:`tree_joints` order) observing ``frame``: what an observation of several frames at one
        configuration (a bar between the hands) stacks, one per frame."""
        c = frame if isinstance(frame, (int, np.integer)) else self.frame_index(frame)
        q_tree = np.asarray(q_tree, dtype=float)
        if q_tree.shape[-1] != self.n_joints:
            raise ValueError(f"{q_tree.shape[-1]} joint values for the tree's {self.n_joints} joints")
        return np.concatenate([q_tree, np.full((*q_tree.shape[:-1], 1), float(c))], axis=-1)

    def chain_rows(self, frame: str | int, q_tree: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows of tree rows ``q_tree`` (N, n_tree + 1) that observe ``frame``, and their chain joint
        values: ``(indices, q)`` with ``q`` (len(indices), n_chain) — the inverse of :meth:`tree_q`."""
        c = frame if isinstance(frame, (int, np.integer)) else self.frame_index(frame)
        q_tree = np.asarray(q_tree, dtype=float)
        rows = np.flatnonzero(np.rint(q_tree[:, -1]) == c)
        return rows, q_tree[np.ix_(rows, self._joint_cols[c])]

    def _at(self, q: np.ndarray) -> np.ndarray:
        """The rows with the joint zeros added (the rows themselves without zeros)."""
        q = np.asarray(q, dtype=float)
        if self.zeros is None:
            return q
        out = q.copy()
        out[:, :-1] += self.zeros
        return out

    def _groups(self, q: np.ndarray):
        q = np.asarray(q, dtype=float)
        c = q[:, -1]
        ci = np.rint(c).astype(int)
        if np.any(np.abs(c - ci) > 0) or np.any((ci < 0) | (ci >= len(self.chains))):
            raise ValueError(f"the last column of a tree's rows names a chain 0 … {len(self.chains) - 1}")
        for k in np.unique(ci):
            rows = np.flatnonzero(ci == k)
            yield int(k), rows, q[np.ix_(rows, self._joint_cols[k])]

    # -- kinematics --------------------------------------------------------------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """The frame each row names, (N, 4, 4), world frame."""
        q = self._at(q)
        out = np.zeros((len(q), 4, 4))
        for c, rows, qc in self._groups(q):
            out[rows] = self.chains[c].fk(qc)
        return out

    def jacobian_rows(self, q: np.ndarray, columns=None) -> tuple[np.ndarray, np.ndarray]:
        """Position and rotation rows (N, 3, m) of each row's frame by the global coordinates
        ``columns`` (indices into :attr:`error_names`; default all); zero where a chain does not hold one."""
        q = self._at(q)
        columns = np.arange(len(self._names)) if columns is None else np.asarray(columns, dtype=int)
        Jp = np.zeros((len(q), 3, len(columns)))
        Jr = np.zeros_like(Jp)
        ng = self._n_geometry
        for c, rows, qc in self._groups(q):
            local = {int(g): l for l, g in enumerate(self._index[c])}
            at = [(j, local[int(g)]) for j, g in enumerate(columns) if int(g) in local]
            if at:
                js, ls = (np.array(x, dtype=int) for x in zip(*at))
                p, r = self.chains[c].jacobian_rows(qc, ls)
                Jp[np.ix_(rows, np.arange(3), js)] = p
                Jr[np.ix_(rows, np.arange(3), js)] = r
            mine = {int(t): k for k, t in enumerate(self._joint_cols[c])}  # tree joint → chain joint
            zs = [(j, mine[int(g) - ng]) for j, g in enumerate(columns) if int(g) >= ng and int(g) - ng in mine]
            if zs:  # a zero's column: the joint's own column of the joint Jacobian
                js, ks = (np.array(x, dtype=int) for x in zip(*zs))
                Jq = self.chains[c].joint_jacobian(qc)[:, :, ks]
                Jp[np.ix_(rows, np.arange(3), js)] = Jq[:, :3]
                Jr[np.ix_(rows, np.arange(3), js)] = Jq[:, 3:]
        return Jp, Jr

    def retract(self, delta: np.ndarray) -> TreeModel:
        """Apply a step of the global coordinates: each chain takes its part."""
        delta = np.asarray(delta, dtype=float)
        if delta.shape != (len(self._names),):
            raise ValueError(f"expected {len(self._names)} error coordinates, got {delta.shape}")
        zeros = None if self.zeros is None else self.zeros + delta[self._n_geometry:]
        return TreeModel(tuple(m.retract(delta[idx]) for m, idx in zip(self.chains, self._index)),
                         self.frames, self.joints, zeros)

    def with_chains(self, chains: Sequence[KinematicModel]) -> TreeModel:
        """The same tree (and joint zeros) with other chain models (e.g. their rig frames registered)."""
        return TreeModel(tuple(chains), self.frames, self.joints, self.zeros)

    def with_zeros(self, zeros: np.ndarray | None) -> TreeModel:
        """The same chains with joint zeros ``zeros`` (:attr:`tree_joints` order; None: no zero coordinates)."""
        return TreeModel(self.chains, self.frames, self.joints, zeros)

    def folded(self) -> TreeModel:
        """The tree without zero coordinates whose chains stand where this one's do at every joint value:
        each zero put into the later joints' lines and ``M`` (``exp(S₁δ₁)…exp(S_kδ_k)`` moves them), exactly."""
        if self.zeros is None:
            return self
        chains = []
        for m, cols in zip(self.chains, self._joint_cols):
            P = np.eye(4)
            axis, point = np.array(m.axis, dtype=float), np.array(m.point, dtype=float)
            for k, (a, p, t) in enumerate(zip(m.axis, m.point, m.joint_types)):
                axis[k], point[k] = P[:3, :3] @ a, P[:3, :3] @ p + P[:3, 3]  # S'_k = Ad(P_{k-1}) S_k
                d = self.zeros[cols[k]]
                R = exp_so3(a * d) if t == "R" else np.eye(3)
                P = P @ make_T(R, p - R @ p if t == "R" else a * d)  # P_k = P_{k-1} exp(S_k d_k)
            chains.append(replace(m, axis=axis, point=point, M=P @ m.M))
        return TreeModel(tuple(chains), self.frames, self.joints)

    def complete_count(self, position_only: Sequence[bool] | None = None) -> int:
        """Parameters of a complete, minimal tree model: 4 per revolute and 2 per prismatic joint
        (each joint once) + 6 per measured frame, 3 fewer for a frame seen by position only."""
        pos = [False] * len(self.frames) if position_only is None else list(position_only)
        return 4 * self._types.count("R") + 2 * self._types.count("P") + 6 * len(self.frames) - 3 * sum(pos)

    def relative_count(self, sensor: str | int, target: str | int, position_only: bool = False) -> int:
        """Parameters a relative pose of ``target`` in ``sensor`` can identify (a camera on one link
        seeing a board on another): what moves both frames alike — the base and the joints the two
        chains share — drops out, leaving one serial chain from the sensor to the target: 4 per
        revolute and 2 per prismatic joint of the two chains not shared by both, + 6 (3 fewer with
        ``position_only``)."""
        a, b = (f if isinstance(f, (int, np.integer)) else self.frame_index(f) for f in (sensor, target))
        ja, jb = self.joints[a], self.joints[b]
        k = 0
        while k < min(len(ja), len(jb)) and ja[k] == jb[k]:
            k += 1
        types = [*self.chains[a].joint_types[k:], *self.chains[b].joint_types[k:]]
        return 4 * types.count("R") + 2 * types.count("P") + 6 - 3 * bool(position_only)
