"""The console's live stream: the publisher with its in-process hub (the console's own
``/api/live``), plus the embedded feed of local gateways and NATS when configured.

``ConsoleLive`` is what the run manager holds as ``hub``: the producer calls of
``LivePublisher`` (``publish_run``, ``push_rows``, ``set_state``, ...) and the viewer calls of
its ``LiveHub`` (``connect``, ``disconnect``, ``clients``, ``dropped_total``). ``start`` (on the
event loop) binds the hub to the loop and starts the ticker thread and, with a broker URL, the
NATS sink; ``stop`` ends them. Without ``start`` (tests) ``tick()`` delivers at once.
"""

from __future__ import annotations

import asyncio
from collections.abc import Sequence

from .feeds import NatsSink
from .hub import DEFAULT_QUEUE_MESSAGES, LiveClient, LiveHub
from .publisher import DEFAULT_BATCH_HZ, DEFAULT_MAX_PENDING_ROWS, LivePublisher
from .signals import DEFAULT_SAMPLES_PER_S


class ConsoleLive(LivePublisher):
    """Publisher + the console's hub (+ NATS with ``broker_url``); see the module docstring."""

    def __init__(
        self,
        batch_hz: float = DEFAULT_BATCH_HZ,
        samples_per_s: float = DEFAULT_SAMPLES_PER_S,
        queue_messages: int = DEFAULT_QUEUE_MESSAGES,
        max_pending_rows: int = DEFAULT_MAX_PENDING_ROWS,
        broker_url: str = "",
        subject_prefix: str = "hils.live",
    ) -> None:
        super().__init__(batch_hz, samples_per_s, max_pending_rows)
        self.fanout = LiveHub(samples_per_s, queue_messages, batch_hz=batch_hz)
        self.add_sink(self.fanout)
        self.nats = NatsSink(broker_url, subject_prefix) if broker_url else None

    # viewer side: the console's own hub
    @property
    def clients(self) -> set[LiveClient]:
        return self.fanout.clients

    @property
    def dropped_total(self) -> int:
        return self.fanout.dropped_total

    def connect(
        self,
        signals: Sequence[str] | None = None,
        format: str = "json",
        max_samples_per_s: float | None = None,
    ) -> LiveClient:
        # the hub is in this process: a viewer's hello carries the state as it is now, not as
        # of the last tick (an alarm latched 10 ms ago is only sent with the next heartbeat)
        self.fanout.take_state(self.state_message())
        return self.fanout.connect(signals, format, max_samples_per_s)

    def disconnect(self, client: LiveClient) -> None:
        self.fanout.disconnect(client)

    # lifetime
    def start(self) -> None:
        """On the event loop: the hub drains there, the ticker (and NATS) start."""
        self.fanout.bind(asyncio.get_running_loop())
        if self.nats is not None and self.nats not in self.sinks:
            self.nats.start()
            self.add_sink(self.nats)
        super().start()

    async def stop(self) -> None:
        await asyncio.to_thread(self.stop_ticker)
        if self.nats is not None:
            self.remove_sink(self.nats)
            await asyncio.to_thread(self.nats.stop)
        self.fanout.bind(None)
