"""KUKA KRL programs (.src with its .dat): E6POS / POS / FRAME and E6AXIS / AXIS targets.

Conventions (KUKA System Software 8 Operating and Programming Instructions: *E6POS*, *Status and
Turn*, *$TOOL / $BASE*; see ``docs/programs.md``):

* ``{X, Y, Z, A, B, C, S, T, E1..E6}``: mm in the active $BASE; the TCP is $TOOL in $FLANGE;
  ``R = Rz(A) · Ry(B) · Rx(C)`` with A, B, C in degrees.
* S: bit 0 = wrist point behind axis 1 (x < 0 in the A1 frame, "overhead area"), bit 1 = A3 ≥ φ
  (elbow angle ≥ 0, see :mod:`.arm`), bit 2 = A5 in [-180°, 0) or ≥ 180°.
* T: bit i-1 set when axis i is negative.
* ``{A1..A6, E1..E6}``: axis angles in degrees.

The frames in force at each move are followed through the .src in text order: ``$TOOL =``,
``$BASE =``, ``BAS(#TOOL, n)``, ``BAS(#BASE, n)`` and the inline forms' ``FDAT_ACT = FPn`` (its
``TOOL_NO`` / ``BASE_NO``), with TOOL_DATA[n] / BASE_DATA[n] known only when the program assigns
them. A subroutine (``DEF``) starts with unknown frames; a frame set inside a block (IF, FOR, ...)
is unknown after the block.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ...errors import KincalInputError
from ...kinematics.transforms import make_T, matrix_to_rpy, rpy_to_matrix
from ...robots import Robot
from . import arm
from .base import CARTESIAN, JOINT, ParsedProgram, ProgramTarget, Span, format_number, line_of
from .registry import Dialect
from .syntax import NUMBER, mask, matching, split_top

if TYPE_CHECKING:
    from .cell import CellData

__all__ = ["DIALECT", "parse_krl", "status_turn", "abc_to_matrix", "matrix_to_abc"]

_MM, _DEG = 3, 6
_ZERO_TOL = 1e-6  # rad: a joint this close to 0 matches either turn bit
_CART_TYPES = {"e6pos", "pos", "frame"}
_JOINT_TYPES = {"e6axis", "axis"}
_MOVE_RE = re.compile(r"^\s*(PTP|LIN|CIRC|SPTP|SLIN|SCIRC)(_REL)?\s+(.*)$", re.IGNORECASE)
_DECL_RE = re.compile(r"^\s*(?:DECL\s+)?(?:GLOBAL\s+)?(E6POS|POS|FRAME|E6AXIS|AXIS|FDAT)\s+(\w+)\s*=\s*\{",
                      re.IGNORECASE)
_ASSIGN_RE = re.compile(r"^\s*(\$TOOL|\$BASE|TOOL_DATA\s*\[\s*\d+\s*\]|BASE_DATA\s*\[\s*\d+\s*\]|\w+)\s*=\s*(.*)$",
                        re.IGNORECASE)
_BAS_RE = re.compile(r"^\s*BAS\s*\(\s*#(TOOL|BASE)\s*,\s*(\d+)\s*\)", re.IGNORECASE)
_OPEN = re.compile(r"^\s*(IF|FOR|WHILE|LOOP|REPEAT|SWITCH)\b", re.IGNORECASE)
_CLOSE = re.compile(r"^\s*(ENDIF|ENDFOR|ENDWHILE|ENDLOOP|UNTIL|ENDSWITCH)\b", re.IGNORECASE)
_DEF = re.compile(r"^\s*(GLOBAL\s+)?(DEF|DEFFCT)\b", re.IGNORECASE)
_MEMBER_RE = re.compile(r"^\s*(\w+)\s*\.\s*\w+\s*=(?!=)")


def abc_to_matrix(abc_deg) -> np.ndarray:
    """Rotation of KUKA angles ``(A, B, C)`` in degrees: ``Rz(A) Ry(B) Rx(C)``."""
    a, b, c = np.deg2rad(np.asarray(abc_deg, float))
    return rpy_to_matrix(np.array([c, b, a]))


def matrix_to_abc(R: np.ndarray, near_deg=None) -> np.ndarray:
    """KUKA ``(A, B, C)`` degrees of rotation ``R``; of the two equivalent triples, the one nearest ``near_deg``."""
    roll, pitch, yaw = np.rad2deg(matrix_to_rpy(R))
    first = np.array([yaw, pitch, roll])
    if near_deg is None:
        return first
    wrap = lambda v: (v + 180.0) % 360.0 - 180.0  # noqa: E731
    second = wrap(np.array([yaw + 180.0, 180.0 - pitch, roll + 180.0]))
    near = np.asarray(near_deg, float)
    return min((first, second), key=lambda c: np.abs(wrap(c - near)).sum())


def status_turn(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """KUKA status S and turn T (N,) ints of controller joints ``q`` (N, 6), rad."""
    q = np.atleast_2d(q)
    a5 = np.rad2deg(q[:, 4])
    s = ((arm.shoulder_x(robot, q) < 0).astype(int) + 2 * (arm.elbow_angle(robot, q) >= 0)
         + 4 * (((a5 >= -180) & (a5 < 0)) | (a5 >= 180)))
    t = ((q < 0) * (1 << np.arange(q.shape[1]))).sum(axis=1)
    return s.astype(int), t.astype(int)


def status_seed(robot: Robot, s: int | None, t: int | None) -> np.ndarray:
    """Controller joints (K, 6), rad, on the branch S / T name: signs from T, elbow side and A5 from S,
    and a few A2 tilts and elbow bends."""
    sign = np.array([-1.0 if t is not None and t >> j & 1 else 1.0 for j in range(6)])
    q = sign * np.deg2rad(45.0)
    out = []
    stretched = arm.stretched_joint3(robot)
    for bend in (np.pi / 2, np.pi / 6):
        for tilt in (0.0, np.pi / 3):
            v = q.copy()
            v[1] = sign[1] * (np.pi / 4 + tilt)
            if s is not None:
                v[2] = stretched + (bend if s & 2 else -bend)
                v[4] = -np.pi / 4 if s & 4 else np.pi / 4
            out.append(v)
    return np.array(out)


def _resolver(robot: Robot, s: int | None, t: int | None):
    limits = robot.limits

    def resolve(Q):
        Q = np.array(np.atleast_2d(Q), float)
        if t is not None:
            for j in range(Q.shape[1]):
                neg = bool(t >> j & 1)
                # A joint taught at exactly 0 may come back from the solver at ±1e-12: either sign fits.
                wrong = ((Q[:, j] < 0) != neg) & (np.abs(Q[:, j]) > _ZERO_TOL)
                Q[wrong, j] += np.where(neg, -2 * np.pi, 2 * np.pi)
                out = (Q[:, j] < limits[j, 0] - 1e-9) | (Q[:, j] > limits[j, 1] + 1e-9)
                out |= ((Q[:, j] < 0) != neg) & (np.abs(Q[:, j]) > _ZERO_TOL)
                Q[out] = np.nan
        ok = ~np.isnan(Q).any(axis=1)
        if s is not None and ok.any():
            s_q, _ = status_turn(robot, Q[ok])
            differ = (s_q ^ s) & 7
            differ[np.abs(Q[ok, 4]) < _ZERO_TOL] &= 3  # A5 at 0 (e.g. HOME) fits either wrist bit
            Q[np.flatnonzero(ok)[differ != 0]] = np.nan
        return Q
    return resolve


_BIN = re.compile(r"'B([01]+)'", re.IGNORECASE)


def _int_literal(text: str) -> int:
    m = _BIN.fullmatch(text.strip())
    return int(m.group(1), 2) if m else int(float(text))


def _format_int(value: int, original: str) -> str:
    m = re.fullmatch(r"'B([01]+)'", original.strip(), re.IGNORECASE)
    if m:
        return f"'B{value:0{len(m.group(1))}b}'"
    return original if _int_literal(original) == value else str(value)


@dataclass
class _Agg:
    """A KRL aggregate ``{[TYPE:] KEY value, ...}``: values by upper-case key, with their spans."""

    fields: dict[str, Span]
    start: int
    end: int


def _aggregate(text: str, masked: str, i: int) -> _Agg | None:
    end = matching(masked, i, "{", "}")
    if end < 0:
        return None
    inner_start = i + 1
    colon = re.match(r"\s*\w+\s*:", masked[inner_start:end - 1])
    if colon:
        inner_start += colon.end()
    fields = {}
    for a, b in split_top(masked, inner_start, end - 1):
        m = re.match(r"([A-Za-z_$][\w\[\]]*)\s+", masked[a:b])
        if not m:
            continue
        vs = a + m.end()
        fields[m.group(1).upper()] = Span(vs, b, text[vs:b])
    return _Agg(fields, i, end)


@dataclass
class _Value:
    type: str
    name: str
    file: str
    agg: _Agg
    text: str
    uses: list = field(default_factory=list)


@dataclass
class _State:
    tool: np.ndarray | None = None  # $FLANGE_T_TCP
    base: np.ndarray | None = None  # base_T_$BASE (robot base = $ROBROOT = $WORLD assumed)
    tool_key: str = "?"
    base_key: str = "?"
    why_tool: str = "$TOOL is not set in this program before the move"
    why_base: str = "$BASE is not set in this program before the move"
    ext_tcp: bool = False


def _frame_of(agg: _Agg) -> np.ndarray:
    f = agg.fields
    if not all(k in f for k in "XYZABC"):
        raise ValueError("frame needs all of X, Y, Z, A, B, C")
    return make_T(abc_to_matrix([f[k].value for k in "ABC"]), np.array([f[k].value for k in "XYZ"]))


def parse_krl(text: str, robot: Robot, file: str = "<program>", companion: tuple[str, str] | None = None,
              default_tool: np.ndarray | None = None, cell: CellData | None = None) -> ParsedProgram:
    """Find the targets of a KRL .src or .dat (``companion``: the other file of the module, as
    ``(text, file)``, read for declarations and frame context only).

    ``cell`` holds the controller's TOOL_DATA[n] / BASE_DATA[n] (``--tools`` / ``--frames``:
    ``$config.dat``), by number: the values of ``BAS(#TOOL, n)``, ``$TOOL = TOOL_DATA[n]``, a
    ``FDAT``'s ``TOOL_NO`` and the like, unless the program assigns them itself.

    ``default_tool`` (4, 4, mm, in $FLANGE) is the $TOOL where the program does not give its
    values; without it such a Cartesian move is refused.

    Raises
    ------
    KincalInputError
        A Cartesian move runs with a $TOOL / $BASE whose values are not in the program, with an
        external TCP, or a target is malformed (file and line named).
    """
    try:
        flange_T_kflange = arm.controller_flange(robot)
    except ValueError as exc:
        raise KincalInputError(f"robot {robot.name}: {exc}, so KUKA $FLANGE cannot be placed",
                               hint="check the robot file's flange frame") from None
    files = [(text, file)] + ([companion] if companion else [])
    values: dict[str, list[_Value]] = {}
    masks = {}
    for t, f in files:
        mk = mask(t, ";")
        masks[f] = mk
        pos = 0
        for ln in mk.splitlines(keepends=True):
            m = _DECL_RE.match(ln)
            if m:
                agg = _aggregate(t, mk, pos + m.end() - 1)
                if agg is None:
                    raise KincalInputError("unbalanced braces", file=f, row=line_of(t, pos))
                values.setdefault(m.group(2).lower(), []).append(_Value(m.group(1).lower(), m.group(2), f, agg, t))
            pos += len(ln)

    src = [(t, f) for t, f in files if f.lower().endswith(".src")]
    warnings: list[str] = []
    flagged: list[ProgramTarget] = []
    data: dict[str, np.ndarray | None] = {}  # TOOL_DATA[n] / BASE_DATA[n] assigned in the program
    if cell is not None:  # ... or kept in the controller's $config.dat (--tools / --frames)
        data.update({f"TOOL_DATA[{k}]": e.T for k, e in cell.tools.items() if k.isdigit()})
        data.update({f"BASE_DATA[{k}]": e.T for k, e in cell.frames.items() if k.isdigit()})

    def controller(key: str) -> str:
        """Why TOOL_DATA[n] / BASE_DATA[n] has no values."""
        kind = "tools" if key.startswith("TOOL") else "frames"
        if cell is not None and (cell.tools_file if kind == "tools" else cell.frames_file) is not None:
            return f"{key} is not assigned in this program and is {cell.missing(kind, key)}"
        return f"{key} is defined in the controller ($config.dat), not in this program"
    inline: list[tuple[str, _Agg, str, int, _State]] = []  # (type, aggregate, file, line, state)
    modified: dict[str, str] = {}  # name -> where the code changes a component (XP1.X = ...)
    as_frame: dict[str, str] = {}  # FRAME variable -> where it is made a $TOOL / $BASE (or TOOL_DATA / BASE_DATA)

    for t, f in src:
        mk = masks[f]
        state, depth = _State(), 0
        dirty: dict[str, tuple[int, int]] = {}  # frame -> (block depth, line) of a change inside a block
        pos = 0
        for ln in mk.splitlines(keepends=True):
            line = line_of(t, pos)
            off = pos
            pos += len(ln)
            if _DEF.match(ln):
                state, depth, dirty = _State(), 0, {}
                continue
            if _OPEN.match(ln):
                depth += 1
            if _CLOSE.match(ln):
                depth -= 1
                for which, (d, at) in list(dirty.items()):
                    if depth < d:
                        # The block may not have run: after it the frame is not known.
                        _set(state, which, None, "?", f"${which} is changed inside a block at line {at}")
                        del dirty[which]
            bas = _BAS_RE.match(ln)
            am = _ASSIGN_RE.match(ln)
            m_move = _MOVE_RE.match(ln)
            member = _MEMBER_RE.match(ln)
            if member and member.group(1).lower() in values:
                modified.setdefault(member.group(1).lower(), f"{f} line {line}")
            if depth > 0:
                lhs0 = am.group(1).upper() if am and not m_move else ""
                changed = ({bas.group(1).upper()} if bas else {"TOOL", "BASE"} if lhs0 == "FDAT_ACT"
                           else {lhs0[1:]} if lhs0 in ("$TOOL", "$BASE") else set())
                for which in changed:
                    dirty.setdefault(which, (depth, line))
            if bas:
                which, n = bas.group(1).upper(), int(bas.group(2))
                key = f"{which}_DATA[{n}]"
                val = np.eye(4) if n == 0 else data.get(key)
                _set(state, which, val, key, controller(key))
                continue
            if am and not m_move:
                lhs = re.sub(r"\s+", "", am.group(1)).upper()
                rhs_start = off + am.start(2)
                rhs = am.group(2).strip()
                frame_lhs = lhs in ("$TOOL", "$BASE") or lhs.startswith(("TOOL_DATA[", "BASE_DATA["))
                if frame_lhs and rhs.lower() in values:
                    as_frame.setdefault(rhs.lower(), f"the {lhs} of {f} line {line}")
                if lhs in ("$TOOL", "$BASE"):
                    val, why = _eval_frame(t, mk, rhs, rhs_start, data, values)
                    ref = re.sub(r"\s+", "", rhs).upper()
                    if val is None and ref.startswith(("TOOL_DATA[", "BASE_DATA[")) and ref not in data:
                        why = controller(ref)
                    _set(state, lhs[1:], val, rhs, why)
                elif lhs.startswith(("TOOL_DATA[", "BASE_DATA[")):
                    val, _ = _eval_frame(t, mk, rhs, rhs_start, data, values)
                    data[lhs] = val
                elif lhs == "FDAT_ACT":
                    fd = values.get(rhs.lower())
                    if not fd:
                        why = f"FDAT_ACT = {rhs}: {rhs} is not in this program"
                        _set(state, "TOOL", None, rhs, why)
                        _set(state, "BASE", None, rhs, why)
                    else:
                        fl = fd[0].agg.fields
                        # A number kincal cannot read (-1) leaves the frame unknown, never the previous one.
                        tn, bn = ((int(fl[k].text) if fl[k].text.strip().isdigit() else -1) if k in fl else None
                                  for k in ("TOOL_NO", "BASE_NO"))
                        if "IPO_FRAME" in fl and fl["IPO_FRAME"].text.strip().upper() == "#TCP":
                            state.ext_tcp = True
                        for which, n in (("TOOL", tn), ("BASE", bn)):
                            if n is not None:
                                key = f"{which}_DATA[{n}]"
                                _set(state, which, np.eye(4) if n == 0 else data.get(key), key,
                                     f"{controller(key)} (from {fd[0].name})")
                elif lhs == "$IPO_MODE":
                    state.ext_tcp = rhs.upper().startswith("#TCP")
                elif rhs.startswith("{") and re.fullmatch(r"\w+", lhs):
                    # A position assigned in the code (``XP5 = {X ..., S ..., T ...}``) is a target too.
                    agg = _aggregate(t, mk, mk.index("{", rhs_start))
                    if agg is not None and ({"X", "A1"} & set(agg.fields)):
                        vtype = "e6axis" if "A1" in agg.fields else "e6pos"
                        values.setdefault(lhs.lower(), []).append(_Value(vtype, am.group(1).strip(), f, agg, t))
                elif lhs.lower() in values and values[lhs.lower()][0].type != "fdat":
                    # XP2 = XP1 : {X 0, ...} (geometric operator), XP2 = XP1, a function: not the literal.
                    modified.setdefault(lhs.lower(), f"{f} line {line}")
                continue
            if not m_move:
                continue
            verb, rel = m_move.group(1).upper(), m_move.group(2)
            if rel:
                warnings.append(f"{f} line {line}: {verb}{rel} moves by an offset from wherever the robot is; "
                                "not compensated")
                continue
            rest_start = off + m_move.start(3)
            args = split_top(mk, rest_start, off + len(ln.rstrip("\r\n")))
            # CIRC aux, target [, CA angle]; the rest of a line may carry C_PTP / C_DIS / WITH ...
            n_targets = 2 if verb in ("CIRC", "SCIRC") else 1
            for a, b in args[:n_targets]:
                arg = re.split(r"\s+(?:C_\w+|WITH)\b", mk[a:b], maxsplit=1, flags=re.IGNORECASE)[0].strip()
                if arg.startswith("{"):
                    agg = _aggregate(t, mk, a)
                    if agg is None:
                        raise KincalInputError("unbalanced braces", file=f, row=line)
                    kind = "e6axis" if "A1" in agg.fields else "e6pos"
                    inline.append((kind, agg, f, line, _copy(state)))
                elif re.fullmatch(r"\w+", arg):
                    if arg.lower() in values:
                        values[arg.lower()][0].uses.append((f, line, _copy(state)))
                    elif f == file:
                        flagged.append(ProgramTarget(CARTESIAN, arg, line, {},
                                                     status=f"{arg} has no value in this program"))
                elif f == file:
                    flagged.append(ProgramTarget(CARTESIAN, arg, line, {},
                                                 status=f"the target expression {arg!r} cannot be evaluated"))
                else:  # flagged when that file is filtered; its positions here may be built on
                    warnings.append(f"{f} line {line}: the target expression {arg!r} cannot be evaluated; not "
                                    "compensated (a geometric operator on a target rewritten here adds its "
                                    "correction to the offset)")

    targets: list[ProgramTarget] = []

    def make(kind: str, agg: _Agg, vfile: str, vtext: str, name, uses):
        """A ProgramTarget, or None when flagged; ``uses`` = [(file, line, state)]."""
        line = line_of(vtext, agg.start)
        f = agg.fields
        for key, sp in f.items():
            ok = (bool(NUMBER.match(sp.text.strip())) or (key in ("S", "T") and bool(_BIN.fullmatch(sp.text.strip()))))
            if key in "XYZABCST" + "".join(f"A{k}" for k in range(1, 7)) and len(key) <= 2 and not ok:
                raise KincalInputError(f"{key} of {name or 'the target'} is {sp.text.strip()!r}, not a number",
                                       file=vfile, row=line_of(vtext, sp.start), column=key,
                                       hint="write a number (S and T may be 'B...' binary)")
        if kind in _JOINT_TYPES:
            keys = [f"A{k}" for k in range(1, 7)]
            if not all(k in f for k in keys):
                flagged.append(ProgramTarget(JOINT, name, line, {}, status="not all of A1..A6 given"))
                return None
            if len({u[2].tool_key for u in uses}) > 1:
                flagged.append(ProgramTarget(JOINT, name, line, {}, status="used with different $TOOL ("
                                             + _where(uses, file) + ")"))
                return None
            state = uses[0][2]
            fallback = np.eye(4) if default_tool is None else default_tool
            tool = state.tool if state.tool is not None else fallback
            if state.tool is None and default_tool is None:
                warnings.append(f"{vfile} line {line}: {name or 'axis target'}: {state.why_tool}; the joint "
                                "target is compensated at the flange")
            spans = {k: f[k] for k in keys}
            return ProgramTarget(JOINT, name, line, spans, joints=np.deg2rad([f[k].value for k in keys]),
                                 flange_T_tool=flange_T_kflange @ tool, uses=[u[1] for u in uses])
        if not all(k in f for k in "XYZABC"):
            flagged.append(ProgramTarget(CARTESIAN, name, line, {},
                                         status="partial target (missing X..C come from the current position)"))
            return None
        contexts = {(u[2].tool_key, u[2].base_key) for u in uses}
        if len(contexts) > 1:
            flagged.append(ProgramTarget(CARTESIAN, name, line, {}, status="used with different $TOOL / $BASE "
                                         "(" + _where(uses, file) + ")"))
            return None
        ufile, uline, state = uses[0]
        if state.tool is None and default_tool is not None:
            warnings.append(f"{state.why_tool}: the --tool TCP is used for {name or 'the inline target'} "
                            f"({ufile} line {uline})")
            state.tool = default_tool
        for ok, why in ((state.tool is not None, state.why_tool), (state.base is not None, state.why_base),
                        (not state.ext_tcp, "external TCP (IPO_FRAME #TCP / $IPO_MODE #TCP) is in force")):
            if not ok:
                raise KincalInputError(f"cannot compensate {name or 'the target'}: {why}", file=ufile, row=uline,
                                       hint="assign $TOOL and $BASE with their values in the program, or give "
                                            "$config.dat with --tools / --frames")
        spans = {k: f[k] for k in "XYZABC"}
        s = t_ = None
        if "S" in f:
            s, spans["S"] = _int_literal(f["S"].text), f["S"]
        if "T" in f:
            t_, spans["T"] = _int_literal(f["T"].text), f["T"]
        frame_T_tcp = make_T(abc_to_matrix([f[k].value for k in "ABC"]), np.array([f[k].value for k in "XYZ"]))
        has_conf = s is not None or t_ is not None
        return ProgramTarget(CARTESIAN, name, line, spans, base_T_tool=state.base @ frame_T_tcp,
                             flange_T_tool=flange_T_kflange @ state.tool, base_T_frame=state.base,
                             resolve=_resolver(robot, s, t_) if has_conf else None,
                             seed=status_seed(robot, s, t_) if has_conf else None,
                             uses=[u[1] for u in uses], config={"S": s, "T": t_},
                             extra={"abc": [f[k].value for k in "ABC"]})

    for kind, agg, f, line, state in inline:
        if f == file:
            tg = make(kind, agg, f, text, None, [(f, line, state)])
            if tg is not None:
                targets.append(tg)
    elsewhere = [vals[0] for vals in values.values() if vals[0].file != file and vals[0].uses
                 and vals[0].type != "fdat"]
    if elsewhere:
        warnings.append(f"{', '.join(v.name for v in elsewhere)} {'is' if len(elsewhere) == 1 else 'are'} "
                        f"declared in {elsewhere[0].file}: filter that file too")
    for vals in values.values():
        v = vals[0]
        if v.type == "fdat" or v.file != file:
            continue
        if v.name.lower() in modified:
            flagged.append(ProgramTarget(CARTESIAN if v.type in _CART_TYPES else JOINT, v.name,
                                         line_of(text, v.agg.start), {},
                                         status=f"changed by the code at {modified[v.name.lower()]}"))
            continue
        if len(vals) > 1:
            flagged.append(ProgramTarget(CARTESIAN, v.name, line_of(text, v.agg.start), {},
                                         status="declared more than once"))
            continue
        if v.uses and v.name.lower() in as_frame:
            # Rewriting it would move every target taught in that frame with it.
            flagged.append(ProgramTarget(CARTESIAN, v.name, line_of(text, v.agg.start), {},
                                         status=f"also {as_frame[v.name.lower()]}; one value cannot be both a "
                                         "target and the frame of others"))
            continue
        if not v.uses:
            if src or v.type in _CART_TYPES:
                flagged.append(ProgramTarget(CARTESIAN if v.type in _CART_TYPES else JOINT, v.name,
                                             line_of(text, v.agg.start), {},
                                             status="not used by a move in this program, so its $TOOL / $BASE "
                                             "are unknown" if src else "no .src next to this .dat"))
            continue
        tg = make(v.type, v.agg, v.file, v.text, v.name, v.uses)
        if tg is not None:
            targets.append(tg)

    def writer(tg: ProgramTarget, base_T_tool, q):
        out = {}
        if tg.kind == JOINT:
            for k in range(6):
                key = f"A{k + 1}"
                out[key] = format_number(np.rad2deg(q[k]), tg.spans[key].text, _DEG)
            return out
        frame_T_tcp = np.linalg.inv(tg.base_T_frame) @ base_T_tool
        for key, v in zip("XYZ", frame_T_tcp[:3, 3]):
            out[key] = format_number(v, tg.spans[key].text, _MM)
        for key, v in zip("ABC", matrix_to_abc(frame_T_tcp[:3, :3], tg.extra["abc"])):
            out[key] = format_number(v, tg.spans[key].text, _DEG)
        if q is not None:
            s, t_ = status_turn(robot, q)
            if "S" in tg.spans:
                old = _int_literal(tg.spans["S"].text)
                out["S"] = _format_int((old & ~7) | int(s[0]), tg.spans["S"].text)
            if "T" in tg.spans:
                out["T"] = _format_int(int(t_[0]), tg.spans["T"].text)
        return out

    targets.sort(key=lambda tg: (tg.uses[0] if tg.uses else tg.line))
    return ParsedProgram("krl", targets, flagged, list(dict.fromkeys(warnings)), writer, sequential=True)


def _where(uses, file: str) -> str:
    """``lines 3, 7`` or ``prog.src line 3, ...`` for the uses of a target declared in ``file``."""
    if all(u[0] == file for u in uses):
        return "lines " + ", ".join(str(u[1]) for u in uses)
    return ", ".join(f"{u[0]} line {u[1]}" for u in uses)


def _copy(state: _State) -> _State:
    return _State(state.tool, state.base, state.tool_key, state.base_key, state.why_tool, state.why_base,
                  state.ext_tcp)


def _set(state: _State, which: str, val, key: str, why: str) -> None:
    # The key tells contexts apart: the same name may be given other values later in the program.
    key = f"{key}={None if val is None else np.round(val, 9).tolist()}"
    if which == "TOOL":
        state.tool, state.tool_key = val, key
        if val is None:
            state.why_tool = why
    else:
        state.base, state.base_key = val, key
        if val is None:
            state.why_base = why


def _eval_frame(text, masked, rhs: str, start: int, data: dict, values: dict):
    """Value of a frame expression, or (None, why) when kincal cannot evaluate it."""
    r = rhs.strip()
    if r.upper() == "$NULLFRAME":
        return np.eye(4), ""
    if r.startswith("{"):
        i = masked.index("{", start)
        agg = _aggregate(text, masked, i)
        try:
            return _frame_of(agg), ""
        except (ValueError, AttributeError):
            return None, f"the frame {r} is not a full {{X, Y, Z, A, B, C}} aggregate"
    key = re.sub(r"\s+", "", r).upper()
    if key in data:
        return data[key], "" if data[key] is not None else f"{key} could not be evaluated"
    if key.startswith(("TOOL_DATA[", "BASE_DATA[")):
        return None, f"{key} is defined in the controller ($config.dat), not in this program"
    v = values.get(r.lower())
    if v and v[0].type == "frame":
        try:
            return _frame_of(v[0].agg), ""
        except ValueError:
            pass
    return None, f"the frame expression {r!r} cannot be evaluated"


#: The registry entry: a module is a .src and a .dat, each read with the other (either case on disk).
DIALECT = Dialect(name="krl", title="KRL", vendor="KUKA", extensions=(".src", ".dat"), parse=parse_krl, cell=True,
                  companions={".src": (".dat", ".DAT"), ".dat": (".src", ".SRC")},
                  world_base="$ROBROOT, the robot's root frame in $WORLD ($machine.dat)")
