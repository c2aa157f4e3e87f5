"""Fault injection of the virtual bench, and its control channel.

Faults (``FaultInjector`` fields; all off by default, set and cleared at run time):

- ``drop_probability``: each feedback frame is dropped with this probability.
- ``delay_s``: every feedback frame is held this long before it is sent (a slow link).
- ``corrupt_crc``: this many coming feedback frames carry a wrong CRC (``-1``: all of them).
- ``freeze_counter``: the feedback frames' alive counters stop advancing.
- ``stop_answering``: the bench sends nothing at all (feedback and heartbeat).
- ``inverter_fault`` / ``dyno_fault``: the drive reports Fault = 1 with ``FaultCode`` and
  disables itself, as a real drive does on an internal fault.

Control channel: line-delimited JSON over TCP on 127.0.0.1 (``ControlServer``); a request is one
object, the answer one object::

    {"inject": {"stop_answering": true}}   -> {"ok": true, "faults": {...}}
    {"clear": true}                         -> {"ok": true, "faults": {...}}
    {"status": true}                        -> {"ok": true, "faults": {...}, "bench": {...}}

Scheduled faults for headless runs: ``--fault KIND[=VALUE]@T_S`` on ``hils bench virtual``
(``parse_fault_spec``), T_S counted from the first enabled command.
"""

from __future__ import annotations

import contextlib
import json
import socket
import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

FAULT_CODE_INVERTER_INTERNAL = 8  # DBC FaultCode "InjectedFault"
FAULT_CODE_DYNO_INTERNAL = 8  # DBC FaultCode "InjectedFault"
MAX_REQUEST_BYTES = 4096


@dataclass
class FaultInjector:
    drop_probability: float = 0.0
    delay_s: float = 0.0
    corrupt_crc: int = 0
    freeze_counter: bool = False
    stop_answering: bool = False
    inverter_fault: bool = False
    dyno_fault: bool = False

    def set(self, changes: dict[str, Any]) -> None:
        """Apply ``{field: value}``; unknown fields or wrong types raise ValueError."""
        known = {f.name: f.type for f in fields(self)}
        for k, v in changes.items():
            if k not in known:
                raise ValueError(f"unknown fault {k!r} (known: {', '.join(known)})")
            cur = getattr(self, k)
            if isinstance(cur, bool):
                if not isinstance(v, bool):
                    raise ValueError(f"{k} must be true or false")
            elif isinstance(cur, int):
                if isinstance(v, bool) or not isinstance(v, int):
                    raise ValueError(f"{k} must be an integer")
            else:
                if isinstance(v, bool) or not isinstance(v, int | float) or v < 0:
                    raise ValueError(f"{k} must be a number >= 0")
                v = float(v)
            if k == "drop_probability" and v > 1.0:
                raise ValueError("drop_probability must be <= 1")
            setattr(self, k, v)

    def clear(self) -> None:
        for f in fields(self):
            setattr(self, f.name, f.default)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def parse_fault_spec(spec: str) -> tuple[float, dict[str, Any]]:
    """``"stop_answering@3.5"`` -> (3.5, {"stop_answering": True}); ``"delay_s=0.005@2"``."""
    what, sep, at = spec.partition("@")
    if not sep:
        raise ValueError(f"fault spec {spec!r}: expected KIND[=VALUE]@T_S")
    t = float(at)
    key, eq, value = what.partition("=")
    if not eq:
        return t, {key: True}
    v: Any = json.loads(value)
    return t, {key: v}


class ControlServer:
    """The JSON-lines control socket of the virtual bench (127.0.0.1 only)."""

    def __init__(
        self,
        faults: FaultInjector,
        status: Callable[[], dict],
        host: str = "127.0.0.1",
        port: int = 0,
    ) -> None:
        if not host.startswith("127."):
            raise ValueError(f"control server binds loopback only (got {host})")
        self.faults = faults
        self.status = status
        self.lock = threading.Lock()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((host, port))
        self.sock.listen(4)
        self.port = self.sock.getsockname()[1]
        self.thread = threading.Thread(target=self._serve, name="bench-control", daemon=True)

    def start(self) -> ControlServer:
        self.thread.start()
        return self

    def _serve(self) -> None:
        """One thread for every client, one client at a time (tests and the console send a few
        requests): no thread is created while the bench runs. Creating one per connection in
        the SCHED_FIFO bench stalled its loop for ~20 ms, tripping the worker's watchdog."""
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            with contextlib.suppress(OSError, ValueError):
                self._client(conn)

    def _client(self, conn: socket.socket) -> None:
        with conn, conn.makefile("rwb") as f:
            for line in f:
                if len(line) > MAX_REQUEST_BYTES:
                    reply: dict[str, Any] = {"ok": False, "error": "request too long"}
                else:
                    reply = self.handle(line)
                f.write(json.dumps(reply).encode() + b"\n")
                f.flush()

    def handle(self, line: bytes) -> dict[str, Any]:
        try:
            req = json.loads(line)
            if not isinstance(req, dict):
                raise ValueError("request must be a JSON object")
            with self.lock:
                if "inject" in req:
                    if not isinstance(req["inject"], dict):
                        raise ValueError("inject must be an object")
                    self.faults.set(req["inject"])
                if req.get("clear"):
                    self.faults.clear()
                out: dict[str, Any] = {"ok": True, "faults": self.faults.as_dict()}
                if req.get("status"):
                    out["bench"] = self.status()
            return out
        except (ValueError, TypeError) as exc:
            return {"ok": False, "error": str(exc)}

    def close(self) -> None:
        self.sock.close()


class ControlClient:
    """Client of ``ControlServer`` (tests, the console): ``request({"inject": {...}})``."""

    def __init__(self, host: str, port: int, timeout_s: float = 5.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout_s)
        self.file = self.sock.makefile("rwb")

    def request(self, req: dict[str, Any]) -> dict[str, Any]:
        self.file.write(json.dumps(req).encode() + b"\n")
        self.file.flush()
        reply = json.loads(self.file.readline())
        if not reply.get("ok"):
            raise ValueError(reply.get("error", "request refused"))
        return reply

    def inject(self, **faults: Any) -> dict[str, Any]:
        return self.request({"inject": faults})

    def clear(self) -> dict[str, Any]:
        return self.request({"clear": True})

    def status(self) -> dict[str, Any]:
        return self.request({"status": True})

    def close(self) -> None:
        self.file.close()
        self.sock.close()

    def __enter__(self) -> ControlClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
