"""One publisher of the live stream, off the event loop: the run manager hands it rows, a
thread ticks at ``batch_hz`` and delivers every tick to the sinks.

The run manager calls ``publish_run`` when a run starts, ``push_rows`` with every block of
telemetry rows it polls (numpy, one row per control period, 1 kHz), ``set_state`` (and
``set_latch``, ``set_alarm_latch``, ``set_queue``, ``set_studies``) when the state changes and
``end_run``. They only append under a lock: they never block, from any thread; the rows held
between two ticks are bounded (the newest ``max_pending_rows`` kept).

The ticker thread (``start``) wakes ``batch_hz`` times a second and builds, once per tick:

- ``("run", text)`` when a run started, and again with every 1 s heartbeat (a gateway started
  mid-run learns the run's columns and rate within a second; a hub drops the repeat);
- ``("state", text)`` (``LiveState``) on change and once a second, with ``("feed", text)``
  (``{"type": "feed", "batch_hz", "samples_per_s"}``: the stream's settings, for gateways);
- ``("tick", Tick)``: the rows that arrived since the last tick, every column at the base
  stride ``ceil(row_rate_hz / samples_per_s)`` counted over the whole run, min/max of every
  column over all rows (``tick.Tick``; remote sinks send it as a binary frame);
- ``("run_ended", text)`` after the run's last tick.

Every message is validated and serialized here once (``schemas.live``; ``exclude_unset``: what a
producer did not give is not sent). A sink's ``offer`` must not block: the in-process hub
(``hub.LiveHub``), the embedded feed of a gateway (``feeds.LoopSink``) and the NATS publisher
(``feeds.NatsSink``) each keep a bounded queue that drops its oldest item when it is full and
counts it, so neither the publisher nor ``RunSession.poll`` nor the recorder ever waits for a
viewer.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from pydantic import BaseModel

from hils.app.schemas.live import (
    LiveAlarm,
    LiveAlarmLatch,
    LiveHealth,
    LiveLatch,
    LiveQueue,
    LiveRunEnded,
    LiveRunInfo,
    LiveRunMessage,
    LiveRunState,
    LiveState,
    LiveStudy,
)

from .signals import DEFAULT_SAMPLES_PER_S
from .tick import Tick

DEFAULT_BATCH_HZ = 30.0
BATCH_HZ_RANGE = (1.0, 120.0)
DEFAULT_MAX_PENDING_ROWS = 8192  # rows held between two ticks (8 s at 1 kHz: a stalled loop)
HEARTBEAT_S = 1.0

log = logging.getLogger(__name__)


class LiveSink(Protocol):
    """Where the publisher delivers its items; ``offer`` must never block."""

    def offer(self, item: tuple[str, Any]) -> None: ...


def _json(msg: BaseModel) -> str:
    return msg.model_dump_json(exclude_unset=True)


class LivePublisher:
    """The producer side of the live stream (see the module docstring)."""

    def __init__(
        self,
        batch_hz: float = DEFAULT_BATCH_HZ,
        samples_per_s: float = DEFAULT_SAMPLES_PER_S,
        max_pending_rows: int = DEFAULT_MAX_PENDING_ROWS,
    ) -> None:
        lo, hi = BATCH_HZ_RANGE
        if not lo <= batch_hz <= hi:
            raise ValueError(f"batch_hz must be between {lo:g} and {hi:g}")
        self.batch_hz = float(batch_hz)
        self.samples_per_s = float(samples_per_s)
        self.max_pending_rows = int(max_pending_rows)
        self.sinks: list[LiveSink] = []
        self.run: LiveRunInfo | None = None
        self.run_message: str | None = None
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
        self.tick_time_s = 0.0  # cost of the last tick (build + deliver)
        self.tick_errors = 0  # ticks that raised (logged; the ticker goes on)
        self._lock = threading.Lock()
        self._pending: list[np.ndarray] = []
        self._pending_rows = 0
        self._rows_discarded = 0
        self._oldest_push_s: float | None = None
        self._newest_push_s: float | None = None
        self._control: list[str] = []  # "run" messages: sent before the tick's batch
        self._ended: list[tuple[str, str]] = []  # (run_id, message): sent after it
        self._state_changed = False
        self._last_state_sent = -math.inf
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    # ------------------------------------------------------------------ sinks
    def add_sink(self, sink: LiveSink) -> None:
        """Deliver to ``sink`` from the next tick on; it gets the current run and state now."""
        with self._lock:
            run_message = self.run_message
        sink.offer(("feed", self.feed_message()))
        if run_message is not None:
            sink.offer(("run", run_message))
        sink.offer(("state", self.state_message()))
        with self._lock:
            self.sinks = [*self.sinks, sink]

    def remove_sink(self, sink: LiveSink) -> None:
        with self._lock:
            self.sinks = [s for s in self.sinks if s is not sink]

    def feed_message(self) -> str:
        msg = {"type": "feed", "batch_hz": self.batch_hz, "samples_per_s": self.samples_per_s}
        return json.dumps(msg)

    def state_message(self) -> str:
        run = self.run
        with self._lock:
            parts = dict(self.state)
        return _json(
            LiveState(
                type="state",
                server_time_s=time.time(),
                run_id=run.run_id if run is not None else None,
                **parts,
            )
        )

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
            self.run_message = msg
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
        self._set(parts)

    def set_latch(self, latch: dict[str, Any] | None) -> None:
        """The server's trip latch (``trip_latch.latched``), sent with every state message."""
        self._set({"latch": None if latch is None else LiveLatch.model_validate(latch)})

    def set_alarm_latch(self, alarms: dict[str, Any]) -> None:
        """The server's alarm latch (``alarm_latch.summary``), sent with every state message."""
        self._set({"alarm_latch": LiveAlarmLatch.model_validate(alarms)}, changed=False)

    def set_queue(self, queue: dict[str, Any] | None) -> None:
        """The bench queue's state (``bench_queue.BenchQueue.publish``)."""
        self._set({"queue": None if queue is None else LiveQueue.model_validate(queue)})

    def set_studies(self, studies: list[dict[str, Any]]) -> None:
        """The studies' state (``study_manager.StudyManager.live``)."""
        self._set({"studies": [LiveStudy.model_validate(s) for s in studies]})

    def _set(self, parts: dict[str, Any], changed: bool = True) -> None:
        with self._lock:
            self.state.update(parts)
            self._state_changed = self._state_changed or changed

    # ------------------------------------------------------------------ ticking
    def start(self) -> None:
        """The ticker thread (idempotent)."""
        if self._thread is None or not self._thread.is_alive():
            self._stop.clear()
            self._thread = threading.Thread(target=self._ticker, name="live-publisher", daemon=True)
            self._thread.start()

    def stop_ticker(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def _ticker(self) -> None:
        period = 1.0 / self.batch_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -period:  # fell behind (a starved host): do not burst to catch up
                next_t = time.monotonic()
                delay = 0.0
            if self._stop.wait(max(0.0, delay)):
                return
            try:
                self.tick()
            except Exception:  # one bad tick must not end the stream of every viewer
                self.tick_errors += 1
                if self.tick_errors <= 3 or self.tick_errors % 1000 == 0:
                    log.exception("live publisher: tick failed (%d so far)", self.tick_errors)

    def tick(self) -> int:
        """Build this tick's items and deliver them to every sink; returns items delivered."""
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
            heartbeat = now - self._last_state_sent >= HEARTBEAT_S
            send_state = self._state_changed or heartbeat
            self._state_changed = False
            run, run_message = self.run, self.run_message
            sinks = self.sinks
        items: list[tuple[str, Any]] = [("run", m) for m in control]
        if heartbeat:
            items.append(("feed", self.feed_message()))
            if run_message is not None and not control:
                items.append(("run", run_message))  # the repeat, for a late gateway
        if send_state:
            self._last_state_sent = now
            items.append(("state", self.state_message()))
        if blocks and run is not None:
            rows = blocks[0] if len(blocks) == 1 else np.concatenate(blocks)
            items.append(("tick", self._tick_of(run, rows, pushed_at, newest_at)))
        for run_id, msg in ended:  # after the run's last rows
            items.append(("run_ended", msg))
            with self._lock:
                if self.run is not None and self.run.run_id == run_id:
                    self.run = None
                    self.run_message = None
        for item in items:
            for sink in sinks:
                try:
                    sink.offer(item)
                except Exception:  # a broken sink must not starve the others
                    log.exception("live publisher: sink %r failed", sink)
        self.tick_time_s = time.perf_counter() - t0
        return len(items) * len(sinks)

    def _tick_of(
        self, run: LiveRunInfo, rows: np.ndarray, pushed_at: float | None, newest_at: float | None
    ) -> Tick:
        first = (-self.rows_seen) % self.stride  # next row index on the run's stride grid
        first_row = self.rows_seen + first
        self.rows_seen += len(rows)
        self.seq += 1
        return Tick(
            run_id=run.run_id,
            seq=self.seq,
            server_time_s=time.time(),
            pushed_time_s=pushed_at,
            newest_push_s=newest_at,
            rows_in_batch=int(len(rows)),
            stride=self.stride,
            first_row=first_row,
            columns=list(run.columns),
            lo=np.fmin.reduce(rows, axis=0),  # NaN ignored; all-NaN gives NaN (sent as null)
            hi=np.fmax.reduce(rows, axis=0),
            strided=np.ascontiguousarray(rows[first :: self.stride], dtype=np.float64),
        )
