"""The real-time HILS worker: a spawned process running the fixed-period loop.

Per period (1 ms by default), in this order::

    idle time    frames are received and stamped as they arrive (``BenchLink.receive_until``)
    deadline     absolute-deadline sleep + short spin (``PeriodicClock``); missed periods are
                 counted and skipped, never caught up
    receive      the frames left on the bus, without blocking
    commands     the supervisor's requests (start, stop, estop) from the pipe, without blocking
    sequence     RUNNING only: a step that began or ended acts (its faults on or off, its
                 parameter writes, its events: ``sequence_actions``); a feedback_loss fault
                 holds the readings and ages the feedback, a speed_offset adds to the speed
    plant        RUNNING only: one step of the compiled schedule (``test_sequence``) with the
                 measured speed -> load torque request; a wait that timed out stops the run
    safety       limits, watchdog, state machine, clamp + slew (``SafetySupervisor.update``)
    send         HilsInverterCmd + HilsDynoCmd every period, HilsHeartbeat when due
    telemetry    one row into the shared-memory ring (worker columns + plant signals)

Nothing in the loop touches the database or logging; events (state changes, trips, warnings)
go to the parent through the pipe and into the worker's own journal (``worker_journal``: one
append per batch, only when they happen), so a dead parent loses nothing the worker knew. A
lost bench link (socket reset, hub or bench gone) is a trip "bench link lost" with a controlled
ramp, never an exception out of the loop; the HILS heartbeat goes out at once on every state
change, so the bench learns of a stop within a period. The GC is frozen after set-up.
SCHED_FIFO, CPU affinity and mlockall are applied when the OS permits and the outcome is
reported in the ``ready`` message (and so in the run record).

Parent protocol (``multiprocessing`` pipe): parent -> worker ``("arm",)``, ``("start",)``,
``("stop", who)``, ``("estop", who)`` (``who``: the user or process that asked), ``("exit",)``;
worker -> parent ``("ready", info)``, ``("events", [(t_s, kind, text), ...])``,
``("final", stats)``, ``("error", traceback)``.
A closed pipe (the parent died) trips the run with cause "supervisor lost": the torque ramps
to zero and the drives are disabled before the worker exits, and the worker writes the trace
rows the recorder had not made durable (``trace-tail.arrow``).
"""

from __future__ import annotations

import contextlib
import faulthandler
import math
import os
import select
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import numpy as np

from hils.bench.fault_codes import fault_code_names
from hils.timing.clock import PeriodicClock, apply_realtime_policy, freeze_gc, spin_ns
from hils.timing.idle_poller import IdlePoller
from hils.timing.latency import Histogram

from .columns import N_WORKER_COLUMNS, worker_column_index
from .run_record import WORKER_LOG
from .safety import RunState, SafetyError, SafetySupervisor
from .worker_journal import WorkerJournal
from .worker_reports import WorkerReports

NS_PER_S = 1_000_000_000
TAIL_PERIODS = 50  # periods of disabled zero commands sent after the run ends (50 ms)
ARM_TIMEOUT_S = 10.0  # auto-arm: how long to wait for bench ready + link alive
ARM_SETTLE_PERIODS = 200  # auto-arm only after this many periods without a miss (page faults,
# caches and the bench link warm up first: a stall right after enabling the drives would trip
# the bench's own command watchdog)
PROFILE_ENV = "HILS_WORKER_PROFILE"  # set to a file path: cProfile the loop into it
RECV_MARGIN_NS = 50_000  # stop waiting for frames this long before the spin starts
INF = math.inf
# what a lost bench link raises out of python-can (a reset or closed socket, a hub gone)
LINK_ERRORS = (OSError, can.CanError)


@dataclass
class WorkerConfig:
    """Everything the worker process needs (picklable; built by the run session)."""

    campaign: dict[str, Any]
    bench_file: str
    ring_name: str
    run_dir: str
    models_dir: str | None = None
    bus_overrides: dict[str, Any] = field(default_factory=dict)
    auto_start: bool = True
    session_id: int = 0  # the run's session value carried by every bench frame (0: none)
    # {"host", "port", "secret_file"} of the virtual bench's control channel: the test
    # sequence's bench faults go there (None: a sequence with bench faults is refused)
    bench_control: dict[str, Any] | None = None
    # test hook: at this plant time [s] one period sleeps this long [s] (a provoked miss)
    test_stall: tuple[float, float] | None = None


