"""Empirical Bayes / ARD (calibration/ard.py): the evidence fixed point and the prior it gives."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from kincal.calibration.ard import CAP, ard_prior, evidence_fixed_point, groups_of
from kincal.calibration.calibrate import calibrate, validate
from kincal.calibration.identify import Weights, analyze, fit_rig, levenberg_marquardt
from kincal.calibration.levels import coordinate_roles
from kincal.calibration.start import starting_model
from kincal.robots import load_robot
from kincal.sim.simulate import simulate_sets


def _log_evidence(X, y, alpha, s2, mask):
    """log p(y | α, s²) of y = Xw + e, e ~ N(0, s² I), w_i ~ N(0, 1/α_i), a flat (improper) prior where
    not ``mask``, up to a constant: the Gaussian integral over w in closed form,
    −E(μ) − ½ log|XᵀX/s² + A| + ½ Σ log α_i − (n/2) log s², E(w) = ‖y − Xw‖²/(2s²) + ½ wᵀAw at its
    minimum μ."""
    a = np.where(mask, alpha, 0.0)
    Hp = X.T @ X / s2 + np.diag(a)
    mu = np.linalg.solve(Hp, X.T @ y / s2)
    E = np.sum((y - X @ mu) ** 2) / (2 * s2) + 0.5 * mu @ (a * mu)
    return -E - 0.5 * np.linalg.slogdet(Hp)[1] + 0.5 * np.sum(np.log(a[mask])) - 0.5 * len(y) * np.log(s2)


def _toy(seed, w, n=30):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, len(w)))
    return X, X @ np.asarray(w, float) + rng.normal(scale=0.5, size=n)


def _brute(X, y, mask, groups):
    """The evidence maximum over (log α per group, log s²) by a numerical optimiser."""
    ids = np.unique(groups[mask])

    def neg(theta):
        alpha = np.zeros(len(mask))
        for k, t in zip(ids, theta[:-1]):
            alpha[mask & (groups == k)] = np.exp(t)
        return -_log_evidence(X, y, alpha, np.exp(theta[-1]), mask)

    best = minimize(neg, np.zeros(len(ids) + 1), method="Nelder-Mead",
                    options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 20000, "maxfev": 20000})
    return np.exp(best.x[:-1]), np.exp(best.x[-1]), -best.fun


@pytest.mark.parametrize("groups", [None, [0, 0, 1, 2]])
def test_the_fixed_point_is_the_evidence_maximum_of_a_linear_model(groups):
    """y = Xw + e with every coefficient supported (|w| ≫ its standard error) and one flat coordinate:
    MacKay's fixed point gives the α (per coordinate or per group) and s² the numerical maximum of the
    closed-form evidence gives, to 1e-3 relative."""
    X, y = _toy(1, [1.5, -0.8, 0.6, 3.0])
    mask = np.array([True, True, True, False])
    g = np.arange(4) if groups is None else np.asarray(groups)
    ev = evidence_fixed_point(X.T @ X, X.T @ y, float(y @ y), len(y), mask, g)
    assert ev.converged and not ev.pruned.any()
    alpha, s2 = ev.information / ev.s2, ev.s2
    a_b, s2_b, _ = _brute(X, y, mask, g)
    assert s2 == pytest.approx(s2_b, rel=1e-3)
    ids = np.unique(g[mask])
    for k, a in zip(ids, a_b):
        assert np.all(np.abs(alpha[mask & (g == k)] / a - 1) < 1e-3), (alpha, a_b)
    # the mean is the MAP estimate under that prior, γ the posterior's share of the data
    H = X.T @ X + np.diag(ev.information)
    assert np.allclose(ev.mean, np.linalg.solve(H, X.T @ y))
    assert np.allclose(ev.gamma[mask], 1 - ev.information[mask] * np.diag(np.linalg.inv(H))[mask])
    assert ev.gamma[~mask] == pytest.approx(1.0)


def test_an_irrelevant_coordinate_is_pruned_exactly_where_the_evidence_grows_without_bound():
    """A coefficient that is 0 in truth, 12 noise draws: where the fixed point drives its α to the cap
    (γ ≈ 0; 7 of the 12 draws, those whose estimate is within about one standard error of 0), the
    closed-form evidence rises monotonically with that α, the other α at the fixed point; where it
    keeps the coordinate, the evidence has an interior maximum in that α (brute force, 1e-3)."""
    pruned = 0
    for seed in range(12):
        X, y = _toy(seed, [1.5, -0.8, 0.0])
        mask = np.ones(3, bool)
        ev = evidence_fixed_point(X.T @ X, X.T @ y, float(y @ y), len(y), mask)
        assert ev.converged and not ev.pruned[:2].any()
        alpha = ev.information / ev.s2
        lev = [_log_evidence(X, y, np.array([alpha[0], alpha[1], a3]), ev.s2, mask) for a3 in np.logspace(-2, 8, 21)]
        if ev.pruned[2]:
            pruned += 1
            assert ev.information[2] == pytest.approx(CAP * (X.T @ X)[2, 2])
            assert np.all(np.diff(lev) > -1e-9), seed
        else:
            a_b, s2_b, _ = _brute(X, y, mask, np.arange(3))
            assert np.allclose(alpha, a_b, rtol=1e-3) and ev.s2 == pytest.approx(s2_b, rel=1e-3), seed
    assert pruned == 7


def test_groups_never_mix_units():
    names = ["u3.w1", "u3.w2", "b3.x", "b3.y", "b4.x"]
    units = ["rad", "rad", "mm", "mm", "mm"]
    assert list(groups_of(names, units, "coordinate")) == [0, 1, 2, 3, 4]
    assert list(groups_of(names, units, "vector")) == [0, 0, 1, 1, 2]
    assert list(groups_of(names, units, "unit")) == [0, 0, 1, 1, 1]
    with pytest.raises(ValueError):
        groups_of(names, units, "joint")


@pytest.mark.parametrize("grouping", ["unit", "vector"])
def test_ard_keeps_the_complete_model_where_the_data_support_it(grouping):
    """A well-posed TX60 twin (50 poses over the workspace): the evidence prunes no coordinate (or one
    at most), leaves nearly the whole complete count effective (Σγ), and the MAP fit with its prior is
    the complete model's held-out error to 1 %."""
    robot = load_robot("staubli-tx60")
    (meas, val), _ = simulate_sets(robot, [50, 60], seed=2)
    m = robot.model_measurements(meas)
    w = Weights.from_measurements(m)
    before = fit_rig(starting_model(robot.model, "zrm"), m, w, "pose")[1]
    an = analyze(before, m, w, "pose", free=set(before.error_names))
    fit = levenberg_marquardt(before, m, an.kept, w, "pose")
    roles = coordinate_roles(before)
    family = [n for n in fit.free if roles[n] in ("zero", "geometry")]
    prior, rec = ard_prior(before, m, fit.free, family, w, "pose", grouping=grouping, first=fit)
    assert len(rec["pruned"]) <= 1, rec["pruned"]
    assert rec["effective_parameters"] >= len(fit.free) - 3, (rec["effective_parameters"], len(fit.free))
    geo = calibrate(robot, meas, "zrm-mdh")
    ard = calibrate(robot, meas, "zrm-mdh", prior=prior, fixed=an.redundant)  # held, as --level auto holds them
    e_geo, e_ard = (validate(r, val)["after"]["pos_mean"] for r in (geo, ard))
    assert e_ard <= 1.01 * e_geo, (e_ard, e_geo)


