"""The console's virtual bench: started for a HILS run, stopped when the run ends.

``BenchManager(settings)``: ``ensure(campaign)`` starts ``hils bench virtual`` for the campaign's
bench and machine (or reuses the one already up for the same pair) and returns its endpoint
(host, CAN and control ports, the per-start secret file); ``stop()`` stops it; ``control()``
gives an authenticated control client (fault injection from the REST API, status). With
``HILS_BENCH_CAN_PORT`` set (docker-compose's virtual-bench service) the bench runs on its own
and is only reached: ``HILS_BENCH_CONTROL_PORT`` and ``HILS_BENCH_SECRET_FILE`` say where.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import Any

from hils.app.core.settings import Settings
from hils.realtime.campaign import Campaign

log = logging.getLogger("hils.app.bench")

BENCH_LOG = "virtual-bench.log"
BENCH_HOST = "127.0.0.1"


class NoBench(RuntimeError):
    """No virtual bench is running (it runs only while a HILS run needs it)."""


class BenchManager:
    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.proc: Any = None  # hils.bench.bench_process.VirtualBenchProcess
        self.key: tuple[str, str] | None = None
        self.endpoint: dict[str, Any] | None = None
        self.starts = 0
        self._lock = threading.Lock()

    def _external(self) -> dict[str, Any] | None:
        port = getattr(self.settings, "bench_can_port", None)
        if not port:
            return None
        return {
            "host": BENCH_HOST,
            "can_port": int(port),
            "control_port": int(self.settings.bench_control_port or 0),
            "secret_file": str(self.settings.bench_credentials_file),
        }

    def ensure(self, c: Campaign) -> dict[str, Any]:
        """The virtual bench for ``c`` (started, or restarted if it died or differs)."""
        from hils.bench.bench_process import VirtualBenchProcess

        external = self._external()
        if external is not None:
            return external
        key = (c.bench.name, c.machine)
        with self._lock:
            alive = self.proc is not None and self.proc.alive()
            if alive and self.key == key and self.endpoint is not None:
                return self.endpoint
            if self.proc is not None:
                log.info("virtual bench %s: restarting", "died" if not alive else "changes")
                self.proc.stop()
            log_path = Path(self.settings.data_dir) / BENCH_LOG
            log_path.parent.mkdir(parents=True, exist_ok=True)
            self.proc = VirtualBenchProcess(c.bench.name, c.machine, log_path=log_path)
            self.endpoint = self.proc.start()
            self.key = key
            self.starts += 1
            return self.endpoint

    def running(self) -> bool:
        return self._external() is not None or (self.proc is not None and self.proc.alive())

    def control(self) -> Any:
        """An authenticated control client of the bench (close it after use); ``NoBench``."""
        from hils.bench.bench_secrets import read_secret_file
        from hils.bench.control import ControlClient

        endpoint = self._external() or (self.endpoint if self.running() else None)
        if endpoint is None or not endpoint.get("control_port"):
            raise NoBench("no virtual bench is running (it runs only during a HILS run)")
        token = read_secret_file(endpoint["secret_file"]).control
        return ControlClient(endpoint["host"], int(endpoint["control_port"]), token)

    def stop(self) -> None:
        with self._lock:
            if self.proc is not None:
                self.proc.stop()
            self.proc = self.endpoint = self.key = None
