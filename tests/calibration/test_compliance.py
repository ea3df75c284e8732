"""Joint compliance identified with the geometry (kincal.calibration.compliance)."""

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
import yaml

from kincal.calibration.calibrate import calibrate
from kincal.calibration.compliance import ComplianceModel, bodies_from_dynamics, lumped_bodies, parse_mass
from kincal.cli import main
from kincal.errors import KincalInputError
from kincal.io.measurements import write_measurements
from kincal.kinematics.convert import convert
from kincal.robots import load_robot, robot_from_dict, robot_to_dict
from kincal.sim.dynamics import cad_dynamics
from kincal.sim.simulate import simulate_sets

TX60 = load_robot("staubli-tx60")


@pytest.fixture(scope="module")
def experiments():
    """Seeded experiments (TX60, 50 calibration + 40 validation poses), compliance on and off."""
    out = {}
    for comp in (True, False):
        # Seed 1: the fit turns ZRM link frames by 90° about their axes (mass points must not follow).
        (cal, val), truth = simulate_sets(TX60, (50, 40), seed=1, compliance=comp)
        robot = dataclasses.replace(TX60, dynamics=cad_dynamics(TX60, truth.rig.flange_T_target))
        floor = float(np.linalg.norm(val.position - truth.true_poses(val.q)[:, :3, 3], axis=1).mean())
        res = {form: calibrate(robot, cal, validation=val, compliance=form) for form in (None, "dynamics", "lumped")}
        out[comp] = (res, floor, truth)
    return out


@pytest.mark.parametrize("form", ["dynamics", "lumped"])
def test_jacobian_matches_finite_differences(form):
    (cal,), truth = simulate_sets(TX60, (4,), seed=3)
    geo = convert(TX60.model, "zrm")
    bodies = (bodies_from_dynamics(cad_dynamics(TX60, truth.rig.flange_T_target), TX60.model, geo)
              if form == "dynamics" else lumped_bodies())
    rng = np.random.default_rng(0)
    m = ComplianceModel(geo, bodies)
    m = ComplianceModel(geo, bodies, rng.normal(scale=5.0 if form == "dynamics" else 50.0, size=len(m.theta)))
    J = m.jacobian(cal.q)
    eps = 1e-4
    for j in range(len(geo.error_names), len(m.error_names)):  # the compliance columns are exact
        d = np.zeros(len(m.error_names))
        d[j] = eps
        dp = (m.retract(d).fk(cal.q)[:, :3, 3] - m.retract(-d).fk(cal.q)[:, :3, 3]) / (2 * eps)
        assert np.allclose(dp, J[:, :3, j], atol=1e-6 * max(1.0, np.abs(J[:, :3, j]).max())), m.error_names[j]


def test_zero_compliance_is_the_rigid_arm():
    geo = convert(TX60.model, "zrm")
    q = np.random.default_rng(1).uniform(-1, 1, (5, 6))
    assert np.allclose(ComplianceModel(geo, lumped_bodies()).fk(q), geo.fk(q))


def test_gravity_torque_against_energy_gradient():
    """τ_i = −∂V/∂q_i with V = −Σ m g·r: finite differences of the potential energy of the mass points."""
    (cal,), truth = simulate_sets(TX60, (1,), seed=3)
    geo = convert(TX60.model, "zrm")
    m = ComplianceModel(geo, bodies_from_dynamics(cad_dynamics(TX60, truth.rig.flange_T_target), TX60.model, geo))
    b = m.bodies
    from kincal.calibration.compliance import _link_frames

    def energy(q):  # J, mm → m
        Lb = _link_frames(geo, q[None])[0][b.link]
        r = np.einsum("bij,bj->bi", Lb[:, :3, :3], b.com_mm) + Lb[:, :3, 3]
        return -float(np.sum(b.mass_kg[:, None] * b.gravity_base * r)) / 1000.0

    q = cal.q[0]
    tau = m.gravity_torques(q)[0]
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = 1e-6
        assert tau[i] == pytest.approx(-(energy(q + dq) - energy(q - dq)) / 2e-6, abs=1e-4)


