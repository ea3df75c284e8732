"""The files of ``examples/krl_cell/`` and ``examples/fanuc_cell/``: two-tool cells with their frames.

Each is made from joint readings of the nominal arm (seeded), written the way the controller keeps
them: the program's numbers in the move's base / user frame, for the move's tool, with the
configuration of those joints (KUKA S / T, FANUC CONFIG). Orientations by scipy's Rotation (KUKA
A, B, C and FANUC W, P, R: ``Rz · Ry · Rx``, intrinsic Z-Y'-X''). ``tests/io/test_program_cells.py``
checks the committed files against :func:`krl_cell` / :func:`fanuc_cell` and filters them on the
twin's true arm.

Regenerate: ``python -m tests.io.cell_examples``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from kincal.io.programs.fanuc_tp import tp_config, world_frame
from kincal.io.programs.krl import status_turn
from kincal.robots import load_robot
from kincal.robots.flange import controller_flange, fanuc_faceplate


def _T(zyx_deg, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = Rotation.from_euler("ZYX", zyx_deg, degrees=True).as_matrix(), p
    return T


def _zyx(T):
    return Rotation.from_matrix(T[:3, :3]).as_euler("ZYX", degrees=True)


def _joints(robot, n, seed, centre_deg):
    """n controller joint readings (rad) around ``centre_deg``, the wrist kept off its singularity."""
    rng = np.random.default_rng(seed)
    q = np.deg2rad(np.asarray(centre_deg, float) + rng.uniform(-20.0, 20.0, (n, 6)))
    return np.clip(q, robot.limits[:, 0] * 0.9, robot.limits[:, 1] * 0.9)


def _flange(robot, q):
    """base_T_model-flange of controller joints q (N, 6)."""
    return robot.model.with_frames(tool=np.eye(4)).fk(robot.to_model_joints(q))


# -- KUKA KR 6 R900: $config.dat with TOOL_DATA[1..2], BASE_DATA[1..2] ------------------------------

KRL_ROBOT = "kuka-kr6-r900"
KRL_TOOLS = {1: ((0.0, 0.0, 0.0), (0.0, 0.0, 160.0)),           # A, B, C (deg); X, Y, Z (mm): a spindle
             2: ((30.0, 25.0, 0.0), (40.0, -20.0, 130.0))}       # a gripper tilted 25°
KRL_BASES = {1: ((90.0, 0.0, 0.0), (450.0, -200.0, 120.0)),       # a table
             2: ((-15.0, 0.0, 5.0), (300.0, 350.0, 200.0))}       # a fixture, slightly tilted


def krl_cell():
    """``{file name: text}`` of the KRL cell."""
    robot = load_robot(KRL_ROBOT)
    flange = controller_flange(robot)
    q = _joints(robot, 6, 7, [0.0, -80.0, 90.0, 0.0, 50.0, 0.0])
    q[:, 0] = np.deg2rad([-30.0, -25.0, -20.0, 35.0, 40.0, 10.0])  # the table on the right, the fixture on the left
    moves = [(1, 1), (1, 1), (1, 1), (2, 2), (2, 2), (2, 0)]  # (tool, base) of each move; base 0: $WORLD
    s, t = status_turn(robot, q)
    F = _flange(robot, q)
    decl = []
    for k, (tool, base) in enumerate(moves):
        B = np.eye(4) if base == 0 else _T(*KRL_BASES[base])
        E = np.linalg.inv(B) @ F[k] @ flange @ _T(*KRL_TOOLS[tool])
        abc = _zyx(E)
        decl.append("DECL E6POS XP{}={{X {:.3f},Y {:.3f},Z {:.3f},A {:.4f},B {:.4f},C {:.4f},S {},T {},"
                    "E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}}".format(k + 1, *E[:3, 3], *abc, s[k], t[k]))
    dat = ["&ACCESS RVP", "&REL 1", "DEFDAT  CELL", ";kincal sample: a two-tool cell, tools and bases in $config.dat",
           "DECL E6AXIS XHOME={A1 0.0,A2 -90.0,A3 90.0,A4 0.0,A5 30.0,A6 0.0,E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,"
           "E6 0.0}", *decl, "ENDDAT"]
    src = ["&ACCESS RVP", "&REL 1", "DEF CELL( )", "  ; spindle on the table", "  BAS(#TOOL, 1)", "  PTP XHOME",
           "  BAS(#BASE, 1)", "  PTP XP1", "  LIN XP2", "  LIN XP3", "  ; gripper on the fixture, then place",
           "  $TOOL = TOOL_DATA[2]", "  $BASE = BASE_DATA[2]", "  PTP XP4", "  LIN XP5", "  $BASE = $NULLFRAME",
           "  LIN XP6", "  $TOOL = TOOL_DATA[1]", "  PTP XHOME", "END"]
    cfg = ["&ACCESS RVO", "DEFDAT  $CONFIG PUBLIC", ";kincal sample: the cell's tools and bases",
           "DECL FRAME TOOL_DATA[16]", "DECL FRAME BASE_DATA[32]"]
    for kind, data in (("TOOL", KRL_TOOLS), ("BASE", KRL_BASES)):
        for n, (abc, p) in data.items():
            cfg.append("{}_DATA[{}]={{X {:.3f},Y {:.3f},Z {:.3f},A {:.4f},B {:.4f},C {:.4f}}}".format(kind, n, *p, *abc))
    cfg.append("ENDDAT")
    return {"cell.src": "\r\n".join(src) + "\r\n", "cell.dat": "\r\n".join(dat) + "\r\n",
            "$config.dat": "\r\n".join(cfg) + "\r\n"}


# -- FANUC R-2000iC/165F: UTOOL 1..2, UFRAME 1..2 (a CSV each, and the same in SYSFRAME.VA) ----------

FANUC_ROBOT = "fanuc-r2000ic-165f"
FANUC_TOOLS = {1: ((0.0, 0.0, 0.0), (0.0, 0.0, 350.0)),           # R, P, W (deg); X, Y, Z (mm): a weld gun
               2: ((0.0, -30.0, 0.0), (120.0, 0.0, 280.0))}        # a gripper tilted 30°
FANUC_FRAMES = {1: ((20.0, 0.0, 0.0), (1500.0, -600.0, -300.0)),    # user frames in FANUC's world
                2: ((-90.0, 0.0, 2.0), (1300.0, 900.0, -200.0))}

_LS_HEAD = """/PROG  TWO_TOOL_CELL
/ATTR
OWNER\t\t= MNEDITOR;
COMMENT\t\t= "kincal two-tool cell";
PROG_SIZE\t= 1500;
CREATE\t\t= DATE 26-12-22  TIME 10:00:00;
MODIFIED\t= DATE 26-12-22  TIME 10:00:00;
FILE_NAME\t= ;
VERSION\t\t= 0;
LINE_COUNT\t= 13;
MEMORY_SIZE\t= 1800;
PROTECT\t\t= READ_WRITE;
TCD:  STACK_SIZE\t= 0,
      TASK_PRIORITY\t= 50,
      TIME_SLICE\t= 0,
      BUSY_LAMP_OFF\t= 0,
      ABORT_REQUEST\t= 0,
      PAUSE_REQUEST\t= 0;
