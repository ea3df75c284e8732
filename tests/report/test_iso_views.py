"""The 3D views of the ISO 9283 reports: the pose test's cube, poses and attained positions, the path test's
command path and barycentres — the scenes on arrays, the pages read back with lxml and json (not kincal),
and rendered in headless Chromium where installed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kincal.iso9283.plan import Cube
from kincal.report.scene import Lines, Points, iso_path_scene, iso_result_scene
from tests.report.test_scene import _figure

CUBE = Cube(centre=np.array([450.0, -60.0, 380.0]), side=240.0, rotation=np.eye(3))


def _pose_result(after=True, cycles=4, seed=0):
    """A RESULT.json-like mapping: the cube's five positions, each cycle off its command by a known vector."""
    rng = np.random.default_rng(seed)
    out = {"cycles": cycles, "orientation": False, "robot": "staubli-tx60"}
    for k in ("before", "after") if after else ("before",):
        poses = []
        for pid, c in CUBE.positions().items():
            d = (0.5 if k == "before" else 0.01) * rng.standard_normal((cycles, 3))
            poses.append({"pose_id": pid, "command_mm": c.tolist(), "cycles": list(range(1, cycles + 1)),
                          "attained_minus_command_mm": d.tolist()})
        out[k] = {"poses": poses}
    return out


def _layer(scene, name):
    return next(lay for lay in scene.layers if lay.name == name)


def test_the_pose_scene_draws_the_cube_and_every_cycle_at_its_distance_from_the_command():
    res = _pose_result()
    s = iso_result_scene(res)
    assert isinstance(_layer(s, "ISO cube"), Lines) and isinstance(_layer(s, "P1 … P5"), Points)
    for k in ("before", "after"):
        pts = _layer(s, f"attained, {k}")
        want = np.concatenate([np.asarray(p["command_mm"]) + np.asarray(p["attained_minus_command_mm"])
                               for p in res[k]["poses"]])
        np.testing.assert_allclose(pts.points, want, atol=1e-12)
        np.testing.assert_allclose(pts.values, np.linalg.norm(want - np.repeat(
            [p["command_mm"] for p in res[k]["poses"]], 4, axis=0), axis=1), atol=1e-12)
        assert len(pts.text) == 20 and pts.text[0].startswith("P1 cycle 1:")
    assert _layer(s, "attained, before").visible and not _layer(s, "attained, after").visible
    # Not the five positions of a cube (a multi-directional run: P1, P2, P4): the commands, no cube.
    multi = _pose_result(after=False)
    multi["before"]["poses"] = multi["before"]["poses"][:3]
    m = iso_result_scene(multi)
    assert not any(lay.name == "ISO cube" for lay in m.layers) and "no cube" in " ".join(m.notes)
    assert len(_layer(m, "command poses").points) == 3


def test_the_path_scene_draws_the_command_and_the_barycentres_coloured_by_at():
    from tests.iso9283.test_path_report import _result

    res = _result(False)
    s = iso_path_scene(res)
    np.testing.assert_allclose(_layer(s, "command path (line)").points, res["command_mm"])
    bary = _layer(s, "attained (barycentres of the crossings)")
    np.testing.assert_allclose(bary.points, res["barycentre_mm"])
    np.testing.assert_allclose(bary.values, res["AT_mm"])


def test_the_iso_reports_link_their_3d_view(tmp_path):
    pytest.importorskip("plotly")
    lxml_html = pytest.importorskip("lxml.html")
    from kincal.report import build_iso9283_report, build_path_report
    from kincal.report.view3d import view_section
    from tests.iso9283.test_path_report import _result

    # The pose report's own figures are another test's: the view alone, through the report's section.
    body = view_section(tmp_path, lambda: iso_result_scene(_pose_result()), "the cube")
    assert 'href="view3d.html"' in "".join(body)
    doc = lxml_html.fromstring((tmp_path / "view3d.html").read_bytes())
    data, _ = _figure(doc)
    names = [t.get("name") for t in data]
    assert "ISO cube" in names and "attained, before" in names and "attained, after" in names
    trace = next(t for t in data if t.get("name") == "attained, before")
    assert len(trace["x"]) == 20
    path_dir = tmp_path / "path"
    path_dir.mkdir()
    build_path_report(_result(True), path_dir)
    page = lxml_html.fromstring((path_dir / "index.html").read_bytes())
    assert page.xpath("//a[@href='view3d.html']") and (path_dir / "view3d.html").is_file()
    assert not page.xpath("//script")  # index.html stays script-free
    data, _ = _figure(lxml_html.fromstring((path_dir / "view3d.html").read_bytes()))
    assert json.dumps(data) and any(t.get("name") == "command path (line)" for t in data)
    assert callable(build_iso9283_report)


@pytest.mark.slow
def test_the_iso_3d_view_renders_in_chromium(tmp_path):
    pytest.importorskip("plotly")
    from tests.report.test_view_browser import CHROMIUM, _screenshot

    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (Debian package chromium)")
    from kincal.report.view3d import write_scene

    page = write_scene(iso_result_scene(_pose_result()), tmp_path / "view3d.html")
    img, log = _screenshot(page, tmp_path)
    assert not [ln for ln in log.splitlines() if "CONSOLE" in ln and "Uncaught" in ln]
    assert "webgl setup failed" not in log.lower()
    h, w = img.shape[:2]
    scene = img[int(0.08 * h):int(0.6 * h), int(0.25 * w):int(0.85 * w)]
    r, g, b = scene[..., 0], scene[..., 1], scene[..., 2]
    purple = ((r > g + 40) & (b > g + 60)).sum()  # the cube's edges (#8e44ad)
    coloured = ((g > r + 30) & (g > b)).sum() + ((b > r + 30) & (b > g)).sum()  # viridis markers
    assert purple > 50 and coloured > 20, f"the 3D canvas looks blank ({purple} cube, {coloured} marker pixels)"