def test_compliance_closes_the_gap(experiments):
    res, floor, _ = experiments[True]
    geo = res[None].validation["after"]["pos_mean"]
    for form in ("dynamics", "lumped"):
        after = res[form].validation["after"]["pos_mean"]
        assert (geo - after) / (geo - floor) >= 0.8, form
        assert not [w for w in res[form].warnings if w.code.startswith("compliance")]


def test_dynamics_form_recovers_the_stiffness(experiments):
    res, _, truth = experiments[True]
    k = res["dynamics"].model.stiffness()
    true_k = truth.compliance.stiffness_for(6)
    assert np.isinf(k[0])  # a vertical joint 1 carries no gravity torque: fixed by the QR
    assert "c1" in res["dynamics"].analysis.redundant
    assert np.allclose(k[1:5], true_k[1:5], rtol=0.25)


def test_compliance_off_changes_little_and_warns(experiments):
    res, _, _ = experiments[False]
    geo = res[None].validation["after"]["pos_mean"]
    for form in ("dynamics", "lumped"):
        assert abs(res[form].validation["after"]["pos_mean"] / geo - 1) < 0.05, form
        assert "compliance-not-supported" in [w.code for w in res[form].warnings], form
    mc = res["dynamics"].options["model_choice"]
    assert mc["bic"] >= mc["bic_rigid"]
    # Lumped: every mass·lever product the QR kept is insignificant on a rigid arm and is dropped.
    mc, el = res["lumped"].options["model_choice"], res["lumped"].elimination
    assert mc["n_compliance"] == 0 and mc["compliance_kept"] == []
    assert len(el.dropped) == len(el.candidates) == 30 and sorted(mc["compliance_dropped"]) == sorted(el.candidates)
    assert "none of the 30 compliance parameters" in str(res["lumped"].warnings[-1])


@pytest.mark.parametrize("name, seed", [("kuka-kr6-r900", 2), ("ur5e", 3)])
def test_lumped_meets_the_targets_on_other_arms(name, seed):
    """Issue 9 on arms with other layouts (a KUKA with its offset shoulder, a UR with parallel 2-3-4
    axes): switched on for a rigid arm the lumped form changes the validation error by < 5 %; on a
    sagging arm it closes ≥ 80 % of the gap between geometry only and the noise floor."""
    robot = load_robot(name)
    for compliant in (False, True):
        (cal, val), truth = simulate_sets(robot, (50, 40), seed=seed, compliance=compliant)
        geo = calibrate(robot, cal, validation=val).validation["after"]["pos_mean"]
        res = calibrate(robot, cal, validation=val, compliance="lumped")
        after = res.validation["after"]["pos_mean"]
        if compliant:
            floor = float(np.linalg.norm(val.position - truth.true_poses(val.q)[:, :3, 3], axis=1).mean())
            assert (geo - after) / (geo - floor) >= 0.8
            assert res.elimination.kept and not [w for w in res.warnings if w.code.startswith("compliance")]
        else:
            assert abs(after / geo - 1) < 0.05
            assert "compliance-not-supported" in [w.code for w in res.warnings]


def test_elimination_keeps_exactly_the_significant(experiments):
    """At the final fit every kept lumped coefficient has |t| ≥ the Bonferroni critical value (Student t
    from scipy.stats, independent of kincal's), every dropped one is exactly zero in the model and had
    |t| below it when it was dropped."""
    from scipy import stats

    res, _, _ = experiments[True]
    r = res["lumped"]
    el, fit, model = r.elimination, r.fit, r.identified_model
    L = r.analysis.n_rows
    crit = stats.t.ppf(1 - el.alpha / (2 * len(el.candidates)), L - len(fit.free))
    assert el.t_critical == pytest.approx(crit, rel=1e-9)
    theta = dict(zip(model.compliance_names, model.theta))
    std = dict(zip(fit.free, fit.std))
    assert 4 <= len(el.kept) < len(el.candidates)
    for name in el.kept:
        assert abs(theta[name] / std[name]) >= crit * 0.999, name
    for d in el.dropped:
        assert theta[d.name] == 0.0 and abs(d.t) < crit * 1.001 and d.name not in fit.free
    assert {d.name for d in el.dropped} | set(el.kept) == set(el.candidates)
    rows = {row["name"]: row for row in r.parameter_rows()}
    assert all(rows[d.name]["status"] == "insignificant" and rows[d.name]["std"] is None for d in el.dropped)
    assert all(rows[n]["status"] == "identified" for n in el.kept)


