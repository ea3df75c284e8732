"""ISO 9283 path orientation characteristics AT_a … RT_c: a hand-built path with known orientation
deviations, checked against an independent computation (scipy's Euler angles, not kincal's), and
a position-only stream that reports position only."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kincal.iso9283.path import evaluate_path, path_characteristics, read_path_samples
from kincal.iso9283.path import test_path as iso_test_path
from kincal.iso9283.plan import Cube

R0 = Rotation.from_euler("ZYX", [35.0, -20.0, 150.0], degrees=True).as_matrix()  # c, b, a: a generic command
CUBE = Cube(centre=np.array([500.0, 0.0, 500.0]), side=200.0, rotation=R0)
N_CYCLES, SAMPLES, POINTS = 8, 1201, 100


def _hand_built(seed=0):
    """Cycles of the line sampled densely (not at the calculation points), each cycle j turned from the
    command by Rx(α_j + g·s) about the target's own x axis (s ∈ [0, 1] along the line), and by a
    fixed small turn about its z axis — known deviations that vary along the path and per cycle."""
    rng = np.random.default_rng(seed)
    dense, _ = iso_test_path(CUBE, "line").sample(SAMPLES)
    s = np.linspace(0.0, 1.0, SAMPLES)
    alpha = np.radians(0.05) * rng.standard_normal(N_CYCLES) + np.radians(0.02)
    gamma = np.radians(0.03) * rng.standard_normal(N_CYCLES)
    g = np.radians(0.1)
    rotations = []
    for j in range(N_CYCLES):
        # One axis per cycle and path: the geodesic between neighbouring samples is exact.
        axis = np.array([1.0, 0.0, np.tan(gamma[j] / (alpha[j] + g * 0.5))])
        axis /= np.linalg.norm(axis)
        angle = alpha[j] + g * s
        rotations.append(R0 @ Rotation.from_rotvec(angle[:, None] * axis).as_matrix())
    return dense, rotations


def _scipy_characteristics(command_xyz, command_R, dense, rotations):
    """AT_a … RT_c computed independently: the attained orientation at each calculation point is the
    one of the cycle's (single-axis) rotation at the point's parameter along the line, and the angles
    a, b, c are scipy's intrinsic ZYX Euler angles (R = Rz(c)·Ry(b)·Rx(a))."""
    start, end = dense[0], dense[-1]
    t = (command_xyz - start) @ (end - start) / np.sum((end - start) ** 2)  # parameter of each point
    s = np.linspace(0.0, 1.0, SAMPLES)
    devs = []
    c_abc = Rotation.from_matrix(command_R).as_euler("ZYX")[:, ::-1]
    for R in rotations:
        rv = Rotation.from_matrix(R0.T @ R).as_rotvec()  # (k, 3), angle linear in s along one axis
        at_t = np.stack([np.interp(t, s, rv[:, k]) for k in range(3)], axis=1)
        abc = Rotation.from_matrix(R0 @ Rotation.from_rotvec(at_t).as_matrix()).as_euler("ZYX")[:, ::-1]
        devs.append(np.angle(np.exp(1j * (abc - c_abc))))  # wrapped to ±π
    d = np.array(devs)  # (n, m, 3)
    return np.abs(d.mean(axis=0)).max(axis=0), (3.0 * d.std(axis=0, ddof=1)).max(axis=0)


def test_orientation_characteristics_match_an_independent_computation():
    dense, rotations = _hand_built()
    command, tangent = iso_test_path(CUBE, "line").sample(POINTS)
    command_R = np.repeat(R0[None], POINTS, axis=0)
    pc = path_characteristics([dense] * N_CYCLES, command, tangent, rotations, command_R)
    ok = pc.used
    assert ok.sum() >= POINTS - 2  # at most the line's two ends are not crossed
    at_ref, rt_ref = _scipy_characteristics(command[ok], command_R[ok], dense, rotations)
    np.testing.assert_allclose(pc.AT_abc, at_ref, atol=1e-9)
    np.testing.assert_allclose(pc.RT_abc, rt_ref, atol=1e-9)
    assert pc.AT_abc[0] > np.radians(0.05)  # a real deviation, not a trivially small one
    # Position is untouched by the turns: the exact path has AT_p = RT_p = 0.
    assert pc.AT_p < 1e-9 and pc.RT_p < 1e-9


