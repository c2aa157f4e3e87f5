"""The request body limit, the bounds of a campaign document and NUL, replayed from the probe
(finding 6: "a 10 MB string and a 1.5 M-element list stored in a campaign; a 50 MB body read
before the 422; NUL accepted in campaign descriptions (fails on PostgreSQL)").

The body limit is checked where it acts: at the ASGI level (how many body chunks the
application pulled) and on a real uvicorn server (a declared 50 MB body is answered before a
byte of it is sent). NUL runs on SQLite and PostgreSQL (``db_url``).
"""

from __future__ import annotations

import copy
import json
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
import uvicorn
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from hils.app.core.body_limit import MIB
from hils.app.core.tables import Campaign, User
from hils.app.main import create_app
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import load_campaign

CAMPAIGNS_DIR = default_models_dir() / "campaigns"
TEN_MB = 10_000_000
CHUNK = 64 * 1024


def sim_doc(name: str = "probe") -> dict[str, Any]:
    doc = load_campaign(CAMPAIGNS_DIR / "demo-simulation.toml").to_dict()
    doc["campaign"]["name"] = name
    return doc


def _campaigns(client: TestClient) -> int:
    with client.app.state.session_factory() as db:
        return int(db.scalar(select(func.count()).select_from(Campaign)) or 0)


def _field(r) -> tuple[str, str]:
    assert r.status_code == 422, r.text
    d = r.json()["detail"][0]
    return d["field"], d["msg"]


async def _drive(app: Any, headers: list[tuple[bytes, bytes]], chunks: list[bytes]) -> Any:
    """One POST /api/campaigns through the ASGI app; returns (status, body, chunks pulled)."""
    pulled = 0
    sent: list[dict[str, Any]] = []

    async def receive() -> dict[str, Any]:
        nonlocal pulled
        if pulled >= len(chunks):
            return {"type": "http.disconnect"}
        pulled += 1
        return {
            "type": "http.request",
            "body": chunks[pulled - 1],
            "more_body": pulled < len(chunks),
        }

    async def send(message: dict[str, Any]) -> None:
        sent.append(message)

    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": "/api/campaigns",
        "raw_path": b"/api/campaigns",
        "query_string": b"",
        "root_path": "",
        "headers": [(b"host", b"testserver"), (b"content-type", b"application/json"), *headers],
        "client": ("127.0.0.1", 50000),
        "server": ("testserver", 80),
    }
    await app(scope, receive, send)
    status = next(m["status"] for m in sent if m["type"] == "http.response.start")
    body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
    return status, json.loads(body), pulled


