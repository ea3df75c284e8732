"""KRL and FANUC TP multi-tool cells on the twin's true arm: examples/krl_cell (tools and bases in
$config.dat) and examples/fanuc_cell (UTOOL / UFRAME numbers from a CSV each, or SYSFRAME.VA).

Each filtered program is run as its controller would: every Cartesian target solved on the nominal
model, with its own tool and frame, on the branch its configuration names; the true arm of the
simulator twin then says where the TCP lands. Filtered, every target is reached within 1.3× the
calibration's validation floor (as for RAPID's examples/two_tool_cell, tests/io/test_program_cell.py).
The KRL cell stated in a cell's world (``filter --frame world``, $ROBROOT at the calibration's
world_T_base, nests measured with noise) reaches its targets in the true world as well.
The example files are checked against their generator (tests/io/cell_examples.py).
"""

from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from kincal.cli import main
from kincal.io.programs import CARTESIAN, load_cell, parse_program_file
from kincal.robots import load_robot
from tests import paths
from tests.io.cell_examples import FANUC_ROBOT, KRL_ROBOT, fanuc_cell, krl_cell

KRL = paths.EXAMPLES / "krl_cell"
FANUC = paths.EXAMPLES / "fanuc_cell"
_NUM = re.compile(r"[-+]?\d*\.?\d+(?:[eE][-+]?\d+)?")


@pytest.mark.parametrize("folder, make", [(KRL, krl_cell), (FANUC, fanuc_cell)])
def test_example_cells_are_their_generators(folder, make):
    for name, text in make().items():
        got = (folder / name).read_bytes().decode("ascii")
        assert _NUM.sub("#", got) == _NUM.sub("#", text), name
        np.testing.assert_allclose(np.array(_NUM.findall(got), float), np.array(_NUM.findall(text), float),
                                   atol=2e-3, err_msg=name)


def _twin(name):
    from kincal.calibration.calibrate import calibrate
    from kincal.io.calfile import save_calibration
    from kincal.sim.simulate import simulate_sets

    robot = load_robot(name)
    sets, truth = simulate_sets(robot, (60, 40), seed=11, orientation=True)
    res = calibrate(robot, sets[0], method="zrm", validation=sets[1])
    path = Path(tempfile.mkdtemp(prefix="kincal-cells-")) / f"{name}.json"
    save_calibration(res, path)
    return path, truth, res


@pytest.fixture(scope="module")
def krl_twin():
    return _twin(KRL_ROBOT)


@pytest.fixture(scope="module")
def fanuc_twin():
    return _twin(FANUC_ROBOT)


def _true_errors(cal_path, truth, program_in, program_out, cell, root_T_base=None, tracker_T_root=None):
    """Position error (mm) of the true arm's TCP at every Cartesian target of ``program_in``, moved to
    as written in ``program_in`` and in ``program_out``; and the distinct tools used. ``root_T_base``:
    the controller's base frame in the programs' world (KRL $ROBROOT; default the identity);
    ``tracker_T_root``: that world where the tracker sees it, the truth the targets are judged by
    (default the calibration's base frame)."""
    from kincal.compensation.targets import tcp_models
    from kincal.io.calfile import load_calibration
    from kincal.kinematics import ik

    cal = load_calibration(cal_path)
    robot = cal.nominal_robot
    target = tcp_models(cal)[1].tool  # the measured target on the nominal flange
    base_T_root = np.eye(4) if root_T_base is None else np.linalg.inv(root_T_base)
    parsed_in, parsed_out = (parse_program_file(p, robot, cell=cell) for p in (program_in, program_out))
    errors, tools = {"before": [], "after": []}, set()
    for t_in, t_out in zip(parsed_in.targets, parsed_out.targets, strict=True):
        assert t_in.name == t_out.name
        if t_in.kind != CARTESIAN:
            continue
        _, nom = tcp_models(cal, t_in.flange_T_tool)
        tools.add(tuple(np.round(t_in.flange_T_tool[:3, 3], 6)))
        desired = (cal.tracker_T_base @ base_T_root if tracker_T_root is None else tracker_T_root) @ t_in.base_T_tool
        for key, t in (("before", t_in), ("after", t_out)):
            q = None
            for seed in np.atleast_2d(t.seed):
                sol = ik.ik_nearest(nom, (base_T_root @ t.base_T_tool)[None], seed, limits=robot.limits,
                                    joint_map=robot.controller)
                cand = t.resolve(sol.q)[0] if t.resolve is not None else sol.q[0]
                if sol.ok[0] and np.isfinite(cand).all():
                    q = cand
                    break
            assert q is not None, t.label
            real = truth.true_poses(q[None])[0] @ np.linalg.inv(target) @ t_in.flange_T_tool
            errors[key].append(np.linalg.norm(real[:3, 3] - desired[:3, 3]))
    return np.array(errors["before"]), np.array(errors["after"]), tools


