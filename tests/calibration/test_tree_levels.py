"""Calibration levels of a kinematic tree (calibrate_tree(level=...)): the rig frames only, the joint zeros
(one per tree joint, shared by the chains through it), the complete tree; names checked in one line."""

from __future__ import annotations

import numpy as np
import pytest

from kincal.calibration import calibrate_tree, tree_of
from kincal.errors import KincalInputError
from kincal.io.urdf import tree_robots
from kincal.kinematics.transforms import exp_so3, make_T
from kincal.sim import measure_frame
from kincal.sim.tree import sample_joints, tracker_block
from tests.paths import REFERENCE

URDF = REFERENCE / "two_arm_torso.urdf"
ARMS = ("hand_left_link", "hand_right_link")
SIGMA_MM = 0.01


@pytest.fixture(scope="module")
def twin():
    """A tree whose only errors are the joint zeros (σ 2 mrad), in a tracker frame far from the base, with a
    marker off each hand: 40 positions per hand, σ 0.01 mm."""
    robots = tree_robots(URDF, ARMS)
    nominal = tree_of(robots, ARMS)
    rng = np.random.default_rng(2)
    zeros = rng.normal(0, 2e-3, nominal.n_joints)
    base = make_T(exp_so3(np.array([0.01, -0.02, 0.3])), np.array([1500.0, 200.0, -300.0]))
    truth = nominal.with_chains([m.with_frames(base=base, tool=m.tool @ make_T(None, np.array([10.0, 20.0, 30.0])))
                                 for m in nominal.chains]).with_zeros(zeros).folded()
    blocks = [tracker_block(measure_frame(truth, f, sample_joints(r, 40, rng), rng, SIGMA_MM))
              for r, f in zip(robots, ARMS)]
    return robots, nominal, zeros, blocks


@pytest.mark.slow  # one tree fit with zeros (~1 s)
def test_joint_offsets_recover_the_joint_zeros_to_the_noise_floor(twin):
    robots, nominal, zeros, blocks = twin
    res = calibrate_tree(robots, ARMS, blocks, ARMS, level="joint-offsets")
    rows = {r["name"]: r for r in res.table()}
    # the first torso joint turns about the base's z (the base frame takes it), the last of each arm about
    # its marker (the marker's position takes it): redundant, as for one chain; every other zero identified
    redundant = {"torso_1_joint", "arm_left_7_joint", "arm_right_7_joint"}
    for k, j in enumerate(res.tree.tree_joints):
        r = rows[f"zero.{j}"]
        if j in redundant:
            assert r["status"] == "redundant", j
            continue
        assert r["status"] == "identified" and r["std"] < 1e-4, (j, r)  # 2 mrad of error → σ below 0.1 mrad
        assert abs(res.tree.zeros[k] - zeros[k]) < 4 * r["std"], (j, res.tree.zeros[k], zeros[k], r["std"])
    assert rows["zero.torso_2_joint"]["frames"] == list(ARMS)  # the torso's zero once, from both arms
    assert all(c["rms_after"]["mm"] < 1.5 * SIGMA_MM for c in res.instruments)  # the noise floor
    assert 0.8 < res.fit.sigma0 < 1.25 and not res.warnings
    # the lines stay nominal in the tree; each frame's CAL.json holds the zeros folded into its lines
    for m, m0 in zip(res.tree.chains, nominal.chains):
        assert np.abs(m.axis - m0.axis).max() == 0 and np.abs(m.point - m0.point).max() == 0
    for c, f in enumerate(ARMS):
        cal = res.calibrations[f]
        q = sample_joints(robots[c], 20, np.random.default_rng(c))
        assert np.abs(cal.measurement_model.fk(q) - res.tree.fk(res.tree.tree_q(c, q))).max() < 1e-9
        assert cal.options["level"] == "joint-offsets"
        assert set(cal.options["tree"]["zeros"]) == set(robots[c].joint_names)
    assert res.summary()["zeros"]["torso_2_joint"]["std"] == rows["zero.torso_2_joint"]["std"]


def test_registration_fits_the_rig_frames_and_leaves_the_joints_nominal(twin):
    robots, nominal, zeros, blocks = twin
    res = calibrate_tree(robots, ARMS, blocks, ARMS, level="registration")
    assert res.tree.zeros is None
    identified = {r["name"] for r in res.table() if r["status"] == "identified"}
    assert identified and all(n.startswith(("base.", "tool.")) for n in identified)
    for m, m0 in zip(res.tree.chains, nominal.chains):
        assert np.abs(m.axis - m0.axis).max() == 0 and np.abs(m.point - m0.point).max() == 0
        assert np.abs(m.M - m0.M).max() == 0
    # the zeros (2 mrad) are left in the residuals: far above the noise, and named in a warning
    assert all(c["rms_after"]["mm"] > 20 * SIGMA_MM for c in res.instruments)
    assert {w.code for w in res.warnings} == {"sigma0"}


def test_tree_levels_refuse_auto_and_unknown_names(twin):
    robots, _, _, blocks = twin
    with pytest.raises(KincalInputError, match="--level auto chooses"):
        calibrate_tree(robots, ARMS, blocks, ARMS, level="auto")
    with pytest.raises(KincalInputError, match="cannot fix 'zero.torso_9_joint'.*the tree.*zero.torso_1_joint"):
        calibrate_tree(robots, ARMS, blocks, ARMS, level="joint-offsets", fixed={"zero.torso_9_joint"})
    with pytest.raises(KincalInputError, match="cannot free 'S2.r9'"):
        calibrate_tree(robots, ARMS, blocks, ARMS, free={"S2.r9"})