DEFAULT_GROUP\t= 1,*,*,*,*;
CONTROL_CODE\t= 00000000 00000000;
"""


def _va_position(g, n, T):
    wpr = _zyx(T)[::-1]
    return [f"    [{g},{n}] = ", f"  Group: {g}   Config: N D B, 0, 0, 0",
            "  X: {:9.3f}   Y: {:9.3f}   Z: {:9.3f}".format(*T[:3, 3]),
            "  W: {:9.3f}   P: {:9.3f}   R: {:9.3f}".format(*wpr)]


def fanuc_cell():
    """``{file name: text}`` of the FANUC cell."""
    robot = load_robot(FANUC_ROBOT)
    face, world = fanuc_faceplate(robot), world_frame(robot)
    q = _joints(robot, 6, 9, [0.0, 10.0, -10.0, 0.0, -50.0, 0.0])
    q[:, 0] = np.deg2rad([-25.0, -20.0, -15.0, 35.0, 30.0, 5.0])
    moves = [(1, 1), (1, 1), (1, 1), (2, 2), (2, 2), (2, 0)]  # (UT, UF)
    flip, up, front, turns = tp_config(robot, q)
    F = _flange(robot, q)
    pos = []
    for k, (ut, uf) in enumerate(moves):
        U = np.eye(4) if uf == 0 else _T(*FANUC_FRAMES[uf])
        P = np.linalg.inv(U) @ np.linalg.inv(world) @ F[k] @ face @ _T(*FANUC_TOOLS[ut])
        w, p, r = _zyx(P)[::-1]
        conf = "{} {} {}, {}, {}, {}".format("F" if flip[k] else "N", "U" if up[k] else "D", "T" if front[k] else "B",
                                             *turns[k])
        pos += [f"P[{k + 1}]{{", "   GP1:", f"\tUF : {uf}, UT : {ut},\t\tCONFIG : '{conf}',",
                "\tX = {:9.3f}  mm,\tY = {:9.3f}  mm,\tZ = {:9.3f}  mm,".format(*P[:3, 3]),
                f"\tW = {w:9.3f} deg,\tP = {p:9.3f} deg,\tR = {r:9.3f} deg", "};"]
    mn = ["/MN", "   1:  UFRAME_NUM=1 ;", "   2:  UTOOL_NUM=1 ;", "   3:J P[1] 100% FINE    ;",
          "   4:L P[2] 500mm/sec CNT50    ;", "   5:L P[3] 500mm/sec FINE    ;", "   6:  UFRAME_NUM=2 ;",
          "   7:  UTOOL_NUM=2 ;", "   8:J P[4] 100% FINE    ;", "   9:L P[5] 200mm/sec FINE    ;",
          "  10:  UFRAME_NUM=0 ;", "  11:L P[6] 500mm/sec FINE    ;", "/POS"]
    files = {"two_tool_cell.ls": _LS_HEAD + "\n".join(mn + pos + ["/END"]) + "\n"}
    for name, data in (("utool.csv", FANUC_TOOLS), ("uframe.csv", FANUC_FRAMES)):
        files[name] = "name,x,y,z,w,p,r\n" + "".join(
            "{},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f},{:.3f}\n".format(n, *p, *rpw[::-1]) for n, (rpw, p) in data.items())
    va = []
    for var, data in (("$MNUFRAME", FANUC_FRAMES), ("$MNUTOOL", FANUC_TOOLS)):
        va.append(f"[*SYSTEM*]{var}  Storage: SHADOW  Access: RW  : ARRAY[1,5] OF POSITION")
        for n in range(1, 6):
            va += _va_position(1, n, _T(*data[n]) if n in data else np.eye(4))
        va.append("")
        va += [f"[*SYSTEM*]{var}NUM  Storage: SHADOW  Access: RW  : ARRAY[1] OF BYTE", "  [1] = 1", ""]
    files["SYSFRAME.VA"] = "\n".join(va)
    return files


if __name__ == "__main__":
    from tests import paths

    for folder, files in (("krl_cell", krl_cell()), ("fanuc_cell", fanuc_cell())):
        for name, text in files.items():
            (paths.EXAMPLES / folder / name).write_bytes(text.encode("ascii"))