def _check(name, twin, program_in, program_out, cell, root_T_base=None, tracker_T_root=None):
    path, truth, res = twin
    before, after, tools = _true_errors(path, truth, program_in, program_out, cell, root_T_base, tracker_T_root)
    floor = res.validation["after"]["pos_mean"]
    print(f"{name}: {len(after)} targets, before {before.mean():.3f} mm, after {after.mean():.4f} mm "
          f"(max {after.max():.4f}), floor {floor:.4f} mm")
    assert len(after) == 6 and len(tools) == 2
    assert after.mean() <= 1.3 * floor
    assert before.mean() > 10 * after.mean()
    return after


@pytest.mark.slow
def test_krl_cell_with_config_dat_on_the_true_arm(krl_twin, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    cfg = KRL / "$config.dat"
    assert main(["filter", str(krl_twin[0]), str(KRL / "cell.dat"), "-o", str(out / "cell.dat"),
                 "--tools", str(cfg), "--frames", str(cfg)]) == 0
    assert "cartesian targets: 6 found, 6 compensated" in capsys.readouterr().out
    shutil.copy(KRL / "cell.src", out / "cell.src")  # the module's other half, read with it
    _check("KRL cell", krl_twin, KRL / "cell.dat", out / "cell.dat", load_cell(cfg, cfg))
    # Only the targets' numbers changed.
    assert _NUM.sub("#", (out / "cell.dat").read_text()) == _NUM.sub("#", (KRL / "cell.dat").read_text())


@pytest.mark.slow
def test_fanuc_cell_with_frame_files_on_the_true_arm(fanuc_twin, tmp_path, capsys):
    prog = FANUC / "two_tool_cell.ls"
    outs = {}
    for label, tools, frames in (("csv", FANUC / "utool.csv", FANUC / "uframe.csv"),
                                 ("va", FANUC / "SYSFRAME.VA", FANUC / "SYSFRAME.VA")):
        outs[label] = tmp_path / f"{label}.ls"
        assert main(["filter", str(fanuc_twin[0]), str(prog), "-o", str(outs[label]), "--tools", str(tools),
                     "--frames", str(frames)]) == 0
        assert "cartesian targets: 6 found, 6 compensated" in capsys.readouterr().out
    _check("FANUC cell", fanuc_twin, prog, outs["csv"], load_cell(FANUC / "utool.csv", FANUC / "uframe.csv"))
    # The controller's own frame dump gives the same program as the CSVs copied from its screens.
    assert outs["va"].read_bytes() == outs["csv"].read_bytes()
    text_in, text_out = prog.read_text(), outs["csv"].read_text()
    strip = re.compile(r"CONFIG : '[^']*'")
    assert _NUM.sub("#", strip.sub("", text_out)) == _NUM.sub("#", strip.sub("", text_in))


# -- FANUC SYSFRAME.VA ------------------------------------------------------------------------------

_VA = """<HTML> <HEAD></HEAD> <BODY> <PRE>
[*SYSTEM*]$CELL_FLOOR  Storage: SHADOW  Access: RW  : POSITION =
  Group: 1   Config: N D B, 0, 0, 0
  X:     0.000   Y:     0.000   Z:     0.000
  W:     0.000   P:     0.000   R:     0.000

[*SYSTEM*]$MNUFRAME  Storage: SHADOW  Access: RW  : ARRAY[2,3] OF POSITION
    [1,1] =
  Group: 1   Config: N U T, 0, 0, 0
  X:  3495.600   Y:  5813.000   Z: -1166.400
  W:      .140   P:      .080   R:   -90.040
    [1,2] =   'fixture'
  Group: 1   Config: N D B, 0, 0, 0
  X:  -676.509   Y:  -828.698   Z:  -784.181
  W:     0.000   P:   -12.500   R:     4.467
    [1,3] = Uninitialized
    [2,1] =
  Group: 2   Config:
  X:   100.000   Y:     0.000   Z:     0.000
  W:     0.000   P:     0.000   R:     0.000

[*SYSTEM*]$MNUFRAMENUM  Storage: SHADOW  Access: RW  : ARRAY[2] OF BYTE
  [1] = 1
  [2] = 1

[*SYSTEM*]$MNUTOOL  Storage: SHADOW  Access: RW  : ARRAY[1,2] OF POSITION
    [1,1] =
  Group: 1   Config: N U T, 0, 0, 0
  X:    -1.314   Y: -1090.600   Z:   764.587
  W:  -180.000   P:     0.000   R:   -90.000
    [1,2] =
  Group: 1   Config: N D B, 0, 0, 0
  X:     0.000   Y:     0.000   Z:     0.000
  W:     0.000   P:     0.000   R:     0.000
</PRE> </BODY> </HTML>
"""


def _wpr(x, y, z, w, p, r):
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3], T[:3, 3] = Rotation.from_euler("ZYX", [r, p, w], degrees=True).as_matrix(), [x, y, z]
    return T


