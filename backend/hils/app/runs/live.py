"""Live telemetry fan-out: one producer (the run manager), many WebSocket viewers.

The run manager calls ``publish_run`` when a run starts, ``push_rows`` with every block of
telemetry rows it polls (numpy, one row per control period, 1 kHz) and ``set_state`` when the
run state, health or alarms change. ``push_rows``/``set_state`` only append under a lock, so
they never block (and may be called from any thread). A ticker task (``start``) wakes
``batch_hz`` times a second (30 by default, 30-60 is what a browser draws) and sends every
viewer one message per tick, encoded once per distinct subscription:

- ``{"type": "batch", "run_id", "seq", "server_time_s", "pushed_time_s", "newest_push_s",
  "rows_in_batch", "stride", "signals": {name: [values]}, "min": {name: v}, "max": {name: v}}``:
  the rows that arrived since the last tick (``server_time_s``: the server's wall clock when the
  batch was encoded [s since the epoch]; ``pushed_time_s``/``newest_push_s``: wall time the
  oldest/newest of them reached the server, so a viewer can tell the age of what it shows),
  *strided*: every ``stride``-th row of the run (``stride`` = ceil(row rate /
  ``samples_per_s``), counted over the whole run so the grid stays regular across batches),
  column-major for a uPlot ring buffer. ``min``/``max`` are over *all* rows of the batch, so
  a peak that falls between two strided rows still shows (as an envelope or a tick in a
  statistics panel). ``time_s`` is always included. Non-finite values are null.
- ``{"type": "state", "server_time_s", "run_id", "state": {...}, "health": {...}, "alarms":
  [...], "latch": {...} | null, "alarm_latch": {...}, "queue": {...} | null, "studies":
  [...]}``: when it
  changed, and once a second as a heartbeat (also when no rows come, so a viewer always has the
  server's clock: ``server_time_s``); ``latch`` is the server's trip latch
  (``trip_latch.latched``), the same for every viewer; ``alarm_latch`` (``{"active": n,
  "latest": [...]}``) the alarms latched until an operator acknowledges them
  (``alarm_latch.summary``), the same for every viewer too; ``queue`` the bench queue's state
  and progress (``bench_queue.BenchQueue.publish``), ``studies`` the running study and the
  last ended one (``study_manager.StudyManager.live``). ``state`` is the run manager's
  ``ActiveRun.live_status`` (``status``, ``phase``, ``phase_since_s``, ``progress``...).
- ``{"type": "run", "run_id", "mode", "columns", "row_rate_hz", "duration_s", "cycle_duration_s",
  "phases": [{"name", "start_s", "end_s"}]}``: a run started (also sent on connect, in
  ``hello``; ``duration_s``: the planned plant time of the run, every repetition [s];
  ``phases``: the cycle file's phases, on one repetition's time axis) and
  ``{"type": "run_ended", "run_id", "status"}`` (after the run's last batch; from then on
  ``hello`` has ``"run": null``).
- ``{"type": "resync", "dropped": n, ...hello fields}``: this viewer was too slow. ``hello`` and
  ``resync`` carry ``server_time_s`` too.

A viewer has a bounded ``asyncio.Queue`` of ``queue_messages``; when a message does not fit,
the queue is emptied and refilled with a ``resync`` (latest run and state) and the new message:
a slow viewer loses history, never the present, and never grows the server's memory. Rows
pushed while no tick runs are bounded too (the newest ``max_pending_rows`` are kept).

A viewer chooses its signals with ``LiveClient.subscribe(names)`` (``None``: ``DEFAULT_SIGNALS``
present in the run, ``["*"]``: every column). Pure asyncio, no web framework.

Every message is declared once, as a pydantic model of ``hils.app.schemas.live`` (the OpenAPI
document carries them; the frontend's types are generated from it). What the producer gives
(``publish_run``, ``set_state``, ``set_latch``) is validated into those models when it is
given, not when it is sent; every message is built as its model and serialized once
(``model_dump_json(exclude_unset=True)``: what a producer did not give is not sent), however
many viewers receive it. A batch is built as ``LiveBatch`` too, its columns validated by
pydantic-core, once per distinct subscription.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from pydantic import BaseModel

from hils.app.schemas.live import (
    LiveAlarm,
    LiveAlarmLatch,
    LiveBatch,
    LiveHealth,
    LiveHello,
    LiveLatch,
    LiveQueue,
    LiveResync,
    LiveRunEnded,
    LiveRunInfo,
    LiveRunMessage,
    LiveRunState,
    LiveState,
    LiveStudy,
)

DEFAULT_BATCH_HZ = 30.0
BATCH_HZ_RANGE = (1.0, 120.0)
DEFAULT_SAMPLES_PER_S = 200.0  # strided rows per second sent to a viewer
DEFAULT_QUEUE_MESSAGES = 30  # ~1 s of batches at 30 Hz
DEFAULT_MAX_PENDING_ROWS = 8192  # rows held between two ticks (8 s at 1 kHz: a stalled loop)
HEARTBEAT_S = 1.0
ALL = "*"
DEFAULT_SIGNALS = (
    "time_s",
    "motor_speed_rad_per_s",
    "speed_measured_rad_per_s",
    "speed_command_rad_per_s",
    "shaft_torque_Nm",
    "torque_measured_Nm",
    "torque_command_Nm",
    "swing_angle_rad",
    "boom_stroke_m",
    "arm_stroke_m",
    "bucket_stroke_m",
    "run_state",
    "lateness_us",
    "step_time_us",
)

log = logging.getLogger(__name__)


def _json(msg: BaseModel) -> str:
    """A message as the text sent (once, whatever the number of viewers); a non-finite float
    is null, a field its producer did not give is left out."""
    return msg.model_dump_json(exclude_unset=True)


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
        self.queue: asyncio.Queue[str] = asyncio.Queue(maxsize=queue_messages)
        self.signals: tuple[str, ...] | None = None  # None: defaults
        self.dropped = 0  # times this viewer was reset to the latest state
        self.sent = 0

    def subscribe(self, signals: Sequence[str] | None) -> None:
        self.signals = None if signals is None else tuple(dict.fromkeys(signals))

    async def get(self) -> str:
        msg = await self.queue.get()
        self.sent += 1
        return msg

    def offer(self, msg: str) -> None:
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
    """Fan-out of telemetry to viewers (see the module docstring)."""

    def __init__(
        self,
        batch_hz: float = DEFAULT_BATCH_HZ,
        samples_per_s: float = DEFAULT_SAMPLES_PER_S,
        queue_messages: int = DEFAULT_QUEUE_MESSAGES,
        max_pending_rows: int = DEFAULT_MAX_PENDING_ROWS,
    ) -> None:
        lo, hi = BATCH_HZ_RANGE
        if not lo <= batch_hz <= hi:
            raise ValueError(f"batch_hz must be between {lo:g} and {hi:g}")
        if queue_messages < 2:
            raise ValueError("queue_messages must be at least 2 (a resync and a message)")
        self.batch_hz = float(batch_hz)
        self.samples_per_s = float(samples_per_s)
        self.queue_messages = int(queue_messages)
        self.max_pending_rows = int(max_pending_rows)
        self.clients: set[LiveClient] = set()
        self.run: LiveRunInfo | None = None
        # the state message's parts, validated when they are set (schemas.live)
        self.state: dict[str, Any] = {
            "state": LiveRunState(),
            "health": LiveHealth(),
            "alarms": [],
            "latch": None,
            "alarm_latch": LiveAlarmLatch(active=0, latest=[]),
            "queue": None,
            "studies": [],
        }
        self.seq = 0
        self.rows_seen = 0  # rows of the current run pushed so far (the stride's phase)
        self.stride = 1
        self.dropped_total = 0
        self.tick_time_s = 0.0  # cost of the last tick (build + encode + fan-out)
        self._lock = threading.Lock()
        self._pending: list[np.ndarray] = []
        self._pending_rows = 0
        self._rows_discarded = 0
        self._oldest_push_s: float | None = None  # wall time of the oldest pending rows
        self._newest_push_s: float | None = None  # wall time of the newest pending rows
        self._control: list[str] = []  # "run" messages: sent before the tick's batch
        self._ended: list[tuple[str, str]] = []  # (run_id, message): sent after it
        self._state_changed = False
        self._last_state_sent = 0.0
        self._task: asyncio.Task[None] | None = None
        self.tick_errors = 0  # ticks that raised (logged; the ticker goes on)

    # ------------------------------------------------------------------ producer side
    def publish_run(
        self,
        run_id: str,
        mode: str,
        columns: Sequence[str],
        row_rate_hz: float = 1000.0,
        *,
        duration_s: float | None = None,
        cycle_duration_s: float | None = None,
        phases: Sequence[dict[str, Any]] = (),
    ) -> None:
        """A run starts streaming; ``duration_s``: its planned plant time [s] (None: unknown),
        ``phases``: ``{"name", "start_s", "end_s"}`` of one cycle of ``cycle_duration_s``."""
        run = LiveRunInfo.model_validate(
            {
                "run_id": run_id,
                "mode": mode,
                "columns": list(columns),
                "row_rate_hz": row_rate_hz,
                "duration_s": duration_s,
                "cycle_duration_s": cycle_duration_s,
                "phases": [
                    {"name": str(p["name"]), "start_s": p["start_s"], "end_s": p["end_s"]}
                    for p in phases
                ],
            }
        )
        msg = _json(LiveRunMessage.model_validate({"type": "run", **run.model_dump()}))
        with self._lock:
            self.run = run
            self.rows_seen = 0
            self.stride = max(1, math.ceil(row_rate_hz / self.samples_per_s - 1e-9))
            self._pending.clear()
            self._pending_rows = 0
            self._rows_discarded = 0
            self._oldest_push_s = self._newest_push_s = None
            self._control.append(msg)

    def end_run(self, run_id: str, status: str) -> None:
        msg = _json(
            LiveRunEnded.model_validate({"type": "run_ended", "run_id": run_id, "status": status})
        )
        with self._lock:
            self._ended.append((run_id, msg))

    def push_rows(self, rows: np.ndarray) -> None:
        """Telemetry rows of the current run (shape (n, len(columns))); never blocks."""
        if rows is None or len(rows) == 0 or self.run is None:
            return
        with self._lock:
            self._pending.append(rows)
            self._pending_rows += len(rows)
            self._newest_push_s = time.time()
            if self._oldest_push_s is None:
                self._oldest_push_s = self._newest_push_s
            while self._pending_rows > self.max_pending_rows and len(self._pending) > 1:
                n = len(self._pending.pop(0))
                self._pending_rows -= n
                self._rows_discarded += n  # never sent: still counted for the stride phase
            if self._pending_rows > self.max_pending_rows:
                n = self._pending_rows - self.max_pending_rows
                self._pending = [self._pending[0][n:]]
                self._pending_rows -= n
                self._rows_discarded += n

    def set_state(
        self,
        state: dict[str, Any] | None = None,
        health: dict[str, Any] | None = None,
        alarms: list[Any] | None = None,
    ) -> None:
        """The state message's parts (None: unchanged), validated here: ``LiveRunState``,
        ``LiveHealth`` and ``LiveAlarm`` (``ValidationError``: not what a viewer may get)."""
        parts: dict[str, Any] = {}
        if state is not None:
            parts["state"] = LiveRunState.model_validate(state)
        if health is not None:
            parts["health"] = LiveHealth.model_validate(health)
        if alarms is not None:
            parts["alarms"] = [LiveAlarm.model_validate(a) for a in alarms]
        with self._lock:
            self.state.update(parts)
            self._state_changed = True

    def set_latch(self, latch: dict[str, Any] | None) -> None:
        """The server's trip latch (``trip_latch.latched``), sent with every state message."""
        valid = None if latch is None else LiveLatch.model_validate(latch)
        with self._lock:
            self.state["latch"] = valid
            self._state_changed = True

    def set_alarm_latch(self, alarms: dict[str, Any]) -> None:
        """The server's alarm latch (``alarm_latch.summary``), sent with every state message."""
        valid = LiveAlarmLatch.model_validate(alarms)
        with self._lock:
            self.state["alarm_latch"] = valid

    def set_queue(self, queue: dict[str, Any] | None) -> None:
        """The bench queue's state (``bench_queue.BenchQueue.publish``), sent with every state
        message."""
        valid = None if queue is None else LiveQueue.model_validate(queue)
        with self._lock:
            self.state["queue"] = valid
            self._state_changed = True

    def set_studies(self, studies: list[dict[str, Any]]) -> None:
        """The studies' state (``study_manager.StudyManager.live``), sent with every state
        message."""
        valid = [LiveStudy.model_validate(s) for s in studies]
        with self._lock:
            self.state["studies"] = valid
            self._state_changed = True

    # ------------------------------------------------------------------ viewer side
    def connect(self, signals: Sequence[str] | None = None) -> LiveClient:
        client = LiveClient(self, self.queue_messages)
        client.subscribe(signals)
        self.clients.add(client)
        client.offer(self.hello_message())
        return client

    def disconnect(self, client: LiveClient) -> None:
        self.clients.discard(client)

    def hello_message(self) -> str:
        return _json(LiveHello(type="hello", **self._hello_payload()))

    def resync_message(self, dropped: int) -> str:
        return _json(LiveResync(type="resync", dropped=dropped, **self._hello_payload()))

    def _hello_payload(self) -> dict[str, Any]:
        return {
            "run": self.run,
            "batch_hz": self.batch_hz,
            "samples_per_s": self.samples_per_s,
            "default_signals": list(DEFAULT_SIGNALS),
            **self._state_payload(),
        }

    def _state_payload(self) -> dict[str, Any]:
        run = self.run
        return {
            "server_time_s": time.time(),
            "run_id": run.run_id if run is not None else None,
            **self.state,
        }

    # ------------------------------------------------------------------ ticking
    def start(self) -> None:
        if self._task is None or self._task.done():
            self._task = asyncio.get_running_loop().create_task(self._ticker(), name="live-hub")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    async def _ticker(self) -> None:
        period = 1.0 / self.batch_hz
        next_t = time.monotonic()
        while True:
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -period:  # fell behind (a blocked loop): do not burst to catch up
                next_t = time.monotonic()
                delay = 0.0
            await asyncio.sleep(max(0.0, delay))
            try:
                self.tick()
            except Exception:  # one bad tick must not end the stream of every viewer
                self.tick_errors += 1
                if self.tick_errors <= 3 or self.tick_errors % 1000 == 0:
                    log.exception("live hub: tick failed (%d so far)", self.tick_errors)

    def tick(self) -> int:
        """Build this tick's messages and offer them to every viewer; returns messages queued."""
        t0 = time.perf_counter()
        with self._lock:
            blocks, self._pending, self._pending_rows = self._pending, [], 0
            self.rows_seen += self._rows_discarded
            self._rows_discarded = 0
            pushed_at, self._oldest_push_s = self._oldest_push_s, None
            newest_at, self._newest_push_s = self._newest_push_s, None
            control, self._control = self._control, []
            ended, self._ended = self._ended, []
            now = time.monotonic()
            send_state = self._state_changed or now - self._last_state_sent >= HEARTBEAT_S
            self._state_changed = False
            run = self.run
        queued = 0
        for msg in control:
            queued += self._offer_all(msg)
        if send_state:
            self._last_state_sent = now
            queued += self._offer_all(_json(LiveState(type="state", **self._state_payload())))
        if blocks and run is not None and self.clients:
            rows = blocks[0] if len(blocks) == 1 else np.concatenate(blocks)
            queued += self._send_batch(run, rows, pushed_at, newest_at)
        elif blocks:
            self.rows_seen += sum(len(b) for b in blocks)
        for run_id, msg in ended:  # after the run's last rows
            queued += self._offer_all(msg)
            with self._lock:
                if self.run is not None and self.run.run_id == run_id:
                    self.run = None  # viewers connecting from now on see no live run
        self.tick_time_s = time.perf_counter() - t0
        return queued

    def _offer_all(self, msg: str) -> int:
        for c in list(self.clients):
            c.offer(msg)
        return len(self.clients)

    def _send_batch(
        self,
        run: LiveRunInfo,
        rows: np.ndarray,
        pushed_at: float | None,
        newest_at: float | None,
    ) -> int:
        columns = run.columns
        first = (-self.rows_seen) % self.stride  # next row index on the run's stride grid
        self.rows_seen += len(rows)
        strided = rows[first :: self.stride]
        self.seq += 1
        lo = np.fmin.reduce(rows, axis=0)  # NaN ignored; all-NaN gives NaN (sent as null)
        hi = np.fmax.reduce(rows, axis=0)
        encoded: dict[tuple[str, ...] | None, str] = {}
        index = {n: i for i, n in enumerate(columns)}
        now = time.time()
        for c in list(self.clients):
            key = c.signals
            if key not in encoded:
                pairs = [(n, index[n]) for n in self._names(key, columns)]
                encoded[key] = _json(
                    LiveBatch(
                        type="batch",
                        run_id=run.run_id,
                        seq=self.seq,
                        server_time_s=now,
                        pushed_time_s=pushed_at,
                        newest_push_s=newest_at,
                        rows_in_batch=int(len(rows)),
                        stride=self.stride,
                        signals={n: _values(strided[:, i]) for n, i in pairs},
                        min={n: _value(lo[i]) for n, i in pairs},
                        max={n: _value(hi[i]) for n, i in pairs},
                    )
                )
            c.offer(encoded[key])
        return len(self.clients)

    @staticmethod
    def _names(signals: tuple[str, ...] | None, columns: list[str]) -> list[str]:
        present = set(columns)
        if signals is not None and ALL in signals:
            return list(columns)
        wanted = DEFAULT_SIGNALS if signals is None else signals
        names = [n for n in wanted if n in present]
        if "time_s" in present and "time_s" not in names:
            names.insert(0, "time_s")
        return names