def test_a_constant_turn_about_x_is_ap_a_and_its_spread_is_rt_a():
    """The simplest known answer: cycle j turned by δ_j about the base x axis at the identity command
    (a = δ_j exactly, b = c = 0): AT_a = |mean δ|, RT_a = 3·S_δ, AT_b = AT_c = 0."""
    cube = Cube(centre=CUBE.centre, side=CUBE.side, rotation=np.eye(3))
    dense, _ = iso_test_path(cube, "line").sample(500)
    delta = np.radians([0.10, 0.12, 0.07, 0.11, 0.09])
    rotations = [np.repeat(Rotation.from_euler("x", d).as_matrix()[None], len(dense), axis=0) for d in delta]
    command, tangent = iso_test_path(cube, "line").sample(50)
    pc = path_characteristics([dense] * len(delta), command, tangent, rotations, np.repeat(np.eye(3)[None], 50, 0))
    assert pc.AT_abc[0] == pytest.approx(delta.mean(), abs=1e-12)
    assert pc.RT_abc[0] == pytest.approx(3.0 * delta.std(ddof=1), abs=1e-12)
    assert pc.AT_abc[1:].max() < 1e-12 and pc.RT_abc[1:].max() < 1e-12


def test_evaluate_path_in_the_tracker_frame_and_a_position_only_stream():
    dense, rotations = _hand_built(seed=1)
    tracker_T_base = np.eye(4)
    tracker_T_base[:3, :3] = Rotation.from_euler("z", 30.0, degrees=True).as_matrix()
    tracker_T_base[:3, 3] = [2000.0, -500.0, 100.0]
    p_tracker = dense @ tracker_T_base[:3, :3].T + tracker_T_base[:3, 3]
    quat = np.concatenate([Rotation.from_matrix(tracker_T_base[:3, :3] @ R).as_quat(scalar_first=True)
                           for R in rotations])
    position = np.tile(p_tracker, (N_CYCLES, 1))
    cycle = np.repeat(np.arange(1, N_CYCLES + 1), SAMPLES)
    command, _ = iso_test_path(CUBE, "line").sample(POINTS)
    command_R = np.repeat(R0[None], POINTS, axis=0)
    res = evaluate_path(position, cycle, command, "line", tracker_T_base, quat, command_R)
    pc = path_characteristics([dense] * N_CYCLES, command, iso_test_path(CUBE, "line").sample(POINTS)[1], rotations,
                              command_R)
    assert res["orientation"] is True
    np.testing.assert_allclose([res[f"AT_{a}_deg"] for a in "abc"], np.degrees(pc.AT_abc), atol=1e-7)
    np.testing.assert_allclose([res[f"RT_{a}_deg"] for a in "abc"], np.degrees(pc.RT_abc), atol=1e-7)
    assert len(res["AT_abc_deg"]) == res["calculation_points"] == len(res["command_mm"])
    only = evaluate_path(position, cycle, command, "line", tracker_T_base)
    assert only["orientation"] is False and "position-only" in only["orientation_note"]
    assert not any(k.startswith(("AT_a", "RT_a")) for k in only)
    assert only["AT_p_mm"] == pytest.approx(res["AT_p_mm"], abs=1e-12)


def test_the_stream_reader_takes_orientations_where_the_file_has_them(tmp_path):
    f = tmp_path / "s.csv"
    rows = [f"{c},{100 + k},0,500,0.70710678,0.70710678,0,0" for c in (1, 2) for k in range(3)]
    f.write_text("cycle,x,y,z,qw,qx,qy,qz\n" + "\n".join(rows) + "\n")
    s = read_path_samples(f)
    assert s.quaternion.shape == (6, 4) and np.allclose(np.linalg.norm(s.quaternion, axis=1), 1.0)
    f.write_text("cycle,x,y,z\n" + "\n".join(",".join(r.split(",")[:4]) for r in rows) + "\n")
    assert read_path_samples(f).quaternion is None
