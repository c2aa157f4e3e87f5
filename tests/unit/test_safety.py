"""Safety supervisor: persistence step counts, first cause, ramps, non-finite inputs, estop,
transitions, watchdog, config validation (hils.realtime.safety, hils.realtime.safety_config)."""

from __future__ import annotations

import json
import math
import re
import timeit
import tracemalloc
from dataclasses import dataclass, replace

import pytest

from hils.realtime.safety import RunState, SafetyError, SafetySupervisor, Trip
from hils.realtime.safety_config import ConfigError, LimitSpec, SafetyConfig

DT_S = 0.001  # control period of the worker [s]
TIMEOUT_S = 0.020  # virtual-bench feedback timeout [s]
EXACT = 1e-9  # tolerance of values the supervisor computes by exact steps [N m or rad/s]


@dataclass(frozen=True)
class Ratings:
    torque_Nm: float = 800.0
    speed_rad_per_s: float = 230.0


@dataclass(frozen=True)
class Bounds:
    """models/benches/virtual-bench.toml [safety]."""

    stop_torque_off_time_s: float = 0.030
    stop_disable_time_s: float = 0.150


NOMINAL = {
    "speed_measured": 0.0,
    "torque_measured": 0.0,
    "torque_request": 0.0,
    "speed_request": 0.0,
    "feedback_age_s": 0.001,
    "solver_ok": True,
    "inverter_fault": False,
    "dyno_fault": False,
}


def config(limits=None, ratings=Ratings(), timeout_s=TIMEOUT_S, bounds=Bounds()) -> SafetyConfig:
    return SafetyConfig.from_dict(limits, ratings, timeout_s, bounds)


class Bench:
    """Drives a supervisor with nominal inputs plus overrides; counts steps from 1."""

    def __init__(self, cfg: SafetyConfig | None = None, state: RunState = RunState.RUNNING):
        self.sup = SafetySupervisor(cfg or config(), DT_S)
        self.k = 0
        self.step()
        if state in (RunState.ARMED, RunState.RUNNING):
            self.sup.arm(inverter_ready=True, dyno_ready=True)
        if state is RunState.RUNNING:
            self.sup.start()
        self.step()
        self.k = 0
        self.sup.drain_events()

    def step(self, **inputs):
        self.k += 1
        args = {**NOMINAL, **inputs}
        cmd = self.sup.update(self.k * DT_S, **args)
        return cmd.torque_Nm, cmd.speed_rad_per_s, cmd.enable

    @property
    def first(self) -> Trip:
        trip = self.sup.first_trip
        assert trip is not None
        return trip

    def steps_until_trip(self, max_steps: int, **inputs) -> int | None:
        for _ in range(max_steps):
            self.step(**inputs)
            if self.sup.first_trip is not None:
                return self.k
        return None


# ------------------------------------------------------------------ persistence


@pytest.mark.parametrize(
    ("limit", "inputs", "steps"),
    [
        ("motor_speed", {"speed_measured": 225.5, "speed_request": 0.0}, 20),
        ("shaft_torque", {"torque_measured": -720.5}, 20),
        ("torque_command", {"torque_request": 740.5}, 10),
        ("speed_error", {"speed_measured": -60.5}, 200),
    ],
)
def test_each_limit_trips_at_exactly_its_persistence_step(limit, inputs, steps):
    bench = Bench()
    assert bench.sup.persistence_steps[limit] == steps
    assert bench.steps_until_trip(steps - 1, **inputs) is None  # not one step before
    assert bench.sup.warnings == frozenset()  # the warning has the same persistence
    bench.step(**inputs)
    assert bench.sup.warnings == {limit}
    trip = bench.sup.first_trip
    assert trip is not None and bench.k == steps
    assert (trip.limit_name, trip.cause) == (limit, f"{limit} limit")
    assert trip.level == getattr(bench.sup.config, limit).trip
    assert trip.value == pytest.approx(abs(next(iter(inputs.values()))), abs=EXACT)
    assert trip.t_s == pytest.approx(steps * DT_S, abs=EXACT)
    assert bench.sup.state is RunState.FAULTED
    # the ramp ends at once where the commands were 0, else it goes on, enabled
    assert bench.sup.ramping is (limit == "torque_command") is bench.sup.commands.enable


