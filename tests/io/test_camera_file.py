"""The camera file (flat keys or OpenCV's camera_matrix / distortion_coefficients, FileStorage YAML
as OpenCV writes it) and the markers file: read back what was written; bad files refused naming
the file, the key or line, and what to do."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from kincal.errors import KincalInputError
from kincal.instruments.camera import INTRINSICS
from kincal.io.camera import read_camera, read_markers

K = [1200.0, 1180.0, 960.0, 600.0, -0.12, 0.05, 0.001, -0.0005, -0.01]


def _write(tmp_path, data, name="camera.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def test_flat_keys_read_back(tmp_path):
    data = dict(zip(INTRINSICS, K), mounting="world", image_width=1920, image_height=1200)
    cam = read_camera(_write(tmp_path, data))
    assert np.array_equal(cam.intrinsics, K) and cam.mounting == "world" and (cam.width, cam.height) == (1920, 1200)
    # distortion absent: no distortion
    cam = read_camera(_write(tmp_path, dict(zip(INTRINSICS[:4], K[:4]), mounting="flange")))
    assert np.array_equal(cam.intrinsics, K[:4] + [0.0] * 5) and cam.width is None


def test_opencv_keys_read_back(tmp_path):
    A = [[K[0], 0.0, K[2]], [0.0, K[1], K[3]], [0.0, 0.0, 1.0]]
    cam = read_camera(_write(tmp_path, {"mounting": "flange", "camera_matrix": A,
                                        "distortion_coefficients": K[4:], "width": 1920, "height": 1200}))
    assert np.array_equal(cam.intrinsics, K) and cam.mounting == "flange"
    # four coefficients (no k3), and OpenCV's 8 with zero rational terms
    cam = read_camera(_write(tmp_path, {"mounting": "world", "camera_matrix": sum(A, []), "dist_coeffs": K[4:8]}))
    assert np.array_equal(cam.intrinsics, K[:8] + [0.0])
    cam = read_camera(_write(tmp_path, {"mounting": "world", "camera_matrix": A,
                                        "distortion_coefficients": K[4:] + [0.0, 0.0, 0.0]}))
    assert np.array_equal(cam.intrinsics, K)


def test_opencv_filestorage_yaml_reads_as_written(tmp_path):
    p = tmp_path / "cv.yml"
    p.write_text("%YAML:1.0\n---\nimage_width: 1920\nimage_height: 1200\nmounting: world\n"
                 "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                 f"   data: [ {K[0]}, 0., {K[2]}, 0., {K[1]}, {K[3]}, 0., 0., 1. ]\n"
                 "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
                 f"   data: [ {', '.join(map(str, K[4:]))} ]\n")
    cam = read_camera(p)
    assert np.allclose(cam.intrinsics, K, rtol=0, atol=0) and (cam.width, cam.height) == (1920, 1200)


@pytest.mark.parametrize("data, message", [
    ({"mounting": "world"}, r"no intrinsics: fx, fy, cx, cy missing — give fx, fy, cx, cy"),
    ({"mounting": "world", "fx": 1200.0, "fy": 1200.0}, r"no intrinsics: cx, cy missing"),
    (dict(zip(INTRINSICS, K)), r"no 'mounting' — mounting: world"),
    ({**dict(zip(INTRINSICS, K)), "mounting": "ceiling"}, r"key mounting: mounting 'ceiling' is not one of world, flange"),
    ({**dict(zip(INTRINSICS, K)), "mounting": "world", "fx": "big"}, r"key fx: 'big' is not a finite number"),
    ({**dict(zip(INTRINSICS, K)), "mounting": "world", "fx": -5.0}, r"fx, fy positive"),
    ({**dict(zip(INTRINSICS, K)), "mounting": "world", "lens": 6}, r"unknown key 'lens'"),
    ({**dict(zip(INTRINSICS, K)), "mounting": "world", "camera_matrix": [1] * 9}, r"both camera_matrix and fx"),
    ({"mounting": "world", "camera_matrix": [[1, 0, 2], [0, 1, 3]]}, r"key camera_matrix: expected 9 numbers"),
    ({"mounting": "world", "camera_matrix": [[1, 0.1, 2], [0, 1, 3], [0, 0, 1]]}, r"skewed camera matrix"),
    ({"mounting": "world", "camera_matrix": [[1, 0, 2], [0, 1, 3], [0, 0, 1]],
      "distortion_coefficients": [0, 0, 0, 0, 0, 0.1, 0, 0]}, r"beyond k1, k2, p1, p2, k3 are not modelled"),
    ({**dict(zip(INTRINSICS, K)), "mounting": "world", "image_width": 19.5}, r"not a positive whole number"),
])
def test_bad_camera_files_are_refused(tmp_path, data, message):
    p = _write(tmp_path, data)
    with pytest.raises(KincalInputError, match=message) as err:
        read_camera(p)
    assert str(p) in str(err.value)


def test_markers_read_back(tmp_path):
    p = tmp_path / "markers.csv"
    p.write_text("# board of the camera test\nid,x_mm,y_mm,z_mm\nA,-40,-30,0\nB,40,-30,0\n7,0,0,15.5\n")
    m = read_markers(p)
    assert list(m) == ["A", "B", "7"] and np.array_equal(m["7"], [0.0, 0.0, 15.5])


@pytest.mark.parametrize("text, message", [
    ("id,x,y\nA,1,2\n", r"line 1: no column 'z'"),
    ("id,x,y,z\nA,1,2,3\nA,4,5,6\n", r"line 3, column id: marker 'A' is given twice"),
    ("id,x,y,z\nA,1,two,3\n", r"line 2, column y: 'two' is not a finite number"),
    ("id,x,y,z\nA,1,2\n", r"line 2: 3 values for 4 columns"),
    ("id,x,y,z\n", r"no markers"),
])
def test_bad_markers_files_are_refused(tmp_path, text, message):
    p = tmp_path / "markers.csv"
    p.write_text(text)
    with pytest.raises(KincalInputError, match=message):
        read_markers(p)
