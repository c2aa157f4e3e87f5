"""viser behind the console's login: its client at ``/viser/``, its WebSocket relayed at ``/viser``.

viser has no authentication (anyone reaching its socket could watch, or click its GUI), so it
listens on 127.0.0.1 only and the browser reaches it through this process:

* ``GET /viser/``: the client build shipped in the installed viser wheel (the same version as
  the server, so the client's ``viser-v<version>`` subprotocol matches), for logged-in users
  only: 401 without a valid token (the ``hils_token`` cookie the login sets, or a bearer header).
* ``WS /viser``: the page's default WebSocket URL (``/viser/`` -> ``ws(s)://host/viser``). The
  token comes from the cookie, a bearer header or ``?token=``; without a valid one the socket is
  accepted and closed at once with code 4401 (so the client sees the code, not a bare HTTP 403).
  Otherwise a transparent relay to ``ws://127.0.0.1:<scene port>``, keeping the subprotocol;
  when either side closes, the other is closed with the same code. A handshake with a foreign
  ``Origin`` is closed with 4403 before it reaches the relay (``hils.app.core.origin_check``).

``mount_viser(app, scene_service, authenticate)``: ``authenticate(token) -> user | None`` (sync,
run in a worker thread, or async). Call it before mounting anything at ``/``, since a mount at
``/`` would shadow these routes.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser
from fastapi import FastAPI, WebSocket
from starlette.concurrency import run_in_threadpool
from starlette.requests import HTTPConnection
from starlette.responses import JSONResponse
from starlette.staticfiles import StaticFiles
from starlette.types import ASGIApp, Receive, Scope, Send
from starlette.websockets import WebSocketDisconnect
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake

log = logging.getLogger("hils.app.scene.viser_relay")

CLIENT_BUILD = Path(viser.__file__).resolve().parent / "client" / "build"
COOKIE_NAME = "hils_token"
CLOSE_UNAUTHENTICATED = 4401
CLOSE_TRY_AGAIN = 1013  # scene not running
CLOSE_UPSTREAM_FAILED = 1011
UPSTREAM_OPEN_TIMEOUT_S = 5.0
MAX_TOKEN_LENGTH = 256

Authenticate = Callable[[str | None], Any]


def connection_token(conn: HTTPConnection, allow_query: bool) -> str | None:
    """Bearer header, else the ``hils_token`` cookie, else (WebSocket only) ``?token=``."""
    auth = conn.headers.get("authorization", "")
    scheme, _, value = auth.partition(" ")
    if scheme.lower() == "bearer" and value.strip():
        return value.strip()
    token = conn.cookies.get(COOKIE_NAME) or (
        conn.query_params.get("token") if allow_query else None
    )
    return token if token and len(token) <= MAX_TOKEN_LENGTH else None


async def check_token(authenticate: Authenticate, token: str | None) -> Any:
    """The user for ``token`` or None; a failing ``authenticate`` counts as not logged in."""
    if not token:
        return None
    try:
        if inspect.iscoroutinefunction(authenticate):
            return await authenticate(token)
        result = await run_in_threadpool(authenticate, token)
        return await result if inspect.isawaitable(result) else result
    except Exception:
        log.exception("authenticate() failed; treating the request as not logged in")
        return None


class LoginRequired:
    """ASGI wrapper: HTTP requests without a valid token get 401, the rest go to ``app``."""

    def __init__(self, app: ASGIApp, authenticate: Authenticate) -> None:
        self.app = app
        self.authenticate = authenticate

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            conn = HTTPConnection(scope)
            if await check_token(self.authenticate, connection_token(conn, False)) is None:
                response = JSONResponse(
                    {"detail": "not logged in (missing, expired or revoked token)"},
                    status_code=401,
                    headers={"WWW-Authenticate": "Bearer", "Cache-Control": "no-store"},
                )
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


def sendable_close_code(code: int | None) -> int:
    """A close code one may send (1005/1006/1015 are only reported, never sent)."""
    if code is None or code == 1005:
        return 1000
    if code in (1004, 1006, 1015) or not 1000 <= code <= 4999:
        return CLOSE_UPSTREAM_FAILED
    return code


def requested_subprotocols(ws: WebSocket) -> list[str]:
    header = ws.headers.get("sec-websocket-protocol", "")
    return [p.strip() for p in header.split(",") if p.strip()]


async def _refuse(ws: WebSocket, protocols: list[str], code: int, reason: str) -> None:
    """Accept (echoing the client's first subprotocol, as browsers require) and close with code."""
    await ws.accept(subprotocol=protocols[0] if protocols else None)
    await ws.close(code=code, reason=reason)


async def relay(ws: WebSocket, port: int, protocols: list[str]) -> None:
    """Pipe frames both ways between ``ws`` and viser on 127.0.0.1:``port`` until one closes."""
    try:
        upstream = await connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=protocols or None,  # type: ignore[arg-type]
            max_size=None,
            compression=None,
            open_timeout=UPSTREAM_OPEN_TIMEOUT_S,
            proxy=None,
        )
    except (OSError, InvalidHandshake, TimeoutError) as exc:
        log.warning("viser relay: cannot reach 127.0.0.1:%d: %s", port, exc)
        await _refuse(ws, protocols, CLOSE_UPSTREAM_FAILED, "3D scene unreachable")
        return
    close_code = 1000
    async with upstream:
        await ws.accept(subprotocol=upstream.subprotocol)

        async def client_to_viser() -> None:
            nonlocal close_code
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    close_code = int(msg.get("code") or 1000)
                    return
                data = msg.get("bytes")
                await upstream.send(data if data is not None else msg.get("text") or "")

        async def viser_to_client() -> None:
            nonlocal close_code
            try:
                async for m in upstream:
                    if isinstance(m, bytes):
                        await ws.send_bytes(m)
                    else:
                        await ws.send_text(m)
            except ConnectionClosed:
                pass
            close_code = upstream.close_code or 1000

        tasks = [asyncio.create_task(client_to_viser()), asyncio.create_task(viser_to_client())]
        done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        for t in pending:
            t.cancel()
        for t in done:
            err = t.exception()
            if err is not None and not isinstance(err, WebSocketDisconnect | ConnectionClosed):
                log.warning("viser relay: %r", err)
    if tasks[1] in done:  # viser closed first: pass its code on to the browser
        with contextlib.suppress(RuntimeError):  # the browser may have left meanwhile
            await ws.close(code=sendable_close_code(close_code))


