"""The parent side of one run: processes, telemetry, recording, the run record.

``RunSession(campaign, run_dir).start()`` then ``poll()`` every 20-50 ms (the headless runner's
loop, or the web server's background task) until ``done``. HILS mode::

    start: run.json (starting) -> virtual bench process (if the campaign asks) -> shared-memory
           ring -> trace.arrow -> spawned worker (realtime/worker.py)
    poll:  worker messages (ready, events, final, error) -> record; new ring rows -> the rows
           with recording = 1 go to trace.arrow (flushed every 100 ms); a dead worker -> aborted
    end:   trace.arrow -> trace.parquet, run.json final, bench stopped, ring unlinked

Simulation mode spawns ``simulation_run.simulation_main`` instead (no ring, no bench): it writes
trace.parquet itself. ``poll()`` returns the new rows (all of them, for live viewers).

The parent never blocks on the worker: the ring is read without locks and the pipe only polled.
If the parent dies, the worker sees its pipe close and stops the bench safely by itself.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import secrets
import signal
import threading
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from .campaign import Campaign
from .run_record import (
    BENCH_LOG,
    TRACE_ARROW,
    TRACE_PARQUET,
    new_record,
    simulation_end,
    utc_now,
    write_record,
)
from .run_recovery import trace_summary

RING_CAPACITY_ROWS = 1 << 15  # 32 s at 1 kHz: a stalled reader has half a minute to catch up
FLUSH_INTERVAL_S = 0.1  # trace.arrow flush period (the bound is 200 ms)
READY_TIMEOUT_S = 240.0  # worker set-up incl. a cold numba cache
STOP_GRACE_S = 10.0  # worker exit after "exit"/stop before it is killed
MAX_EVENTS = 10_000  # events kept in the record (a chattering warning must not grow it forever)
SESSION_VALUES = 1 << 16  # the bench frames' Session signal is 16 bits
MAX_MISSES_KEPT = 200  # misses kept with their explanation in the record's statistics


def new_run_id() -> str:
    return time.strftime("%Y%m%d-%H%M%S") + "-" + uuid.uuid4().hex[:6]


def new_session_id() -> int:
    """A run's session value for the bench frames: random, 1..65535 (0 means none)."""
    return 1 + secrets.randbelow(SESSION_VALUES - 1)