def test_level_itself_is_not_exceeded_and_warn_level_never_trips():
    bench = Bench()
    assert bench.steps_until_trip(1000, torque_measured=720.0) is None  # at trip level: not above
    assert bench.sup.warnings == {"shaft_torque"}
    bench = Bench()
    assert bench.steps_until_trip(1000, speed_measured=220.0, speed_request=220.0) is None
    assert bench.sup.warnings == {"motor_speed"}
    assert bench.sup.state is RunState.RUNNING


@pytest.mark.parametrize(("persistence_s", "steps"), [(0.05, 50), (0.0025, 3), (0.0, 1)])
def test_persistence_float_tolerance_and_rounding_up(persistence_s, steps):
    cfg = config({"shaft_torque": {"persistence_s": persistence_s}})
    bench = Bench(cfg)
    assert bench.steps_until_trip(1000, torque_measured=730.0) == steps


def test_timer_restarts_when_the_condition_clears():
    bench = Bench()
    assert bench.steps_until_trip(19, torque_measured=730.0) is None
    bench.step(torque_measured=100.0)  # clears: both timers reset
    assert bench.sup.warnings == frozenset()
    start = bench.k
    assert bench.steps_until_trip(1000, torque_measured=730.0) == start + 20
    # between warn and trip: the trip timer restarts, the warning stays
    bench = Bench()
    bench.steps_until_trip(19, torque_measured=730.0)
    bench.step(torque_measured=670.0)
    assert bench.sup.warnings == {"shaft_torque"}
    assert bench.steps_until_trip(19, torque_measured=730.0) is None
    assert bench.steps_until_trip(1, torque_measured=730.0) == 40


def test_warning_events_precede_the_trip_and_clear():
    bench = Bench()
    for k in range(130):  # 400 -> 787 N m at 3 N m per step
        bench.step(torque_measured=400.0 + 3.0 * k)
    events = bench.sup.drain_events()
    kinds = [e.kind for e in events]
    assert kinds.index("warning") < kinds.index("trip")
    warning = events[kinds.index("warning")]
    # above 620 from k = 74 (622 N m, step 75): warned 20 steps later, at step 94
    assert warning.t_s == pytest.approx(94 * DT_S, abs=EXACT)
    assert "shaft_torque" in warning.text
    # above 720 from k = 107 (721 N m, step 108): tripped at step 127
    assert bench.first.t_s == pytest.approx(127 * DT_S, abs=EXACT)
    assert bench.sup.warning_mask == 0b10
    bench.step(torque_measured=0.0)
    assert bench.sup.warnings == frozenset() and bench.sup.warning_mask == 0
    assert bench.sup.drain_events()[-1].kind == "warning_cleared"


# ------------------------------------------------------------------ first cause


def test_same_update_trips_follow_the_precedence_order():
    bench = Bench()
    bench.step(feedback_age_s=0.5, inverter_fault=True, dyno_fault=True, solver_ok=False)
    trips = bench.sup.trips
    assert [t.limit_name for t in trips] == [
        "feedback_timeout",
        "inverter_fault",
        "dyno_fault",
        "solver_health",
    ]
    assert bench.first.cause == "feedback timeout"
    assert bench.first.value == 0.5 and bench.first.level == TIMEOUT_S


def test_limits_reaching_trip_together_follow_declared_order():
    bench = Bench()
    n = bench.steps_until_trip(100, speed_measured=-226.0, speed_request=0.0, torque_measured=730.0)
    assert n == 20
    assert [t.limit_name for t in bench.sup.trips] == ["motor_speed", "shaft_torque"]


