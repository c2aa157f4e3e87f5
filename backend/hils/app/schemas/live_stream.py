"""The live stream's scale-out parts (``hils.app.live``): a gateway's health (``LiveGateway``,
in the batches and state messages a gateway sends), the header of a binary batch frame
(``LiveBatchHeader``, ``hils.app.live.frames``) and ``GET /api/live/endpoints``
(``LiveEndpoints``). Declared like every live message (``schemas.live``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from .live_base import Absent, LiveModel


class LiveGateway(LiveModel):
    """The health of the gateway process a viewer is connected to."""

    name: str = Field(description="the gateway's name (gateway-1, ...)")
    rate_hz: float = Field(description="batches per second it sends now [Hz]")
    nominal_rate_hz: float = Field(description="batches per second of the publisher [Hz]")
    degraded: bool = Field(
        description="it falls behind: it merges ticks and sends at a lower rate (no row lost)"
    )
    reason: str | None = Field(description="why it is degraded (null: it is not)")


class LiveBatchHeader(LiveModel):
    """The JSON header of a binary batch frame (``hils.app.live.frames``): ``LiveBatch``'s
    fields without the columns; the columns follow the header as float64/float32 arrays."""

    type: Literal["batch"]
    run_id: str
    seq: int = Field(description="batch number, as LiveBatch.seq")
    server_time_s: float = Field(description="as LiveBatch.server_time_s [s since the epoch]")
    pushed_time_s: float | None = Field(description="as LiveBatch.pushed_time_s [s, epoch]")
    newest_push_s: float | None = Field(description="as LiveBatch.newest_push_s [s, epoch]")
    rows_in_batch: int = Field(description="rows that arrived (before striding)")
    stride: int = Field(description="every stride-th row of the run is sent")
    rows: int = Field(description="n: strided rows in the frame (length of every column)")
    signals: list[str] = Field(
        description="the k signals, time_s first: min[k], max[k] (float64), time_s[n] "
        "(float64), then each other signal's n values (float32), in this order"
    )
    first_row: int | Absent = Field(
        None,
        description="tick frames between the publisher and a hub only: the run's row index "
        "of the first strided row (the stride grid of the run)",
    )
    gateway: LiveGateway | Absent = Field(
        None, description="the gateway process that sent it (absent: the console itself)"
    )


class LiveEndpoint(LiveModel):
    """A gateway process a browser may connect its live view to."""

    name: str = Field(description="the gateway's name")
    url: str = Field(description="its WebSocket URL (ws://host:port/api/live)")


class LiveEndpoints(LiveModel):
    """``GET /api/live/endpoints``: where viewers connect (one picked at random, then the next
    on close or failure, last the fallback)."""

    endpoints: list[LiveEndpoint] = Field(description="gateways (empty: the console itself)")
    fallback: str = Field(description="the console's own live socket path")
