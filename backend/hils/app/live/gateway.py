"""A live gateway process (``hils live gateway``): the console's ``/api/live`` protocol served
from a process of its own, fed by the publisher (the console's embedded feed, or NATS).

Stateless: it learns the run and the state from the feed (the publisher repeats the ``run``
message with its 1 s heartbeat), so a gateway started mid-run, or restarted, serves at once.
Per viewer it is the console's hub (``hub.LiveHub``: bounded queue, resync, per-viewer signals,
format and stride, one encode per distinct key), plus its health (``LiveGateway``: name, the
batches per second it sends now, the publisher's rate, degraded and why) in every batch and
state message. A gateway that falls behind (ticks piling up in its feed backlog, or a fan-out
that takes more than half the period) merges ticks and sends fewer batches, ``degraded``.

Viewers authenticate as on the console (``gateway_auth``): 4401 without a valid token (checked
against the console, re-checked every 60 s), 4403 for a foreign ``Origin``. The server is the
``websockets`` library's asyncio server (no web framework: a send is a frame write), without
permessage-deflate (a frame of floats hardly compresses, and deflate would cost a compression
per viewer instead of one encode per key).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import time
from dataclasses import dataclass, field
from http import HTTPStatus
from typing import Any
from urllib.parse import parse_qs, urlsplit

from hils.app.core.origin_check import normalize_origin
from hils.app.schemas.live import LiveError

from .feeds import embedded_feed, nats_feed
from .gateway_auth import RECHECK_S, ConsoleAuth, origin_refused, token_of
from .hub import LiveClient, LiveHub
from .subscription import signals_of, subscription_of_message, subscription_of_query

CLOSE_UNAUTHENTICATED = 4401
CLOSE_FORBIDDEN_ORIGIN = 4403
PATH = "/api/live"
RATE_WINDOW_S = 2.0  # the rate and the degraded flag look this far back [s]

log = logging.getLogger(__name__)


@dataclass
class GatewayConfig:
    """What ``hils live gateway`` was given."""

    console_url: str = "http://127.0.0.1:8000"
    broker_url: str = ""  # "": the console's embedded feed
    subject_prefix: str = "hils.live"
    feed_token: str | None = None  # the embedded feed's token (feed secret file)
    host: str = "127.0.0.1"
    port: int = 8101
    name: str = "gateway-1"
    allowed_origins: list[str] = field(default_factory=list)  # empty: the console's URL
    recheck_s: float = RECHECK_S  # a connected viewer's token is checked again this often [s]

    def feed_url(self) -> str:
        parts = urlsplit(self.console_url)
        scheme = "wss" if parts.scheme == "https" else "ws"
        return f"{scheme}://{parts.netloc}/api/live/feed"


class Gateway:
    """The viewers of one gateway process and its feed (see the module docstring)."""

    def __init__(self, config: GatewayConfig) -> None:
        self.config = config
        self.hub = LiveHub(health=self.health)
        self.auth = ConsoleAuth(config.console_url)
        origins = config.allowed_origins or [config.console_url]
        self.allowed = frozenset(o for o in (normalize_origin(x) for x in origins) if o)
        self.started_s = time.monotonic()

    # ------------------------------------------------------------------ health
    def health(self) -> dict[str, Any]:
        """``LiveGateway``: the rate it sends at now and whether it fell behind."""
        hub, now = self.hub, time.monotonic()
        window = min(RATE_WINDOW_S, max(now - self.started_s, 1e-3))
        recent = sum(1 for t in hub.batch_times if now - t <= window)
        reason = None
        if hub.min_interval_s > 0:
            reason = (
                f"fan-out takes {hub.tick_time_s * 1e3:.0f} ms a batch: one batch every "
                f"{hub.min_interval_s * 1e3:.0f} ms"
            )
        elif now - hub.last_merge_s <= RATE_WINDOW_S:
            reason = "fell behind its feed: ticks merged into fewer batches"
        return {
            "name": self.config.name,
            "rate_hz": round(recent / window, 2),
            "nominal_rate_hz": hub.batch_hz,
            "degraded": reason is not None,
            "reason": reason,
        }

    # ------------------------------------------------------------------ feed
    async def feed(self) -> None:
        c = self.config
        if c.broker_url:
            await nats_feed(c.broker_url, c.subject_prefix, self.hub.offer)
        else:
            if not c.feed_token:
                raise ValueError("without --broker a gateway needs --feed-secret-file")
            await embedded_feed(c.feed_url(), c.feed_token, self.hub.offer)

    # ------------------------------------------------------------------ viewers
    def process_request(self, connection: Any, request: Any) -> Any:
        """Only ``/api/live`` is served (404 otherwise)."""
        if urlsplit(request.path).path != PATH:
            return connection.respond(HTTPStatus.NOT_FOUND, "not found\n")
        return None

    async def handle(self, conn: Any) -> None:
        headers, path = conn.request.headers, conn.request.path
        if origin_refused(headers, self.allowed):
            await conn.close(CLOSE_FORBIDDEN_ORIGIN, "cross-origin WebSocket refused")
            return
        token = token_of(headers, path)
        if await self.auth.user(token) is None:
            await conn.close(CLOSE_UNAUTHENTICATED, "login required")
            return
        query = {k: v[0] for k, v in parse_qs(urlsplit(path).query).items()}
        sub = subscription_of_query(query)
        client = self.hub.connect(signals_of(sub.signals), sub.format, sub.max_samples_per_s)
        tasks = [
            asyncio.create_task(_send(conn, client)),
            asyncio.create_task(_receive(conn, client)),
            asyncio.create_task(self._recheck(conn, token)),
        ]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            self.hub.disconnect(client)
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            with contextlib.suppress(Exception):
                await conn.close()

    async def _recheck(self, conn: Any, token: str | None) -> None:
        while True:
            await asyncio.sleep(self.config.recheck_s)
            if await self.auth.user(token, fresh=True) is None:
                await conn.close(CLOSE_UNAUTHENTICATED, "logged out")
                return


async def _send(conn: Any, client: LiveClient) -> None:
    while True:
        await conn.send(await client.get())


async def _receive(conn: Any, client: LiveClient) -> None:
    async for text in conn:
        try:
            sub = subscription_of_message(text)
        except ValueError as exc:
            await conn.send(LiveError(type="error", message=str(exc)).model_dump_json())
            continue
        if sub is not None:
            client.subscribe(signals_of(sub.signals), sub.format, sub.max_samples_per_s)


def _not_a_port_probe(record: logging.LogRecord) -> bool:
    """A TCP connect without a request (a health check's probe) is not worth a traceback."""
    return record.getMessage() != "opening handshake failed"


async def run_gateway(config: GatewayConfig, ready: Any = print) -> None:
    """Serve until SIGTERM/SIGINT (or the feed ends with an error)."""
    from websockets.asyncio.server import serve

    logging.getLogger("websockets.server").addFilter(_not_a_port_probe)

    gw = Gateway(config)
    gw.hub.bind(asyncio.get_running_loop())
    stop = asyncio.get_running_loop().create_future()
    for sig in (signal.SIGTERM, signal.SIGINT):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            asyncio.get_running_loop().add_signal_handler(sig, stop.set_result, None)
    feed = asyncio.create_task(gw.feed(), name="live-feed")
    async with serve(
        gw.handle,
        config.host,
        config.port,
        process_request=gw.process_request,
        compression=None,
        max_size=64 * 1024,
        ping_interval=20,
    ) as server:
        port = next(iter(server.sockets)).getsockname()[1]
        source = config.broker_url or config.feed_url()
        ready(f"live gateway {config.name}: ws://{config.host}:{port}{PATH} (feed: {source})")
        await asyncio.wait([stop, feed], return_when=asyncio.FIRST_COMPLETED)
    await gw.auth.close()
    if feed.done():
        await feed  # a refused feed token: PermissionError to the command
    feed.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await feed
