"""Starting and stopping ``hils bench virtual`` as a child process (run sessions, tests).

The child prints one JSON line when it listens (``serve_virtual.py``); everything else it
writes goes to its log file. ``stop()`` sends SIGTERM, waits, and kills if it must. The parent
writes the per-start secret file first (``bench_secrets``: a private temp directory, mode
0600) and passes it to the child; ``control()`` and the worker's bus options use its tokens.
"""

from __future__ import annotations

import json
import os
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from .bench_secrets import BenchSecrets, new_secret_file, remove_secret_file
from .control import ControlClient

START_TIMEOUT_S = 180.0  # a cold numba cache compiles the motor kernels first (~1-2 min)
STOP_TIMEOUT_S = 5.0


class VirtualBenchProcess:
    """``hils bench virtual`` in its own process; ``announce`` holds its ports once started."""

    def __init__(
        self,
        bench: str = "virtual-bench",
        machine: str = "excavator-20t",
        log_path: str | Path | None = None,
        faults: tuple[str, ...] = (),
        host: str = "127.0.0.1",
    ) -> None:
        self.args = [
            sys.executable,
            "-m",
            "hils",
            "bench",
            "virtual",
            "--bench",
            bench,
            "--machine",
            machine,
            "--host",
            host,
            "--port",
            "0",
        ]
        for f in faults:
            self.args += ["--fault", f]
        self.secrets: BenchSecrets | None = None
        self.log_path = Path(log_path) if log_path else None
        self.proc: subprocess.Popen[bytes] | None = None
        self.announce: dict[str, Any] = {}

    def start(self, timeout_s: float = START_TIMEOUT_S) -> dict[str, Any]:
        log = open(self.log_path, "ab") if self.log_path else subprocess.DEVNULL  # noqa: SIM115
        self.secrets = new_secret_file()
        args = [*self.args, "--secret-file", str(self.secrets.path)]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=log)
        assert self.proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout_s
        line = b""
        while not line.endswith(b"\n"):
            left = deadline - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                self.stop()
                raise RuntimeError(
                    "virtual bench did not start"
                    + (
                        f" (exit code {self.proc.returncode}; see {self.log_path})"
                        if self.proc.returncode is not None
                        else f" within {timeout_s:g} s"
                    )
                )
            if sel.select(timeout=min(left, 0.5)):
                chunk = os.read(self.proc.stdout.fileno(), 4096)
                if not chunk:
                    continue
                line += chunk
        sel.close()
        self.announce = json.loads(line.decode().splitlines()[0])
        return self.endpoint()

    @property
    def host(self) -> str:
        return str(self.announce["host"])

    @property
    def control_port(self) -> int:
        return int(self.announce["control_port"])

    @property
    def pid(self) -> int:
        return self.proc.pid if self.proc else -1

    def control(self) -> ControlClient:
        """An authenticated client of the bench's control socket (close it after use)."""
        assert self.secrets is not None, "bench not started"
        return ControlClient(self.host, self.control_port, self.secrets.control)

    def endpoint(self) -> dict[str, Any]:
        """What a run session needs to reach this bench: address, ports, secret file."""
        assert self.secrets is not None, "bench not started"
        return {**self.announce, "secret_file": str(self.secrets.path)}

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> int | None:
        p = self.proc
        if p is None:
            return None
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        if p.stdout:
            p.stdout.close()
        if self.secrets is not None:
            remove_secret_file(self.secrets)
        return p.returncode

    def __enter__(self) -> VirtualBenchProcess:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
