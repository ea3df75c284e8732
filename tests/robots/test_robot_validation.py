"""Robot files are validated like CSVs (issue 7): required and unknown keys, names, numbers, and
YAML / JSON that cannot exhaust memory or the stack."""

from __future__ import annotations

import copy
import json
import time
import tracemalloc
from importlib import resources

import numpy as np
import pytest
import yaml

from kincal.cli import main
from kincal.errors import KincalInputError
from kincal.kinematics.convert import convert
from kincal.robots import builtin_names, load_robot, robot_from_dict, robot_to_dict, save_robot
from kincal.robots.safe_load import MAX_BYTES, MAX_DEPTH
from tests.paths import DOCS


def _dict(name="ur5e", to=None) -> dict:
    r = load_robot(name)
    if to:
        r = r.with_model(convert(r.model, to))
    return copy.deepcopy(robot_to_dict(r))


def _write(tmp_path, data, name="arm.yaml"):
    p = tmp_path / name
    if isinstance(data, str):
        p.write_text(data, encoding="utf-8")
    elif name.endswith(".json"):
        p.write_text(json.dumps(data), encoding="utf-8")
    else:
        p.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return p


def _error(path) -> KincalInputError:
    with pytest.raises(KincalInputError) as ei:
        load_robot(str(path))
    text = str(ei.value)
    assert "\n" not in text and str(path) in text
    return ei.value


def _cli_fails(capsys, path):
    assert main(["show", str(path)]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("kincal: error:") and "Traceback" not in out + err
    return lines[0]


# --------------------------------------------------------------------------------------------
# required keys
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("key", ["format", "name", "convention", "units", "joints"])
def test_required_top_level_keys(tmp_path, key):
    d = _dict()
    d.pop(key)
    err = _error(_write(tmp_path, d))
    assert err.key == key and "missing" in str(err) and f"add '{key}" in str(err)


def test_missing_units_is_an_error_not_mm_deg(tmp_path, capsys):
    """The issue: a file in metres without `units` was read as mm and shrank 1000×."""
    d = yaml.safe_load((resources.files("kincal.robots") / "data" / "puma560.yaml").read_text(encoding="utf-8"))
    assert d["units"] == {"length": "m", "angle": "deg"}
    assert robot_from_dict(d).model.d[0] == pytest.approx(671.83)
    d.pop("units")
    err = _error(_write(tmp_path, d))
    assert err.key == "units" and "length: mm, angle: deg" in err.hint
    assert "units" in _cli_fails(capsys, tmp_path / "arm.yaml")
    d["units"] = {"length": "m"}
    assert _error(_write(tmp_path, d)).key == "units.angle"


@pytest.mark.parametrize(("key", "hint"), [("name", "add 'name: J3'"), ("type", "add 'type: revolute'")])
def test_required_joint_keys(tmp_path, key, hint):
    d = _dict()
    d["joints"][2].pop(key)
    err = _error(_write(tmp_path, d))
    assert err.key == f"joints[3].{key}" and hint in str(err)


# --------------------------------------------------------------------------------------------
# unknown keys, with a suggestion, at every level
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("edit", "key", "suggestion"), [
    (lambda d: d.update(jionts=d.pop("joints")), "jionts", "joints"),
    (lambda d: d.update(tol={"xyz": [0, 0, 0]}), "tol", "tool"),
    (lambda d: d["joints"][1].update(alpah=d["joints"][1].pop("alpha")), "joints[2].alpah", "alpha"),
    (lambda d: d["joints"][4].update(limit=[-1, 1]), "joints[5].limit", "limits"),
    (lambda d: d["base"].update(xzy=[0, 0, 0]), "base.xzy", "xyz"),
    (lambda d: d["tool"].update(rpz=[0, 0, 0]), "tool.rpz", "rpy"),
    (lambda d: d["units"].update(lenght="mm"), "units.lenght", "length"),
    (lambda d: d.update(metadata={"payload": 5}), "metadata.payload", "payload_kg"),
    (lambda d: d.update(controller={"signs": [1] * 6}), "controller.signs", "sign"),
])
def test_unknown_keys_suggest_the_closest(tmp_path, edit, key, suggestion):
    d = _dict()
    edit(d)
    err = _error(_write(tmp_path, d))
    assert err.key == key
    assert "unknown key" in str(err) and f"did you mean '{suggestion}'?" in str(err)


def test_keys_of_another_convention_are_unknown(tmp_path):
    d = _dict()  # dh
    d["joints"][0]["u"] = [0, 0, 1]
    err = _error(_write(tmp_path, d))
    assert err.key == "joints[1].u" and "convention dh" in str(err)
    d = _dict()
    d["flange"] = {"b": [0, 0, 70]}
    assert _error(_write(tmp_path, d)).key == "flange"
    z = _dict("staubli-tx60")
    z["flange"]["xyz"] = [0, 0, 70]
    err = _error(_write(tmp_path, z))
    assert err.key == "flange.xyz"
    d = _dict()
    d["joints"][1]["beta"] = 0.0  # Hayati's beta in a DH table
    assert _error(_write(tmp_path, d)).key == "joints[2].beta"


