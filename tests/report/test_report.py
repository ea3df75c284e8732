"""HTML reports: a real calibration and a synthetic paper-experiment dict."""

from __future__ import annotations

import re

import numpy as np
import pytest

from kincal.errors import KincalInputError
from kincal.report import write_calibration_report, write_experiment_report


def _referenced_images(index_html: str) -> list[str]:
    return re.findall(r'<img src="([^"]+)"', index_html)


def test_calibration_report(tmp_path, report_calibration):
    res = report_calibration
    out = tmp_path / "report"
    index = write_calibration_report(res, out)
    assert index == out / "index.html" and index.is_file()
    text = index.read_text(encoding="utf-8")
    imgs = _referenced_images(text)
    assert imgs, "the report shows no figures"
    for name in imgs:
        assert "/" not in name and (out / name).is_file(), name
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for expected in ("validation_position_per_pose.png", "validation_orientation_per_pose.png",
                     "fit_axis_means.png", "fit_error_distribution.png", "singular_values.png"):
        assert expected in imgs
    assert "zrm-mdh" in text
    assert f"{res.analysis.rank} / {len(res.analysis.names)}" in text
    assert "<script" not in text and "http://" not in text and "https://" not in text
    for mark in ("mm", "mrad", "redundant", "O5", "σ0"):
        assert mark in text
    # nothing left beside the report
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


_MINIMAL = {"methods": [{"key": "before"}, {"key": "zrm", "test": {"pos_mean": 0.02}}]}


def test_report_folder_is_replaced_atomically(tmp_path, monkeypatch):
    import kincal.report.experiment as report

    out = tmp_path / "report"
    write_experiment_report(dict(_MINIMAL, title="first"), out)
    write_experiment_report(dict(_MINIMAL, title="second"), out)  # an earlier report is replaced
    assert "second" in (out / "index.html").read_text(encoding="utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(report, "_results_table", boom)
    with pytest.raises(RuntimeError):  # a failed run leaves the old report and no debris
        write_experiment_report(dict(_MINIMAL, title="third"), out)
    with pytest.raises(RuntimeError):
        write_experiment_report(_MINIMAL, tmp_path / "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]
    assert "second" in (out / "index.html").read_text(encoding="utf-8")

    foreign = tmp_path / "mine"  # a folder that is not a kincal report is never overwritten
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    monkeypatch.undo()
    with pytest.raises(KincalInputError):
        write_experiment_report(_MINIMAL, foreign)
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]


def _synthetic_experiment(n_test=12):
    rng = np.random.default_rng(5)
    regions = ("centre", "up", "down", "left", "right")
    boxes = {"centre": {"centre": [500, 0, 550], "side": 500}, "up": {"centre": [500, 0, 800], "side": 500},
             "down": {"centre": [500, 0, 300], "side": 500}, "left": {"centre": [500, 250, 550], "side": 500},
             "right": {"centre": [500, -250, 550], "side": 500}}

    def entry(key, label, s, r, paper):
        pe, re_ = rng.normal(0, s, (n_test, 3)), rng.normal(0, r, (n_test, 3))
        test = {"pos_mean_abs": np.abs(pe).mean(0).tolist(), "pos_mean": float(np.linalg.norm(pe, axis=1).mean()),
                "rot_mean_abs": np.abs(re_).mean(0).tolist(), "rot_mean": float(np.linalg.norm(re_, axis=1).mean())}
        test.update({k + "_std": (0.1 * np.asarray(v)).tolist() for k, v in list(test.items())})
        reg = {k: float(abs(rng.normal(2 * s, 0.2 * s))) for k in regions}
        return {"key": key, "label": label, "paper": paper, "test": test, "regions": reg,
                "regions_mean": float(np.mean(list(reg.values()))),
                "per_pose": {"pos_norm": np.linalg.norm(pe, axis=1).tolist(),
                             "rot_norm": np.linalg.norm(re_, axis=1).tolist(), "pos_error": pe.tolist()}}

    methods = [entry("before", "before calibration", 0.3, 1e-3, {"pos_mean_abs": [0.1463, 0.3064, 0.4161]}),
               entry("hayati-mdh", "kincal Hayati-MDH", 0.02, 3e-5,
                     {"pos_mean_abs": [0.04185, 0.041, 0.0546], "pos_mean": 0.081,
                      "rot_mean_abs": [1.57e-3, 0.95e-3, 0.6e-3], "regions_mean": 0.132}),
               entry("zrm-mdh", "kincal ZRM→MDH (exact)", 0.012, 2e-5,
                     {"pos_mean_abs": [0.034, 0.021, 0.031], "pos_mean": 0.062, "regions_mean": 0.099})]
    pts = lambda c, s, n: (np.asarray(c) + rng.uniform(-s / 2, s / 2, (n, 3))).tolist()  # noqa: E731
    row = {"name": "b2.x", "unit": "mm", "nominal": 0.0, "identified": 0.05, "std": 0.003, "status": "identified"}
    return {"title": "synthetic paper experiment", "seed": 5, "trials": 2, "robot": "staubli-tx60",
            "methods": methods,
            "poses": {"calibration": pts([550, 0, 550], 600, 20), "test": pts([550, 0, 550], 600, n_test),
                      "regions": {k: pts(b["centre"], b["side"], 10) for k, b in boxes.items()}},
            "region_boxes": boxes,
            "parameters": {"zrm": [row], "hayati-mdh": [dict(row, name="d1", nominal=375.0, identified=375.2)],
                           "paper-cpa": [dict(row, name="d1", nominal=375.0, identified=375.3)]},
            "noise_floor": {"pos_mean": 0.011}, "compliance": {"geometric_only": 0.03, "with_compliance": 0.012},
            "winner_line": "kincal ZRM→MDH wins", "runtime_s": 1.5, "kincal_version": "test"}


def test_experiment_report(tmp_path):
    out = tmp_path / "experiment"
    index = write_experiment_report(_synthetic_experiment(), out)
    text = index.read_text(encoding="utf-8")
    imgs = _referenced_images(text)
    for name in ("fig3_position_per_pose.png", "fig4_orientation_per_pose.png", "fig5_position_per_axis.png",
                 "fig6_orientation_per_axis.png", "fig7_comprehensive_per_pose.png", "fig8_workspace_poses.png",
                 "fig9_regions.png"):
        assert name in imgs and (out / name).is_file(), name
    assert all((out / n).is_file() for n in imgs)
    results = text[text.index('<table class="results"'):]
    results = results[:results.index("</table>")]
    assert results.count("paper (published)") == 3  # before, hayati-mdh, zrm-mdh have published numbers
    assert "0.04185" in results and "0.1463" in results  # published numbers as published
    assert "±" in results  # trials > 1
    assert "kincal ZRM→MDH wins" in text
    assert "ZRM parameters" in text and "Table 5" in text


def test_experiment_report_minimal_and_invalid(tmp_path):
    index = write_experiment_report(_MINIMAL, tmp_path / "minimal")
    assert index.is_file()
    with pytest.raises(KincalInputError):
        write_experiment_report({"title": "no methods"}, tmp_path / "bad")
    assert not (tmp_path / "bad").exists()
