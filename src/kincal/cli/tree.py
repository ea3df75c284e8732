"""``kincal calibrate`` of a kinematic tree: several files, each naming the frame of a URDF it observes.

The command (:mod:`kincal.cli.calibrate`) comes here with ``--frame-of FILE=LINK`` (or, for a URDF
robot, a file with a ``frame`` column). The files become blocks (:func:`kincal.io.tree_files.read_tree_data`),
:func:`kincal.calibration.tree.calibrate_tree` fits them in one tree, and the command writes
``-o OUT.json`` (the tree: every global coordinate once, with the frames that hold it, its σ, the
rank against the tree's complete-model count) and one CAL.json per frame, ``OUT.<frame>.json``
(that chain's calibration, for export, compensate, fk).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from ..errors import KincalInputError
from .common import Table, console, quality_gate, say

__all__ = ["analyze_tree_cmd", "frame_files", "calibrate_tree_cmd", "show_tree", "tree_outputs"]


def frame_files(robot: str | None, paths, frame_of) -> bool:
    """Whether a calibration is a tree's: ``--frame-of`` given, or a URDF robot with a file that has a
    ``frame`` column."""
    if frame_of:
        return True
    from ..io.urdf import is_urdf_spec

    if robot is None or not is_urdf_spec(robot):
        return False
    from ..io.table import read_table
    from ..io.tree_files import FRAME_COLUMN

    return any(FRAME_COLUMN in (h.strip().lower() for h in read_table(p).header) for p in paths)


def tree_outputs(output: str, frames) -> dict[str, str]:
    """The per-frame CAL.json paths next to ``output``: ``OUT.<frame>.json`` (a character a file name
    cannot hold, such as ``/`` in a namespaced link, becomes ``_``)."""
    p = Path(output)
    stem = p.name[:-5] if p.name.lower().endswith(".json") else p.name
    return {f: str(p.with_name(f"{stem}.{re.sub(r'[^A-Za-z0-9._-]', '_', f)}.json")) for f in frames}


def _read(meas, robot, frame_of, val, error_model, angle_unit, sensor_frame=(), rig_of=()):
    """The tree's files (and held-out files) as blocks (:func:`kincal.io.tree_files.read_tree_data`);
    ``sensor_frame`` the ``--sensor-frame FILE=LINK`` of relative-pose files, ``rig_of`` the
    ``--rig-of FILE=NAME`` of tracker files measured in a rig (tracker frame) of their own."""
    from ..io.tree_files import parse_frame_of, parse_rigs, parse_sensor_frames, read_tree_data
    from ..io.urdf import is_urdf_spec

    if robot is None or not is_urdf_spec(robot):
        given = "--rig-of" if rig_of and not frame_of else "--frame-of"
        raise KincalInputError(f"{given} needs --robot ROBOT.urdf (a tree is read from a URDF)", key="--robot",
                               hint="give the URDF (or .urdf.xacro) whose links the files observe")
    fo = parse_frame_of(frame_of, [*meas, *val])
    so = parse_sensor_frames(sensor_frame, [*meas, *val], fo)
    ro = parse_rigs(rig_of, [*meas, *val], so)
    data = read_tree_data(robot, meas, fo, error_model, angle_unit, sensor_of=so, rig_of=ro)
    held = read_tree_data(robot, val, fo, error_model, angle_unit, frames=data.frames, sensor_of=so,
                          rig_of=ro) if val else None
    return data, held


def analyze_tree_cmd(meas, robot, frame_of, error_model=None, angle_unit="rad", rig_of=()) -> None:
    """``kincal analyze`` of a tree: the QR's rank against the complete-model count, the shared coordinates."""
    from ..calibration.tree import analyze_tree

    data, _ = _read(meas, robot, frame_of, (), error_model, angle_unit, rig_of=rig_of)
    a = analyze_tree(data.robots, data.frames, data.blocks, data.block_frames, sources=data.sources,
                     rigs=data.rigs)
    say(f"[bold]tree[/bold] of {robot}: {len(a['frames'])} frames ({', '.join(a['frames'])}), {a['unknowns']} "
        f"coordinates ({len(a['shared'])} shared), {a['n_rows']} rows from {len(data.blocks)} file(s)")
    say(a["summary"], markup=False)
    ok = a["rank"] == a["complete_count"]
    say(f"rank {a['rank']} of the tree's complete-model count {a['complete_count']} (4 per revolute, 2 per "
        "prismatic joint, each once; 6 per frame, 3 fewer seen by position only)"
        + ("" if ok else " — the poses do not excite the complete tree"), markup=False)
    t = Table("shared coordinate", "frames", "status", title="coordinates the frames share (identified once)")
    for r in a["parameters"]:
        if len(r["frames"]) > 1:
            t.add_row(r["name"], ", ".join(r["frames"]), r["status"])
    console.print(t)
    red = [r["name"] for r in a["parameters"] if r["status"] == "redundant"]
    say(f"redundant (fixed at nominal): {', '.join(red) or 'none'}", markup=False)


