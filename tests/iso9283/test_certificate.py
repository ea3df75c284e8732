"""The printable ISO 9283 certificate (``--certificate CERT.pdf``): read back with pypdf (not kincal),
checked for its A4 pages, one per test, the numbers of RESULT.json in its text, and nothing written
on a bad path."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from kincal.cli import main
from kincal.iso9283.path import evaluate_path
from kincal.iso9283.path import test_path as iso_test_path
from kincal.iso9283.plan import Cube
from tests.iso9283.cubes import TX60_CUBE

pypdf = pytest.importorskip("pypdf")

A4_PT = (595.28, 841.89)  # 210 x 297 mm


def _read(pdf_path):
    """(raw bytes, pypdf reader) of a written certificate; the raw file is checked with a minimal parser."""
    raw = pdf_path.read_bytes()
    assert raw.startswith(b"%PDF-")
    reader = pypdf.PdfReader(str(pdf_path))
    assert len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", raw)) == len(reader.pages)
    for page in reader.pages:
        box = [float(v) for v in page.mediabox]
        assert box[:2] == [0.0, 0.0] and np.allclose(box[2:], A4_PT, atol=0.5)
    return raw, reader


def _pdftotext(pdf_path):
    """The text poppler's pdftotext reads, or None where it is not installed."""
    import subprocess

    exe = shutil.which("pdftotext")
    if exe is None:
        return None
    return subprocess.run([exe, "-layout", str(pdf_path), "-"], capture_output=True, text=True, check=True).stdout


@pytest.fixture(scope="module")
def iso_run(tmp_path_factory, simulated):
    """A calibrated TX60 twin (seed 1) and its simulated 30-cycle ISO 9283 run."""
    from kincal.calibration.calibrate import calibrate
    from kincal.io.calfile import save_calibration

    d = tmp_path_factory.mktemp("cert")
    robot, meas, _ = simulated("staubli-tx60", seed=1)
    save_calibration(calibrate(robot, meas), d / "cal.json")
    # the TX60's largest cube given (searching for it is tested in test_iso9283)
    assert main(["simulate", "--robot", "staubli-tx60", "--seed", "1", "--iso9283", "--region", f"cube:{TX60_CUBE}",
                 "-o", str(d / "run.csv")]) == 0
    return d


@pytest.fixture(scope="module")
def evaluated(iso_run):
    """(RESULT.json mapping, CERT.pdf path, stdout) of ``evaluate --cal --certificate`` on the run."""
    import contextlib
    import io

    out, cert = iso_run / "r.json", iso_run / "cert.pdf"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["iso9283", "evaluate", str(iso_run / "run.csv"), "--cal", str(iso_run / "cal.json"), "-o",
                     str(out), "--certificate", str(cert)])
    assert code == 0
    return json.loads(out.read_text()), cert, printed.getvalue()


@pytest.mark.slow  # a calibration, a 30-cycle run and two pages: ~5 s
def test_pose_certificate_has_a_page_per_test_with_its_numbers(iso_run, evaluated):
    res, cert, printed = evaluated
    assert "certificate" in printed and "2 pages" in printed
    _, reader = _read(cert)
    assert len(reader.pages) == 2  # before and after: the run judged against two sets of command poses
    for page, key in zip(reader.pages, ("before", "after")):
        text = page.extract_text()
        assert "ISO 9283 pose test certificate" in text and f"{key} calibration" in text
        for p in res[key]["poses"]:
            assert f"{p['AP_p_mm']:.4f}" in text and f"{p['RP_l_mm']:.4f}" in text
        assert f"{res[key]['summary']['AD_p_mm']:.4f}" in text
        assert "staubli-tx60" in text and "run.csv" in text and "cal.json" in text and "30 per pose" in text
        assert "robot base" in text and "mm" in text and "7.2.1" in text and "unconfirmed" in text
    import hashlib

    assert hashlib.sha256((iso_run / "run.csv").read_bytes()).hexdigest() in reader.pages[0].extract_text()
    text = _pdftotext(cert)
    if text is not None:  # poppler, where installed
        assert all(f"{p['AP_p_mm']:.4f}" in text for p in res["after"]["poses"])


@pytest.mark.slow
def test_a_multidirectional_result_prints_its_vap(evaluated, tmp_path):
    from kincal.report.certificate import write_pose_certificate

    res = json.loads(json.dumps(evaluated[0]))
    vap = [{"pose_id": p, "axes": ["x", "y", "z"], "vAP_p_mm": v, "vAP_a_deg": 0.00123, "vAP_b_deg": 0.00234,
            "vAP_c_deg": 0.00345} for p, v in (("P1", 0.0054), ("P2", 0.0041), ("P4", 0.0078))]
    res["cycles"], res["conforming_cycle_count"] = 3, False
    for key in ("before", "after"):
        res[key]["multidirectional"] = vap
        res[key]["summary"]["vAP_p_max_mm"] = 0.0078
    cert = tmp_path / "m.pdf"
    assert write_pose_certificate(cert, res, [("source", "mrun.csv", None)], "2026-12-22 12:00 UTC") == 2
    text = _read(cert)[1].pages[1].extract_text()
    assert "Multi-directional pose accuracy variation vAP" in text and "max vAP_p 0.0078 mm" in text
    assert all(f"{m['vAP_p_mm']:.4f}" in text for m in vap) and "0.00345" in text
    assert "not conforming" in text and "mrun.csv" in text


