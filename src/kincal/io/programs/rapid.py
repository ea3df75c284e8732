"""ABB RAPID modules (.mod, .modx, .prg): robtarget, jointtarget, tooldata and wobjdata.

Conventions (RAPID Reference Manual, data types *robtarget*, *confdata*, *jointtarget*,
*tooldata*, *wobjdata*; see ``docs/programs.md``):

* ``robtarget = [[x, y, z], [q1, q2, q3, q4], [cf1, cf4, cf6, cfx], [eax_a, ..., eax_f]]``: mm, unit
  quaternion scalar first, in the work object's object frame; the TCP of the move's tool.
* ``confdata``: cf1, cf4, cf6 are the quadrants ``floor(angle / 90°)`` of axes 1, 4, 6; cfx is
  4·(wrist centre behind axis 1) + 2·(wrist centre backward of the lower arm) + (axis 5 negative).
* ``jointtarget = [[rax_1, ..., rax_6], [eax_a, ..., eax_f]]``: degrees.
* ``tooldata = [robhold, [[x, y, z], [q1..q4]], loaddata]``: tframe in tool0 (the flange).
* ``wobjdata = [robhold, ufprog, ufmec, [[x, y, z], [q]] uframe, [[x, y, z], [q]] oframe]``:
  world_T_target = uframe · oframe · target. kincal takes world = the robot base frame.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ...errors import KincalInputError
from ...kinematics.transforms import make_T, matrix_to_quat, quat_to_matrix, rotx, roty, rotz
from ...robots import Robot
from . import arm
from .base import CARTESIAN, JOINT, ParsedProgram, ProgramTarget, Span, format_number, line_of
from .registry import Dialect
from .syntax import NUMBER, Leaf, mask, matching, parse_aggregate, split_top

if TYPE_CHECKING:
    from .cell import CellData

__all__ = ["DIALECT", "parse_rapid", "confdata", "MOVES"]

# Instruction -> (argument positions of robtargets / jointtargets, position of Tool), counting
# positional arguments only (a leading switch such as \Conc is not positional).
MOVES = {
    "movel": ((0,), 3), "movej": ((0,), 3), "movec": ((0, 1), 4), "moveabsj": ((0,), 3),
    "moveldo": ((0,), 3), "movejdo": ((0,), 3), "movecdo": ((0, 1), 4),
    "movelao": ((0,), 3), "movejao": ((0,), 3), "movecao": ((0, 1), 4),
    "movelgo": ((0,), 3), "movejgo": ((0,), 3), "movecgo": ((0, 1), 4),
    "movelsync": ((0,), 3), "movejsync": ((0,), 3), "movecsync": ((0, 1), 4),
    "triggl": ((0,), 4), "triggj": ((0,), 4), "triggc": ((0, 1), 5),
    "searchl": ((2,), 4), "searchc": ((2, 3), 5),
}
_MOVE_RE = re.compile(r"(?<![\w.])(" + "|".join(MOVES) + r")\b", re.IGNORECASE)
_DECL_RE = re.compile(r"(?<![\w.])(CONST|PERS|VAR)\s+(robtarget|jointtarget|tooldata|wobjdata)\s+(\w+)\s*"
                      r"(\{[^}]*\})?\s*(:=)?", re.IGNORECASE)
_OFFSET_FUNCS = {"offs", "reltool"}
_MM, _QUAT, _DEG = 3, 8, 6  # decimals at least: 0.001 mm, 1e-8 quaternion, 1e-6 deg
_EDGE_TOL = 1e-6  # rad: a joint this close to a quadrant boundary matches both quadrants


@dataclass
class _Decl:
    kind: str  # robtarget | jointtarget | tooldata | wobjdata
    name: str
    offset: int
    end: int  # just after the declaration's ':=' (or its name)
    values: list | None  # parsed aggregate (one per array element) or None when not a literal
    uses: list = field(default_factory=list)  # (line, tool key, flange_T_tool, base_T_frame)
    bases: list = field(default_factory=list)  # lines where it is only the point of an Offs / RelTool


def _numbers(node, n: int | None = None) -> list[Leaf]:
    if not isinstance(node, list) or (n is not None and len(node) != n) or not all(
            isinstance(x, Leaf) and x.is_number for x in node):
        raise ValueError
    return node


def _frame(node) -> np.ndarray:
    """``[[x, y, z], [q1, q2, q3, q4]]`` → 4×4 (mm)."""
    p, q = _numbers(node[0], 3), _numbers(node[1], 4)
    return make_T(quat_to_matrix(np.array([float(x.text) for x in q])), np.array([float(x.text) for x in p]))


def _offset_args(masked: str, a: int, b: int):
    """``Offs(p, dx, dy, dz)`` / ``RelTool(p, dx, dy, dz [\\Rx:=..] [\\Ry:=..] [\\Rz:=..])`` spanning
    [a, b): ``(function, (pa, pb) of p, p_T_offset)`` with the offset a 4×4 (mm) applied on the
    object-frame side (Offs) or the tool side (RelTool), or None when the call is not that with numbers."""
    call = re.match(r"(\w+)\s*\(", masked[a:b])
    if not call or call.group(1).lower() not in _OFFSET_FUNCS or matching(masked, a + call.end() - 1, "(", ")") != b:
        return None
    items = split_top(masked, a + call.end(), b - 1)
    heads, opts = [], {}
    for x, y in items[1:]:
        parts = split_top(masked, x, y, sep="\\")
        if parts[0][0] < parts[0][1]:
            heads.append(masked[parts[0][0]:parts[0][1]])
        for u, v in parts[1:]:
            key, _, value = masked[u:v].partition(":=")
            opts[key.strip().lower()] = value.strip()
    func = call.group(1).lower()
    allowed = {"rx", "ry", "rz"} if func == "reltool" else set()
    values = heads + list(opts.values())
    if len(heads) != 3 or not set(opts) <= allowed or not all(NUMBER.match(v) for v in values):
        return None
    d = np.array([float(v) for v in heads])
    if func == "offs":
        return func, items[0], make_T(None, d)
    R = np.eye(3)  # about x, then the new y, then the new z (RAPID Reference Manual, RelTool)
    for key, rot in (("rx", rotx), ("ry", roty), ("rz", rotz)):
        if key in opts:
            R = R @ rot(np.deg2rad(float(opts[key])))
    return func, items[0], make_T(R, d)


def confdata(robot: Robot, q: np.ndarray) -> np.ndarray:
    """ABB confdata (N, 4) ints ``[cf1, cf4, cf6, cfx]`` of controller joints ``q`` (N, 6), rad."""
    q = np.atleast_2d(q)
    quad = np.floor(q[:, [0, 3, 5]] / (np.pi / 2) + 1e-12).astype(int)
    elbow = arm.elbow_angle(robot, q)
    cfx = (4 * (arm.shoulder_x(robot, q) < 0) + 2 * ~((elbow > 0) & (elbow < np.pi)) + (q[:, 4] < 0))
    return np.column_stack([quad, cfx.astype(int)])


def conf_seed(robot: Robot, conf) -> np.ndarray:
    """Controller joints (K, 6), rad, on the branch ``conf`` names: quadrant centres of axes 1, 4, 6,
    the sign of axis 5, and a few lower-arm tilts and elbow bends on the named side of stretched."""
    cf1, cf4, cf6, cfx = (int(c) for c in conf)
    q = np.array([cf1 + 0.5, 0.0, 0.0, cf4 + 0.5, 0.0, cf6 + 0.5]) * (np.pi / 2)
    q[4] = -np.pi / 4 if cfx & 1 else np.pi / 4
    stretched = arm.stretched_joint3(robot)
    side = -1.0 if cfx & 2 else 1.0
    out = []
    for bend in (np.pi / 2, np.pi / 6):
        for tilt in (0.0, -np.pi / 3, np.pi / 3):
            s = q.copy()
            s[1], s[2] = tilt, stretched + side * bend
            out.append(s)
    return np.array(out)


def _resolver(robot: Robot, conf: np.ndarray, relaxed: bool = False):
    """Candidate solutions (K, 6) → the same arm poses with the program's quadrants, NaN when off-branch.

    ``relaxed`` (the module switches configuration monitoring off): when no candidate has the
    program's confdata, all are accepted as they are, nearest the confdata's seed first.
    """
    conf = np.asarray(conf, int)
    limits = robot.limits

    def resolve(Q: np.ndarray) -> np.ndarray:
        Q = np.array(np.atleast_2d(Q), float)
        given = Q.copy()
        for col, cf in zip((0, 3, 5), conf[:3]):
            lo = cf * np.pi / 2
            k = np.floor((lo + np.pi / 2 + _EDGE_TOL - Q[:, col]) / (2 * np.pi))
            Q[:, col] += 2 * np.pi * k  # the one turn, if any, that puts the joint in quadrant cf
            # A joint taught on a quadrant boundary may come back from the solver just across it.
            bad = (Q[:, col] < lo - _EDGE_TOL) | (Q[:, col] >= lo + np.pi / 2 + _EDGE_TOL)
            bad |= (Q[:, col] < limits[col, 0] - 1e-9) | (Q[:, col] > limits[col, 1] + 1e-9)
            Q[bad] = np.nan
        ok = ~np.isnan(Q).any(axis=1)
        if ok.any():
            differ = confdata(robot, Q[ok])[:, 3] ^ conf[3]
            differ[np.abs(Q[ok, 4]) < _EDGE_TOL] &= 6  # axis 5 at 0 fits either sign
            rows = np.flatnonzero(ok)[differ != 0]
            Q[rows] = np.nan
        if relaxed and np.isnan(Q).any(axis=1).all():
            inside = robot.within_limits(given).all(axis=1)
            return given[inside] if inside.any() else Q
        return Q

    return resolve


def parse_rapid(text: str, robot: Robot, file: str = "<program>", default_tool: np.ndarray | None = None,
                cell: CellData | None = None) -> ParsedProgram:
    """Find the targets of a RAPID module and the frame each is used in.

    ``cell`` holds the tooldata / wobjdata of the controller's other modules (``--tools`` /
    ``--frames``: ``user.sys``), by name; a declaration with values in the module comes first.
    ``default_tool`` (4, 4, mm, in tool0) is the TCP of tools the module names without values and
    ``cell`` does not hold; without it such a move is refused.

    Raises
    ------
    KincalInputError
        A move uses a tool or work object whose values are not in the module, one kincal does not
        handle (stationary tool, moving work object), or a target is malformed (the line is named).
    """
    masked = mask(text, "!")
    try:
        flange_T_tool0 = arm.controller_flange(robot)
    except ValueError as exc:
        raise KincalInputError(f"robot {robot.name}: {exc}, so ABB tool0 cannot be placed",
                               hint="check the robot file's flange frame") from None
    warnings: list[str] = []
    decls: dict[str, _Decl] = {}
    for m in _DECL_RE.finditer(masked):
        kind, name = m.group(2).lower(), m.group(3)
        values = None
        j = m.end()
        while j < len(masked) and masked[j].isspace():
            j += 1
        if m.group(5) and j < len(masked) and masked[j] == "[":
            node, end = parse_aggregate(text, masked, j)
            if node is None:
                raise KincalInputError(f"unbalanced brackets in the value of {name}", file=file,
                                       row=line_of(text, j), hint="fix the declaration")
            values = node if m.group(4) else [node]
        decls[name.lower()] = _Decl(kind, name, m.start(), m.end(), values)

    def tool_of(arg: str, offset: int):
        key = arg.strip().lower()
        if key == "tool0":
            return key, flange_T_tool0
        d = decls.get(key)
        given = cell.tool(key) if cell is not None and (d is None or d.kind != "tooldata" or not d.values) else None
        if given is not None:
            return key, flange_T_tool0 @ given.T
        if (d is None or d.kind != "tooldata" or not d.values) and default_tool is not None:
            warnings.append(f"tool {arg.strip()} has no values in this module: the --tool TCP is used for it")
            return key, flange_T_tool0 @ default_tool
        if d is None or d.kind != "tooldata" or not d.values:
            if cell is not None and cell.tools_file is not None:
                raise KincalInputError(f"tool {arg.strip()!r} is neither declared with values in this module nor "
                                       f"in the tools file {cell.tools_file}", file=file, row=line_of(text, offset),
                                       hint="add its tooldata to the tools file (or give --tool)")
            raise KincalInputError(f"tool {arg.strip()!r} is not declared with values in this module",
                                   file=file, row=line_of(text, offset),
                                   hint="declare its tooldata in the module, give its system module with --tools "
                                        "(or use tool0)")
        node = d.values[0]
        try:
            robhold = node[0].text.upper()
            tframe = _frame(node[1])
        except (ValueError, IndexError, TypeError, AttributeError):
            raise KincalInputError(f"tooldata {d.name} is not a literal [robhold, [[x,y,z],[q1..q4]], ...]",
                                   file=file, row=line_of(text, d.offset)) from None
        if robhold != "TRUE":
            raise KincalInputError(f"tool {d.name} is a stationary tool (robhold FALSE): the robot holds the "
                                   "work object, which kincal does not compensate", file=file,
                                   row=line_of(text, offset))
        return key, flange_T_tool0 @ tframe

    def wobj_of(arg: str | None, offset: int):
        if arg is None or arg.strip().lower() == "wobj0":
            return "wobj0", np.eye(4)
        key = arg.strip().lower()
        d = decls.get(key)
        if d is None or d.kind != "wobjdata" or not d.values:
            given = cell.frame(key) if cell is not None else None
            if given is not None:
                return key, given.T
            if cell is not None and cell.frames_file is not None:
                raise KincalInputError(f"work object {arg.strip()!r} is neither declared with values in this module "
                                       f"nor in the frames file {cell.frames_file}", file=file,
                                       row=line_of(text, offset), hint="add its wobjdata to the frames file")
            raise KincalInputError(f"work object {arg.strip()!r} is not declared with values in this module",
                                   file=file, row=line_of(text, offset),
                                   hint="declare its wobjdata in the module, give its system module with --frames "
                                        "(or use wobj0)")
        node = d.values[0]
        try:
            robhold, ufprog = node[0].text.upper(), node[1].text.upper()
            ufmec = node[2].text.strip('"').strip()
            uframe, oframe = _frame(node[3]), _frame(node[4])
        except (ValueError, IndexError, TypeError, AttributeError):
            raise KincalInputError(f"wobjdata {d.name} is not a literal [robhold, ufprog, ufmec, uframe, oframe]",
                                   file=file, row=line_of(text, d.offset)) from None
        if robhold != "FALSE" or ufprog != "TRUE" or ufmec:
            raise KincalInputError(f"work object {d.name} is held by the robot or moved by a mechanical unit "
                                   "(robhold TRUE, ufprog FALSE or ufmec set): kincal compensates fixed work "
                                   "objects only", file=file, row=line_of(text, offset))
        return key, uframe @ oframe

    targets: list[ProgramTarget] = []
    flagged: list[ProgramTarget] = []
    relaxed = bool(re.search(r"(?<![\w.])Conf[JL]\s*\\\s*Off\b", masked, re.IGNORECASE))
    if relaxed:
        warnings.append("the module switches configuration monitoring off (ConfJ/ConfL \\Off): a target whose "
                        "confdata has no solution is solved on the branch nearest it, and its confdata rewritten")

    def robtarget(node, line, name, tool, frame):
        try:
            p, q, cf = _numbers(node[0], 3), _numbers(node[1], 4), _numbers(node[2], 4)
            if len(node) != 4:
                raise ValueError
        except (ValueError, IndexError, TypeError):
            raise KincalInputError(f"robtarget {name or ''} is not [[x,y,z],[q1,q2,q3,q4],[cf1,cf4,cf6,cfx],"
                                   "[eax]] with numbers", file=file, row=line) from None
        quat = np.array([float(x.text) for x in q])
        if abs(np.linalg.norm(quat) - 1.0) > 1e-3:
            raise KincalInputError(f"the quaternion of robtarget {name or ''} has norm {np.linalg.norm(quat):.6g}",
                                   file=file, row=line, hint="write a unit quaternion")
        spans = dict(zip(("x", "y", "z"), (x.span() for x in p)))
        spans.update(zip(("qw", "qx", "qy", "qz"), (x.span() for x in q)))
        spans.update(zip(("cf1", "cf4", "cf6", "cfx"), (x.span() for x in cf)))
        conf = np.array([int(float(x.text)) for x in cf])
        frame_T_tool = make_T(quat_to_matrix(quat), np.array([float(x.text) for x in p]))
        return ProgramTarget(CARTESIAN, name, line, spans, base_T_tool=frame @ frame_T_tool, flange_T_tool=tool,
                             base_T_frame=frame, resolve=_resolver(robot, conf, relaxed),
                             seed=conf_seed(robot, conf), config=dict(zip(("cf1", "cf4", "cf6", "cfx"), conf.tolist())),
                             extra={"quat": quat})

    def jointtarget(node, line, name, tool):
        try:
            j = _numbers(node[0], 6)
        except (ValueError, IndexError, TypeError):
            raise KincalInputError(f"jointtarget {name or ''} is not [[rax_1..rax_6],[eax]] with numbers",
                                   file=file, row=line) from None
        spans = {f"j{k + 1}": x.span() for k, x in enumerate(j)}
        q = np.deg2rad([float(x.text) for x in j])
        return ProgramTarget(JOINT, name, line, spans, joints=q, flange_T_tool=tool)

    # A target the code changes (p10.trans.z := ..., p10 := Offs(...)) is not the literal declared.
    changed = {}
    for m in re.finditer(r"(?<![\w.])(\w+)(?:\{[^}]*\})?\s*(?:\.\s*\w+\s*)*:=", masked):
        key = m.group(1).lower()
        d = decls.get(key)
        if d is not None and d.kind in ("robtarget", "jointtarget") and m.start() >= d.end:
            changed.setdefault(key, line_of(text, m.start()))

    def point_of(a, b, line, tool, frame):
        """What the robtarget expression [a, b) stands for: a literal, a declared robtarget, or Offs /
        RelTool of one with numbers: ``(target, its aggregate, the declaration or None)``, else None."""
        arg = masked[a:b]
        if arg.startswith("["):
            node, end = parse_aggregate(text, masked, a)
            return None if node is None or end != b else (robtarget(node, line_of(text, a), None, tool, frame),
                                                          node, None)
        off = _offset_args(masked, a, b)
        if off is not None:
            inner = point_of(*off[1], line, tool, frame)
            if inner is not None:
                frame_T_tool = np.linalg.inv(frame) @ inner[0].base_T_tool
                frame_T_tool = off[2] @ frame_T_tool if off[0] == "offs" else frame_T_tool @ off[2]
                inner[0].base_T_tool = frame @ frame_T_tool
            return inner
        m = re.fullmatch(r"(\w+)\s*(?:\{\s*(\d+)\s*\})?", arg)
        d = decls.get(m.group(1).lower()) if m else None
        if d is None or d.kind != "robtarget" or d.values is None or d.name.lower() in changed:
            return None
        k = int(m.group(2)) - 1 if m.group(2) else 0
        if not 0 <= k < len(d.values) or (m.group(2) is None and len(d.values) != 1):
            return None
        return robtarget(d.values[k], line, d.name, tool, frame), d.values[k], d

    def offset_target(a, b, line, tool, frame):
        """Offs / RelTool of a known robtarget with numbers, as a target of its own (the expression is
        replaced by the compensated literal), or None."""
        got = point_of(a, b, line, tool, frame)
        if got is None:
            return None
        t, node, d = got
        if d is not None:
            d.bases.append(line)
        frame_T_tool = np.linalg.inv(frame) @ t.base_T_tool
        quat = matrix_to_quat(frame_T_tool[:3, :3])
        t.extra = {"quat": -quat if quat @ t.extra["quat"] < 0 else quat,
                   "style": {k: sp.text for k, sp in t.spans.items()}, "eax": ",".join(x.text for x in node[3])}
        t.name = re.sub(r"\[.*\]", "[...]", re.sub(r"\s+", " ", text[a:b]))
        t.line, t.uses, t.spans = line, [line], {"expr": Span(a, b, text[a:b])}
        return t

    for m in _MOVE_RE.finditer(masked):
        instr = m.group(1).lower()
        end = masked.find(";", m.end())
        if end < 0:
            raise KincalInputError(f"{m.group(1)} without a closing ';'", file=file, row=line_of(text, m.start()))
        line = line_of(text, m.start())
        items = split_top(masked, m.end(), end)
        positional = [(a, b) for a, b in items if a < b and masked[a] != "\\"]
        target_pos, tool_pos = MOVES[instr]
        if len(positional) <= tool_pos:
            raise KincalInputError(f"{m.group(1)} has {len(positional)} arguments, expected at least "
                                   f"{tool_pos + 1}", file=file, row=line)
        # Optional arguments hang off a positional one: tool1\WObj:=wobj1\Corr.
        opts: dict[str, str] = {}
        heads = []
        for a, b in positional:
            parts = [(x, y) for x, y in split_top(masked, a, b, sep="\\")]
            heads.append(parts[0])
            for x, y in parts[1:]:
                name, _, value = masked[x:y].partition(":=")
                opts[name.strip().lower()] = value.strip()
        for a, b in items:
            if a < b and masked[a] == "\\":
                name, _, value = masked[a + 1:b].partition(":=")
                opts[name.strip().lower()] = value.strip()
        if "corr" in opts:
            warnings.append(f"line {line}: {m.group(1)} with \\Corr: the path correction is added by the "
                            "controller on top of the compensated target")
        tool_arg = masked[heads[tool_pos][0]:heads[tool_pos][1]]
        joint_move = instr == "moveabsj"
        known = decls.get(tool_arg.strip().lower())
        if (joint_move and default_tool is None and tool_arg.strip().lower() != "tool0"
                and (known is None or known.kind != "tooldata" or not known.values)
                and (cell is None or cell.tool(tool_arg) is None)):
            tool_key, tool = tool_arg.strip().lower(), flange_T_tool0
            warnings.append(f"line {line}: tool {tool_arg.strip()} has no values in this module; the joint "
                            "target is compensated at the flange (tool0)")
        else:
            tool_key, tool = tool_of(tool_arg, m.start())
        wobj_key, frame = ("wobj0", np.eye(4)) if joint_move else wobj_of(opts.get("wobj"), m.start())
        for k in target_pos:
            a, b = heads[k]
            arg = masked[a:b].strip()
            t = None if joint_move or _offset_args(masked, a, b) is None else offset_target(a, b, line, tool, frame)
            if t is not None:
                targets.append(t)
                continue
            call = re.match(r"(\w+)\s*\(", arg)
            if call and call.group(1).lower() in _OFFSET_FUNCS:
                a, b = split_top(masked, a + call.end(), b - 1)[0]
                arg = masked[a:b].strip()
                shown = arg if not arg.startswith("[") else "the literal target"
                warnings.append(f"line {line}: {call.group(1)}({shown}, ...) with offsets that are not numbers: "
                                f"{shown} is compensated and the offset applied by the controller from there "
                                "(compensation not re-evaluated at the offset point)")
            elif call:
                warnings.append(f"line {line}: target {arg} is computed at run time by {call.group(1)}(); "
                                "not compensated")
                continue
            if arg.startswith("["):
                node, _ = parse_aggregate(text, masked, a)
                t = (jointtarget(node, line, None, tool) if joint_move
                     else robtarget(node, line_of(text, a), None, tool, frame))
                t.uses.append(line)
                targets.append(t)
                continue
            base_name = re.sub(r"\{.*\}$", "", arg).strip().lower()
            d = decls.get(base_name)
            want = "jointtarget" if joint_move else "robtarget"
            if d is None or d.kind != want:
                flagged.append(ProgramTarget(JOINT if joint_move else CARTESIAN, arg, line, {},
                                             status=f"{want} {arg} has no value in this module"))
                continue
            if d.values is None:
                warnings.append(f"line {line}: {arg} is assigned at run time (declared without a literal "
                                f"value on line {line_of(text, d.offset)}); not compensated")
                continue
            d.uses.append((line, tool_key, wobj_key, tool, frame))

    for d in decls.values():
        if d.kind not in ("robtarget", "jointtarget") or d.values is None:
            continue
        line = line_of(text, d.offset)
        if d.name.lower() in changed:
            flagged.append(ProgramTarget(CARTESIAN if d.kind == "robtarget" else JOINT, d.name, line, {},
                                         status=f"changed by the code at line {changed[d.name.lower()]}"))
            continue
        contexts = {(u[1], u[2]) for u in d.uses}
        if not contexts and d.bases:
            continue  # only the point of Offs / RelTool targets, each compensated on its own
        if len(contexts) != 1:
            why = ("not used by a move in this module, so its tool and work object are unknown" if not contexts
                   else "used with different tools / work objects (lines "
                   + ", ".join(str(u[0]) for u in d.uses) + "); one value cannot serve them all")
            kind = CARTESIAN if d.kind == "robtarget" else JOINT
            flagged.append(ProgramTarget(kind, d.name, line, {}, status=why))
            continue
        _, _, _, tool, frame = d.uses[0]
        for k, node in enumerate(d.values):
            name = d.name if len(d.values) == 1 else f"{d.name}{{{k + 1}}}"
            first = node[0][0] if isinstance(node, list) and node and isinstance(node[0], list) and node[0] else None
            row = line_of(text, first.start) if isinstance(first, Leaf) else line
            t = (robtarget(node, row, name, tool, frame) if d.kind == "robtarget"
                 else jointtarget(node, row, name, tool))
            t.uses = [u[0] for u in d.uses]
            targets.append(t)

    def writer(t: ProgramTarget, base_T_tool, q):
        out = {}
        if t.kind == JOINT:
            for k in range(6):
                key = f"j{k + 1}"
                out[key] = format_number(np.rad2deg(q[k]), t.spans[key].text, _DEG)
            return out
        frame_T_tool = np.linalg.inv(t.base_T_frame) @ base_T_tool
        quat = matrix_to_quat(frame_T_tool[:3, :3])
        if quat @ t.extra["quat"] < 0:
            quat = -quat
        style = t.extra.get("style") or {k: sp.text for k, sp in t.spans.items()}
        for key, v in zip(("x", "y", "z"), frame_T_tool[:3, 3]):
            out[key] = format_number(v, style[key], _MM)
        for key, v in zip(("qw", "qx", "qy", "qz"), quat):
            out[key] = format_number(v, style[key], _QUAT)
        if q is not None:
            for key, v in zip(("cf1", "cf4", "cf6", "cfx"), confdata(robot, q)[0]):
                old = style[key]
                out[key] = old if float(old) == v else str(int(v))
        if "expr" in t.spans:  # Offs / RelTool(...): the compensated literal in its place
            v = {**style, **out}
            return {"expr": "[[{x},{y},{z}],[{qw},{qx},{qy},{qz}],[{cf1},{cf4},{cf6},{cfx}],[{eax}]]".format(
                **v, eax=t.extra["eax"])}
        return out

    targets.sort(key=lambda t: t.line)
    return ParsedProgram("rapid", targets, flagged, list(dict.fromkeys(warnings)), writer)


#: The registry entry (.sys: system modules, the same language).
DIALECT = Dialect(name="rapid", title="RAPID", vendor="ABB", extensions=(".mod", ".modx", ".prg"),
                  extra_extensions=(".sys",), parse=parse_rapid, cell=True,
                  world_base="the robot's base frame in the world (system parameters Motion > Robot > Base Frame)")
