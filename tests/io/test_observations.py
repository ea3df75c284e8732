"""Instrument data files: the instrument is read from the columns, values arrive in kincal's units,
bad files are refused naming the file, line and column."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from kincal.errors import KincalInputError
from kincal.instruments import FixedPoints, PairDistances, PivotDistances, PlaneContacts
from kincal.io.observations import read_observations
from kincal.robots import load_robot


def _write(path, q_deg, **cols):
    df = pd.DataFrame({f"q{j + 1}": q_deg[:, j] for j in range(q_deg.shape[1])} | cols)
    df.to_csv(path, index=False)
    return path


@pytest.fixture
def robot():
    return load_robot("staubli-tx60")


def test_a_ballbar_file_is_read_as_pivot_distances(tmp_path, robot):
    rng = np.random.default_rng(0)
    q = rng.uniform(-60, 60, (8, 6))
    d = rng.uniform(140, 160, 8)
    path = _write(tmp_path / "bar.csv", q, distance_mm=d, pivot=list("AAAABBBB"), sigma_mm=np.full(8, 0.002))
    obs = read_observations(path, robot)
    assert isinstance(obs, PivotDistances)
    assert np.allclose(obs.q, robot.to_model_joints(np.deg2rad(q)))
    assert np.array_equal(obs.distance_mm, d) and obs.pivot == tuple("AAAABBBB") and obs.pivots == ("A", "B")
    assert np.all(obs.sigma_mm == 0.002)
    # without a sigma column: the instrument's default σ
    path = _write(tmp_path / "bar2.csv", q, distance_mm=d, pivot=list("AAAABBBB"))
    assert np.all(read_observations(path, robot).sigma_mm == PivotDistances.default_sigma)


def test_bad_instrument_files_name_the_place(tmp_path, robot):
    q = np.zeros((4, 6)) + 10.0
    no_instrument = _write(tmp_path / "a.csv", q, length=[1.0] * 4)
    with pytest.raises(KincalInputError, match="no instrument's") as e:
        read_observations(no_instrument, robot)
    assert "distance_mm, pivot" in e.value.hint
    empty_id = _write(tmp_path / "b.csv", q, distance_mm=[1.0] * 4, pivot=["A", "", "A", "A"])
    with pytest.raises(KincalInputError, match="empty pivot") as e:
        read_observations(empty_id, robot)
    assert e.value.row == 3 and e.value.column == "pivot"
    bad_sigma = _write(tmp_path / "c.csv", q, distance_mm=[1.0] * 4, pivot=["A"] * 4, sigma_mm=[0.1, 0.0, 0.1, 0.1])
    with pytest.raises(KincalInputError, match="positive") as e:
        read_observations(bad_sigma, robot)
    assert e.value.row == 3
    with pytest.raises(KincalInputError, match="unknown instrument 'camera2'"):
        read_observations(bad_sigma, robot, instrument="camera2")


def test_a_length_bar_file_is_read_as_pairs(tmp_path, robot):
    rng = np.random.default_rng(1)
    q = rng.uniform(-60, 60, (6, 6))
    d = np.repeat([400.0, 400.1, 399.9], 2)
    path = _write(tmp_path / "pairs.csv", q, distance_mm=d, pair=["a", "a", "b", "b", "c", "c"])
    obs = read_observations(path, robot)
    assert isinstance(obs, PairDistances) and obs.n == 3
    assert np.allclose(obs.q[:, 1], robot.to_model_joints(np.deg2rad(q[1::2])))
    assert np.array_equal(obs.distance_mm, [400.0, 400.1, 399.9])
    lone = _write(tmp_path / "lone.csv", q, distance_mm=d, pair=["a", "a", "b", "b", "c", "d"])
    with pytest.raises(KincalInputError, match="pair 'c': 1 row"):
        read_observations(lone, robot)


def test_plane_and_fixed_point_files_are_told_apart_by_their_columns(tmp_path, robot):
    rng = np.random.default_rng(2)
    q = rng.uniform(-60, 60, (6, 6))
    planes = read_observations(_write(tmp_path / "p.csv", q, plane=list("AAABBB"), offset_mm=np.full(6, 3.0)), robot)
    assert isinstance(planes, PlaneContacts) and np.all(planes.offset_mm == 3.0)
    assert np.all(planes.sigma_mm == PlaneContacts.default_sigma)
    points = read_observations(_write(tmp_path / "f.csv", q, point=list("AAABBB"), sigma_mm=np.full(6, 0.01)), robot)
    assert isinstance(points, FixedPoints) and points.point == tuple("AAABBB")
    both = _write(tmp_path / "b.csv", q, point=list("AAABBB"), plane=list("AAABBB"))
    with pytest.raises(KincalInputError, match="several instruments"):
        read_observations(both, robot)
    assert isinstance(read_observations(both, robot, instrument="plane-contact"), PlaneContacts)


def test_joint_columns_by_joint_name_as_tracker_files_take_them(tmp_path, robot):
    """``q_<joint name>`` (any order, any letter case) reads the same observations as ``q1 … qN``; a q_ column
    naming no joint, one missing, or both kinds of column together are one line naming the column."""
    rng = np.random.default_rng(1)
    q = rng.uniform(-60, 60, (8, 6))
    d = rng.uniform(140, 160, 8)
    ref = read_observations(_write(tmp_path / "num.csv", q, distance_mm=d, pivot=list("AAAABBBB")), robot)
    named = {f"q_{n.upper() if k % 2 else n.lower()}": q[:, k] for k, n in reversed(list(enumerate(robot.joint_names)))}
    pd.DataFrame(named | {"distance_mm": d, "pivot": list("AAAABBBB")}).to_csv(tmp_path / "named.csv", index=False)
    obs = read_observations(tmp_path / "named.csv", robot)
    assert np.array_equal(obs.q, ref.q) and np.array_equal(obs.distance_mm, ref.distance_mm)
    bad = pd.read_csv(tmp_path / "named.csv").rename(columns={f"q_{robot.joint_names[2].lower()}": "q_elbow"})
    bad.to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(KincalInputError, match="column 'q_elbow' names no joint of the robot") as e:
        read_observations(tmp_path / "bad.csv", robot)
    assert e.value.column == "q_elbow" and e.value.row == 1
    bad.drop(columns=["q_elbow"]).to_csv(tmp_path / "missing.csv", index=False)
    with pytest.raises(KincalInputError, match=f"missing joint column q_{robot.joint_names[2]}"):
        read_observations(tmp_path / "missing.csv", robot)
    both = pd.read_csv(tmp_path / "named.csv").assign(q1=q[:, 0])
    both.to_csv(tmp_path / "both.csv", index=False)
    with pytest.raises(KincalInputError, match="joint columns by number .q1. and by name"):
        read_observations(tmp_path / "both.csv", robot)
