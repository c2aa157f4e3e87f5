"""A real console on a TCP port in this process (uvicorn in a thread: the fake HILS session of
``runs_support`` works there) and live gateway processes (``hils live gateway``) beside it."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

import uvicorn
from websockets.sync.client import connect

from hils.app.core.settings import Settings
from hils.app.live.feed_secret import write_feed_secret
from hils.app.main import create_app

ADMIN_PASSWORD = "admin-test-password"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class InProcessConsole:
    """``create_app`` served by uvicorn on 127.0.0.1:<free port>, SQLite in ``tmp``."""

    def __init__(self, tmp: Path, **settings: Any) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.feed_secret = write_feed_secret()
        data = tmp / "data"
        self.settings = Settings(
            database_url=f"sqlite:///{tmp / 'hils.db'}",
            data_dir=data,
            runs_dir=data / "runs",
            admin_password=ADMIN_PASSWORD,
            viser_port=0,
            frontend_dir=tmp / "no-frontend",
            bench_can_port=None,
            password_hash_time_cost=1,
            password_hash_memory_kib=1024,
            port=self.port,
            live_feed_secret_file=self.feed_secret,
            **settings,
        )
        config = uvicorn.Config(
            create_app(self.settings),
            host="127.0.0.1",
            port=self.port,
            log_level="warning",
            ws_per_message_deflate=False,
        )
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 60
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("console did not start")
            time.sleep(0.05)
        self.admin = self.login("admin", ADMIN_PASSWORD)

    def call(self, method: str, path: str, body: Any = None, token: str | None = None) -> Any:
        req = urllib.request.Request(
            self.url + path,
            method=method,
            data=json.dumps(body).encode() if body is not None else None,
            headers={"Content-Type": "application/json"}
            | ({"Authorization": f"Bearer {token}"} if token else {}),
        )
        with urllib.request.urlopen(req, timeout=10) as r:
            text = r.read().decode()
        return json.loads(text) if text else None

    def call_headers(self, path: str) -> dict[str, str]:
        """The headers of a GET (names lower case)."""
        with urllib.request.urlopen(self.url + path, timeout=10) as r:
            return {k.lower(): v for k, v in r.headers.items()}

    def login(self, username: str, password: str) -> str:
        body = {"username": username, "password": password}
        return self.call("POST", "/api/auth/login", body)["access_token"]

    def user(self, role: str) -> str:
        """A token of a new user with ``role``."""
        name, password = f"{role}-{time.monotonic_ns()}", "user-test-password"
        body = {"username": name, "password": password, "role": role}
        self.call("POST", "/api/users", body, token=self.admin)
        return self.login(name, password)

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=30)
        self.feed_secret.unlink(missing_ok=True)


class GatewayProcess:
    """``hils live gateway`` on a free port, its output in ``log``."""

    def __init__(self, console_url: str, *args: str, name: str = "gateway-1") -> None:
        self.port = free_port()
        self.name = name
        self.url = f"ws://127.0.0.1:{self.port}/api/live"
        command = [sys.executable, "-m", "hils.cli", "live", "gateway", "--console", console_url]
        self.proc = subprocess.Popen(
            [*command, "--port", str(self.port), "--name", name, "--off-cpu", "-1", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.first_line = self.proc.stdout.readline() if self.proc.stdout else ""

    def wait_listening(self, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=1):
                    return
            except OSError:
                if self.proc.poll() is not None:
                    raise RuntimeError(f"gateway exited: {self.first_line}") from None
                time.sleep(0.1)
        raise TimeoutError("gateway not listening")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def open_viewer(
    url: str, token: str | None = None, open_timeout: float = 10.0, **kwargs: Any
) -> Any:
    """A sync WebSocket viewer (``websockets.sync``) of ``url`` with the bearer token."""
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    headers.update(kwargs.pop("headers", {}))
    return connect(
        url, additional_headers=headers, open_timeout=open_timeout, compression=None, **kwargs
    )


def until(ws: Any, kind: str, timeout_s: float = 15.0) -> Any:
    """The next message of ``kind`` ("batch": JSON or binary) ."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
        if isinstance(msg, bytes):
            if kind == "batch":
                return msg
            continue
        m = json.loads(msg)
        if m["type"] == kind:
            return m
    raise TimeoutError(kind)
