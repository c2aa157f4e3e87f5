"""Where viewers connect (``GET /api/live/endpoints``) and the origins the console's CSP lets
its page connect to.

``HILS_LIVE_GATEWAY_URLS`` (comma separated ws:// URLs) is announced as it is (names
gateway-1, gateway-2, ...); unset, the gateways ``hils serve`` started (``HILS_LIVE_GATEWAYS``
of them from ``HILS_LIVE_GATEWAY_PORT`` on) are announced on the host the request came to
(``ws://<request host>:<port>/api/live``). No gateway: empty ``endpoints``, the browser uses the
fallback, the console's own ``/api/live``.
"""

from __future__ import annotations

from urllib.parse import urlsplit

from hils.app.core.settings import Settings
from hils.app.schemas.live import LiveEndpoint, LiveEndpoints

FALLBACK = "/api/live"


def gateway_name(i: int) -> str:
    """The name of the i-th gateway (from 0): gateway-1, gateway-2, ..."""
    return f"gateway-{i + 1}"


def gateway_ports(settings: Settings) -> list[int]:
    """Ports of the gateways ``hils serve`` starts."""
    return [settings.live_gateway_port + i for i in range(settings.live_gateways)]


def configured_urls(settings: Settings) -> list[str]:
    return [u.strip() for u in settings.live_gateway_urls.split(",") if u.strip()]


def _hostname(host_header: str | None, fallback: str) -> str:
    if not host_header:
        return fallback
    host = urlsplit(f"//{host_header}").hostname or fallback
    return f"[{host}]" if ":" in host else host


def live_endpoints(settings: Settings, host_header: str | None) -> LiveEndpoints:
    urls = configured_urls(settings)
    if not urls:
        host = _hostname(host_header, settings.host)
        urls = [f"ws://{host}:{port}/api/live" for port in gateway_ports(settings)]
    return LiveEndpoints(
        endpoints=[LiveEndpoint(name=gateway_name(i), url=u) for i, u in enumerate(urls)],
        fallback=FALLBACK,
    )


def gateway_csp_sources(settings: Settings) -> list[str]:
    """CSP ``connect-src`` sources of the gateways: the configured URLs' origins, or (the host
    a browser uses is only known per request) any host on the started gateways' ports."""
    urls = configured_urls(settings)
    if urls:
        out = []
        for u in urls:
            p = urlsplit(u)
            out.append(f"{p.scheme}://{p.netloc}")
        return list(dict.fromkeys(out))
    return [f"{scheme}://*:{port}" for port in gateway_ports(settings) for scheme in ("ws", "wss")]
