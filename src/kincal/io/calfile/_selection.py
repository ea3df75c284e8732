"""The ``model_selection`` block of a CAL.json (``calibrate --level auto``): its check."""

from __future__ import annotations

from ...calibration.ard import ARD, GROUPINGS
from ...calibration.auto import MAP, MAP_TAUS, REDUCED
from ...calibration.levels import AUTO, LEVELS
from ._check import _Check

__all__ = ["check_model_selection"]


def check_model_selection(c: _Check, d: dict) -> None:
    """``model_selection`` is present exactly when ``options.level`` is ``auto``; it names its choice
    among its candidates (each with finite CV errors), the level the fit ran, the kept and dropped
    coordinates (each dropped one with its reason, and not identified in the parameter rows)."""
    auto = d["options"].get("level") == AUTO
    block = d.get("model_selection")
    if block is None:
        if auto:
            c.fail("model_selection", "missing, but options.level is 'auto'",
                   hint="the record of the choice is written with the calibration; restore the file kincal wrote")
        return
    key = "model_selection"
    if not auto:
        c.fail(key, f"present, but options.level is {d['options'].get('level', 'geometric')!r}",
               hint="the record belongs to a calibration with --level auto")
    c.mapping(block, key)
    for k in ("k", "seed", "n_poses"):
        c.integer(*c.get(block, k, key))
    c.string(*c.get(block, "rule", key))
    cands, ckey = c.get(block, "candidates", key)
    names, shrunk = [], (tuple(f"{MAP}-{t:g}" for t in MAP_TAUS)
                                 + tuple(f"{ARD}-{g}" for g in GROUPINGS))
    for i, row in enumerate(c.listof(cands, ckey)):
        rk = f"{ckey}[{i}]"
        c.mapping(row, rk)
        names.append(c.string(*c.get(row, "name", rk), (*LEVELS, REDUCED, *shrunk)))
        c.integer(*c.get(row, "n_parameters", rk))
        for k in ("cv_pos_mean", "cv_pos_rms", "cv_pos_max", "se_vs_best"):
            if c.number(*c.get(row, k, rk)) < 0:
                c.fail(f"{rk}.{k}", "is negative")
        c.boolean(*c.get(row, "contender", rk))
    chosen = c.string(*c.get(block, "chosen", key), tuple(names))
    c.string(*c.get(block, "best", key), tuple(names))
    level = c.string(*c.get(block, "level", key), tuple(LEVELS))
    if level != ("geometric" if chosen == REDUCED or chosen in shrunk else chosen):
        c.fail(f"{key}.level", f"is {level!r} but the choice is {chosen!r}")
    status = {r.get("name"): r.get("status") for r in d["parameters"] if isinstance(r, dict)}
    for i, x in enumerate(c.listof(*c.get(block, "kept", key))):
        if c.string(x, f"{key}.kept[{i}]") not in status:
            c.fail(f"{key}.kept[{i}]", f"{x!r} is not one of the calibration's error coordinates")
    dropped, dkey = c.get(block, "dropped", key)
    for i, row in enumerate(c.listof(dropped, dkey)):
        rk = f"{dkey}[{i}]"
        c.mapping(row, rk)
        name = c.string(*c.get(row, "name", rk))
        c.string(*c.get(row, "reason", rk))
        if status.get(name, "identified") == "identified" and chosen == REDUCED:
            c.fail(f"{rk}.name", f"{name!r} is dropped but identified in the parameter rows",
                   hint="the record and the parameter rows are written together; restore the file kincal wrote")
    c.mapping(*c.get(block, "elimination", key))
    if "map" in block:  # the shrunk candidates' prior: τ / sigma0 per coordinate
        mkey = f"{key}.map"
        c.mapping(block["map"], mkey)
        if c.number(*c.get(block["map"], "sigma0", mkey)) <= 0:
            c.fail(f"{mkey}.sigma0", "must be positive")
        c.integer(*c.get(block["map"], "coordinates", mkey))
        for i, t in enumerate(c.listof(*c.get(block["map"], "taus", mkey))):
            c.number(t, f"{mkey}.taus[{i}]")