# --------------------------------------------------------------------------------------------
# names
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["UR5e", "my arm", "-arm", "", "a" * 65, 5, "arm/1"])
def test_robot_name_rule(tmp_path, name):
    d = _dict()
    d["name"] = name
    err = _error(_write(tmp_path, d))
    assert err.key == "name" and "lowercase" in str(err)


@pytest.mark.parametrize("name", ["ur5e", "cell-7.arm_2", "a" * 64, "0x"])
def test_robot_names_accepted(name):
    d = _dict()
    d["name"] = name
    assert robot_from_dict(d).name == name


def test_joint_names_unique_and_well_formed(tmp_path):
    d = _dict()
    d["joints"][4]["name"] = "J2"
    err = _error(_write(tmp_path, d))
    assert err.key == "joints[5].name" and "already used by joints[2]" in str(err)
    for bad in ("J 1", "", 3, "ä1"):
        d = _dict()
        d["joints"][0]["name"] = bad
        assert _error(_write(tmp_path, d)).key == "joints[1].name"


def test_text_fields_must_be_text(tmp_path):
    d = _dict()
    d["description"] = ["a", "b"]
    err = _error(_write(tmp_path, d))
    assert err.key == "description" and "expected text" in str(err)


# --------------------------------------------------------------------------------------------
# numbers
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "key"), [
    ("a: .nan", "joints[2].a"),
    ("a: .inf", "joints[2].a"),
    ("a: -.inf", "joints[2].a"),
])
def test_non_finite_yaml_numbers(tmp_path, text, key):
    d = _dict()
    body = yaml.safe_dump(d, sort_keys=False).replace("a: -425.0", text, 1)
    assert text in body
    err = _error(_write(tmp_path, body))
    assert err.key == key and "finite" in str(err)


def test_metres_declared_as_mm_and_mm_as_metres(tmp_path):
    d = _dict("ur5e")  # mm
    d["units"]["length"] = "m"  # 162.5 "m"
    err = _error(_write(tmp_path, d))
    assert "passes" in str(err) and "units.length" in err.hint
    d = _dict("ur5e")
    d["joints"][1]["a"] = -25_000.0  # a 25 m upper arm
    err = _error(_write(tmp_path, d))
    assert err.key.startswith("joints[") and "farther than any arm reaches" in str(err)


def test_absurd_single_numbers(tmp_path):
    d = _dict()
    d["joints"][2]["d"] = 5e6  # 5 km
    err = _error(_write(tmp_path, d))
    assert err.key == "joints[3].d" and "implausibly large" in str(err)
    d = _dict()
    d["tool"]["xyz"] = [0, 0, 30_000]
    assert _error(_write(tmp_path, d)).key == "tool.xyz"
    d = _dict()
    d["joints"][0]["alpha"] = 4000.0
    assert _error(_write(tmp_path, d)).key == "joints[1].alpha"


def test_limits_wider_than_ten_turns_and_reversed(tmp_path):
    d = _dict()
    d["units"]["angle"] = "rad"  # degree limits declared as radians: ±360 rad = ±57 turns
    for j in d["joints"]:
        for k in ("theta", "alpha"):
            j[k] = float(np.deg2rad(j[k]))
    err = _error(_write(tmp_path, d))
    assert err.key == "joints[1].limits" and "implausibly large" in str(err)
    d = _dict()
    d["joints"][3]["limits"] = [10, 10]
    err = _error(_write(tmp_path, d))
    assert err.key == "joints[4].limits" and "lower limit must be below" in str(err)
    d = _dict()
    d["joints"][3]["limits"] = [-3600, 3600]  # exactly 10 turns: allowed
    assert robot_from_dict(d).limits[3, 1] == pytest.approx(20 * np.pi)


def test_non_unit_axes(tmp_path):
    p = _dict("ur5e", "poe")
    p["joints"][2]["axis"] = [0, 0, 2]
    err = _error(_write(tmp_path, p, "arm.json"))
    assert err.key == "joints[3].axis" and "unit vector" in str(err)


def test_metadata_numbers(tmp_path):
    d = _dict()
    d["metadata"] = {"payload_kg": -5}
    assert _error(_write(tmp_path, d)).key == "metadata.payload_kg"
    d["metadata"] = {"payload_kg": "five"}
    assert _error(_write(tmp_path, d)).key == "metadata.payload_kg"


