"""WebSocket /api/live: run state, health, alarms and sample batches of the HILS run.

Login required like everything else: the token comes from the ``hils_token`` cookie (what a
browser sends), an ``Authorization: Bearer`` header, or ``?token=``. Without a valid one the
socket is accepted and closed at once with code 4401. Any role may watch. A handshake whose
``Origin`` is not the console's (a page of another site or port riding on the cookie) never
gets here: ``hils.app.core.origin_check.OriginCheck`` closes it with code 4403.

Messages are described in ``hils.app.live`` (publisher, hub, frames: hello, run, state, batch,
run_ended, resync) and declared in ``hils.app.schemas.live``; control messages are JSON text,
batches JSON text or binary frames (``hils.app.live.frames``). The client may send
``{"type": "subscribe", "signals": [...] | null | ["*"], "format": "json" | "binary",
"max_samples_per_s": number | null}`` (``LiveSubscribe``) at any time;
``?signals=a,b&format=binary&max_samples_per_s=120`` on the URL does the same at connection. A
message that is not JSON, or a subscribe that is not a ``LiveSubscribe``, is answered with a
``LiveError``; other messages are ignored.

``/api/live/feed``: the embedded feed of local gateway processes (``hils.app.live.feeds``):
loopback clients only (others: 4403), ``Authorization: Bearer <the feed secret file's token>``
(others: 4401); every item of the publisher, ticks as binary frames, the rest JSON text.

``GET /api/live/endpoints`` (any logged-in user): the gateway processes a browser may connect
its live view to (``LiveEndpoints``; empty: this socket).
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress

from fastapi import APIRouter, Request, WebSocket
from starlette.concurrency import run_in_threadpool

from hils.app.core.deps import ViewerUser, token_from_websocket, user_from_token
from hils.app.live.endpoints import live_endpoints
from hils.app.live.feeds import LoopSink
from hils.app.live.hub import LiveClient
from hils.app.live.subscription import signals_of, subscription_of_message, subscription_of_query

from ..schemas.live import LiveEndpoints, LiveError

router = APIRouter(tags=["live"])
CLOSE_UNAUTHENTICATED = 4401
CLOSE_FORBIDDEN = 4403
CLOSE_UNAVAILABLE = 1013  # try again later: no run manager


def _username(ws: WebSocket) -> str | None:
    with ws.app.state.session_factory() as db:
        user = user_from_token(db, token_from_websocket(ws))
        return user.username if user is not None else None


async def _send(ws: WebSocket, client: LiveClient) -> None:
    while True:
        msg = await client.get()
        if isinstance(msg, bytes):
            await ws.send_bytes(msg)
        else:
            await ws.send_text(msg)


async def _receive(ws: WebSocket, client: LiveClient) -> None:
    while True:
        msg = await ws.receive()
        if msg["type"] == "websocket.disconnect":
            return
        text = msg.get("text") if msg.get("text") is not None else msg.get("bytes")
        if text is None:
            continue
        try:
            sub = subscription_of_message(text)
        except ValueError as exc:
            await _error(ws, str(exc))
            continue
        if sub is not None:
            client.subscribe(signals_of(sub.signals), sub.format, sub.max_samples_per_s)


async def _error(ws: WebSocket, message: str) -> None:
    await ws.send_text(LiveError(type="error", message=message).model_dump_json())


@router.websocket("/api/live")
async def live(ws: WebSocket) -> None:
    username = await run_in_threadpool(_username, ws)
    await ws.accept()
    if username is None:
        await ws.close(code=CLOSE_UNAUTHENTICATED, reason="login required")
        return
    manager = getattr(ws.app.state, "run_manager", None)
    if manager is None:
        await ws.close(code=CLOSE_UNAVAILABLE, reason="run manager not running")
        return
    sub = subscription_of_query(ws.query_params)
    client = manager.hub.connect(signals_of(sub.signals), sub.format, sub.max_samples_per_s)
    tasks = [
        asyncio.create_task(_send(ws, client)),
        asyncio.create_task(_receive(ws, client)),
    ]
    for t in tasks:  # a viewer that went away is not an error: retrieve and drop it
        t.add_done_callback(_retrieve)
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        manager.hub.disconnect(client)
        for t in tasks:
            t.cancel()
        await asyncio.wait(tasks)  # not gather: a cancellation from outside must propagate as is
        with contextlib.suppress(Exception):
            await ws.close()


def _loopback(ws: WebSocket) -> bool:
    host = ws.client.host if ws.client is not None else ""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host in ("localhost", "testclient")  # starlette's TestClient


def _feed_token_ok(ws: WebSocket) -> bool:
    expected: str | None = getattr(ws.app.state, "live_feed_token", None)
    scheme, _, given = ws.headers.get("authorization", "").partition(" ")
    if not expected or scheme.lower() != "bearer":
        return False
    return hmac.compare_digest(given.strip().encode(), expected.encode())


@router.websocket("/api/live/feed")
async def live_feed(ws: WebSocket) -> None:
    await ws.accept()
    if not _loopback(ws):
        await ws.close(code=CLOSE_FORBIDDEN, reason="the live feed is for local gateways")
        return
    if not _feed_token_ok(ws):
        await ws.close(code=CLOSE_UNAUTHENTICATED, reason="feed token required")
        return
    manager = getattr(ws.app.state, "run_manager", None)
    if manager is None:
        await ws.close(code=CLOSE_UNAVAILABLE, reason="run manager not running")
        return
    sink = LoopSink(asyncio.get_running_loop())
    manager.hub.add_sink(sink)
    receiver = asyncio.create_task(_drain_incoming(ws))
    receiver.add_done_callback(_retrieve)
    try:
        while not receiver.done():
            getter = asyncio.ensure_future(sink.get())
            await asyncio.wait([getter, receiver], return_when=asyncio.FIRST_COMPLETED)
            if not getter.done():
                getter.cancel()
                break
            for kind, payload in getter.result():
                if kind == "tick":
                    await ws.send_bytes(payload.frame())
                else:
                    await ws.send_text(payload)
    finally:
        manager.hub.remove_sink(sink)
        receiver.cancel()
        with contextlib.suppress(Exception):
            await ws.close()


async def _drain_incoming(ws: WebSocket) -> None:
    """Until the gateway goes away (it sends nothing the feed reads)."""
    while True:
        msg = await ws.receive()
        if msg["type"] == "websocket.disconnect":
            return


@router.get("/api/live/endpoints", response_model=LiveEndpoints)
def endpoints(request: Request, _user: ViewerUser) -> LiveEndpoints:
    """Where viewers connect: the gateways (one at random, then the next on close or failure,
    last the fallback, this console's own ``/api/live``)."""
    return live_endpoints(request.app.state.settings, request.headers.get("host"))


def _retrieve(task: asyncio.Task[None]) -> None:
    if not task.cancelled():
        task.exception()
