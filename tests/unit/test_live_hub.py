"""LiveHub: fan-out, strided batches with min/max, slow viewers reset to the latest state."""

from __future__ import annotations

import asyncio
import json
import time
import tracemalloc

import numpy as np
import pytest

from hils.app.live.console import ConsoleLive as LiveHub
from hils.app.live.signals import DEFAULT_SIGNALS

COLUMNS = ["time_s", "shaft_torque_Nm", "motor_speed_rad_per_s", "run_state", "extra_W"]


def _rows(start: int, n: int) -> np.ndarray:
    k = np.arange(start, start + n, dtype=np.float64)
    return np.column_stack([k * 1e-3, np.sin(k), 2 * k, np.full(n, 2.0), -k])


def _drain(client) -> list[dict]:
    out = []
    while not client.queue.empty():
        out.append(json.loads(client.queue.get_nowait()))
    return out


def test_batches_are_strided_on_the_run_grid_with_min_max_of_all_rows():
    async def go():
        hub = LiveHub(samples_per_s=250)  # 1 kHz / 250 -> every 4th row
        hub.publish_run("r1", "hils", COLUMNS, row_rate_hz=1000.0)
        early = hub.connect()  # before the tick: the hub learns the run with it
        assert _drain(early)[0]["run"] is None
        hub.tick()
        assert [m["type"] for m in _drain(early)] == ["run", "state"]
        c = hub.connect()
        hello = _drain(c)[0]
        assert hello["type"] == "hello" and hello["run"]["run_id"] == "r1"
        hub.push_rows(_rows(0, 10))
        hub.push_rows(_rows(10, 23))
        hub.tick()
        msgs = _drain(c)
        kinds = [m["type"] for m in msgs]
        assert kinds == ["batch"]  # the state heartbeat is not due
        b = msgs[-1]
        assert b["stride"] == 4 and b["rows_in_batch"] == 33
        assert b["signals"]["time_s"] == pytest.approx([k * 1e-3 for k in range(0, 33, 4)])
        assert b["max"]["motor_speed_rad_per_s"] == 64.0  # row 32, a strided row
        assert b["min"]["motor_speed_rad_per_s"] == 0.0
        assert "extra_W" not in b["signals"]  # not a default signal
        hub.push_rows(_rows(33, 30))
        hub.tick()
        b2 = _drain(c)[-1]
        assert b2["signals"]["time_s"][0] == pytest.approx(36e-3)  # grid continues: 36, 40...
        assert b2["max"]["motor_speed_rad_per_s"] == 2 * 62  # row 62, between strided rows
        assert b2["seq"] == b["seq"] + 1

    asyncio.run(go())


def test_subscriptions_choose_signals_and_nan_is_null():
    async def go():
        hub = LiveHub(samples_per_s=1000)  # stride 1: every row
        hub.publish_run("r1", "hils", COLUMNS)
        everything = hub.connect(["*"])
        some = hub.connect(["extra_W", "nope"])
        rows = _rows(0, 5)
        rows[2, 1] = np.nan
        hub.push_rows(rows)
        hub.tick()
        b_all = _drain(everything)[-1]
        b_some = _drain(some)[-1]
        assert list(b_all["signals"]) == COLUMNS
        assert list(b_some["signals"]) == ["time_s", "extra_W"]  # time always, unknown ignored
        assert b_all["signals"]["shaft_torque_Nm"][2] is None
        assert set(DEFAULT_SIGNALS) >= {"time_s", "shaft_torque_Nm"}

    asyncio.run(go())


def test_state_is_sent_on_change_and_to_new_viewers():
    async def go():
        hub = LiveHub()
        w = {"level": "warning", "limit": "motor_speed", "text": "w"}  # a LiveAlarm
        hub.set_state({"run_state": 2, "status": "running"}, {"lateness_p99_us": 12.0}, [w])
        hub.tick()  # the hub has the state from its tick on
        c = hub.connect()
        hello = _drain(c)[0]
        assert hello["state"]["run_state"] == 2 and hello["alarms"] == [w]
        hub.tick()  # nothing changed, heartbeat not due
        assert _drain(c) == []
        hub.set_state({"run_state": 3, "status": "running"})
        hub.tick()
        assert [m["state"]["run_state"] for m in _drain(c)] == [3]
        hub.end_run("r1", "stopped")
        hub.tick()
        assert _drain(c)[0] == {"type": "run_ended", "run_id": "r1", "status": "stopped"}

    asyncio.run(go())


