"""Reading a CAL.json: bounded parse, the complete check and the :class:`Calibration` it builds."""

from __future__ import annotations

import json
from pathlib import Path

from ...calibration.joint_errors import JointErrorModel
from ...calibration.levels import DEFAULT_LEVEL, level_choices
from ...errors import KincalInputError
from ...fileio import json_loads, read_input
from ...kinematics.models import CONVENTIONS
from ...kinematics.transforms import inv_T, is_rigid
from ._blocks import (
    _check_covariance,
    _check_cross_validation,
    _check_discrepancy,
    _check_elimination,
    _check_frames,
    _check_parameters,
    _check_summaries,
    _check_validation_sets,
    _compliance_from_block,
    _fk_gap,
    _model_from_block,
    _robot_in,
    _sample_q,
    _transmission_from_block,
)
from ._check import _Check, _kind
from ._model import _TOL_MM, _TOL_RAD, FORMAT, Calibration
from ._selection import check_model_selection
from ._tree import is_tree_document, tree_refusal, tree_summary_from_dict
from ._world import world_from_block

__all__ = ["as_calibration", "calibration_from_dict", "calibration_if_file", "is_calibration_file", "load_calibration",
           "load_tree_summary", "looks_like_calibration", "tree_summary_if_file"]


def as_calibration(calibration) -> Calibration:
    """``calibration`` itself, kept for compatibility: :func:`~kincal.calibration.calibrate.calibrate`
    returns a :class:`Calibration`, the type :func:`load_calibration` reads, so nothing needs converting.

    Raises
    ------
    TypeError
        ``calibration`` is not a :class:`Calibration`.
    """
    if not isinstance(calibration, Calibration):
        raise TypeError(f"expected a Calibration, got {type(calibration).__name__}")
    return calibration


_REQUIRED = ("format", "method", "robot", "convention", "position_only", "model", "tracker_T_base", "robot_file",
             "nominal_robot_file", "identified_model", "frames", "parameters", "analysis", "fit",
             "conversion_discrepancy", "fit_stats", "validation", "options", "provenance", "warnings",
             "covariance", "cross_validation", "compliance")
# Optional keys: written by ``convert``; ``transmission`` since kincal wrote it (older files lack it);
# ``instruments`` and ``base_determined`` for a calibration from instruments (kincal.calibration.observe);
# ``validation_sets`` for several held-out sets; ``model_selection`` for ``--level auto``;
# ``instrument_validation`` for held-out instrument files.
_OPTIONAL = ("converted_from", "converged", "transmission", "instruments", "base_determined", "validation_sets",
             "model_selection", "instrument_validation", "world_T_tracker")


