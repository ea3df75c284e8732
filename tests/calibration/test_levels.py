"""Calibration levels (calibration/levels.py): registration, joint-offsets, geometric; --fix / --free on top."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from kincal.calibration.calibrate import calibrate, cross_validate, starting_model
from kincal.calibration.levels import LEVELS, coordinate_roles, identification_convention, level_fixed
from kincal.calibration.pipeline import run_calibration
from kincal.cli import main
from kincal.errors import KincalInputError
from kincal.io.calfile import calibration_to_dict, load_calibration, save_calibration
from kincal.io.measurements import write_measurements
from kincal.kinematics.transforms import exp_so3, make_T, matrix_to_quat
from kincal.measurements import Measurements
from kincal.robots import load_robot

CONVENTIONS = ("zrm", "hayati-mdh", "poe", "dh", "craig-mdh")


def test_levels_are_registered_in_order():
    assert tuple(LEVELS) == ("registration", "joint-offsets", "geometric")


@pytest.mark.parametrize("name", ["staubli-tx60", "staubli-tx60-track", "adept-cobra600", "franka-panda"])
@pytest.mark.parametrize("convention", CONVENTIONS)
def test_roles_are_the_same_for_every_arm_and_convention(name, convention):
    """12 rig coordinates everywhere; one zero per joint in the DH family (θ revolute, d prismatic)."""
    robot = load_robot(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = starting_model(robot.model, convention)
    roles = coordinate_roles(model)
    assert list(roles) == list(model.error_names)
    assert [n for n, r in roles.items() if r == "rig"] == [f"{f}.{s}" for f in ("base", "tool")
                                                           for s in ("tx", "ty", "tz", "rx", "ry", "rz")]
    zeros = [n for n, r in roles.items() if r == "zero"]
    if convention in ("zrm", "poe"):
        assert zeros == []
        assert identification_convention("joint-offsets", convention) == "hayati-mdh"
    else:
        assert zeros == [("theta" if t == "R" else "d") + str(i + 1) for i, t in enumerate(robot.model.joint_types)]
        assert identification_convention("joint-offsets", convention) == convention
    for level in ("registration", "geometric"):
        assert identification_convention(level, convention) == convention
    assert level_fixed(model, "geometric") == set()
    assert level_fixed(model, "registration") == {n for n, r in roles.items() if r != "rig"}


def _zero_error_twin(seed: int = 7, sigma_zero: float = 1e-3):
    """The TX60 whose only errors are its joint zeros (σ 1 mrad), seen from an arbitrary tracker, and
    a measurement factory (10 µm, 20 µrad noise)."""
    rng = np.random.default_rng(seed)
    robot = load_robot("staubli-tx60")
    table = starting_model(robot.model, "hayati-mdh")
    p = table.params.copy()
    dz = rng.normal(0.0, sigma_zero, robot.n_joints)
    for i in range(robot.n_joints):
        p[table.param_names.index(f"theta{i + 1}")] += dz[i]
    tool = make_T(exp_so3(rng.normal(0.0, 0.3, 3)), rng.normal(0.0, 50.0, 3))
    tracker_T_base = make_T(exp_so3(rng.normal(0.0, 0.5, 3)), rng.uniform(-2000.0, 2000.0, 3))
    true = table.with_params(p).with_frames(base=tracker_T_base @ table.base, tool=tool)

    def measure(n, noise=True):
        q = rng.uniform(0.6 * robot.limits[:, 0], 0.6 * robot.limits[:, 1], (n, robot.n_joints))
        T = true.fk(q)
        s = 1.0 if noise else 0.0
        pos = T[:, :3, 3] + s * rng.normal(0.0, 0.01, (n, 3))
        R = T[:, :3, :3] @ np.stack([exp_so3(w) for w in s * rng.normal(0.0, 2e-5, (n, 3))])
        return Measurements(q=q, position=pos, quaternion=matrix_to_quat(R))

    return robot, true, dz, measure


def test_registration_fits_only_the_rig_frames(simulated):
    robot, meas, _ = simulated("staubli-tx60")
    for method in ("zrm-mdh", "zrm", "hayati-mdh", "poe"):
        res = calibrate(robot, meas, method, level="registration")
        assert res.options["level"] == "registration"
        assert set(res.fit.free) == {n for n, r in coordinate_roles(res.identified_model).items() if r == "rig"}
        start = starting_model(robot.model, res.identified_model.convention)
        # every coordinate but the rig frames' is the nominal's: the arm's table is untouched
        np.testing.assert_allclose(res.identified_model.params[6:-6], start.params[6:-6], rtol=0, atol=1e-12)
        # ... so the fit is the rig fit of the nominal arm (the "before")
        assert res.fit_stats["after"]["pos_mean"] == pytest.approx(res.fit_stats["before"]["pos_mean"], rel=1e-6)
        rows = res.parameter_rows()
        assert {r["status"] for r in rows if not r["name"].startswith(("base.", "tool."))} == {"fixed"}
        assert max(abs(r["change"]) for r in rows if not r["name"].startswith(("base.", "tool."))) < 1e-12
        assert "incomplete-model" not in [w.code for w in res.warnings]  # incomplete by choice


@pytest.mark.parametrize("method", ["zrm-mdh", "zrm", "hayati-mdh", "poe"])
def test_joint_offsets_recover_zero_errors_to_the_noise_floor(method):
    """Truth with zero errors only: joint-offsets recovers θ2…θ5 within the fit's σ (θ1, θ6 turn
    with the rig frames) and predicts held-out poses as well as the complete model, at the noise."""
    robot, true, dz, measure = _zero_error_twin()
    meas, val = measure(40), measure(40, noise=False)
    res = calibrate(robot, meas, method, level="joint-offsets", validation=val)
    ident = res.identified_model
    assert ident.convention == "hayati-mdh"
    assert res.model.convention == {"zrm-mdh": "hayati-mdh"}.get(method, method)
    nominal = starting_model(robot.model, "hayati-mdh")
    free = list(res.fit.free)
    assert sorted(n for n in free if not n.startswith(("base.", "tool."))) == ["theta2", "theta3", "theta4", "theta5"]
    for j in (2, 3, 4, 5):
        k = ident.param_names.index(f"theta{j}")
        est = ident.params[k] - nominal.params[k]
        sigma = res.fit.std[free.index(f"theta{j}")]
        assert abs(est - dz[j - 1]) < 4 * sigma, (j, est, dz[j - 1], sigma)
        assert sigma < 5e-5  # rad: the zeros are determined far below their 1 mrad errors
    after = res.validation["after"]["pos_mean"]
    assert after < 0.01  # mm, against noise-free held-out poses: the noise floor of 10 µm data
    assert res.validation["before"]["pos_mean"] > 20 * after
    geo = calibrate(robot, meas, method, validation=val)
    assert after < 1.2 * geo.validation["after"]["pos_mean"]
    if res.conversion_discrepancy is not None:
        assert res.conversion_discrepancy[0] < 1e-9


def test_geometric_is_the_default_and_identifies_every_coordinate(simulated):
    robot, meas, _ = simulated("staubli-tx60")
    default, geometric = calibrate(robot, meas, "zrm-mdh"), calibrate(robot, meas, "zrm-mdh", level="geometric")
    np.testing.assert_array_equal(default.model.params, geometric.model.params)
    np.testing.assert_array_equal(default.fit.std, geometric.fit.std)
    assert default.options["level"] == "geometric"
    assert set(default.analysis.names) == set(default.identified_model.error_names)


def test_fix_and_free_apply_on_top_of_the_level(simulated):
    robot, meas, _ = simulated("staubli-tx60")
    res = calibrate(robot, meas, "hayati-mdh", level="joint-offsets", fixed={"theta3"}, free={"a2"})
    geo = {n for n in res.fit.free if not n.startswith(("base.", "tool."))}
    assert geo == {"theta2", "theta4", "theta5", "a2"}
    assert res.options["fixed"] == ["theta3"] and res.options["free"] == ["a2"]
    with pytest.raises(KincalInputError, match="both fixed and freed"):
        calibrate(robot, meas, "hayati-mdh", level="joint-offsets", fixed={"a2"}, free={"a2"})
    with pytest.raises(KincalInputError, match="unknown calibration level 'mastering'"):
        calibrate(robot, meas, "zrm", level="mastering")
    with pytest.raises(KincalInputError, match="paper's geometric identification"):
        calibrate(robot, meas, "paper-zrm", level="registration")


def test_unknown_names_are_refused_before_any_fold(simulated):
    """`--cv 5 --fix d2` on a ZRM identification once said 'fold 1 trains on 18 poses, too few'."""
    robot, meas, _ = simulated("staubli-tx60", n=24)
    with pytest.raises(KincalInputError) as exc:
        cross_validate(robot, meas, 5, method="zrm-mdh", fixed={"d2"})
    msg = str(exc.value)
    assert "cannot fix 'd2'" in msg and "zrm model method zrm-mdh identifies in" in msg and "fold" not in msg
    assert "\n" not in msg and "b2.x" in msg and exc.value.key == "--fix"
    with pytest.raises(KincalInputError, match=r"cannot free 'thet3'.*did you mean theta3") as exc:
        run_calibration(robot, meas, cv=5, level="joint-offsets", free={"thet3"})
    assert "fold" not in str(exc.value)


def test_level_in_cal_json_and_show(simulated, tmp_path, capsys):
    robot, meas, _ = simulated("staubli-tx60")
    write_measurements(tmp_path / "m.csv", meas)
    cal = tmp_path / "CAL.json"
    assert main(["calibrate", str(tmp_path / "m.csv"), "--robot", "staubli-tx60", "--method", "zrm",
                 "--level", "joint-offsets", "--free", "a3", "-o", str(cal)]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "level joint-offsets" in out
    d = json.loads(cal.read_text())
    assert d["options"]["level"] == "joint-offsets" and d["options"]["free"] == ["a3"]
    assert d["convention"] == "zrm" and d["identified_model"]["convention"] == "hayati-mdh"
    back = load_calibration(cal)
    assert main(["show", str(cal)]) == 0
    assert "calibration level: joint-offsets; --free a3" in capsys.readouterr().out
    # an older file (no options.level) reads as the complete model; a wrong level is refused with its key
    from kincal.io.calfile import calibration_from_dict

    del d["options"]["level"]
    calibration_from_dict(json.loads(json.dumps(d)), "old.json")
    d["options"]["level"] = "everything"
    with pytest.raises(KincalInputError) as exc:
        calibration_from_dict(d, "bad.json")
    assert exc.value.key == "options.level"
    assert back.data["options"]["level"] == "joint-offsets"
    save_calibration(calibrate(robot, meas, "zrm", level="registration"), tmp_path / "R.json")
    assert load_calibration(tmp_path / "R.json").data["options"]["level"] == "registration"
    assert calibration_to_dict(calibrate(robot, meas, "zrm"))["options"]["level"] == "geometric"


# --------------------------------------------------------------------------------------------
# Several held-out sets, each reported on its own (calibrate --validate A.csv --validate B.csv)
# --------------------------------------------------------------------------------------------


def test_several_validation_sets_are_each_reported(tmp_path, capsys):
    from kincal.calibration.calibrate import validate
    from kincal.io.calfile import calibration_from_dict
    from kincal.sim.simulate import simulate_sets

    robot = load_robot("staubli-tx60")
    (meas, a, b), _ = simulate_sets(robot, [40, 15, 12], seed=5)
    for name, m in (("m", meas), ("a", a), ("b", b)):
        write_measurements(tmp_path / f"{name}.csv", m)
    argv = ["calibrate", str(tmp_path / "m.csv"), "--robot", "staubli-tx60", "--validate", str(tmp_path / "a.csv"),
            "--validate", str(tmp_path / "b.csv"), "--residuals", str(tmp_path / "r.csv"), "-o", str(tmp_path / "c.json")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert f"validation poses ({tmp_path / 'a.csv'})" in out and f"validation poses ({tmp_path / 'b.csv'})" in out
    d = json.loads((tmp_path / "c.json").read_text())
    sets = d["validation_sets"]
    assert [s["file"] for s in sets] == [str(tmp_path / "a.csv"), str(tmp_path / "b.csv")]
    assert [s["n"] for s in sets] == [15, 12]
    assert {k: sets[0][k] for k in ("before", "after")} == d["validation"]
    cal = load_calibration(tmp_path / "c.json")
    # each set's numbers are that set's own: the library's validate of the same fit
    res = run_calibration(robot, meas, validation=[a, b])
    for s, m in zip(res.validation_sets, (a, b)):
        assert s["after"]["pos_mean"] == validate(res, m)["after"]["pos_mean"]
    # (the CSV files round the simulated values: the same to 1e-6)
    assert sets[1]["after"]["pos_mean"] == pytest.approx(res.validation_sets[1]["after"]["pos_mean"], rel=1e-6)
    assert sets[0]["after"]["pos_mean"] != sets[1]["after"]["pos_mean"]
    assert cal.data["validation_sets"] == sets
    lines = (tmp_path / "r.csv").read_text().splitlines()
    col = [ln.split(",")[0] for ln in lines if not ln.startswith("#")][1:]
    assert col.count("calibration") == 40 and col.count(f"validation:{tmp_path / 'a.csv'}") == 15
    assert col.count(f"validation:{tmp_path / 'b.csv'}") == 12
    # one set: as before, no validation_sets key
    one = calibration_to_dict(run_calibration(robot, meas, validation=a))
    assert "validation_sets" not in one and one["validation"]["after"]["n"] == 15
    # the reader checks the block
    d["validation_sets"][0]["after"]["pos_mean"] += 1.0
    with pytest.raises(KincalInputError) as exc:
        calibration_from_dict(json.loads(json.dumps(d)), "c.json")
    assert exc.value.key == "validation_sets[0]"
    d["validation_sets"] = d["validation_sets"][:1]
    with pytest.raises(KincalInputError, match="lists 1 set"):
        calibration_from_dict(json.loads(json.dumps(d)), "c.json")


@pytest.mark.parametrize("argv,fragment", [
    # a wrong name with --cv is the name's fault, not "fold 1 trains on … poses, too few"
    (("--cv", "5", "--fix", "d2"), "cannot fix 'd2': no such error coordinate in the zrm model method zrm-mdh"),
    (("--level", "joint-offsets", "--free", "thet3"), "did you mean theta3"),
    (("--method", "hayati-mdh", "--fix", "a2", "--free", "a2"), "both fixed and freed"),
    (("--level", "mastering"), "'mastering' is not one of 'registration', 'joint-offsets', 'geometric'"),
    (("--method", "paper-zrm", "--level", "registration"), "method paper-zrm is the paper's geometric"),
], ids=["fix-cv", "free", "fix-and-free", "level", "level-on-paper"])
def test_wrong_level_or_names_are_one_error_line(argv, fragment, simulated, tmp_path, capsys):
    _, meas, _ = simulated("staubli-tx60", n=24)
    write_measurements(tmp_path / "m.csv", meas)
    code = main(["calibrate", str(tmp_path / "m.csv"), "--robot", "staubli-tx60", *argv, "-o", str(tmp_path / "c.json")])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and fragment in " ".join(err.split()), err
    assert "fold" not in err and not (tmp_path / "c.json").exists()


@pytest.mark.parametrize("fix", ["u4.w2", "u5.w1"])
def test_a_fixed_coordinate_the_qr_substitutes_keeps_a_determined_covariance(fix):
    """--fix of a member of a redundant group: the QR at the nominal keeps a substitute (u1.w2 for
    u4.w2 on the TX60) that the fitted geometry cannot determine — the fit's σ were 1e5 mm. The free
    set is then held to what the fitted model determines, and the covariance is the inverse normal
    matrix of that free set, matching the spread of fits over noise draws."""
    from kincal.calibration.identify import Weights, _normal_equations, analyze, get_error_model, levenberg_marquardt
    from kincal.sim.simulate import simulate_sets

    robot = load_robot("staubli-tx60")
    (meas, _), _ = simulate_sets(robot, [50, 10], seed=1)
    plain = calibrate(robot, meas, "zrm-mdh")
    res = calibrate(robot, meas, "zrm-mdh", fixed={fix})
    m = robot.model_measurements(meas)
    w = Weights.from_measurements(m)
    fit = res.fit
    assert fix not in fit.free
    assert set(res.analysis.kept) == set(fit.free)
    assert set(res.analysis.redundant) >= set(plain.analysis.redundant) - set(fit.free)  # the lost substitute too
    # every free coordinate is determined at the fitted model
    assert set(analyze(fit.model, m, w, "pose", free=set(fit.free)).kept) == set(fit.free)
    ref = dict(zip(plain.fit.free, plain.fit.std))
    assert max(s / ref[n] for n, s in zip(fit.free, fit.std) if n in ref) < 20  # was 2.5e7 (u4.w2), 4e7 (u5.w1)
    # the covariance is σ0² (JᵀJ)⁻¹ of the free set at the fit
    names = fit.model.error_names
    cols = np.array([names.index(n) for n in fit.free])
    JtJ, _ = _normal_equations(fit.model, m, w, get_error_model("pose", m), cols, np.ones(m.n_poses), None)
    C = fit.sigma0 ** 2 * np.linalg.inv(JtJ)
    np.testing.assert_allclose(np.sqrt(np.diag(C)), fit.std, rtol=1e-6)
    # and the spread of refits of the same free set over noise draws about the fitted model
    rng = np.random.default_rng(0)
    T = fit.model.fk(m.q)
    deltas = []
    for _ in range(12):
        pos = T[:, :3, 3] + rng.normal(0.0, w.sigma_p[:, None], (m.n_poses, 3))
        rot = np.stack([R @ exp_so3(rng.normal(0.0, s, 3)) for R, s in zip(T[:, :3, :3], w.sigma_r)])
        noisy = Measurements(q=m.q, position=pos, quaternion=matrix_to_quat(rot), sigma_p=m.sigma_p,
                             sigma_r=m.sigma_r)
        deltas.append(levenberg_marquardt(res.before, noisy, fit.free, w, "pose").delta)
    spread = np.std(deltas, axis=0, ddof=1)
    std = fit.std / fit.sigma0  # the draws have the stated noise (σ0 = 1)
    assert np.median(spread / std) == pytest.approx(1.0, abs=0.35)
    assert np.max(spread / std) < 3.0