def test_the_first_to_reach_its_trip_level_is_latched_not_the_declared_first():
    bench = Bench()
    # torque_command (10 ms) starts 5 steps after shaft_torque (20 ms): trips first at step 15
    bench.steps_until_trip(5, torque_measured=730.0)
    n = bench.steps_until_trip(100, torque_measured=730.0, torque_request=745.0)
    assert n == 15
    assert bench.first.limit_name == "torque_command"
    for _ in range(10):  # shaft_torque reaches trip level during the fault ramp: recorded only
        bench.step(torque_measured=730.0, inverter_fault=True)
    assert [t.limit_name for t in bench.sup.trips] == [
        "torque_command",
        "inverter_fault",
        "shaft_torque",
    ]
    assert bench.first.limit_name == "torque_command"


# ------------------------------------------------------------------ command conditioning


def test_slew_and_clamp_of_the_commands():
    bench = Bench(config({"torque_limit_Nm": 400.0}))
    out = [bench.step(torque_request=450.0, speed_request=9.0) for _ in range(4)]
    assert [o[0] for o in out] == pytest.approx([200.0, 400.0, 400.0, 400.0], abs=EXACT)
    assert [o[1] for o in out] == pytest.approx([2.0, 4.0, 6.0, 8.0], abs=EXACT)
    assert all(o[2] for o in out)
    torque, speed, _ = bench.step(torque_request=-100.0, speed_request=9.0)
    assert (torque, speed) == pytest.approx((200.0, 9.0), abs=EXACT)
    # speed target clamped at speed_limit (default motor_speed.warn 215 rad/s), motor following
    speed = 9.0
    for _ in range(200):
        speed = bench.step(speed_request=1000.0, speed_measured=speed)[1]
    assert speed == pytest.approx(215.0, abs=EXACT)
    assert bench.sup.state is RunState.RUNNING


def run_up(bench: Bench, torque_Nm: float, speed_rad_per_s: float) -> None:
    speed = 0.0
    for _ in range(100):
        speed = bench.step(
            torque_request=torque_Nm, speed_request=speed_rad_per_s, speed_measured=speed
        )[1]
    assert speed == pytest.approx(speed_rad_per_s, abs=EXACT)


def test_controlled_stop_ramps_at_the_configured_rates_then_disables():
    bench = Bench()
    run_up(bench, 600.0, 20.0)
    bench.sup.stop()
    assert bench.sup.state is RunState.STOPPING
    out = [bench.step(torque_request=600.0, speed_request=20.0) for _ in range(100)]
    # 50000 N m/s and 2000 rad/s2 at 1 ms: -50 N m and -2 rad/s per step
    assert [o[0] for o in out[:3]] == pytest.approx([550.0, 500.0, 450.0], abs=EXACT)
    assert [o[1] for o in out[:3]] == pytest.approx([18.0, 16.0, 14.0], abs=EXACT)
    assert out[9][1] == 0.0 and out[8][1] == pytest.approx(2.0, abs=EXACT)
    assert out[10] == pytest.approx((50.0, 0.0, True), abs=EXACT)
    assert out[11] == (0.0, 0.0, False)  # enable drops at the update reaching 0
    assert all(o == (0.0, 0.0, False) for o in out[12:])
    assert bench.sup.state is RunState.STOPPED and not bench.sup.ramping
    assert bench.step(torque_request=600.0) == (0.0, 0.0, False)


def test_trip_ramps_to_zero_reporting_faulted_at_once():
    bench = Bench()
    run_up(bench, 600.0, 20.0)
    torque, speed, enable = bench.step(torque_request=600.0, speed_request=20.0, dyno_fault=True)
    assert bench.sup.state is RunState.FAULTED and bench.sup.ramping
    assert (torque, speed, enable) == pytest.approx((550.0, 18.0, True), abs=EXACT)
    for _ in range(10):  # 600 N m at 50 N m per step: zero at the 12th ramp step
        assert bench.step(torque_request=600.0)[2]
    assert bench.step(torque_request=600.0) == (0.0, 0.0, False)
    assert bench.sup.state is RunState.FAULTED and not bench.sup.ramping
    assert bench.first.cause == "dynamometer fault"


