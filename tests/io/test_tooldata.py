"""``kincal export CAL.json --format tooldata --dialect D``: the calibrated TCP as each controller's tool data.

Every written file is read back here with a regular expression or ElementTree and scipy's Rotation
(RAPID quaternion scalar first; KUKA A, B, C and FANUC W, P, R: intrinsic Z-Y'-X''; VAL3 rx, ry, rz:
intrinsic X-Y'-Z''; URScript: m and rotation vector), not with kincal's readers, and compared with
the TCP kincal compensates with, on the controller's flange frame, to 1e-6 mm / 1e-6 rad.
"""

from __future__ import annotations

import re
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kincal.cli import main
from kincal.robots import load_robot

ROBOTS = {"rapid": ("abb-irb1600", ".sys"), "krl": ("kuka-kr6-r900", ".dat"), "fanuc": ("fanuc-r2000ic-165f", ".txt"),
          "val3": ("staubli-tx60", ".dtx"), "urscript": ("ur5e", ".script")}


def _T(R, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


@pytest.fixture(scope="module")
def cals():
    from kincal.calibration.calibrate import calibrate
    from kincal.io.calfile import save_calibration
    from kincal.sim.simulate import simulate_sets

    tmp = Path(tempfile.mkdtemp(prefix="kincal-tooldata-"))
    out = {}
    for dialect, (name, _) in ROBOTS.items():
        (meas,), _ = simulate_sets(load_robot(name), (30,), seed=2, orientation=True)
        path = tmp / f"{name}.json"
        save_calibration(calibrate(load_robot(name), meas, method="zrm"), path)
        out[dialect] = path
    return out


def _read_back(dialect: str, path: Path) -> list[np.ndarray]:
    """The tools of a written file, in file order, by the vendor's convention (mm)."""
    text = path.read_bytes().decode("utf-8")  # line ends as written
    out = []
    if dialect == "rapid":
        for m in re.finditer(r"PERS tooldata \w+ := \[TRUE,\[\[([^\]]*)\],\[([^\]]*)\]\],\[0\.001,", text):
            p, q = (np.array(g.split(","), float) for g in m.groups())
            out.append(_T(Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix(), p))
    elif dialect == "krl":
        for m in re.finditer(r"^TOOL_DATA\[\d+\]=\{X (\S+),Y (\S+),Z (\S+),A (\S+),B (\S+),C (\S+)\}\r$", text, re.M):
            v = np.array(m.groups(), float)
            out.append(_T(Rotation.from_euler("ZYX", v[3:], degrees=True).as_matrix(), v[:3]))
    elif dialect == "fanuc":
        pat = r"^UTOOL\[\d+\]" + "".join(rf"\s+{k} = (\S+)" for k in "XYZWPR")
        for m in re.finditer(pat, text, re.M):
            v = np.array(m.groups(), float)
            out.append(_T(Rotation.from_euler("ZYX", v[[5, 4, 3]], degrees=True).as_matrix(), v[:3]))
    elif dialect == "val3":
        ns = {"v": "http://www.staubli.com/robotics/VAL3/Data/2"}
        for d in ET.parse(path).getroot().iterfind(".//v:Data", ns):
            assert d.get("type") == "tool"
            e = d.find("v:Value", ns)
            assert e.get("fatherId") == "flange[0]"
            v = np.array([e.get(k) for k in ("x", "y", "z", "rx", "ry", "rz")], float)
            out.append(_T(Rotation.from_euler("XYZ", v[3:], degrees=True).as_matrix(), v[:3]))
    else:
        for m in re.finditer(r"^\w+ = p\[([^\]]*)\]$", text, re.M):
            v = np.array(m.group(1).split(","), float)
            out.append(_T(Rotation.from_rotvec(v[3:]).as_matrix(), v[:3] * 1000.0))
        assert re.search(r"^set_tcp\(tcp_cal_\w+\)$", text, re.M)
    return out


def _close(a, b, what):
    dp = np.linalg.norm(a[:3, 3] - b[:3, 3])
    dr = Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()
    assert dp < 1e-6 and dr < 1e-6, f"{what}: {dp:.2e} mm, {dr:.2e} rad"


@pytest.mark.parametrize("dialect", ROBOTS)
def test_written_tool_data_is_the_calibrations_tcp_on_the_controller_flange(cals, tmp_path, capsys, dialect):
    from kincal.compensation.targets import tcp_models
    from kincal.io.calfile import load_calibration
    from kincal.robots.flange import tool_flange

    cal_path = cals[dialect]
    out = tmp_path / f"tools{ROBOTS[dialect][1]}"
    offset = (5.0, -3.0, 40.0, 10.0, -20.0, 30.0)  # mm, deg: roll, pitch, yaw = Rz(30) Ry(-20) Rx(10)
    assert main(["export", str(cal_path), "--format", "tooldata", "--dialect", dialect, "-o", str(out),
                 "--tool", "target+" + ",".join(map(str, offset)), "--number", "3"]) == 0
    assert f"wrote {dialect} tool data to {out}" in capsys.readouterr().out
    target, tool = _read_back(dialect, out)
    # The calibration's measured target on the nominal flange (what kincal compensates with) …
    cal = load_calibration(cal_path)
    expected = np.linalg.inv(tool_flange(cal.nominal_robot)) @ tcp_models(cal)[1].tool
    _close(target, expected, f"{dialect} target")
    # … and the --tool TCP at the given offset from it, in the target's frame.
    off = _T(Rotation.from_euler("ZYX", offset[:2:-1], degrees=True).as_matrix(), offset[:3])
    _close(tool, expected @ off, f"{dialect} tool")
    if dialect in ("krl", "fanuc"):
        assert re.findall(r"^(?:TOOL_DATA|UTOOL)\[(\d+)\]", out.read_text(), re.M) == ["3", "4"]


@pytest.mark.parametrize("dialect", ["rapid", "urscript"])
def test_a_flange_tcp_is_written_as_given(cals, tmp_path, capsys, dialect):
    out = tmp_path / f"tools{ROBOTS[dialect][1]}"
    assert main(["export", str(cals[dialect]), "--format", "tooldata", "--dialect", dialect, "-o", str(out),
                 "--tool", "12.5,-4,180,0,25,-90"]) == 0
    _, tool = _read_back(dialect, out)
    _close(tool, _T(Rotation.from_euler("ZYX", [-90, 25, 0], degrees=True).as_matrix(), [12.5, -4, 180]), dialect)


@pytest.mark.parametrize("argv, fragment", [
    (["--dialect", "krl", "-o", "t.dat"], "--dialect krl: the calibration is of abb-irb1600"),
    (["--dialect", "rapid", "-o", "t.csv"], "rapid tool data is written to a .sys or .mod"),
    (["-o", "t.sys"], "--format tooldata needs --dialect"),
    (["--dialect", "cobol", "-o", "t.sys"], "--dialect 'cobol'"),
    (["--dialect", "rapid", "-o", "t.sys", "--tool", "1,2,3"], "--tool"),
])
def test_bad_tooldata_exports(cals, tmp_path, capsys, argv, fragment):
    argv = [str(tmp_path / a) if a.startswith("t.") else a for a in argv]
    code = main(["export", str(cals["rapid"]), "--format", "tooldata", *argv])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and not list(tmp_path.iterdir()), err


def test_dialect_is_refused_for_other_formats(cals, tmp_path, capsys):
    assert main(["export", str(cals["rapid"]), "--format", "table", "--dialect", "rapid", "-o",
                 str(tmp_path / "t.csv")]) == 2
    assert "--dialect is for --format tooldata" in capsys.readouterr().err


def _with_world(cal_path, tmp_path):
    """The calibration with a world registration: four nests, the world turned 30° about z and moved."""
    import json

    from kincal.calibration.world import register_world
    from kincal.io.calfile import load_calibration

    W = _T(Rotation.from_euler("z", 30, degrees=True).as_matrix(), [2500.0, -800.0, 120.0])
    tracker = np.array([[1200.0, 900.0, 0.0], [1300.0, -1000.0, 200.0], [-900.0, -1100.0, 800.0],
                        [-1000.0, 1000.0, 50.0]])
    reg = register_world(["N1", "N2", "N3", "N4"], tracker, tracker @ W[:3, :3].T + W[:3, 3], np.full(4, 0.01))
    d = json.loads(Path(cal_path).read_text())
    d["world_T_tracker"] = json.loads(json.dumps(reg.to_dict(), default=float))
    out = tmp_path / "world.json"
    out.write_text(json.dumps(d))
    return out, load_calibration(out).world_T_base


@pytest.mark.parametrize("dialect", ROBOTS)
def test_world_frame_is_written_where_each_controller_takes_it(cals, tmp_path, capsys, dialect):
    """--frame world: the base in the world as ABB's base frame parameters / KUKA's $ROBROOT, and the
    cell's world as the frame programs name, each read back by the vendor's convention."""
    from kincal.io.programs.fanuc_tp import world_frame
    from kincal.robots import load_robot

    cal_path, wb = _with_world(cals[dialect], tmp_path)
    out = tmp_path / f"tools{ROBOTS[dialect][1]}"
    assert main(["export", str(cal_path), "--format", "tooldata", "--dialect", dialect, "--frame", "world",
                 "--number", "2", "-o", str(out)]) == 0
    assert "the robot's base in the cell's world" in capsys.readouterr().out
    text = out.read_bytes().decode("utf-8")
    base_T_world = np.linalg.inv(wb)

    def zyx(v):
        return _T(Rotation.from_euler("ZYX", v[3:], degrees=True).as_matrix(), v[:3])

    if dialect == "rapid":
        pos = [float(re.search(rf"base_frame_pos_{k} (\S+)", text).group(1)) * 1e3 for k in "xyz"]
        u = [float(re.search(rf"base_frame_orient_u{k} (\S+)", text).group(1)) for k in range(4)]
        _close(_T(Rotation.from_quat([u[1], u[2], u[3], u[0]]).as_matrix(), pos), wb, "base frame")
        m = re.search(r"wobjdata wCellWorld := \[FALSE,TRUE,\"\",\[\[([^\]]*)\],\[([^\]]*)\]\]", text)
        p, q = (np.array(g.split(","), float) for g in m.groups())
        _close(_T(Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix(), p), base_T_world, "wCellWorld")
    elif dialect == "krl":
        agg = r"\{X (\S+),Y (\S+),Z (\S+),A (\S+),B (\S+),C (\S+)\}"
        _close(zyx(np.array(re.search(r"^;\s+\$ROBROOT=" + agg, text, re.M).groups(), float)), wb, "$ROBROOT")
        _close(zyx(np.array(re.search(r"^BASE_DATA\[2\]=" + agg + r"\r$", text, re.M).groups(), float)),
               base_T_world, "BASE_DATA[2]")
    elif dialect == "fanuc":
        m = re.search(r"^UFRAME\[2\]" + "".join(rf"\s+{k} = (\S+)" for k in "XYZWPR"), text, re.M)
        v = np.array(m.groups(), float)
        fw_T_base = np.linalg.inv(world_frame(load_robot(ROBOTS[dialect][0])))
        _close(zyx(v[[0, 1, 2, 5, 4, 3]]), fw_T_base @ base_T_world, "UFRAME[2]")
    elif dialect == "val3":
        ns = {"v": "http://www.staubli.com/robotics/VAL3/Data/2"}
        d = [x for x in ET.parse(out).getroot().iterfind(".//v:Data", ns) if x.get("type") == "frame"]
        assert len(d) == 1 and d[0].get("name") == "fCellWorld"
        e = d[0].find("v:Value", ns)
        assert e.get("fatherId") == "world[0]"
        v = np.array([e.get(k) for k in ("x", "y", "z", "rx", "ry", "rz")], float)
        _close(_T(Rotation.from_euler("XYZ", v[3:], degrees=True).as_matrix(), v[:3]), base_T_world, "fCellWorld")
    else:
        v = np.array(re.search(r"^cell_world = p\[([^\]]*)\]$", text, re.M).group(1).split(","), float)
        _close(_T(Rotation.from_rotvec(v[3:]).as_matrix(), v[:3] * 1000.0), base_T_world, "cell_world")
    if dialect in ("rapid", "krl", "fanuc"):  # (the VAL3 and URScript readers above take every datum / pose)
        assert len(_read_back(dialect, out)) == 1  # the tool data as before


def test_world_frame_export_needs_a_world(cals, tmp_path, capsys):
    code = main(["export", str(cals["rapid"]), "--format", "tooldata", "--dialect", "rapid", "--frame", "world",
                 "-o", str(tmp_path / "t.sys")])
    err = capsys.readouterr().err
    assert code == 2 and "has no world frame" in err and not list(tmp_path.iterdir()), err
