"""``kincal filter``: rewrite a robot program with every target compensated."""

from __future__ import annotations

from typing import TYPE_CHECKING

import click

from ..io.outputs import Outputs
from .app import cli
from .common import console
from .common import replaced as _replaced

if TYPE_CHECKING:
    import numpy as np


class _DialectChoice(click.Choice):
    """``click.Choice`` of the registered program dialects (:data:`kincal.io.programs.DIALECTS`).

    Read when click needs them (``--dialect`` given, ``--help``), not when the command is defined:
    the registry's entries bring numpy and the parsers, which ``kincal`` does not load to start.
    """

    def __init__(self):
        super().__init__((), case_sensitive=True)

    @property
    def choices(self) -> tuple[str, ...]:
        from ..io.programs import DIALECTS

        return tuple(DIALECTS)

    @choices.setter
    def choices(self, _value) -> None:
        pass  # click.Choice.__init__ stores its argument; the registry is the only source


class _DialectOption(click.Option):
    """``--dialect``, whose help names each registered dialect with the extensions that imply it (read as
    :class:`_DialectChoice` reads the names)."""

    @property
    def help(self) -> str:
        from ..io.programs import DIALECTS

        implied = ", ".join(f"{'/'.join(d.extensions)} {d.title}" for d in DIALECTS.values())
        return f"program language (default: from the extension: {implied})"

    @help.setter
    def help(self, _value) -> None:
        pass  # click.Parameter.__init__ stores the help= argument; the registry is the only source


def _default_tool(spec: str | None, calibration) -> np.ndarray | None:
    """``--tool`` as a TCP in the controller's flange frame (mm), interpreted as ``kincal compensate`` does."""
    import numpy as np

    from ..compensation.targets import parse_tool
    from ..robots.flange import tool_flange

    if spec is None:
        return None
    try:
        model_T_ctrl = tool_flange(calibration.nominal_robot)
    except ValueError:
        model_T_ctrl = np.eye(4)  # parse_tool names the problem (below) unless the spec needs no flange frame
    return np.linalg.inv(model_T_ctrl) @ parse_tool(calibration, spec)


def _pulses(spec: str | None) -> tuple[float, ...] | None:
    """``--pulses-per-degree S,L,U,R,B,T``: six non-zero numbers (a negative one: the axis counts the other way)."""
    if spec is None:
        return None
    try:
        values = tuple(float(v) for v in spec.split(","))
    except ValueError:
        values = ()
    if len(values) != 6 or not all(v != 0 and abs(v) < 1e9 for v in values):
        from ..errors import KincalInputError

        raise KincalInputError(f"--pulses-per-degree {spec!r}: expected six non-zero numbers S,L,U,R,B,T",
                               hint="the controller's pulses per degree of each axis")
    return values


@cli.command("filter")
@click.argument("cal", type=click.Path(dir_okay=False))
@click.argument("program", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="the filtered program to write")
@click.option("--dialect", cls=_DialectOption, type=_DialectChoice(), default=None)
@click.option("--tool", "tool_spec", default=None, metavar="X,Y,Z,ROLL,PITCH,YAW|flange|target",
              help="TCP (mm, deg, in the controller's flange frame; 'target': the calibrated target) for moves "
                   "whose tool has no values in the program; default: such moves are refused")
@click.option("--tools", "tools_file", default=None, type=click.Path(dir_okay=False), metavar="FILE",
              help="the controller's tools: a RAPID module (user.sys) with tooldata, a KRL $config.dat with "
                   "TOOL_DATA[n], or a CSV name,x,y,z + qw,qx,qy,qz | a,b,c | w,p,r (see docs/programs.md)")
@click.option("--frames", "frames_file", default=None, type=click.Path(dir_okay=False), metavar="FILE",
              help="the controller's work objects / bases / user frames: RAPID wobjdata, KRL BASE_DATA[n] or a CSV "
                   "as --tools")
@click.option("--pulses-per-degree", "pulses_per_degree", default=None, metavar="S,L,U,R,B,T",
              help="Yaskawa INFORM (.jbi): the controller's pulses per degree of each axis (its parameters), "
                   "which pulse positions C0000=... need")
@click.option("--frame", type=click.Choice(["base", "world"]), default="base", show_default=True,
              help="the controller's world frame, in which the program's targets and work objects / bases are "
                   "stated: the robot's base, or the cell's world (a calibration with --world-points; the "
                   "controller's base frame set to world_T_base: RAPID, KRL)")
def filter_cmd(cal, program, output, dialect, tool_spec, tools_file, frames_file, pulses_per_degree, frame):
    """Compensate every Cartesian and joint target of PROGRAM with the calibration CAL.json.

    Only the numbers of the targets change; every other byte of the file stays. Targets are taken
    with the tool and work object / base / TCP the program moves them with (see docs/programs.md):
    declared in the program, or, for RAPID, KRL and FANUC TP, in the controller's files given with
    --tools / --frames (each move its own tool and frame).

    Exit status: 0 every target compensated; 3 some could not be (left unchanged and listed);
    2 bad input, or a target in a frame kincal cannot evaluate (nothing written).

    --frame world: the program is stated in the cell's world frame (docs/world-frame.md), the
    controller's base frame set to the calibration's world_T_base ('kincal export --format tooldata
    --frame world' writes it as the controller takes it).
    """
    import numpy as np

    from ..compensation.targets import compensation_robots
    from ..io.calfile import load_calibration
    from ..io.programs import (
        CalibrationCompensator,
        companion_of,
        dialect_of,
        filter_program,
        load_cell,
        parse_program,
        program_root_T_base,
        read_program,
    )

    d = dialect_of(program, dialect)
    comp_path = companion_of(program, d)
    with Outputs(inputs=[cal, program, comp_path, tools_file, frames_file]) as out:
        dest = out.file(output, option="-o")
        calibration = load_calibration(cal)
        compensation_robots(calibration)
        root_T_base = program_root_T_base(calibration, d, frame, program)
        text, encoding = read_program(program)
        companion = (read_program(comp_path)[0], str(comp_path)) if comp_path is not None else None
        cell = load_cell(tools_file, frames_file)
        parsed = parse_program(text, d, calibration.nominal_robot, program, companion=companion,
                               default_tool=_default_tool(tool_spec, calibration), cell=cell,
                               options={"pulses_per_degree": _pulses(pulses_per_degree)})
        res = filter_program(text, parsed, CalibrationCompensator(calibration, root_T_base=root_T_base))
        with open(dest, "w", encoding=encoding, newline="") as fh:
            fh.write(res.text)
    for kind in ("cartesian", "joint"):
        most = res.largest_change(kind)
        largest = ""
        if most is not None and most.status == "ok":
            size = f"{most.change:.3f} mm" if kind == "cartesian" else f"{np.rad2deg(most.change):.4f} deg"
            largest = f"; largest change {size} ({most.name or 'inline target'}, line {most.line})"
        console.print(f"{kind} targets: {res.count(kind)} found, {res.count(kind, 'ok')} compensated, "
                      f"{res.count(kind, 'unchanged')} unchanged (compensation below the written precision), "
                      f"{sum(t.kind == kind for t in res.flagged)} flagged{largest}", markup=False, soft_wrap=True)
    for t in res.flagged:
        console.print(f"  flagged: {program} line {t.line}: {t.name or 'inline target'}: {t.status}",
                      markup=False, soft_wrap=True)
    for w in res.warnings:
        console.print(f"  warning: {w}", markup=False, soft_wrap=True)
    console.print(f"{'replaced' if _replaced(out) else 'wrote'} {output}", markup=False, soft_wrap=True)
    return 3 if res.flagged else 0