def test_elimination_downdate_predicts_the_refit():
    """Dropping one coordinate on the linearisation (rank-one downdate) predicts the cost and the other
    estimates of an explicit Levenberg–Marquardt refit without it."""
    from kincal.calibration.compliance import wrap_for_identification
    from kincal.calibration.identify import Weights, _normal_equations, analyze, fit_rig, levenberg_marquardt
    from kincal.calibration.selection import _linear_pass

    (cal,), _ = simulate_sets(TX60, (40,), seed=11, compliance=True)
    w = Weights.from_measurements(cal)
    _, rig = fit_rig(convert(TX60.model, "zrm"), cal, w)
    model = wrap_for_identification(TX60, "lumped", rig, np.eye(4))
    an = analyze(model, cal, w)
    fit = levenberg_marquardt(model, cal, an.kept, w)
    cols = np.array([model.error_names.index(n) for n in fit.free])
    JtJ, _ = _normal_equations(fit.model, cal, w, 6, cols, fit.pose_weights, None)
    comp = [i for i, n in enumerate(fit.free) if n in set(model.compliance_names)]
    # The first candidate the pass drops (a vanishing α: an infinite critical t, every candidate goes).
    dropped, _ = _linear_pass(fit, JtJ, an.n_rows, comp, 1, 1e-300, 1)
    assert len(dropped) == len(comp)
    first = dropped[0].name
    C = np.linalg.inv(JtJ)
    i = fit.free.index(first)
    predicted_cost = fit.cost + fit.delta[i] ** 2 / C[i, i]
    predicted = fit.delta - C[:, i] * fit.delta[i] / C[i, i]
    refit = levenberg_marquardt(model, cal, [n for n in fit.free if n != first], w)
    assert refit.cost == pytest.approx(predicted_cost, rel=1e-4)
    keep = [j for j in comp if j != i]
    got = dict(zip(model.compliance_names, refit.model.theta))
    np.testing.assert_allclose([got[fit.free[j]] for j in keep], predicted[keep],
                               atol=1e-3 * np.abs(predicted[keep]).max())


def test_parameter_rows_carry_compliance(experiments):
    res, _, _ = experiments[True]
    rows = {r["name"]: r for r in res["dynamics"].parameter_rows()}
    assert rows["c2"]["status"] == "identified" and rows["c2"]["unit"] == "urad/Nm"
    assert rows["c2"]["identified"] == pytest.approx(1e6 / res["dynamics"].model.stiffness()[1])
    assert rows["c1"]["status"] == "redundant"


def test_dynamics_section_round_trip_and_errors(tmp_path):
    d = robot_to_dict(TX60)
    d["dynamics"] = {"links": [{"mass_kg": 1.0 + i, "com": [0.0, 0.0, 10.0 * i]} for i in range(6)],
                     "payload": {"mass_kg": 1.5}}
    r = robot_from_dict(d, "r.yaml")
    assert r.dynamics["payload"]["com_mm"] == [0.0, 0.0, 0.0]
    p = tmp_path / "r.yaml"
    p.write_text(yaml.safe_dump(robot_to_dict(r)))
    back = yaml.safe_load(p.read_text())
    assert back["dynamics"]["links"][2] == {"mass_kg": 3.0, "com": [0.0, 0.0, 20.0]}
    assert load_robot(p).dynamics == r.dynamics
    bad = dict(d, dynamics={"links": [{"mass": 1.0, "com": [0, 0, 0]}] * 6})
    with pytest.raises(KincalInputError, match=r"dynamics\.links\[1\]\.mass.*mass_kg"):
        robot_from_dict(bad, "r.yaml")
    bad = dict(d, dynamics={"links": [{"mass_kg": 1.0, "com": [0, 0, 0]}] * 5})
    with pytest.raises(KincalInputError, match=r"dynamics\.links"):
        robot_from_dict(bad, "r.yaml")
    bad = dict(d, dynamics={"links": [{"mass_kg": -1.0, "com": [0, 0, 0]}] * 6})
    with pytest.raises(KincalInputError, match="negative"):
        robot_from_dict(bad, "r.yaml")