def test_converted_dh_of_a_calibrated_arm_stays_readable(tmp_path):
    """An exact DH table of nearly parallel axes has d of ±100 m that cancel: still a valid file."""
    r = load_robot("staubli-tx60")
    rng = np.random.default_rng(4)
    delta = rng.normal(size=len(r.model.error_names)) * np.where(np.array(r.model.error_units) == "mm", 0.5, 1e-3)
    dh = r.with_model(convert(r.model.retract(delta), "dh"))
    assert np.abs(dh.model.d).max() > 20_000
    save_robot(dh, tmp_path / "dh.yaml")
    back = load_robot(str(tmp_path / "dh.yaml"))
    np.testing.assert_allclose(back.model.d, dh.model.d, rtol=1e-15, atol=1e-12)


# --------------------------------------------------------------------------------------------
# current files stay valid and mean the same
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", builtin_names())
def test_builtin_files_round_trip_unchanged(tmp_path, name):
    r = load_robot(name)
    d = robot_to_dict(r)
    for ext in ("yaml", "json"):
        p = tmp_path / f"{name}.{ext}"
        save_robot(r, p)
        text = p.read_text(encoding="utf-8")
        assert (json.loads(text) if ext == "json" else yaml.safe_load(text)) == d
        assert "&id" not in text and "*id" not in text
        back = load_robot(str(p))
        # the same numbers (robot_to_dict cleans round-off below 1e-12 for legibility)
        np.testing.assert_allclose(back.model.params, r.model.params, rtol=0, atol=1e-12)
        # limits too: a file in rad (franka-panda's) is written in deg to 1e-12 deg ≈ 2e-14 rad
        np.testing.assert_allclose(back.limits, r.limits, rtol=0, atol=1e-13)
        assert back.designation == r.designation and back.manufacturer == r.manufacturer
        np.testing.assert_array_equal(back.controller.C, r.controller.C)


def test_designation_is_kept():
    assert load_robot("abb-irb1600").designation == "IRB 1600-10/1.45"
    assert robot_to_dict(load_robot("abb-irb1600"))["model"] == "IRB 1600-10/1.45"


# --------------------------------------------------------------------------------------------
# YAML / JSON that could exhaust memory or the stack
# --------------------------------------------------------------------------------------------


_BOMB = """format: kincal-robot/1
name: bomb
convention: dh
units: {length: mm, angle: deg}
a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]
h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]
i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]
description: [*i,*i,*i,*i,*i,*i,*i,*i,*i]
joints: []
"""


def test_alias_bomb_is_refused_fast_in_bounded_memory(tmp_path, capsys):
    p = _write(tmp_path, _BOMB, "bomb.yaml")
    tracemalloc.start()
    t0 = time.process_time()
    err = _error(p)
    cpu = time.process_time() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "expands to more than" in str(err) and err.row is not None and err.row <= 9
    assert peak < 20e6, peak  # bytes; the unbounded expansion is 9^10 ≈ 3.5e9 strings
    assert cpu < 5.0  # generous for a shared machine; the refusal takes milliseconds
    line = _cli_fails(capsys, p)
    assert "bomb.yaml" in line


def test_harmless_aliases_are_read(tmp_path):
    """PyYAML's own dump writes anchors for shared lists; such a file is fine."""
    d = _dict()
    lim = [-360.0, 360.0]
    for j in d["joints"]:
        j["limits"] = lim
    text = yaml.safe_dump(d, sort_keys=False)
    assert "&id001" in text and "*id001" in text
    r = load_robot(str(_write(tmp_path, text)))
    np.testing.assert_allclose(r.limits[:, 1], 2 * np.pi)


@pytest.mark.parametrize("ext", ["yaml", "json"])
def test_deep_nesting_is_refused(tmp_path, ext):
    deep = "[" * 200_000 + "]" * 200_000
    text = f"description: {deep}\n" if ext == "yaml" else '{"description": ' + deep + "}"
    p = _write(tmp_path, text, f"deep.{ext}")
    err = _error(p)
    assert f"nested more than {MAX_DEPTH} levels" in str(err)


def test_oversized_file_is_refused_before_reading(tmp_path):
    p = tmp_path / "big.yaml"
    with open(p, "wb") as fh:
        fh.seek(MAX_BYTES + 10)
        fh.write(b"\n")
    err = _error(p)
    assert "larger than" in str(err)


@pytest.mark.parametrize("ext", ["yaml", "json"])
def test_duplicate_keys_are_refused(tmp_path, ext):
    if ext == "yaml":
        text = yaml.safe_dump(_dict(), sort_keys=False) + "name: other\n"
    else:
        text = json.dumps(_dict())[:-1] + ', "name": "other"}'
    err = _error(_write(tmp_path, text, f"dup.{ext}"))
    assert "'name' appears twice" in str(err)


