"""The request body limit: a pure ASGI middleware, so nothing is read past the limit.

* A declared ``Content-Length`` above the limit: **413** at once, before one byte of the body
  is read (the connection is then closed by the server, the rest never read).
* A body without a length (``Transfer-Encoding: chunked``) or longer than it declared: the
  bytes are counted as the application receives them, and the first chunk past the limit
  raises ``BodyTooLarge`` (an ``HTTPException(413)``, which FastAPI's body reading passes on
  unchanged), so the request ends with 413 and the rest is never read.
* A ``Content-Length`` that is not a non-negative integer: **400**.

The limit is ``Settings.max_body_bytes`` (1 MiB by default: the largest body the console takes
today, a campaign document, is a few kB). ``BodyLimit(app, max_bytes, per_path={prefix:
bytes}, exact_paths={path: bytes})`` gives larger limits to routes that need them: the upload
of a measured log, ``POST /api/cycle-imports`` (``Settings.max_import_bytes``, exactly that
path: its ``/preview`` and ``/save`` keep the default).
Errors name the field like every 4xx (``{"detail": [{"field": "body", ...}]}``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

MIB = 1024 * 1024


def _detail(reason: str, kind: str) -> list[dict[str, object]]:
    return [{"loc": ["body"], "field": "body", "msg": reason, "type": kind}]


DEFAULT_SETTING = "HILS_MAX_BODY_BYTES"
EXACT_PATH_SETTING = "HILS_MAX_IMPORT_BYTES"  # the one exact path today: the log upload


def too_large_reason(
    max_bytes: int, declared: int | None = None, setting: str = DEFAULT_SETTING
) -> str:
    got = f"{declared:,} bytes declared" if declared is not None else "more"
    return f"request body too large ({got}; the limit is {max_bytes:,} bytes, setting {setting})"


class BodyTooLarge(HTTPException):
    """Raised from ``receive`` when a streamed body passes the limit (answered 413)."""

    def __init__(self, max_bytes: int, setting: str = DEFAULT_SETTING) -> None:
        super().__init__(413, _detail(too_large_reason(max_bytes, None, setting), "body_too_large"))  # type: ignore[arg-type]


class BodyLimit:
    """ASGI middleware: at most ``max_bytes`` of request body (``per_path`` by path prefix)."""

    def __init__(
        self,
        app: ASGIApp,
        max_bytes: int,
        per_path: Mapping[str, int] | None = None,
        exact_paths: Mapping[str, int] | None = None,
    ) -> None:
        if max_bytes < 1:
            raise ValueError(f"max_bytes must be positive (got {max_bytes})")
        self.app = app
        self.max_bytes = max_bytes
        # longest prefix first, so /api/x/upload beats /api/x
        self.per_path = sorted((per_path or {}).items(), key=lambda kv: -len(kv[0]))
        self.exact_paths = dict(exact_paths or {})

    def limit_for(self, path: str) -> int:
        if path in self.exact_paths:
            return self.exact_paths[path]
        for prefix, limit in self.per_path:
            if path.startswith(prefix):
                return limit
        return self.max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path = scope.get("path", "")
        limit = self.limit_for(path)
        setting = EXACT_PATH_SETTING if path in self.exact_paths else DEFAULT_SETTING
        declared = None
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    declared = int(value)
                    if declared < 0:
                        raise ValueError
                except ValueError:
                    await _answer(send, 400, "Content-Length is not a byte count", "bad_length")
                    return
        if declared is not None and declared > limit:
            await _answer(send, 413, too_large_reason(limit, declared, setting), "body_too_large")
            return
        received = 0
        started = False

        async def limited_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit, setting)
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except BodyTooLarge:
            # the application let it through (a raw ASGI route): answer here if still possible
            if started:
                raise
            await _answer(send, 413, too_large_reason(limit, None, setting), "body_too_large")


async def _answer(send: Send, status: int, reason: str, kind: str) -> None:
    body = json.dumps({"detail": _detail(reason, kind)}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"connection", b"close"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})
