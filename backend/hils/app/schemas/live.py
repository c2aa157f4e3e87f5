"""The messages of the live WebSocket ``/api/live`` (``hils.app.live``, ``routes/live.py``).

This module is the one declaration of what goes over the socket: the live hub builds every
message it sends through these models (``LiveHub``), the route validates what a client sends
with ``LiveSubscribe``, and the OpenAPI document carries them all in ``components.schemas``
(``openapi_components``; the socket itself is no REST path), so the frontend's message types
(``frontend/src/live/messages.ts``) are generated from them like the REST types.

Binary batches (``hils.app.live.frames``) carry a ``LiveBatchHeader``; ``LiveGateway`` is the
health of the gateway process a viewer is connected to; ``LiveEndpoints`` the answer of
``GET /api/live/endpoints``. Server to client: ``LiveHello`` (on connect), ``LiveResync``
(this viewer was too slow),
``LiveRunMessage`` (a run started), ``LiveState`` (state, health, alarms, trip latch, alarm
latch: on change and once a second), ``LiveBatch`` (telemetry rows, ``batch_hz`` times a
second), ``LiveRunEnded`` and ``LiveError`` (a client message was not understood). Client to
server: ``LiveSubscribe``.

A field that is sometimes absent (no run yet, a run that ended: ``LiveRunState`` has only a few
of its fields) is optional, without null, unless null is one of its values: the hub serializes
with ``exclude_unset``, so what a producer did not give is not sent. Every server message
forbids extra fields: a field added on the server without its model fails at once.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic.json_schema import models_json_schema

from hils.app.runs.run_phase import RunPhase

# every live model is importable from here (the scale-out parts are declared in live_stream)
from .live_base import Absent, LiveModel
from .live_stream import LiveBatchHeader, LiveEndpoint, LiveEndpoints, LiveGateway  # noqa: F401
from .runs import RunMode, RunStatus


# ---------------------------------------------------------------------------- nested shapes
class LiveCyclePhase(LiveModel):
    """A phase of the cycle file, on one repetition's time axis."""

    name: str = Field(description="the phase's name in the cycle file (dig, swing, dump, ...)")
    start_s: float = Field(description="start of the phase in one repetition [s]")
    end_s: float = Field(description="end of the phase in one repetition [s]")


class LiveRunInfo(LiveModel):
    """The run that streams (``LiveHub.publish_run``)."""

    run_id: str
    mode: RunMode = Field(description="the live stream carries HILS runs")
    columns: list[str] = Field(description="every telemetry column of the run, in row order")
    row_rate_hz: float = Field(description="telemetry rows per second of the run [Hz]")
    duration_s: float | None = Field(
        description="planned plant time of the run, every repetition [s] (null: unknown)"
    )
    cycle_duration_s: float | None = Field(
        description="plant time of one repetition of the cycle [s] (null: unknown)"
    )
    phases: list[LiveCyclePhase] = Field(
        description="the cycle file's phases on one repetition's time axis (empty: none)"
    )


class LiveRunState(LiveModel):
    """``state`` of a state message: the run manager's ``ActiveRun.live_status`` while a HILS
    run is active; only run_id, mode, status and phase once it ended; empty before any run."""

    run_id: str | Absent = Field(None, description="the run it describes")
    mode: RunMode | Absent = None
    status: RunStatus | Absent = Field(None, description="the run's status (a final one: ended)")
    phase: RunPhase | Absent = Field(
        None,
        description="HILS: bench coming up, compiling, arming, running, stopping, ended; "
        "judging: a test run ended, its verdict follows (hils.app.runs.run_phase)",
    )
    phase_since_s: float | Absent = Field(
        None, description="server wall clock when the phase began [s since the epoch]"
    )
    created_s: float | Absent = Field(
        None, description="server wall clock when the run was started [s since the epoch]"
    )
    progress: float | None = Field(
        None, description="fraction of the planned plant time done, 0..1 (null: unknown)"
    )
    duration_s: float | None = Field(
        None, description="planned plant time of the run, every repetition [s] (null: unknown)"
    )
    run_state: int | Absent = Field(
        None,
        description="run state of the newest telemetry row: 0 idle 1 armed 2 running "
        "3 stopping 4 stopped 5 faulted (hils.realtime.safety.RunState)",
    )
    run_state_name: str | Absent = Field(None, description="run_state in words")
    time_s: float | None = Field(
        None, description="plant time of the newest telemetry row [s] (null: no row yet)"
    )
    rows_recorded: int | Absent = Field(None, description="telemetry rows written to the trace")
    rows_lost: int | Absent = Field(
        None, description="telemetry rows the recorder could not read in time (lost)"
    )
    stop_requested: bool | Absent = Field(None, description="a stop or e-stop was asked for")
    judging: bool | Absent = Field(
        None,
        description="the run (of a test campaign) ended and is being judged: its verdict "
        "follows (GET /api/runs/{run_id})",
    )


