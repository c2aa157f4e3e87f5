"""Web hardening, replayed from the attacker's probe: cookie CSRF from another port of the same
host (finding 4), cross-site WebSocket hijacking, and the security headers (finding 6).

Login throttling is in test_security_login.py, the body limit, document bounds and NUL in
test_security_limits.py; the CSRF case in real Chromium in tests/e2e/test_csrf_e2e.py.
"""

from __future__ import annotations

import base64
import hashlib
import re

import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError
from sqlalchemy import select
from starlette.websockets import WebSocketDisconnect

from hils.app.core.deps import COOKIE_NAME
from hils.app.core.origin_check import CLOSE_FORBIDDEN_ORIGIN, normalize_origin
from hils.app.core.security_headers import CONSOLE_CSP
from hils.app.core.settings import Settings
from hils.app.core.tables import AuditLog, Run
from hils.app.main import create_app
from hils.app.scene.viser_csp import viser_script_hashes
from hils.app.scene.viser_relay import CLIENT_BUILD

from .conftest import ADMIN_PASSWORD
from .runs_support import campaign_ids

OWN = "http://testserver"  # TestClient's base URL: the console's own origin (Host: testserver)
OTHER_PORT = "http://testserver:8081"  # another port of the same host: "same site"
FORGED = [
    {"Origin": OTHER_PORT},
    {"Origin": "http://evil.example"},
    {"Origin": "null"},  # sandboxed frames, some redirects
    {"Referer": f"{OTHER_PORT}/attack.html"},  # no Origin, a foreign Referer
    {},  # neither: cannot be told apart from a forged request
]


@pytest.fixture
def db_url(tmp_path):
    """These checks sit in front of the database: SQLite only (NUL runs on both)."""
    return f"sqlite:///{tmp_path / 'hils-test.db'}"


def _cookie(client: TestClient, headers: dict[str, str]) -> None:
    """Authenticate ``client`` by the session cookie only, as a browser does."""
    client.cookies.set(COOKIE_NAME, headers["Authorization"].split()[1])


def _audit(client: TestClient, action: str) -> list[AuditLog]:
    with client.app.state.session_factory() as db:
        return list(db.scalars(select(AuditLog).where(AuditLog.action == action)))


def _runs(client: TestClient) -> int:
    with client.app.state.session_factory() as db:
        return len(list(db.scalars(select(Run))))


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("http://127.0.0.1:8000", "http://127.0.0.1:8000"),
        ("HTTP://LocalHost:80/", "http://localhost"),
        ("https://hils.example.org:443/a?b", "https://hils.example.org"),
        ("ws://127.0.0.1:8000/api/live", "http://127.0.0.1:8000"),
        ("http://[::1]:8000", "http://[::1]:8000"),
        ("null", None),
        ("file:///etc/passwd", None),
        ("http://127.0.0.1:99999", None),
        ("", None),
    ],
)
def test_origins_compare_as_scheme_host_port(text, expected):
    assert normalize_origin(text) == expected


def test_cookie_posts_from_another_origin_are_refused_and_nothing_is_done(client, login):
    op = login(client, "operator")
    cid = campaign_ids(client, op)["demo-hils"]
    _cookie(client, op)
    for headers in FORGED:
        for path in ("/api/estop", f"/api/campaigns/{cid}/runs", "/api/auth/logout"):
            r = client.post(path, headers=headers)
            assert r.status_code == 403, (path, headers, r.text)
            detail = r.json()["detail"]
            assert "Origin" in detail or "Referer" in detail, detail
    r = client.delete(f"/api/campaigns/{cid}", headers={"Origin": OTHER_PORT})
    assert r.status_code == 403
    client.cookies.clear()
    assert _audit(client, "run.estop") == [] and _runs(client) == 0
    assert client.get(f"/api/campaigns/{cid}", headers=op).status_code == 200  # not deleted
    assert client.get("/api/auth/me", headers=op).status_code == 200  # not logged out


def test_cookie_posts_from_the_console_itself_go_through(client, login):
    op = login(client, "operator")
    _cookie(client, op)
    for headers in (
        {"Origin": OWN},
        {"Origin": "HTTP://TestServer:80"},  # the same origin, written otherwise
        {"Referer": f"{OWN}/console"},  # no Origin, our own Referer
    ):
        r = client.post("/api/estop", headers=headers)
        assert r.status_code == 200, (headers, r.text)
    assert len(_audit(client, "run.estop")) == 3
    r = client.post("/api/auth/logout", headers={"Origin": OWN})  # the console's logout
    assert r.status_code == 204
    client.cookies.clear()
    assert client.get("/api/auth/me", headers=op).status_code == 401


def test_bearer_requests_are_not_subject_to_the_origin_check(client, login):
    op = login(client, "operator")
    assert client.post("/api/estop", headers=op).status_code == 200  # a script: no Origin
    r = client.post("/api/estop", headers={**op, "Origin": OTHER_PORT})
    assert r.status_code == 200  # a foreign page cannot send this header without CORS
    _cookie(client, op)
    r = client.post("/api/estop", headers={**op, "Origin": OTHER_PORT})
    assert r.status_code == 200  # the bearer authenticates, not the cookie
    client.cookies.clear()
    r = client.options("/api/estop", headers={"Origin": OTHER_PORT})
    assert "access-control-allow-origin" not in r.headers  # and no CORS preflight is granted


