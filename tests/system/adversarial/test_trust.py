"""Fits kincal would not trust: re-calibrating from a CAL.json, exit 3, report folders.

Part of the adversarial catalogue (tests/system/adversarial/: see _common.py for the Case type)."""

from __future__ import annotations

import shutil

import pytest

from kincal.cli import main
from tests.system.adversarial._common import (
    _snapshot,
)

# --------------------------------------------------------------------------------------------




def test_calibrating_from_the_cal_json_of_the_readme_tour_is_conditioned_as_from_the_nominal(recal_ws, capsys,
                                                                                              monkeypatch):
    """``calibrate meas.csv --robot cal.json`` gave condition number 9 → 2.4e4, two parameters at
    σ 23 mm with correlation −0.99999998 and another redundant set; now the nominal's."""
    import json

    monkeypatch.chdir(recal_ws)
    assert main(["calibrate", "meas.csv", "--robot", "staubli-tx60", "--validate", "val.csv", "-o", "cal.json"]) == 0
    capsys.readouterr()
    assert main(["calibrate", "meas.csv", "--robot", "cal.json", "--validate", "val.csv", "-o", "cal2.json"]) == 0
    _, err = capsys.readouterr()
    assert "correlate above" not in err
    a, b = (json.loads((recal_ws / f).read_text(encoding="utf-8")) for f in ("cal.json", "cal2.json"))
    assert b["analysis"]["redundant"] == a["analysis"]["redundant"]
    assert b["analysis"]["condition"] < 1.5 * a["analysis"]["condition"] < 15
    v1, v2 = a["validation"]["after"]["pos_mean"], b["validation"]["after"]["pos_mean"]
    assert abs(v2 - v1) < 0.02 * v1


def _untrusted_run(argv, ws, capsys) -> tuple[list[str], str]:
    before = _snapshot(ws)
    assert main(list(argv)) == 3
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("kincal: error:")]
    assert len(errors) == 1 and lines[-1] == errors[0], err
    assert all(ln.startswith(("warning:", "note:")) for ln in lines[:-1]), err
    assert _snapshot(ws) == before  # nothing written: no CAL.json, report or residuals
    return [ln for ln in lines if ln.startswith("warning:")], errors[0]


@pytest.mark.parametrize(("meas", "code"), [("metres.csv", "length-unit"), ("ur5e.csv", "wrong-robot")],
                         ids=["metres", "another-robot"])
def test_a_fit_kincal_does_not_trust_exits_3_and_writes_nothing_unless_accepted(recal_ws, capsys, monkeypatch,
                                                                                 meas, code, quick_figures):
    import json

    monkeypatch.chdir(recal_ws)
    argv = ["calibrate", meas, "--robot", "staubli-tx60", "-o", "bad.json", "--report", "rep", "--residuals",
            "res.csv"]
    warned, line = _untrusted_run(argv, recal_ws, capsys)
    assert f"[{code}]" in " ".join(warned)
    assert f"kincal does not trust this fit ({code}" in line or f", {code}" in line
    assert "bad.json not written" in line and "--accept-bad-fit" in line
    # --accept-bad-fit: today's behaviour, the warnings on stderr and in CAL.json, exit 0
    assert main(argv + ["--accept-bad-fit"]) == 0
    _, err = capsys.readouterr()
    assert [ln for ln in err.splitlines() if ln.startswith("warning:")] == warned
    assert code in [w["code"] for w in json.loads((recal_ws / "bad.json").read_text(encoding="utf-8"))["warnings"]]
    for name in ("bad.json", "res.csv"):
        (recal_ws / name).unlink()
    shutil.rmtree(recal_ws / "rep")


def test_a_mediocre_arm_is_warned_not_refused(recal_ws, capsys, monkeypatch):
    """σ0 ≈ 4 from errors the rigid model lacks is a warning (exit 0), not a wrong input."""
    monkeypatch.chdir(recal_ws)
    assert main(["calibrate", "soft.csv", "--robot", "staubli-tx60", "-o", "soft.json"]) == 0
    _, err = capsys.readouterr()
    assert "warning: [sigma0]" in err and "kincal: error:" not in err
    (recal_ws / "soft.json").unlink()


