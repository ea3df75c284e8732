"""ISO 9283 test conditions (load, speed, temperature, warm-up): parsed and checked, read from a plan's
columns, combined with the options, and printed on the certificate (read back with pypdf)."""

from __future__ import annotations

import json

import pytest

from kincal.errors import KincalInputError
from kincal.io.table import read_table
from kincal.iso9283.conditions import (
    TestConditions,
    checked_condition,
    combine_conditions,
    conditions_from_options,
    conditions_from_table,
    describe_conditions,
    parse_speed,
)

pypdf = pytest.importorskip("pypdf")


@pytest.mark.parametrize("text, value", [("100%", (100.0, "%")), (" 50 % ", (50.0, "%")), ("250mm/s", (250.0, "mm/s")),
                                         ("1.5e3 mm/s", (1500.0, "mm/s"))])
def test_speed_is_a_percentage_or_mm_per_s(text, value):
    assert parse_speed(text) == value


@pytest.mark.parametrize("text", ["fast", "100", "150%", "0%", "-5mm/s", "30000mm/s", "50 m/s", "nan%"])
def test_a_bad_speed_is_refused(text):
    with pytest.raises(ValueError):
        parse_speed(text)


@pytest.mark.parametrize("name, value", [("load_kg", -1.0), ("temperature_c", 120.0), ("warm_up_min", -3.0),
                                         ("load_kg", float("nan")), ("temperature_c", float("inf"))])
def test_a_condition_out_of_range_is_refused(name, value):
    with pytest.raises(ValueError, match=name):
        checked_condition(name, value)


def test_the_plan_states_its_conditions_in_constant_columns(tmp_path):
    f = tmp_path / "plan.csv"
    f.write_text("step,pose_id,load_kg,speed,q1\n1,P1,5,50%,0\n2,P2,5,50%,1\n")
    c = conditions_from_table(read_table(f))
    assert (c.load_kg, c.speed, c.temperature_c) == (5.0, (50.0, "%"), None)
    assert dict(c.stated_in) == {"load_kg": str(f), "speed": str(f)}
    d = c.to_dict(rated_load_kg=10)
    assert d["load_pct_of_rated"] == pytest.approx(50.0) and d["speed"] == {"value": 50.0, "unit": "%"}
    assert json.loads(json.dumps(d)) == d
    line = describe_conditions(d)
    assert "load 5 kg (50 % of the rated 10 kg)" in line and "speed 50 % of rated" in line
    assert "not stated: temperature, warm-up" in line
    f.write_text("step,pose_id,load_kg,q1\n1,P1,5,0\n2,P2,7,1\n")
    with pytest.raises(KincalInputError, match="differs") as exc:
        conditions_from_table(read_table(f))
    assert "line 3" in str(exc.value) and "load_kg" in str(exc.value)


def test_options_and_plan_agree_or_the_run_is_refused():
    planned = TestConditions(load_kg=5.0, stated_in=(("load_kg", "plan.csv"),))
    both = combine_conditions(conditions_from_options(load_kg=5.0, temperature_c=21.0), planned, "plan.csv")
    assert both.load_kg == 5.0 and both.temperature_c == 21.0
    assert dict(both.stated_in) == {"load_kg": "command line", "temperature_c": "command line"}
    with pytest.raises(KincalInputError, match="disagrees") as exc:
        combine_conditions(conditions_from_options(load_kg=6.0), planned, "plan.csv")
    assert "plan.csv" in str(exc.value) and "load_kg" in str(exc.value)
    assert "not stated" in describe_conditions(TestConditions().to_dict())


def test_the_path_certificate_prints_the_conditions(tmp_path):
    from kincal.report.certificate import write_path_certificate
    from tests.iso9283.test_certificate import _path_result

    res = _path_result()
    res["test_conditions"] = conditions_from_options(load_kg=2.5, speed="250mm/s", temperature_c=20.5,
                                                     warm_up_min=30).to_dict(rated_load_kg=10.0)
    cert = tmp_path / "c.pdf"
    write_path_certificate(cert, res, "staubli-tx60", [("stream", "s.csv", None)], "2026-12-22 12:00 UTC")
    text = pypdf.PdfReader(str(cert)).pages[0].extract_text()
    for part in ("load 2.5 kg (25 % of the rated 10 kg)", "speed 250 mm/s", "temperature 20.5 °C", "warm-up 30 min"):
        assert part in text, part
    assert "position only" in text  # the hand-made stream has no orientations
