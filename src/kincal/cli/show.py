"""``kincal robots`` (the built-in arms) and ``kincal show`` (a robot's or a calibration's tables)."""

from __future__ import annotations

import click

from .app import cli
from .common import (
    CHAIN,
    TOOL_ORIENTATION,
    XACRO_ARG,
    Table,
    console,
    escape,
    load_any_model,
    model_table,
)

__all__ = ["robots_cmd", "show_cmd"]


@cli.command("robots")
def robots_cmd():
    """List the built-in robots."""
    from ..robots.builtin import summaries  # the files' top-level keys: no numpy, no models

    t = Table("name", "convention", "joints", "description")
    for r in summaries():
        t.add_row(r.name, r.convention, str(r.n_joints), r.description)
    console.print(t)


def _parameter_table(rows: list[dict], title: str) -> Table:
    """The identification's rows: one per error coordinate (the names ``calibrate --fix`` takes)."""
    import numpy as np

    t = Table(title=title)
    for col in ("coordinate", "value of", "nominal", "identified", "change", "std", "unit", "status"):
        t.add_column(col, justify="right" if col in ("nominal", "identified", "change", "std") else "left")
    for r in rows:
        unit = r["unit"]
        scale = np.rad2deg(1.0) if unit == "rad" else 1.0
        shown = "deg" if unit == "rad" else unit
        cells = [f"{r[k] * scale:.6f}" if r.get(k) is not None else "—" for k in ("nominal", "identified")]
        change = f"{r['change'] * scale:+.6f}" if r.get("change") is not None else "—"
        std = f"{r['std'] * scale:.2g}" if r.get("std") is not None else "—"
        if r["status"] == "undetermined":
            cells, change = ["not determined"] * 2, "—"
        t.add_row(r["name"], r.get("value_of", ""), *cells, change, std, shown, r["status"])
    return t


@cli.command("show")
@click.argument("robot")
@CHAIN
@XACRO_ARG
def show_cmd(robot, chain):
    """Show ROBOT's parameter table in its own convention (built-in name, robot file, URDF or CAL.json)."""
    import numpy as np

    from ..io.calfile import tree_summary_if_file

    tree = None if chain is not None else tree_summary_if_file(robot)
    if tree is not None:  # a kinematic tree's OUT.json: the tree itself (its frames' files are CAL.json)
        from .tree import show_tree

        show_tree(tree, robot)
        return
    r, cal = load_any_model(robot, chain)
    undetermined = ()
    if cal is not None:
        r = cal.require_robot("show a robot table")
        console.print(f"calibration by method {cal.method} of {cal.nominal_robot.name} "
                      f"(nominal {cal.nominal_robot.model.convention}); table in the robot's base frame, "
                      "tool = flange_T_target (the measured target)")
        opts = cal.data["options"]
        if isinstance(opts.get("tree"), dict):  # one frame of a kinematic tree's fit (calibrate --frame-of)
            tr = opts["tree"]
            console.print(f"frame {tr.get('frame')} of a kinematic tree's calibration (frames "
                          f"{', '.join(map(str, tr.get('frames', [])))}; rank {tr.get('rank')} of the tree's "
                          f"complete-model count {tr.get('complete_count')})", highlight=False, markup=False)
        level = opts.get("level", "geometric")  # files before levels: the complete model
        console.print(f"calibration level: {level}" + (f"; --fix {', '.join(opts['fixed'])}" if opts["fixed"] else "")
                      + (f"; --free {', '.join(opts['free'])}" if opts.get("free") else ""), highlight=False,
                      markup=False)
        if cal.data.get("model_selection"):
            console.print(_selection_table(cal.data["model_selection"]))
        if cal.position_only:
            undetermined = TOOL_ORIENTATION
            console.print("[yellow]position-only calibration:[/yellow] the target's orientation in the flange "
                          "(tool roll/pitch/yaw) is not determined by the data")
    console.print(f"[bold]{r.name}[/bold] — {escape(r.description)}")  # (free text of the robot file)
    console.print(f"convention: {r.model.convention}; joints: {', '.join(r.joint_names)}")
    lim = Table("joint", "type", "lower", "upper", "unit", title="joint limits")
    for i, nm in enumerate(r.joint_names):
        rev = r.model.joint_types[i] == "R"
        lo, hi = (np.rad2deg(r.limits[i]) if rev else r.limits[i])
        lim.add_row(nm, "revolute" if rev else "prismatic", f"{lo:.3f}", f"{hi:.3f}", "deg" if rev else "mm")
    console.print(lim)
    if not r.controller.is_identity:
        console.print(_controller_table(r))
    console.print(model_table(r.model, f"{r.name} ({r.model.convention})", undetermined))
    if cal is not None:
        fr = Table("frame", "x", "y", "z", "roll", "pitch", "yaw", title="rig frames (mm, deg)")
        for name, f in cal.data["frames"].items():
            rpy = f["rpy_deg"]
            fr.add_row(name, *[f"{v:.6f}" for v in f["xyz_mm"]],
                       *([f"{v:.6f}" for v in rpy] if rpy is not None else ["not determined"] * 3))
        if cal.world is not None:
            from ..kinematics.models import frame_to_xyz_rpy

            for name, T in (("world_T_tracker", cal.world.world_T_tracker), ("world_T_base", cal.world_T_base)):
                v = frame_to_xyz_rpy(T)
                fr.add_row(name, *[f"{x:.6f}" for x in v[:3]], *[f"{x:.6f}" for x in np.rad2deg(v[3:])])
        console.print(fr)
        if cal.world is not None:
            console.print(_world_table(cal.world))
        ident = cal.identified_model.convention
        console.print(_parameter_table(cal.data["parameters"],
                                       f"identified error coordinates ({ident}; the names calibrate --fix takes)"))
        if cal.instruments:
            from .observe import print_blocks, print_validation

            print_blocks(cal)
            print_validation(cal)
        if not cal.base_determined:
            console.print("[yellow]base frame not determined:[/yellow] the instruments see the arm's own geometry "
                          "only; this calibration's world is the robot's base frame (tracker_T_base = identity)")
    else:
        from ..kinematics.convert import convert

        names = convert(r.model, "zrm").error_names
        console.print(f"calibrate --fix names (the zrm identification of methods zrm-mdh and zrm; other methods: "
                      f"see CAL.json 'parameters'): {', '.join(names)}")
    if r.source:
        console.print(f"[dim]source: {escape(r.source.strip().splitlines()[0])} …[/dim]")


