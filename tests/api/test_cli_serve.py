"""``hils serve`` starts the console (migrations, seed, uvicorn) on the address it is given;
``make run`` runs it."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HILS = Path(sys.executable).parent / "hils"
START_TIMEOUT_S = 60.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_answers_health_and_stops_on_sigterm(tmp_path):
    port = _free_port()
    env = {
        **os.environ,
        "HILS_DATA_DIR": str(tmp_path / "data"),
        "HILS_VISER_PORT": "0",
        "HILS_FRONTEND_DIR": str(tmp_path / "none"),
    }
    env.pop("HILS_DATABASE_URL", None)
    env.pop("HILS_ADMIN_PASSWORD", None)
    proc = subprocess.Popen(
        [str(HILS), "serve", "--port", str(port)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        body = None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=2) as r:
                    body = r.read().decode()
                    break
            except OSError:
                time.sleep(0.2)
        assert body is not None and '"status":"ok"' in body
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
    # uvicorn shuts down cleanly, then re-raises the signal it caught
    assert proc.returncode in (0, -signal.SIGTERM), out
    assert "Application shutdown complete" in out
    assert f"http://127.0.0.1:{port}/" in out
    assert re.search(r"created user 'admin' with password: \S{20,}", out)
    assert (tmp_path / "data" / "hils.db").is_file()


def test_make_run_starts_the_console():
    text = (ROOT / "Makefile").read_text()
    recipe = text.split("\nrun:", 1)[1].split("\n\n", 1)[0]
    assert "$(BIN)/hils serve" in recipe
    assert "$(STAMP)" in recipe.splitlines()[0]  # the venv bootstrap


def test_tokens_in_urls_are_redacted_from_the_server_log():
    import logging

    from hils.cli import _redact_tokens

    record = logging.LogRecord(
        "uvicorn.error",
        logging.INFO,
        __file__,
        1,
        '%s - "WebSocket %s" [accepted]',
        ("127.0.0.1:5000", "/api/live?token=abc-DEF_123&x=1"),
        None,
    )
    assert _redact_tokens(record)
    assert record.getMessage() == '127.0.0.1:5000 - "WebSocket /api/live?token=***&x=1" [accepted]'
