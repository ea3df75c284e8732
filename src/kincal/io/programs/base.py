"""The dialect-independent core of program filtering.

A dialect parser turns the text of a robot program into :class:`ProgramTarget` objects: what
kind of target it is, where its numbers sit in the text (:class:`Span`, character offsets), the
pose or joints it stands for (robot base frame, mm / rad) and the frame context it is used in
(tool, work object). :func:`filter_program` hands the targets to a *compensator* and writes the
answers back into exactly those spans; every other character of the file is left as it was.

Units inside are mm and rad; each dialect converts at its edge (RAPID mm/deg/quaternion, KRL
mm/deg/ABC, URScript m/rad/rotation vector). See ``docs/programs.md``.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ...kinematics.transforms import inv_T, log_so3

__all__ = [
    "CARTESIAN", "JOINT", "Span", "ProgramTarget", "ParsedProgram", "CompensatorAnswer", "Compensator",
    "IdentityCompensator", "FilterResult", "filter_program", "format_number", "line_of", "pose_changed",
]

CARTESIAN = "cartesian"
JOINT = "joint"

# Below these a compensation is not a change worth writing: the target keeps its original text.
# They sit under the digits every dialect writes (0.001 mm, 1e-6 deg) so nothing real is lost.
POSITION_TOL_MM = 1e-4
ROTATION_TOL_RAD = 1e-7
JOINT_TOL = 1e-7  # rad / mm


@dataclass(frozen=True)
class Span:
    """One number in the source: ``text[start:end]`` as written.

    Offsets are into the decoded text (:func:`~kincal.io.programs.read_program`); for the ASCII and
    Latin-1 files controllers write they are byte offsets too.
    """

    start: int
    end: int
    text: str

    @property
    def value(self) -> float:
        return float(self.text)


@dataclass
class ProgramTarget:
    """A Cartesian or joint target found in a program.

    Attributes
    ----------
    kind : {"cartesian", "joint"}
    name : str or None
        The declared name (``p10``, ``XP1``, ``wp1``) or ``None`` for an inline target.
    line : int
        1-based line of the numbers in the file.
    spans : dict of str to Span
        The numbers, keyed by the dialect's field names (``x``, ``qw``, ``cf1``, ``j1``, ``S``...).
    base_T_tool : (4, 4) ndarray or None
        The commanded TCP pose in the robot base frame (mm) for Cartesian targets, with the work
        object / base frame applied.
    joints : (n,) ndarray or None
        Controller joint values (rad / mm) for joint targets.
    flange_T_tool : (4, 4) ndarray
        The TCP in the model's flange frame (mm): the program's tool, converted from the
        controller's flange convention.
    base_T_frame : (4, 4) ndarray
        The frame the numbers are written in (work object, $BASE, feature), in the robot base frame.
    resolve : callable or None
        For Cartesian targets with configuration data: maps candidate joint solutions (K, n) to the
        same solutions on the program's branch (turns adjusted, (K, n)), with NaN rows for
        solutions on another branch. ``None`` when the dialect has no configuration data.
    config : dict
        The configuration data as written: ``{"cf1", "cf4", "cf6", "cfx"}`` (RAPID), ``{"S", "T"}``
        (KRL, values None when absent); empty when the dialect has none.
    seed : (n,) or (K, n) ndarray or None
        Controller joints (rad / mm) to start the nominal solution from: the dialect's guesses on
        the configured branch, or, without configuration data, the joints to stay nearest to.
    uses : list of int
        Lines of the instructions that move to this target.
    status : str
        ``"pending"`` until filtered, then ``"ok"``, ``"unchanged"`` or the reason it was flagged.
    change : float
        After filtering: how far the written target moved, mm (Cartesian: TCP position) or the
        largest joint change, rad / mm (joint targets).
    frame_source : (ProgramTarget, callable) or None
        When this target's frame is the literal of another target (URScript
        ``pose_trans(A, ...)`` with ``A`` a move target too): that target and the function mapping
        its numbers' texts (span key → text) to ``base_T_frame``. The controller builds this
        target on the frame as *written*, so :func:`filter_program` writes this target relative to
        the filtered frame.
    """

    kind: str
    name: str | None
    line: int
    spans: dict[str, Span]
    base_T_tool: np.ndarray | None = None
    joints: np.ndarray | None = None
    flange_T_tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    base_T_frame: np.ndarray = field(default_factory=lambda: np.eye(4))
    resolve: Callable[[np.ndarray], np.ndarray] | None = None
    config: dict = field(default_factory=dict)
    seed: np.ndarray | None = None
    uses: list[int] = field(default_factory=list)
    status: str = "pending"
    change: float = 0.0
    extra: dict = field(default_factory=dict)
    frame_source: tuple[ProgramTarget, Callable[[dict[str, str]], np.ndarray]] | None = None

    @property
    def label(self) -> str:
        return f"{self.name or 'inline'} (line {self.line})"


@dataclass
class ParsedProgram:
    """What a dialect parser found: the targets to filter, targets it had to flag, and warnings."""

    dialect: str
    targets: list[ProgramTarget]
    flagged: list[ProgramTarget] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    writer: Callable | None = None  # (target, base_T_tool or None, q or None) -> {span key: text}
    sequential: bool = False  # seeds depend on the previous target's answer (URScript)


@dataclass(frozen=True)
class CompensatorAnswer:
    """A compensator's answer for N targets.

    Attributes
    ----------
    base_T_tool : (N, 4, 4) ndarray
        The pose to write (mm, robot base frame): the nominal FK of the compensated joints.
    q : (N, n) ndarray or None
        The compensated controller joints (rad / mm); ``None`` when the compensator does not move
        any joint (then configuration data stays as written).
    status : (N,) array of str
        ``"ok"`` or why a target could not be compensated.
    """

    base_T_tool: np.ndarray
    q: np.ndarray | None
    status: np.ndarray


class Compensator(Protocol):
    """What :func:`filter_program` needs from a compensation back end."""

    def cartesian(self, base_T_tool: np.ndarray, flange_T_tool: np.ndarray,
                  resolve: Sequence[Callable | None], seed: Sequence[np.ndarray | None]) -> CompensatorAnswer:
        """Compensate N TCP poses (N, 4, 4) for tools ``flange_T_tool`` (N, 4, 4)."""

    def joints(self, q: np.ndarray, flange_T_tool: np.ndarray) -> CompensatorAnswer:
        """Compensate N joint targets (N, n) for tools ``flange_T_tool`` (N, 4, 4)."""


class IdentityCompensator:
    """A compensator that changes nothing (filtering with it must return the file unchanged)."""

    def cartesian(self, base_T_tool, flange_T_tool, resolve, seed) -> CompensatorAnswer:
        T = np.asarray(base_T_tool, float)
        return CompensatorAnswer(T.copy(), None, np.array(["ok"] * len(T), dtype=object))

    def joints(self, q, flange_T_tool) -> CompensatorAnswer:
        q = np.asarray(q, float)
        return CompensatorAnswer(np.full((len(q), 4, 4), np.nan), q.copy(), np.array(["ok"] * len(q), dtype=object))


@dataclass
class FilterResult:
    """The filtered text and what happened to every target."""

    text: str
    dialect: str
    targets: list[ProgramTarget]
    flagged: list[ProgramTarget]
    warnings: list[str]

    def largest_change(self, kind: str) -> ProgramTarget | None:
        """The target of ``kind`` the filter moved most (see :attr:`ProgramTarget.change`)."""
        done = [t for t in self.targets if t.kind == kind]
        return max(done, key=lambda t: t.change) if done else None

    def count(self, kind: str, status: str | None = None) -> int:
        return sum(t.kind == kind and (status is None or t.status == status) for t in self.targets + self.flagged)

    @property
    def ok(self) -> bool:
        return not self.flagged


def pose_changed(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two poses differ by more than what is worth writing (see ``POSITION_TOL_MM``)."""
    d = inv_T(a) @ b
    return bool(np.linalg.norm(d[:3, 3]) > POSITION_TOL_MM or np.linalg.norm(log_so3(d[:3, :3])) > ROTATION_TOL_RAD)