def test_login_from_a_foreign_page_is_refused(client):
    body = {"username": "admin", "password": ADMIN_PASSWORD}
    r = client.post("/api/auth/login", json=body, headers={"Origin": OTHER_PORT})
    assert r.status_code == 403 and "Origin" in r.json()["detail"]
    assert "set-cookie" not in r.headers
    assert client.post("/api/auth/login", json=body, headers={"Origin": OWN}).status_code == 200
    client.cookies.clear()


def test_allowed_origins_admit_a_reverse_proxy(app_settings, login):
    proxy = "https://hils.example.org"
    settings = app_settings.model_copy(update={"allowed_origins": f"{proxy}, http://10.1.2.3:80"})
    with TestClient(create_app(settings)) as client:
        op = login(client, "operator")
        _cookie(client, op)
        for origin, status in (
            (f"{proxy}:443", 200),
            ("http://10.1.2.3", 200),
            ("http://hils.example.org", 403),  # another scheme
            (OWN, 200),
        ):
            r = client.post("/api/estop", headers={"Origin": origin})
            assert r.status_code == status, (origin, r.text)
        client.cookies.clear()
    with pytest.raises(ValidationError, match="allowed_origins"):
        Settings(allowed_origins="hils.example.org")


def _close_code(client: TestClient, path: str, headers: dict[str, str]) -> int | str:
    with client.websocket_connect(path, headers=headers) as ws:
        try:
            return str(ws.receive_json()["type"])
        except WebSocketDisconnect as exc:
            return exc.code


def test_websockets_from_another_origin_are_closed_4403(client, login):
    viewer = login(client, "viewer")
    _cookie(client, viewer)
    try:
        assert _close_code(client, "/api/live", {"Origin": OTHER_PORT}) == CLOSE_FORBIDDEN_ORIGIN
        assert _close_code(client, "/api/live", {"Origin": "null"}) == CLOSE_FORBIDDEN_ORIGIN
        viser = {"Origin": OTHER_PORT, "Sec-WebSocket-Protocol": "viser-v1.1.1"}
        with client.websocket_connect("/viser", headers=viser) as ws:
            assert ws.accepted_subprotocol == "viser-v1.1.1"  # echoed, as browsers require
            with pytest.raises(WebSocketDisconnect) as info:
                ws.receive_bytes()
            assert info.value.code == CLOSE_FORBIDDEN_ORIGIN
        assert _close_code(client, "/api/live", {"Origin": OWN}) == "hello"
        assert _close_code(client, "/api/live", {}) == "hello"  # no Origin: not a browser
    finally:
        client.cookies.clear()


def _check_headers(r, csp: str) -> None:
    h = r.headers
    assert h["x-content-type-options"] == "nosniff", r.url
    assert h["x-frame-options"] == "SAMEORIGIN"
    assert h["referrer-policy"] == "same-origin"
    assert h["cross-origin-opener-policy"] == "same-origin"
    assert h["content-security-policy"] == csp, r.url


def test_security_headers_on_every_response(client, login):
    admin = login(client, "admin")
    for r in (
        client.get("/api/health"),
        client.get("/api/auth/me"),  # 401
        client.get("/api/no-such-thing"),  # 404
        client.post("/api/auth/login", json={"username": "x"}),  # 422
        client.post("/api/estop", headers={"Origin": OTHER_PORT}),  # 403 from the check
        client.get("/api/campaigns", headers=admin),
    ):
        _check_headers(r, CONSOLE_CSP)
    assert "frame-ancestors 'self'" in CONSOLE_CSP and "unsafe" not in CONSOLE_CSP
    viser_page = client.get("/viser/", headers=admin)
    assert viser_page.status_code == 200
    csp = viser_page.headers["content-security-policy"]
    _check_headers(viser_page, csp)
    _check_headers(client.get("/viser/"), csp)  # the 401 of the viser mount too
    script_src = next(d for d in csp.split("; ") if d.startswith("script-src "))
    loader, app_script = viser_script_hashes(viser_page.text)
    assert script_src.split() == [
        "script-src",
        "'self'",
        loader,
        app_script,
        "'wasm-unsafe-eval'",
        "'unsafe-eval'",
    ]
    assert "frame-ancestors 'self'" in csp


def test_security_headers_on_a_server_error(app_settings):
    app = create_app(app_settings)

    @app.get("/api/boom")
    def boom() -> None:
        raise RuntimeError("boom")

    with TestClient(app, raise_server_exceptions=False) as client:
        r = client.get("/api/boom")
    assert r.status_code == 500
    _check_headers(r, CONSOLE_CSP)


def test_viser_loader_hash_is_the_hash_of_its_script_text():
    """Independent of viser_csp's parser: the loader's hash from the page text itself."""
    page = (CLIENT_BUILD / "index.html").read_text()
    texts = re.findall(r"<script[^>]*>(.*?)</script>", page, re.S)
    assert len(texts) == 1
    digest = base64.b64encode(hashlib.sha256(texts[0].encode()).digest()).decode()
    loader, app_script = viser_script_hashes(page)
    assert loader == f"'sha256-{digest}'" and app_script != loader