def calibrate_tree_cmd(meas, robot, frame_of, output, val, *, out, loss="linear", fix=(), max_iter=100,
                       error_model=None, angle_unit="rad", level="geometric", free=(), report=None, residuals=None,
                       strict=False, accept_bad_fit=False, sensor_frame=(), rig_of=()) -> list:
    """Read, fit, print and stage the outputs of a tree calibration (``-o`` the tree and a CAL.json per frame,
    ``--residuals`` one table with a ``frame`` column, ``--report`` the tree's page); returns the
    ``(path, "wrote …")`` lines. ``--strict`` and a fit kincal does not trust stop before anything is written,
    as for one chain."""
    from ..calibration.tree import calibrate_tree
    from ..fileio import atomic_write_text
    from ..io.calfile import TREE_KIND, save_calibration

    data, held = _read(meas, robot, frame_of, val, error_model, angle_unit, sensor_frame, rig_of)
    if held is not None and held.frames != data.frames:
        extra = [f for f in held.frames if f not in data.frames]
        raise KincalInputError(f"held-out data observe frame {extra[0]!r}, which no calibration file does",
                               key="--validate", hint="validate the frames the calibration files observe")
    dests = {f: out.file(p, "-o") for f, p in tree_outputs(output, data.frames).items()}
    main = out.file(output, "-o")
    res_dest = out.file(residuals, "--residuals") if residuals else None
    report_stage = out.folder(report, "--report") if report else None
    res = calibrate_tree(data.robots, data.frames, data.blocks, data.block_frames, fixed=set(fix), loss=loss,
                         max_iter=max_iter, sources=data.sources,
                         validation=held.blocks if held else (), validation_frames=held.block_frames if held else (),
                         validation_sources=held.sources if held else None, level=level, free=set(free),
                         rigs=data.rigs, validation_rigs=held.rigs if held else None)
    _print(res, robot)
    quality_gate(res.warnings, output, strict, accept_bad_fit)
    summary = res.summary()
    summary["kind"] = TREE_KIND
    summary["urdf"] = str(robot)
    summary["calibrations"] = tree_outputs(output, data.frames)
    atomic_write_text(main, json.dumps(summary, indent=1, default=float) + "\n")
    wrote = [(output, f"wrote {output} (the tree: {len(res.tree.error_names)} coordinates, "
                      f"{len(res.tree.shared)} shared)")]
    for f, p in tree_outputs(output, data.frames).items():
        save_calibration(res.calibrations[f], dests[f])
        wrote.append((p, f"wrote {p} (frame {f})"))
    if res_dest is not None:
        from ..io.residuals import write_residuals

        write_residuals(res_dest, res.residual_table())
        wrote.append((residuals, f"wrote per-row residuals (measured − predicted, each row's unit; a frame column) "
                                 f"to {residuals}"))
    if report_stage is not None:
        from ..report import build_tree_report

        build_tree_report(res, report_stage, str(robot), tree_outputs(output, data.frames))
        wrote.append((report, f"wrote report {report}/index.html"))
    return wrote


