"""Cross-site request forgery and cross-site WebSocket hijacking: the ``Origin`` check.

The session cookie ``hils_token`` is ``SameSite=Strict``, but "same site" ignores the port: a
page served from any other port of the console's host counts as the same site, and its
``fetch(..., {credentials: "include"})`` or ``<form method=post>`` would carry the operator's
cookie. So every *unsafe* request (POST, PUT, PATCH, DELETE) that is not authenticated by an
``Authorization: Bearer`` header must show where it comes from:

* an ``Origin`` header that equals the console's own origin (the request's scheme and ``Host``)
  or one of ``Settings.allowed_origins`` (a reverse proxy's public origin): allowed;
* any other ``Origin`` (another port, another host, ``null``): **403**, cookie or not (a
  browser never sends a foreign Origin for the console's own pages);
* no ``Origin`` but a ``Referer``: the same test on the Referer's scheme://host:port;
* neither, with the cookie: **403** (every current browser sends Origin on such requests; one
  that sends neither cannot be told apart from a forged request);
* neither, without the cookie: allowed (scripts; they authenticate by the bearer header).

Bearer requests are exempt: a page of another origin cannot set that header on a cross-origin
request without a CORS preflight, and the console answers no preflight. GET and HEAD change
nothing on this server and are not checked.

WebSocket handshakes (``/api/live``, the viser relay ``/viser``): browsers send cookies on
cross-origin WebSockets and always send ``Origin`` (RFC 6455, 4.1), so a handshake whose Origin
is not the console's is accepted and closed at once with code **4403** (the page sees the code;
the first requested subprotocol is echoed, as browsers require). A handshake without Origin is
not from a browser and goes on to the route's own login check.

Origins compare as ``scheme://host:port`` with the host in lower case and the default port
(80, 443) left out; ``ws``/``wss`` count as ``http``/``https``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.requests import cookie_parser
from starlette.types import ASGIApp, Receive, Scope, Send

from hils.app.core.deps import COOKIE_NAME

UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
DEFAULT_PORTS = {"http": 80, "https": 443}
WS_SCHEMES = {"ws": "http", "wss": "https"}
CLOSE_FORBIDDEN_ORIGIN = 4403
MAX_ORIGIN_LENGTH = 2048


def normalize_origin(text: str | None) -> str | None:
    """``scheme://host[:port]`` of an origin or URL (lower-case host, default port dropped);
    None for anything else (``null``, another scheme, a malformed port)."""
    if not text or len(text) > MAX_ORIGIN_LENGTH:
        return None
    try:
        parts = urlsplit(text.strip())
        port = parts.port
    except ValueError:
        return None
    scheme = WS_SCHEMES.get(parts.scheme.lower(), parts.scheme.lower())
    host = parts.hostname
    if scheme not in DEFAULT_PORTS or not host:
        return None
    host = f"[{host}]" if ":" in host else host
    if port is None or port == DEFAULT_PORTS[scheme]:
        return f"{scheme}://{host}"
    return f"{scheme}://{host}:{port}"


def parse_allowed_origins(value: str | Iterable[str]) -> tuple[str, ...]:
    """The normalized origins of a comma-separated setting; ValueError names a bad entry."""
    items = value.split(",") if isinstance(value, str) else list(value)
    out = []
    for item in (i.strip() for i in items):
        if not item:
            continue
        origin = normalize_origin(item)
        if origin is None:
            raise ValueError(f"not an http(s) origin: {item!r} (write scheme://host[:port])")
        out.append(origin)
    return tuple(out)


def _headers(scope: Scope) -> dict[str, str]:
    """The request headers (last value wins; names lower-case)."""
    return {k.decode("latin-1"): v.decode("latin-1") for k, v in scope.get("headers", [])}


def has_bearer(headers: dict[str, str]) -> bool:
    """True when ``Authorization: Bearer <token>`` authenticates the request (``deps``'s rule)."""
    scheme, _, value = headers.get("authorization", "").partition(" ")
    return scheme.lower() == "bearer" and bool(value.strip())


def own_origin(scope: Scope, headers: dict[str, str]) -> str | None:
    """The console's origin as this request reached it: its scheme and ``Host`` header."""
    scheme = WS_SCHEMES.get(scope.get("scheme", "http"), scope.get("scheme", "http"))
    host = headers.get("host")
    if not host:
        server = scope.get("server")
        if not server:
            return None
        host = f"{server[0]}:{server[1]}"
    return normalize_origin(f"{scheme}://{host}")


class OriginCheck:
    """ASGI middleware refusing forged cross-origin requests (the rules in the module doc)."""

    def __init__(self, app: ASGIApp, allowed_origins: Iterable[str] = ()) -> None:
        self.app = app
        self.allowed = frozenset(parse_allowed_origins(allowed_origins))

    def _allowed(self, origin: str | None, scope: Scope, headers: dict[str, str]) -> bool:
        if origin is None:
            return False
        return origin == own_origin(scope, headers) or origin in self.allowed

    def http_refusal(self, scope: Scope) -> str | None:
        """Why this HTTP request is refused, or None."""
        if scope.get("method", "GET").upper() not in UNSAFE_METHODS:
            return None
        headers = _headers(scope)
        if has_bearer(headers):
            return None
        own = own_origin(scope, headers) or "unknown"
        for name in ("origin", "referer"):
            if name in headers:
                if self._allowed(normalize_origin(headers[name]), scope, headers):
                    return None
                shown = headers[name][:200]
                return (
                    f"cross-origin request refused: the {name.capitalize()} header ({shown}) "
                    f"is not this console's origin ({own})"
                )
        if COOKIE_NAME in cookie_parser(headers.get("cookie", "")):
            return (
                "request with the session cookie but without an Origin or Referer header "
                "refused (possible cross-site request forgery); scripts send "
                "'Authorization: Bearer <token>' instead"
            )
        return None

    def websocket_refusal(self, scope: Scope) -> str | None:
        headers = _headers(scope)
        if "origin" not in headers or has_bearer(headers):
            return None
        if self._allowed(normalize_origin(headers["origin"]), scope, headers):
            return None
        return "cross-origin WebSocket refused: Origin is not this console's"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            why = self.http_refusal(scope)
            if why is not None:
                await _forbidden(send, why)
                return
        elif scope["type"] == "websocket":
            why = self.websocket_refusal(scope)
            if why is not None:
                await _close_websocket(scope, receive, send, why)
                return
        await self.app(scope, receive, send)


async def _forbidden(send: Send, why: str) -> None:
    body = json.dumps({"detail": why}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": 403,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"cache-control", b"no-store"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


async def _close_websocket(scope: Scope, receive: Receive, send: Send, why: str) -> None:
    message = await receive()
    if message["type"] != "websocket.connect":
        return
    protocols = [p for p in scope.get("subprotocols", []) if p]
    accept = {"type": "websocket.accept", "subprotocol": protocols[0] if protocols else None}
    await send(accept)
    await send({"type": "websocket.close", "code": CLOSE_FORBIDDEN_ORIGIN, "reason": why[:120]})
