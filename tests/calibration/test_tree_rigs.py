"""A tree's runs in rigs of their own (kincal.calibration.tree_rigs): a tracker moved between two runs.

The twin: the two-arm torso, a first run (left hand) in the tracker's first place — the tree's world —
and a second run (the right hand, and the left again) after the tracker moved by 0.4 m / 0.3 rad. One rig
for all cannot explain the second run (σ0 ≫ 1); a rig per run recovers the truth to the noise floor, the
moved rig's pose with it, and the QR keeps the tree's complete count plus the 6 of the further rig.
Also: one block observing several chains (no named frame) starts and fits like the same rows split.
"""

from __future__ import annotations

import numpy as np
import pytest

from kincal.calibration import calibrate_tree, tree_of
from kincal.errors import KincalInputError
from kincal.instruments.station import StationObservations
from kincal.io.urdf import tree_robots
from kincal.kinematics.transforms import exp_so3, make_T
from kincal.measurements import Measurements
from kincal.sim import measure_frame, perturb_tree
from kincal.sim.tree import sample_joints, tracker_block
from tests.paths import REFERENCE

URDF = REFERENCE / "two_arm_torso.urdf"
ARMS = ("hand_left_link", "hand_right_link")
#: The second run's tracker frame in the first's.
MOVED = make_T(exp_so3(np.array([0.1, -0.25, 0.15])), [400.0, -150.0, 80.0])
SIGMA = 0.05


def moved(m: Measurements, S=MOVED) -> Measurements:
    """``m``'s positions measured from the moved tracker."""
    from dataclasses import replace

    return replace(m, position=m.position @ S[:3, :3].T + S[:3, 3])


@pytest.fixture(scope="module")
def twin():
    robots = tree_robots(URDF, ARMS)
    rng = np.random.default_rng(11)
    tree = tree_of(robots, ARMS)
    truth = perturb_tree(tree, rng)
    run1 = measure_frame(truth, ARMS[0], sample_joints(robots[0], 40, rng), rng, SIGMA)
    run2_right = moved(measure_frame(truth, ARMS[1], sample_joints(robots[1], 40, rng), rng, SIGMA))
    run2_left = moved(measure_frame(truth, ARMS[0], sample_joints(robots[0], 20, rng), rng, SIGMA))
    blocks = [tracker_block(m) for m in (run1, run2_right, run2_left)]
    check = {f: sample_joints(r, 100, rng) for r, f in zip(robots, ARMS)}
    return robots, truth, blocks, check


def _world_error(res, truth, check) -> dict:
    """Held-out RMS (mm) of each chain of the fitted tree against the truth, in the tree's world (noise-free)."""
    out = {}
    for f, q in check.items():
        d = res.tree.chain(f).fk(q)[:, :3, 3] - truth.chain(f).fk(q)[:, :3, 3]
        out[f] = float(np.sqrt(np.mean(np.sum(d * d, axis=1))))
    return out


@pytest.mark.slow  # two tree fits (~3 s)
def test_a_rig_per_run_recovers_a_moved_tracker(twin):
    robots, truth, blocks, check = twin
    frames = [ARMS[0], ARMS[1], ARMS[0]]
    one = calibrate_tree(robots, ARMS, blocks, frames, max_iter=15)  # (biased: it would iterate long)
    assert one.fit.sigma0 > 30  # one rig for both runs: biased
    assert max(_world_error(one, truth, check).values()) > 1.0
    res = calibrate_tree(robots, ARMS, blocks, frames, sources=["run1.csv", "run2r.csv", "run2l.csv"],
                         rigs=[None, "moved", "moved"])
    assert 0.8 < res.fit.sigma0 < 1.2
    err = _world_error(res, truth, check)
    assert max(err.values()) < 2 * SIGMA, err  # the truth, to the noise floor
    # rank = the tree's complete count, + 6 for the further rig (its pose in the reference)
    assert res.model_rank == res.complete_count == 4 * 16 + 2 * 6 - 2 * 3
    assert len(res.analysis.kept) == res.model_rank + 6
    # the moved rig's two files are one station block: 3 files, 2 blocks
    assert len(res.blocks) == 2 and isinstance(res.blocks[1], StationObservations)
    assert res.instruments[1]["file"] == "run2r.csv+run2l.csv"
    assert res.instruments[1]["frame"] == "hand_right_link+hand_left_link"
    rigs = res.summary()["rigs"]
    assert rigs["tracker"]["reference"] and rigs["tracker"]["files"] == ["run1.csv"]
    assert np.allclose(rigs["tracker"]["tracker_T_base"], res.tree.base)
    S = np.array(rigs["moved"]["rig_T_reference"])
    assert np.abs(S[:3, 3] - MOVED[:3, 3]).max() < 0.1 and np.abs(S[:3, :3] - MOVED[:3, :3]).max() < 1e-4
    assert np.allclose(rigs["moved"]["tracker_T_base"], S @ res.tree.base)
    assert all(s is not None and 0 < s < 0.1 for s in rigs["moved"]["rig_T_reference_std"])
    # the right hand is seen only through the moved rig: its calibration is in that rig's frame
    right, left = res.calibrations[ARMS[1]], res.calibrations[ARMS[0]]
    assert right.options["rig"] == "moved" and right.options["reference_rig"] == "tracker"
    assert left.options["rig"] == "tracker"
    m = blocks[1].meas
    d = right.model.fk(m.q)[:, :3, 3] - m.position
    assert np.sqrt(np.mean(np.sum(d * d, axis=1))) < 2 * SIGMA  # predicts its run's data as measured
    assert np.allclose(right.identified_model.base, S @ res.tree.base)  # that rig's tracker_T_base


def test_a_rig_for_a_block_that_is_no_tracker_is_refused(twin):
    from kincal.instruments.pair_distance import PairDistances

    robots, truth, blocks, _ = twin
    tree = tree_of(robots, ARMS)
    Q = np.zeros((5, tree.n_joints))
    rows = np.stack([tree.frame_rows(ARMS[0], Q), tree.frame_rows(ARMS[1], Q)], axis=1)
    bar = PairDistances(q=rows, distance_mm=np.full(5, 300.0), pair=tuple("abcde"), sigma_mm=np.full(5, 0.01))
    with pytest.raises(KincalInputError, match="rig 'b' for a calibration file of pair-distance.*tracker's frame"):
        calibrate_tree(robots, ARMS, [blocks[0], bar], [ARMS[0], None], rigs=[None, "b"])


def test_one_block_of_several_chains_starts_and_fits(twin):
    """Without a named frame a block's rows are the tree's (the last column names the chain): the rig is
    registered on the rows of its first chain; the fit equals that of the same rows as two blocks."""
    robots, truth, _, _ = twin
    rng = np.random.default_rng(4)
    tree = tree_of(robots, ARMS)
    ms = [measure_frame(truth, f, sample_joints(r, 30, rng), rng, SIGMA) for r, f in zip(robots, ARMS)]
    q = np.vstack([tree.tree_q(c, m.q) for c, m in enumerate(ms)])
    both = Measurements(q=q, position=np.vstack([m.position for m in ms]), sigma_p=np.full(len(q), SIGMA))
    res = calibrate_tree(robots, ARMS, [tracker_block(both)], [None])
    two = calibrate_tree(robots, ARMS, [tracker_block(m) for m in ms], ARMS)
    assert res.model_rank == res.complete_count == two.model_rank
    assert res.fit.converged and 0.7 < res.fit.sigma0 < 1.3
    assert res.fit.cost == pytest.approx(two.fit.cost, rel=1e-6)
    assert res.instruments[0]["frame"] == "hand_left_link+hand_right_link"