class LiveHealth(LiveModel):
    """``health`` of a state message (``hils.app.runs.run_health.RunHealth.health``); empty when no
    HILS run is active. Percentiles over the last second of rows, counters cumulative since
    the worker's loop started, the rest from the newest row; null: no such row or column."""

    steps: int | Absent = Field(None, description="telemetry rows seen in this run")
    lateness_p99_us: float | None = Field(
        None, description="99th percentile of the loop's wake-up lateness [us]"
    )
    step_time_p99_us: float | None = Field(
        None, description="99th percentile of the control step's compute time [us]"
    )
    step_time_max_us: float | None = Field(
        None, description="largest control step compute time [us]"
    )
    missed_periods: float | None = Field(None, description="control periods missed (count)")
    can_rx_rejected: float | None = Field(
        None, description="CAN frames rejected (CRC, alive counter, length; count)"
    )
    can_tx_errors: float | None = Field(None, description="CAN frames not sent (count)")
    feedback_age_ms: float | None = Field(
        None, description="age of the newest bench feedback frame [ms]"
    )
    bench_state: float | None = Field(
        None, description="the bench's state code of its newest feedback frame"
    )


class LiveAlarm(LiveModel):
    """A limit at warning level now, or a trip among the run's events (``RunHealth.alarms``)."""

    level: Literal["warning", "trip"]
    limit: str | Absent = Field(
        None, description="warnings: the limit's name (hils.realtime.safety_config.LIMIT_NAMES)"
    )
    t_s: float | None = Field(None, description="trips: run time of the trip event [s]")
    text: str = Field(description="what the console shows")


class LiveTrip(LiveModel):
    """A trip as the worker records it (``hils.realtime.limits.Trip.to_dict``)."""

    cause: str = Field(description="what tripped, in words")
    limit_name: str | Absent = Field(None, description="the limit or flag that tripped")
    value: float | None = Field(
        None, description="the value that tripped, in the limit's unit (null: not finite)"
    )
    level: float | None = Field(None, description="the trip level, in the limit's unit")
    t_s: float | None = Field(None, description="run time of the trip [s]")


class LiveBenchFault(LiveModel):
    """A bench fault code with its meaning and recovery step (``hils.bench.fault_codes``)."""

    code: int = Field(description="the drive's fault code")
    name: str
    meaning: str | Absent = None
    recovery: str | Absent = Field(None, description="what the operator does about it")


class LiveLatch(LiveModel):
    """The server's trip latch (``hils.app.runs.trip_latch.latched``): the newest unacknowledged
    tripped HILS run and how many are latched, the same for every viewer."""

    run_id: str = Field(description="the newest latched run")
    campaign_name: str
    status: Literal["faulted", "aborted"] = Field(
        description="faulted (a trip or an e-stop) or aborted (a process died)"
    )
    cause: str = Field(description="why the run ended")
    first_trip: LiveTrip | None = Field(description="the first trip (null: none recorded)")
    trips: list[LiveTrip] = Field(description="first trip, then the further ones")
    bench_faults: dict[str, LiveBenchFault] = Field(
        description="bench fault codes seen, by drive (inverter, dyno)"
    )
    ended_at: str | None = Field(description="when the run ended (ISO 8601)")
    count: int = Field(description="tripped runs waiting for an acknowledgement")
    runs: list[str] = Field(description="their ids, newest first")


