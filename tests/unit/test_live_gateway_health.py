"""A gateway that falls behind its feed merges ticks (no row lost at the stride), sends fewer
batches and says so in its health (``LiveGateway``: degraded, with the reason); the auth
helpers read the token the console's three ways and refuse a foreign Origin."""

from __future__ import annotations

import asyncio
import json

import numpy as np

from hils.app.live.gateway import Gateway, GatewayConfig
from hils.app.live.gateway_auth import origin_refused, token_of
from hils.app.live.publisher import LivePublisher
from hils.app.schemas.live import LiveBatch, LiveGateway, LiveState

COLUMNS = ["time_s", "shaft_torque_Nm", "motor_speed_rad_per_s"]


def _rows(start: int, n: int) -> np.ndarray:
    k = np.arange(start, start + n, dtype=np.float64)
    return np.column_stack([k * 1e-3, np.sin(k), 2 * k])


def test_a_gateway_behind_its_feed_merges_ticks_and_says_it_is_degraded():
    async def go():
        gw = Gateway(GatewayConfig(name="gateway-7"))
        gw.hub.bind(asyncio.get_running_loop())  # drains when the loop gets to it
        pub = LivePublisher()
        pub.add_sink(gw.hub)
        pub.publish_run("r1", "hils", COLUMNS)
        pub.tick()
        await asyncio.sleep(0)
        viewer = gw.hub.connect()
        assert json.loads(viewer.queue.get_nowait())["run"]["run_id"] == "r1"
        for i in range(4):  # four ticks while the gateway's loop is busy elsewhere
            pub.push_rows(_rows(33 * i, 33))
            pub.tick()
        await asyncio.sleep(0)  # one drain: the four ticks as one batch
        msgs = [json.loads(viewer.queue.get_nowait()) for _ in range(viewer.queue.qsize())]
        (batch,) = [m for m in msgs if m["type"] == "batch"]
        LiveBatch.model_validate(batch)
        assert batch["rows_in_batch"] == 132 and batch["seq"] == pub.seq == 4
        rows = np.round(np.array(batch["signals"]["time_s"]) * 1e3).astype(int)
        assert rows.tolist() == list(range(0, 132, 5))  # every 5th row: none lost
        assert batch["max"]["motor_speed_rad_per_s"] == 2 * 131
        health = LiveGateway.model_validate(batch["gateway"])
        assert health.name == "gateway-7" and health.nominal_rate_hz == 30.0
        assert health.degraded and "merged" in (health.reason or "")
        pub.set_state({"status": "running"})
        pub.tick()
        await asyncio.sleep(0)
        state = json.loads(viewer.queue.get_nowait())
        assert LiveState.model_validate(state).gateway is not None
        pub.push_rows(_rows(132, 33))  # one tick, one batch: still degraded for 2 s
        pub.tick()
        await asyncio.sleep(0)
        assert gw.health()["degraded"]
        gw.hub.last_merge_s -= 3.0  # the merge is older than the rate window
        assert gw.health() | {"rate_hz": 0} == {
            "name": "gateway-7",
            "rate_hz": 0,
            "nominal_rate_hz": 30.0,
            "degraded": False,
            "reason": None,
        }

    asyncio.run(go())


def test_a_slow_fan_out_slows_the_batches():
    gw = Gateway(GatewayConfig())
    gw.hub.tick_time_s = 0.030  # 30 ms of a 33 ms period
    gw.hub._pace()
    assert gw.hub.min_interval_s == 0.060
    health = gw.health()
    assert health["degraded"] and "one batch every 60 ms" in health["reason"]


def test_tokens_and_origins_as_on_the_console():
    assert token_of({"Authorization": "Bearer abc"}, "/api/live") == "abc"
    assert token_of({"Cookie": "x=1; hils_token=def"}, "/api/live") == "def"
    assert token_of({}, "/api/live?format=binary&token=ghi") == "ghi"
    assert token_of({}, "/api/live") is None
    allowed = frozenset({"http://127.0.0.1:8000"})
    assert not origin_refused({}, allowed)  # not a browser
    assert not origin_refused({"Origin": "http://127.0.0.1:8000"}, allowed)
    assert origin_refused({"Origin": "http://127.0.0.1:8001"}, allowed)
    assert origin_refused({"Origin": "null"}, allowed)
    assert not origin_refused({"Origin": "http://evil", "Authorization": "Bearer x"}, allowed)
