"""The twin's joint backlash (lost motion): the play operator on a hand-made sequence, a single joint's
vAP against a hand computation, vAP growing with the backlash and ≈ 0 without it, and nothing
changed when it is off."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kincal.cli import main
from kincal.iso9283.metrics import multidirectional_variation
from kincal.iso9283.multidirectional import make_multidirectional_plan
from kincal.iso9283.plan import largest_cube
from kincal.robots import load_robot
from kincal.sim.backlash import Backlash
from kincal.sim.iso9283 import measure_iso9283, simulate_iso9283
from kincal.sim.simulate import simulate_sets


@pytest.fixture(scope="module")
def tx60():
    return load_robot("staubli-tx60")


def test_the_joint_lags_half_the_play_behind_its_direction_of_travel():
    b = 1e-3
    x = np.array([0.0, 1.0, 2.0, 1.9995, 1.0, 1.0003])[:, None]
    lag = Backlash((b,)).lag("R", x)[:, 0]
    # Arrived from below: −b/2 while rising; a reversal smaller than the play leaves the output where it
    # was (lag 0 at 1.9995, the output still at 2 − b/2); falling: +b/2; a small rise again: the output stays.
    np.testing.assert_allclose(lag, [-b / 2, -b / 2, -b / 2, 0.0, b / 2, 1.0005 - 1.0003], atol=1e-15)
    assert np.array_equal(Backlash((0.0,)).lag("R", x), np.zeros_like(x))
    with pytest.raises(ValueError, match="prismatic"):
        Backlash((b,)).lag("P", x)
    with pytest.raises(ValueError):
        Backlash((-1e-3,))


def test_a_single_joints_backlash_gives_the_vap_of_a_hand_computation(tx60):
    """Joint 1 alone with play b, one pose approached alternately from below and above along q1
    (moves far larger than b): the two barycentres are the true arm at q1 − b/2 and q1 + b/2, so vAP_p
    is the chord between them — ≈ b times the target's distance from the joint-1 axis."""
    b = 0.5e-3
    _, truth = simulate_sets(tx60, [0], seed=2)
    q = np.radians([10.0, -30.0, 100.0, 5.0, 40.0, -20.0])
    step = np.zeros(6)
    step[0] = np.radians(3.0)
    cycles = 5
    seq = np.concatenate([[q - step, q, q + step, q] for _ in range(cycles)])  # below → pose, above → pose
    sim = measure_iso9283(truth, tx60, seq, repeatability_mm=0.0, tracker_sigma_mm=0.0, orientation=False,
                          backlash=Backlash.of_joints(6, {0: b}))
    from_below, from_above = sim.attained[1::4], sim.attained[3::4]
    vap, _ = multidirectional_variation([from_below.mean(axis=0), from_above.mean(axis=0)])
    # The hand computation: the true arm's target at the pose with joint 1 turned by ∓ b/2 (no kincal backlash code).
    model = truth.target_model()
    qt = tx60.to_model_joints(q[None]) + truth.joint_offsets
    lo, hi = qt.copy(), qt.copy()
    lo[0, 0] -= b / 2
    hi[0, 0] += b / 2
    chord = float(np.linalg.norm(model.fk(lo)[0, :3, 3] - model.fk(hi)[0, :3, 3]))
    assert vap == pytest.approx(chord, rel=1e-9)
    p = model.fk(qt)[0, :3, 3]
    assert vap == pytest.approx(b * np.hypot(p[0], p[1]), rel=0.02)  # joint 1 ≈ the base z axis
    assert vap > 0.1  # 0.5 mrad at the TX60's reach: a tenth of a millimetre and more


@pytest.fixture(scope="module")
def md_plan(tx60):
    return make_multidirectional_plan(tx60, largest_cube(tx60, candidates=12, steps=6), cycles=2)


def _vap(tx60, plan, backlash, **noise):
    sim = simulate_iso9283(tx60, plan.q, seed=1, backlash=backlash, **noise)
    keep = np.array([not p.endswith("/approach") for p in plan.pose_id])
    out = {}
    for pose in ("P1", "P2", "P4"):
        bary = [sim.attained[keep & (np.array(plan.pose_id) == f"{pose}@{a}")].mean(axis=0) for a in "xyz"]
        out[pose] = multidirectional_variation(bary)[0]
    return max(out.values()), sim


def test_vap_grows_with_the_backlash_and_is_zero_without_it(tx60, md_plan):
    quiet = {"repeatability_mm": 0.0, "tracker_sigma_mm": 0.0}
    none, _ = _vap(tx60, md_plan, None, **quiet)
    assert none < 1e-9  # a twin without direction-dependent error and no scatter: every direction alike
    vaps = [_vap(tx60, md_plan, Backlash((b,) * 6), **quiet)[0] for b in (0.1e-3, 0.3e-3, 1e-3)]
    assert vaps[0] < vaps[1] < vaps[2]
    assert vaps[2] / vaps[0] == pytest.approx(10.0, rel=0.05)  # lost motion of ≫ the scatter: linear in b
    # Off means off: the same seed with a zero backlash is the run without it, bit for bit.
    _, plain = _vap(tx60, md_plan, None)
    _, zero = _vap(tx60, md_plan, Backlash((0.0,) * 6))
    assert np.array_equal(plain.meas.position, zero.meas.position)
    assert np.array_equal(plain.meas.quaternion, zero.meas.quaternion)


@pytest.mark.slow  # two simulated runs and two evaluations: ~7 s on a loaded machine
def test_cli_simulate_backlash_shows_in_vap(tmp_path, capsys):
    runs = {}
    for name, extra in (("plain", []), ("lost", ["--backlash-mrad", "1=0.5", "--backlash-mrad", "2=0.5"])):
        out = tmp_path / f"{name}.csv"
        assert main(["simulate", "--robot", "staubli-tx60", "--seed", "1", "--iso9283", "--multidirectional",
                     "--region", "cube:-185.464,-370.292,370.281,200", "--cycles", "3", "-o", str(out), "--truth",
                     str(tmp_path / f"{name}.json")] + extra) == 0
        runs[name] = out
    assert json.loads((tmp_path / "lost.json").read_text())["backlash_rad"] == [5e-4, 5e-4, 0, 0, 0, 0]
    assert "backlash_rad" not in json.loads((tmp_path / "plain.json").read_text())
    vap = {}
    for name in ("plain", "lost"):
        # vAP is a distance between barycentres: any rigid frame gives it, so no calibration is needed.
        assert main(["iso9283", "evaluate", str(runs[name]), "--robot", "staubli-tx60", "--min-cycles", "3", "-o",
                     str(tmp_path / f"{name}-r.json")]) == 0
        vap[name] = json.loads((tmp_path / f"{name}-r.json").read_text())["before"]["summary"]["vAP_p_max_mm"]
    assert vap["plain"] < 0.02 < 0.1 < vap["lost"]
