"""The path test's HTML report (``evaluate-path --report DIR``), parsed with lxml (and shown in headless
Chromium where installed), and the command line end to end: conditions from the plan and the
options in RESULT.json, on the certificate (pypdf) and in the report."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from kincal.cli import main
from kincal.iso9283.path import evaluate_path
from kincal.iso9283.path import test_path as iso_test_path
from kincal.iso9283.plan import Cube
from tests.iso9283.cubes import TX60_CUBE

lxml_html = pytest.importorskip("lxml.html")


def _result(orientation: bool):
    """A path RESULT.json mapping: 6 cycles of a line moved 0.1 mm off it, each turned about x by its δ."""
    from scipy.spatial.transform import Rotation

    cube = Cube(centre=np.array([500.0, 0.0, 500.0]), side=200.0, rotation=np.eye(3))
    dense, tangent = iso_test_path(cube, "line").sample(600)
    off = 0.1 * np.cross(tangent[0], [0.0, 1.0, 0.0]) / np.linalg.norm(np.cross(tangent[0], [0.0, 1.0, 0.0]))
    delta = np.radians([0.02, 0.03, 0.01, 0.025, 0.015, 0.02])
    quat = np.concatenate([np.repeat(Rotation.from_euler("x", d).as_quat(scalar_first=True)[None], len(dense), 0)
                           for d in delta]) if orientation else None
    command, _ = iso_test_path(cube, "line").sample(100)
    res = evaluate_path(np.tile(dense + off, (len(delta), 1)), np.repeat(np.arange(1, 7), len(dense)), command, "line",
                        np.eye(4), quat, np.repeat(np.eye(3)[None], 100, 0) if orientation else None)
    return {"format": "kincal-iso9283-path/1", "path": "line", "robot": "staubli-tx60", "frame": "robot base", **res}


def _tables(doc) -> list[list[list[str]]]:
    return [[[c.text_content().strip() for c in tr.xpath("./td|./th")] for tr in t.xpath(".//tr")]
            for t in doc.xpath("//table")]


@pytest.mark.parametrize("orientation", [True, False])
def test_the_path_report_shows_the_path_its_deviations_and_the_table(tmp_path, orientation):
    from kincal.report import build_path_report

    res = _result(orientation)
    build_path_report(res, tmp_path)
    doc = lxml_html.fromstring((tmp_path / "index.html").read_bytes())
    tables = _tables(doc)
    summary = {row[0]: row[1] for row in tables[0][1:]}
    assert summary["AT_p"] == f"{res['AT_p_mm']:.4f}" and abs(res["AT_p_mm"] - 0.1) < 1e-9
    if orientation:
        assert summary["AT_a"] == f"{res['AT_a_deg']:.5f}" and summary["RT_a"] == f"{res['RT_a_deg']:.5f}"
        assert float(summary["AT_a"]) == pytest.approx(0.02, abs=1e-5)
    else:
        assert "AT_a" not in summary and "position-only" in doc.text_content()
    points = tables[-1][1:]
    assert len(points) == res["calculation_points"]
    assert [float(r[4]) for r in points] == pytest.approx(res["AT_mm"], abs=1e-4)
    imgs = doc.xpath("//img/@src")
    assert len(imgs) == (3 if orientation else 2) and all((tmp_path / s).stat().st_size > 1000 for s in imgs)
    assert "not stated" in doc.text_content()  # no test conditions given


@pytest.mark.slow
def test_the_path_report_in_chromium(tmp_path):
    from kincal.report import build_path_report
    from tests.report.test_report_browser import CHROMIUM, _check_report

    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (Debian package chromium)")
    (tmp_path / "rep").mkdir()
    build_path_report(_result(True), tmp_path / "rep")
    seen = _check_report(tmp_path / "rep", tmp_path)
    assert seen["images"] == 3 and seen["tables"] == 2


@pytest.mark.slow
def test_cli_evaluate_path_with_conditions_report_and_certificate(tmp_path, simulated, capsys):
    pypdf = pytest.importorskip("pypdf")
    from kincal.calibration.calibrate import calibrate
    from kincal.io.calfile import save_calibration

    robot, meas, _ = simulated("staubli-tx60", seed=1)
    cal = tmp_path / "cal.json"
    save_calibration(calibrate(robot, meas), cal)
    plan, stream, out = tmp_path / "path.csv", tmp_path / "stream.csv", tmp_path / "r.json"
    assert main(["iso9283", "plan", "staubli-tx60", "--path", "line", "--load-kg", "1.5", "--speed", "50%",
                 "--cube", TX60_CUBE, "-o", str(plan)]) == 0
    cols = pd.read_csv(plan)
    assert (cols["load_kg"] == 1.5).all() and (cols["speed"] == "50%").all()
    assert main(["simulate", "--robot", "staubli-tx60", "--seed", "1", "--iso9283", "--path", "line", "--cycles", "3",
                 "--region", f"cube:{TX60_CUBE}", "-o", str(stream)]) == 0
    capsys.readouterr()
    assert main(["iso9283", "evaluate-path", str(stream), "--plan", str(plan), "--cal", str(cal), "-o", str(out),
                 "--temperature-c", "21", "--warm-up-min", "45", "--report", str(tmp_path / "rep"),
                 "--certificate", str(tmp_path / "c.pdf")]) == 0
    printed = capsys.readouterr().out
    res = json.loads(out.read_text())
    tc = res["test_conditions"]
    assert (tc["load_kg"], tc["speed"], tc["temperature_c"], tc["warm_up_min"]) == (1.5, {"value": 50.0, "unit": "%"},
                                                                                     21.0, 45.0)
    assert tc["rated_load_kg"] == robot.metadata["payload_kg"]
    assert tc["stated_in"] == {"load_kg": str(plan), "speed": str(plan), "temperature_c": "command line",
                               "warm_up_min": "command line"}
    # The twin's probe measures orientations: the stream has them, the result its AT_a … RT_c.
    assert res["orientation"] and "AT_a/b/c" in printed
    assert all(0.0 <= res[f"RT_{a}_deg"] < 0.1 for a in "abc") and all(res[f"AT_{a}_deg"] < 1.0 for a in "abc")
    text = pypdf.PdfReader(str(tmp_path / "c.pdf")).pages[0].extract_text()
    pct = 100 * 1.5 / robot.metadata["payload_kg"]
    assert f"load 1.5 kg ({pct:.0f} % of the rated" in text and "temperature 21 °C" in text
    assert f"{res['AT_a_deg']:.5f}" in text and f"{res['RT_c_deg']:.5f}" in text
    page = lxml_html.fromstring((tmp_path / "rep" / "index.html").read_bytes()).text_content()
    assert "warm-up 45 min" in page and f"{res['AT_p_mm']:.4f}" in page
    # A position-only stream: position characteristics only, and the output says so.
    pd.read_csv(stream).drop(columns=["qw", "qx", "qy", "qz"]).to_csv(tmp_path / "pos.csv", index=False)
    capsys.readouterr()
    assert main(["iso9283", "evaluate-path", str(tmp_path / "pos.csv"), "--plan", str(plan), "--cal", str(cal), "-o",
                 str(tmp_path / "p.json")]) == 0
    assert "position-only stream" in capsys.readouterr().out
    only = json.loads((tmp_path / "p.json").read_text())
    assert not only["orientation"] and "AT_a_deg" not in only and only["AT_p_mm"] == pytest.approx(res["AT_p_mm"])