def mount_viser(
    app: FastAPI, scene_service: Any | None, authenticate: Authenticate, path: str = "/viser"
) -> None:
    """Serve the viser client at ``{path}/`` and relay its WebSocket at ``{path}``, both behind
    ``authenticate``. The relay asks the scene (``hils.app.scene.scene.SceneService``) for its port
    at each connection: ``app.state.scene`` when set (the lifespan creates it), else
    ``scene_service`` (which is also stored as ``app.state.scene`` when given)."""
    if not (CLIENT_BUILD / "index.html").is_file():
        raise RuntimeError(f"viser client build missing at {CLIENT_BUILD} (broken viser install)")
    if scene_service is not None:
        app.state.scene = scene_service

    async def viser_websocket(ws: WebSocket) -> None:
        protocols = requested_subprotocols(ws)
        user = await check_token(authenticate, connection_token(ws, True))
        if user is None:
            await _refuse(ws, protocols, CLOSE_UNAUTHENTICATED, "login required")
            return
        scene = getattr(ws.app.state, "scene", None) or scene_service
        port = scene.port if scene is not None else 0
        if not port:
            await _refuse(ws, protocols, CLOSE_TRY_AGAIN, "3D scene not running")
            return
        await relay(ws, port, protocols)

    app.add_api_websocket_route(path, viser_websocket, name="viser_websocket")
    static = StaticFiles(directory=CLIENT_BUILD, html=True)
    app.mount(path, LoginRequired(static, authenticate), name="viser")
