"""Predicted accuracy: covariance propagation against Monte Carlo, the simulator's measured errors, CAL.json,
predict --uncertainty, accuracy maps and cross-validation."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from kincal.calibration.calibrate import calibrate, cross_validate
from kincal.calibration.identify import error_statistics
from kincal.calibration.uncertainty import (
    ParameterCovariance,
    expected_norm,
    from_calibration,
    pose_covariance,
    predicted_mean_error,
    predicted_sigma,
)
from kincal.cli import main
from kincal.errors import KincalInputError
from kincal.io.calfile import load_calibration, save_calibration
from kincal.io.measurements import write_joints, write_measurements
from kincal.kinematics.transforms import matrix_to_quat
from kincal.measurements import Measurements
from kincal.robots import load_robot
from kincal.robots.workspace import paper_cube
from kincal.sim.simulate import simulate_sets

TX60 = load_robot("staubli-tx60")


def _truth_meas(truth, meas):
    T = truth.true_poses(meas.q)
    return Measurements(q=meas.q, position=T[:, :3, 3], quaternion=matrix_to_quat(T[:, :3, :3]))


@pytest.fixture(scope="module")
def calibrated():
    (cal, test), truth = simulate_sets(TX60, (30, 40), 11, region=paper_cube())
    return calibrate(TX60, cal, "zrm-mdh"), cal, test, truth


def test_expected_norm_matches_closed_forms_and_monte_carlo():
    assert expected_norm(4.0 * np.eye(3)) == pytest.approx(2.0 * np.sqrt(8 / np.pi), rel=1e-6)
    assert expected_norm(np.diag([9.0, 0.0, 0.0])) == pytest.approx(3.0 * np.sqrt(2 / np.pi), rel=1e-6)
    rng = np.random.default_rng(0)
    L = rng.standard_normal((3, 3))
    C = L @ L.T
    x = rng.multivariate_normal(np.zeros(3), C, size=400_000)
    assert expected_norm(C) == pytest.approx(np.linalg.norm(x, axis=1).mean(), rel=5e-3)
    assert expected_norm(np.stack([C, 2 * C])).shape == (2,)


def test_pose_covariance_matches_monte_carlo_over_parameters(calibrated):
    res = calibrated[0]
    cov = ParameterCovariance.from_fit(res.fit)
    q = calibrated[2].q[:5]
    # Propagate draws of the free coordinates through the model itself (no Jacobian): the spread of the
    # predicted positions must match J Σ Jᵀ.
    rng = np.random.default_rng(1)
    draws = rng.multivariate_normal(np.zeros(len(cov.free)), cov.matrix, size=1000)
    full = np.zeros((len(draws), len(cov.model.error_names)))
    full[:, cov.columns] = draws
    p = np.stack([cov.model.retract(d).fk(q)[:, :3, 3] for d in full])  # (S, N, 3)
    mc = np.einsum("sni,snj->nij", p - p.mean(0), p - p.mean(0)) / (len(p) - 1)
    C = pose_covariance(cov, q)[:, :3, :3]
    tr_mc, tr = np.trace(mc, axis1=1, axis2=2), np.trace(C, axis1=1, axis2=2)
    np.testing.assert_allclose(tr_mc, tr, rtol=0.15)  # MC error of a variance from 1000 draws: ~4.5 %
    sig = predicted_sigma(cov, q)
    np.testing.assert_allclose(sig["sigma_pos_mm"] ** 2, sig["sigma_x_mm"] ** 2 + sig["sigma_y_mm"] ** 2
                               + sig["sigma_z_mm"] ** 2, rtol=1e-12)
    # σ of the position norm does not depend on the axes it is expressed in.
    np.testing.assert_allclose(predicted_sigma(cov, q, frame=res.tracker_T_base)["sigma_pos_mm"],
                               sig["sigma_pos_mm"], rtol=1e-10)


def test_predicted_mean_error_agrees_with_the_simulator():
    """Mean over seeds: prediction vs the measured validation error, against the truth and the measurements."""
    pred_true, meas_true, pred_meas, meas_meas = [], [], [], []
    for seed in (1, 2, 3, 4):
        (cal, test), truth = simulate_sets(TX60, (30, 40), seed, region=paper_cube())
        res = calibrate(TX60, cal, "zrm-mdh")
        cov = ParameterCovariance.from_fit(res.fit)
        pred_true.append(predicted_mean_error(cov, test.q))
        meas_true.append(error_statistics(res.model, _truth_meas(truth, test), frame=res.tracker_T_base)["pos_mean"])
        pred_meas.append(predicted_mean_error(cov, test.q, test.sigma_p))
        meas_meas.append(error_statistics(res.model, test, frame=res.tracker_T_base)["pos_mean"])
    assert np.mean(pred_true) == pytest.approx(np.mean(meas_true), rel=0.25)
    assert np.mean(pred_meas) == pytest.approx(np.mean(meas_meas), rel=0.25)
    # Measurement noise adds: the prediction against measurements is larger than against the truth.
    assert np.all(np.array(pred_meas) > np.array(pred_true))


def test_cal_json_carries_the_covariance(calibrated, tmp_path):
    res = calibrated[0]
    path = tmp_path / "cal.json"
    save_calibration(res, path)
    d = json.loads(path.read_text())
    block = d["covariance"]
    C = np.array(block["matrix"])
    assert C.shape == (len(block["free"]),) * 2 == (len(res.fit.free),) * 2
    np.testing.assert_allclose(C, C.T, atol=1e-15)
    assert np.linalg.eigvalsh(C).min() > 0
    np.testing.assert_allclose(np.sqrt(np.diag(C)), res.fit.std, rtol=1e-10)
    assert block["convention"] == res.identified_model.convention == "zrm"
    cov = from_calibration(load_calibration(path))
    q = calibrated[2].q
    np.testing.assert_allclose(predicted_sigma(cov, q)["sigma_pos_mm"],
                               predicted_sigma(ParameterCovariance.from_fit(res.fit), q)["sigma_pos_mm"], rtol=1e-8)


def test_cal_json_without_covariance_is_a_clear_error(calibrated, tmp_path):
    path = tmp_path / "cal.json"
    save_calibration(calibrated[0], path)
    d = json.loads(path.read_text())
    d["covariance"] = None  # what kincal writes when the fit's covariance is not finite
    path.write_text(json.dumps(d))
    with pytest.raises(KincalInputError, match="no parameter covariance"):
        from_calibration(load_calibration(path))
    d["covariance"] = json.loads(json.dumps(ParameterCovariance.from_fit(calibrated[0].fit).matrix.tolist()))
    path.write_text(json.dumps(d))
    with pytest.raises(KincalInputError, match="key covariance"):
        load_calibration(path)


@pytest.fixture(scope="module")
def cal_file(calibrated, tmp_path_factory):
    folder = tmp_path_factory.mktemp("unc")
    save_calibration(calibrated[0], folder / "cal.json")
    write_joints(folder / "joints.csv", calibrated[2].q[:7])
    return folder


def test_cli_predict_uncertainty_columns(cal_file, calibrated):
    out = cal_file / "pred.csv"
    assert main(["predict", str(cal_file / "cal.json"), str(cal_file / "joints.csv"), "-o", str(out),
                 "--uncertainty"]) == 0
    df = pd.read_csv(out, comment="#")
    for c in ("sigma_pos_mm", "sigma_x_mm", "sigma_y_mm", "sigma_z_mm", "sigma_rot_mrad"):
        assert c in df.columns and np.all(df[c] > 0)
    ref = predicted_sigma(ParameterCovariance.from_fit(calibrated[0].fit), calibrated[2].q[:7])
    np.testing.assert_allclose(df["sigma_pos_mm"], ref["sigma_pos_mm"], rtol=1e-9)


def test_cli_accuracy_map(cal_file, capsys):
    out = cal_file / "map.csv"
    assert main(["accuracy", str(cal_file / "cal.json"), "-o", str(out), "--region", "cube:500,0,550,500",
                 "--points", "200"]) == 0
    assert "median" in capsys.readouterr().out
    assert out.read_text().splitlines()[0].startswith("q1,")
    df = pd.read_csv(out)
    assert len(df) == 200
    xyz = df[["x_mm", "y_mm", "z_mm"]].to_numpy()
    # Positions are the calibrated target's in the robot base frame; the box test used the nominal model.
    assert np.all(np.abs(xyz - [500, 0, 550]) <= 250 + 5)
    assert np.all(df["sigma_pos_mm"] > 0) and np.all(df["sigma_pos_mm"] < 0.1)


def test_cli_accuracy_unreachable_region_writes_nothing(cal_file, capsys):
    out = cal_file / "nomap.csv"
    assert main(["accuracy", str(cal_file / "cal.json"), "-o", str(out), "--region", "cube:9000,0,0,10",
                 "--points", "10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--region" in err[0]
    assert not out.exists()


def test_cross_validation_folds_partition_the_poses(calibrated):
    cal = calibrated[1]
    cv = cross_validate(TX60, cal, 3, method="zrm")
    rows = sorted(r for f in cv["folds"] for r in f["rows"])
    assert rows == sorted(cal.rows.tolist())
    assert [f["n_test"] for f in cv["folds"]] == [10, 10, 10] and all(f["n_train"] == 20 for f in cv["folds"])
    pooled = np.mean([f["pos_mean"] for f in cv["folds"]])  # equal fold sizes: the pooled mean is their mean
    assert cv["total"]["pos_mean"] == pytest.approx(pooled, rel=1e-12)
    assert cv == cross_validate(TX60, cal, 3, method="zrm")  # seeded


@pytest.mark.parametrize("k", [1, 31])
def test_cross_validation_bad_k(calibrated, k):
    with pytest.raises(KincalInputError, match="--cv"):
        cross_validate(TX60, calibrated[1], k)


def test_cli_calibrate_cv(calibrated, tmp_path, capsys):
    meas = tmp_path / "meas.csv"
    write_measurements(meas, calibrated[1])
    out = tmp_path / "cal.json"
    assert main(["calibrate", str(meas), "--robot", "staubli-tx60", "-o", str(out), "--cv", "3"]) == 0
    assert "3-fold cross-validation" in capsys.readouterr().out
    cv = json.loads(out.read_text())["cross_validation"]
    assert cv["k"] == 3 and len(cv["folds"]) == 3 and cv["total"]["n"] == 30
    for k in ("1", "31"):
        bad = tmp_path / f"bad{k}.json"
        assert main(["calibrate", str(meas), "--robot", "staubli-tx60", "-o", str(bad), "--cv", k]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--cv" in err[0]
        assert not bad.exists()


def test_cli_calibrate_report_shows_predicted_accuracy_and_cv(calibrated, tmp_path):
    import matplotlib.image

    (cal, val), _ = simulate_sets(TX60, (30, 20), 12, region=paper_cube())
    write_measurements(tmp_path / "m.csv", cal)
    write_measurements(tmp_path / "v.csv", val)
    rep = tmp_path / "rep"
    assert main(["calibrate", str(tmp_path / "m.csv"), "--robot", "staubli-tx60", "-o", str(tmp_path / "c.json"),
                 "--validate", str(tmp_path / "v.csv"), "--report", str(rep), "--cv", "3"]) == 0
    html = (rep / "index.html").read_text()
    assert "Predicted accuracy" in html and "accuracy_map.png" in html
    cv = json.loads((tmp_path / "c.json").read_text())["cross_validation"]
    assert "3-fold cross-validation by pose" in html and f"{cv['total']['pos_mean']:.4f}" in html
    img = matplotlib.image.imread(rep / "accuracy_map.png")
    assert img.ndim == 3 and img.shape[0] > 100
    # The predicted mean validation error (against the measurements) is stated next to the measured one.
    m = re.search(r"predicted / measured</td><td>([0-9.]+) / ([0-9.]+) mm", html)
    assert m and float(m.group(1)) == pytest.approx(float(m.group(2)), rel=0.5)


def test_cli_predict_uncertainty_position_only(tmp_path):
    (cal,), _ = simulate_sets(TX60, (30,), 5, region=paper_cube(), orientation=False)
    write_measurements(tmp_path / "m.csv", cal)
    write_joints(tmp_path / "j.csv", cal.q[:4])
    assert main(["calibrate", str(tmp_path / "m.csv"), "--robot", "staubli-tx60", "-o", str(tmp_path / "c.json")]) == 0
    assert main(["predict", str(tmp_path / "c.json"), str(tmp_path / "j.csv"), "-o", str(tmp_path / "p.csv"),
                 "--uncertainty"]) == 0
    df = pd.read_csv(tmp_path / "p.csv")
    assert list(df.columns) == [f"q{i}" for i in range(1, 7)] + ["x", "y", "z", "sigma_pos_mm", "sigma_x_mm",
                                                                 "sigma_y_mm", "sigma_z_mm"]
    assert np.all(df["sigma_pos_mm"] > 0)
