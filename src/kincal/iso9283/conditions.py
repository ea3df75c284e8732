"""The conditions of an ISO 9283 test (clause 6 as read here): load, speed, temperature, warm-up.

kincal does not measure them: the operator states them, on the command line of ``kincal iso9283
evaluate`` / ``evaluate-path`` or in the plan (``kincal iso9283 plan`` writes them as constant
columns ``load_kg``, ``speed``, ``temperature_c``, ``warm_up_min`` of PLAN.csv, and a run file built
from the plan keeps them). RESULT.json and the certificate print them beside the numbers.

* load: the payload carried, kg, and — where the robot file states its rated payload
  (``metadata.payload_kg``) — as % of rated (the standard tests at the rated load);
* speed: % of the rated speed (``100%``) or the path speed in mm/s (``250mm/s``);
* temperature: the ambient temperature, °C;
* warm-up: minutes of warm-up cycles before the test.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields

from ..errors import KincalInputError

__all__ = ["CONDITION_COLUMNS", "TestConditions", "checked_condition", "combine_conditions", "conditions_from_options",
           "conditions_from_table", "describe_conditions", "parse_speed"]

#: PLAN.csv's columns of the conditions, and the option that states each on the command line.
CONDITION_COLUMNS = {"load_kg": "--load-kg", "speed": "--speed", "temperature_c": "--temperature-c",
                     "warm_up_min": "--warm-up-min"}
# Plausible ranges: beyond them the value is in another unit or a typing error.
_RANGES = {"load_kg": (0.0, 10_000.0, "kg"), "temperature_c": (-40.0, 80.0, "°C"),
           "warm_up_min": (0.0, 100_000.0, "min")}
_SPEED = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(%|mm/s)\s*", re.ASCII)
_MAX_SPEED_MM_S = 20_000.0


def parse_speed(text: str) -> tuple[float, str]:
    """``"100%"`` → (100.0, "%"), ``"250 mm/s"`` → (250.0, "mm/s"). ValueError for anything else, or
    a speed ≤ 0, above 100 % or above 20 m/s."""
    m = _SPEED.fullmatch(str(text))
    if m is None:
        raise ValueError(f"speed {text!r} is not a percentage of the rated speed (e.g. 100%) or a path speed in "
                         "mm/s (e.g. 250mm/s)")
    value, unit = float(m.group(1)), m.group(2)
    top = 100.0 if unit == "%" else _MAX_SPEED_MM_S
    if not (0.0 < value <= top):
        raise ValueError(f"speed {text!r} is outside (0, {top:g}] {unit}")
    return value, unit


def checked_condition(name: str, value):
    """``value`` of the condition ``name`` (a :data:`CONDITION_COLUMNS` key) checked: a number in its
    plausible range (a speed parsed by :func:`parse_speed`). ValueError naming the problem."""
    if name == "speed":
        return parse_speed(value)
    lo, hi, unit = _RANGES[name]
    v = float(value)
    if not math.isfinite(v) or not lo <= v <= hi:
        raise ValueError(f"{name} {value!r} is outside [{lo:g}, {hi:g}] {unit}")
    return v


@dataclass(frozen=True)
class TestConditions:
    """Stated test conditions (None: not stated).

    Attributes
    ----------
    load_kg : float or None
        Payload carried during the test, kg.
    speed : (float, str) or None
        (value, "%") of the rated speed or (value, "mm/s").
    temperature_c : float or None
        Ambient temperature, °C.
    warm_up_min : float or None
        Warm-up before the test, minutes.
    stated_in : tuple of (str, str)
        (condition, where it was stated: "command line" or a file) for each stated one.
    """

    __test__ = False  # not a pytest class, despite its name

    load_kg: float | None = None
    speed: tuple | None = None
    temperature_c: float | None = None
    warm_up_min: float | None = None
    stated_in: tuple = ()

    @property
    def stated(self) -> bool:
        """Whether any condition is stated."""
        return any(getattr(self, k) is not None for k in CONDITION_COLUMNS)

    def columns(self) -> list[tuple[str, str]]:
        """The stated conditions as (PLAN.csv column, its text) — the text of one row."""
        out = []
        for k in CONDITION_COLUMNS:
            v = getattr(self, k)
            if v is not None:
                out.append((k, f"{v[0]:g}{v[1]}" if k == "speed" else f"{v:g}"))
        return out

    def to_dict(self, rated_load_kg: float | None = None) -> dict:
        """RESULT.json's ``test_conditions``: every condition (null when not stated), the load as % of
        ``rated_load_kg`` where that is known, and where each was stated."""
        rated_load_kg = None if rated_load_kg is None else float(rated_load_kg)
        pct = 100.0 * self.load_kg / rated_load_kg if self.load_kg is not None and rated_load_kg else None
        return {"load_kg": self.load_kg, "rated_load_kg": rated_load_kg, "load_pct_of_rated": pct,
                "speed": None if self.speed is None else {"value": self.speed[0], "unit": self.speed[1]},
                "temperature_c": self.temperature_c, "warm_up_min": self.warm_up_min,
                "stated_in": dict(self.stated_in)}


def describe_conditions(d: dict) -> str:
    """One line of RESULT.json's ``test_conditions`` mapping ``d``, as the certificate and report print it."""
    if not d or all(d.get(k) is None for k in CONDITION_COLUMNS):
        return ("not stated (ISO 9283 clause 6: load, speed, temperature and warm-up are the operator's to state, "
                "with --load-kg, --speed, --temperature-c, --warm-up-min)")
    parts = []
    if d.get("load_kg") is not None:
        parts.append(f"load {d['load_kg']:g} kg" + (f" ({d['load_pct_of_rated']:.0f} % of the rated "
                                                      f"{d['rated_load_kg']:g} kg)"
                                                      if d.get("load_pct_of_rated") is not None else ""))
    if d.get("speed") is not None:
        s = d["speed"]
        parts.append(f"speed {s['value']:g} % of rated" if s["unit"] == "%" else f"speed {s['value']:g} mm/s")
    if d.get("temperature_c") is not None:
        parts.append(f"temperature {d['temperature_c']:g} °C")
    if d.get("warm_up_min") is not None:
        parts.append(f"warm-up {d['warm_up_min']:g} min")
    missing = [k for k in CONDITION_COLUMNS if d.get(k) is None]
    return "; ".join(parts) + (f"; not stated: {', '.join(k.split('_')[0].replace('warm', 'warm-up') for k in missing)}"
                               if missing else "")