class LiveLatchedAlarm(LiveModel):
    """An alarm latched on the server (``hils.app.runs.alarm_latch.describe``)."""

    id: int = Field(description="the alarm's id (POST /api/alarms/{id}/acknowledge)")
    run_id: str
    limit_name: str = Field(description="the limit (hils.realtime.safety_config.LIMIT_NAMES)")
    text: str = Field(description="the newest raise's text")
    t_s: float | None = Field(description="plant time of the newest raise [s]")
    count: int = Field(description="raises folded into this alarm while unacknowledged")
    cleared: bool = Field(description="the worker said the limit is back (still latched)")


class LiveAlarmLatch(LiveModel):
    """The server's alarm latch (``hils.app.runs.alarm_latch.summary``): alarms not yet
    acknowledged by an operator, the same for every viewer."""

    active: int = Field(0, description="alarms waiting for an acknowledgement")
    latest: list[LiveLatchedAlarm] = Field(
        default_factory=list, description="the newest of them (at most 5), newest first"
    )


class LiveQueueCounts(LiveModel):
    """Items of the bench queue's current pass by state."""

    queued: int
    running: int
    done: int
    stopped: int = Field(description="stopped by a trip or a failed run, or skipped")


class LiveQueue(LiveModel):
    """The bench queue (``hils.app.runs.bench_queue``), the same for every viewer."""

    state: Literal["running", "paused", "idle"]
    reason: str = Field(description="why it is paused or idle (empty: running)")
    changed_at: str | None = Field(description="when the state last changed (ISO 8601)")
    item_id: int | None = Field(description="the running item (null: none)")
    item_index: int | None = Field(description="its place in the pass, from 1")
    items_total: int = Field(description="items of the pass, cancelled ones not counted")
    repetition: int | None = Field(description="the running repetition, from 1")
    repetitions: int | None = Field(description="repetitions of the running item")
    campaign_name: str | None
    run_id: str | None = Field(description="the item's current (or last) run")
    text: str = Field(description='"item i of n, repetition k of m" (empty: none running)')
    counts: LiveQueueCounts


class LiveStudy(LiveModel):
    """A study running on the server (``hils.app.studies.study_manager``), or the last one
    that ended."""

    id: int
    name: str
    state: Literal["running", "cancelling", "completed", "cancelled", "failed"]
    total: int = Field(description="points of the design")
    done: int = Field(description="points computed (earlier runs included)")
    failed: int = Field(description="points whose run failed")
    rate_per_min: float = Field(description="points per minute of this run")
    eta_s: float | None = Field(description="time left at that rate [s] (null: not known)")
    workers: int = Field(description="Dask workers")


# ---------------------------------------------------------------------------- server messages
class _StatePayload(LiveModel):
    type: str = Field(description="the message's kind")  # a Literal in every message
    server_time_s: float = Field(
        description="the server's wall clock when the message was built [s since the epoch]"
    )
    run_id: str | None = Field(description="the streaming run (null: none)")
    state: LiveRunState
    health: LiveHealth
    alarms: list[LiveAlarm]
    latch: LiveLatch | None = Field(description="the trip latch (null: nothing latched)")
    alarm_latch: LiveAlarmLatch = Field(
        description="alarms latched until acknowledged (alarms: what is at warning level now)"
    )
    queue: LiveQueue | None = Field(None, description="the bench queue (null: not known yet)")
    studies: list[LiveStudy] = Field(
        default_factory=list,
        description="the running (or cancelling) study and the last one that ended",
    )


class _HelloPayload(_StatePayload):
    run: LiveRunInfo | None = Field(description="the streaming run (null: none)")
    batch_hz: float = Field(description="batch messages per second [Hz]")
    samples_per_s: float = Field(description="strided rows per second in the batches [1/s]")
    default_signals: list[str] = Field(description="the signals of a viewer that chose none")


