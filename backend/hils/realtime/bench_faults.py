"""The worker's line to the virtual bench's control channel, for a test sequence's bench faults.

Opened and authenticated before the loop (blocking, ``ControlClient``), then used without
blocking: an injection is one ``send`` of a JSON line on loopback (tens of microseconds), the
answers are read and dropped when the loop sends a keep-alive (every ``KEEPALIVE_S``, so the
bench's ``IDLE_TIMEOUT_S`` never closes the connection during a long run). A send that fails is
counted and reported as an event by the caller; the fault then simply did not happen, which the
sequence's assessments see (an expected trip that does not come fails). At the end the
connection clears the bench's faults (blocking, after the loop).
"""

from __future__ import annotations

import contextlib
import json
from typing import Any

from hils.bench.control import ControlClient

from .sequence_steps import BENCH_FAULTS
from .test_sequence import Schedule

KEEPALIVE_S = 10.0  # below the control server's 30 s idle timeout


class BenchFaultChannel:
    """A non-blocking, authenticated control connection to the virtual bench."""

    def __init__(self, client: ControlClient) -> None:
        self.client = client
        client.sock.setblocking(False)
        self.next_keepalive_ns = 0
        self.send_errors = 0
        self.sent = 0

    @classmethod
    def open_for(
        cls, schedule: Schedule, control: dict[str, Any] | None
    ) -> BenchFaultChannel | None:
        """A channel when the schedule injects bench faults, else None; a schedule that needs
        one without a control channel is refused (ValueError naming the steps)."""
        from hils.bench.bench_secrets import read_secret_file

        steps = [p.step.name for p in schedule.plans if p.step.fault in BENCH_FAULTS]
        if not steps:
            return None
        if not control:
            raise ValueError(
                f"steps {steps} inject bench faults: only a virtual bench started for the run "
                "has the control channel they need"
            )
        token = read_secret_file(control["secret_file"]).control
        return cls(ControlClient(control["host"], int(control["port"]), token))

    def _send(self, req: dict[str, Any]) -> None:
        try:
            self.client.sock.send(json.dumps(req).encode() + b"\n")
            self.sent += 1
        except OSError:
            self.send_errors += 1

    def inject(self, changes: dict[str, Any]) -> None:
        """Set (True) or clear (False) bench faults, without waiting for the answer."""
        self._send({"inject": changes})

    def keepalive(self, now_ns: int) -> None:
        """Drop the answers received so far and ask for the status (keeps the line open)."""
        self.next_keepalive_ns = now_ns + int(KEEPALIVE_S * 1e9)
        with contextlib.suppress(OSError):
            while self.client.sock.recv(65536):
                pass
        self._send({"status": True})

    def close(self) -> None:
        """Clear the bench's faults (blocking), then close."""
        with contextlib.suppress(OSError, ValueError, ConnectionError):
            self.client.sock.setblocking(True)
            self.client.sock.settimeout(2.0)
            self.client.file.close()
            self.client.file = self.client.sock.makefile("rwb")
            self.client.request({"clear": True})
        with contextlib.suppress(OSError):
            self.client.close()