def test_armed_holds_zero_enabled_and_a_trip_there_disables_at_once():
    bench = Bench(state=RunState.ARMED)
    assert bench.step(torque_request=300.0, speed_request=50.0) == (0.0, 0.0, True)
    assert bench.step(inverter_fault=True) == (0.0, 0.0, False)
    assert bench.sup.state is RunState.FAULTED and not bench.sup.ramping
    assert bench.first.cause == "inverter fault"


# ------------------------------------------------------------------ non-finite inputs


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_outputs_stay_finite_for_non_finite_inputs_in_every_state(bad):
    for state in (RunState.IDLE, RunState.ARMED, RunState.RUNNING):
        bench = Bench(state=state)
        if state is RunState.RUNNING:
            run_up(bench, 200.0, 20.0)
        for name in ("speed_measured", "torque_measured", "torque_request", "speed_request"):
            for _ in range(30):
                out = bench.step(**{name: bad}, feedback_age_s=bad)
                assert math.isfinite(out[0]) and math.isfinite(out[1])


def test_non_finite_request_trips_solver_health_and_is_replaced_by_the_last_good():
    bench = Bench()
    run_up(bench, 200.0, 20.0)
    out = bench.step(torque_request=math.nan, speed_request=20.0, speed_measured=20.0)
    assert bench.first.cause == "solver health"
    assert out == pytest.approx((150.0, 18.0, True), abs=EXACT)
    for _ in range(100):
        bench.step(torque_request=math.nan, speed_request=math.inf)
    # nothing else trips: the limits see the last good requests, not NaN
    assert [t.limit_name for t in bench.sup.trips] == ["solver_health"]
    assert "non-finite torque request, last good 200 N m" in bench.sup.drain_events()[0].text


def test_nan_measurement_counts_as_exceeded():
    bench = Bench()
    assert bench.steps_until_trip(100, speed_measured=math.nan) == 20
    assert bench.first.limit_name == "motor_speed"
    assert bench.first.to_dict()["value"] is None  # JSON-safe


def test_solver_not_ok_trips_at_once():
    bench = Bench()
    assert bench.steps_until_trip(5, solver_ok=False) == 1
    assert "solver_ok false" in bench.sup.drain_events()[0].text


# ------------------------------------------------------------------ estop


def test_estop_zeroes_and_disables_immediately():
    bench = Bench()
    run_up(bench, 400.0, 80.0)
    cmd = bench.sup.estop()
    assert (cmd.torque_Nm, cmd.speed_rad_per_s, cmd.enable) == (0.0, 0.0, False)
    assert bench.sup.state is RunState.FAULTED and not bench.sup.ramping
    assert bench.first.cause == "estop"
    assert bench.step(torque_request=400.0, speed_request=80.0) == (0.0, 0.0, False)
    bench.sup.reset()
    assert bench.sup.state is RunState.IDLE and bench.sup.first_trip is None


def test_estop_during_a_fault_ramp_keeps_the_first_cause_and_skips_the_ramp():
    bench = Bench()
    run_up(bench, 400.0, 80.0)
    bench.step(torque_request=400.0, inverter_fault=True)
    assert bench.sup.ramping
    bench.sup.estop()
    assert bench.step() == (0.0, 0.0, False)
    assert [t.cause for t in bench.sup.trips] == ["inverter fault", "estop"]


def test_estop_in_idle_latches_faulted():
    bench = Bench(state=RunState.IDLE)
    bench.sup.estop()
    assert bench.sup.state is RunState.FAULTED
    with pytest.raises(SafetyError, match="arm refused: state is FAULTED"):
        bench.sup.arm(inverter_ready=True, dyno_ready=True)