def test_parse_mass():
    assert parse_mass("1.5kg") == 1.5
    assert parse_mass("800 g") == pytest.approx(0.8)
    assert parse_mass("2lb") == pytest.approx(0.90718474)
    for bad in ("3", "kg", "-1kg", "nankg"):
        with pytest.raises(KincalInputError):
            parse_mass(bad)


@pytest.fixture(scope="module")
def meas_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("comp")
    (cal, val), _ = simulate_sets(TX60, (40, 20), seed=5, compliance=True)
    write_measurements(d / "meas.csv", cal)
    write_measurements(d / "val.csv", val)
    return d


def test_cli_lumped_with_residuals(meas_files, capsys):
    out = meas_files / "res.csv"
    rc = main(["calibrate", str(meas_files / "meas.csv"), "--robot", "staubli-tx60", "--compliance",
               "--validate", str(meas_files / "val.csv"), "--residuals", str(out), "-o", str(meas_files / "L.json")])
    assert rc == 0
    text = capsys.readouterr().out
    assert "compliance (lumped form)" in text and "BIC" in text
    df = pd.read_csv(out)
    assert len(df) == 60 and df["dp_after_mm"].mean() < df["dp_before_mm"].mean()


def test_cli_compliance_alpha_sets_the_elimination(meas_files, capsys):
    """--compliance-alpha off keeps every coefficient the QR keeps; a level is written to CAL.json."""
    kept = {}
    for alpha in ("off", "0.2", "0.01"):
        cal = meas_files / f"alpha-{alpha}.json"
        assert main(["calibrate", str(meas_files / "meas.csv"), "--robot", "staubli-tx60", "--compliance",
                     "--compliance-alpha", alpha, "-o", str(cal)]) == 0
        capsys.readouterr()
        d = json.loads(cal.read_text())
        statuses = [r["status"] for r in d["parameters"]]
        kept[alpha] = len(d["compliance"]["model_choice"]["compliance_kept"])
        if alpha == "off":
            assert d["compliance"]["elimination"] is None and "insignificant" not in statuses
        else:
            assert d["compliance"]["elimination"]["alpha"] == float(alpha)
            assert statuses.count("insignificant") == len(d["compliance"]["elimination"]["dropped"])
    # A stricter level keeps no more coefficients; none dropped keeps the most.
    assert kept["off"] >= kept["0.2"] >= kept["0.01"]
    assert kept["off"] > kept["0.01"]


@pytest.mark.parametrize("args, needle", [
    (["--compliance", "--compliance-form", "dynamics"], "dynamics.links"),
    (["--compliance", "--payload", "3"], "needs its unit"),
    (["--payload", "3kg"], "--compliance"),
    (["--compliance-alpha", "0.05"], "--compliance"),
    (["--compliance", "--compliance-alpha", "0"], "between 0 and 1"),
    (["--compliance", "--compliance-alpha", "1.5"], "between 0 and 1"),
    (["--compliance", "--compliance-alpha", "five"], "--compliance-alpha"),
    (["--compliance", "--compliance-alpha", "nan"], "finite"),
    ([], "-o"),
])
def test_cli_bad_input(meas_files, capsys, args, needle):
    out = ["-o", str(meas_files / "CAL.json")] if args else []
    rc = main(["calibrate", str(meas_files / "meas.csv"), "--robot", "staubli-tx60", *args, *out])
    assert rc == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not (meas_files / "CAL.json").exists()


@pytest.mark.parametrize("form", ["dynamics", "lumped"])
def test_deflection_survives_conversion_and_frames(form):
    """The same deflection on another convention's table and through a frame change."""
    from kincal.kinematics.convert import to_hayati_mdh
    from kincal.kinematics.transforms import make_T, rpy_to_matrix

    (cal,), truth = simulate_sets(TX60, (6,), seed=4)
    geo = convert(TX60.model, "zrm")
    bodies = (bodies_from_dynamics(cad_dynamics(TX60, truth.rig.flange_T_target), TX60.model, geo)
              if form == "dynamics" else lumped_bodies())
    m = ComplianceModel(geo, bodies)
    m = ComplianceModel(geo, bodies, np.random.default_rng(2).normal(scale=50.0, size=len(m.theta)))
    mdh = m.with_geometry(to_hayati_mdh(geo, reference=to_hayati_mdh(TX60.model)))
    assert np.allclose(mdh.deflection(cal.q), m.deflection(cal.q), atol=1e-12)
    A = make_T(rpy_to_matrix(np.array([0.1, -0.2, 0.3])), np.array([100.0, -50.0, 20.0]))
    back = ComplianceModel.from_zero_pose_terms(geo, m.zero_pose_terms(A), fk_T_frame=np.linalg.inv(A))
    assert np.allclose(back.theta, m.theta)


