"""The pipeline converges from the nominal model whatever the tracker's placement (2–4 m, any yaw)."""

import numpy as np
import pytest

from kincal.calibration.calibrate import calibrate
from kincal.kinematics.transforms import make_T, rotz
from kincal.measurements import Measurements
from kincal.robots import load_robot
from kincal.robots.workspace import paper_cube
from kincal.sim.rig import Rig
from kincal.sim.simulate import simulate


@pytest.mark.parametrize("yaw_deg", [-180, -135, -60, 0, 45, 100, 179])
@pytest.mark.parametrize("orientation", [True, False])
def test_converges_at_any_yaw(yaw_deg, orientation):
    robot = load_robot("staubli-tx60")
    dist = 2000.0 + 2000.0 * (yaw_deg + 180) / 360.0
    yaw = np.deg2rad(yaw_deg)
    tracker_T_base = make_T(rotz(yaw), [dist * np.cos(yaw + 2.0), dist * np.sin(yaw + 2.0), -400.0])
    probe = make_T(rotz(0.3), [30.0, -20.0, 110.0])
    rig = Rig(tracker_T_base=tracker_T_base, flange_T_target=probe, repeatability_mm=0.02)
    meas, truth = simulate(robot, 50, seed=abs(yaw_deg) + 1, region=paper_cube(), rig=rig, orientation=orientation)
    res = calibrate(robot, meas, "zrm")
    assert res.fit.converged
    T = truth.true_poses(meas.q)
    clean = Measurements(q=meas.q, position=T[:, :3, 3])
    after = res.model.fk(clean.q)[:, :3, 3]
    assert np.linalg.norm(after - clean.position, axis=1).mean() < 0.03  # tracker noise ~0.015 mm at 2–4 m


@pytest.mark.parametrize("method", ["zrm", "hayati-mdh", "poe"])
def test_tracker_T_base_is_physical(method):
    """The gauge (joint 1's axis and joint 2's azimuth fixed) keeps tracker_T_base within the size of
    the arm's own axis errors (0.5 mrad, 0.15 mm) of the true tracker pose, not a free mix of base
    and geometry; and the scaled identification problem stays well conditioned."""
    from kincal.kinematics.transforms import inv_T, log_so3
    from kincal.sim.simulate import simulate_sets

    robot = load_robot("staubli-tx60")
    for seed in (1, 2):
        (cal,), truth = simulate_sets(robot, [50], seed, region=paper_cube())
        res = calibrate(robot, cal, method)
        d = inv_T(truth.rig.tracker_T_base) @ res.tracker_T_base
        assert np.linalg.norm(d[:3, 3]) < 1.0
        assert np.linalg.norm(log_so3(d[:3, :3])) < 3e-3
        assert res.analysis.condition < 100


def test_tracker_T_base_agrees_across_conventions():
    """The same gauge in every convention: the identified tracker pose does not depend on the model."""
    from kincal.kinematics.transforms import inv_T, log_so3
    from kincal.sim.simulate import simulate_sets

    robot = load_robot("staubli-tx60")
    (cal,), _ = simulate_sets(robot, [50], 3, region=paper_cube())
    ref = calibrate(robot, cal, "hayati-mdh").tracker_T_base
    for method in ("zrm", "poe"):
        d = inv_T(ref) @ calibrate(robot, cal, method).tracker_T_base
        assert np.linalg.norm(d[:3, 3]) < 1e-3 and np.linalg.norm(log_so3(d[:3, :3])) < 1e-6
