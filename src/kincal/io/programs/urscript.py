"""Universal Robots URScript (.script): ``movej``, ``movel``, ``movep``, ``movec`` targets.

Conventions (URScript Programming Language manual: *pose*, *movej*, *movel*, *set_tcp*,
*pose_trans*; see ``docs/programs.md``):

* a pose ``p[x, y, z, rx, ry, rz]`` is metres and a rotation vector (axis · angle, rad), the TCP in
  the robot base frame; a joint list ``[j1, ..., j6]`` is radians;
* the TCP is the last ``set_tcp(p[...])`` pose, in the tool flange frame;
* ``pose_trans(frame, pose)`` is ``frame · pose``: with ``frame`` a literal pose (or a variable
  holding one) kincal applies it and rewrites ``pose``.

A pose carries no configuration: a Cartesian target is solved from the joints of the target
before it (in program order), the first one from :data:`DEFAULT_SEED_DEG`.
"""

from __future__ import annotations

import re

import numpy as np

from ...errors import KincalInputError
from ...kinematics.transforms import exp_so3, log_so3, make_T
from ...robots import Robot
from .base import CARTESIAN, JOINT, ParsedProgram, ProgramTarget, format_number, line_of
from .registry import Dialect
from .syntax import Leaf, mask, matching, split_top

__all__ = ["DIALECT", "parse_urscript", "pose_to_T", "T_to_pose", "DEFAULT_SEED_DEG"]

# UR's usual upright working posture (elbow up, tool pointing down), away from the stretched zero.
DEFAULT_SEED_DEG = (0.0, -90.0, 90.0, -90.0, -90.0, 0.0)
_M, _RAD = 7, 8  # decimals at least: 0.0001 mm, 1e-8 rad
_MOVE_RE = re.compile(r"(?<![\w.])(movej|movel|movep|movec)\s*\(")
_ASSIGN_RE = re.compile(r"^[ \t]*(?:global[ \t]+|local[ \t]+)?([A-Za-z_]\w*)[ \t]*=(?!=)[ \t]*", re.MULTILINE)
_TCP_RE = re.compile(r"(?<![\w.])set_tcp\s*\(")


def pose_to_T(pose) -> np.ndarray:
    """4×4 (mm) of a URScript pose ``[x, y, z, rx, ry, rz]`` (m, rad rotation vector)."""
    pose = np.asarray(pose, float)
    return make_T(exp_so3(pose[3:]), pose[:3] * 1000.0)


def T_to_pose(T: np.ndarray, near=None) -> np.ndarray:
    """URScript pose (m, rad) of a 4×4 (mm); of the equivalent rotation vectors, the one nearest ``near``."""
    r = log_so3(T[:3, :3])
    if near is not None:
        th = np.linalg.norm(r)
        if th > 1e-9:
            alt = r * (1.0 - 2.0 * np.pi / th)  # the same rotation the other way round
            if np.linalg.norm(alt - near[3:]) < np.linalg.norm(r - near[3:]):
                r = alt
    return np.concatenate([T[:3, 3] / 1000.0, r])


def _pose_of_texts(texts: dict[str, str]) -> np.ndarray:
    """4×4 (mm) of a pose literal's number texts (keys ``x`` … ``rz``)."""
    return pose_to_T([float(texts[k]) for k in ("x", "y", "z", "rx", "ry", "rz")])


def _literal(text, masked, a, b):
    """``(kind, leaves)`` of a pose literal ``p[...]`` or joint list ``[...]`` spanning [a, b), else None."""
    s = masked[a:b]
    if s.startswith("p[") and matching(masked, a + 1) == b:
        kind, i = CARTESIAN, a + 1
    elif s.startswith("[") and matching(masked, a) == b:
        kind, i = JOINT, a
    else:
        return None
    leaves = [Leaf(x, y, text[x:y]) for x, y in split_top(masked, i + 1, b - 1)]
    if len(leaves) != 6 or not all(leaf.is_number for leaf in leaves):
        return None
    return kind, leaves