def _print(res, robot) -> None:
    t = res.tree
    say(f"[bold]tree[/bold] of {robot}: {len(t.frames)} frames ({', '.join(t.frames)}), {t.n_joints} joints, "
        f"{len(t.error_names)} coordinates ({len(t.shared)} shared)"
        + ("" if res.level == "geometric" else f", level {res.level}"))
    how = ("4 per revolute, 2 per prismatic joint, each once; 6 per frame, 3 fewer seen by position only"
           if not all(c["instrument"] == "relative-pose" for c in res.instruments) else
           "relative poses: the chain from the sensor to the target, 4 per revolute and 2 per prismatic joint the "
           "two do not share, + 6, 3 fewer by position only; the base and the shared joints unseen")
    say(f"rank {res.model_rank} of the tree's complete-model count {res.complete_count} ({how})", markup=False)
    say(f"LM: {res.fit.message}; cost {res.fit.cost_initial:.4g} → {res.fit.cost:.4g}, σ0 = {res.fit.sigma0:.3f}")
    tb = Table("frame", "file", "instrument", "observations", "unit", "RMS before", "RMS after",
               title="what each file contributed (measured − predicted)")
    for c in res.instruments:
        for j, u in enumerate(c["units"]):
            scale, shown = (1e3, "mrad") if u == "rad" else (1.0, u)
            tb.add_row(c["frame"] if j == 0 else "", str(c["file"] or "") if j == 0 else "",
                       c["instrument"] if j == 0 else "", str(c["observations"]) if j == 0 else "", shown,
                       f"{c['rms_before'][u] * scale:.4g}", f"{c['rms_after'][u] * scale:.4g}")
    console.print(tb)
    if len(res.rigs) > 1:
        _print_rigs(res.rigs)
    shared = [r for r in res.table() if len(r["frames"]) > 1 and r["status"] == "identified"]
    if shared:
        ts = Table("shared coordinate", "frames", "change", "σ", "unit", title="identified once, from every file")
        for r in shared:
            ts.add_row(r["name"], ", ".join(r["frames"]), f"{r['change']:.4g}",
                       f"{r['std']:.2g}" if r["std"] is not None else "", r["unit"])
        console.print(ts)
    if res.validation:
        tv = Table("frame", "file", "observations", "unit", "error before", "error after",
                   title="held-out observations (RMS over observations of each one's error)")
        for v in res.validation:
            for j, u in enumerate(v["units"]):
                tv.add_row(v["frame"] if j == 0 else "", str(v["file"] or "") if j == 0 else "",
                           str(v["observations"]) if j == 0 else "", u, f"{v['error_before'][u]:.4g}",
                           f"{v['error_after'][u]:.4g}")
        console.print(tv)


def _print_rigs(rigs: dict) -> None:
    """The rigs (tracker frames) of a tree fit: files, frames, and a further rig's pose in the reference."""
    import numpy as np

    from ..kinematics.transforms import log_so3

    t = Table("rig", "files", "frames", "offset from the reference (mm, mrad)",
              title="rigs (tracker frames): each its own tracker_T_base")
    for name, r in rigs.items():
        if r.get("reference"):
            off = "reference (the tree's base)"
        else:
            S = np.asarray(r["rig_T_reference"], float)
            off = f"{np.linalg.norm(S[:3, 3]):.2f} mm, {1e3 * np.linalg.norm(log_so3(S[:3, :3])):.2f} mrad"
        t.add_row(name, ", ".join(r["files"]), ", ".join(r["frames"]), off)
    console.print(t)


def show_tree(d: dict, source: str) -> None:
    """``kincal show OUT.json`` of a tree (:func:`kincal.io.calfile.load_tree_summary`): its frames and their
    CAL.json files, the rank against the complete-model count, the fit, each file's part, every coordinate."""
    import numpy as np

    from ..io.calfile._tree import tree_frame_files

    say(f"kinematic tree calibration of {d.get('urdf', '?')}: {len(d['frames'])} frames, {d['unknowns']} "
        f"coordinates ({len(d['shared'])} shared by several frames)", markup=False)
    say(f"rank {d['rank']} of the tree's complete-model count {d['complete_count']} (4 per revolute, 2 per "
        "prismatic joint, each once; 6 per frame, 3 fewer seen by position only)", markup=False)
    fit = d["fit"]
    say(f"fit: cost {fit['cost_initial']:.4g} → {fit['cost']:.4g}, σ0 = {fit['sigma0']:.3f}"
        + ("" if fit.get("converged", True) else " (not converged)"), markup=False)
    tf = Table("frame", "CAL.json (export, fk, compensate take it)", title="frames")
    for f, p in tree_frame_files(d, source).items():
        tf.add_row(f, p)
    console.print(tf)
    if len(d.get("rigs", {})) > 1:
        _print_rigs(d["rigs"])
    if d.get("blocks"):
        tb = Table("frame", "file", "instrument", "observations", title="data files")
        for b in d["blocks"]:
            tb.add_row(str(b.get("frame", "")), str(b.get("file") or ""), str(b.get("instrument", "")),
                       str(b.get("observations", "")))
        console.print(tb)
    t = Table("coordinate", "frames", "status", "change", "σ", "unit",
              title="the tree's coordinates (shared ones once; angles in deg)")
    for r in d["parameters"]:
        scale, unit = (np.rad2deg(1.0), "deg") if r["unit"] == "rad" else (1.0, r["unit"])
        t.add_row(r["name"], ", ".join(r["frames"]), r["status"], f"{r['change'] * scale:+.6f}",
                  "—" if r["std"] is None else f"{r['std'] * scale:.2g}", unit)
    console.print(t)