def test_a_10_mb_campaign_body_is_refused_before_reading_it(client, login):
    eng = login(client, "engineer")
    auth = (b"authorization", eng["Authorization"].encode())
    chunks = [b"x" * CHUNK] * (TEN_MB // CHUNK + 1)
    declared = (b"content-length", str(TEN_MB).encode())
    status, body, pulled = client.portal.call(_drive, client.app, [auth, declared], chunks)
    assert (status, pulled) == (413, 0)  # answered from the header: not one chunk read
    assert body["detail"][0]["field"] == "body" and "1,048,576" in body["detail"][0]["msg"]
    # the same body without a length (chunked): read up to the limit, then 413
    status, body, pulled = client.portal.call(_drive, client.app, [auth], chunks)
    assert status == 413 and pulled == MIB // CHUNK + 1
    # and through the client, the whole 10 MB sent: 413, nothing stored
    before = _campaigns(client)
    doc = sim_doc()
    doc["campaign"]["description"] = "x" * TEN_MB
    r = client.post("/api/campaigns", json=doc, headers=eng)
    assert r.status_code == 413 and r.headers["x-content-type-options"] == "nosniff"
    assert _campaigns(client) == before


@pytest.fixture
def served(app_settings) -> Iterator[int]:
    """The console on a real uvicorn server in this process; yields its port."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    config = uvicorn.Config(
        create_app(app_settings), host="127.0.0.1", port=port, log_level="warning"
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.started
    try:
        yield port
    finally:
        server.should_exit = True
        thread.join(timeout=40)


@pytest.mark.parametrize("db_url", ["sqlite"], indirect=True)
def test_a_declared_50_mb_body_is_answered_before_it_is_sent(served):
    head = (
        "POST /api/campaigns HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        "Content-Type: application/json\r\nContent-Length: 50000000\r\n\r\n"
    )
    with socket.create_connection(("127.0.0.1", served), timeout=20) as s:
        t0 = time.perf_counter()
        s.sendall(head.encode())  # and not one byte of the body
        answer = b""
        while chunk := s.recv(65536):  # the server closes after answering
            answer += chunk
        elapsed_ms = (time.perf_counter() - t0) * 1e3
    status_line, _, rest = answer.partition(b"\r\n")
    assert status_line.startswith(b"HTTP/1.1 413"), answer[:300]
    assert b'"field": "body"' in rest or b'"field":"body"' in rest
    print(f"declared 50 MB body: 413 after {elapsed_ms:.1f} ms, no body byte sent")


def test_a_1_5_million_element_list_is_refused(client, login, app_settings):
    eng = login(client, "engineer")
    doc = sim_doc()
    doc["limits"] = {"x": [0] * 1_500_000}  # 3 MB of JSON: over the body limit
    assert client.post("/api/campaigns", json=doc, headers=eng).status_code == 413
    # with a body limit large enough to let it in, the document bound refuses it
    roomy = app_settings.model_copy(update={"max_body_bytes": 64 * MIB})
    with TestClient(create_app(roomy)) as big:
        eng = login(big, "engineer")
        before = _campaigns(big)
        assert _field(big.post("/api/campaigns", json=doc, headers=eng)) == (
            "limits.x",
            "more than 1,000 items (1,500,000)",
        )
        for where in ("description", "bench"):
            d = sim_doc()
            if where == "description":
                d["campaign"]["description"] = "x" * TEN_MB
            else:
                d["bench"]["name"] = "x" * TEN_MB  # simulation mode: never looked up
            field, msg = _field(big.post("/api/campaigns", json=d, headers=eng))
            assert field == ("campaign.description" if where == "description" else "bench.name")
            assert "longer than 4,000 characters" in msg
        assert _campaigns(big) == before


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        (lambda d: d["limits"].update(x="y" * 4001), "limits.x", "longer than 4,000"),
        (
            lambda d: d["machine_overrides"].update({f"k{i}": 1.0 for i in range(1001)}),
            "machine_overrides",
            "more than 1,000 keys",
        ),
        (
            lambda d: d["limits"].update({f"k{i}": 1.0 for i in range(65)}),
            "limits",
            "more than 64 keys",
        ),
        (lambda d: d["limits"].update({"k" * 129: 1.0}), "limits." + "k" * 40 + "...", "key"),
        (
            lambda d: d["limits"].update(a={"b": {"c": {"d": {"e": {"f": {"g": {"h": 1}}}}}}}),
            "",
            "8",
        ),
        (lambda d: d["campaign"].update(name="demo\n"), "campaign.name", "letters"),
    ],
)
@pytest.mark.parametrize("db_url", ["sqlite"], indirect=True)
def test_campaign_documents_are_bounded(client, login, change, field, words):
    eng = login(client, "engineer")
    doc = sim_doc()
    change(doc)
    before = _campaigns(client)
    got_field, msg = _field(client.post("/api/campaigns", json=doc, headers=eng))
    if field:
        assert got_field == field
    else:
        assert got_field.startswith("limits.a.b.c.d.e.f")
    assert words in msg, msg
    assert _campaigns(client) == before


NUL = "\x00"


def _nul_cases(cid: int) -> list[tuple[str, str, Any, str]]:
    """(method, path, body, field named) of every stored text with a NUL in it."""
    out: list[tuple[str, str, Any, str]] = []
    for field, edit in (
        ("campaign.description", lambda d: d["campaign"].update(description=f"a{NUL}b")),
        ("campaign.name", lambda d: d["campaign"].update(name=f"a{NUL}b")),
        ("campaign.machine", lambda d: d["campaign"].update(machine=f"a{NUL}b")),
        ("bench.name", lambda d: d["bench"].update(name=f"virtual{NUL}")),
        ("limits.note", lambda d: d["limits"].update(note=f"x{NUL}")),
        ("limits.a\\x00b", lambda d: d["limits"].update({f"a{NUL}b": 1.0})),
        ("machine_overrides.k\\x00", lambda d: d["machine_overrides"].update({f"k{NUL}": 1.0})),
    ):
        doc = sim_doc(f"nul-{len(out)}")
        edit(doc)
        out.append(("post", "/api/campaigns", doc, field))
        out.append(("put", f"/api/campaigns/{cid}", copy.deepcopy(doc), field))
    out += [
        ("post", f"/api/campaigns/{cid}/duplicate", {"name": f"copy{NUL}"}, "name"),
        ("post", "/api/runs/some-run/notes", {"text": f"note{NUL}"}, "text"),
        ("post", "/api/users", {"username": f"u{NUL}", "password": "long-enough-1"}, "username"),
        (
            "post",
            "/api/users",
            {"username": "nul-user", "password": f"long-enough{NUL}"},
            "password",
        ),
        ("patch", "/api/users/1", {"password": f"long-enough{NUL}"}, "password"),
    ]
    return out


def test_nul_is_refused_everywhere_text_is_stored(client, login):
    admin = login(client, "admin")
    r = client.post("/api/campaigns", json=sim_doc("base"), headers=admin)
    assert r.status_code == 201, r.text
    cid = r.json()["id"]
    before = _campaigns(client), client.get(f"/api/campaigns/{cid}", headers=admin).json()
    with client.app.state.session_factory() as db:
        users = int(db.scalar(select(func.count()).select_from(User)) or 0)
        admin_hash = db.scalar(select(User.password_hash).where(User.id == 1))
    for method, path, body, field in _nul_cases(cid):
        r = client.request(method, path, json=body, headers=admin)
        assert _field(r)[0] == field, (path, body if path.endswith("notes") else field, r.text)
        assert "NUL" in _field(r)[1] or field in ("campaign.name", "name", "username")
    assert (_campaigns(client), client.get(f"/api/campaigns/{cid}", headers=admin).json()) == (
        before
    )
    with client.app.state.session_factory() as db:
        assert int(db.scalar(select(func.count()).select_from(User)) or 0) == users
        assert db.scalar(select(User.password_hash).where(User.id == 1)) == admin_hash
    # other control characters and any Unicode are text like any other, on both databases
    doc = sim_doc("unicode")
    doc["campaign"]["description"] = "tab\there, line\nbreak, Bagger 20 t \u00fc\u2013\U0001f69c"
    r = client.post("/api/campaigns", json=doc, headers=admin)
    assert r.status_code == 201, r.text
    assert r.json()["description"] == doc["campaign"]["description"]
