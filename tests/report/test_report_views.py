"""The 3D view of the ISO 9283 report and of the instrument calibration report (kincal.report.view3d.view_section).

Each report links a ``view3d.html`` of its own, read back with lxml and json: the ISO 9283 one
holds the test cube, P1 … P5 and every cycle's attained position coloured by |attained − command|
(recomputed here from RESULT.json), the instrument one the calibrated arm without a tracker (these
instruments do not see the base frame).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from tests.report.test_report_instruments import mixed  # noqa: F401  (the module-scoped fixture)

lxml_html = pytest.importorskip("lxml.html")
pytest.importorskip("plotly")


def _figure(path) -> list:
    script = list(lxml_html.fromstring(path.read_text(encoding="utf-8")).iter("script"))[-1].text
    return json.loads(re.search(r"Plotly\.newPlot\(\"view\", \{data:(.*)\}\.data, ", script, re.S).group(1))


def _links(index) -> list:
    return [a.get("href") for a in lxml_html.fromstring(index.read_text(encoding="utf-8")).iter("a")]


def test_the_iso9283_report_links_its_3d_view(tmp_path, monkeypatch):
    import kincal.report.figures as figures
    from kincal.iso9283.evaluate import IsoRun, evaluate_run, nominal_in_tracker
    from kincal.iso9283.plan import cube_from_spec, make_plan
    from kincal.report import build_iso9283_report
    from kincal.robots import load_robot
    from kincal.sim.iso9283 import simulate_iso9283

    monkeypatch.setattr(figures, "_write", lambda fig, path: path.write_bytes(b"\x89PNG\r\n"))
    tx60 = load_robot("staubli-tx60")
    plan = make_plan(tx60, cube_from_spec(tx60, [-185.464, -370.292, 370.281], 200.0), cycles=3)
    s = simulate_iso9283(tx60, plan.q, seed=1)
    run = IsoRun(meas=s.meas, pose_id=plan.pose_id, cycle=plan.cycle)
    rig = s.truth.rig
    result = evaluate_run(run, tx60, nominal_in_tracker(tx60, rig.tracker_T_base, rig.flange_T_target),
                          rig.tracker_T_base, min_cycles=3)
    result = json.loads(json.dumps(result))  # as RESULT.json holds it
    build_iso9283_report(result, tmp_path)
    assert "view3d.html" in _links(tmp_path / "index.html")
    data = {t["name"]: t for t in _figure(tmp_path / "view3d.html")}
    assert {"ISO cube", "ISO test plane", "P1 … P5"} <= set(data) and "arm" not in data
    att = data["attained, before"]
    poses = result["before"]["poses"]
    d = np.concatenate([np.asarray(p["attained_minus_command_mm"]) for p in poses])
    p = np.concatenate([np.asarray(p["command_mm"]) + np.asarray(p["attained_minus_command_mm"]) for p in poses])
    assert len(att["x"]) == 3 * 5 and np.allclose(att["marker"]["color"], np.linalg.norm(d, axis=1), atol=1e-6)
    assert np.allclose(np.c_[att["x"], att["y"], att["z"]], p, atol=1e-3)
    cube_pts = np.c_[data["P1 … P5"]["x"], data["P1 … P5"]["y"], data["P1 … P5"]["z"]]
    command = {p["pose_id"]: p["command_mm"] for p in poses}
    assert np.allclose(cube_pts, [command[k] for k in data["P1 … P5"]["text"]], atol=1e-3)  # the cube's own P1 … P5


def test_the_instrument_report_links_its_3d_view(tmp_path, mixed):  # noqa: F811
    from kincal.report import write_instrument_report

    res, blocks, validation = mixed
    index = write_instrument_report(res, tmp_path / "rep", blocks, validation)
    assert "view3d.html" in _links(index)
    data = {t["name"]: t for t in _figure(index.parent / "view3d.html")}
    assert "arm" in data and "tracker" not in data  # the base frame is not determined: no tracker
    T = res.robot.model.fk(np.zeros((1, 6)))[0]
    assert np.allclose([data["arm"][c][-1] for c in "xyz"], T[:3, 3], atol=1e-3)  # the stick ends at the target
