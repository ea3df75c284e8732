"""Self-contained HTML reports: one calibration, the paper-experiment comparison, or an ISO 9283 evaluation.

Each report is a folder with ``index.html`` (inline CSS, no scripts, no network) and the PNG
figures it shows (the calibration report also its 3D view, ``view3d.html``). The folder is built
under a temporary name beside ``out_dir`` and renamed into place only when complete, so a failed
run leaves nothing partial; an earlier kincal report at ``out_dir`` is replaced, any other
non-empty directory there is left alone (error). Replacing a report replaces only the files kincal
wrote: a file or folder the user put in it is kept (see
:mod:`kincal.io.outputs`).

Figures are drawn on matplotlib's Agg canvas directly (``matplotlib.figure.Figure`` with
``FigureCanvasAgg``), so writing a report neither needs a display nor changes the pyplot
backend of the calling program. The calibration report's figures are drawn at the end, shared
among forked worker processes where possible (:mod:`kincal.report.figures`). Lengths are shown
in mm, angles in mrad (tables of model parameters keep rad for the values themselves and give
changes in mrad).

:func:`write_experiment_report` takes a plain ``dict`` (documented on the function), so the
code that runs the experiment and this package depend on nothing but that layout.

A kinematic tree's calibration (``calibrate --frame-of``) has its own page, :func:`build_tree_report`.

The printable ISO 9283 certificate (one A4 PDF page per test, matplotlib's PDF backend) is
:mod:`kincal.report.certificate`.

The interactive 3D view (``kincal view``, the reports' ``view3d.html``) is a
:class:`Scene` — plain numpy geometry in the robot base frame, made by :func:`calibration_scene`,
:func:`measurement_scene`, :func:`plan_scene`, :func:`iso_plan_scene` or :func:`iso_result_scene`;
a URDF robot's arm carries its links' own visuals (``kincal.report.arm_meshes``) — written by
:func:`write_scene` as one self-contained HTML page with plotly.js embedded (``kincal[view]``;
plotly is imported only then). It is the one page with scripts: ``index.html`` stays script-free
and links to it.
"""

from .calibration import build_calibration_report, write_calibration_report
from .experiment import build_experiment_report, write_experiment_report
from .instruments import build_instrument_report, write_instrument_report
from .iso9283 import build_iso9283_report, build_path_report, iso9283_section
from .scene import Scene, calibration_scene, iso_plan_scene, iso_result_scene, measurement_scene, plan_scene
from .tree import build_tree_report
from .view3d import scene_html, write_scene

__all__ = ["Scene", "build_calibration_report", "build_experiment_report", "build_instrument_report",
           "build_iso9283_report", "build_path_report", "build_tree_report", "calibration_scene", "iso9283_section",
           "iso_plan_scene", "iso_result_scene", "measurement_scene", "plan_scene", "scene_html",
           "write_calibration_report", "write_experiment_report", "write_instrument_report", "write_scene"]