def worker_main(cfg: WorkerConfig, conn: Any) -> None:
    """Process entry point: run the loop; any exception is reported and written to worker.log."""
    log_path = Path(cfg.run_dir) / WORKER_LOG
    log = open(log_path, "a", buffering=1)  # noqa: SIM115 - lives as long as the process
    sys.stderr = log
    faulthandler.enable(log)
    try:
        loop = HilsLoop(cfg, conn)
        profile_to = os.environ.get(PROFILE_ENV)
        if profile_to:  # diagnostics only: profiling costs the loop its timing
            import cProfile

            cProfile.runctx("loop.run()", globals(), {"loop": loop}, profile_to)
        else:
            loop.run()
    except BaseException:
        tb = traceback.format_exc()
        log.write(tb)
        with contextlib.suppress(OSError, EOFError):
            conn.send(("error", tb))
        raise SystemExit(1) from None


class HilsLoop(WorkerReports):
    """Set-up and the loop of one HILS run (see the module docstring)."""

    link_errors = LINK_ERRORS

    def __init__(self, cfg: WorkerConfig, conn: Any) -> None:
        from hils.bench.bench_link import BenchLink
        from hils.bench.bus import open_bus
        from hils.bench.protocol import new_session
        from hils.bench.settings import load_bench

        from .campaign import parse_campaign
        from .columns import run_columns
        from .hils_plant import HilsPlant
        from .ring import TelemetryRing
        from .safety_config import SafetyConfig

        self.cfg, self.conn = cfg, conn
        c = parse_campaign(cfg.campaign)
        self.campaign = c
        self.bench = load_bench(cfg.bench_file)
        self.dt_s = c.dt_s
        j_d = (
            self.bench.virtual.dynamometer.rotor_inertia_kg_m2
            if c.bench.inertia_compensation
            else 0.0
        )
        self.plant = HilsPlant(
            c,
            compensation_inertia_kg_m2=j_d,
            delay_compensation_s=c.bench.delay_compensation_s,
            models_dir=cfg.models_dir,
        )
        self.plant.warm_up()
        b = self.bench
        self.safety = SafetySupervisor(
            SafetyConfig.from_dict(c.limits, b.ratings, b.feedback_timeout_s, b.safety),
            c.dt_s,
        )
        self.bus = open_bus(self.bench.bus, **cfg.bus_overrides)
        # the run's session, which the run session pinned on the bench before starting us
        self.link = BenchLink(self.bus, self.bench, cfg.session_id or new_session())
        self.ring = TelemetryRing.attach(cfg.ring_name)
        self.ring.claim_writer()
        self.row = np.zeros(self.ring.n_columns)
        n_plant = len(self.plant.signal_names)
        needed = N_WORKER_COLUMNS + n_plant
        if needed != self.ring.n_columns:
            raise ValueError(f"ring has {self.ring.n_columns} columns, the run needs {needed}")
        self.lateness_us = Histogram()
        self.step_time_us = Histogram()
        cpu, priority = c.realtime.resolve(self.bench.realtime)
        self.realtime = apply_realtime_policy(
            None if cpu < 0 else cpu, priority or None, c.realtime.lock_memory
        )
        self.poller: IdlePoller | None = None
        if self.bench.realtime.keep_worker_cpu_busy and "cpu" in self.realtime["applied"]:
            self.poller = IdlePoller(cpu).start()
            if self.poller.refused:
                self.realtime["refused"]["idle_poller"] = self.poller.refused
            else:
                self.realtime["applied"]["idle_poller"] = cpu
        self.columns = run_columns(self.plant.signal_names)
        self.journal = WorkerJournal(cfg.run_dir)
        self.fault_names = fault_code_names(str(self.bench.dbc_path))
        self.fault_codes_seen = (0, 0)
        self.pending_events: list[tuple[float, str, str]] = []
        self._pipe_poll = select.poll()
        self._pipe_poll.register(conn.fileno(), select.POLLIN | select.POLLHUP | select.POLLERR)
        self.auto_start = cfg.auto_start
        self.link_lost = ""  # why the bench link was lost ("" while it is up)
        self.last_recorded_loop_s = -1.0  # loop time of the newest recorded row [s]
        self.misses_reported = self.misses_this_second = self.miss_second = 0
        self.parent_lost = False
        self.recording = False
        self.finish_requested = False
        self.start_refused = ""
        from .bench_faults import BenchFaultChannel
        from .sequence_actions import SequenceActions

        self.fault_channel = BenchFaultChannel.open_for(self.plant.schedule, cfg.bench_control)
        self.actions = SequenceActions(
            self.plant, self.fault_channel.inject if self.fault_channel else None
        )

    # ------------------------------------------------------------------ parent link
    def _send(self, msg: tuple) -> None:
        if self.parent_lost:
            return
        try:
            self.conn.send(msg)
        except (OSError, EOFError, BrokenPipeError):
            self._lose_parent()

    def _lose_parent(self) -> None:
        if not self.parent_lost:
            self.parent_lost = True
            self.safety.external_trip("supervisor_lost", "supervisor lost")
            if self.safety.state in (RunState.IDLE, RunState.STOPPED):
                self.finish_requested = True

    def _lose_bench(self, exc: BaseException) -> None:
        """The bench link is gone (python-can raised): trip, never touch the bus again."""
        if self.link_lost:
            return
        self.link_lost = f"{type(exc).__name__}: {exc}"[:300]
        text = "bench link lost: " + self.link_lost
        self.pending_events.append((self.plant.time_s, "link", text))
        self.safety.external_trip("bench_link_lost", "bench link lost")
        if self.safety.state in (RunState.IDLE, RunState.STOPPED) and not self.finish_requested:
            self.finish_requested = True
            self.start_refused = self.start_refused or "bench link lost"

    def _commands(self, t_s: float) -> None:
        """The parent's commands, if any: one ``poll(0)`` on a poll object made once (the pipe's
        own ``poll()`` builds a selector per call: ~25 us, measured)."""
        if self.parent_lost or not self._pipe_poll.poll(0):
            return
        try:
            while self.conn.poll():
                cmd = self.conn.recv()
                self._command(cmd[0], t_s, str(cmd[1]) if len(cmd) > 1 else "")
        except (OSError, EOFError):
            self._lose_parent()

    def _command(self, name: str, t_s: float, who: str = "") -> None:
        s = self.safety
        if who and name in ("stop", "estop"):
            self.pending_events.append((t_s, "command", f"{name} requested by {who}"))
        try:
            if name == "arm":
                s.arm(inverter_ready=self.link.inverter_ready, dyno_ready=self.link.dyno_ready)
            elif name == "start":
                if s.state is RunState.IDLE:
                    s.arm(inverter_ready=self.link.inverter_ready, dyno_ready=self.link.dyno_ready)
                s.start()
                self.recording = True
            elif name == "stop":
                if s.state in (RunState.ARMED, RunState.RUNNING):
                    s.stop()
                elif s.state is RunState.IDLE:
                    self.finish_requested = True
            elif name == "estop":
                s.estop(who)
            elif name == "exit":
                self.finish_requested = True
        except SafetyError:
            pass  # the supervisor has logged it as a "refused" event

    # ------------------------------------------------------------------ the loop
    def run(self) -> None:
        link, plant, safety, ring, row = self.link, self.plant, self.safety, self.ring, self.row
        self._send(("ready", {"realtime": self.realtime, "pid": _pid()}))
        period_ns = int(round(self.dt_s * NS_PER_S))
        clock = PeriodicClock(period_ns, spin_ns(period_ns))
        tail = 0
        misses_seen = settled_since = 0
        arm_deadline = time.monotonic() + ARM_TIMEOUT_S
        step_ns = 0
        phases = [0, 0, 0, 0, 0]  # the previous step's receive/plant/safety/send/telemetry [ns]
        n_p = len(plant.signal_names)
        C = worker_column_index(n_p)
        i_loop, i_state, i_rec = C["loop_time_s"], C["run_state"], C["recording"]
        i_late, i_step, i_miss = C["lateness_us"], C["step_time_us"], C["missed_periods"]
        i_speed, i_torque = C["speed_measured_rad_per_s"], C["torque_measured_Nm"]
        i_cspeed, i_ctorque = C["speed_command_rad_per_s"], C["torque_command_Nm"]
        i_rspeed, i_rtorque = C["speed_request_rad_per_s"], C["torque_request_Nm"]
        i_enable, i_age = C["command_enable"], C["feedback_age_ms"]
        i_rej, i_txe = C["can_rx_rejected"], C["can_tx_errors"]
        i_warn, i_bench = C["warning_mask"], C["bench_state"]
        i_sidx, i_stime = C["step_index"], C["step_time_s"]
        player, actions, faults = plant.player, self.actions, self.fault_channel
        late_ns = period_ns // 2  # a wake this late is reported like a skipped period
        stall = self.cfg.test_stall
        freeze_gc()
        clock.reset()
        last_state = safety.state
        while True:
            if not self.link_lost:
                try:
                    link.receive_until(clock.next_deadline_ns - clock.spin_ns - RECV_MARGIN_NS)
                except LINK_ERRORS as exc:
                    self._lose_bench(exc)
            lateness_ns, skipped = clock.wait()
            t0 = time.monotonic_ns()
            if skipped or lateness_ns > late_ns:
                self._miss(t0, skipped, lateness_ns, step_ns, phases, clock)
            if not self.link_lost:
                try:
                    link.poll()
                except LINK_ERRORS as exc:
                    self._lose_bench(exc)
                if link.lost is not None:  # the link saw its socket die (it never raises)
                    self._lose_bench(ConnectionError(link.lost))
            t_loop = clock.deadline_index * self.dt_s
            self._commands(t_loop)
            state = safety.state
            if clock.misses != misses_seen:
                misses_seen, settled_since = clock.misses, clock.periods
            if (
                self.auto_start
                and state is RunState.IDLE
                and not self.finish_requested
                and clock.periods - settled_since >= ARM_SETTLE_PERIODS
            ):
                self._auto_arm(t_loop, arm_deadline)
                state = safety.state
            t1 = time.monotonic_ns()
            age = link.feedback_age_s(t1)  # after the poll: no frame is newer than t1
            speed = link.speed_measured_rad_per_s
            torque_meas = link.torque_measured_Nm
            if state is RunState.RUNNING:
                if player.transitions:  # a step began or ended: its faults, writes, events
                    actions.apply(player.take())
                    self.pending_events += actions.take_events()
                speed, torque_meas, age = actions.sense(speed, torque_meas, age, t1 / NS_PER_S)
                step_idx, step_start = player.step_index, player.step_start_s  # this row's
                torque_req = plant.step(speed)
                speed_req = plant.speed_target()
                if player.stop_requested:
                    player.stop_requested = False
                    safety.stop()
                elif plant.finished:
                    safety.stop()
                if stall is not None and plant.time_s >= stall[0]:  # test hook: a stall
                    time.sleep(stall[1])
                    stall = None
            else:
                torque_req = 0.0
                speed_req = 0.0
                step_idx, step_start = player.step_index, player.step_start_s
            t2 = time.monotonic_ns()
            if link.inverter_fault or link.dyno_fault:
                self._fault_details()
            cmd = safety.update(
                plant.time_s,
                speed,
                torque_meas,
                torque_req,
                speed_req,
                age,
                plant.ok,
                link.inverter_fault,
                link.dyno_fault,
                t_loop,
            )
            state = safety.state
            if state is not last_state:  # the bench hears of a stop or trip at once
                link.next_heartbeat_ns = 0
                last_state = state
            t3 = time.monotonic_ns()
            if not self.link_lost:
                try:
                    link.send_commands(cmd.speed_rad_per_s, cmd.torque_Nm, cmd.enable, t3)
                    link.send_heartbeat_if_due(int(state), t3)
                except LINK_ERRORS as exc:
                    self._lose_bench(exc)
            if faults is not None and t3 >= faults.next_keepalive_ns:
                faults.keepalive(t3)
            if safety.events or self.pending_events:
                self._flush_events(plant.error)
            t4 = time.monotonic_ns()
            row[i_loop] = t_loop
            row[i_state] = int(state)
            row[i_rec] = 1.0 if self.recording else 0.0
            row[i_late] = lateness_ns / 1000.0
            row[i_step] = step_ns / 1000.0
            row[i_miss] = clock.misses
            row[i_speed] = speed
            row[i_torque] = torque_meas
            row[i_cspeed] = cmd.speed_rad_per_s
            row[i_ctorque] = cmd.torque_Nm
            row[i_rspeed] = speed_req
            row[i_rtorque] = torque_req
            row[i_enable] = 1.0 if cmd.enable else 0.0
            row[i_age] = age * 1e3 if age < INF else -1.0
            row[i_rej] = link.rx_rejected
            row[i_txe] = link.tx_errors
            row[i_warn] = safety.warning_mask
            row[i_bench] = link.bench_state
            row[i_sidx] = step_idx
            row[i_stime] = plant.time_s - step_start
            row[:n_p] = plant.signals
            ring.write(row)
            if self.recording:
                self.last_recorded_loop_s = t_loop
            t5 = time.monotonic_ns()
            step_ns = t5 - t0
            phases[0], phases[1], phases[2] = t1 - t0, t2 - t1, t3 - t2
            phases[3], phases[4] = t4 - t3, t5 - t4
            self.lateness_us.add_ns(lateness_ns)
            self.step_time_us.add_ns(step_ns)
            ended = state in (RunState.STOPPED, RunState.FAULTED) and not safety.ramping
            if ended or (self.finish_requested and state in (RunState.IDLE, RunState.STOPPED)):
                if self.recording:
                    self.recording = False
                tail += 1
                if tail >= TAIL_PERIODS:
                    break
        self._shutdown(clock)

    def _auto_arm(self, t_s: float, deadline: float) -> None:
        """Headless runs arm and start as soon as the permissives hold (or fault on timeout)."""
        link, s = self.link, self.safety
        blockers = s.arm_blockers(inverter_ready=link.inverter_ready, dyno_ready=link.dyno_ready)
        if not blockers:
            s.arm(inverter_ready=link.inverter_ready, dyno_ready=link.dyno_ready)
            s.start()
            self.recording = True
        elif time.monotonic() > deadline:
            self.pending_events.append((t_s, "refused", "start refused: " + "; ".join(blockers)))
            self.auto_start = False
            self.finish_requested = True
            self.start_refused = "; ".join(blockers)


def _pid() -> int:
    import os

    return os.getpid()