def test_sysframe_va_tools_and_user_frames(tmp_path):
    """The .VA layout of a controller's SYSFRAME.VA (as controllers of V7.70 to V9.40 write it): frames
    by number, motion group 1 only, never-set frames left out, other variables skipped."""
    from kincal.io.programs import read_cell_file

    path = tmp_path / "SYSFRAME.VA"
    path.write_text(_VA)
    frames, tools = read_cell_file(path, "frames"), read_cell_file(path, "tools")
    assert set(frames) == {"1", "2"} and set(tools) == {"1", "2"}
    np.testing.assert_allclose(frames["1"].T, _wpr(3495.6, 5813.0, -1166.4, 0.14, 0.08, -90.04), atol=1e-9)
    np.testing.assert_allclose(frames["2"].T, _wpr(-676.509, -828.698, -784.181, 0, -12.5, 4.467), atol=1e-9)
    np.testing.assert_allclose(tools["1"].T, _wpr(-1.314, -1090.6, 764.587, -180, 0, -90), atol=1e-9)
    np.testing.assert_allclose(tools["2"].T, np.eye(4), atol=1e-12)
    assert frames["2"].line == 12 and frames["2"].name == "UFRAME[2]"
    # Another extension: told by its records.
    (tmp_path / "frames.txt").write_text(_VA)
    assert set(read_cell_file(tmp_path / "frames.txt", "tools")) == {"1", "2"}


@pytest.mark.parametrize("edit, row, fragment", [
    (("  X:    -1.314   Y: -1090.600   Z:   764.587\n", "  J1 =    -5.999 deg   J2 =  10.000 deg\n"), 29,
     "'J1 = -5.999 deg J2 = 10.000 deg' is not a line kincal reads"),
    (("  W:  -180.000   P:     0.000   R:   -90.000\n", ""), 27, r"$MNUTOOL[1,1] is not complete"),
    (("ARRAY[1,2] OF POSITION", "ARRAY[1,2] OF JOINTPOS"), 26, "not ARRAY[groups,frames] OF POSITION"),
    (("<HTML> <HEAD></HEAD> <BODY> <PRE>", "garbage first"), 1, "is not a .VA record header"),
    (("  X:    -1.314   Y: -1090.600   Z:   764.587", "  X:    -1.314   Y: -1O90.600   Z:   764.587"), 29,
     "is not a line kincal reads"),
    (("  Group: 1   Config: N U T, 0, 0, 0\n  X:    -1.314", "  Group: 2   Config: N U T, 0, 0, 0\n  X:    -1.314"),
     28, "names motion group 2"),
])
def test_bad_sysframe_va_is_refused_with_its_line(tmp_path, edit, row, fragment):
    from kincal.errors import KincalInputError
    from kincal.io.programs import read_cell_file

    assert edit[0] in _VA
    path = tmp_path / "SYSFRAME.VA"
    path.write_text(_VA.replace(edit[0], edit[1], 1))
    with pytest.raises(KincalInputError, match=re.escape(fragment)) as exc:
        read_cell_file(path, "tools")
    assert exc.value.row == row, str(exc.value)


