"""GET /api/scene/status and POST /api/scene/replay through the console app, per role; the
viser client at /viser/ behind the login when the app mounts it."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from hils.app.core.tables import Run

from .test_scene_service import write_run


def add_run(client: TestClient, run_id: str, run_dir: Path) -> None:
    with client.app.state.session_factory() as db:  # type: ignore[attr-defined]
        db.add(
            Run(
                id=run_id,
                campaign_name="demo-hils",
                document={"campaign": {"machine": "excavator-20t", "mode": "hils"}},
                mode="hils",
                status="completed",
                run_dir=str(run_dir),
            )
        )
        db.commit()


def test_status_needs_a_login_and_is_open_to_viewers(client: TestClient, login) -> None:
    assert client.get("/api/scene/status").status_code == 401
    r = client.get("/api/scene/status", headers=login(client, "viewer"))
    assert r.status_code == 200, r.text
    st = r.json()
    assert st["running"] and st["port"] > 0 and st["mode"] == "idle"
    assert st["machine"] == "excavator-20t" and st["viser_version"] == "1.1.1"
    assert set(st["pose"]) == {
        "swing_angle_rad",
        "boom_stroke_m",
        "arm_stroke_m",
        "bucket_stroke_m",
    }


def test_replay_a_recorded_run(client: TestClient, login, tmp_path: Path) -> None:
    run_dir = tmp_path / "data" / "runs" / "run-1"
    write_run(run_dir)
    add_run(client, "run-1", run_dir)
    body = {"run_id": "run-1", "t_s": 2.5}
    assert client.post("/api/scene/replay", json=body).status_code == 401
    viewer = login(client, "viewer")
    r = client.post("/api/scene/replay", json=body, headers=viewer)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["t_s"] == 2.5 and out["t_end_s"] == 10.0 and out["missing_signals"] == []
    assert out["pose"]["swing_angle_rad"] == pytest.approx(0.25)
    st = client.get("/api/scene/status", headers=viewer).json()
    assert st["mode"] == "replay" and st["replay"]["run_id"] == "run-1"
    assert st["replay"]["t_s"] == 2.5
    for role in ("engineer", "operator", "admin"):
        r = client.post("/api/scene/replay", json=body, headers=login(client, role))
        assert r.status_code == 200, (role, r.text)


def test_replay_errors_name_the_field(client: TestClient, login, tmp_path: Path) -> None:
    viewer = login(client, "viewer")

    def post(body: dict) -> tuple[int, list]:
        r = client.post("/api/scene/replay", json=body, headers=viewer)
        return r.status_code, r.json()["detail"]

    code, detail = post({"run_id": "nope", "t_s": 0.0})
    assert code == 404 and detail[0]["field"] == "run_id"
    for bad in ({"run_id": "../etc", "t_s": 0.0}, {"run_id": "", "t_s": 0.0}):
        code, detail = post(bad)
        assert code == 422 and detail[0]["field"] == "run_id"
    for t in ("soon", 1e300, None):
        code, detail = post({"run_id": "x", "t_s": t})
        assert code == 422 and detail[0]["field"] == "t_s"
    empty = tmp_path / "empty-run"
    empty.mkdir()
    add_run(client, "run-empty", empty)
    code, detail = post({"run_id": "run-empty", "t_s": 0.0})
    assert code == 409 and detail[0]["field"] == "run_id" and "no trace" in detail[0]["msg"]


def test_replay_refused_while_live(client: TestClient, login, tmp_path: Path) -> None:
    import numpy as np

    run_dir = tmp_path / "run-2"
    write_run(run_dir)
    add_run(client, "run-2", run_dir)
    scene = client.app.state.scene  # type: ignore[attr-defined]
    scene.update(["time_s", "swing_angle_rad"], np.array([0.0, 0.1]))
    r = client.post(
        "/api/scene/replay", json={"run_id": "run-2", "t_s": 1.0}, headers=login(client, "viewer")
    )
    assert r.status_code == 409 and "live run" in r.json()["detail"][0]["msg"]


def test_viser_client_behind_the_login(client: TestClient, login) -> None:
    paths = {getattr(r, "path", None) for r in client.app.routes}  # type: ignore[attr-defined]
    if "/viser" not in paths:
        pytest.skip("hils.app.main does not call viser_relay.mount_viser (yet)")
    assert client.get("/viser/").status_code == 401
    token = login(client, "viewer")["Authorization"].split()[1]
    client.cookies.set("hils_token", token)
    try:
        r = client.get("/viser/")
        assert r.status_code == 200 and b"<html" in r.content[:2000].lower()
        with client.websocket_connect("/viser", subprotocols=["viser-v1.1.1"]) as ws:
            assert ws.accepted_subprotocol == "viser-v1.1.1"
            assert len(ws.receive_bytes()) > 0
    finally:
        client.cookies.clear()


def test_relay_with_the_real_token_check(client: TestClient, login) -> None:
    """mount_viser with hils.app.core.deps.user_from_token on a fresh app sharing the database."""
    from fastapi import FastAPI

    from hils.app.core.deps import user_from_token
    from hils.app.scene.viser_relay import mount_viser

    factory = client.app.state.session_factory  # type: ignore[attr-defined]

    def authenticate(token: str | None):  # type: ignore[no-untyped-def]
        with factory() as db:
            return user_from_token(db, token)

    app = FastAPI()
    mount_viser(app, client.app.state.scene, authenticate)  # type: ignore[attr-defined]
    token = login(client, "viewer")["Authorization"].split()[1]
    with TestClient(app) as c:
        assert c.get("/viser/").status_code == 401
        assert c.get("/viser/", headers={"Cookie": "hils_token=not-a-token"}).status_code == 401
        assert c.get("/viser/", headers={"Cookie": f"hils_token={token}"}).status_code == 200
        with c.websocket_connect(f"/viser?token={token}", subprotocols=["viser-v1.1.1"]) as ws:
            assert ws.accepted_subprotocol == "viser-v1.1.1"
            assert len(ws.receive_bytes()) > 0
        with c.websocket_connect("/viser?token=not-a-token") as ws:
            with pytest.raises(WebSocketDisconnect) as info:
                ws.receive_bytes()
            assert info.value.code == 4401