def conditions_from_options(**options) -> TestConditions:
    """The conditions given on the command line (``load_kg=…, speed=…, temperature_c=…,
    warm_up_min=…``; None: not given), checked. KincalInputError naming the option."""
    vals, where = {}, []
    for k, v in options.items():
        if v is None:
            continue
        try:
            vals[k] = checked_condition(k, v)
        except ValueError as exc:
            raise KincalInputError(f"{CONDITION_COLUMNS[k]}: {exc}",
                                   hint="state the test condition in the unit the option names") from None
        where.append((k, "command line"))
    return TestConditions(**vals, stated_in=tuple(where))


def conditions_from_table(table) -> TestConditions:
    """The conditions a plan (or a run built from it) states in its ``load_kg``, ``speed``,
    ``temperature_c``, ``warm_up_min`` columns (absent: not stated). Every row must hold the same
    value. KincalInputError naming file, line and column of an empty, bad or differing cell."""
    vals, where = {}, []
    for i, name in enumerate(table.header):
        key = name.strip().lower()
        if key not in CONDITION_COLUMNS or key in vals:
            continue
        first = None
        for line, cells in table.records:
            text = cells[i].strip()
            if first is None:
                if not text:
                    raise KincalInputError(f"the {key} cell is empty", file=table.file, row=line, column=name,
                                           hint=f"state the test condition in every row, or drop the column and "
                                                f"give {CONDITION_COLUMNS[key]}")
                try:
                    vals[key] = checked_condition(key, text)
                except ValueError as exc:
                    raise KincalInputError(str(exc), file=table.file, row=line, column=name,
                                           hint=f"write {key} in the unit its name says") from None
                first = text
            elif text != first:
                raise KincalInputError(f"{key} {text!r} differs from the {first!r} of the rows before: one test has "
                                       "one condition", file=table.file, row=line, column=name,
                                       hint="test each load or speed in a plan of its own")
        where.append((key, str(table.file)))
    return TestConditions(**vals, stated_in=tuple(where))


def combine_conditions(options: TestConditions, planned: TestConditions, plan_file) -> TestConditions:
    """The conditions of the command line and of the plan together; a condition stated in both must
    agree (KincalInputError naming the plan's column otherwise)."""
    vals, where = {}, dict(planned.stated_in)
    for f in fields(TestConditions):
        if f.name == "stated_in":
            continue
        a, b = getattr(options, f.name), getattr(planned, f.name)
        if a is not None and b is not None and a != b:
            show = (lambda v: f"{v[0]:g}{v[1]}") if f.name == "speed" else (lambda v: f"{v:g}")
            raise KincalInputError(f"{CONDITION_COLUMNS[f.name]} {show(a)} disagrees with the plan's {f.name} "
                                   f"{show(b)}", file=plan_file, column=f.name,
                                   hint=f"drop {CONDITION_COLUMNS[f.name]} (the plan states it) or correct the plan")
        vals[f.name] = a if a is not None else b
    where.update(dict(options.stated_in))
    return TestConditions(**vals, stated_in=tuple(where.items()))