@pytest.mark.slow
def test_auto_with_an_ard_candidate_records_it_and_its_file_reads_back(monkeypatch, tmp_path):
    """``--level auto`` with the ARD candidate (``ARD_GROUPINGS``): on the ill-posed TX60 twin (15 noisy
    poses in a 150 mm cube, seed 1) the cross-validation chooses it; the final fit is the complete
    model's coordinates under its prior, the record names every prior σ, and the CAL.json reads back
    (json, then kincal's checked reader)."""
    import json

    import kincal.calibration.auto as auto
    from kincal.io.calfile import calibration_from_dict, calibration_to_dict
    from kincal.robots.workspace import Region, travel_centre
    from kincal.sim.rig import random_rig

    monkeypatch.setattr(auto, "ARD_GROUPINGS", ("unit",))
    robot = load_robot("staubli-tx60")
    rig = random_rig(np.random.default_rng(1), centre_mm=travel_centre(robot), mpe_const_mm=0.5)
    (meas, val), _ = simulate_sets(robot, [15, 100], seed=1, region=[Region((500, 0, 550), 150.0), None], rig=rig)
    res = calibrate(robot, meas, "zrm-mdh", level="auto")
    ms = res.options["model_selection"]
    assert ms["chosen"] == "ard-unit" and ms["level"] == "geometric" and not ms["dropped"]
    assert "ard-unit" in {c["name"] for c in ms["candidates"]}
    rec = ms["ard"]["ard-unit"]
    assert res.options["prior"]["coordinates"] == len(rec["prior_sigma"]) > 0
    assert all(s > 0 for s in rec["prior_sigma"].values())
    geo = calibrate(robot, meas, "zrm-mdh")
    assert set(res.fit.free) == set(geo.fit.free)
    assert validate(res, val)["after"]["pos_mean"] < validate(geo, val)["after"]["pos_mean"]
    path = tmp_path / "cal.json"
    path.write_text(json.dumps(calibration_to_dict(res)))
    back = calibration_from_dict(json.loads(path.read_text()))
    assert back.data["model_selection"]["chosen"] == "ard-unit" and "ard-unit" in back.data["model_selection"]["ard"]


def test_the_log_evidence_at_the_fixed_point_ranks_groupings_as_the_closed_form():
    """The Evidence's log evidence differs from the closed form by one constant of the data (the same
    for every grouping), so differences between groupings are the closed form's."""
    X, y = _toy(1, [1.5, -0.8, 0.6, 3.0])
    mask = np.array([True, True, True, False])
    gaps = []
    for g in (np.arange(4), np.array([0, 0, 1, 2]), np.array([0, 0, 0, 1])):
        ev = evidence_fixed_point(X.T @ X, X.T @ y, float(y @ y), len(y), mask, g)
        gaps.append(ev.log_evidence - _log_evidence(X, y, ev.information / ev.s2, ev.s2, mask))
    assert np.ptp(gaps) < 1e-9, gaps