def calibration_from_dict(d, source: str = "<CAL.json>") -> Calibration:
    """Check a parsed CAL.json mapping completely and build its :class:`Calibration`.

    Raises
    ------
    KincalInputError
        Naming ``source`` and the key: a missing key, a wrong type or shape, a non-finite number, a
        non-rigid frame, or a derived value that disagrees with its source.
    """
    # Here, not at the top: see _check_parameters (the pipeline's import is not needed to sniff a file).
    from ...calibration.calibrate import METHODS

    c = _Check(source)
    if is_tree_document(d):  # a tree's OUT.json where one chain's CAL.json is expected: name the frames' files
        raise tree_refusal(d, source)
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        c.fail("format" if isinstance(d, dict) else None, f"not a kincal calibration file (format {FORMAT})",
               hint="pass a CAL.json written by kincal calibrate")
    unknown = sorted(set(d) - set(_REQUIRED) - set(_OPTIONAL))
    if unknown:
        import difflib

        close = difflib.get_close_matches(unknown[0], _REQUIRED + _OPTIONAL, n=1, cutoff=0.6)
        c.fail(unknown[0], "unknown key (kincal would ignore it)",
               hint=f"did you mean '{close[0]}'?" if close else "remove it")
    for k in _REQUIRED:
        c.get(d, k)
    method = c.string(d["method"], "method", METHODS)
    convention = c.string(d["convention"], "convention", tuple(CONVENTIONS))
    nominal = _robot_in(c, d["nominal_robot_file"], "nominal_robot_file")
    if c.string(d["robot"], "robot") != nominal.name:
        c.fail("robot", f"says {d['robot']!r} but nominal_robot_file is {nominal.name!r}",
               hint="'robot' is derived from nominal_robot_file.name; edit that instead")
    options = c.mapping(d["options"], "options")
    error_model = c.string(*c.get(options, "error_model", "options"), ("pose", "position", "paper12"))
    if c.string(*c.get(options, "method", "options")) != method:
        c.fail("options.method", f"is {options['method']!r} but method is {method!r}")
    fixed, fkey = c.get(options, "fixed", "options")
    for i, x in enumerate(c.listof(fixed, fkey)):
        c.string(x, f"{fkey}[{i}]")
    c.integer(*c.get(options, "n_poses", "options"))
    # options.level since kincal wrote levels (older files: the complete model, geometric)
    c.string(options.get("level", DEFAULT_LEVEL), "options.level", level_choices())
    for i, x in enumerate(c.listof(options.get("free", []), "options.free")):
        c.string(x, f"options.free[{i}]")
    c.string(*c.get(options, "loss", "options"), ("linear", "huber", "soft_l1", "cauchy"))
    c.number(*c.get(options, "rank_tol", "options"))
    position_only = c.boolean(d["position_only"], "position_only")
    if position_only != (error_model == "position"):
        c.fail("position_only", f"is {str(position_only).lower()} but options.error_model is {error_model!r}",
               hint="position_only is derived from the error model the calibration used")

    tracker_T_base = c.matrix(d["tracker_T_base"], "tracker_T_base")
    # Only the paper's CPA conversion (eq 18) leaves a fitted, non-rigid base.
    model = _model_from_block(c, d["model"], "model", convention, nominal.model.joint_types,
                              rigid_base=method != "paper-zrm-mdh")
    robot_model = model.with_frames(base=inv_T(tracker_T_base) @ model.base)
    q = _sample_q(nominal)

    robot = None
    rigid = is_rigid(robot_model.base)
    if d["robot_file"] is None:
        if rigid:
            c.fail("robot_file", "is null although the calibrated base is rigid",
                   hint="restore the file kincal wrote (robot_file is derived from model and tracker_T_base)")
    else:
        if not rigid:
            c.fail("robot_file", "present although the model's base is not rigid (the paper's fitted T0)")
        robot = _robot_in(c, d["robot_file"], "robot_file")
        if robot.model.convention != convention:
            c.fail("robot_file.convention", f"is {robot.model.convention!r} but the calibration's model is "
                                            f"{convention!r}", hint="use kincal convert to change the convention")
        if robot.model.joint_types != model.joint_types:
            c.fail("robot_file.joints", "joint types differ from the model's")
        dp, dr = _fk_gap(robot.model, robot_model, q)
        if dp > _TOL_MM or dr > _TOL_RAD:
            c.fail("robot_file", f"disagrees with model and tracker_T_base by {dp:.3g} mm, {dr:.3g} rad",
                   hint="robot_file is derived from model.params, model.base_matrix/tool_matrix and tracker_T_base; "
                        "edit those, not robot_file")

    identified = model
    if d["identified_model"] is not None:
        im = c.mapping(d["identified_model"], "identified_model")
        iconv = c.string(*c.get(im, "convention", "identified_model"), tuple(CONVENTIONS))
        identified = _model_from_block(c, {k: v for k, v in im.items() if k != "convention"}, "identified_model",
                                       iconv, nominal.model.joint_types, rigid_base=True)
    _check_discrepancy(c, d, identified, model, nominal)
    compliance = None
    form, fkey = c.get(options, "compliance", "options")
    if form is not None:
        c.string(form, fkey, ("dynamics", "lumped"))
    block_form = d["compliance"].get("form") if isinstance(d["compliance"], dict) else None
    if form != block_form:
        c.fail(fkey, f"is {form!r} but the compliance block's form is {block_form!r}",
               hint="options.compliance names the form of the compliance block (null for a rigid calibration)")
    blocks = {}
    if d["compliance"] is not None:
        blocks["compliance"] = _compliance_from_block(c, d["compliance"], model)
    tflag, tkey = options.get("transmission", False), "options.transmission"
    c.boolean(tflag, tkey)
    tblock = d.get("transmission")
    if tflag != (tblock is not None):
        state = "absent" if tblock is None else "present"
        c.fail(tkey, f"is {str(tflag).lower()} but the transmission block is {state}",
               hint="options.transmission says whether the transmission block exists")
    if tblock is not None:
        blocks["transmission"] = _transmission_from_block(c, tblock, model)
    joint_errors = None
    if blocks:
        joint_errors = JointErrorModel.from_zero_pose_terms(model, blocks, fk_T_frame=tracker_T_base)
        identified = joint_errors.with_geometry(identified)
        if "compliance" in blocks:
            compliance = joint_errors
    _check_frames(c, d["frames"], tracker_T_base, model.tool, position_only)
    instruments = _check_instruments(c, d)
    held_out = _check_instrument_validation(c, d)
    base_determined = c.boolean(d.get("base_determined", True), "base_determined")
    if not base_determined and not _is_identity(tracker_T_base):
        c.fail("base_determined", "is false but tracker_T_base is not the identity",
               hint="a calibration whose instruments do not determine the base keeps the robot's base frame as "
                    "its world; restore the file kincal wrote")
    _check_parameters(c, d["parameters"], identified, position_only, nominal, base_determined)
    world = None
    if "world_T_tracker" in d:
        if not base_determined:
            c.fail("world_T_tracker", "present although the calibration's base is undetermined (no tracker frame)")
        world = world_from_block(c, d["world_T_tracker"])
    _check_elimination(c, d)
    check_model_selection(c, d)
    _check_summaries(c, d, identified, allow_no_stats=bool(instruments))
    if "validation_sets" in d:
        _check_validation_sets(c, d["validation_sets"], d["validation"])
    if "converted_from" in d:
        c.string(d["converted_from"], "converted_from", tuple(CONVENTIONS))
    if "converged" in d:
        c.boolean(d["converged"], "converged")
    for i, w in enumerate(c.listof(d["warnings"], "warnings")):
        if not isinstance(w, dict) or set(w) != {"code", "message"} or not all(isinstance(v, str) for v in w.values()):
            c.fail(f"warnings[{i}]", f"expected {{\"code\": text, \"message\": text}}, got {_kind(w)}")
    if d["covariance"] is not None:
        _check_covariance(c, d["covariance"], identified)
    if d["cross_validation"] is not None:
        _check_cross_validation(c, d["cross_validation"], position_only)
    return Calibration(method=method, robot=robot, nominal_robot=nominal, tracker_T_base=tracker_T_base,
                       measurement_model=model, position_only=position_only, data=d, source=source,
                       identified_model=identified, compliance=compliance, joint_errors=joint_errors,
                       base_determined=base_determined, world=world, instruments=instruments,
                       instrument_validation=held_out)