def parse_urscript(text: str, robot: Robot, file: str = "<program>", default_tool: np.ndarray | None = None
                   ) -> ParsedProgram:
    """Find the move targets of a URScript program.

    ``default_tool`` (4, 4, mm, in the tool flange frame) is the TCP before any ``set_tcp``;
    without it a Cartesian move there is refused.

    Raises
    ------
    KincalInputError
        A Cartesian move with no ``set_tcp`` before it or with a TCP / ``pose_trans`` frame whose value
        is not in the script (the line is named).
    """
    masked = mask(text, "#")
    warnings: list[str] = []
    flagged: list[ProgramTarget] = []
    # Variables assigned a literal: name -> list of (kind, leaves, offset).
    variables: dict[str, list] = {}
    for m in _ASSIGN_RE.finditer(masked):
        a = m.end()
        end = masked.find("\n", a)
        end = len(masked) if end < 0 else end
        b = end
        while b > a and masked[b - 1].isspace():
            b -= 1
        variables.setdefault(m.group(1), []).append((_literal(text, masked, a, b), a))

    def value_of(name: str):
        v = variables.get(name)
        if not v or len(v) != 1 or v[0][0] is None:
            return None
        return v[0][0]

    events = sorted([(m.start(), "tcp", m) for m in _TCP_RE.finditer(masked)]
                    + [(m.start(), "move", m) for m in _MOVE_RE.finditer(masked)], key=lambda e: e[0])
    tcp, tcp_why = default_tool, "set_tcp is not called before this move (the TCP would come from the installation)"
    if default_tool is not None and not any(what == "tcp" for _, what, _ in events[:1]):
        warnings.append("the --tool TCP is used until the first set_tcp")
    uses: dict[int, list] = {}  # offset of the literal -> [(line, kind, leaves, tcp, frame, name, frame name)]
    tcp_names: dict[str, int] = {}  # variable set as the TCP -> first line
    for offset, what, m in events:
        line = line_of(text, offset)
        close = matching(masked, m.end() - 1, "(", ")")
        if close < 0:
            raise KincalInputError(f"{m.group(0)} without a closing ')'", file=file, row=line)
        args = split_top(masked, m.end(), close - 1)
        if what == "tcp":
            a, b = args[0]
            lit = _literal(text, masked, a, b) or value_of(masked[a:b].strip())
            if lit is not None and not _literal(text, masked, a, b):
                tcp_names.setdefault(masked[a:b].strip(), line)
            if lit is None or lit[0] != CARTESIAN:
                tcp, tcp_why = None, f"the TCP set on line {line} ({masked[a:b].strip()}) cannot be evaluated"
                if default_tool is not None:
                    tcp = default_tool
                    warnings.append(f"line {line}: {tcp_why}: the --tool TCP is used from here")
            else:
                tcp = pose_to_T([float(x.text) for x in lit[1]])
            continue
        for a, b in args[:2 if m.group(1) == "movec" else 1]:
            arg = masked[a:b].strip()
            frame, frame_name = np.eye(4), None
            ik_call = re.match(r"get_inverse_kin\s*\(", arg)
            if ik_call:
                # movej(get_inverse_kin(pose, ...)): the joints the controller solves for a pose,
                # nearest its current ones, like movej(pose): the pose is the target.
                close_ik = matching(masked, a + ik_call.end() - 1, "(", ")")
                if close_ik < 0:
                    raise KincalInputError("get_inverse_kin( without a closing ')'", file=file, row=line)
                a, b = split_top(masked, a + ik_call.end(), close_ik - 1)[0]
                arg = masked[a:b].strip()
            call = re.match(r"pose_trans\s*\(", arg)
            if call:
                inner_close = matching(masked, a + call.end() - 1, "(", ")")
                parts = split_top(masked, a + call.end(), inner_close - 1) if inner_close > 0 else []
                if len(parts) != 2:
                    raise KincalInputError("pose_trans needs two arguments (frame, pose)", file=file, row=line,
                                           hint="write pose_trans(frame, pose)")
                fa, fb = parts
                flit = _literal(text, masked, *fa) or value_of(masked[fa[0]:fa[1]].strip())
                if flit is None or flit[0] != CARTESIAN:
                    raise KincalInputError(f"pose_trans frame {masked[fa[0]:fa[1]].strip()!r} has no literal value "
                                           "in this script", file=file, row=line,
                                           hint="assign the frame a p[...] literal or move to a literal pose")
                frame = pose_to_T([float(x.text) for x in flit[1]])
                if not _literal(text, masked, *fa):
                    frame_name = masked[fa[0]:fa[1]].strip()
                a, b = fb
                arg = masked[a:b].strip()
            lit = _literal(text, masked, a, b)
            name = None
            if lit is None and re.fullmatch(r"[A-Za-z_]\w*", arg):
                name = arg
                lit = value_of(arg)
                if lit is None:
                    flagged.append(ProgramTarget(CARTESIAN, arg, line, {}, status=(
                        f"{arg} has no single literal value in this script")))
                    continue
            elif lit is None:
                flagged.append(ProgramTarget(CARTESIAN, None, line, {},
                                             status=f"the target expression {arg!r} cannot be evaluated"))
                continue
            kind, leaves = lit
            if kind == CARTESIAN and tcp is None:
                raise KincalInputError(f"cannot compensate {name or 'the target'}: {tcp_why}", file=file, row=line,
                                       hint="call set_tcp(p[...]) with the TCP before the move")
            uses.setdefault(leaves[0].start, []).append((line, kind, leaves, tcp, frame, name, frame_name))

    targets = []
    flange_T_tcp0 = np.eye(4)  # UR's DH flange frame is the controller's tool flange (docs/programs.md)
    frame_names: list[tuple[ProgramTarget, str]] = []
    for us in uses.values():
        line, kind, leaves, tcp, frame, name, frame_name = us[0]
        row = line_of(text, leaves[0].start)
        if name is not None and name in tcp_names:
            # Rewriting the variable would change the TCP of every move after set_tcp(name).
            flagged.append(ProgramTarget(kind, name, row, {}, status=f"also the TCP (set_tcp on line "
                                         f"{tcp_names[name]}); one value cannot be both"))
            continue
        if len({(None if u[3] is None else u[3].round(9).tobytes(), u[4].round(9).tobytes()) for u in us}) > 1:
            flagged.append(ProgramTarget(kind, name, row, {}, status="used with different TCPs / frames (lines "
                                         + ", ".join(str(u[0]) for u in us) + ")"))
            continue
        vals = np.array([float(x.text) for x in leaves])
        tool = flange_T_tcp0 @ (tcp if tcp is not None else np.eye(4))
        if kind == CARTESIAN:
            spans = {k: x.span() for k, x in zip(("x", "y", "z", "rx", "ry", "rz"), leaves)}
            t = ProgramTarget(CARTESIAN, name, row, spans, base_T_tool=frame @ pose_to_T(vals), flange_T_tool=tool,
                              base_T_frame=frame, seed=np.deg2rad(DEFAULT_SEED_DEG), uses=[u[0] for u in us],
                              extra={"pose": vals})
            if frame_name is not None:
                frame_names.append((t, frame_name))
        else:
            if tcp is None:
                warnings.append(f"line {line}: joint target before any set_tcp; compensated at the tool flange")
            spans = {f"j{k + 1}": x.span() for k, x in enumerate(leaves)}
            t = ProgramTarget(JOINT, name, row, spans, joints=vals, flange_T_tool=tool, uses=[u[0] for u in us])
        targets.append(t)

    # pose_trans(A, ...) with A a target too: the controller builds the move on A as filtered.
    by_name = {t.name: t for t in targets if t.name is not None and t.kind == CARTESIAN}
    for t, frame_name in frame_names:
        if frame_name in by_name:
            t.frame_source = (by_name[frame_name], _pose_of_texts)

    def writer(t: ProgramTarget, base_T_tool, q):
        if t.kind == JOINT:
            return {k: format_number(v, t.spans[k].text, _RAD) for k, v in zip(t.spans, q)}
        pose = T_to_pose(np.linalg.inv(t.base_T_frame) @ base_T_tool, t.extra["pose"])
        return {k: format_number(v, t.spans[k].text, _M if k in "xyz" else _RAD) for k, v in zip(t.spans, pose)}

    targets.sort(key=lambda t: t.uses[0])
    return ParsedProgram("urscript", targets, flagged, warnings, writer, sequential=True)


#: The registry entry (.urp: a PolyScope program, refused by ``read_program`` with a hint to export a .script).
DIALECT = Dialect(name="urscript", title="URScript", vendor="Universal Robots", extensions=(".script",),
                  extra_extensions=(".urp",), parse=parse_urscript)
