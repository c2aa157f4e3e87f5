"""The real console in this test process, with a live stream fed through its real hub.

The live stream normally comes from a HILS run (the run manager pushes the worker's rows into
``LiveHub``), and a HILS run needs the 1 kHz real-time loop these browser tests must not run.
``InProcessConsole`` serves the same app as ``hils serve`` (``create_app`` on uvicorn, the
built frontend, SQLite in a temporary directory, the 3D scene) in a thread of this process, so
a test can act as the run manager's producer side: ``LiveFeed`` publishes a run with the HILS
run's columns and pushes rows of a recorded-like signal shape every ``POLL_S`` (as the run
manager's poll does), with the live state a run reports. Everything from the hub on is the
product's code: the ticker, the encoding, the WebSocket route with its login, and the page.
``pause()`` stops the rows while the hub's heartbeats go on (a stalled producer).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from hils.app.runs.run_manager import POLL_S, STATE_PERIOD_S  # the feed pushes as the manager does

from .support import ADMIN_PASSWORD, DIST, ConsoleServer

ROW_RATE_HZ = 1000.0
LIVE_COLUMNS = (
    "time_s",
    "speed_request_rad_per_s",
    "speed_measured_rad_per_s",
    "torque_command_Nm",
    "torque_measured_Nm",
    "boom_stroke_m",
    "arm_stroke_m",
    "bucket_stroke_m",
    "pump1_pressure_Pa",
    "pump2_pressure_Pa",
    "boom_head_pressure_Pa",
    "arm_head_pressure_Pa",
    "swing_angle_rad",
    "run_state",
    "feedback_age_ms",
    "bench_state",
)


class InProcessConsole(ConsoleServer):
    """``create_app`` on uvicorn in a thread; the REST helpers of ``ConsoleServer``."""

    def start(self) -> InProcessConsole:
        import uvicorn

        from hils.app.core.settings import Settings
        from hils.app.main import create_app

        self.data_dir.mkdir(parents=True, exist_ok=True)
        settings = Settings(
            data_dir=self.data_dir / "data",
            admin_password=ADMIN_PASSWORD,
            host="127.0.0.1",
            port=self.port,
            viser_port=0,
            frontend_dir=DIST,
            password_hash_time_cost=1,
            password_hash_memory_kib=1024,
            log_level="warning",
        )
        self.app = create_app(settings)
        config = uvicorn.Config(
            self.app, host="127.0.0.1", port=self.port, log_level="warning", lifespan="on"
        )
        self.uvicorn = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.uvicorn.run, name="console", daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 90
        while not self.uvicorn.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the in-process console did not start")
            time.sleep(0.1)
        return self

    def stop(self) -> None:
        self.uvicorn.should_exit = True
        self.thread.join(timeout=40)

    @property
    def hub(self) -> Any:
        return self.app.state.run_manager.hub


class LiveFeed:
    """A HILS-like run pushed into the console's hub from a thread (see the module docstring)."""

    def __init__(
        self, console: InProcessConsole, run_id: str = "feed-run", duration_s: float = 64.0
    ):
        self.console = console
        self.run_id = run_id
        self.duration_s = duration_s
        self.t_s = 0.0
        self.paused = threading.Event()
        self.stopped = threading.Event()
        self.thread = threading.Thread(target=self._run, name="live-feed", daemon=True)
        self.started_s = time.time()

    def start(self) -> LiveFeed:
        from hils.app.runs.run_phase import CyclePlan
        from hils.physics.model.cycle import default_models_dir

        class _C:  # the campaign fields CyclePlan reads
            cycle = "digging-90deg"
            repetitions = max(1, round(self.duration_s / 16.0))

        self.plan = CyclePlan.of(_C, default_models_dir())
        self.console.hub.publish_run(
            self.run_id,
            "hils",
            LIVE_COLUMNS,
            ROW_RATE_HZ,
            duration_s=self.plan.duration_s,
            cycle_duration_s=self.plan.cycle_duration_s,
            phases=self.plan.phases,
        )
        self.thread.start()
        return self

    def pause(self) -> None:
        self.paused.set()

    def resume(self) -> None:
        self.paused.clear()

    def stop(self, status: str = "stopped") -> None:
        self.stopped.set()
        self.thread.join(timeout=5)
        hub = self.console.hub
        hub.end_run(self.run_id, status)
        hub.set_state({"run_id": self.run_id, "mode": "hils", "status": status, "phase": "ended"})

    def _rows(self, n: int) -> np.ndarray:
        t = self.t_s + np.arange(1, n + 1) / ROW_RATE_HZ
        w = 2 * math.pi / 16.0
        speed_target = 130.0 * np.sin(w * t)
        torque_cmd = 600.0 * np.cos(w * t)
        cols = {
            "time_s": t,
            "speed_request_rad_per_s": speed_target,
            "speed_measured_rad_per_s": speed_target * 0.97,
            "torque_command_Nm": torque_cmd,
            "torque_measured_Nm": torque_cmd * 0.95 + 10.0,
            "boom_stroke_m": 0.8 + 0.3 * np.sin(w * t),
            "arm_stroke_m": 0.9 + 0.2 * np.cos(w * t),
            "bucket_stroke_m": 0.7 + 0.1 * np.sin(2 * w * t),
            "pump1_pressure_Pa": 18e6 + 6e6 * np.sin(w * t),
            "pump2_pressure_Pa": 15e6 + 4e6 * np.cos(w * t),
            "boom_head_pressure_Pa": 12e6 + 3e6 * np.sin(w * t),
            "arm_head_pressure_Pa": 9e6 + 2e6 * np.cos(w * t),
            "swing_angle_rad": 0.7 * (1 - np.cos(w * t)),
            "run_state": np.full(n, 2.0),
            "feedback_age_ms": np.full(n, 1.1),
            "bench_state": np.full(n, 2.0),
        }
        self.t_s = float(t[-1])
        return np.column_stack([cols[c] for c in LIVE_COLUMNS])

    def _state(self) -> dict[str, Any]:
        return {
            "run_id": self.run_id,
            "mode": "hils",
            "status": "running",
            "phase": "running",
            "phase_since_s": self.started_s,
            "created_s": self.started_s,
            "progress": self.plan.progress(self.t_s),
            "duration_s": self.plan.duration_s,
            "run_state": 2,
            "run_state_name": "running",
            "time_s": self.t_s,
        }

    def _run(self) -> None:
        hub = self.console.hub
        health = {
            "feedback_age_ms": 1.1,
            "bench_state": 2,
            "can_rx_rejected": 0,
            "can_tx_errors": 0,
        }
        health |= {"step_time_p99_us": 210.0, "lateness_p99_us": 35.0, "missed_periods": 0}
        next_t = time.monotonic()
        state_at = 0.0
        n = int(ROW_RATE_HZ * POLL_S)
        while not self.stopped.is_set():
            if not self.paused.is_set():
                hub.push_rows(self._rows(n))
                if next_t - state_at >= STATE_PERIOD_S:
                    state_at = next_t
                    hub.set_state(self._state(), health, [])
            next_t += POLL_S
            time.sleep(max(0.0, next_t - time.monotonic()))