@pytest.mark.slow
def test_krl_cell_stated_in_the_cells_world(krl_twin, tmp_path, capsys):
    """filter --frame world: the KRL cell with its bases and its $NULLFRAME target carried into a cell
    world (the controller's $ROBROOT at world_T_base) writes the same numbers in each base, and the
    world-frame image of the $WORLD target, as the base-frame run."""
    import json

    from scipy.spatial.transform import Rotation

    from kincal.calibration.world import register_world
    from kincal.io.calfile import load_calibration

    d = json.loads(krl_twin[0].read_text())
    W = np.eye(4)
    W[:3, :3], W[:3, 3] = Rotation.from_euler("z", -60, degrees=True).as_matrix(), [1800.0, 400.0, 50.0]
    tracker = np.array([[1200.0, 900.0, 0.0], [1300.0, -1000.0, 200.0], [-900.0, -1100.0, 800.0],
                        [-1000.0, 1000.0, 50.0]])
    # The nests as a tracker measures them, 0.01 mm noise: the registration carries its own error.
    seen = tracker + np.random.default_rng(5).normal(0.0, 0.01, tracker.shape)
    reg = register_world(["N1", "N2", "N3", "N4"], seen, tracker @ W[:3, :3].T + W[:3, 3], np.full(4, 0.01))
    d["world_T_tracker"] = json.loads(json.dumps(reg.to_dict(), default=float))
    cal_path = tmp_path / "world.json"
    cal_path.write_text(json.dumps(d))
    wb = load_calibration(cal_path).world_T_base

    def agg(T):
        a, b, c = Rotation.from_matrix(T[:3, :3]).as_euler("ZYX", degrees=True)
        return "X {:.4f},Y {:.4f},Z {:.4f},A {:.6f},B {:.6f},C {:.6f}".format(*T[:3, 3], a, b, c)

    def frame(text):
        v = dict(kv.split() for kv in text.split(","))
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("ZYX", [float(v[k]) for k in "ABC"], degrees=True).as_matrix()
        T[:3, 3] = [float(v[k]) for k in "XYZ"]
        return T

    cfg = (KRL / "$config.dat").read_text()
    cfg_w = re.sub(r"(BASE_DATA\[\d\]=\{)([^}]*)\}", lambda m: m.group(1) + agg(wb @ frame(m.group(2))) + "}", cfg)
    dat = (KRL / "cell.dat").read_text()
    m = re.search(r"XP6=\{(X [^,]*,Y [^,]*,Z [^,]*,A [^,]*,B [^,]*,C [^,]*)", dat)
    dat_w = dat.replace(m.group(1), agg(wb @ frame(m.group(1))), 1)
    for name, text in (("$config.dat", cfg_w), ("cell.dat", dat_w)):
        (tmp_path / name).write_text(text, newline="")
    shutil.copy(KRL / "cell.src", tmp_path / "cell.src")
    (tmp_path / "b").mkdir()
    (tmp_path / "w").mkdir()
    assert main(["filter", str(krl_twin[0]), str(KRL / "cell.dat"), "-o", str(tmp_path / "b" / "cell.dat"),
                 "--tools", str(KRL / "$config.dat"), "--frames", str(KRL / "$config.dat")]) == 0
    assert main(["filter", str(cal_path), str(tmp_path / "cell.dat"), "-o", str(tmp_path / "w" / "cell.dat"),
                 "--frame", "world", "--tools", str(tmp_path / "$config.dat"),
                 "--frames", str(tmp_path / "$config.dat")]) == 0
    capsys.readouterr()
    pos = re.compile(r"XP(\d)=\{(X [^,]*,Y [^,]*,Z [^,]*,A [^,]*,B [^,]*,C [^,]*)")
    base = {k: frame(v) for k, v in pos.findall((tmp_path / "b" / "cell.dat").read_text())}
    world = {k: frame(v) for k, v in pos.findall((tmp_path / "w" / "cell.dat").read_text())}
    assert sorted(base) == sorted(world) == ["1", "2", "3", "4", "5", "6"]
    for k in base:
        want = wb @ base[k] if k == "6" else base[k]
        np.testing.assert_allclose(world[k][:3, 3], want[:3, 3], atol=3e-3, err_msg=f"XP{k}")
        np.testing.assert_allclose(world[k][:3, :3], want[:3, :3], atol=1e-5, err_msg=f"XP{k}")
    # On the twin's true arm, the controller's $ROBROOT at the calibration's world_T_base: the world-frame
    # cell, filtered, reaches its targets in the true world (W) within 1.3× the calibration's floor, and
    # within two σ of the registration of the base-frame cell's result.
    for sub in ("b", "w"):
        shutil.copy(KRL / "cell.src", tmp_path / sub / "cell.src")  # the module's other half, read with it
    after_w = _check("KRL cell in the world", (cal_path, krl_twin[1], krl_twin[2]), tmp_path / "cell.dat",
                     tmp_path / "w" / "cell.dat", load_cell(tmp_path / "$config.dat", tmp_path / "$config.dat"), wb,
                     np.linalg.inv(W))
    after_b = _true_errors(krl_twin[0], krl_twin[1], KRL / "cell.dat", tmp_path / "b" / "cell.dat",
                           load_cell(KRL / "$config.dat", KRL / "$config.dat"))[1]
    parsed = parse_program_file(tmp_path / "w" / "cell.dat", load_robot(KRL_ROBOT),
                                cell=load_cell(tmp_path / "$config.dat", tmp_path / "$config.dat"))
    sigma = reg.sigma_at(np.array([t.base_T_tool[:3, 3] for t in parsed.targets if t.kind == CARTESIAN]))
    print(f"KRL cell: world {after_w.mean():.4f} mm, base {after_b.mean():.4f} mm, registration σ at the targets "
          f"{sigma.mean():.4f} mm")
    assert abs(after_w.mean() - after_b.mean()) <= 2.0 * sigma.mean()