class RunSession:
    """One run of a campaign (HILS or simulation), from start to its final record."""

    def __init__(
        self,
        campaign: Campaign,
        run_dir: str | Path,
        run_id: str | None = None,
        models_dir: str | Path | None = None,
        bench_endpoint: dict[str, Any] | None = None,
        auto_start: bool = True,
        test_stall: tuple[float, float] | None = None,
        host_report_path: str | Path | None = None,
    ) -> None:
        self.campaign = campaign
        self.test_stall = test_stall  # test hook: (plant time, seconds) one period sleeps
        self.host_report_path = host_report_path  # where host checks are kept (None: default)
        self.run_dir = Path(run_dir)
        self.run_id = run_id or self.run_dir.name
        self.models_dir = str(models_dir) if models_dir else None
        # {"host", "can_port", "control_port", "secret_file"} of a bench already running
        self.bench_endpoint = bench_endpoint
        self.session_id = new_session_id()
        self.auto_start = auto_start
        self.record = new_record(self.run_id, campaign.to_dict())
        self.columns: list[str] = []
        self.proc: Any = None
        self.conn: Any = None
        self.ring: Any = None
        self.reader: Any = None
        self.recorder: Any = None
        self.bench_proc: Any = None
        self.final: dict[str, Any] | None = None
        self.computed_time_s: float | None = None  # simulation mode: plant time computed so far
        self.error = ""
        self.stop_requested = False
        self.done = False
        self.rows_recorded = 0
        self.rows_lost = 0
        self.run_state = 0
        self._send_lock = threading.Lock()
        self._parent_events: list[list[Any]] = []
        self.monitor: Any = None  # hils.timing.host_monitor.HostMonitor while the worker runs
        self._affinity_moved: dict[int, set[int]] = {}  # threads moved off the worker's CPU

    # ------------------------------------------------------------------ start
    def start(self) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.record["status"] = "starting"
        write_record(self.run_dir, self.record)
        try:
            if self.campaign.is_test or self.campaign.mode == "hils":
                from .test_sequence import schedule_table

                md = Path(self.models_dir) if self.models_dir else None
                steps = schedule_table(self.campaign, md)
                total = sum(s["nominal_s"] for s in steps)
                self.record["sequence"] = {"steps": steps, "nominal_s": total}
            if self.campaign.mode == "hils":
                self._start_hils()
            else:
                self._start_simulation()
        except BaseException as exc:
            self._cleanup_processes()
            self._finish("failed", f"set-up failed: {exc}")
            raise

    def _start_simulation(self) -> None:
        from .simulation_run import SimulationConfig, simulation_main

        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        cfg = SimulationConfig(self.campaign.to_dict(), str(self.run_dir), self.models_dir)
        self.proc = ctx.Process(target=simulation_main, args=(cfg, child), name="hils-simulation")
        self.proc.start()
        child.close()
        self.record["status"] = "running"
        self.record["started_at"] = utc_now()
        write_record(self.run_dir, self.record)

    def _start_hils(self) -> None:
        from hils.bench.bench_process import VirtualBenchProcess
        from hils.bench.settings import load_bench
        from hils.physics.model.machine import load_machine
        from hils.physics.signal_table import build_signal_table

        from .columns import run_columns, worker_column_index
        from .recorder import TraceRecorder
        from .ring import RingReader, TelemetryRing
        from .worker import WorkerConfig, worker_main

        c = self.campaign
        md = Path(self.models_dir) if self.models_dir else None
        bench = load_bench(c.bench.name, md)
        if c.realtime.require_host_check:
            self._require_host(bench)
        machine = load_machine(c.machine, md, mode="hils-plant", overrides=c.machine_overrides)
        plant_names = build_signal_table(machine).names
        self.columns = run_columns(plant_names)
        self.col = worker_column_index(len(plant_names))
        overrides: dict[str, Any] = {}
        control: dict[str, Any] | None = None
        endpoint = self.bench_endpoint
        if endpoint is None and c.bench.start_virtual:
            self.bench_proc = VirtualBenchProcess(
                c.bench.name, c.machine, log_path=self.run_dir / BENCH_LOG
            )
            endpoint = self.bench_proc.start()
            self.record["bench"] = {"virtual": True}
        if endpoint is not None:
            overrides = {
                "host": endpoint["host"],
                "port": int(endpoint["can_port"]),
                "secret_file": endpoint["secret_file"],
                "node": "worker",
            }
            control = {
                "host": endpoint["host"],
                "port": int(endpoint["control_port"]),
                "secret_file": endpoint["secret_file"],
            }
            self._prepare_bench(endpoint)
        self.record["bench"] = {
            **self.record.get("bench", {}),
            "name": bench.name,
            "interface": bench.bus.interface,
            "channel": bench.bus.channel,
            "session": self.session_id,
        }
        self._keep_off_worker_cpu(c.realtime.resolve(bench.realtime)[0])
        self.ring = TelemetryRing.create(len(self.columns), RING_CAPACITY_ROWS)
        self.reader = RingReader(self.ring)
        self.recorder = TraceRecorder(
            self.run_dir / TRACE_ARROW,
            self.columns,
            {"run_id": self.run_id, "campaign": c.to_dict(), "mode": "hils"},
            flush_interval_s=FLUSH_INTERVAL_S,
        )
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        cfg = WorkerConfig(
            campaign=c.to_dict(),
            bench_file=str(bench.file),
            ring_name=self.ring.name,
            run_dir=str(self.run_dir),
            models_dir=self.models_dir,
            bus_overrides=overrides,
            auto_start=self.auto_start,
            session_id=self.session_id,
            bench_control=control,
            test_stall=self.test_stall,
        )
        self.proc = ctx.Process(target=worker_main, args=(cfg, child), name="hils-worker")
        self.proc.start()
        child.close()
        self.ready_deadline = time.monotonic() + READY_TIMEOUT_S
        self.record["files"] = {"trace_partial": TRACE_ARROW}
        write_record(self.run_dir, self.record)

    def _require_host(self, bench: Any) -> None:
        """The campaign asks for a passing host check of the worker's CPU before arming: reuse a
        recent one or run a short one; a failing host refuses the start with the reason."""
        from hils.timing.host_check import HostNotReady, require_host

        cpu, priority = self.campaign.realtime.resolve(bench.realtime)
        try:
            report = require_host(
                cpu,
                self.campaign.realtime.host_check_max_age_s,
                fifo_priority=priority,
                report_path=Path(self.host_report_path) if self.host_report_path else None,
            )
        except HostNotReady as exc:
            raise RuntimeError(f"start refused: {exc}") from exc
        self.add_event("host", f"host check passed ({report.to_dict().get('checked_at')})")

    def _prepare_bench(self, endpoint: dict[str, Any]) -> None:
        """A virtual bench before the worker joins it: injected faults cleared (a fault of an
        earlier run must not trip this one) and this run's session value pinned."""
        from hils.bench.bench_secrets import read_secret_file
        from hils.bench.control import ControlClient

        token = read_secret_file(endpoint["secret_file"]).control
        with ControlClient(endpoint["host"], int(endpoint["control_port"]), token) as ctl:
            before = ctl.status()
            active = {k: v for k, v in before["faults"].items() if v}
            ctl.clear()
            ctl.pin_session(self.session_id)
        if active:
            self.add_event("bench", f"injected faults cleared before the run: {active}")
        codes = before.get("bench", {})
        latched = [
            f"{drive} fault code {codes.get(f'{drive}_fault_code')}"
            for drive in ("inverter", "dyno")
            if codes.get(f"{drive}_fault_code")
        ]
        if latched:  # cleared by the drives once the worker sends Enable = 0, else arm refuses
            self.add_event("bench", "bench reported at start: " + ", ".join(latched))

    def _start_host_monitor(self, ready: dict[str, Any]) -> None:
        from hils.timing.host_monitor import HostMonitor

        pid = ready.get("pid")
        if not pid or self.monitor is not None:
            return
        cpu = ready.get("realtime", {}).get("applied", {}).get("cpu", -1)
        self.monitor = HostMonitor(int(pid), int(cpu)).start()

    def _on_miss(self, info: dict[str, Any]) -> None:
        """A miss the worker reported: what the host did around it, into the record."""
        from hils.timing.host_monitor import explanation_text

        t_to = int(info.get("t_ns", 0))
        span = (int(info.get("skipped", 0)) + 1) * info.get("period_us", 1000.0) * 1e3
        t_from = t_to - int(span + info.get("lateness_us", 0.0) * 1e3)
        host = self.monitor.explain(t_from, t_to) if self.monitor is not None else {}
        if self.recorder is not None:
            info["since_flush_ms"] = (t_to / 1e9 - self.recorder.last_flush_s) * 1e3
        misses = self.record["statistics"].setdefault("misses", [])
        if len(misses) < MAX_MISSES_KEPT:
            misses.append({**info, "host": host})
        self.record["events"].append([info.get("t_s"), "miss", explanation_text(info, host)])

    def add_event(self, kind: str, text: str, t_s: float | None = None) -> None:
        """An event seen by this process (the parent, any thread): into the record at the next
        ``poll`` (at once before the run started)."""
        self._parent_events.append([t_s, kind, text])
        if self.proc is None:
            self._take_parent_events()

    def _take_parent_events(self) -> None:
        if self._parent_events:
            events, self._parent_events = self._parent_events, []
            self.record["events"].extend(events)
            write_record(self.run_dir, self.record)

    # ------------------------------------------------------------------ commands
    def send(self, *cmd: Any) -> None:
        """Send a command to the worker (any thread: a stop from a web route may overlap the
        poll thread's "exit"; the lock keeps the pipe's messages whole)."""
        with self._send_lock:
            if self.conn is not None and not self.done:
                with contextlib.suppress(OSError, EOFError):
                    self.conn.send(cmd)

    def stop(self, who: str = "") -> None:
        """Controlled stop (torque ramps to zero, then the drives are disabled); ``who`` (the
        user or process asking) goes into the run's events."""
        self.stop_requested = True
        if self.campaign.mode == "hils":
            self.send("stop", who)
        elif self.proc is not None and self.proc.is_alive():
            self.proc.terminate()

    def estop(self, who: str = "") -> None:
        """Immediate torque-off and disable, in the worker (the bench watchdog backs it up);
        ``who`` pressed it (the run's events and the trip's text say so)."""
        self.stop_requested = True
        self.send("estop", who)

    # ------------------------------------------------------------------ polling
    def poll(self) -> np.ndarray:
        """Handle messages, record new rows; returns the new ring rows (may be empty)."""
        if self.done:
            return np.zeros((0, len(self.columns)))
        self._take_parent_events()
        self._messages()
        rows = self._rows()
        if self.final is not None and self.proc is not None:
            self.proc.join(STOP_GRACE_S)
            self._end_from_final()
        elif self.proc is not None and not self.proc.is_alive():
            self._messages()
            if self.final is not None:
                self._end_from_final()
            else:
                code = self.proc.exitcode
                why = _exit_reason(code)
                cause = f"worker died ({why})"
                if self.error:
                    cause += ": " + self.error.strip().splitlines()[-1]
                self._finish("aborted", cause)
        elif self.record["status"] == "starting" and time.monotonic() > self.ready_deadline:
            self._cleanup_processes()
            self._finish("failed", f"worker not ready within {READY_TIMEOUT_S:g} s")
        return rows

    def _messages(self) -> None:
        conn = self.conn
        try:
            while conn is not None and conn.poll():
                kind, payload = conn.recv()
                if kind == "ready":
                    self.record["status"] = "running"
                    self.record["started_at"] = utc_now()
                    self.record["realtime"] = payload.get("realtime", {})
                    self.record["worker_pid"] = payload.get("pid")
                    self._start_host_monitor(payload)
                    write_record(self.run_dir, self.record)
                elif kind == "miss":
                    self._on_miss(payload)
                elif kind == "events":
                    ev = self.record["events"]
                    ev.extend([list(e) for e in payload][: max(0, MAX_EVENTS - len(ev))])
                    if any(e[1] in ("trip", "state") for e in payload):
                        write_record(self.run_dir, self.record)
                elif kind == "progress":
                    self.computed_time_s = float(payload["plant_time_s"])
                elif kind == "final":
                    self.final = payload
                elif kind == "error":
                    self.error = payload
        except (EOFError, OSError):
            self.conn = None

    def _rows(self) -> np.ndarray:
        if self.reader is None:
            return np.zeros((0, len(self.columns)))
        rows, _, lost = self.reader.read_new()
        self.rows_lost += lost
        if len(rows):
            self.run_state = int(rows[-1, self.col["run_state"]])
            keep = rows[rows[:, self.col["recording"]] > 0.5]
            if len(keep):
                self.recorder.append(keep)
                self.rows_recorded += len(keep)
        self.recorder.flush_if_due()
        if self.recorder.rows_pending == 0 and self.ring is not None:
            self.ring.mark_durable(self.reader.cursor)  # the worker keeps the rows after it
        return rows

    # ------------------------------------------------------------------ the end
    def _end_from_final(self) -> None:
        f = self.final or {}
        state = f.get("state", "")
        trip = f.get("first_trip")
        if self.campaign.mode == "simulation":
            if self.stop_requested:
                status, cause = "stopped", "operator stop"
            else:
                status, cause = simulation_end(f)
        elif f.get("start_refused"):
            status, cause = "failed", "start refused: " + f["start_refused"]
        elif state == "faulted":
            status = "faulted"
            cause = trip["cause"] if trip else "fault"
        elif self.stop_requested:
            status, cause = "stopped", "operator stop"
        else:
            status, cause = "completed", "end of cycle"
        self.record["first_trip"] = trip
        self._finish(status, cause)

    def _finish(self, status: str, cause: str) -> None:
        if self.done:
            return
        self.done = True
        self._take_parent_events()
        if self.reader is not None:
            with contextlib.suppress(Exception):  # the record must still be written
                self._rows()
        stats = dict(self.final or {})
        stats["telemetry_rows_lost"] = self.rows_lost
        self.record["statistics"] = {**self.record.get("statistics", {}), **stats}
        files = self.record.setdefault("files", {})
        if self.recorder is not None:
            from .recorder import finalize_to_parquet

            self.recorder.close()
            n = finalize_to_parquet(self.run_dir / TRACE_ARROW, self.run_dir / TRACE_PARQUET)
            self.record["statistics"]["rows"] = n
            files.pop("trace_partial", None)
        if (self.run_dir / TRACE_PARQUET).exists():
            files["trace"] = TRACE_PARQUET
            self.record["statistics"].update(trace_summary(self.run_dir / TRACE_PARQUET))
        self.record["status"] = status
        self.record["cause"] = cause
        self.record["ended_at"] = utc_now()
        self._cleanup_processes()
        write_record(self.run_dir, self.record)
        if (self.run_dir / TRACE_PARQUET).exists():
            (self.run_dir / TRACE_ARROW).unlink(missing_ok=True)

    def _keep_off_worker_cpu(self, cpu: int) -> None:
        """This process (the console or ``hils run``, every thread) off the worker's CPU while
        the run lasts (``hils.timing.clock.keep_off_cpu``); the worker pins itself there."""
        from hils.timing.clock import keep_off_cpu

        self._affinity_moved = keep_off_cpu(cpu)

    def _cleanup_processes(self) -> None:
        if self._affinity_moved:
            from hils.timing.clock import restore_affinity

            restore_affinity(self._affinity_moved)
            self._affinity_moved = {}
        if self.monitor is not None:
            self.monitor.stop()
            self.monitor = None
        p = self.proc
        if p is not None and p.is_alive():
            self.send("exit")
            p.join(STOP_GRACE_S)
            if p.is_alive():
                p.kill()
                p.join()
        if self.bench_proc is not None:
            self.bench_proc.stop()
            self.bench_proc = None
        if self.ring is not None:
            self.ring.close()
            self.ring.unlink()
            self.ring = None
            self.reader = None

    def wait(self, poll_s: float = 0.05, timeout_s: float | None = None) -> dict[str, Any]:
        """Poll until the run ends (headless runs, tests); returns the final record."""
        t_end = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.done:
            self.poll()
            if t_end is not None and time.monotonic() > t_end:
                self.stop()
                t_end = None
            time.sleep(poll_s)
        return self.record


def _exit_reason(code: int | None) -> str:
    if code is None:
        return "no exit code"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"
