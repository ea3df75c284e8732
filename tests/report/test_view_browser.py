"""The 3D views as a browser shows them: headless Chromium loads the page, WebGL draws the scene, no script fails.

Skipped where Chromium (Debian package ``chromium``) or plotly is not installed. One Chromium run
per page takes a screenshot (read with Pillow) and logs the page's console to stderr
(``--enable-logging=stderr --v=0``), where an uncaught exception shows as ``Uncaught``. The scene
is drawn on plotly's WebGL canvas: where it did not render, the plot area holds only white, the
grey axes and plotly's "WebGL is not supported" text; where it did, the residual colours (viridis)
and the tracker's red are there in hundreds of pixels. Marked slow: Chromium parses the embedded
4.8 MB of plotly.js and renders WebGL in software (2–5 s a page on an idle machine, 20 s under a load of 9).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian package chromium)")]
pytest.importorskip("plotly")
Image = pytest.importorskip("PIL.Image")

_WIDTH, _HEIGHT = 900, 700


def _screenshot(page: Path, tmp_path: Path) -> tuple[np.ndarray, str]:
    png = tmp_path / (page.stem + ".png")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync", "--hide-scrollbars",
           f"--user-data-dir={tmp_path / 'chromium-profile'}", "--enable-logging=stderr", "--v=0",
           f"--window-size={_WIDTH},{_HEIGHT}", "--virtual-time-budget=4000", f"--screenshot={png}", page.as_uri()]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and png.is_file(), run.stderr[-2000:]
    return np.asarray(Image.open(png).convert("RGB"), dtype=int), run.stderr


def _check_rendered(page: Path, tmp_path: Path) -> None:
    img, log = _screenshot(page, tmp_path)
    console = [ln for ln in log.splitlines() if "CONSOLE" in ln]
    assert not [ln for ln in console if "Uncaught" in ln], console
    assert "webgl setup failed" not in log.lower()  # plotly's console warning when it gets no WebGL context
    assert img.shape[:2] == (_HEIGHT, _WIDTH)
    # The 3D scene's area (right of the legend, above the slider): the residual markers (viridis: green
    # dominant) and the tracker (red), drawn by WebGL. Without WebGL the area holds plotly's blue
    # "WebGL is not supported" text and no such pixel (checked with --disable-3d-apis: 0 and 0).
    scene = img[int(0.08 * _HEIGHT):int(0.6 * _HEIGHT), int(0.25 * _WIDTH):int(0.85 * _WIDTH)]
    r, g, b = scene[..., 0], scene[..., 1], scene[..., 2]
    greenish, reddish = ((g > r + 30) & (g > b)).sum(), ((r > g + 80) & (r > b + 80)).sum()
    assert greenish > 100 and reddish > 20, f"the 3D canvas looks blank ({greenish} marker, {reddish} tracker pixels)"


def test_kincal_view_page_renders_in_chromium(tmp_path, capsys):
    from kincal.cli import main
    from kincal.io.measurements import write_measurements
    from kincal.robots import load_robot
    from kincal.sim.simulate import simulate_sets

    (meas,), _ = simulate_sets(load_robot("ur5e"), [25], seed=2)
    write_measurements(tmp_path / "meas.csv", meas)
    assert main(["view", str(tmp_path / "meas.csv"), "--robot", "ur5e", "-o", str(tmp_path / "view.html")]) == 0
    capsys.readouterr()
    _check_rendered(tmp_path / "view.html", tmp_path)


def test_report_3d_view_renders_in_chromium(tmp_path, report_calibration, monkeypatch):
    import kincal.report.figures as figures
    from kincal.report import build_calibration_report

    # The PNG figures are another test's (test_report_browser): a few bytes each here.
    monkeypatch.setattr(figures, "_write", lambda fig, path: Path(path).write_bytes(b"\x89PNG\r\n"))
    rng = np.random.default_rng(8)
    from kincal.kinematics.transforms import matrix_to_quat
    from kincal.measurements import Measurements

    robot = report_calibration.nominal_robot
    q = rng.uniform(0.6 * robot.limits[:, 0], 0.6 * robot.limits[:, 1], (30, 6))
    T = report_calibration.model.fk(q)
    meas = Measurements(q=q, position=T[:, :3, 3] + rng.normal(0.0, 0.02, (30, 3)),
                        quaternion=matrix_to_quat(T[:, :3, :3]))
    (tmp_path / "rep").mkdir()
    build_calibration_report(report_calibration, tmp_path / "rep", measurements=meas)
    assert 'href="view3d.html"' in (tmp_path / "rep" / "index.html").read_text(encoding="utf-8")
    _check_rendered(tmp_path / "rep" / "view3d.html", tmp_path)


def test_urdf_meshes_render_in_chromium(tmp_path, capsys):
    """The arm from the URDF's visuals (tests/report/test_arm_meshes.py's toy: a blue box base, a cylinder, STL
    tetrahedra) placed by the page's own script: the box's blue is on the canvas, the script raised nothing."""
    from kincal.cli import main
    from tests.report.test_arm_meshes import TOY, write_stl

    (tmp_path / "meshes").mkdir()
    (tmp_path / "urdf").mkdir()
    (tmp_path / "src" / "mypkg" / "meshes").mkdir(parents=True)
    write_stl(tmp_path / "meshes" / "tet.stl")
    write_stl(tmp_path / "src" / "mypkg" / "meshes" / "tet.stl")
    (tmp_path / "urdf" / "arm.urdf").write_text(TOY)
    (tmp_path / "plan.csv").write_text("q1,q2,q3\n10,20,30\n-40,50,60\n")
    assert main(["view", str(tmp_path / "plan.csv"), "--robot", str(tmp_path / "urdf" / "arm.urdf"), "-o",
                 str(tmp_path / "view.html"), "--package-path", f"mypkg={tmp_path / 'src' / 'mypkg'}"]) == 0
    capsys.readouterr()
    img, log = _screenshot(tmp_path / "view.html", tmp_path)
    console = [ln for ln in log.splitlines() if "CONSOLE" in ln]
    assert not [ln for ln in console if "Uncaught" in ln or "Error" in ln], console
    scene = img[int(0.08 * _HEIGHT):int(0.6 * _HEIGHT), int(0.25 * _WIDTH):int(0.85 * _WIDTH)]
    r, g, b = scene[..., 0], scene[..., 1], scene[..., 2]
    blue = ((b > r + 80) & (b > g + 80)).sum()  # the base box (rgba 0 0 1), shaded: no other trace is blue
    # The links' default blue-grey #b0b7bf, shaded (g − r ≈ 7, b − r ≈ 15): 1873 pixels on this page, 175 (axis
    # text and lines) on the same page with --arm stick, under a load of 9 on 2 cores.
    grey = (((g - r) >= 3) & ((g - r) <= 12) & ((b - r) >= 9) & ((b - r) <= 24) & (r > 90) & (r < 215)).sum()
    assert blue > 300 and grey > 600, f"the meshes look absent ({blue} blue, {grey} grey pixels)"
