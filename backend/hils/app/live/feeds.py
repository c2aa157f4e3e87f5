"""How the publisher's items reach a hub in another process: the embedded feed or NATS.

**Embedded feed** (the default, nothing to install): the console's loopback WebSocket
``/api/live/feed`` (``routes/live.py``) sends every item of the publisher to a local
gateway, a tick as a binary frame (``Tick.frame``), the others as their JSON text; a gateway
reads it with ``embedded_feed`` and authenticates with the per-start token of the feed secret
file ``hils serve`` writes (``Authorization: Bearer <token>``).

**NATS** (``HILS_LIVE_BROKER=nats://[user:pass@]host:port``): the publisher publishes ticks on
``<prefix>.tick`` (binary frames), ``run``/``run_ended``/``feed`` on ``<prefix>.control`` and
``state`` on ``<prefix>.state`` (JSON text), prefix ``HILS_LIVE_SUBJECT_PREFIX`` (default
``hils.live``); every gateway subscribes to the three (``nats_feed``). Why NATS: subject
pub/sub with at-most-once fan-out and no persistence is what a live view needs (a late frame
is worthless; the recording never depends on it), the server is one small static binary
(Debian ``nats-server``, image ``nats:2``) and ``nats-py`` a pure-Python asyncio client. Redis
Streams keep a history we do not want; MQTT's QoS/retain model fits telemetry devices, not a
fan-out of 30 Hz frames to stateless gateways.

Both sides queue boundedly (``LoopSink``: the oldest item dropped and counted when full), so a
slow feed never holds up the publisher (and so never the run).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

from .tick import Tick

DEFAULT_SINK_ITEMS = 120  # ~4 s of ticks at 30 Hz with their control messages
RETRY_S = 1.0

log = logging.getLogger(__name__)
Item = tuple[str, Any]


class LoopSink:
    """A bounded queue from the publisher's thread to an asyncio consumer on ``loop``."""

    def __init__(
        self, loop: asyncio.AbstractEventLoop, max_items: int = DEFAULT_SINK_ITEMS
    ) -> None:
        self.loop = loop
        self.dropped = 0  # items dropped because the consumer fell behind
        self._items: deque[Item] = deque()
        self._max = int(max_items)
        self._lock = threading.Lock()
        self._wake = asyncio.Event()

    def offer(self, item: Item) -> None:
        with self._lock:
            if len(self._items) >= self._max:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)
        with contextlib.suppress(RuntimeError):  # the loop closed
            self.loop.call_soon_threadsafe(self._wake.set)

    async def get(self) -> list[Item]:
        """Every pending item (waits for one)."""
        while True:
            with self._lock:
                if self._items:
                    items = list(self._items)
                    self._items.clear()
                    return items
                self._wake.clear()
            await self._wake.wait()


def item_of_text(text: str) -> Item:
    """A control/state message as an item (its ``type`` is the item's kind)."""
    return (str(json.loads(text).get("type")), text)


# ------------------------------------------------------------------------------ NATS publisher
class NatsSink:
    """The publisher's sink to NATS: a thread of its own with an asyncio loop and a client."""

    def __init__(self, url: str, prefix: str = "hils.live") -> None:
        self.url = url
        self.prefix = prefix
        self.loop = asyncio.new_event_loop()
        self.queue = LoopSink(self.loop)
        self.published = 0
        self._thread: threading.Thread | None = None
        self._task: asyncio.Task[None] | None = None

    def offer(self, item: Item) -> None:
        self.queue.offer(item)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="live-nats", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        if self._task is not None:
            self.loop.call_soon_threadsafe(self._task.cancel)
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        self._task = self.loop.create_task(self._publish())
        with contextlib.suppress(asyncio.CancelledError):
            self.loop.run_until_complete(self._task)
        self.loop.close()

    async def _publish(self) -> None:
        import nats

        while True:
            try:
                nc = await nats.connect(
                    self.url, name="hils-live-publisher", max_reconnect_attempts=-1
                )
            except Exception as exc:  # broker down: the console runs on, retrying
                log.warning("live: NATS %s not reachable (%s); retrying", self.url, exc)
                await asyncio.sleep(RETRY_S)
                continue
            try:
                while True:
                    for kind, payload in await self.queue.get():
                        if kind == "tick":
                            await nc.publish(f"{self.prefix}.tick", payload.frame())
                        elif kind == "state":
                            await nc.publish(f"{self.prefix}.state", payload.encode())
                        else:
                            await nc.publish(f"{self.prefix}.control", payload.encode())
                        self.published += 1
            finally:
                with contextlib.suppress(Exception):
                    await nc.close()


# ------------------------------------------------------------------------------ gateway side
async def nats_feed(url: str, prefix: str, offer: Callable[[Item], None]) -> None:
    """Subscribe to the publisher's subjects and hand every item to ``offer`` (until cancelled)."""
    import nats

    async def on_tick(msg: Any) -> None:
        offer(("tick", Tick.from_frame(msg.data)))

    async def on_text(msg: Any) -> None:
        offer(item_of_text(msg.data.decode()))

    nc = await nats.connect(url, name="hils-live-gateway", max_reconnect_attempts=-1)
    try:
        await nc.subscribe(f"{prefix}.tick", cb=on_tick)
        await nc.subscribe(f"{prefix}.control", cb=on_text)
        await nc.subscribe(f"{prefix}.state", cb=on_text)
        await asyncio.Event().wait()
    finally:
        with contextlib.suppress(Exception):
            await nc.close()


async def embedded_feed(url: str, token: str, offer: Callable[[Item], None]) -> None:
    """Read the console's ``/api/live/feed`` and hand every item to ``offer``; reconnects after
    a lost connection (a refused token raises ``PermissionError``)."""
    import websockets

    while True:
        try:
            async with websockets.connect(
                url,
                additional_headers={"Authorization": f"Bearer {token}"},
                max_size=16 * 2**20,
                open_timeout=5,
            ) as ws:
                async for msg in ws:
                    if isinstance(msg, bytes):
                        offer(("tick", Tick.from_frame(msg)))
                    else:
                        offer(item_of_text(msg))
        except websockets.ConnectionClosed as exc:
            if exc.rcvd is not None and exc.rcvd.code == 4401:
                raise PermissionError("the console refused the feed token") from exc
            log.warning("live feed %s closed (%s); reconnecting", url, exc)
        except OSError as exc:
            log.warning("live feed %s: %s; retrying", url, exc)
        await asyncio.sleep(RETRY_S)