def test_a_slow_viewer_is_reset_to_the_latest_state_and_memory_stays_bounded():
    async def go():
        hub = LiveHub(queue_messages=5)
        hub.publish_run("r1", "hils", COLUMNS)
        slow, fast = hub.connect(), hub.connect()
        tracemalloc.start()
        base = None
        for i in range(2000):
            hub.push_rows(_rows(33 * i, 33))
            hub.tick()
            _drain(fast)
            if i == 100:
                base = tracemalloc.get_traced_memory()[0]
        grown = tracemalloc.get_traced_memory()[0] - base
        tracemalloc.stop()
        assert slow.queue.qsize() <= 5
        assert grown < 200_000, grown  # nothing accumulates for the viewer that never reads
        msgs = _drain(slow)
        assert msgs[0]["type"] == "resync" and msgs[0]["dropped"] == slow.dropped > 100
        assert msgs[0]["run"]["run_id"] == "r1"
        assert msgs[-1]["type"] == "batch" and msgs[-1]["seq"] == hub.seq  # the present
        assert fast.dropped == 0
        assert hub.dropped_total == slow.dropped

    asyncio.run(go())


def test_pending_rows_are_bounded_without_ticks():
    hub = LiveHub(max_pending_rows=1000)
    hub.publish_run("r1", "hils", COLUMNS)
    for i in range(100):
        hub.push_rows(_rows(100 * i, 100))
    assert hub._pending_rows <= 1000


def test_fan_out_to_20_viewers_over_real_ticks():
    async def go():
        hub = LiveHub(batch_hz=30)
        hub.publish_run("r1", "hils", COLUMNS)
        clients = [hub.connect() for _ in range(20)]
        received = [[] for _ in clients]
        latency = []

        async def viewer(i, c):
            while True:
                m = json.loads(await c.get())
                received[i].append(m)
                if m["type"] == "batch":
                    latency.append(time.time() - m["pushed_time_s"])

        tasks = [asyncio.create_task(viewer(i, c)) for i, c in enumerate(clients)]
        ticks: list[int] = []  # items each real tick delivered (the ticker calls hub.tick)
        tick = hub.tick
        hub.tick = lambda: ticks.append(tick()) or ticks[-1]  # type: ignore[method-assign]
        hub.start()
        k = 0
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:  # the run manager's 20 ms poll
            hub.push_rows(_rows(k, 20))
            k += 20
            await asyncio.sleep(0.02)
        await asyncio.sleep(0.1)
        await hub.stop()
        for t in tasks:
            t.cancel()
        batches = [[m for m in r if m["type"] == "batch"] for r in received]
        # 30 Hz over ~1.1 s: ~33 ticks; a starved host (the other test worker's browser) runs
        # fewer, and then every viewer must still get a batch from each tick that had rows (a
        # tick merged into the next by a late hub counts too: slack 3)
        with_rows = hub.seq  # the publisher's ticks that carried rows (seq +1 each)
        assert len(ticks) >= 10, len(ticks)
        assert all(min(20, with_rows - 3) <= len(b) <= 36 for b in batches), (
            [len(b) for b in batches],
            len(ticks),
            with_rows,
        )
        for b in batches:  # every viewer saw every row's time on the stride grid, in order
            times = np.concatenate([m["signals"]["time_s"] for m in b])
            assert np.all(np.diff(times) > 0)
            assert sum(m["rows_in_batch"] for m in b) == k
        assert max(latency) < 0.15
        assert hub.tick_time_s < 0.01 and hub.fanout.tick_time_s < 0.01

    asyncio.run(go())


def test_a_tick_that_raises_does_not_end_the_stream(caplog):
    """A bug in one tick (here: the first two raise) is logged; the ticker keeps sending."""

    async def go():
        hub = LiveHub(batch_hz=30)
        hub.publish_run("r1", "hils", COLUMNS)
        client = hub.connect()
        real, calls = hub.tick, [0]

        def flaky() -> int:
            calls[0] += 1
            if calls[0] <= 2:
                raise RuntimeError("boom")
            return real()

        hub.tick = flaky  # type: ignore[method-assign]
        hub.start()
        got = []
        k = 0
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:
            hub.push_rows(_rows(k, 20))
            k += 20
            await asyncio.sleep(0.02)
            while not client.queue.empty():
                got.append(json.loads(client.queue.get_nowait()))
        await hub.stop()
        return hub, got

    hub, got = asyncio.run(go())
    assert hub.tick_errors == 2
    assert sum(m["type"] == "batch" for m in got) >= 5
    assert "tick failed" in caplog.text
