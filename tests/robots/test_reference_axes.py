"""The beyond-six-axes built-ins against independent descriptions (``tests/reference/axes_fk.npz``).

Made by ``tests/reference/make_axes_fixture.py`` without kincal: the Panda from a URDF of
franka_description's joint origins and the TX60 on its track from a URDF whose arm is transcribed
from the ROS-Industrial ``staubli_tx60_support`` description (``tests/reference/tx60_track.urdf``,
sources in its header), both evaluated by yourdfpy, and the Cobra 600 from its published DH table
multiplied out in plain numpy. kincal's built-ins, given the same joint values, must give every
flange pose to 1e-9 mm / 1e-12 rad. The track's URDF is also evaluated here, live.
"""

from __future__ import annotations

import numpy as np
import pytest

from kincal.kinematics.transforms import rotation_error
from kincal.robots import load_robot
from tests.paths import REFERENCE

FIXTURE = REFERENCE / "axes_fk.npz"
TRACK_URDF = REFERENCE / "tx60_track.urdf"


@pytest.fixture(scope="module")
def ref():
    z = np.load(FIXTURE, allow_pickle=False)
    return {k: z[k] for k in z.files}


@pytest.mark.parametrize("name", ["franka-panda", "adept-cobra600", "staubli-tx60-track"])
def test_fk_matches_the_independent_description(ref, name):
    robot = load_robot(name)
    key = name.replace("-", "_")
    q = ref[f"{key}_q"].copy()
    if name == "adept-cobra600":
        q[:, 2] *= 1000.0  # the fixture's quill stroke is in m, kincal's joint variable in mm
    assert robot.within_limits(q).all()
    T = robot.model.fk(q)
    T_ref = ref[f"{key}_T"]
    assert np.abs(T[:, :3, 3] - T_ref[:, :3, 3]).max() <= 1e-9
    assert rotation_error(T[:, :3, :3], T_ref[:, :3, :3]).max() <= 1e-12
    # the draws really use the extra axes: the track over metres, the quill over its stroke
    if name == "staubli-tx60-track":
        assert np.ptp(q[:, 0]) > 2000.0
    if name == "adept-cobra600":
        assert np.ptp(q[:, 2]) > 100.0


def test_panda_is_redundant_and_scara_has_four_dof():
    panda, cobra = load_robot("franka-panda"), load_robot("adept-cobra600")
    q = np.array([[0.1, -0.4, 0.2, -2.0, 0.3, 1.8, 0.5]])
    assert np.linalg.matrix_rank(panda.model.joint_jacobian(q)[0]) == 6  # 7 joints, one self-motion
    qs = np.array([[0.3, 0.7, 50.0, 0.2]])
    J = cobra.model.joint_jacobian(qs)[0]
    assert np.linalg.matrix_rank(J) == 4
    np.testing.assert_allclose(J[:, 2], [0, 0, -1, 0, 0, 0], atol=1e-12)  # the quill moves down, mm/mm


def test_track_against_its_urdf_evaluated_by_yourdfpy():
    """The built-in against the URDF (ROS-Industrial TX60 behind a 3 m track), evaluated by yourdfpy
    here: poses over the whole rail and every joint range, and the URDF's limits."""
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(TRACK_URDF), load_meshes=False, build_scene_graph=True)
    robot = load_robot("staubli-tx60-track")
    names = ["track"] + [f"joint_{i}" for i in range(1, 7)]
    lim = np.array([[urdf.joint_map[n].limit.lower, urdf.joint_map[n].limit.upper] for n in names])
    lim[0] *= 1000.0  # the URDF's track in m, kincal's T1 in mm
    np.testing.assert_allclose(robot.limits, lim, atol=1e-12)
    rng = np.random.default_rng(12)
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(25, 7))
    q[0] = 0.0
    q[1] = [3000.0, 0.3, -0.4, 0.5, 1.0, 0.7, -2.0]  # the far end of the rail
    T_ref = []
    for qi in q:
        urdf.update_cfg({"track": qi[0] / 1000.0} | dict(zip(names[1:], qi[1:])))
        T = urdf.get_transform("tool0", "world").copy()
        T[:3, 3] *= 1000.0
        T_ref.append(T)
    T_ref = np.array(T_ref)
    T = robot.model.fk(q)
    assert np.abs(T[:, :3, 3] - T_ref[:, :3, 3]).max() <= 1e-9
    assert rotation_error(T[:, :3, :3], T_ref[:, :3, :3]).max() <= 1e-12
    np.testing.assert_allclose(T_ref[0, :3, 3], [0.0, 20.0, 1045.0], atol=1e-9)  # the file's stated check
    assert np.ptp(T_ref[:, 0, 3]) > 2000.0
