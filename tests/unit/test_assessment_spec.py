"""assessment.spec: the [[assessments]] of a campaign; valid documents of each kind round-trip,
and every rule's error names the exact field ``assessments[<i>].<key>``."""

from __future__ import annotations

import math
import tomllib
from typing import Any

import pytest

from hils.realtime.assessment_spec import ENERGY_FIGURES, Assessment, parse_assessments
from hils.realtime.campaign_errors import CampaignError

STEPS = ("dig", "hold", "feedback loss")

DOC = """
[[assessments]]
id = "REQ-LT-01"
title = "peak load torque"
kind = "statistic"
step = "dig"
signal = "shaft_torque_Nm"
statistic = "max_abs"
max = 700.0

[[assessments]]
id = "REQ-SP-02"
kind = "statistic"
step = "hold"
severity = "warning"
window_s = [0.2, 1.0]
signal = "motor_speed_rad_per_s"
statistic = "time_above"
level = 5.0
abs = true
max = 0.1

[[assessments]]
id = "REQ-ST-03"
kind = "statistic"
signal = "motor_speed_rad_per_s"
statistic = "settling_time"
tolerance = 0.05
min = 0.0
max = 2

[[assessments]]
id = "REQ-LIM-04"
kind = "statistic"
signal = "shaft_torque_Nm"
statistic = "max_abs"
limit = "shaft_torque.trip"

[[assessments]]
id = "REQ-REF-05"
kind = "reference"
step = "dig"
signal = "shaft_torque_Nm"
max = 5.0

[[assessments]]
id = "REQ-REF-06"
kind = "reference"
signal = "motor_speed_rad_per_s"
reference = "20261218-101500-demo"
metric = "max_pct"
max = 10.0

[[assessments]]
id = "REQ-EV-07"
kind = "event"
step = "feedback loss"
expect = "trip"
cause = "feedback_timeout"
within_s = 0.1

[[assessments]]
id = "REQ-EV-08"
kind = "event"
step = "dig"
expect = "no_trip"
window_s = [0.0, 10.0]

[[assessments]]
id = "REQ-EN-09"
kind = "energy"
figure = "swing_energy_recovered_fraction"
min = 0.2

[[assessments]]
id = "REQ-EN-10"
kind = "energy"
step = "dig"
figure = "shaft_torque_peak_Nm"
limit = "shaft_torque.warn"
"""


def _parse(items: Any, steps: tuple[str, ...] = STEPS) -> tuple[list[Assessment], list[str]]:
    out, errors = parse_assessments(items, steps)
    assert all(isinstance(e, CampaignError) for e in errors)
    return out, [e.field for e in errors]


def test_a_document_of_every_kind_parses_and_round_trips():
    items = tomllib.loads(DOC)["assessments"]
    out, errors = parse_assessments(items, STEPS)
    assert errors == []
    assert [a.kind for a in out] == ["statistic"] * 4 + ["reference"] * 2 + ["event"] * 2 + [
        "energy"
    ] * 2
    # to_dict gives the tables back (2 == 2.0), plus the defaults parse filled in
    filled = {"REQ-REF-05": {"reference": "simulation", "metric": "rms_pct"}}
    assert [a.to_dict() for a in out] == [{**item, **filled.get(item["id"], {})} for item in items]
    again, errors = parse_assessments([a.to_dict() for a in out], STEPS)
    assert errors == []
    assert again == out