def _is_identity(T) -> bool:
    import numpy as np

    return bool(np.allclose(T, np.eye(4), rtol=0, atol=1e-12))


def _check_instruments(c: _Check, d: dict) -> list:
    """``instruments``: one mapping per block (a summary: its types checked, its values not re-derived)."""
    blocks = d.get("instruments")
    if blocks is None:
        if "base_determined" in d:
            c.fail("base_determined", "present without an instruments block")
        return []
    for i, b in enumerate(c.listof(blocks, "instruments")):
        k = f"instruments[{i}]"
        c.mapping(b, k)
        c.string(*c.get(b, "instrument", k))
        for key in ("observations", "rows"):
            c.integer(*c.get(b, key, k))
        c.number(*c.get(b, "sigma0", k))
        units = [c.string(u, f"{k}.units[{j}]") for j, u in enumerate(c.listof(*c.get(b, "units", k)))]
        for tag in ("rms_before", "rms_after"):
            rms, rk = c.get(b, tag, k)
            c.mapping(rms, rk)
            for u in units:
                c.number(*c.get(rms, u, rk))
        c.mapping(*c.get(b, "settings", k))
        nu, nk = c.get(b, "nuisance", k)
        c.mapping(nu, nk)
        names = c.listof(*c.get(nu, "names", nk))
        for key in ("units", "std"):
            c.listof(*c.get(nu, key, nk), len(names))
        c.vector(*c.get(nu, "values", nk), len(names))
        for j, s in enumerate(nu["std"]):
            c.number(s, f"{nk}.std[{j}]", allow_none=True)
    return [dict(b) for b in blocks]


def _check_instrument_validation(c: _Check, d: dict) -> list:
    """``instrument_validation``: one mapping per held-out instrument file (types checked)."""
    sets = d.get("instrument_validation")
    if sets is None:
        return []
    if "instruments" not in d:
        c.fail("instrument_validation", "present without an instruments block")
    for i, b in enumerate(c.listof(sets, "instrument_validation")):
        k = f"instrument_validation[{i}]"
        c.mapping(b, k)
        c.string(*c.get(b, "instrument", k))
        for key in ("observations", "rows", "block"):
            c.integer(*c.get(b, key, k))
        c.number(*c.get(b, "sigma0", k))
        units = [c.string(u, f"{k}.units[{j}]") for j, u in enumerate(c.listof(*c.get(b, "units", k)))]
        for tag in ("rms_before", "rms_after", "error_before", "error_after"):
            v, vk = c.get(b, tag, k)
            c.mapping(v, vk)
            for u in units:
                c.number(*c.get(v, u, vk))
    return [dict(b) for b in sets]


