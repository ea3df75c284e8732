"""``kincal export CAL.json --format tooldata --dialect D``: the calibrated TCP as the controller's own tool data.

Each entry is ``controller_flange_T_tool`` (4, 4, mm): the TCP on the frame the controller defines
tools in (:func:`kincal.robots.flange.tool_flange`: ABB tool0, KUKA $FLANGE, FANUC faceplate,
Stäubli flange, UR tool flange), written in the dialect's own syntax and convention:

=========  ===========  ========================================================================
dialect    extension    written
=========  ===========  ========================================================================
rapid      .sys / .mod  ``PERS tooldata NAME := [TRUE, [[x, y, z], [q1, q2, q3, q4]], loaddata];``
                        mm, unit quaternion scalar first (RAPID Reference Manual, *tooldata*)
krl        .dat         ``TOOL_DATA[n]={X .., Y .., Z .., A .., B .., C ..}``: mm, deg,
                        ``Rz(A)·Ry(B)·Rx(C)`` (lines of ``$config.dat``)
fanuc      .txt         ``UTOOL[n]  X = ..  Y = ..  Z = ..  W = ..  P = ..  R = ..``: mm, deg,
                        ``Rz(R)·Ry(P)·Rx(W)``, for the tool frame's Direct Entry screen
val3       .dtx         a ``tool`` datum, ``x y z rx ry rz`` in mm, deg, ``Rx(rx)·Ry(ry)·Rz(rz)``,
                        ``fatherId="flange[0]"`` (VAL3 Reference Manual, *tool*, *trsf*)
urscript   .script      ``set_tcp(p[x, y, z, rx, ry, rz])``: m, rotation vector in rad
=========  ===========  ========================================================================

Lengths are written to 1e-6 mm (1e-9 m) and angles to 1e-8 deg (quaternions to 1e-10), below
what any controller stores (RAPID keeps 32-bit floats: about 1e-5 mm at 200 mm).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import KincalInputError
from ..kinematics.transforms import inv_T, matrix_to_quat
from .programs.fanuc_tp import matrix_to_wpr, world_frame
from .programs.krl import matrix_to_abc
from .programs.urscript import T_to_pose
from .programs.val3 import matrix_to_xyz_euler

__all__ = ["TOOLDATA_DIALECTS", "ToolEntry", "WorldEntry", "world_entry", "tooldata_text", "write_tooldata",
           "check_tooldata_destination", "vendor_mismatch"]

#: ``--dialect`` → (the controller flange it is written on, the extensions it may be written to).
TOOLDATA_DIALECTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "rapid": ("ABB tool0", (".sys", ".mod", ".modx", ".prg")),
    "krl": ("KUKA $FLANGE", (".dat",)),
    "fanuc": ("FANUC faceplate", (".txt",)),
    "val3": ("Stäubli flange[0]", (".dtx",)),
    "urscript": ("UR tool flange", (".script",)),
}

# The maker whose arms each dialect's controller drives (matched against Robot.manufacturer).
_VENDORS = {"rapid": "abb", "krl": "kuka", "fanuc": "fanuc", "val3": "st", "urscript": "universal"}


@dataclass(frozen=True)
class ToolEntry:
    """One tool to write: its RAPID / VAL3 name (``tCalTarget``) or KRL / FANUC number, the TCP, a note."""

    name: str
    number: int
    T: np.ndarray
    note: str


def check_tooldata_destination(dialect: str | None, path: str | Path) -> None:
    """Refuse a missing or unknown ``--dialect`` and an extension the dialect does not write."""
    if dialect is None:
        raise KincalInputError("--format tooldata needs --dialect", key="--dialect",
                               hint=f"add --dialect {'|'.join(TOOLDATA_DIALECTS)}")
    if dialect not in TOOLDATA_DIALECTS:
        raise KincalInputError(f"--dialect {dialect!r}: no tool data for it", key="--dialect",
                               hint=f"use one of {', '.join(TOOLDATA_DIALECTS)}")
    exts = TOOLDATA_DIALECTS[dialect][1]
    ext = Path(path).suffix.lower()
    if ext not in exts:
        raise KincalInputError(f"{dialect} tool data is written to a {' or '.join(exts)} file, not "
                               f"{ext or 'a file without extension'}", file=str(path),
                               hint=f"name the output {Path(path).stem or 'TOOLS'}{exts[0]}")


def vendor_mismatch(dialect: str, manufacturer: str) -> bool:
    """Whether ``manufacturer`` is known and is not the maker of ``dialect``'s controller."""
    maker = manufacturer.strip().lower()
    return bool(maker) and not maker.startswith(_VENDORS[dialect])


def _f(x: float, decimals: int) -> str:
    text = f"{x:.{decimals}f}"
    return "0" if float(text) == 0.0 else text  # no "-0.000000"


