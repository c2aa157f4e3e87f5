"""Test sequences: the steps' parsing (errors at the field), the schedule they compile to (rows
checked against hand-counted values), the player's cursor (waits, timeouts, steps without
rows) and set_parameter's writes into the running plant."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hils.physics.model.machine import default_models_dir, load_machine
from hils.physics.signal_table import build_signal_table
from hils.realtime.campaign import CampaignError, load_campaign, parse_campaign
from hils.realtime.sequence_player import SequencePlayer
from hils.realtime.test_sequence import compile_schedule

DEMO_TEST = default_models_dir() / "campaigns" / "demo-test.toml"
DT = 0.001
PAYLOAD = "linkage.bucket.payload_mass_kg"


def doc(steps: list[dict[str, Any]], **extra: Any) -> dict[str, Any]:
    d: dict[str, Any] = {
        "campaign": {"name": "t", "mode": "simulation", "machine": "excavator-20t",
                     "cycle": "digging-90deg"},
        "solver": {"dt_s": DT},
        "steps": steps,
    }  # fmt: skip
    d.update(extra)
    return d


@pytest.fixture(scope="module")
def names() -> tuple[list[str], list[str]]:
    m = load_machine("excavator-20t", mode="hils-plant")
    return list(m.model.input_names), list(build_signal_table(m).names)


def schedule(steps: list[dict[str, Any]], names: Any, **extra: Any) -> Any:
    return compile_schedule(parse_campaign(doc(steps, **extra)), names[0], names[1])


def errors_of(d: dict[str, Any]) -> dict[str, str]:
    with pytest.raises(CampaignError) as exc:
        parse_campaign(d)
    return {e.field: e.reason for e in getattr(exc.value, "errors", [exc.value])}


# ------------------------------------------------------------------ parsing
def test_the_demo_test_campaign_round_trips() -> None:
    c = load_campaign(DEMO_TEST)
    assert [s.kind for s in c.steps] == ["cycle", "wait", "set_parameter", "speed_profile", "fault"]
    assert c.is_test and len(c.assessments) == 8
    assert parse_campaign(c.to_dict()) == c


def test_a_campaign_without_steps_is_not_a_test_and_keeps_its_document() -> None:
    c = load_campaign(default_models_dir() / "campaigns" / "demo-hils.toml")
    assert not c.is_test
    assert "steps" not in c.to_dict() and "assessments" not in c.to_dict()


@pytest.mark.parametrize(
    ("step", "field"),
    [
        ({"kind": "jump"}, "steps[0].kind"),
        ({"kind": "hold"}, "steps[0].duration_s"),
        ({"kind": "hold", "duration_s": 0.0}, "steps[0].duration_s"),
        ({"kind": "hold", "duration_s": 1.0, "level": 2}, "steps[0].level"),
        ({"kind": "speed_profile", "points": [[0.5, 0.0], [1.0, 1.0]]}, "steps[0].points[0][0]"),
        ({"kind": "speed_profile", "points": [[0, 0], [1, 1], [1, 2]]}, "steps[0].points[2][0]"),
        ({"kind": "wait", "level": 1.0, "timeout_s": 1.0}, "steps[0].signal"),
        ({"kind": "wait", "signal": "x", "level": 1, "timeout_s": 1, "op": "="}, "steps[0].op"),
        ({"kind": "wait", "signal": "x", "level": 1, "timeout_s": 1, "on_timeout": "x"},
         "steps[0].on_timeout"),
        ({"kind": "fault", "fault": "meteor", "duration_s": 1}, "steps[0].fault"),
        ({"kind": "fault", "fault": "feedback_loss", "duration_s": 1, "value": 3},
         "steps[0].value"),
        ({"kind": "set_parameter", "parameter": PAYLOAD, "value": 1.0}, "steps[0].parameter"),
        ({"kind": "cycle", "repetitions": 0}, "steps[0].repetitions"),
        ({"kind": "hold", "duration_s": 1, "name": ""}, "steps[0].name"),
    ],
)  # fmt: skip
def test_each_bad_step_field_is_named(step: dict[str, Any], field: str) -> None:
    assert field in errors_of(doc([step]))


def test_duplicate_step_names_and_unknown_sequence_keys_are_named() -> None:
    e = errors_of(doc([{"kind": "hold", "name": "a", "duration_s": 1}] * 2,
                      sequence={"settable": [PAYLOAD], "other": 1}))  # fmt: skip
    assert "steps[1].name" in e and "sequence.other" in e


def test_an_assessment_naming_an_unknown_step_is_named() -> None:
    d = doc([{"kind": "hold", "name": "a", "duration_s": 1}])
    d["assessments"] = [{"id": "R1", "kind": "statistic", "step": "b", "signal": "x",
                         "statistic": "max", "max": 1.0}]  # fmt: skip
    assert "assessments[0].step" in errors_of(d)


# ------------------------------------------------------------------ the schedule
def test_rows_of_each_kind_are_counted_and_filled_by_hand(names: Any) -> None:
    s = schedule(
        [
            {"kind": "hold", "name": "h", "duration_s": 0.25, "speed_rad_per_s": 3.0},
            {"kind": "speed_profile", "name": "p", "points": [[0, 0], [0.1, 10.0], [0.2, 10.0]]},
            {"kind": "fault", "name": "f", "fault": "feedback_loss", "duration_s": 0.05},
        ],
        names,
    )
    # row 0 initial; hold 250 rows; profile 200 rows; fault 50 rows holding the last row
    assert s.last_row == 250 + 200 + 50
    assert [(p.start_row, p.n_rows) for p in s.plans] == [(1, 250), (251, 200), (451, 50)]
    assert np.all(s.speed_targets[1:251] == 3.0) and s.speed_targets[0] == 0.0
    # profile row k (k = 1..200) at t = k ms: 100 rad/s^2 up to 0.1 s, then 10 rad/s
    assert s.speed_targets[251] == pytest.approx(0.1)
    assert s.speed_targets[251 + 49] == pytest.approx(5.0)
    assert s.speed_targets[251 + 149] == pytest.approx(10.0)
    assert np.all(s.speed_targets[451:501] == s.speed_targets[450])
    assert np.all(s.pilots[1:] == 0.0)


def test_a_cycle_step_plays_its_rows_repetitions_times(names: Any) -> None:
    s = schedule([{"kind": "cycle", "repetitions": 2}], names)
    one = schedule([{"kind": "cycle"}], names)
    assert one.last_row == 16000 and s.last_row == 32000  # 16 s at 1 ms, twice
    np.testing.assert_array_equal(s.pilots[16001:], one.pilots[1:])


def test_without_steps_the_schedule_is_the_cycle(names: Any) -> None:
    c = parse_campaign({k: v for k, v in doc([]).items() if k != "steps"})
    s = compile_schedule(c, names[0], names[1])
    assert [p.step.name for p in s.plans] == ["cycle"] and s.last_row == 16000


def test_a_wait_on_an_unknown_signal_is_named(names: Any) -> None:
    with pytest.raises(CampaignError) as exc:
        schedule([{"kind": "wait", "signal": "nope", "level": 1, "timeout_s": 1}], names)
    assert exc.value.field == "steps[0].signal"


def test_set_parameter_writes_the_payload_entries_and_refuses_what_cannot_change(
    names: Any,
) -> None:
    seq = {"settable": [PAYLOAD, "initial_pose.boom_stroke_m"]}
    s = schedule(
        [{"kind": "hold", "duration_s": 0.1},
         {"kind": "set_parameter", "parameter": PAYLOAD, "value": 1500.0}],
        names, sequence=seq,
    )  # fmt: skip
    writes = s.plans[1].writes
    assert writes and s.plans[1].n_rows == 0
    assert any(w.value == 1500.0 for w in writes)
    with pytest.raises(CampaignError) as exc:
        schedule(
            [{"kind": "hold", "duration_s": 0.1},
             {"kind": "set_parameter", "parameter": "initial_pose.boom_stroke_m", "value": 0.5}],
            names, sequence=seq,
        )  # fmt: skip
    assert exc.value.field == "steps[1].parameter"


# ------------------------------------------------------------------ the player
def _play(s: Any, signal: Any) -> SequencePlayer:
    p = SequencePlayer(s)
    sig = np.zeros(64)
    k = 0
    while not p.finished and k < 100_000:
        k += 1
        sig[:] = signal(k)
        p.after_step(sig, k * DT)
    return p


def test_a_wait_leaves_when_its_condition_held_long_enough(names: Any) -> None:
    i = names[1].index("motor_speed_rad_per_s")
    s = schedule(
        [{"kind": "hold", "name": "h", "duration_s": 0.1},
         {"kind": "wait", "name": "w", "signal": "motor_speed_rad_per_s", "op": "<",
          "abs": True, "level": 1.0, "hold_s": 0.02, "timeout_s": 5.0},
         {"kind": "hold", "name": "after", "duration_s": 0.1}],
        names,
    )  # fmt: skip

    def speed(k: int) -> np.ndarray:  # 5 rad/s until step 300, then -0.5 rad/s
        v = np.zeros(64)
        v[i] = 5.0 if k < 300 else -0.5
        return v

    p = _play(s, speed)
    assert p.outcomes == ["completed", "completed", "completed"]
    tr = []  # the wait began at 0.1 s; held 20 steps from step 300: left at step 319
    p2 = SequencePlayer(s)
    for k in range(1, 400):
        p2.after_step(speed(k), k * DT)
        tr += [(t.plan.step.name, t.entered, round(t.t_s, 6)) for t in p2.take()]
    assert ("w", False, 0.319) in tr and ("after", True, 0.319) in tr


def test_a_wait_that_times_out_fails_and_stops(names: Any) -> None:
    s = schedule(
        [{"kind": "wait", "name": "w", "signal": "motor_speed_rad_per_s", "op": ">",
          "level": 1.0, "timeout_s": 0.05},
         {"kind": "hold", "name": "never", "duration_s": 0.1}],
        names,
    )  # fmt: skip
    p = _play(s, lambda k: np.zeros(64))
    assert p.outcomes == ["timeout", "not reached"] and p.stop_requested
    s2 = schedule(
        [{"kind": "wait", "name": "w", "signal": "motor_speed_rad_per_s", "op": ">",
          "level": 1.0, "timeout_s": 0.05, "on_timeout": "continue"},
         {"kind": "hold", "name": "next", "duration_s": 0.1}],
        names,
    )  # fmt: skip
    p2 = _play(s2, lambda k: np.zeros(64))
    assert p2.outcomes == ["timeout", "completed"] and not p2.stop_requested


def test_steps_without_rows_are_entered_and_left_at_once(names: Any) -> None:
    s = schedule(
        [{"kind": "set_parameter", "name": "a", "parameter": PAYLOAD, "value": 100.0},
         {"kind": "hold", "name": "h", "duration_s": 0.01},
         {"kind": "set_parameter", "name": "b", "parameter": PAYLOAD, "value": 0.0}],
        names, sequence={"settable": [PAYLOAD]},
    )  # fmt: skip
    p = SequencePlayer(s)
    first = [(t.plan.step.name, t.entered) for t in p.take()]
    assert first == [("a", True), ("a", False), ("h", True)]
    for k in range(1, 11):
        p.after_step(np.zeros(64), k * DT)
    last = [(t.plan.step.name, t.entered) for t in p.take()]
    assert last == [("h", False), ("b", True), ("b", False)] and p.finished
    assert p.step_index == -1 and not math.isnan(p.speed_target())