def test_parsed_fields_and_defaults():
    out, _ = parse_assessments(tomllib.loads(DOC)["assessments"], STEPS)
    by_id = {a.id: a for a in out}
    a = by_id["REQ-LT-01"]
    assert (a.title, a.step, a.severity, a.maximum, a.minimum) == (
        "peak load torque",
        "dig",
        "error",
        700.0,
        None,
    )
    b = by_id["REQ-SP-02"]
    assert (b.use_abs, b.level, b.window_s, b.severity) == (True, 5.0, (0.2, 1.0), "warning")
    assert by_id["REQ-ST-03"].tolerance == 0.05 and by_id["REQ-ST-03"].maximum == 2.0
    assert by_id["REQ-LIM-04"].limit == "shaft_torque.trip"
    ref = by_id["REQ-REF-05"]
    assert (ref.reference, ref.metric) == ("simulation", "rms_pct")  # the defaults
    assert by_id["REQ-REF-06"].reference == "20261218-101500-demo"
    ev = by_id["REQ-EV-07"]
    assert (ev.expect, ev.cause, ev.within_s) == ("trip", "feedback_timeout", 0.1)
    assert by_id["REQ-EV-08"].step == "dig" and by_id["REQ-EV-08"].within_s is None
    assert by_id["REQ-EN-09"].figure in ENERGY_FIGURES
    # to_dict: the TOML keys, only the set ones
    assert a.to_dict() == {
        "id": "REQ-LT-01",
        "title": "peak load torque",
        "kind": "statistic",
        "step": "dig",
        "signal": "shaft_torque_Nm",
        "statistic": "max_abs",
        "max": 700.0,
    }
    assert b.to_dict()["abs"] is True and "use_abs" not in b.to_dict()
    assert "tolerance" not in b.to_dict()


def test_no_assessments():
    assert parse_assessments(None, STEPS) == ([], [])
    assert parse_assessments([], STEPS) == ([], [])


STAT = {
    "id": "A-1",
    "kind": "statistic",
    "signal": "shaft_torque_Nm",
    "statistic": "max_abs",
    "max": 700.0,
}
REF = {"id": "A-1", "kind": "reference", "signal": "shaft_torque_Nm", "max": 5.0}
EVENT = {"id": "A-1", "kind": "event", "expect": "trip", "within_s": 0.1}
ENERGY = {"id": "A-1", "kind": "energy", "figure": "swing_energy_in_J", "max": 1e5}
TIME_ABOVE = {**STAT, "statistic": "time_above", "level": 100.0}


def _without(d: dict[str, Any], *keys: str) -> dict[str, Any]:
    return {k: v for k, v in d.items() if k not in keys}


@pytest.mark.parametrize(
    ("item", "field"),
    [
        # id
        (_without(STAT, "id"), "id"),
        ({**STAT, "id": "-bad"}, "id"),
        ({**STAT, "id": "has space"}, "id"),
        ({**STAT, "id": "x" * 65}, "id"),
        ({**STAT, "id": 7}, "id"),
        # common keys
        ({**STAT, "colour": "red"}, "colour"),
        (_without(STAT, "kind"), "kind"),
        ({**STAT, "kind": "speed"}, "kind"),
        ({**STAT, "severity": "fatal"}, "severity"),
        ({**STAT, "title": 3}, "title"),
        ({**STAT, "step": "nope"}, "step"),
        ({**STAT, "step": ""}, "step"),
        ({**STAT, "window_s": [1.0]}, "window_s"),
        ({**STAT, "window_s": [2.0, 1.0]}, "window_s"),
        ({**STAT, "window_s": [1.0, 1.0]}, "window_s"),
        ({**STAT, "window_s": [-1.0, 1.0]}, "window_s"),
        ({**STAT, "window_s": [0.0, math.inf]}, "window_s"),
        ({**STAT, "window_s": ["a", 1.0]}, "window_s"),
        ({**STAT, "window_s": 1.0}, "window_s"),
        # statistic
        (_without(STAT, "signal"), "signal"),
        (_without(STAT, "statistic"), "statistic"),
        ({**STAT, "statistic": "median"}, "statistic"),
        (_without(TIME_ABOVE, "level"), "level"),
        ({**TIME_ABOVE, "level": math.nan}, "level"),
        ({**TIME_ABOVE, "abs": "yes"}, "abs"),
        ({**STAT, "level": 1.0}, "level"),  # time_above only
        ({**STAT, "abs": True}, "abs"),  # time_above only
        ({**STAT, "tolerance": 0.05}, "tolerance"),  # settling_time only
        ({**STAT, "statistic": "settling_time", "tolerance": 0.0}, "tolerance"),
        ({**STAT, "statistic": "settling_time", "tolerance": 1.0}, "tolerance"),
        # bounds
        (_without(STAT, "max"), "max"),
        ({**STAT, "max": math.inf}, "max"),
        ({**STAT, "max": "700"}, "max"),
        ({**STAT, "max": True}, "max"),
        ({**STAT, "min": 800.0}, "min"),  # min > max
        ({**STAT, "limit": "shaft_torque.trip"}, "limit"),  # limit excludes min/max
        ({**_without(STAT, "max"), "limit": "shaft_torque"}, "limit"),
        ({**_without(STAT, "max"), "limit": "shaft_torque.stop"}, "limit"),
        ({**_without(STAT, "max"), "limit": 700.0}, "limit"),
        # reference
        (_without(REF, "signal"), "signal"),
        (_without(REF, "max"), "max"),
        ({**REF, "metric": "mean_pct"}, "metric"),
        ({**REF, "reference": "no such run!"}, "reference"),
        ({**_without(REF, "max"), "limit": "shaft_torque.trip"}, "limit"),  # not for reference
        ({**REF, "statistic": "max"}, "statistic"),  # does not apply
        # event
        (_without(EVENT, "expect"), "expect"),
        ({**EVENT, "expect": "maybe"}, "expect"),
        (_without(EVENT, "within_s"), "within_s"),  # required for trip
        ({**EVENT, "within_s": 0.0}, "within_s"),
        ({**EVENT, "within_s": -1.0}, "within_s"),
        ({**_without(EVENT, "within_s"), "expect": "no_trip", "within_s": 1.0}, "within_s"),
        ({**EVENT, "cause": 4}, "cause"),
        ({**EVENT, "signal": "shaft_torque_Nm"}, "signal"),  # does not apply
        ({**EVENT, "max": 1.0}, "max"),  # does not apply
        # energy
        (_without(ENERGY, "figure"), "figure"),
        ({**ENERGY, "figure": "swing_energy_J"}, "figure"),
        (_without(ENERGY, "max"), "max"),
        ({**ENERGY, "signal": "x"}, "signal"),  # does not apply
        ({**ENERGY, "metric": "rms_pct"}, "metric"),  # does not apply
    ],
)
def test_each_rule_names_its_field(item, field):
    out, fields = _parse([item])
    assert fields == [f"assessments[0].{field}"]
    assert out == []


