"""A gateway's login and Origin checks, the console's rules (``routes/live.py``,
``core/origin_check.py``) for a process that has no database.

The token comes from the ``hils_token`` cookie, an ``Authorization: Bearer`` header or
``?token=``; it is valid while the console says so: ``GET {console}/api/auth/me`` with it as the
bearer token answers 200 (``ConsoleAuth.user``: the answer is cached at most ``CACHE_S``, so a
reload storm costs the console one request per token and 10 s). A connected viewer's token is
checked again every ``RECHECK_S`` (a logged-out token is then closed with 4401).

A handshake with an ``Origin`` header (a browser's) must come from one of ``allowed_origins``
(default: the console's own URL), else it is closed with 4403; a bearer header exempts it
(a page cannot set one), as on the console.
"""

from __future__ import annotations

import time
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

import httpx

from hils.app.core.deps import COOKIE_NAME
from hils.app.core.origin_check import normalize_origin

CACHE_S = 10.0  # a token's answer is reused this long [s]
RECHECK_S = 60.0  # a connected viewer's token is checked again this often [s]
CONSOLE_TIMEOUT_S = 5.0


def token_of(headers: Any, path: str) -> str | None:
    """The viewer's token: header, cookie, or ``?token=`` (the console's order)."""
    scheme, _, value = (headers.get("Authorization") or "").partition(" ")
    if scheme.lower() == "bearer" and value.strip():
        return value.strip()
    cookie = SimpleCookie()
    try:
        cookie.load(headers.get("Cookie") or "")
    except Exception:  # a malformed cookie header: no cookie
        cookie = SimpleCookie()
    if COOKIE_NAME in cookie and cookie[COOKIE_NAME].value:
        return cookie[COOKIE_NAME].value
    values = parse_qs(urlsplit(path).query).get("token")
    return values[0] if values else None


def origin_refused(headers: Any, allowed: frozenset[str]) -> bool:
    """A browser handshake (it has an Origin) from an origin that is not allowed."""
    origin = headers.get("Origin")
    if origin is None:
        return False
    scheme, _, value = (headers.get("Authorization") or "").partition(" ")
    if scheme.lower() == "bearer" and value.strip():
        return False
    return normalize_origin(origin) not in allowed


class ConsoleAuth:
    """Tokens checked against the console, answers cached ``CACHE_S``."""

    def __init__(self, console_url: str, cache_s: float = CACHE_S) -> None:
        self.me_url = console_url.rstrip("/") + "/api/auth/me"
        self.cache_s = cache_s
        self._cache: dict[str, tuple[float, dict[str, Any] | None]] = {}
        self._client: httpx.AsyncClient | None = None
        self.requests = 0  # requests sent to the console

    async def user(self, token: str | None, fresh: bool = False) -> dict[str, Any] | None:
        """The console's user of ``token`` (None: not a valid token, or the console is down)."""
        if not token:
            return None
        now = time.monotonic()
        hit = self._cache.get(token)
        if hit is not None and not fresh and now - hit[0] < self.cache_s:
            return hit[1]
        if self._client is None:
            self._client = httpx.AsyncClient(timeout=CONSOLE_TIMEOUT_S)
        self.requests += 1
        try:
            r = await self._client.get(self.me_url, headers={"Authorization": f"Bearer {token}"})
            user = r.json() if r.status_code == 200 else None
        except (httpx.HTTPError, ValueError):
            user = None  # the console is down: nobody new gets in (cached answers stay)
            if hit is not None:
                return hit[1]
        if len(self._cache) > 10_000:  # stale entries of tokens seen once
            self._cache = {k: v for k, v in self._cache.items() if now - v[0] < self.cache_s}
        self._cache[token] = (now, user)
        return user

    async def close(self) -> None:
        if self._client is not None:
            await self._client.aclose()