# ------------------------------------------------------------------ transitions


def test_invalid_transitions_raise_with_a_message():
    sup = Bench(state=RunState.IDLE).sup
    with pytest.raises(SafetyError, match=r"start refused: state is IDLE \(start needs ARMED\)"):
        sup.start()
    with pytest.raises(SafetyError, match="stop refused: state is IDLE"):
        sup.stop()
    with pytest.raises(SafetyError, match="reset refused: state is IDLE"):
        sup.reset()
    sup = Bench().sup
    with pytest.raises(SafetyError, match="arm refused: state is RUNNING"):
        sup.arm(inverter_ready=True, dyno_ready=True)
    with pytest.raises(SafetyError, match="reset refused: state is RUNNING"):
        sup.reset()
    assert sup.state is RunState.RUNNING
    assert [e.kind for e in sup.drain_events()] == ["refused", "refused"]


def test_reset_refused_while_the_fault_ramp_runs():
    bench = Bench()
    run_up(bench, 600.0, 0.0)
    bench.step(torque_request=600.0, dyno_fault=True)  # first of 12 ramp steps at 50 N m
    with pytest.raises(SafetyError, match="fault ramp still running"):
        bench.sup.reset()
    for _ in range(10):
        bench.step()
    assert bench.sup.ramping
    with pytest.raises(SafetyError, match="fault ramp still running"):
        bench.sup.reset()
    bench.step()  # the 12th ramp step reaches 0
    bench.sup.reset()
    assert bench.sup.state is RunState.IDLE and bench.sup.trips == ()


@pytest.mark.parametrize(
    ("inputs", "ready", "reason"),
    [
        ({"feedback_age_s": 0.5}, (True, True), "bench link not alive"),
        ({"inverter_fault": True}, (True, True), "inverter fault"),
        ({"dyno_fault": True}, (True, True), "dynamometer fault"),
        ({}, (False, True), "inverter not ready"),
        ({}, (True, False), "dynamometer not ready"),
    ],
)
def test_arm_permissives(inputs, ready, reason):
    bench = Bench(state=RunState.IDLE)
    bench.step(**inputs)
    assert bench.sup.state is RunState.IDLE  # nothing trips in IDLE
    with pytest.raises(SafetyError, match=f"arm refused: .*{reason}"):
        bench.sup.arm(inverter_ready=ready[0], dyno_ready=ready[1])
    assert bench.sup.state is RunState.IDLE


def test_arm_needs_an_update_first():
    sup = SafetySupervisor(config(), DT_S)
    with pytest.raises(SafetyError, match="no bench feedback yet"):
        sup.arm(inverter_ready=True, dyno_ready=True)


def test_full_cycle_and_a_condition_persisting_before_arm_trips_at_the_first_armed_update():
    bench = Bench()
    bench.sup.stop()
    bench.step()
    assert bench.sup.state is RunState.STOPPED
    bench.sup.reset()
    for _ in range(30):
        bench.step(torque_measured=730.0)
    assert bench.sup.state is RunState.IDLE and bench.sup.first_trip is None
    bench.sup.arm(inverter_ready=True, dyno_ready=True)
    bench.step(torque_measured=730.0)
    assert bench.first.limit_name == "shaft_torque"


# ------------------------------------------------------------------ watchdog


def test_watchdog_trips_on_the_first_update_beyond_the_timeout():
    bench = Bench()
    assert bench.steps_until_trip(100, feedback_age_s=TIMEOUT_S) is None  # at the timeout: ok
    assert bench.steps_until_trip(1, feedback_age_s=TIMEOUT_S + 1e-6) == 101
    trip = bench.first
    assert (trip.cause, trip.value, trip.level) == ("feedback timeout", TIMEOUT_S + 1e-6, TIMEOUT_S)


