"""The live stream's clock fields (a viewer computes the data's age on the server's clock) and
the run's phase and plan (what the console shows while a HILS run starts)."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from hils.app.live.console import ConsoleLive as LiveHub
from hils.app.runs.run_phase import (
    ARMING,
    BENCH_COMING_UP,
    COMPILING,
    ENDED,
    RUNNING,
    STOPPING,
    CyclePlan,
    phase_of,
)
from hils.physics.model.cycle import default_models_dir

COLUMNS = ["time_s", "shaft_torque_Nm", "run_state"]


def _drain(client) -> list[dict]:
    out = []
    while not client.queue.empty():
        out.append(json.loads(client.queue.get_nowait()))
    return out


def test_every_state_hello_and_batch_carries_the_server_clock():
    hub = LiveHub(samples_per_s=1000)
    c = hub.connect()
    before = time.time()
    hello = _drain(c)[0]
    assert before - 1 <= hello["server_time_s"] <= time.time()
    hub.tick()  # no rows, no run: the first heartbeat is due at once
    (state,) = _drain(c)
    assert state["type"] == "state" and before <= state["server_time_s"] <= time.time()

    plan = {"duration_s": 32.0, "cycle_duration_s": 16.0}
    phases = [{"name": "dig", "start_s": 0.0, "end_s": 5.0}]
    hub.publish_run("r1", "hils", COLUMNS, 1000.0, **plan, phases=phases)
    t_first = time.time()
    hub.push_rows(np.zeros((3, 3)))
    time.sleep(0.02)
    t_last = time.time()
    hub.push_rows(np.ones((2, 3)))
    hub.tick()
    msgs = {m["type"]: m for m in _drain(c)}
    assert msgs["run"]["duration_s"] == 32.0 and msgs["run"]["phases"] == phases
    b = msgs["batch"]
    assert t_first - 0.01 <= b["pushed_time_s"] < b["newest_push_s"] <= t_last + 0.01
    assert b["newest_push_s"] <= b["server_time_s"]
    hub.tick()  # nothing new pushed: no batch, and the next batch's times are its own
    assert [m["type"] for m in _drain(c)] == []


@pytest.mark.parametrize(
    ("status", "started", "run_state", "phase"),
    [
        ("created", False, 0, BENCH_COMING_UP),
        ("starting", False, 0, BENCH_COMING_UP),
        ("starting", True, 0, COMPILING),
        ("running", True, 0, ARMING),
        ("running", True, 1, ARMING),
        ("running", True, 2, RUNNING),
        ("running", True, 3, STOPPING),
        ("completed", True, 4, ENDED),
        ("failed", False, 0, ENDED),
    ],
)
def test_phase_of_a_run(status, started, run_state, phase):
    assert phase_of(status, started, run_state) == phase


def test_cycle_plan_of_the_digging_cycle_has_its_phases_and_repetitions():
    campaign = SimpleNamespace(cycle="digging-90deg", repetitions=3)
    plan = CyclePlan.of(campaign, default_models_dir())
    assert plan.cycle_duration_s == pytest.approx(16.0)
    assert plan.duration_s == pytest.approx(48.0)
    assert [p["name"] for p in plan.phases] == ["dig", "boom-up swing", "dump", "return swing"]
    assert plan.progress(12.0) == pytest.approx(0.25)
    assert plan.progress(100.0) == 1.0 and plan.progress(None) is None


def test_cycle_plan_of_a_missing_cycle_is_unknown():
    plan = CyclePlan.of(SimpleNamespace(cycle="no-such-cycle", repetitions=1), None)
    assert plan.duration_s is None and plan.phases == [] and plan.progress(3.0) is None


def test_live_status_reports_the_phase_and_when_it_began():
    from hils.app.runs.active_run import ActiveRun

    run = ActiveRun("r1", "hils", None, None, "op", None)  # type: ignore[arg-type]
    run.status = "starting"
    first = run.live_status()
    assert first["phase"] == BENCH_COMING_UP and first["progress"] is None
    assert first["created_s"] <= first["phase_since_s"] <= time.time()
    time.sleep(0.01)
    run.started = True
    second = run.live_status()
    assert second["phase"] == COMPILING and second["phase_since_s"] > first["phase_since_s"]
    assert run.live_status()["phase_since_s"] == second["phase_since_s"]  # same phase: kept


def test_a_simulation_run_has_no_bench_or_arming_phase():
    from hils.app.runs.run_phase import STARTING

    assert phase_of("starting", False, 0, "simulation") == STARTING
    assert phase_of("running", True, 0, "simulation") == RUNNING  # no rows, never "arming"
    assert phase_of("completed", True, 0, "simulation") == ENDED