def _path_result(kind="line"):  # a line: its normal is the same all along
    """AT/RT of 10 cycles of the command path moved 0.2 mm off it, with 5 µm of noise (base frame)."""
    rng = np.random.default_rng(3)
    cube = Cube(centre=np.array([500.0, 0.0, 500.0]), side=200.0, rotation=np.eye(3))
    dense, tangent = iso_test_path(cube, kind).sample(800)
    normal = np.cross(tangent[0], [0.0, 1.0, 0.0])
    off = 0.2 * normal / np.linalg.norm(normal)
    runs = [dense + off + 0.005 * rng.standard_normal(dense.shape) for _ in range(10)]
    command, _ = iso_test_path(cube, kind).sample(100)
    res = evaluate_path(np.vstack(runs), np.repeat(np.arange(1, 11), len(dense)), command, kind, np.eye(4))
    return {"format": "kincal-iso9283-path/1", "path": kind, "frame": "robot base", **res}


def test_path_certificate_is_one_page_with_at_and_rt(tmp_path):
    from kincal.report.certificate import write_path_certificate

    res = _path_result()
    assert res["AT_p_mm"] == pytest.approx(0.2, abs=0.01)
    cert = tmp_path / "path.pdf"
    files = [("stream", "stream.csv", "ab" * 32), ("plan", "path.csv", None), ("calibration", "cal.json", None)]
    assert write_path_certificate(cert, res, "staubli-tx60", files, "2026-12-22 12:00 UTC") == 1
    _, reader = _read(cert)
    assert len(reader.pages) == 1
    text = reader.pages[0].extract_text()
    assert f"AT_p {res['AT_p_mm']:.4f} mm" in text and f"RT_p {res['RT_p_mm']:.4f} mm" in text
    assert "line test path" in text and "stream.csv" in text and "ab" * 32 in text and "2026-12-22" in text
    assert "clause" in text.lower() and "unconfirmed" in text


@pytest.mark.parametrize("bad, fragment", [("nodir/cert.pdf", "does not exist"), ("adir", "adir"),
                                           ("out/", "names a folder")])
def test_a_certificate_that_cannot_be_written_writes_nothing(tmp_path, monkeypatch, capsys, bad, fragment):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "adir").mkdir()
    for name in ("stream.csv", "path.csv", "cal.json", "run.csv"):
        (tmp_path / name).write_text("x\n")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    for argv in (["iso9283", "evaluate", "run.csv", "--cal", "cal.json"],
                 ["iso9283", "evaluate-path", "stream.csv", "--plan", "path.csv", "--cal", "cal.json"]):
        capsys.readouterr()
        assert main([*argv, "-o", "r.json", "--certificate", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--certificate" in err[0] and fragment in err[0]
        assert sorted(p.name for p in tmp_path.rglob("*")) == before  # not even the -o file


@pytest.mark.slow
def test_a_certificate_that_fails_half_written_leaves_nothing(iso_run, tmp_path, monkeypatch, capsys):
    import errno

    import kincal.report.certificate as certificate

    def full_disk(path, pages, title, issued):
        with open(path, "wb") as f:
            f.write(b"%PDF-1.4\n")  # a partial file in the staging place
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(certificate, "_pdf", full_disk)
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    assert main(["iso9283", "evaluate", str(iso_run / "run.csv"), "--cal", str(iso_run / "cal.json"), "-o", "r.json",
                 "--report", "rep", "--certificate", "cert.pdf"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--certificate" in err[0] and "cert.pdf" in err[0] and "No space" in err[0]
    assert list(tmp_path.iterdir()) == []  # neither RESULT.json, the report nor a staged PDF


@pytest.mark.slow
def test_pose_certificate_and_result_carry_the_test_conditions(iso_run, tmp_path, capsys):
    import pandas as pd

    run = pd.read_csv(iso_run / "run.csv")
    run.insert(3, "load_kg", 3.0)  # the plan's column, kept by the run built from it
    run.to_csv(tmp_path / "run.csv", index=False)
    out, cert = tmp_path / "r.json", tmp_path / "c.pdf"
    assert main(["iso9283", "evaluate", str(tmp_path / "run.csv"), "--cal", str(iso_run / "cal.json"), "-o", str(out),
                 "--speed", "100%", "--temperature-c", "19.5", "--certificate", str(cert)]) == 0
    tc = json.loads(out.read_text())["test_conditions"]
    assert tc["load_kg"] == 3.0 and tc["load_pct_of_rated"] == pytest.approx(100.0)  # the TX60's rated 3 kg
    assert tc["speed"] == {"value": 100.0, "unit": "%"} and tc["temperature_c"] == 19.5 and tc["warm_up_min"] is None
    for page in _read(cert)[1].pages:
        text = page.extract_text()
        assert "load 3 kg (100 % of the rated 3 kg)" in text and "speed 100 % of rated" in text
        assert "temperature 19.5 °C" in text and "not stated: warm-up" in text
    capsys.readouterr()
    assert main(["iso9283", "evaluate", str(tmp_path / "run.csv"), "--cal", str(iso_run / "cal.json"), "-o",
                 str(tmp_path / "bad.json"), "--load-kg", "2"]) == 2
    assert "disagrees with the plan's load_kg" in capsys.readouterr().err and not (tmp_path / "bad.json").exists()