@pytest.mark.parametrize("age", [math.inf, math.nan])
def test_watchdog_unknown_age_is_a_timeout(age):
    bench = Bench()
    assert bench.steps_until_trip(1, feedback_age_s=age) == 1
    assert bench.first.to_dict()["value"] is None


def test_external_trip_takes_effect_at_the_next_update():
    bench = Bench()
    run_up(bench, 100.0, 0.0)
    bench.sup.external_trip("can_send", "CAN send failed")
    assert bench.sup.state is RunState.FAULTED
    assert bench.step(torque_request=100.0)[0] == pytest.approx(50.0, abs=EXACT)


# ------------------------------------------------------------------ config


def test_defaults_and_round_trip():
    cfg = config()
    assert (cfg.motor_speed.warn, cfg.motor_speed.trip, cfg.motor_speed.persistence_s) == (
        215.0,
        225.0,
        0.020,
    )
    assert (cfg.shaft_torque.warn, cfg.shaft_torque.trip) == (620.0, 720.0)
    assert (cfg.torque_command.warn, cfg.torque_command.trip) == (620.0, 740.0)
    assert cfg.torque_limit_Nm == 740.0 and cfg.speed_limit_rad_per_s == 215.0
    assert cfg.stop_ramp_Nm_per_s == 50_000.0
    assert [s.name for s in cfg.limits] == [
        "motor_speed",
        "shaft_torque",
        "torque_command",
        "speed_error",
    ]
    record = json.loads(json.dumps(cfg.to_dict()))
    rebuilt = SafetyConfig.from_dict(
        record["limits"], Ratings(), record["feedback_timeout_s"], Bounds()
    )
    assert rebuilt == cfg
    assert SafetyConfig.default_for(Ratings(), TIMEOUT_S, Bounds()) == cfg
    partial = config({"motor_speed": {"trip_rad_per_s": 228.0}})
    assert partial.motor_speed.trip == 228.0 and partial.motor_speed.warn == 215.0
    assert "limits.motor_speed.trip_rad_per_s" not in partial.defaulted


@pytest.mark.parametrize(
    ("limits", "message"),
    [
        (
            {"motor_speed": {"trip_rad_per_s": 240.0}},
            "limits.motor_speed.trip_rad_per_s: above the bench rating 230 rad/s (got 240)",
        ),
        (
            {"shaft_torque": {"trip_Nm": 810}},
            "limits.shaft_torque.trip_Nm: above the bench rating 800 N m (got 810)",
        ),
        (
            {"speed_error": {"warn_rad_per_s": 60.0}},
            "limits.speed_error.warn_rad_per_s: must be below trip_rad_per_s 60 (got 60)",
        ),
        (
            {"torque_command": {"persistence_s": -0.001}},
            "limits.torque_command.persistence_s: must",
        ),
        ({"torque_command": {"persistence_s": 2.0}}, "limits.torque_command.persistence_s: must"),
        (
            {"motor_speed": {"warn_rad_per_s": "215"}},
            "limits.motor_speed.warn_rad_per_s: must be a",
        ),
        ({"motor_speed": {"warn_rad_per_s": True}}, "limits.motor_speed.warn_rad_per_s: must be a"),
        (
            {"motor_speed": {"warn_rad_per_s": math.nan}},
            "limits.motor_speed.warn_rad_per_s: must be f",
        ),
        ({"motor_speed": {"warn_Nm": 1.0}}, "limits.motor_speed.warn_Nm: unknown key"),
        ({"motor_sped": {}}, "limits.motor_sped: unknown key"),
        ({"motor_speed": 215.0}, "limits.motor_speed: must be a table"),
        ({"torque_slew_Nm_per_s": 0.0}, "limits.torque_slew_Nm_per_s: must be > 0 (got 0)"),
        (
            {"torque_limit_Nm": 850.0},
            "limits.torque_limit_Nm: above the bench rating 800 N m (got 850)",
        ),
        ({"speed_limit_rad_per_s": 226.0}, "limits.speed_limit_rad_per_s: above limits.motor_"),
    ],
)
def test_config_errors_name_the_field(limits, message):
    with pytest.raises(ConfigError) as info:
        config(limits)
    assert str(info.value).startswith(message)
    assert isinstance(info.value, ValueError)
    assert str(info.value).startswith(info.value.field + ": ")