#: Largest CAL.json read: kincal writes summaries only (about 30 kB), so anything near this is not one.
MAX_BYTES = 10_000_000


def _duplicate_key(label: str, key: str) -> KincalInputError:
    return KincalInputError("appears twice in the same object (the second would silently win)", file=label,
                            key=key, hint="keep one")


def _parse(p: Path, label: str):
    """Parse a CAL.json, refusing oversized, deeply nested or duplicate-key documents in one line."""
    try:
        size = p.stat().st_size
    except OSError:
        size = 0  # missing or unreadable: read_input names the problem
    if size > MAX_BYTES:
        raise KincalInputError(f"file is {size} bytes, larger than the {MAX_BYTES} bytes a CAL.json has",
                               file=label, hint="CAL.json holds summaries only; re-run kincal calibrate "
                                                "(per-pose errors go to --residuals)")
    # Bounded: a device or pipe reports size 0 and could be read forever.
    raw = read_input(p, MAX_BYTES, "a CAL.json", label=label)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise KincalInputError(f"not UTF-8 text (byte {exc.start})", file=label) from None
    try:
        d, twice = json_loads(text)
    except RecursionError:
        raise KincalInputError("nested far too deeply to be a CAL.json", file=label) from None
    except json.JSONDecodeError as exc:
        raise KincalInputError(f"not valid JSON: {exc.msg}", file=label, row=exc.lineno,
                               hint="the file is truncated or was edited; restore it or re-run kincal "
                                    "calibrate") from None
    if twice is not None:
        raise _duplicate_key(label, twice)
    return d


def load_calibration(path: str | Path) -> Calibration:
    """Read and check a ``CAL.json`` (see :func:`calibration_from_dict`).

    Everything needed is embedded in the file: no robot file or built-in name it mentions is read.

    Raises
    ------
    KincalInputError
        The file is missing, not JSON, not a kincal calibration, or fails a check (the key is named).
    """
    return calibration_from_dict(_parse(Path(path), str(path)), str(path))


def load_tree_summary(path: str | Path) -> dict:
    """Read and check a kinematic tree's ``OUT.json`` (``kincal calibrate --frame-of``; ``kincal show`` shows it).

    Raises
    ------
    KincalInputError
        The file is missing, not JSON, or not a tree's (the key is named).
    """
    return tree_summary_from_dict(_parse(Path(path), str(path)), str(path))


def tree_summary_if_file(path: str | Path) -> dict | None:
    """The checked tree of ``path`` when it is a kinematic tree's OUT.json (:func:`load_tree_summary`), else None."""
    found = _sniff(path)
    if found is None or not is_tree_document(found[0]):
        return None
    if found[1] is not None:
        raise _duplicate_key(str(path), found[1])
    return tree_summary_from_dict(found[0], str(path))


def looks_like_calibration(data) -> bool:
    """Whether a parsed file is meant as a CAL.json (its format, or its signature keys if the format was lost)."""
    return isinstance(data, dict) and (str(data.get("format", "")).startswith("kincal-calibration/")
                                       or "nominal_robot_file" in data or "tracker_T_base" in data)


def calibration_if_file(path: str | Path) -> Calibration | None:
    """The calibration in ``path`` when it is a CAL.json (an existing ``.json`` with the CAL.json
    ``format`` key), else ``None`` — one read and one parse for both the test and the load.

    Raises
    ------
    KincalInputError
        It is a CAL.json but fails a check (a duplicate key included).
    """
    found = _sniff(path)
    if found is None:
        return None
    d, twice = found
    if twice is not None:
        raise _duplicate_key(str(path), twice)
    return calibration_from_dict(d, str(path))


def is_calibration_file(path: str | Path) -> bool:
    """Whether ``path`` is an existing ``.json`` file in the CAL.json format (its ``format`` key), or a
    kinematic tree's OUT.json (which loading refuses in one line naming the frames' CAL.json files).

    Never raises: anything unreadable is "not a calibration" (the robot-file reader then says why).
    """
    return _sniff(path) is not None


def _sniff(path: str | Path):
    """``(mapping, first duplicate key or None)`` of ``path`` when it is an existing ``.json`` with
    the CAL.json ``format`` key, else None; never raises (one read, one parse)."""
    p = Path(path)
    try:
        if p.suffix.lower() != ".json" or not p.is_file() or p.stat().st_size > MAX_BYTES:
            return None
        d, twice = json_loads(p.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    # A tree's OUT.json too: the CAL.json reader then refuses it in one line naming the frames' files.
    return (d, twice) if isinstance(d, dict) and (d.get("format") == FORMAT or is_tree_document(d)) else None