class LiveHello(_HelloPayload):
    """The first message of a connection: the stream's settings, the run and its state."""

    type: Literal["hello"]


class LiveResync(_HelloPayload):
    """A hello after this viewer's queue overflowed: what it had not read was dropped."""

    type: Literal["resync"]
    dropped: int = Field(description="times this viewer was reset to the latest state")


class LiveState(_StatePayload):
    """The run's state, health, alarms and the latch: on change, and once a second."""

    type: Literal["state"]
    gateway: LiveGateway | Absent = Field(
        None, description="the gateway process that sent it (absent: the console itself)"
    )


class LiveRunMessage(LiveRunInfo):
    """A run started streaming."""

    type: Literal["run"]


class LiveRunEnded(LiveModel):
    """The run ended (after its last batch); from now on ``hello`` has no run."""

    type: Literal["run_ended"]
    run_id: str
    status: RunStatus = Field(description="the run's final status")


class LiveBatch(LiveModel):
    """The rows that arrived since the last tick, strided on the run's grid, column-major."""

    type: Literal["batch"]
    run_id: str
    seq: int = Field(description="batch number, +1 per batch: a gap means batches were lost")
    server_time_s: float = Field(
        description="the server's wall clock when the batch was encoded [s since the epoch]"
    )
    pushed_time_s: float | None = Field(
        description="server wall clock when the oldest row of the batch arrived [s, epoch]"
    )
    newest_push_s: float | None = Field(
        description="... and the newest: the batch's age is measured from it [s, epoch]"
    )
    rows_in_batch: int = Field(description="rows that arrived (before striding)")
    stride: int = Field(description="every stride-th row of the run is sent")
    signals: dict[str, list[float | None]] = Field(
        description="strided values by signal, time_s always included; null: not finite"
    )
    min: dict[str, float | None] = Field(
        description="minimum over all rows of the batch, not only the strided ones"
    )
    max: dict[str, float | None] = Field(description="maximum over all rows of the batch")
    gateway: LiveGateway | Absent = Field(
        None, description="the gateway process that sent it (absent: the console itself)"
    )


class LiveError(LiveModel):
    """A client message the server did not understand."""

    type: Literal["error"]
    message: str


# ---------------------------------------------------------------------------- client messages
class LiveSubscribe(BaseModel):
    """Choose the signals of the batches (any time; ``?signals=a,b`` on the URL at connect)."""

    model_config = ConfigDict(extra="ignore")

    type: Literal["subscribe"]
    signals: list[str] | None = Field(
        None,
        description='names of columns (time_s is always added), ["*"]: every column, '
        "null: the defaults",
    )
    format: Literal["json", "binary"] = Field(
        "json", description="batches as JSON text or as binary frames (hils.app.live.frames)"
    )
    max_samples_per_s: float | None = Field(
        None,
        gt=0,
        description="this viewer's decimation [1/s]: stride max(hub stride, ceil(row rate / "
        "this)), on the run's row grid; null: the hub's samples_per_s",
    )


SERVER_MESSAGES: tuple[type[LiveModel], ...] = (
    LiveHello,
    LiveResync,
    LiveState,
    LiveRunMessage,
    LiveRunEnded,
    LiveBatch,
    LiveError,
)
CLIENT_MESSAGES: tuple[type[BaseModel], ...] = (LiveSubscribe,)
# the binary batch frame's header (type "batch" too: not in SERVER_MESSAGES' by-type map) and
# GET /api/live/endpoints
OTHER_MODELS: tuple[type[BaseModel], ...] = (LiveBatchHeader, LiveEndpoints)
REF_TEMPLATE = "#/components/schemas/{model}"


def openapi_components() -> dict[str, Any]:
    """JSON schemas of every live message and its parts, for ``components.schemas``."""
    models = [*SERVER_MESSAGES, *CLIENT_MESSAGES, *OTHER_MODELS]
    _, top = models_json_schema([(m, "validation") for m in models], ref_template=REF_TEMPLATE)
    defs: dict[str, Any] = top.get("$defs", {})
    return defs