_DECIMALS = re.compile(r"^[+-]?\d*\.?(\d*)$")


def format_number(value: float, original: str, min_decimals: int) -> str:
    """``value`` in the style of ``original``: as many decimals as it had, at least ``min_decimals``.

    The original text is kept when it already says ``value`` at that precision, so numbers the
    compensation did not change stay byte for byte.
    """
    m = _DECIMALS.match(original.strip())
    decimals = max(len(m.group(1)) if m else 0, min_decimals)
    text = f"{value:.{decimals}f}"
    if float(text) == 0.0:
        text = text.lstrip("-")
    try:
        if float(text) == float(f"{float(original):.{decimals}f}"):
            return original
    except ValueError:
        pass
    return text


def line_of(text: str, offset: int) -> int:
    """1-based line of a character offset."""
    return text.count("\n", 0, offset) + 1


def _apply(text: str, replacements: list[tuple[Span, str]]) -> str:
    out, pos = [], 0
    for span, new in sorted(replacements, key=lambda r: r[0].start):
        if span.start < pos:
            raise ValueError(f"overlapping spans at offset {span.start}")
        out.append(text[pos:span.start])
        out.append(new)
        pos = span.end
    out.append(text[pos:])
    return "".join(out)


def filter_program(text: str, parsed: ParsedProgram, compensator: Compensator) -> FilterResult:
    """Compensate every target of ``parsed`` (found in ``text``) and write the answers back.

    The targets' ``status`` (and, for targets solved in program order, ``seed``) are set in place;
    parse again to filter the same text twice.

    Targets the compensator cannot handle (status other than ``"ok"``) are left as written and
    listed in :attr:`FilterResult.flagged`; targets whose compensation is below what the dialect
    writes keep their original text (status ``"unchanged"``).
    """
    targets = parsed.targets
    for t in targets:
        if t.status != "pending":
            raise ValueError(f"target {t.label} was already filtered")
    answers: dict[int, tuple[np.ndarray | None, np.ndarray | None, str]] = {}

    def run_cartesian(idx: list[int]):
        if not idx:
            return
        ans = compensator.cartesian(np.stack([targets[i].base_T_tool for i in idx]),
                                    np.stack([targets[i].flange_T_tool for i in idx]),
                                    [targets[i].resolve for i in idx], [targets[i].seed for i in idx])
        for k, i in enumerate(idx):
            answers[i] = (ans.base_T_tool[k], None if ans.q is None else ans.q[k], str(ans.status[k]))

    def run_joints(idx: list[int]):
        if not idx:
            return
        ans = compensator.joints(np.stack([targets[i].joints for i in idx]),
                                 np.stack([targets[i].flange_T_tool for i in idx]))
        for k, i in enumerate(idx):
            answers[i] = (None, None if ans.q is None else ans.q[k], str(ans.status[k]))

    # Targets with configuration data and joint targets stand alone: one batch each.
    alone = [i for i, t in enumerate(targets) if t.kind == JOINT or t.resolve is not None or not parsed.sequential]
    run_cartesian([i for i in alone if targets[i].kind == CARTESIAN])
    run_joints([i for i in alone if targets[i].kind == JOINT])
    if parsed.sequential:
        # A Cartesian target without configuration data is solved nearest the joints of the target
        # before it (program order); the first by the dialect's default seed.
        previous = None
        for i, t in enumerate(targets):
            if i not in answers:
                if previous is not None:
                    t.seed = previous
                run_cartesian([i])
            q_prog = answers[i][1] if answers[i][1] is not None else t.joints
            if answers[i][2] == "ok" and q_prog is not None:
                previous = q_prog

    replacements: list[tuple[Span, str]] = []
    kept, flagged = [], list(parsed.flagged)
    written: dict[int, dict[str, str]] = {}  # id(target) -> the texts of its numbers after filtering
    for i in _frames_first(targets, flagged):
        t = targets[i]
        pose, q, status = answers[i]
        if status != "ok":
            t.status = status
            flagged.append(t)
            continue
        frame_moved = False
        if t.frame_source is not None:
            # Built at run time on another target's literal: on the frame as written now.
            src, frame_of = t.frame_source
            texts = written.get(id(src))
            if texts is not None and any(texts[k] != src.spans[k].text for k in texts):
                t.base_T_frame = frame_of(texts)
                frame_moved = True
        if t.kind == CARTESIAN:
            changed = frame_moved or pose_changed(t.base_T_tool, pose) or (
                q is not None and t.joints is not None and np.max(np.abs(q - t.joints)) > JOINT_TOL)
            t.change = float(np.linalg.norm(pose[:3, 3] - t.base_T_tool[:3, 3]))
        else:
            changed = bool(np.max(np.abs(q - t.joints)) > JOINT_TOL)
            t.change = float(np.max(np.abs(q - t.joints)))
        t.status = "ok" if changed else "unchanged"
        kept.append(t)
        texts = {k: sp.text for k, sp in t.spans.items()}
        if changed:
            for key, new in parsed.writer(t, pose, q).items():
                texts[key] = new
                if new != t.spans[key].text:
                    replacements.append((t.spans[key], new))
        written[id(t)] = texts
    position = {id(t): i for i, t in enumerate(targets)}
    kept.sort(key=lambda t: position[id(t)])  # program order
    return FilterResult(_apply(text, replacements), parsed.dialect, kept, flagged, parsed.warnings)


def _frames_first(targets: list[ProgramTarget], flagged: list[ProgramTarget]) -> list[int]:
    """Indices of ``targets`` with every target after the one its frame is built on.

    A target whose frames depend on each other in a cycle cannot be written consistently: it is
    moved to ``flagged`` (status set) and left out.
    """
    index = {id(t): i for i, t in enumerate(targets)}
    order, state = [], {}  # state: 1 visiting, 2 done

    def visit(i: int) -> bool:
        if state.get(i) == 2:
            return True
        if state.get(i) == 1:
            return False
        state[i] = 1
        src = targets[i].frame_source
        ok = src is None or id(src[0]) not in index or visit(index[id(src[0])])
        state[i] = 2
        if ok:
            order.append(i)
        else:
            targets[i].status = "its frame is built on a target that is built on it (a cycle); not compensated"
            flagged.append(targets[i])
        return ok

    for i in range(len(targets)):
        visit(i)
    return order