def _tree_argv(ws, right, out):
    left, arms = ws / "left.csv", ("hand_left_link", "hand_right_link")
    return ["calibrate", left, ws / right, "--robot", ws / "tree.urdf", "--frame-of", f"{left}={arms[0]}",
            "--frame-of", f"{ws / right}={arms[1]}", "-o", ws / out, "--max-iter", "15"]


@pytest.mark.parametrize("right", ["right-m.csv", "right-swap.csv"], ids=["metres", "swapped-joints"])
def test_a_tree_fit_that_misses_a_file_by_hundreds_of_sigma_exits_3_unless_accepted(tree_ws, capsys, right):
    """Reported: a tree fit missing every file by hundreds of σ wrote its outputs with exit 0 and warnings."""
    import json

    argv = [str(a) for a in _tree_argv(tree_ws, right, "bad.json")]
    warned, line = _untrusted_run(argv, tree_ws, capsys)
    misfits = [w for w in warned if w.startswith("warning: [block-misfit]")]
    assert any(str(tree_ws / right) in w for w in misfits), warned  # the wrong file is named
    assert "kincal does not trust this fit (block-misfit" in line and "bad.json not written" in line
    assert "--accept-bad-fit" in line
    assert main(argv + ["--accept-bad-fit"]) == 0
    _, err = capsys.readouterr()
    assert [ln for ln in err.splitlines() if ln.startswith("warning:")] == warned
    tree = json.loads((tree_ws / "bad.json").read_text(encoding="utf-8"))  # read back by json
    assert tree["kind"] == "kincal-tree" and tree["fit"]["sigma0"] > 30
    frame = json.loads((tree_ws / "bad.hand_right_link.json").read_text(encoding="utf-8"))
    assert "block-misfit" in [w["code"] for w in frame["warnings"]]
    for f in tree_ws.glob("bad*.json"):
        f.unlink()


@pytest.mark.parametrize(("right", "sigma0"), [("right.csv", False), ("right-noisy.csv", True)],
                         ids=["good", "sigma-too-optimistic"])
def test_a_good_or_merely_noisy_tree_fit_is_written(tree_ws, capsys, right, sigma0):
    """A good tree fit writes without warnings; a file whose σ is ten times too optimistic (σ0 ≈ 7) is
    warned about, not refused."""
    assert main([str(a) for a in _tree_argv(tree_ws, right, "ok.json")]) == 0
    _, err = capsys.readouterr()
    assert "block-misfit" not in err and "kincal: error:" not in err
    assert ("warning: [sigma0]" in err) == sigma0, err
    assert (tree_ws / "ok.json").is_file()
    for f in tree_ws.glob("ok*.json"):
        f.unlink()


def test_the_instrument_fit_has_the_trees_rule(recal_ws, capsys, monkeypatch):
    """Two tracker files in one stacked fit (the instrument path), one of them in metres: the same
    ``block-misfit`` as a tree's file, exit 3 and nothing written; the same two files in mm are fitted."""
    monkeypatch.chdir(recal_ws)
    argv = ["calibrate", "meas.csv", "metres.csv", "--robot", "staubli-tx60", "-o", "stack.json"]
    warned, line = _untrusted_run(argv, recal_ws, capsys)
    assert any(w.startswith("warning: [block-misfit]") and "(metres.csv)" in w for w in warned), warned
    assert "kincal does not trust this fit (block-misfit" in line
    assert main(["calibrate", "meas.csv", "val.csv", "--robot", "staubli-tx60", "-o", "stack.json"]) == 0
    _, err = capsys.readouterr()
    assert "warning:" not in err
    (recal_ws / "stack.json").unlink()


def test_rerun_keeps_a_users_file_in_the_report_folder(ws, capsys, quick_figures):
    """Issue 21: replacing a kincal-made report folder deleted a file the user had put there."""
    argv = ["calibrate", "meas.csv", "--robot", "staubli-tx60", "-o", "c-user.json", "--report", "rep-user"]
    assert main(argv) == 0
    (ws / "rep-user" / "notes.txt").write_text("measured on the second shift\n")
    assert main(argv) == 0
    assert (ws / "rep-user" / "notes.txt").read_text() == "measured on the second shift\n"
    assert (ws / "rep-user" / "index.html").is_file()
    assert not [p for p in ws.iterdir() if p.name.startswith(".rep-user")]
