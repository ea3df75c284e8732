"""The numpy-free listing of the built-in robots against the full, validated load."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from kincal import builtin_robots
from kincal.robots import builtin_names, load_robot

SRC = str(Path(__file__).resolve().parents[1] / "src")


def test_every_summary_agrees_with_the_full_load():
    rows = builtin_robots.summaries()
    assert [r.name for r in rows] == builtin_names() == builtin_robots.builtin_names()
    assert len(rows) >= 5
    for r in rows:
        robot = load_robot(r.name)
        assert (r.name, r.convention, r.n_joints, r.description) == (
            robot.name, robot.model.convention, robot.n_joints, robot.description)
        assert builtin_robots.builtin_path(r.name).is_file()


def test_robots_command_loads_no_numpy_and_lists_every_robot():
    code = ("import contextlib, io, json, sys\nfrom kincal.cli import main\nbuf = io.StringIO()\n"
            "with contextlib.redirect_stdout(buf):\n    assert main(['robots']) == 0\n"
            "print(json.dumps([buf.getvalue(), sorted({m.split('.')[0] for m in sys.modules})]))")
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""), COLUMNS="200")
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    text, loaded = json.loads(p.stdout.strip().splitlines()[-1])
    assert not {"numpy", "scipy", "threadpoolctl"} & set(loaded)
    for r in builtin_robots.summaries():
        line = next(ln for ln in text.splitlines() if f" {r.name} " in ln)
        cells = [c.strip() for c in line.strip("│ \n").split("│")]
        assert cells[:3] == [r.name, r.convention, str(r.n_joints)]
        assert r.description.startswith(cells[3])