def test_cli_cal_json_predict_fk_compensate(tmp_path, capsys):
    """calibrate --compliance (dynamics form from a robot file) → CAL.json → predict / fk / compensate."""
    (cal, val), truth = simulate_sets(TX60, (40, 30), seed=6, compliance=True)
    write_measurements(tmp_path / "meas.csv", cal)
    write_measurements(tmp_path / "val.csv", val)
    dyn = cad_dynamics(TX60, truth.rig.flange_T_target)
    d = robot_to_dict(TX60)
    d["dynamics"] = {"links": [{"mass_kg": b["mass_kg"], "com": b["com_mm"]} for b in dyn["links"]],
                     "payload": {"mass_kg": 3.0, "com": dyn["payload"]["com_mm"]}}
    (tmp_path / "tx60.yaml").write_text(yaml.safe_dump(d))
    calp, rigid = tmp_path / "CAL.json", tmp_path / "RIGID.json"
    assert main(["calibrate", str(tmp_path / "meas.csv"), "--robot", str(tmp_path / "tx60.yaml"), "--compliance",
                 "-o", str(calp)]) == 0
    assert main(["calibrate", str(tmp_path / "meas.csv"), "--robot", str(tmp_path / "tx60.yaml"),
                 "-o", str(rigid)]) == 0
    import json

    block = json.loads(calp.read_text())["compliance"]
    assert block["form"] == "dynamics" and block["names"][:2] == ["c1", "c2"]
    assert json.loads(rigid.read_text())["compliance"] is None
    joints = tmp_path / "joints.csv"
    pd.DataFrame(np.rad2deg(val.q), columns=[f"q{i + 1}" for i in range(6)]).to_csv(joints, index=False)
    err = {}
    for name, c in (("comp", calp), ("rigid", rigid)):
        out = tmp_path / f"pred_{name}.csv"
        assert main(["predict", str(c), str(joints), "-o", str(out)]) == 0
        p = pd.read_csv(out)[["x", "y", "z"]].to_numpy()
        err[name] = np.linalg.norm(p - val.position, axis=1).mean()
    assert err["comp"] < 0.5 * err["rigid"]
    # kincal convert keeps the (convention-free) compliance block: the same predictions from a POE table.
    poe, out = tmp_path / "POE.json", tmp_path / "pred_poe.csv"
    assert main(["convert", str(calp), "--to", "poe", "-o", str(poe)]) == 0
    assert main(["predict", str(poe), str(joints), "-o", str(out)]) == 0
    gap = pd.read_csv(out)[["x", "y", "z"]].to_numpy() - pd.read_csv(tmp_path / "pred_comp.csv")[["x", "y", "z"]]
    assert np.abs(gap.to_numpy()).max() < 1e-5
    # A heavier payload sags the arm further: fk in the base frame moves the target down.
    f0, f1 = tmp_path / "fk0.csv", tmp_path / "fk1.csv"
    assert main(["fk", str(calp), str(joints), "-o", str(f0)]) == 0
    assert main(["fk", str(calp), str(joints), "-o", str(f1), "--payload", "6kg"]) == 0
    dz = pd.read_csv(f1)["z"] - pd.read_csv(f0)["z"]
    assert (dz < 0).mean() > 0.9
    # Compensating a joint program on the deflecting model: every row solved.
    jout = tmp_path / "comp.csv"
    assert main(["compensate", str(calp), str(joints), "-o", str(jout)]) == 0
    assert (pd.read_csv(jout)["status"] == "ok").all()
    capsys.readouterr()
    # --payload with no unit, or on a rigid calibration: one line, exit 2.
    assert main(["predict", str(calp), str(joints), "-o", str(tmp_path / "x.csv"), "--payload", "3"]) == 2
    assert main(["predict", str(rigid), str(joints), "-o", str(tmp_path / "x.csv"), "--payload", "3kg"]) == 2
    assert "no compliance parameters" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()
    # A tampered compliance block is refused on load, naming the key.
    bad = json.loads(calp.read_text())
    bad["compliance"]["values"][1] *= 2
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    from kincal.io.calfile import load_calibration

    with pytest.raises(KincalInputError, match=r"parameters\[\d+\]\.identified.*compliance"):
        load_calibration(tmp_path / "bad.json")
    del bad["compliance"]
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(KincalInputError, match="compliance"):
        load_calibration(tmp_path / "bad.json")