def test_json_nan_and_syntax(tmp_path):
    d = _dict()
    text = json.dumps(d).replace('"a": -425.0', '"a": NaN', 1)
    assert "NaN" in text
    assert "NaN is not a JSON number" in str(_error(_write(tmp_path, text, "nan.json")))
    err = _error(_write(tmp_path, '{"format": "kincal-robot/1",\n "name": }', "syntax.json"))
    assert "not valid JSON" in str(err) and err.row == 2


def test_yaml_syntax_error_names_the_line(tmp_path):
    err = _error(_write(tmp_path, "format: kincal-robot/1\nname: [a\nconvention: dh\n"))
    assert "not valid YAML" in str(err) and err.row is not None


def test_not_utf8_and_directory(tmp_path):
    p = tmp_path / "latin1.yaml"
    p.write_bytes("description: Stäubli\n".encode("latin-1"))
    assert "UTF-8" in str(_error(p))
    d = tmp_path / "dir.yaml"
    d.mkdir()
    assert "directory" in str(_error(d))


def test_every_example_in_the_format_document_is_valid():
    """docs/robot-format.md: every complete YAML example loads, and its controller snippets parse."""
    import re

    from kincal.robots import controller_from_dict

    doc = (DOCS / "robot-format.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```yaml\n(.*?)```", doc, flags=re.S)
    full = [yaml.safe_load(b) for b in blocks if b.startswith("format:")]
    snippets = [yaml.safe_load(b)["controller"] for b in blocks if b.startswith("controller:")]
    assert len(full) == 5 and len(snippets) == 2
    robots = [robot_from_dict(d, "doc") for d in full]
    q = np.random.default_rng(0).uniform(-2, 2, (20, 6))
    for r in robots[1:]:  # the five examples are the same arm
        d = np.abs(r.model.fk(q)[:, :3, 3] - robots[0].model.fk(q)[:, :3, 3]).max()
        assert d < 1e-9, (r.name, d)
    maps = [controller_from_dict(c, ("R",) * 6, [f"J{i}" for i in range(1, 7)]) for c in snippets]
    np.testing.assert_array_equal(maps[0].C, load_robot("fanuc-r2000ic-165f").controller.C)
    assert maps[1].sign[3] == -1 and maps[1].offset[1] == pytest.approx(np.pi / 2)


def test_mutated_files_fail_only_with_input_errors():
    """Seeded random damage to valid files (every convention, with and without a controller map):
    each either loads or raises KincalInputError naming a key; never another exception or warning."""
    import random
    import warnings

    files = [robot_to_dict(load_robot(n).with_model(convert(load_robot(n).model, c)))
             for n in ("ur5e", "fanuc-r2000ic-165f") for c in ("dh", "craig-mdh", "hayati-mdh", "zrm", "poe")]
    values = [None, [], {}, [1], "x", True, float("nan"), 1e308, -1, 0, [1, 2, 3], ["a"] * 6, [[0] * 6] * 6, {"J9": 1}]

    def paths(d, pre=()):
        yield pre
        items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
        for k, v in items:
            yield from paths(v, pre + (k,))

    rng = random.Random(20261214)
    failures = 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(600):
            d = copy.deepcopy(rng.choice(files))
            path = rng.choice(list(paths(d))[1:])
            parent = d
            for k in path[:-1]:
                parent = parent[k]
            if isinstance(parent, dict) and rng.random() < 0.25:
                del parent[path[-1]]
            else:
                parent[path[-1]] = copy.deepcopy(rng.choice(values))
            try:
                robot_from_dict(d, "fuzz.yaml")
            except KincalInputError as exc:
                failures += 1
                assert exc.file == "fuzz.yaml" and (exc.key or exc.row) and "\n" not in str(exc)
    assert failures > 400  # most damage is caught


def test_yaml_errors_name_the_line_of_the_key(tmp_path):
    d = _dict("fanuc-r2000ic-165f")
    d["joints"][2]["u"] = [0, 2, 0]
    text = yaml.safe_dump(d, sort_keys=False)
    lines = text.splitlines()
    err = _error(_write(tmp_path, text))
    assert err.key == "joints[3].u" and err.row is not None
    # the reported line is the 'u:' of the third joint
    joint3 = [i for i, ln in enumerate(lines, 1) if ln == "- name: J3"][0]
    assert lines[err.row - 1].strip() == "u:" and err.row > joint3
    assert f"line {err.row}, key joints[3].u" in str(err)
    # a missing key points at its enclosing entry
    d = _dict("fanuc-r2000ic-165f")
    del d["joints"][4]["b"]
    text = yaml.safe_dump(d, sort_keys=False)
    err = _error(_write(tmp_path, text))
    assert err.key == "joints[5].b" and text.splitlines()[err.row - 1] == "- name: J5"
    # JSON: the key, no line
    assert _error(_write(tmp_path, d, "arm.json")).row is None