@dataclass(frozen=True)
class WorldEntry:
    """The cell's world frame for a controller (``export --format tooldata --frame world``).

    Attributes
    ----------
    world_T_base : (4, 4) ndarray
        The robot base frame in the cell's world (``Calibration.frame_T_base("world")``), mm: the
        base frame data of controllers that place their base in a world (ABB, KUKA).
    root_T_world : (4, 4) ndarray
        The cell's world in the frame the controller states user frames / frame data in (its
        fixed world: the robot base for ABB, KUKA, Stäubli, UR; FANUC's world on the J1 axis), mm:
        the cell's world as a work object / base / user frame the program names.
    number : int
        The KRL ``BASE_DATA`` / FANUC ``UFRAME`` number it is written as.
    """

    world_T_base: np.ndarray
    root_T_world: np.ndarray
    number: int


def world_entry(dialect: str, world_T_base: np.ndarray, robot, number: int) -> WorldEntry:
    """The :class:`WorldEntry` of ``world_T_base`` for ``dialect``'s controller of ``robot`` (the
    nominal robot: FANUC's world frame is placed on it, as the FANUC TP reader places it)."""
    base_T_world = inv_T(np.asarray(world_T_base, float))
    root_T_base = inv_T(world_frame(robot)) if dialect == "fanuc" else np.eye(4)
    return WorldEntry(np.asarray(world_T_base, float), root_T_base @ base_T_world, number)


def _wpr_cells(T: np.ndarray) -> str:
    v = np.r_[T[:3, 3], matrix_to_wpr(T[:3, :3])]
    return "  ".join(f"{k} = {_f(x, 6 if k in 'XYZ' else 8)}" for k, x in zip(("X", "Y", "Z", "W", "P", "R"), v))


def _abc_aggregate(T: np.ndarray) -> str:
    v = np.r_[T[:3, 3], matrix_to_abc(T[:3, :3])]
    return "{{X {},Y {},Z {},A {},B {},C {}}}".format(*(_f(x, 6) for x in v[:3]), *(_f(x, 8) for x in v[3:]))


def _rapid_pose(T: np.ndarray, scale: float = 1.0, decimals: int = 6) -> tuple[list[str], list[str]]:
    return [_f(v * scale, decimals) for v in T[:3, 3]], [_f(v, 10) for v in matrix_to_quat(T[:3, :3])]


def _world_lines(dialect: str, w: WorldEntry) -> list[str]:
    """The lines stating the cell's world frame ``w`` in ``dialect`` (see :func:`tooldata_text`)."""
    if dialect == "rapid":
        p_m, q = _rapid_pose(w.world_T_base, 1e-3, 9)
        p, qw = _rapid_pose(w.root_T_world)
        return ["  ! The robot's base frame in the cell's world (world_T_base), as the system parameters take it:",
                "  ! Motion > Robot > ROB_1 > Base Frame (x, y, z in m; q1..q4 the orientation, q1 scalar):",
                "  !   base_frame_pos_x {}  base_frame_pos_y {}  base_frame_pos_z {}".format(*p_m),
                "  !   base_frame_orient_u0 {}  base_frame_orient_u1 {}  base_frame_orient_u2 {}  "
                "base_frame_orient_u3 {}".format(*q),
                "  ! With the base frame left at the world, the cell's world as a work object instead:",
                f"  PERS wobjdata wCellWorld := [FALSE,TRUE,\"\",[[{','.join(p)}],[{','.join(qw)}]],"
                "[[0,0,0],[1,0,0,0]]];"]
    if dialect == "krl":
        return ["; The robot's root in the cell's world (world_T_base), for $machine.dat:",
                f";   $ROBROOT={_abc_aggregate(w.world_T_base)}",
                f"; With $ROBROOT left at $WORLD, the cell's world as BASE_DATA[{w.number}] instead:",
                f"BASE_DATA[{w.number}]={_abc_aggregate(w.root_T_world)}", f'BASE_NAME[{w.number},]="CellWorld"']
    if dialect == "fanuc":
        return ["! The cell's world as a user frame (FANUC's world frame is fixed on the robot): enter at",
                "! MENU > SETUP > Frames > User Frame > Direct Entry; teach positions in it",
                f"UFRAME[{w.number}]  {_wpr_cells(w.root_T_world)}  ! CellWorld: the cell's world frame"]
    if dialect == "val3":
        v = np.r_[w.root_T_world[:3, 3], matrix_to_xyz_euler(w.root_T_world[:3, :3])]
        attrs = " ".join(f'{k}="{_f(x, 6 if k in "xyz" else 8)}"' for k, x in zip(("x", "y", "z", "rx", "ry", "rz"), v))
        return ["    <!-- fCellWorld: the cell's world frame in world[0] (the robot's world, fixed on it) -->",
                '    <Data name="fCellWorld" access="public" xsi:type="array" type="frame" size="1">',
                f'      <Value key="0" {attrs} fatherId="world[0]" />', "    </Data>"]
    pose = T_to_pose(w.root_T_world)
    return ["# the cell's world frame in the base frame: pose_trans(cell_world, p) for a pose p stated in it",
            f"cell_world = p[{', '.join(_f(x, 9 if k < 3 else 10) for k, x in enumerate(pose))}]"]


