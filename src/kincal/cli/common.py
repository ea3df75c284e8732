"""Helpers the command modules share: the consoles, messages, robot and joint-file loading, option types.

Every command reads degrees at the edge and works in rad / mm inside. Errors caused by the
user's input print one line (file, line, column, what to do) and exit with status 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import click

from ..errors import KincalInputError
from .output import Console, Table, escape
from .values import LENGTH_LIMIT_MM, number_list

__all__ = ["ANGLE_UNIT", "CHAIN", "CONVENTION", "FLOOR", "FRAME", "KEEP_OUT", "TOOL_ORIENTATION", "LibraryChoice",
           "Table", "check_limits", "console", "err_console", "escape", "fail", "load_any_model", "load_robot",
           "model_table", "note", "one_line", "arm_space_text", "parse_arm_space", "parse_box", "parse_floor",
           "parse_payload", "parse_region", "read_joint_file", "replaced", "say", "warn", "write_pose_file"]

# numpy, rich and the command modules' own dependencies are imported where they are used, not
# here: `kincal --help` and a command's start-up would otherwise pay for all of them (see
# tests/cli/test_startup.py and benchmarks/bench_startup.py). Output that is not a terminal is written
# without rich altogether (kincal.cli.output, docs/cli-output.md).


console = Console()
err_console = Console(stderr=True)


def fail(msg: str) -> None:
    """Stop the command with the input error ``msg`` (one ``kincal: error:`` line, exit status 2)."""
    raise KincalInputError(msg)


def one_line(text: str) -> str:
    """``text`` with every run of white space (line breaks included) made one space."""
    return " ".join(str(text).split())


def warn(msg: str) -> None:
    """One ``warning:`` line on stderr, never wrapped (rich would break long lines at the width)."""
    err_console.print(f"[yellow]warning:[/yellow] {escape(one_line(msg))}", soft_wrap=True, highlight=False)


def note(msg: str) -> None:
    """One ``note:`` line on stderr (information, not a fault), never wrapped."""
    err_console.print(f"note: {escape(one_line(msg))}", soft_wrap=True, highlight=False)


def quality_gate(warnings, output: str, strict: bool, accept_bad_fit: bool) -> None:
    """Print a fit's quality ``warnings`` (one ``warning:`` line each) and stop before ``output`` is
    written when ``--strict`` is given and there are any, or when one says kincal does not trust the
    fit (:func:`kincal.calibration.quality.untrusted`) without ``--accept-bad-fit``.

    Raises
    ------
    StrictQualityError
        Raised inside the command's ``Outputs`` block, so nothing is published (exit 3).
    """
    from ..calibration.quality import untrusted
    from ..errors import StrictQualityError

    for w in warnings:
        warn(str(w))
    if strict and warnings:
        raise StrictQualityError(f"--strict: {len(warnings)} fit-quality warning(s); {output} not written")
    bad = untrusted(warnings)
    if bad and not accept_bad_fit:
        codes = ", ".join(dict.fromkeys(w.code for w in bad))
        raise StrictQualityError(f"kincal does not trust this fit ({codes}: a wrong input, see the warnings above); "
                                 f"{output} not written — fix the input, or add --accept-bad-fit to write it anyway")


def say(text: str, markup: bool = True) -> None:
    """Print one of kincal's own messages on stdout, without rich's repr highlighting: kincal's
    numbers need no colouring, and the highlighter's dozen regular expressions, compiled on first
    use, cost a short command several milliseconds. ``markup=False`` for a line that carries a
    file name and no markup (a name like ``cal[x].json`` must print as it is)."""
    console.print(text, highlight=False, markup=markup)


def load_robot(spec: str, chain: str | None = None):
    """The robot of a built-in name, a robot file, a URDF (``chain``: its ``BASE:TIP``) or a CAL.json
    (:func:`kincal.io.robot_spec.robot_from_spec`, imported on first use)."""
    from ..io.robot_spec import robot_from_spec

    return robot_from_spec(spec, chain)


def _fmt_value(value: float, unit: str) -> tuple[str, str]:
    """A value for a human-facing table: angles in degrees, lengths in mm (one unit per quantity)."""
    import numpy as np

    v, unit = (np.rad2deg(value), "deg") if unit == "rad" else (value, unit)
    text = f"{v:.6f}"
    return (text[1:] if text.startswith("-") and float(text) == 0.0 else text), unit


def model_table(model, title: str, undetermined: tuple[str, ...] = ()) -> Table:
    t = Table(title=title)
    for col in ("parameter", "value", "unit"):
        t.add_column(col, justify="right" if col == "value" else "left")
    for name, value, unit in model.table():
        if name in undetermined:
            t.add_row(name, "not determined", "")
        else:
            t.add_row(name, *_fmt_value(value, unit))
    return t


#: Robot-file parameters that position-only data leave undetermined (the target's orientation in the flange).
TOOL_ORIENTATION = ("tool.roll", "tool.pitch", "tool.yaw")


def parse_payload(text, cal, source) -> float | None:
    """``--payload`` (a mass with its unit, e.g. ``1.2kg``) → kg, or None without one.

    Only a CAL.json (``cal`` not None) takes one: for a robot file the option is an input error
    naming ``source``.
    """
    if text is None:
        return None
    from ..calibration.compliance import parse_mass

    kg = parse_mass(text)
    if cal is None:
        raise KincalInputError("--payload needs a CAL.json calibrated with --compliance", file=source, key="--payload",
                               hint="drop --payload")
    return kg


def check_limits(robot, q, rows, file):
    """Warn (one line, naming ``file``'s first offending line and column) when controller joints ``q``
    (rad / mm, one row per pose; ``rows``: their file lines) lie outside ``robot``'s joint limits."""
    outside = robot.limit_violation(q)
    if outside is not None:
        i, j, n_out, text, hint = outside
        warn(f"{file}, line {rows[i]}, column q{j + 1}: {text} ({n_out} row(s) outside limits) — {hint}")


class LibraryChoice(click.Choice):
    """A ``click.Choice`` over names the library defines (e.g. ``kincal.calibration.calibrate.METHODS``),
    read when click first needs them — to parse the option or print the command's help — so that
    ``kincal --help`` and the commands without the option do not import the module (and numpy).

    Parameters
    ----------
    names : callable
        Returns the names, in the order the help lists them (a tuple, or a dict whose keys they are).
    """

    def __init__(self, names: Callable[[], Iterable[str]]):
        self._names_of = names
        self._names: tuple[str, ...] | None = None
        self.case_sensitive = True

    @property
    def choices(self) -> tuple[str, ...]:
        if self._names is None:
            self._names = tuple(self._names_of())
        return self._names


def _conventions():
    from ..kinematics.models import CONVENTIONS

    return CONVENTIONS


#: The model conventions (``kincal.kinematics.models.CONVENTIONS``) as a click type.
CONVENTION = LibraryChoice(_conventions)

#: Where a command's poses are given: the robot's base frame or, with a CAL.json, the tracker's.
FRAME = click.Choice(["base", "tracker", "world"])

#: ``--chain BASE_LINK:TIP_LINK`` of a URDF robot (``FILE.urdf#BASE:TIP`` does the same in any robot argument).
CHAIN = click.option("--chain", default=None, metavar="BASE:TIP",
                     help="for a URDF robot: the chain from link BASE to link TIP (default: the URDF's only "
                          "chain with moving joints)")

def _set_xacro_args(ctx, param, value):
    """Expand the command's xacro robots with ``--xacro-arg``s, for the command's duration."""
    if not value:
        return
    from ..io.urdf import parse_xacro_args, xacro_arguments

    try:
        args = parse_xacro_args(value)
    except KincalInputError as exc:
        raise click.BadParameter(exc.message.removeprefix("--xacro-arg "), ctx=ctx, param=param) from None
    ctx.with_resource(xacro_arguments(args))


#: ``--xacro-arg NAME:=VALUE`` (repeatable): a ``.urdf.xacro`` robot's arguments, as xacro's command line takes them.
XACRO_ARG = click.option("--xacro-arg", "xacro_arg", multiple=True, metavar="NAME:=VALUE", expose_value=False,
                         callback=_set_xacro_args,
                         help="for a .xacro robot: an argument of the xacro, e.g. ur_type:=ur5e (repeatable)")

# (No public constant lists the joint-file angle units yet: kincal.io.measurements keeps them private.)
#: --floor and --keep-out: where the arm may be, for every command that chooses poses (plan,
#: iso9283 plan, simulate); parsed by :func:`parse_arm_space`.
FLOOR = click.option("--floor", default="0", show_default=True,
                     help="floor height Z in mm (robot base frame) that the arm's joint points, flange and target "
                          "stay above, or 'off'; 0 is the base plane (the foot of the built-in arms)")
KEEP_OUT = click.option("--keep-out", "keep_out", multiple=True, metavar="BOX",
                        help="box:X0,Y0,Z0,X1,Y1,Z1 (or cube:CX,CY,CZ,SIDE) in mm, robot base frame, that no joint "
                             "point or link of the arm may enter (repeatable); keep a margin for the links' thickness")
ANGLE_UNIT = click.option("--angle-unit", type=click.Choice(["deg", "rad"]), default="deg", show_default=True,
                           help="unit of the revolute q columns (degree columns that look like radians are refused)")


def replaced(out) -> str:
    """``" (replaced)"`` when the command's single output (an :class:`~kincal.io.outputs.Outputs`) replaced
    an existing file, else ``""``."""
    return " (replaced)" if any(was for _, was in out.published) else ""


def read_joint_file(path, model, angle_unit, robot=None):
    """Joint values of JOINTS.csv for `model` (count and types checked, radians detected): (q rad/mm, lines).

    With ``robot``, columns named ``q_<joint name>`` are read too (:func:`kincal.io.columns.robot_joint_names`)."""
    from ..io.columns import robot_joint_names
    from ..io.measurements import read_joints

    return read_joints(path, n_joints=model.n_joints, joint_types=model.joint_types, angle_unit=angle_unit,
                       joint_names=None if robot is None else robot_joint_names(robot))


def write_pose_file(output, q, T, joint_types, position_only: bool, angle_unit: str = "deg", extra=None) -> str:
    """Write poses and describe the columns; without a determined orientation only q…, x, y, z are written.

    ``extra``: further named columns (e.g. the predicted σ of ``predict --uncertainty``)."""
    from ..io.measurements import write_joints, write_measurements, write_poses
    from ..measurements import Measurements

    if position_only:
        if extra:
            p = T[:, :3, 3]
            columns = write_joints(output, q, joint_types, extra={"x": p[:, 0], "y": p[:, 1], "z": p[:, 2], **extra},
                                   angle_unit=angle_unit)
        else:
            columns = write_measurements(output, Measurements(q=q, position=T[:, :3, 3], joint_types=joint_types),
                                         angle_unit=angle_unit)
        return (f"{columns}; position columns only: a position-only calibration does not determine the "
                "target's orientation")
    return write_poses(output, q, T, joint_types=joint_types, angle_unit=angle_unit, extra=extra)


def load_any_model(spec: str, chain: str | None = None):
    """Resolve a robot argument: returns ``(robot, calibration)``.

    A CAL.json gives its calibrated robot (``None`` without a rigid base) and the
    :class:`~kincal.calibration.result.Calibration`; a built-in name or robot file gives ``(robot, None)``.
    """
    from ..io.calfile import calibration_if_file
    from ..io.urdf import is_urdf_spec

    cal = None if is_urdf_spec(spec) else calibration_if_file(spec)
    if cal is not None:
        return cal.robot, cal
    return load_robot(spec, chain), None


def parse_region(spec: str | None, boxes=None, option: str = "--region"):
    """``--region`` (or ``option``): ``cube:CX,CY,CZ,SIDE``, ``box:X0,Y0,Z0,X1,Y1,Z1`` (two opposite
    corners; mm, base frame) or a named box; the named boxes and the default are the paper's, or
    those of ``boxes``, an arm's :func:`kincal.sim.workspace.experiment_regions` (the paper's on the TX60)."""
    from ..robots.workspace import paper_cube, paper_regions

    if boxes is not None and (spec is None or spec in boxes.regions):
        return boxes.cube if spec is None else boxes.regions[spec]
    if spec is None:
        return paper_cube()
    if spec in paper_regions():
        return paper_regions()[spec]
    kind = spec.partition(":")[0]
    if kind not in ("cube", "box") or not spec.partition(":")[2]:
        names = boxes.regions if boxes is not None else paper_regions()
        raise KincalInputError(f"{option} {spec!r}: expected cube:CX,CY,CZ,SIDE or box:X0,Y0,Z0,X1,Y1,Z1 (mm) or "
                               f"one of {', '.join(names)}")
    return parse_box(spec, option)


def parse_box(spec: str, option: str):
    """``cube:CX,CY,CZ,SIDE`` or ``box:X0,Y0,Z0,X1,Y1,Z1`` (mm, base frame) → a
    :class:`~kincal.robots.workspace.Region`; anything else is an input error naming ``option``."""
    from ..robots.workspace import Region

    kind, _, rest = spec.partition(":")
    if kind == "cube" and rest:
        cx, cy, cz, side = number_list(rest, 4, option, (LENGTH_LIMIT_MM, "mm"), example="cube:500,0,500,400")
        if side <= 0.0:
            raise KincalInputError(f"{option} {spec!r}: the side must be > 0 mm",
                                   hint="give CX,CY,CZ,SIDE in mm, base frame")
        return Region(centre=(float(cx), float(cy), float(cz)), side=float(side))
    if kind == "box" and rest:
        v = number_list(rest, 6, option, (LENGTH_LIMIT_MM, "mm"), example="box:300,-400,0,900,400,600")
        try:
            return Region.from_corners(v[:3], v[3:])
        except ValueError as e:
            raise KincalInputError(f"{option} {spec!r}: {e}",
                                   hint="give two opposite corners X0,Y0,Z0,X1,Y1,Z1 in mm, base frame") from None
    raise KincalInputError(f"{option} {spec!r}: expected box:X0,Y0,Z0,X1,Y1,Z1 or cube:CX,CY,CZ,SIDE (mm, base frame)")


def parse_arm_space(floor: str, keep_out) -> tuple[float | None, tuple]:
    """``--floor`` and ``--keep-out`` → (floor mm or None, keep-out boxes)."""
    return parse_floor(floor), tuple(parse_box(b, "--keep-out") for b in keep_out)


def arm_space_text(floor_mm: float | None, keep_out) -> str:
    """``", above the floor z = 0 mm, clear of 1 keep-out box(es)"``: what the poses were kept to."""
    text = f", above the floor z = {floor_mm:g} mm" if floor_mm is not None else ", no floor"
    return text + (f", clear of {len(keep_out)} keep-out box(es)" if keep_out else "")


def parse_floor(spec: str, option: str = "--floor") -> float | None:
    """``--floor``: a height in mm (base frame) or ``off`` → mm or None."""
    if spec.strip().lower() in ("off", "none"):
        return None
    try:
        z = float(spec)
    except ValueError:
        z = math.nan
    if not math.isfinite(z) or abs(z) > LENGTH_LIMIT_MM:
        raise KincalInputError(f"{option} {spec!r}: expected a height in mm (robot base frame) or 'off'",
                               hint=f"e.g. {option} 0 (the base plane), {option} -500 (a pedestal), {option} off")
    return z
