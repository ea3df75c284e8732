"""``kincal calibrate`` and :func:`kincal.calibration.pipeline.run_calibration` compute the same calibration."""

from __future__ import annotations

import inspect
import json

import pytest

from kincal.calibration.pipeline import run_calibration
from kincal.cli import cli, main
from kincal.io.calfile import save_calibration
from kincal.io.measurements import read_measurements
from kincal.robots import load_robot
from kincal.threads import blas_threads


def _without_time(path) -> dict:
    d = json.loads(path.read_text())
    d["provenance"].pop("created")
    return d


@pytest.mark.parametrize("flags, terms, k", [((), {}, 3), (("--transmission",), {"transmission": True}, 3),
                                             (("--compliance",), {"compliance": "auto"}, 2)],
                         ids=["rigid", "transmission", "compliance"])
def test_the_python_function_gives_what_the_command_writes(tmp_path, capsys, flags, terms, k):
    meas, val = tmp_path / "m.csv", tmp_path / "m-val.csv"
    sim = ["simulate", "--robot", "staubli-tx60", "--poses", "30", "--validation", "5", "--seed", "4", "-o", str(meas)]
    assert main(sim + [f for f in flags if f in ("--transmission", "--compliance")]) == 0
    assert main(["calibrate", str(meas), "--robot", "staubli-tx60", "--validate", str(val), "--cv", str(k),
                 "-o", str(tmp_path / "cli.json"), *flags]) == 0
    printed = capsys.readouterr().err

    robot = load_robot("staubli-tx60")
    m, v = (read_measurements(p, n_joints=6, joint_types=robot.model.joint_types) for p in (meas, val))
    with blas_threads(1):  # the command's default: the same BLAS sums, the same last bits
        res = run_calibration(robot, m, validation=v, cv=k, input_file=str(meas), **terms)
    save_calibration(res, tmp_path / "py.json")

    assert _without_time(tmp_path / "py.json") == _without_time(tmp_path / "cli.json")
    assert res.cross_validation["k"] == k
    for w in res.warnings:  # the command prints every warning the function returns
        assert f"[{w.code}]" in printed
    if terms:  # the model-choice guard ran: the same folds without the term
        choice = res.options["transmission_choice" if "transmission" in terms else "model_choice"]
        assert {"cv_pos_mean"} <= set(choice) and len({k for k in choice if k.startswith("cv_pos_mean")}) == 2


def test_the_defaults_are_the_command_s():
    params = {p.name: p for p in cli.commands["calibrate"].params}
    signature = inspect.signature(run_calibration).parameters
    for name, option in (("method", "method"), ("loss", "loss"), ("max_iter", "max_iter"),
                         ("error_model", "error_model"), ("cv", "cv")):
        assert signature[name].default == params[option].default, name
    assert signature["fixed"].default == ()  # (no --fix)
