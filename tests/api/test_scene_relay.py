"""viser behind the login (hils.app.scene.viser_relay), on a real uvicorn server and raw clients.

A minimal FastAPI app with ``mount_viser`` and a fake ``authenticate`` (token "good-token" is
a user) runs under uvicorn on a free loopback port; a raw ``websockets`` client plays the
browser (subprotocol ``viser-v1.1.1``, the cookie or ``?token=``).
"""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
import uvicorn
from fastapi import FastAPI
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from hils.app.core.settings import Settings
from hils.app.scene import scene_geometry as sg
from hils.app.scene.scene import SceneService
from hils.app.scene.viser_relay import mount_viser

GOOD = "good-token"
SUBPROTOCOL = "viser-v1.1.1"
COLUMNS = ["time_s", *sg.SIGNALS]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Served:
    def __init__(self, scene: SceneService, base: str) -> None:
        self.scene = scene
        self.http = base
        self.ws = base.replace("http://", "ws://") + "/viser"


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    tmp = tmp_path_factory.mktemp("relay")
    scene = SceneService(Settings(data_dir=tmp / "data", viser_port=0))
    scene.start()
    calls: list[str | None] = []

    def authenticate(token: str | None) -> dict | None:
        calls.append(token)
        return {"username": "viewer"} if token == GOOD else None

    app = FastAPI()
    mount_viser(app, scene, authenticate)
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not server.started:
        assert time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.02)
    try:
        yield Served(scene, f"http://127.0.0.1:{port}")
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        scene.stop()


def test_client_page_needs_a_login(served: Served) -> None:
    with httpx.Client(base_url=served.http) as c:
        r = c.get("/viser/", headers={"Cookie": f"hils_token={GOOD}"})
        assert r.status_code == 200 and b"<html" in r.content[:2000].lower()
        assert len(r.content) > 100_000  # the wheel's single-file client build
        assert c.get("/viser/", headers={"Authorization": f"Bearer {GOOD}"}).status_code == 200
        for kw in ({}, {"headers": {"Cookie": "hils_token=bad"}}, {"params": {"token": GOOD}}):
            r = c.get("/viser/", **kw)  # ?token= is for WebSockets only
            assert r.status_code == 401, kw
            assert r.headers["www-authenticate"] == "Bearer"
        assert c.get("/viser/index.html").status_code == 401


async def _frames(url: str, seconds: float, **kw) -> tuple[str | None, int, int]:
    """(negotiated subprotocol, frames, bytes) received in ``seconds``."""
    async with connect(url, subprotocols=[SUBPROTOCOL], max_size=None, proxy=None, **kw) as ws:
        n = size = 0
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                m = await asyncio.wait_for(ws.recv(), timeout=left)
            except TimeoutError:
                break
            n += 1
            size += len(m)
        return ws.subprotocol, n, size


def test_relay_with_the_cookie_keeps_the_subprotocol(served: Served) -> None:
    headers = {"Cookie": f"hils_token={GOOD}"}
    proto, n, size = asyncio.run(_frames(served.ws, 1.0, additional_headers=headers))
    assert proto == SUBPROTOCOL
    print(f"relay: initial scene {n} frames, {size} bytes")
    assert n >= 1 and size > 1000  # the scene replayed to a new client (meshes, frames)


def test_relay_with_a_query_token_streams_live_poses(served: Served) -> None:
    stop = threading.Event()

    def feed() -> None:  # the run manager at 1 kHz
        t = 0.0
        while not stop.is_set():
            served.scene.update(COLUMNS, np.array([t, 0.5 * np.sin(t), 0.6, 0.7, 0.5]))
            t += 1e-3
            time.sleep(1e-3)

    async def watch() -> tuple[int, int]:
        url = f"{served.ws}?token={GOOD}"
        async with connect(url, subprotocols=[SUBPROTOCOL], max_size=None, proxy=None) as ws:
            end = time.monotonic() + 0.5  # drain the initial scene
            while time.monotonic() < end:
                try:
                    await asyncio.wait_for(ws.recv(), timeout=0.2)
                except TimeoutError:
                    break
            before = served.scene.poses_sent
            n, end = 0, time.monotonic() + 1.0
            while (left := end - time.monotonic()) > 0:
                try:
                    await asyncio.wait_for(ws.recv(), timeout=left)
                    n += 1
                except TimeoutError:
                    break
            return n, served.scene.poses_sent - before

    th = threading.Thread(target=feed, daemon=True)
    th.start()
    try:
        frames, poses = asyncio.run(watch())
    finally:
        stop.set()
        th.join()
    print(f"relay: {frames} frames for {poses} poses in 1 s")
    assert 20 <= poses <= 31
    assert 10 <= frames <= 70, frames  # about one frame per pose (viser windows at 60 Hz)


@pytest.mark.parametrize(
    ("how", "kw"),
    [
        ("no token", {}),
        ("bad cookie", {"additional_headers": {"Cookie": "hils_token=bad"}}),
        ("bad query", {"path": "?token=nope"}),
    ],
)
def test_relay_refuses_without_a_valid_token(served: Served, how: str, kw: dict) -> None:
    async def attempt() -> int | None:
        url = served.ws + kw.pop("path", "")
        async with connect(url, subprotocols=[SUBPROTOCOL], proxy=None, **kw) as ws:
            with pytest.raises(ConnectionClosed) as info:
                await asyncio.wait_for(ws.recv(), timeout=5)
            return info.value.rcvd.code if info.value.rcvd else None

    assert asyncio.run(attempt()) == 4401, how


def test_relay_closes_with_1013_when_the_scene_is_down(tmp_path: Path) -> None:
    scene = SceneService(Settings(data_dir=tmp_path, viser_port=0))  # never started
    app = FastAPI()
    mount_viser(app, scene, lambda t: {"u": 1} if t == GOOD else None)
    with TestClient(app) as c, c.websocket_connect(f"/viser?token={GOOD}") as ws:
        with pytest.raises(WebSocketDisconnect) as info:
            ws.receive_bytes()
        assert info.value.code == 1013
