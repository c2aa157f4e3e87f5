"""WebSocket /api/live: run state, health, alarms and sample batches of the HILS run.

Login required like everything else: the token comes from the ``hils_token`` cookie (what a
browser sends), an ``Authorization: Bearer`` header, or ``?token=``. Without a valid one the
socket is accepted and closed at once with code 4401. Any role may watch. A handshake whose
``Origin`` is not the console's (a page of another site or port riding on the cookie) never
gets here: ``hils.app.core.origin_check.OriginCheck`` closes it with code 4403.

Messages are JSON text, described in ``hils.app.runs.live`` (hello, run, state, batch, run_ended,
resync) and declared in ``hils.app.schemas.live``. The client may send
``{"type": "subscribe", "signals": ["time_s", ...]}`` (``LiveSubscribe``: or ``["*"]`` for
every column, or null for the defaults) at any time; ``?signals=a,b`` on the URL does the same
at connection. A message that is not JSON, or a subscribe that is not a ``LiveSubscribe``, is
answered with a ``LiveError``; other messages are ignored.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from typing import Any

from fastapi import APIRouter, WebSocket
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool

from hils.app.core.deps import token_from_websocket, user_from_token
from hils.app.runs.live import LiveClient

from ..schemas.live import LiveError, LiveSubscribe

router = APIRouter(tags=["live"])
CLOSE_UNAUTHENTICATED = 4401
CLOSE_UNAVAILABLE = 1013  # try again later: no run manager
MAX_CLIENT_MESSAGE = 64 * 1024
MAX_SIGNALS = 200


def _username(ws: WebSocket) -> str | None:
    with ws.app.state.session_factory() as db:
        user = user_from_token(db, token_from_websocket(ws))
        return user.username if user is not None else None


def _signals(value: Any) -> list[str] | None:
    if value is None:
        return None
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ValueError("signals must be a list of names")
    return value[:MAX_SIGNALS]


async def _send(ws: WebSocket, client: LiveClient) -> None:
    while True:
        await ws.send_text(await client.get())


async def _receive(ws: WebSocket, client: LiveClient) -> None:
    while True:
        text = await ws.receive_text()
        if len(text) > MAX_CLIENT_MESSAGE:
            continue
        try:
            msg = json.loads(text)
            if isinstance(msg, dict) and msg.get("type") == "subscribe":
                client.subscribe(_signals(LiveSubscribe.model_validate(msg).signals))
        except ValidationError as exc:
            where = ".".join(str(p) for p in exc.errors()[0]["loc"])
            await _error(ws, f"subscribe: {where}: {exc.errors()[0]['msg']}")
        except ValueError as exc:
            await _error(ws, str(exc))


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
    try:
        signals = _signals(ws.query_params.get("signals"))
    except ValueError:
        signals = None
    client = manager.hub.connect(signals)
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


def _retrieve(task: asyncio.Task[None]) -> None:
    if not task.cancelled():
        task.exception()
