"""Security headers on every HTTP response: CSP, framing, sniffing, referrer, opener.

Every response gets::

    X-Content-Type-Options: nosniff
    X-Frame-Options: SAMEORIGIN          (the console frames /viser/; nobody else frames it)
    Referrer-Policy: same-origin
    Cross-Origin-Opener-Policy: same-origin
    Content-Security-Policy: <CONSOLE_CSP, or VISER_CSP under /viser>

``CONSOLE_CSP`` is what the built console (Vite + Preact + uPlot, ``frontend/dist``) needs, as
measured in Chromium (``tests/e2e/test_csp_e2e.py``): its own scripts, styles, images (the
favicon is a ``data:`` SVG), its ``fetch``/WebSocket to the same origin, the /viser/ iframe::

    default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:;
    font-src 'self'; connect-src 'self'; frame-src 'self'; worker-src 'self';
    object-src 'none'; base-uri 'self'; form-action 'self'; frame-ancestors 'self'

(inline styles set from script, as Preact and uPlot do, go through the CSSOM and need no
``'unsafe-inline'``; CSP 3's ``'self'`` covers ``ws:``/``wss:`` to the same host and port).

``VISER_CSP`` is the minimum the viser 1.1 client needs, measured the same way, item by item:

* ``script-src 'self' 'sha256-<loader>' 'sha256-<application>'``: its two inline scripts by
  hash (``hils.app.scene.viser_csp``), so no other inline script runs;
* ``'wasm-unsafe-eval'``: the loader decompresses the application with a zstd WebAssembly
  module, and the splat sorter is WebAssembly too;
* ``'unsafe-eval'``: the sorter's Emscripten bindings (embind) build functions with
  ``Function(...)`` at start; without it the client throws at start;
* ``style-src 'self' 'unsafe-inline'``: Mantine/emotion insert ``<style>`` elements whose text
  is generated at run time (no hash can list them);
* ``img-src``/``font-src`` ``data: blob:`` (textures and fonts decoded in the page),
  ``connect-src 'self' data:`` (the sorter fetches its ``data:application/wasm`` module),
  ``worker-src 'self' blob: data:`` (the sorter worker starts from a ``blob:`` URL, falling
  back to ``data:``).

If the installed viser's page does not have the shape ``viser_csp`` unpacks, the script hashes
cannot be computed and ``VISER_CSP`` falls back to ``'unsafe-inline'`` scripts (logged once as
a warning); a test pins the hashed form for the pinned viser version.

Headers a response already carries are left as they are: a route may answer with a policy of
its own (the test report page, ``REPORT_CSP`` in ``app/routes/run_reports.py``: its inline
style and SVG, no script). ``SecurityHeaders`` wraps the whole
application (``create_app`` puts it outside Starlette's error middleware, so even a 500 has
them).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from hils.app.scene.viser_csp import viser_script_hashes_of

log = logging.getLogger("hils.app")

CONSOLE_CSP = "; ".join(
    [
        "default-src 'self'",
        "script-src 'self'",
        "style-src 'self'",
        "img-src 'self' data:",
        "font-src 'self'",
        "connect-src 'self'",
        "frame-src 'self'",
        "worker-src 'self'",
        "object-src 'none'",
        "base-uri 'self'",
        "form-action 'self'",
        "frame-ancestors 'self'",
    ]
)


def console_csp_connecting_to(sources: Iterable[str]) -> str:
    """``CONSOLE_CSP`` whose ``connect-src`` also allows ``sources`` (the live gateways' origins,
    ``hils.app.live.endpoints.gateway_csp_sources``); no sources: ``CONSOLE_CSP``."""
    extra = [s for s in sources if s]
    if not extra:
        return CONSOLE_CSP
    return CONSOLE_CSP.replace("connect-src 'self'", " ".join(["connect-src 'self'", *extra]))


def viser_csp(script_sources: Iterable[str]) -> str:
    """The /viser/ policy with these script sources (hashes, or ``'unsafe-inline'``)."""
    return "; ".join(
        [
            "default-src 'self'",
            " ".join(["script-src 'self'", *script_sources, "'wasm-unsafe-eval'", "'unsafe-eval'"]),
            "style-src 'self' 'unsafe-inline'",
            "img-src 'self' data: blob:",
            "font-src 'self' data: blob:",
            "connect-src 'self' data:",
            "worker-src 'self' blob: data:",
            "object-src 'none'",
            "base-uri 'self'",
            "form-action 'self'",
            "frame-ancestors 'self'",
        ]
    )


def viser_csp_for(index_html: Path) -> str:
    """``viser_csp`` with the script hashes of that client page (``'unsafe-inline'`` if the
    page cannot be unpacked, with a warning)."""
    try:
        return viser_csp(viser_script_hashes_of(index_html))
    except (OSError, ValueError, KeyError) as exc:
        log.warning(
            "viser client at %s: cannot hash its scripts (%s); /viser/ allows inline scripts",
            index_html,
            exc,
        )
        return viser_csp(["'unsafe-inline'"])


BASE_HEADERS: tuple[tuple[bytes, bytes], ...] = (
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"SAMEORIGIN"),
    (b"referrer-policy", b"same-origin"),
    (b"cross-origin-opener-policy", b"same-origin"),
)


class SecurityHeaders:
    """ASGI middleware adding the headers above (``CSP`` by path: ``viser_prefix`` or not)."""

    def __init__(
        self,
        app: ASGIApp,
        console_csp: str = CONSOLE_CSP,
        viser_csp_value: str | None = None,
        viser_prefix: str = "/viser",
    ) -> None:
        self.app = app
        self.console_csp = console_csp.encode("latin-1")
        self.viser_csp = (viser_csp_value or console_csp).encode("latin-1")
        self.viser_prefix = viser_prefix.rstrip("/")

    def csp_for(self, path: str) -> bytes:
        p = self.viser_prefix
        return self.viser_csp if path == p or path.startswith(p + "/") else self.console_csp

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        csp = self.csp_for(scope.get("path", ""))

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                present = {k.lower() for k, _ in headers}
                for name, value in (*BASE_HEADERS, (b"content-security-policy", csp)):
                    if name not in present:
                        headers.append((name, value))
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, send_with_headers)