def _world_table(reg) -> Table:
    """The world registration's nests and quality (CAL.json ``world_T_tracker``)."""
    import numpy as np

    t = Table("nest", "world x", "world y", "world z", "σ (mm)", "residual (mm)",
              title=f"world frame from {len(reg.ids)} nests ({reg.world_points_file}): residual RMS "
                    f"{reg.rms_mm:.4f} mm, σ0 {reg.sigma0:.2f}; σ translation "
                    f"{np.linalg.norm(reg.sigma_translation_mm):.4f} mm, rotation "
                    f"{np.linalg.norm(reg.sigma_rotation_rad) * 1e3:.4f} mrad")
    for i, w, s, e in zip(reg.ids, reg.world_mm, reg.sigma_mm, reg.residuals_mm):
        t.add_row(escape(i), *[f"{v:.4f}" for v in w], f"{s:.4f}", f"{np.linalg.norm(e):.4f}")
    return t


def _selection_table(ms: dict) -> Table:
    """``--level auto``: each candidate's K-fold held-out error, the choice, and each dropped coordinate's reason."""
    t = Table("candidate", "parameters", "CV mean (mm)", "CV RMS (mm)", "± SE vs best (mm)", "",
              title=f"--level auto: {ms['k']}-fold cross-validation (seed {ms['seed']}) chose {ms['chosen']}")
    for c in ms["candidates"]:
        mark = "chosen" if c["name"] == ms["chosen"] else "" if c["contender"] else "reference"
        t.add_row(c["name"], str(c["n_parameters"]), f"{c['cv_pos_mean']:.4f}", f"{c['cv_pos_rms']:.4f}",
                  f"{c['se_vs_best']:.4f}", mark)
    by_reason: dict[str, list[str]] = {}
    for d in ms["dropped"]:  # a level's drops share one reason; the test's each have their own |t|
        by_reason.setdefault(d["reason"], []).append(d["name"])
    if by_reason:
        t.caption = "dropped: " + "; ".join(f"{', '.join(names)} ({why})" for why, names in by_reason.items())
    return t


def _controller_table(robot) -> Table:
    """q_model = coupling · (sign · q_controller) + offset, one row per model joint."""
    import numpy as np

    jm = robot.controller
    t = Table("model joint", *[f"× {n}" for n in robot.joint_names], "offset", "unit",
              title="controller joints: q_model = C · q_controller + offset (limits apply to controller values)")
    for i, nm in enumerate(robot.joint_names):
        rev = robot.model.joint_types[i] == "R"
        t.add_row(nm, *[f"{c:g}" for c in jm.C[i]], f"{np.rad2deg(jm.offset[i]) if rev else jm.offset[i]:.6g}",
                  "deg" if rev else "mm")
    return t
