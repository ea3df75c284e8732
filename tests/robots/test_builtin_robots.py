"""The numpy-free listing of the built-in robots against the full, validated load."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from kincal.robots import builtin as builtin_robots
from kincal.robots import builtin_names, load_robot
from tests import paths

SRC = str(paths.SRC)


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
    assert not {"numpy", "scipy", "threadpoolctl", "yaml"} & set(loaded)
    for r in builtin_robots.summaries():
        (cells,) = [ln.split("\t") for ln in text.splitlines() if ln.startswith(r.name + "\t")]
        assert cells == [r.name, r.convention, str(r.n_joints), r.description]


def test_committed_index_matches_every_built_in_file():
    """index.json is what PyYAML itself reads from each file (rewrite it with
    ``python -m kincal.robots.builtin`` after editing a built-in robot file)."""
    import yaml

    index = json.loads(builtin_robots.INDEX.read_text(encoding="utf-8"))
    assert set(index["robots"]) == set(builtin_robots.builtin_names())
    for name in builtin_robots.builtin_names():
        raw = builtin_robots.builtin_path(name).read_bytes()
        entry = index["robots"][name]
        assert entry["bytes"] == len(raw), f"{name}: index.json is stale; run python -m kincal.robots.builtin"
        assert entry["document"] == yaml.safe_load(raw.decode("utf-8")), name
        assert builtin_robots.builtin_document(name) == entry["document"]


def _index_with(tmp_path, name, edit, keep_checksum=True):
    index = json.loads(builtin_robots.INDEX.read_text(encoding="utf-8"))
    entry = index["robots"][name]
    edit(entry["document"])
    if not keep_checksum:
        entry["crc32"] ^= 1
    path = tmp_path / "index.json"
    path.write_text(json.dumps(index), encoding="utf-8")
    return path


def test_load_uses_the_index_only_while_the_file_is_unchanged(tmp_path, monkeypatch):
    def rename(doc):
        doc["description"] = "from the index"

    monkeypatch.setattr(builtin_robots, "INDEX", _index_with(tmp_path, "ur5e", rename))
    assert load_robot("ur5e").description == "from the index"  # the index is what is read
    assert [r.description for r in builtin_robots.summaries() if r.name == "ur5e"] == ["from the index"]
    monkeypatch.setattr(builtin_robots, "INDEX", _index_with(tmp_path, "ur5e", rename, keep_checksum=False))
    assert builtin_robots.builtin_document("ur5e") is None
    truth = load_robot("ur5e")  # checksum differs: the YAML file itself
    assert truth.description != "from the index"
    monkeypatch.setattr(builtin_robots, "INDEX", tmp_path / "missing.json")
    assert load_robot("ur5e").description == truth.description
    assert [r.name for r in builtin_robots.summaries()] == builtin_robots.builtin_names()


def test_written_index_reads_back_with_json(tmp_path):
    path = builtin_robots.write_index(tmp_path / "index.json")
    assert json.loads(path.read_text(encoding="utf-8")) == json.loads(builtin_robots.INDEX.read_text(encoding="utf-8"))


def test_a_damaged_index_is_ignored(tmp_path, monkeypatch):
    truth = load_robot("kuka-kr6-r900")
    for text in ("", "{", "[]", '{"format": "kincal-builtin-index/1", "robots": []}',
                 '{"format": "other/1", "robots": {}}', '{"format": "kincal-builtin-index/1", "robots": {"kuka-kr6-r900": 3}}'):
        path = tmp_path / "index.json"
        path.write_text(text, encoding="utf-8")
        monkeypatch.setattr(builtin_robots, "INDEX", path)
        r = load_robot("kuka-kr6-r900")
        assert (r.name, r.description, r.n_joints) == (truth.name, truth.description, truth.n_joints), text
        assert len(builtin_robots.summaries()) == len(builtin_names())