def test_config_error_says_when_a_default_breaks_a_small_bench():
    with pytest.raises(
        ConfigError, match=r"shaft_torque\.trip_Nm: above the bench rating 700 N m .*default"
    ):
        config(ratings=Ratings(torque_Nm=700.0))


def test_bench_and_supervisor_settings_are_validated():
    with pytest.raises(ConfigError, match=re.escape("bench.feedback_timeout_s: must be > 0")):
        config(timeout_s=0.0)
    with pytest.raises(ConfigError, match=re.escape("bench.ratings.speed_rad_per_s: must be > 0")):
        config(ratings=Ratings(speed_rad_per_s=-1.0))
    with pytest.raises(
        ConfigError, match=re.escape("bench.feedback_timeout_s: must be at least 2 periods")
    ):
        SafetySupervisor(config(timeout_s=0.0015), DT_S)
    with pytest.raises(ConfigError, match="dt_s: must be a finite number > 0"):
        SafetySupervisor(config(), 0.0)
    bad = LimitSpec("motor_speed", "rad/s", 215.0, 225.0, 0.02, "x")
    with pytest.raises(ConfigError, match=re.escape("limits.shaft_torque: must be a LimitSpec")):
        replace(config(), shaft_torque=bad)
    with pytest.raises(ConfigError, match="limits: not loaded"):
        SafetySupervisor(None, DT_S)  # type: ignore[arg-type]


# ------------------------------------------------------------------ cost


def test_update_is_cheap_and_creates_no_lasting_objects():
    bench = Bench()
    sup = bench.sup
    args = (0.5, 150.0, 680.0, 650.0, 150.0, 0.001, True, False, False)  # two warnings active
    first = sup.update(*args)
    sup.drain_events()
    # only what the supervisor's own code allocates: a thread another test left running (CI
    # saw 1,498 bytes under xdist) must not count
    own = [tracemalloc.Filter(True, "*/hils/realtime/*")]
    tracemalloc.start()
    before = tracemalloc.take_snapshot().filter_traces(own)
    for _ in range(10_000):
        assert sup.update(*args) is first
    after = tracemalloc.take_snapshot().filter_traces(own)
    tracemalloc.stop()
    grown = sum(d.size_diff for d in after.compare_to(before, "filename"))
    assert grown < 1024  # bytes: nothing accumulates per update
    assert sup.state is RunState.RUNNING and sup.warnings == {"shaft_torque", "torque_command"}
    n = 20_000
    best_us = min(timeit.repeat(lambda: sup.update(*args), number=n, repeat=5)) / n * 1e6
    print(f"SafetySupervisor.update: {best_us:.2f} us")
    assert best_us < 20.0  # budget inside the 1 kHz loop


def test_problems_lists_every_broken_rule_once():
    from hils.bench.settings import load_bench
    from hils.realtime.safety_config import SafetyConfig

    b = load_bench("virtual-bench")
    limits = {
        "motor_speed": {"trip_rad_per_s": 300.0},  # above the 230 rad/s rating
        "shaft_torque": {"warn_Nm": "x"},
        "stop_ramp_Nm_per_s": 10.0,
        "nonsense": 1,
    }
    found = SafetyConfig.problems(limits, b.ratings, b.feedback_timeout_s, b.safety)
    fields = [e.field for e in found]
    assert fields == [
        "limits.nonsense",
        "limits.shaft_torque.warn_Nm",
        "limits.motor_speed.trip_rad_per_s",
        "limits.stop_ramp_Nm_per_s",
    ]
    assert SafetyConfig.problems({}, b.ratings, b.feedback_timeout_s, b.safety) == []
