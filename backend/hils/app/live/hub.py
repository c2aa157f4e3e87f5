"""Fan-out of the publisher's ticks to WebSocket viewers: the one code path of the console's own
``/api/live`` and of every gateway process (``gateway``).

A hub takes the publisher's items (``offer``: ``("tick", Tick)``, ``("run" | "state" |
"run_ended" | "feed", json_text)``) from any thread into a bounded deque (the oldest dropped
and counted when it is full) and processes them on its event loop (``drain``, scheduled with
``call_soon_threadsafe``; a hub bound to no loop drains at once, in the caller's thread):

- control messages (``run``, ``run_ended``, ``state``) go to every viewer as they are (a
  ``run`` the hub already has, the publisher's 1 s repeat for a late gateway, is not sent
  again; a gateway adds its ``gateway`` health to the state message);
- consecutive ticks are merged (``tick.merge``: a hub that fell behind sends fewer, larger
  batches, no row lost at the stride) and sent as one batch, **encoded once per distinct
  (signals, format, stride)** whatever the number of viewers; per viewer only a queue put.

A viewer's stride is ``max(hub stride, ceil(row_rate_hz / max_samples_per_s))`` rounded up to a
multiple of the hub's stride (the tick's rows are on the hub's grid; a multiple keeps the
viewer's rows on the run's own row grid, regular across batches). ``format`` "json" is
``LiveBatch`` text, "binary" a ``frames`` frame (``LiveBatchHeader``).

A viewer has a bounded ``asyncio.Queue`` of ``queue_messages``; when a message does not fit,
the queue is emptied and refilled with a ``resync`` (latest run and state) and the new message:
a slow viewer loses history, never the present, and never grows the server's memory.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hils.app.schemas.live import LiveBatch, LiveRunInfo

from .frames import encode_frame
from .signals import ALL, DEFAULT_SAMPLES_PER_S, DEFAULT_SIGNALS
from .tick import Tick, merge, mergeable

DEFAULT_QUEUE_MESSAGES = 30  # ~1 s of batches at 30 Hz
DEFAULT_MAX_PENDING_ITEMS = 256  # items between two drains (8 s of ticks at 30 Hz)
DEFAULT_BATCH_HZ = 30.0
SLOW_FRACTION = 0.5  # a fan-out longer than this share of the period slows the batches
MAX_INTERVAL_S = 1.0  # ... to at least one batch a second
Message = str | bytes
Item = tuple[str, Any]

log = logging.getLogger(__name__)


def _values(x: np.ndarray) -> list[float | None]:
    if np.isfinite(x).all():
        return x.tolist()
    return [v if math.isfinite(v) else None for v in x.tolist()]


def _value(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


class LiveClient:
    """One viewer: its queue and its subscription. Read with ``await get()``."""

    def __init__(self, hub: LiveHub, queue_messages: int) -> None:
        self.hub = hub
        self.queue: asyncio.Queue[Message] = asyncio.Queue(maxsize=queue_messages)
        self.signals: tuple[str, ...] | None = None  # None: defaults
        self.format = "json"
        self.max_samples_per_s: float | None = None
        self.dropped = 0  # times this viewer was reset to the latest state
        self.sent = 0

    def subscribe(
        self,
        signals: Sequence[str] | None,
        format: str = "json",
        max_samples_per_s: float | None = None,
    ) -> None:
        self.signals = None if signals is None else tuple(dict.fromkeys(signals))
        self.format = format
        self.max_samples_per_s = max_samples_per_s

    async def get(self) -> Message:
        msg = await self.queue.get()
        self.sent += 1
        return msg

    def offer(self, msg: Message) -> None:
        """Queue ``msg``; a full queue is emptied and restarted from the latest state."""
        try:
            self.queue.put_nowait(msg)
        except asyncio.QueueFull:
            while not self.queue.empty():
                self.queue.get_nowait()
            self.dropped += 1
            self.hub.dropped_total += 1
            self.queue.put_nowait(self.hub.resync_message(self.dropped))
            self.queue.put_nowait(msg)


class LiveHub:
    """Fan-out of ticks and control messages to viewers (see the module docstring).

    ``health``: a gateway's health (``LiveGateway`` fields) added to its batches and state
    messages (None: the console's own hub, which adds nothing)."""

    def __init__(
        self,
        samples_per_s: float = DEFAULT_SAMPLES_PER_S,
        queue_messages: int = DEFAULT_QUEUE_MESSAGES,
        max_pending_items: int = DEFAULT_MAX_PENDING_ITEMS,
        batch_hz: float = DEFAULT_BATCH_HZ,
        health: Callable[[], dict[str, Any] | None] | None = None,
    ) -> None:
        if queue_messages < 2:
            raise ValueError("queue_messages must be at least 2 (a resync and a message)")
        self.samples_per_s = float(samples_per_s)
        self.batch_hz = float(batch_hz)  # the publisher's (its "feed" message says it)
        self.queue_messages = int(queue_messages)
        self.health = health
        self.clients: set[LiveClient] = set()
        self.run: LiveRunInfo | None = None
        self.state: dict[str, Any] = {  # the newest state message's parts, as sent
            "run_id": None,
            "state": {},
            "health": {},
            "alarms": [],
            "latch": None,
            "alarm_latch": {"active": 0, "latest": []},
            "queue": None,
            "studies": [],
        }
        self.seq = 0  # the newest batch's seq
        self.dropped_total = 0  # viewer resyncs
        self.items_dropped = 0  # items the hub's own deque dropped (it fell far behind)
        self.encodes = 0  # batch messages encoded (one per distinct key per batch)
        self.batches = 0  # batches fanned out
        self.ticks_merged = 0  # ticks folded into a batch with the next one
        self.tick_time_s = 0.0  # cost of the last batch's encode + fan-out
        self.min_interval_s = 0.0  # a slow fan-out waits this long between batches [s]
        self.last_batch_s = 0.0  # monotonic time of the last batch [s]
        self.last_merge_s = -math.inf  # monotonic time ticks were last merged [s]
        self.batch_times: deque[float] = deque(maxlen=512)  # monotonic times of batches [s]
        self.wall_clock = time.time  # a batch's server_time_s [s since the epoch]
        self._items: deque[Item] = deque()
        self._max_items = int(max_pending_items)
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._scheduled = False
        self._later: asyncio.TimerHandle | None = None

    # ------------------------------------------------------------------ publisher side
    def bind(self, loop: asyncio.AbstractEventLoop | None) -> None:
        """Drain on ``loop`` from now on (None: drain at once in the caller's thread)."""
        self._loop = loop

    def offer(self, item: Item) -> None:
        """An item of the publisher (any thread; never blocks)."""
        with self._lock:
            if len(self._items) >= self._max_items:
                self._items.popleft()
                self.items_dropped += 1
            self._items.append(item)
            schedule = not self._scheduled
            self._scheduled = True
        loop = self._loop
        if loop is None:
            self.drain()
        elif schedule:
            with contextlib.suppress(RuntimeError):  # the loop closed (shutdown)
                loop.call_soon_threadsafe(self.drain)

    def drain(self) -> int:
        """Process the pending items (see the module docstring); returns messages queued."""
        with self._lock:
            items = list(self._items)
            self._items.clear()
            self._scheduled = False
        queued = 0
        ticks: list[Tick] = []
        for kind, payload in items:
            if kind == "tick":
                if ticks and not mergeable(ticks[-1], payload):
                    queued += self._send_ticks(ticks)
                    ticks = []
                ticks.append(payload)
                continue
            if ticks:
                queued += self._send_ticks(ticks)
                ticks = []
            queued += self._control(kind, payload)
        if ticks:
            wait_s = self.min_interval_s - (time.monotonic() - self.last_batch_s)
            if wait_s > 0 and self._loop is not None:  # slow fan-out: gather ticks meanwhile
                self._hold(ticks, wait_s)
            else:
                queued += self._send_ticks(ticks)
        return queued

    def _hold(self, ticks: list[Tick], wait_s: float) -> None:
        with self._lock:
            self._items.extendleft(("tick", t) for t in reversed(ticks))
            if self._later is None:
                assert self._loop is not None
                self._later = self._loop.call_later(wait_s, self._drain_later)

    def _drain_later(self) -> None:
        self._later = None
        self.drain()

    def _control(self, kind: str, text: str) -> int:
        if kind == "feed":
            msg = json.loads(text)
            self.batch_hz = float(msg.get("batch_hz", self.batch_hz))
            self.samples_per_s = float(msg.get("samples_per_s", self.samples_per_s))
            return 0
        if kind == "run":
            run = LiveRunInfo.model_validate(
                {k: v for k, v in json.loads(text).items() if k != "type"}
            )
            if self.run is not None and self.run.run_id == run.run_id:
                return 0  # the publisher's repeat
            self.run = run
            return self._offer_all(text)
        if kind == "run_ended":
            queued = self._offer_all(text)
            if self.run is not None and self.run.run_id == json.loads(text).get("run_id"):
                self.run = None  # viewers connecting from now on see no live run
            return queued
        if kind == "state":
            msg = self.take_state(text)
            health = self.health() if self.health is not None else None
            if health is not None:
                text = json.dumps({**msg, "gateway": health}, separators=(",", ":"))
            return self._offer_all(text)
        log.warning("live hub: unknown item %r", kind)
        return 0

    def take_state(self, text: str) -> dict[str, Any]:
        """Keep a state message's parts as the ones a ``hello`` or ``resync`` carries."""
        msg: dict[str, Any] = json.loads(text)
        self.state = {k: v for k, v in msg.items() if k not in ("type", "server_time_s")}
        return msg

    def _offer_all(self, msg: Message) -> int:
        for c in list(self.clients):
            c.offer(msg)
        return len(self.clients)

    # ------------------------------------------------------------------ batches
    def _send_ticks(self, ticks: list[Tick]) -> int:
        t0 = time.perf_counter()
        self.ticks_merged += len(ticks) - 1
        tick = merge(ticks)
        self.seq = tick.seq
        self.batches += 1
        self.last_batch_s = time.monotonic()
        if len(ticks) > 1:
            self.last_merge_s = self.last_batch_s
        if not self.clients:
            return 0
        self.batch_times.append(self.last_batch_s)
        index = {n: i for i, n in enumerate(tick.columns)}
        grid = tick.first_row + tick.stride * np.arange(len(tick.strided))
        health = self.health() if self.health is not None else None
        now = self.wall_clock()  # one server_time_s for every key: the same tick
        encoded: dict[tuple[Any, ...], Message] = {}
        for c in list(self.clients):
            key = (c.signals, c.format, self.viewer_stride(tick.stride, c.max_samples_per_s))
            msg = encoded.get(key)
            if msg is None:
                msg = encoded[key] = self._encode(tick, key, index, grid, health, now)
            c.offer(msg)
        self.tick_time_s = time.perf_counter() - t0
        self._pace()
        return len(self.clients)

    def _pace(self) -> None:
        """Send less often when a batch's fan-out takes more than ``SLOW_FRACTION`` of the
        period: wait twice its cost between batches (ticks merged meanwhile, no row lost)."""
        period_s = 1.0 / self.batch_hz
        if self.tick_time_s > SLOW_FRACTION * period_s:
            self.min_interval_s = min(MAX_INTERVAL_S, 2.0 * self.tick_time_s)
        else:
            self.min_interval_s = 0.0

    def viewer_stride(self, base: int, max_samples_per_s: float | None) -> int:
        """A viewer's stride: a multiple of ``base``, at least ceil(row rate / its max)."""
        if max_samples_per_s is None or self.run is None:
            return base
        wanted = math.ceil(self.run.row_rate_hz / max_samples_per_s - 1e-9)
        return base * max(1, math.ceil(wanted / base))

    def _encode(
        self,
        tick: Tick,
        key: tuple[Any, ...],
        index: dict[str, int],
        grid: np.ndarray,
        health: dict[str, Any] | None,
        now: float,
    ) -> Message:
        signals, fmt, stride = key
        self.encodes += 1
        cols = [index[n] for n in self.names(signals, tick.columns)]
        rows = tick.strided if stride == tick.stride else tick.strided[grid % stride == 0]
        common: dict[str, Any] = {
            "type": "batch",
            "run_id": tick.run_id,
            "seq": tick.seq,
            "server_time_s": now,
            "pushed_time_s": tick.pushed_time_s,
            "newest_push_s": tick.newest_push_s,
            "rows_in_batch": tick.rows_in_batch,
            "stride": stride,
        }
        if health is not None:
            common["gateway"] = health
        names = [tick.columns[i] for i in cols]
        if fmt == "binary":
            header = {**common, "rows": len(rows), "signals": names}
            part = rows[:, cols]
            return encode_frame(header, tick.lo[cols], tick.hi[cols], part[:, 0], part[:, 1:].T)
        return LiveBatch.model_validate(
            {
                **common,
                "signals": {n: _values(rows[:, i]) for n, i in zip(names, cols, strict=True)},
                "min": {n: _value(tick.lo[i]) for n, i in zip(names, cols, strict=True)},
                "max": {n: _value(tick.hi[i]) for n, i in zip(names, cols, strict=True)},
            }
        ).model_dump_json(exclude_unset=True)

    @staticmethod
    def names(signals: tuple[str, ...] | None, columns: list[str]) -> list[str]:
        """A subscription's signals present in the run, time_s first (``["*"]``: all)."""
        present = set(columns)
        if signals is not None and ALL in signals:
            wanted: Sequence[str] = columns
        else:
            wanted = DEFAULT_SIGNALS if signals is None else signals
        names = [n for n in wanted if n in present and n != "time_s"]
        return ["time_s", *names] if "time_s" in present else names

    # ------------------------------------------------------------------ viewer side
    def connect(
        self,
        signals: Sequence[str] | None = None,
        format: str = "json",
        max_samples_per_s: float | None = None,
    ) -> LiveClient:
        client = LiveClient(self, self.queue_messages)
        client.subscribe(signals, format, max_samples_per_s)
        self.clients.add(client)
        client.offer(self.hello_message())
        return client

    def disconnect(self, client: LiveClient) -> None:
        self.clients.discard(client)

    def hello_message(self) -> str:
        return json.dumps({"type": "hello", **self._hello_payload()}, separators=(",", ":"))

    def resync_message(self, dropped: int) -> str:
        payload = {"type": "resync", "dropped": dropped, **self._hello_payload()}
        return json.dumps(payload, separators=(",", ":"))

    def _hello_payload(self) -> dict[str, Any]:
        run = self.run
        return {
            "server_time_s": time.time(),
            **self.state,
            "run_id": run.run_id if run is not None else None,
            "run": run.model_dump(mode="json", exclude_unset=True) if run is not None else None,
            "batch_hz": self.batch_hz,
            "samples_per_s": self.samples_per_s,
            "default_signals": list(DEFAULT_SIGNALS),
        }
