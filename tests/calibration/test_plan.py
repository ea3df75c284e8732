"""Pose planning: the selection algorithm against brute force, the planner's constraints, the CLI."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from kincal.calibration.plan import Tracker, candidate_poses, i_optimal_bound, plan_poses, select_poses
from kincal.cli import main
from kincal.errors import KincalInputError
from kincal.kinematics.transforms import make_T
from kincal.robots import load_robot
from kincal.robots.workspace import Region

TX60 = load_robot("staubli-tx60")
TARGET = make_T(None, np.array([0.0, 0.0, 100.0]))
CUBE = Region((550.0, 0.0, 550.0), 1000.0)


def _logdet(A, idx):
    sel = A[list(idx)].reshape(-1, A.shape[2])
    return np.linalg.slogdet(sel.T @ sel)[1]


def _eig_crit(A, idx, crit):
    sel = A[list(idx)].reshape(-1, A.shape[2])
    s = np.sqrt(np.maximum(np.linalg.eigvalsh(sel.T @ sel), 0))
    return s.min() if crit == "O3" else s.min() ** 2 / s.max()


@pytest.fixture(scope="module")
def blocks():
    rng = np.random.default_rng(7)
    # Rows of unequal information: some candidates carry much more than others.
    return rng.standard_normal((120, 3, 5)) * rng.uniform(0.2, 2.0, size=(120, 1, 1))


def test_d_optimal_exchange_is_a_local_optimum(blocks):
    idx, info = select_poses(blocks, 6, "D")
    assert len(set(idx.tolist())) == 6
    best = _logdet(blocks, idx)
    assert info["final"] == pytest.approx(best, rel=1e-9)
    # No single swap of a design pose for a candidate improves the determinant (brute force).
    for r, c in itertools.product(idx, range(len(blocks))):
        if c in idx:
            continue
        trial = [c if i == r else i for i in idx]
        assert _logdet(blocks, trial) <= best + 1e-9


def test_d_optimal_beats_random_designs(blocks):
    idx, _ = select_poses(blocks, 6, "O1")
    rng = np.random.default_rng(0)
    random_best = max(_logdet(blocks, rng.choice(len(blocks), 6, replace=False)) for _ in range(300))
    assert _logdet(blocks, idx) > random_best


@pytest.mark.parametrize("crit", ["O3", "O4"])
def test_eigenvalue_criteria_improve_on_the_d_design(blocks, crit):
    d_idx, _ = select_poses(blocks, 6, "D")
    idx, info = select_poses(blocks, 6, crit)
    assert info["final"] == pytest.approx(_eig_crit(blocks, idx, crit), rel=1e-9)
    assert info["final"] >= _eig_crit(blocks, d_idx, crit) - 1e-12


def test_i_optimal_exchange_is_a_local_optimum(blocks):
    W = np.einsum("ckm,ckn->mn", blocks[:, :2], blocks[:, :2]) / len(blocks)

    def trace(idx):
        sel = blocks[list(idx)].reshape(-1, blocks.shape[2])
        return np.trace(W @ np.linalg.inv(sel.T @ sel))

    d_idx, _ = select_poses(blocks, 6, "D")
    idx, info = select_poses(blocks, 6, "I", weight=W)
    best = trace(idx)
    assert -info["final"] == pytest.approx(best, rel=1e-9) and best <= trace(d_idx) + 1e-12
    for r, c in itertools.product(idx, range(len(blocks))):
        if c not in idx:
            assert trace([c if i == r else i for i in idx]) >= best - 1e-9


@pytest.mark.parametrize("seed, n", [(113, 4), (233, 3)])
def test_i_optimal_exchange_keeps_its_best_design(seed, n):
    """The determinant exchange before the I exchange can leave a design worse in I than the greedy
    start (these two random pools did: −0.1668 → −0.1709, −9.89 → −10.57); the best design seen is kept."""
    rng = np.random.default_rng(seed)
    assert int(rng.integers(3, 8)) == n  # the draw that made the pool
    A = rng.standard_normal((40, 3, 6)) * rng.uniform(0.1, 3, (1, 1, 6))
    W = np.cov(rng.standard_normal((50, 6)), rowvar=False) + np.eye(6) * 0.1
    idx, info = select_poses(A, n, "I", weight=W)
    assert info["final"] >= info["greedy"] - 1e-12 * abs(info["greedy"])
    sel = A[idx].reshape(-1, 6)
    assert -info["final"] == pytest.approx(np.trace(W @ np.linalg.inv(sel.T @ sel)), rel=1e-9)
    assert len(set(idx.tolist())) == n


def test_i_optimal_bound_brackets_the_relaxed_optimum(blocks):
    from scipy.optimize import minimize

    W = np.einsum("ckm,ckn->mn", blocks[:, :2], blocks[:, :2]) / len(blocks)
    lower, upper, w = i_optimal_bound(blocks, W, tol=1e-4, working=40, rng=1)
    assert lower <= upper < lower * (1 + 1e-4) and w.sum() == pytest.approx(1.0) and w.min() >= 0

    def phi(p):  # an independent solver: SLSQP on the simplex, gradient −trace(A_i M⁻¹ W M⁻¹ A_iᵀ)
        Minv = np.linalg.inv(np.einsum("c,ckm,ckn->mn", p, blocks, blocks))
        return np.trace(W @ Minv), -np.einsum("ckm,mn,ckn->c", blocks, Minv @ W @ Minv, blocks)

    n_c = len(blocks)
    ref = minimize(phi, np.full(n_c, 1.0 / n_c), jac=True, method="SLSQP", bounds=[(0.0, 1.0)] * n_c,
                   constraints=[{"type": "eq", "fun": lambda p: p.sum() - 1.0, "jac": lambda p: np.ones(n_c)}],
                   options={"ftol": 1e-12, "maxiter": 500})
    assert ref.success
    assert lower <= ref.fun * (1 + 1e-9) and ref.fun <= upper * (1 + 1e-3)
    # Every exact design of n poses — the exchange's and random ones — lies above lower / n.
    for n in (6, 10, 20):
        idx, info = select_poses(blocks, n, "I", weight=W)
        assert -info["final"] >= lower / n
        rng = np.random.default_rng(n)
        for _ in range(50):
            sel = blocks[rng.choice(len(blocks), n, replace=False)].reshape(-1, blocks.shape[2])
            assert np.trace(W @ np.linalg.inv(sel.T @ sel)) >= lower / n


def test_accuracy_region_is_where_the_predicted_error_is_averaged():
    from kincal.calibration.identify import Weights, identification_jacobian
    from kincal.calibration.plan import design_measurements
    from kincal.kinematics.convert import convert

    corner = Region((450.0, 250.0, 300.0), 300.0)
    pool = candidate_poses(TX60, 1500, 4, flange_T_target=TARGET)  # anywhere in reach
    kw = dict(criterion="I", candidates=pool, flange_T_target=TARGET, seed=5, n_random=3)
    everywhere, there = plan_poses(TX60, 20, **kw), plan_poses(TX60, 20, accuracy_region=corner, **kw)
    assert there.accuracy_region == corner and everywhere.accuracy_region is None
    # Independently: the mean position variance over fresh configurations with the target in the corner.
    model = convert(TX60.model, "zrm")
    model = model.with_frames(tool=model.tool @ TARGET)
    cols = [model.error_names.index(nm) for nm in there.identifiable]

    def jac(q, position_only):
        m = design_measurements(model, TX60.to_model_joints(q), position_only)
        return identification_jacobian(model, m, Weights.from_measurements(m), "position" if position_only
                                       else "pose")[:, :, cols]

    Jt = jac(candidate_poses(TX60, 3000, 99, region=corner, flange_T_target=TARGET, limit_margin=0.0), True) * 0.02

    def sigma(plan):
        J = jac(plan.q, False).reshape(-1, len(cols))
        return np.sqrt(np.einsum("ckm,mn,ckn->", Jt, np.linalg.inv(J.T @ J), Jt) / len(Jt))

    assert there.predicted_sigma_mm == pytest.approx(sigma(there), rel=0.05)
    assert sigma(there) < sigma(everywhere)
    assert there.bound_sigma_mm <= there.predicted_sigma_mm


def test_tracker_keeps_the_arm_clear_of_its_head():
    q = np.deg2rad([[0.0, 30.0, 60.0, 0.0, 45.0, 0.0], [90.0, 0.0, 90.0, 0.0, 45.0, 0.0]])
    from kincal.calibration.plan import _link_points

    elbow = _link_points(TX60.model, q[:1])[0, 3:5].mean(axis=0)  # a point on the forearm of pose 0
    trk = Tracker(tuple(elbow + [0.0, 0.0, 150.0]), clearance_mm=200.0)
    assert trk.clear_of(TX60.model, q).tolist() == [False, True]
    assert Tracker(trk.position, clearance_mm=100.0).clear_of(TX60.model, q[:1]).tolist() == [True]


def test_tracker_visibility_geometry():
    trk = Tracker((3000.0, 0.0, 0.0), acceptance_deg=30.0)

    def target_facing(angle_deg, x=0.0):
        a = np.deg2rad(angle_deg)
        # z axis of the target at `angle_deg` from +x (towards the tracker), in the x–y plane
        z = np.array([np.cos(a), np.sin(a), 0.0])
        y = np.array([0.0, 0.0, 1.0])
        R = np.column_stack([np.cross(y, z), y, z])
        return make_T(R, np.array([x, 0.0, 0.0]))

    T = np.stack([target_facing(0), target_facing(29), target_facing(31), target_facing(0, x=2500.0),
                  target_facing(180)])
    assert trk.visible(T).tolist() == [True, True, False, False, False]  # 500 mm < 800 mm minimum range


@pytest.mark.slow
def test_plan_respects_limits_region_and_tracker():
    trk = Tracker((2500.0, 500.0, 800.0), acceptance_deg=30.0)
    p = plan_poses(TX60, 15, candidates=1500, region=CUBE, tracker=trk, flange_T_target=TARGET, seed=3, n_random=5)
    margin = np.deg2rad(5.0)
    assert np.all(p.q >= TX60.limits[:, 0] + margin - 1e-12) and np.all(p.q <= TX60.limits[:, 1] - margin + 1e-12)
    T = TX60.model.with_frames(tool=TX60.model.tool @ TARGET).fk(TX60.to_model_joints(p.q))
    assert CUBE.contains(T[:, :3, 3]).all()
    d = np.asarray(trk.position) - T[:, :3, 3]
    ang = np.degrees(np.arccos(np.einsum("ni,ni->n", T[:, :3, 2], d) / np.linalg.norm(d, axis=1)))
    assert ang.max() <= 30.0
    assert p.analysis.rank == 30 and len(p.identifiable) == 30
    assert p.index > p.random_index.mean()


def test_plan_predicts_its_accuracy_and_i_lowers_it():
    pool = candidate_poses(TX60, 1500, 8, region=CUBE, flange_T_target=TARGET)
    d = plan_poses(TX60, 15, candidates=pool, flange_T_target=TARGET, seed=2, n_random=10)
    i = plan_poses(TX60, 15, criterion="I", candidates=pool, flange_T_target=TARGET, seed=2, n_random=10)
    assert i.predicted_sigma_mm <= d.predicted_sigma_mm * (1 + 1e-9)
    assert d.predicted_sigma_mm < d.random_predicted_sigma_mm.mean()
    assert i.index == -i.predicted_sigma_mm and np.all(i.random_index == -i.random_predicted_sigma_mm)


def test_plan_position_only_counts_27_parameters():
    # An SMR off the joint-6 axis: position-only data see 4R + 6 − 3 = 27 parameters ...
    off_axis = make_T(None, np.array([30.0, 0.0, 100.0]))
    p = plan_poses(TX60, 12, position_only=True, candidates=1000, region=CUBE, flange_T_target=off_axis, seed=1,
                   n_random=3)
    assert len(p.identifiable) == 27 and p.error_model == "position" and p.analysis.rank == 27
    # ... but on the axis joint 6 turns the point about itself: two directions of joint 6's axis line are
    # invisible (the priority-order QR then fixes two length coordinates downstream of them).
    p = plan_poses(TX60, 12, position_only=True, candidates=1000, region=CUBE, flange_T_target=TARGET, seed=1,
                   n_random=3)
    assert len(p.identifiable) == 25


def test_candidates_reuse_the_simulator_sampler():
    q = candidate_poses(TX60, 50, 5, region=CUBE, flange_T_target=TARGET, limit_margin=0.0)
    from kincal.robots.workspace import sample_poses

    assert np.array_equal(q, sample_poses(TX60, 50, 5, region=CUBE, target=TARGET))


@pytest.mark.parametrize("kwargs, fragment", [
    ({"n_poses": 5}, "too few"),
    ({"n_poses": 20, "region": Region((5000.0, 0.0, 0.0), 100.0)}, "--region"),
    ({"n_poses": 20, "tracker": Tracker((100.0, 0.0, 300.0))}, "inside robot"),
])
def test_plan_bad_input(kwargs, fragment):
    with pytest.raises(KincalInputError, match=fragment):
        plan_poses(TX60, candidates=300, **kwargs)


def test_cli_plan_writes_plain_joint_csv(tmp_path, capsys):
    out = tmp_path / "plan.csv"
    args = ["plan", "staubli-tx60", "--poses", "15", "-o", str(out), "--candidates", "800", "--seed", "4",
            "--region", "cube:550,0,550,1000", "--target", "0,0,100", "--criterion", "O1"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "O1 of the plan" in text and "random plans" in text and "no plan of 15 of these candidates" in text
    first = out.read_text().splitlines()[0]
    assert first == "q1,q2,q3,q4,q5,q6"
    df = pd.read_csv(out)
    assert list(df.columns) == [f"q{i}" for i in range(1, 7)] and len(df) == 15
    ref = plan_poses(TX60, 15, criterion="O1", candidates=800, region=CUBE, flange_T_target=TARGET, seed=4)
    np.testing.assert_allclose(df.to_numpy(), np.rad2deg(ref.q), rtol=0, atol=1e-9)


@pytest.mark.parametrize("extra, fragment", [
    (["--poses", "3"], "too few"),
    (["--poses", "20", "--region", "cube:5000,0,0,100"], "--region"),
    (["--poses", "20", "--tracker", "0,0,200"], "inside robot"),
    (["--poses", "20", "--tracker", "2500,0"], "--tracker"),
    (["--poses", "20", "--target", "a,b,c"], "--target"),
    (["--poses", "20", "--accuracy-region", "cube:1,2,3"], "--accuracy-region"),
    (["--poses", "20", "--accuracy-region", "cube:5000,0,0,100"], "--accuracy-region"),
])
def test_cli_plan_bad_input_writes_nothing(tmp_path, capsys, extra, fragment):
    out = tmp_path / "plan.csv"
    code = main(["plan", "staubli-tx60", "-o", str(out), "--candidates", "300", *extra])
    _, err = capsys.readouterr()
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("kincal: error:") and fragment in lines[0]
    assert not out.exists()


def test_cli_plan_accuracy_region(tmp_path, capsys):
    out = tmp_path / "plan.csv"
    args = ["plan", "staubli-tx60", "--poses", "15", "-o", str(out), "--candidates", "800", "--seed", "4",
            "--criterion", "I", "--accuracy-region", "cube:550,0,550,1000", "--target", "0,0,100"]
    assert main(args) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "after calibration in the box centred at (550, 0, 550) mm" in text
    ref = plan_poses(TX60, 15, criterion="I", candidates=800, flange_T_target=TARGET, seed=4, accuracy_region=CUBE)
    np.testing.assert_allclose(pd.read_csv(out).to_numpy(), np.rad2deg(ref.q), rtol=0, atol=1e-9)
    assert f"plan {ref.predicted_sigma_mm:.4f} mm" in text and f"below {ref.bound_sigma_mm:.4f} mm" in text


def test_simulator_measures_given_configurations():
    from kincal.sim.simulate import simulate_sets
    from kincal.sim.truth import measure

    (cal,), truth = simulate_sets(TX60, (5,), 3)
    q = candidate_poses(TX60, 200, 1, flange_T_target=TARGET)
    m = measure(truth, q, 7)
    assert np.array_equal(m.q, q) and m.full_pose
    T = truth.true_poses(q)
    z = (m.position - T[:, :3, 3]) / m.sigma_p[:, None]
    assert 0.8 < z.std() < 1.2 and np.abs(z).max() < 5.5  # noise of the stated σ, no bias
    np.testing.assert_array_equal(measure(truth, q, 7).position, m.position)  # seeded
    np.testing.assert_array_equal(measure(truth, q, 7, orientation=False).position, m.position)


def test_plan_d_index_is_the_determinant_root():
    p = plan_poses(TX60, 15, criterion="D", candidates=800, region=CUBE, flange_T_target=TARGET, seed=6, n_random=8)
    s = p.analysis.singular_values
    assert p.index == pytest.approx(np.prod(s ** (2.0 / len(s))), rel=1e-9)
    assert p.index > p.random_index.max()
