"""The built-in FANUC R-2000iC/165F against its ROS-Industrial URDF, controller joints included.

``tests/reference/fanuc_r2000ic165f_fk.npz`` is made by ``tests/reference/make_fanuc_fixture.py``
with yourdfpy from the URDF skeleton transcribed from ``fanuc_r2000ic_support`` (never kincal):
50 seeded controller readings J1..J6 within the URDF's limits, the URDF joint values the
ROS-Industrial FANUC driver derives from them (joint_3 = J3 + J2), and the URDF's poses of
link_6 (the flange) and tool0. kincal's built-in, given the *controller* readings, must
reproduce every pose to 1e-9 mm.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from kincal.kinematics.models import frame_from_xyz_rpy
from kincal.kinematics.transforms import rotation_error
from kincal.robots import load_robot
from tests.paths import REFERENCE

FIXTURE = REFERENCE / "fanuc_r2000ic165f_fk.npz"
URDF = REFERENCE / "fanuc_r2000ic165f.urdf"


@pytest.fixture(scope="module")
def ref():
    z = np.load(FIXTURE, allow_pickle=False)
    return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def fanuc():
    return load_robot("fanuc-r2000ic-165f")


def _assert_close(T, T_ref, tol_mm=1e-9, tol_rad=1e-12):
    dp = np.linalg.norm(T[:, :3, 3] - T_ref[:, :3, 3], axis=1)
    dr = rotation_error(T[:, :3, :3], T_ref[:, :3, :3])
    assert dp.max() <= tol_mm, dp.max()
    assert dr.max() <= tol_rad, dr.max()


def test_fixture_is_what_the_script_says(ref):
    meta = json.loads(str(ref["meta"]))
    assert meta["n"] == len(ref["q_controller"]) == 50 and meta["j23_factor"] == 1.0
    # the configurations exercise the coupling: J2 spans most of its range
    assert np.ptp(ref["q_controller"][:, 1]) > np.deg2rad(90)
    np.testing.assert_array_equal(ref["q_urdf"][:, 2], ref["q_controller"][:, 2] + ref["q_controller"][:, 1])


def test_fk_from_controller_joints_matches_urdf(ref, fanuc):
    q_model = fanuc.to_model_joints(ref["q_controller"])
    np.testing.assert_allclose(q_model, ref["q_urdf"], rtol=0, atol=1e-15)
    _assert_close(fanuc.model.fk(q_model), ref["T_link6"])
    # FANUC's faceplate frame is the flange times rpy(180, -90, 0) deg, as the file's source says
    tool0 = frame_from_xyz_rpy([0, 0, 0], np.deg2rad([180.0, -90.0, 0.0]))
    _assert_close(fanuc.model.with_frames(tool=tool0).fk(q_model), ref["T_tool0"])
    # and the controller commands for those poses are the readings back
    np.testing.assert_allclose(fanuc.to_controller_joints(q_model), ref["q_controller"], rtol=0, atol=1e-15)


def test_without_the_coupling_the_pose_is_wrong(ref, fanuc):
    """The map matters: reading J3 as the model's joint variable misplaces the flange by metres."""
    T = fanuc.model.fk(ref["q_controller"])
    err = np.linalg.norm(T[:, :3, 3] - ref["T_link6"][:, :3, 3], axis=1)
    assert np.median(err) > 100.0


def test_limits_are_the_urdf_controller_limits(ref, fanuc):
    np.testing.assert_allclose(fanuc.limits[:, 0], ref["lower"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(fanuc.limits[:, 1], ref["upper"], rtol=0, atol=1e-15)
    assert fanuc.within_limits(ref["q_controller"]).all()
    # many of these readings put the *model* J3 (J2 + J3) outside the J3 range: limits are checked
    # on controller values, not on model values
    assert not fanuc.within_limits(fanuc.to_model_joints(ref["q_controller"])).all()


def test_live_urdf_when_yourdfpy_is_available(fanuc):
    yourdfpy = pytest.importorskip("yourdfpy")
    robot = yourdfpy.URDF.load(str(URDF), load_meshes=False, build_scene_graph=True)
    rng = np.random.default_rng(7)
    qc = rng.uniform(-2 * np.pi, 2 * np.pi, size=(10, 6))  # beyond the limits too
    T_ref = []
    for q in fanuc.to_model_joints(qc):
        robot.update_cfg(dict(zip([f"joint_{i}" for i in range(1, 7)], q)))
        T_ref.append(robot.get_transform("link_6", "base_link"))
    T_ref = np.array(T_ref)
    T_ref[:, :3, 3] *= 1000.0
    _assert_close(fanuc.model.fk(fanuc.to_model_joints(qc)), T_ref)