def tooldata_text(dialect: str, entries: list[ToolEntry], source: str, world: WorldEntry | None = None) -> str:
    """The file text of ``entries`` in ``dialect`` (see the module docstring); ``source`` names the calibration.

    With ``world`` the file also states the cell's world frame: the base frame data where the
    controller takes it (ABB's base frame system parameters, KUKA's ``$ROBROOT``; as comments,
    since they live in the controller's configuration, not in a program file) and the world as
    the frame a program names (RAPID ``wobjdata wCellWorld``, KRL ``BASE_DATA[n]``, FANUC
    ``UFRAME[n]``, VAL3 ``frame fCellWorld``, URScript ``cell_world``).
    """
    head = f"kincal tool data from {source}, on the {TOOLDATA_DIALECTS[dialect][0]} frame"
    extra = [] if world is None else _world_lines(dialect, world)
    if dialect == "rapid":
        lines = ["MODULE kincal_tools (SYSMODULE)", f"  ! {head}: mm, unit quaternion (q1 scalar).",
                 "  ! loaddata is tool0's (0.001 kg): replace it with the tool's mass and centre of gravity."]
        for e in entries:
            p, q = _rapid_pose(e.T)
            lines += [f"  ! {e.name}: {e.note}",
                      f"  PERS tooldata {e.name} := [TRUE,[[{','.join(p)}],"
                      f"[{','.join(q)}]],[0.001,[0,0,0.001],[1,0,0,0],0,0,0]];"]
        return "\r\n".join(lines + extra + ["ENDMODULE", ""])
    if dialect == "krl":
        lines = [f"; {head}: mm, deg (A, B, C: Rz(A) Ry(B) Rx(C)); lines for $config.dat"]
        for e in entries:
            lines += [f"; TOOL_DATA[{e.number}]: {e.note}", f"TOOL_DATA[{e.number}]={_abc_aggregate(e.T)}",
                      f'TOOL_NAME[{e.number},]="{e.name}"']
        return "\r\n".join(lines + extra + [""])
    if dialect == "fanuc":
        lines = [f"! {head}: mm, deg (W, P, R: Rz(R) Ry(P) Rx(W))",
                 "! enter at MENU > SETUP > Frames > Tool Frame > Direct Entry"]
        for e in entries:
            lines.append(f"UTOOL[{e.number}]  {_wpr_cells(e.T)}  ! {e.name}: {e.note}")
        return "\r\n".join(lines + extra + [""])
    if dialect == "val3":
        lines = ['<?xml version="1.0" encoding="utf-8" ?>',
                 '<Database xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
                 'xmlns="http://www.staubli.com/robotics/VAL3/Data/2">',
                 f"  <!-- {head.replace('--', '- -')}: mm, deg (rx, ry, rz: Rx Ry Rz) -->", "  <Datas>"]
        for e in entries:
            v = np.r_[e.T[:3, 3], matrix_to_xyz_euler(e.T[:3, :3])]
            keys = ("x", "y", "z", "rx", "ry", "rz")
            attrs = " ".join(f'{k}="{_f(x, 6 if k in "xyz" else 8)}"' for k, x in zip(keys, v))
            lines += [f"    <!-- {e.name}: {e.note.replace('--', '- -')} -->",
                      f'    <Data name={quoteattr(e.name)} access="public" xsi:type="array" type="tool" size="1">',
                      f'      <Value key="0" {attrs} fatherId="flange[0]" ioLink="valve1" open="0" close="0" />',
                      "    </Data>"]
        return "\n".join(lines + extra + ["  </Datas>", "</Database>", ""])
    lines = [f"# {head}: m, rotation vector (rad)"]
    for e in entries:
        pose = T_to_pose(e.T)
        lines += [f"# {e.name}: {e.note}",
                  f"{e.name} = p[{', '.join(_f(x, 9 if k < 3 else 10) for k, x in enumerate(pose))}]"]
    lines.append(f"set_tcp({entries[-1].name})")
    return "\n".join(lines + extra + [""])


def write_tooldata(dialect: str, path: str | Path, entries: list[ToolEntry], source: str,
                   world: WorldEntry | None = None) -> None:
    """Write :func:`tooldata_text` to ``path`` (ASCII-safe text: UTF-8, the dialect's line ends)."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(tooldata_text(dialect, entries, source, world))