def test_messages_list_the_allowed_values():
    def reason(item: dict[str, Any]) -> str:
        _, errors = parse_assessments([item], STEPS)
        assert len(errors) == 1
        return errors[0].reason

    assert "statistic, reference, event, energy" in reason({**STAT, "kind": "speed"})
    assert "max_abs" in reason({**STAT, "statistic": "median"})
    assert "rms_pct, max_pct" in reason({**REF, "metric": "x"})
    assert "trip, no_trip" in reason({**EVENT, "expect": "x"})
    assert "swing_energy_recovered_fraction" in reason({**ENERGY, "figure": "x"})
    assert "known:" in reason({**STAT, "colour": "red"})
    assert "does not apply to kind event" in reason({**EVENT, "signal": "x"})
    assert "'dig'" in reason({**STAT, "step": "nope"})
    assert "no [[steps]]" in parse_assessments([{**STAT, "step": "dig"}], ())[1][0].reason


def test_not_a_list_or_not_a_table():
    assert _parse({"id": "x"}) == ([], ["assessments"])
    assert _parse([STAT, "text"]) == ([Assessment(**_assessment(STAT))], ["assessments[1]"])


def _assessment(item: dict[str, Any]) -> dict[str, Any]:
    return {
        "id": item["id"],
        "kind": item["kind"],
        "signal": item["signal"],
        "statistic": item["statistic"],
        "maximum": item["max"],
    }


def test_duplicate_ids_name_the_later_one():
    out, fields = _parse([STAT, {**REF, "id": "B"}, {**EVENT, "id": "A-1"}])
    assert fields == ["assessments[2].id"]
    assert [a.id for a in out] == ["A-1", "B"]
    _, errors = parse_assessments([STAT, STAT], STEPS)
    assert "assessments[0]" in errors[0].reason


def test_every_error_at_once_with_its_index():
    items = [
        STAT,
        {**STAT, "id": "B", "statistic": "median", "colour": 1},
        {**EVENT, "id": "C", "within_s": -2.0},
        {**ENERGY, "id": "D"},
    ]
    out, fields = _parse(items)
    assert sorted(fields) == [
        "assessments[1].colour",
        "assessments[1].statistic",
        "assessments[2].within_s",
    ]
    assert [a.id for a in out] == ["A-1", "D"]  # the tables with an error are left out