def test_cli_guard_on_a_rigid_arm(tmp_path, capsys):
    """No sag in the data: BIC and 3-fold cross-validation both say the lumped parameters do not help."""
    (cal,), _ = simulate_sets(TX60, (36,), seed=7, compliance=False)
    write_measurements(tmp_path / "meas.csv", cal)
    out = tmp_path / "CAL.json"
    assert main(["calibrate", str(tmp_path / "meas.csv"), "--robot", "staubli-tx60", "--compliance", "--cv", "3",
                 "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "[compliance-not-supported]" in err and "[compliance-cv]" in err
    import json

    d = json.loads(out.read_text())
    codes = [w["code"] for w in d["warnings"]]
    assert "compliance-not-supported" in codes and "compliance-cv" in codes
    mc = d["compliance"]["model_choice"]
    assert mc["cv_pos_mean"] >= mc["cv_pos_mean_rigid"] and mc["bic"] >= mc["bic_rigid"]
    assert main(["calibrate", str(tmp_path / "meas.csv"), "--robot", "staubli-tx60", "--compliance", "--strict",
                 "-o", str(tmp_path / "S.json")]) == 3
    assert not (tmp_path / "S.json").exists()


def test_jacobian_rows_match_the_full_jacobian_for_any_column_order():
    """Identification asks for the free columns only, in its own order; the wrapper must agree."""
    from kincal.calibration.compliance import wrap_for_identification
    from kincal.kinematics.convert import convert
    from kincal.robots import load_robot

    robot = load_robot("staubli-tx60")
    rng = np.random.default_rng(7)
    model = wrap_for_identification(robot, "lumped", convert(robot.model, "zrm"), np.eye(4))
    model = model.retract(rng.normal(0.0, 1e-3, len(model.error_names)))
    q = rng.uniform(-1.0, 1.0, (5, robot.n_joints))
    J = model.jacobian(q)
    cols = rng.permutation(len(model.error_names))[:40]
    Jp, Jr = model.jacobian_rows(q, cols)
    np.testing.assert_allclose(Jp, J[:, :3, cols], atol=1e-12)
    np.testing.assert_allclose(Jr, J[:, 3:, cols], atol=1e-12)


def test_cal_json_lists_the_dropped_coefficients(meas_files, tmp_path):
    """CAL.json (read back by json, not kincal): rows of status 'insignificant' are exactly the
    elimination's dropped list; an edit that breaks the pairing is refused, naming the key."""
    import json

    from kincal.io.calfile import load_calibration

    out = tmp_path / "L.json"
    assert main(["calibrate", str(meas_files / "meas.csv"), "--robot", "staubli-tx60", "--compliance",
                 "-o", str(out)]) == 0
    d = json.loads(out.read_text())
    el = d["compliance"]["elimination"]
    insignificant = [r["name"] for r in d["parameters"] if r["status"] == "insignificant"]
    assert insignificant and sorted(insignificant) == sorted(x["name"] for x in el["dropped"])
    assert el["n_candidates"] == len(el["kept"]) + len(el["dropped"]) == 30
    assert all(abs(x["t"]) < el["t_critical"] * 1.001 and x["std"] > 0 for x in el["dropped"])
    kept = {r["name"] for r in d["parameters"] if r["status"] == "identified"}
    assert set(el["kept"]) <= kept and set(el["kept"]) == set(d["compliance"]["model_choice"]["compliance_kept"])
    del el["dropped"][0]
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(KincalInputError, match=r"compliance\.elimination\.dropped"):
        load_calibration(tmp_path / "bad.json")
