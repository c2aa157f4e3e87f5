"""The run manager: starts runs of campaigns, polls them, streams them, records them.

``RunManager(settings, session_factory)`` lives for the server's lifetime (``await start()`` in
the lifespan, ``await stop()`` at shutdown). It owns at most one HILS run (the bench has one
motor: a second start is refused, ``RunConflict`` -> 409) and up to ``MAX_SIMULATION_RUNS``
simulation runs at a time.

Threads: the routes (sync, FastAPI's thread pool) call ``start_run``/``stop_run``/``estop``;
each run gets one task on the event loop and one executor thread of its own, in which its
``RunSession`` is started and polled (``start()`` blocks for seconds; ``poll()`` normally takes
well under a millisecond, but at the end of a run it converts the trace and joins processes).
Stop and e-stop are sent to the worker at once from the caller's thread (a pipe send), never
queued behind a poll.

Per run::

    start_run: run row (status "created", the campaign frozen) + audit entry, committed
    task:      [HILS] virtual bench up (one for the server, started on demand, restarted if it
               died or a campaign needs another bench/machine) -> RunSession.start() -> every
               POLL_S: poll() -> rows to the live publisher and the 3D scene, health/alarms, status
               changes into the row -> at the end the final record into the row (status, cause,
               times, statistics, first_trip) and its events into run_events -> a test
               campaign's run is judged (``run_judging``; phase "judging"), its verdict and
               assessments into the row and run_assessments (``run_results``)

Shutdown stops every run safely: stop (torque ramps to zero), wait ``SHUTDOWN_STOP_S``, then
e-stop, wait ``SHUTDOWN_ESTOP_S``, then the worker is killed (the bench's watchdog disables the
drives when the commands stop); then the virtual bench is stopped.

Trip latch (``trip_latch``): a HILS start is refused while a tripped run is unacknowledged; the
latch is pushed to every viewer with the live state (``refresh_latch`` after each HILS run and
each acknowledgement). Alarm latch (``alarm_latch``): every new "warning"/"warning_cleared"
event of a HILS run becomes (or updates) an alarm row after the poll that brought it
(``_take_alarms``, through ``alarm_latch.take_events``), and the alarms latched until an
operator acknowledges them are pushed to every viewer (``refresh_alarms`` after a change and
each acknowledgement); they do not block starts. The virtual bench lives only as long as a
HILS run needs it: started for the run, stopped when it ends (no bench process listens between
runs).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError
from sqlalchemy.orm import Session, sessionmaker

from hils.app.core.settings import Settings
from hils.app.core.tables import Run, User
from hils.app.live.console import ConsoleLive
from hils.app.runs import alarm_latch, run_results, run_store, trip_latch
from hils.app.runs.active_run import ActiveRun
from hils.app.runs.bench_manager import BenchManager
from hils.app.runs.bench_queue import BenchQueue
from hils.app.runs.run_health import RunHealth
from hils.app.runs.run_judging import judge_finished_run
from hils.app.runs.run_phase import CyclePlan
from hils.realtime.campaign import Campaign
from hils.realtime.run_record import FINAL_STATUSES
from hils.realtime.session import RunSession, new_run_id
from hils.timing.host_check import REPORT_FILE as HOST_REPORT_FILE

log = logging.getLogger("hils.app.runs")

POLL_S = 0.02  # the session's poll period (its ring holds 32 s: any hiccup is caught up)
STATE_PERIOD_S = 0.25  # health/alarms pushed to viewers at most this often
MAX_SIMULATION_RUNS = 2  # the machine has 2 cores; the HILS worker owns one
SHUTDOWN_STOP_S = 15.0
SHUTDOWN_ESTOP_S = 5.0


class RunConflict(RuntimeError):
    """The run cannot start now (a HILS run is active, or too many simulation runs)."""


class RunManager:
    def __init__(self, settings: Settings, session_factory: sessionmaker[Session]) -> None:
        self.settings = settings
        self.session_factory = session_factory
        # the live stream: a publisher off the event loop with the console's hub (+ NATS)
        self.hub = ConsoleLive(
            broker_url=settings.live_broker, subject_prefix=settings.live_subject_prefix
        )
        self.scene: Any = None  # hils.app.scene.scene.SceneService, when the app has one
        self.active: dict[str, ActiveRun] = {}
        self.loop: asyncio.AbstractEventLoop | None = None
        self.bench = BenchManager(settings)
        self.host_check_service: Any = None  # routes/host.py's HostCheckService, once used
        self.steps_total = 0  # HILS rows polled since the server started
        self.missed_periods_total = 0  # of finished HILS runs
        self._lock = threading.Lock()
        self._stopping = False
        self.queue = BenchQueue(self)  # unattended runs, one after another (bench_queue.py)
        self.studies: Any = None  # the app's study_manager.StudyManager (HILS starts check it)

    # ------------------------------------------------------------------ lifetime
    async def start(self) -> None:
        self.loop = asyncio.get_running_loop()
        self.hub.start()
        await asyncio.to_thread(self.refresh_latch)
        await asyncio.to_thread(self.refresh_alarms)
        await self.queue.start()

    def host_check_busy(self) -> bool:
        """A host check (``routes/host.py``) is running its probe on the worker's CPU."""
        service = self.host_check_service
        return service is not None and service.busy()

    def refresh_latch(self) -> dict[str, Any] | None:
        """Read the trip latch from the database and push it to every viewer."""
        with self.session_factory() as db:
            latch = trip_latch.latched(db)
        try:
            self.hub.set_latch(latch)
        except ValidationError:  # a trip record of another shape (an older version's run)
            log.exception(
                "trip latch of run %s: its trips are not LiveTrip", latch and latch["run_id"]
            )
            assert latch is not None
            self.hub.set_latch({**latch, "first_trip": None, "trips": [], "bench_faults": {}})
        return latch

    def refresh_alarms(self) -> dict[str, Any]:
        """Read the alarm latch from the database and push it to every viewer."""
        with self.session_factory() as db:
            alarms = alarm_latch.summary(db)
        self.hub.set_alarm_latch(alarms)
        return alarms

    def record_alarms(self, run_id: str, events: list[Any]) -> int:
        """Worker events of a HILS run into alarms (``alarm_latch.take_events``) and, when any
        changed, the alarm latch to every viewer; returns the events taken."""
        with self.session_factory() as db:
            n = alarm_latch.take_events(db, run_id, events)
        if n:
            self.refresh_alarms()
        return n

    async def _take_alarms(self, run: ActiveRun) -> None:
        """The run's events not seen yet that raise or clear an alarm (HILS runs)."""
        if run.mode != "hils" or run.session is None:
            return
        events = run.session.record.get("events") or []
        new, run.events_seen = events[run.events_seen :], len(events)
        if any(len(e) >= 3 and e[1] in alarm_latch.EVENT_KINDS for e in new):
            try:
                await asyncio.to_thread(self.record_alarms, run.run_id, list(new))
            except Exception:  # an alarm not recorded must not stop the run
                log.exception("run %s: alarms not recorded", run.run_id)

    async def stop(self) -> None:
        self._stopping = True
        await self.queue.stop()  # starts nothing more; its state stays in the database
        runs = list(self.active.values())
        for r in runs:
            self._request_stop(r)
        await self._wait_runs(runs, SHUTDOWN_STOP_S)
        for r in runs:
            if not r.done.is_set():
                log.warning("run %s did not stop in %g s: e-stop", r.run_id, SHUTDOWN_STOP_S)
                self._request_estop(r)
        await self._wait_runs(runs, SHUTDOWN_ESTOP_S)
        for r in runs:
            if not r.done.is_set() and r.session is not None and r.session.proc is not None:
                log.error("run %s still going after e-stop: killing its worker", r.run_id)
                with contextlib.suppress(Exception):
                    r.session.proc.kill()
        await self._wait_runs(runs, SHUTDOWN_ESTOP_S)
        await asyncio.to_thread(self.bench.stop)
        await self.hub.stop()

    @staticmethod
    async def _wait_runs(runs: list[ActiveRun], timeout_s: float) -> None:
        tasks = [r.task for r in runs if r.task is not None and not r.task.done()]
        if tasks:
            await asyncio.wait(tasks, timeout=timeout_s)

    # ------------------------------------------------------------------ queries
    def hils_run(self) -> ActiveRun | None:
        with self._lock:
            return self.hils_run_locked()

    def hils_run_locked(self) -> ActiveRun | None:
        """The active HILS run, for a caller that holds ``_lock`` (the studies' and the
        calibrations' managers share it)."""
        return next((r for r in self.active.values() if r.mode == "hils"), None)

    def get(self, run_id: str) -> ActiveRun | None:
        with self._lock:
            return self.active.get(run_id)

    # ------------------------------------------------------------------ commands (any thread)
    def start_run(
        self,
        db: Session,
        campaign: Campaign,
        campaign_id: int | None,
        user: User,
        campaign_version: int | None = None,
    ) -> Run:
        """Reserve the slot, write the run row and its audit entry, then launch the run
        (``campaign_version``: the stored campaign's version ``campaign`` was read from)."""
        if self.loop is None or self._stopping:
            raise RunConflict("the run manager is not running (server starting or stopping)")
        run_id = new_run_id()
        run_dir = Path(self.settings.runs_dir).resolve() / run_id
        if campaign.mode == "hils":
            blocker = trip_latch.start_blocker(db)
            if blocker is None and self.host_check_busy():
                blocker = "a host check is measuring the worker's CPU: start when it is done"
            if blocker is not None:
                raise RunConflict(blocker)
        with self._lock:
            if campaign.mode == "hils":
                hils = self.hils_run_locked()
                if hils is not None:
                    raise RunConflict(f"HILS run {hils.run_id} is active on the bench")
                study = self.studies.hils_blocker() if self.studies is not None else None
                if study is not None:  # a study on the embedded cluster has the CPUs
                    raise RunConflict(study)
            else:
                n = sum(r.mode == "simulation" for r in self.active.values())
                if n >= MAX_SIMULATION_RUNS:
                    raise RunConflict(f"{n} simulation runs are going (at most {n} at a time)")
            run = ActiveRun(
                run_id,
                campaign.mode,
                campaign,
                run_dir,
                user.username,
                ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"run-{run_id}"),
            )
            self.active[run_id] = run
        try:
            row = run_store.create_run(
                db, run_id, campaign, campaign_id, user, run_dir, campaign_version
            )
        except BaseException:
            db.rollback()
            self._forget(run)
            raise
        self.loop.call_soon_threadsafe(self._spawn, run)
        return row

    async def _db(self, fn: Any, *args: Any) -> None:
        await asyncio.to_thread(fn, self.session_factory, *args)

    def _spawn(self, run: ActiveRun) -> None:
        run.task = asyncio.get_running_loop().create_task(self._drive(run), name=run.run_id)

    def stop_run(self, run_id: str, who: str = "") -> ActiveRun | None:
        """Controlled stop of an active run; None if it is not active. ``who``: the user."""
        run = self.get(run_id)
        if run is not None:
            self._request_stop(run, who)
        return run

    def estop(self, who: str = "") -> list[str]:
        """E-stop every active HILS run at once; returns their ids. ``who``: the user."""
        with self._lock:
            runs = [r for r in self.active.values() if r.mode == "hils"]
        for r in runs:
            self._request_estop(r, who)
        return [r.run_id for r in runs]

    def _request_stop(self, run: ActiveRun, who: str = "") -> None:
        run.stop_requested = True
        run.stop_by = run.stop_by or who
        if run.session is not None and run.started:
            run.session.stop(who)

    def _request_estop(self, run: ActiveRun, who: str = "") -> None:
        run.stop_requested = run.estop_requested = True
        run.estop_by = run.estop_by or who
        if run.session is not None:
            run.session.estop(who)  # the pipe may already exist while the worker starts

    # ------------------------------------------------------------------ one run
    async def _drive(self, run: ActiveRun) -> None:
        loop = asyncio.get_running_loop()
        try:
            await self._launch(run, loop)
            while run.session is not None and not run.session.done:
                t0 = time.perf_counter()
                rows = await loop.run_in_executor(run.executor, run.session.poll)
                if not run.session.done:  # the last poll finalizes the trace: not counted
                    run.poll_time_max_s = max(run.poll_time_max_s, time.perf_counter() - t0)
                status = self._after_poll(run, rows)
                await self._take_alarms(run)
                if status is not None:  # starting -> running: into the row (awaited, in order)
                    started = run.session.record.get("started_at")
                    await self._db(run_store.write_status, run.run_id, status, started)
                await asyncio.sleep(max(0.0, POLL_S - (time.perf_counter() - t0)))
        except Exception as exc:  # the session records set-up failures; this is the rest
            log.exception("run %s failed", run.run_id)
            if run.session is None or not run.session.done:
                cause = f"{type(exc).__name__}: {exc}"
                await self._db(run_store.write_end, run.run_id, "failed", cause)
        finally:
            try:
                await self._take_alarms(run)  # the last poll's events (the alarms stay latched)
                if run.session is not None and run.session.done:
                    await self._db(
                        run_store.write_final,
                        run.run_id,
                        run.session.record,
                        run.poll_time_max_s,
                    )
                if run.campaign.is_test:
                    await self._judge(run)
            finally:
                self._finish(run)
                if run.mode == "hils":
                    await self._after_hils_run()
                await self.queue.run_ended(run.run_id)  # the bench queue settles it, goes on

    async def _judge(self, run: ActiveRun) -> None:
        """Judge a finished test run in its executor thread (``run_judging``: a HILS run's
        simulation reference first) and store the verdict and assessments; viewers see the
        phase "judging" meanwhile. Nothing here may lose the run: failures are logged."""
        run.judging = True
        if run.session is not None:  # the final status, as the row has it now
            run.status = run.session.record.get("status", run.status)
        if run.mode == "hils":
            self._push_state(run)
        models_dir = Path(self.settings.models_dir) if self.settings.models_dir else None
        try:
            loop = asyncio.get_running_loop()
            judgement = await loop.run_in_executor(
                run.executor,
                judge_finished_run,
                run.campaign,
                run.run_dir,
                models_dir,
                lambda rid: run_results.run_dir_of(self.session_factory, rid),
            )
            await self._db(
                run_results.write_verdict,
                run.run_id,
                judgement.verdict,
                judgement.message,
                judgement.result,
            )
        except Exception:
            log.exception("run %s: its verdict could not be stored", run.run_id)
        finally:
            run.judging = False

    async def _after_hils_run(self) -> None:
        """The bench is not needed any more (stop it), and the latch may have changed."""
        try:
            if self.hils_run() is None:
                await asyncio.to_thread(self.bench.stop)
            await asyncio.to_thread(self.refresh_latch)
        except Exception:  # the run's record is written; this must not mask it
            log.exception("after the HILS run: bench stop or latch refresh failed")

    async def _launch(self, run: ActiveRun, loop: asyncio.AbstractEventLoop) -> None:
        c = run.campaign
        endpoint = None
        # the planned plant time and the cycle's phases: progress of either mode
        run.plan = await asyncio.to_thread(CyclePlan.of, c, self.settings.models_dir)
        if c.mode == "hils":  # viewers see the start's phases from the first second
            run.status = "starting" if c.bench.start_virtual else run.status
            self._push_state(run)
        if c.mode == "hils" and c.bench.start_virtual:
            await self._db(run_store.write_status, run.run_id, "starting", None)
            endpoint = await loop.run_in_executor(run.executor, self.bench.ensure, c)
        run.session = RunSession(
            c,
            run.run_dir,
            run.run_id,
            models_dir=self.settings.models_dir,
            bench_endpoint=endpoint,
            host_report_path=Path(self.settings.data_dir) / HOST_REPORT_FILE,
        )
        if run.stop_requested:  # stopped (or e-stopped) while waiting for the bench
            await self._db(
                run_store.write_end,
                run.run_id,
                "stopped",
                "stopped before it started",
            )
            run.session = None
            return
        if c.mode == "hils":
            run.health = RunHealth([])
            self._scene_machine(c)
        await loop.run_in_executor(run.executor, run.session.start)
        run.started = True
        if c.mode == "hils":
            run.health = RunHealth(run.session.columns)
            self.hub.publish_run(
                run.run_id,
                "hils",
                run.session.columns,
                1.0 / c.dt_s,
                duration_s=run.plan.duration_s,
                cycle_duration_s=run.plan.cycle_duration_s,
                phases=run.plan.phases,
            )
            self._push_state(run)
        if run.estop_requested:
            run.session.estop(run.estop_by)
        elif run.stop_requested:
            run.session.stop(run.stop_by)

    def _after_poll(self, run: ActiveRun, rows: np.ndarray) -> str | None:
        """Rows to viewers and the scene, health and alarms; returns a new status (or None)."""
        s = run.session
        assert s is not None
        status = s.record.get("status", run.status)
        changed = None
        if status != run.status and status not in FINAL_STATUSES:
            run.status = changed = status
        if run.mode != "hils" or run.health is None:
            return changed
        if len(rows):
            run.last_row = rows[-1]
            run.health.feed(rows)
            self.steps_total += len(rows)
            self.hub.push_rows(rows)
            if self.scene is not None:
                try:
                    self.scene.update(s.columns, rows[-1])
                except Exception:  # the 3D view must never stop a run
                    log.exception("scene update failed")
                    self.scene = None
        now = time.monotonic()
        if now - run.state_sent_s >= STATE_PERIOD_S or changed:
            run.state_sent_s = now
            self._push_state(run)
        return changed

    def _push_state(self, run: ActiveRun) -> None:
        """The run's live status, health and alarms to every viewer (HILS runs)."""
        live = run.live_status()
        health = live.pop("health")
        events = run.session.record.get("events", []) if run.session is not None else []
        alarms = run.health.alarms(events) if run.health is not None else []
        try:  # validated into hils.app.schemas.live: a bug there must not stop the run
            self.hub.set_state({"run_id": run.run_id, "mode": run.mode, **live}, health, alarms)
        except ValidationError:
            log.exception("run %s: live state not sent", run.run_id)

    def _finish(self, run: ActiveRun) -> None:
        s = run.session
        if run.mode == "hils":
            status = s.record.get("status", "aborted") if s is not None else "failed"
            self.hub.end_run(run.run_id, status)
            if run.health is not None:
                self.missed_periods_total += int(run.health.last.get("missed_periods", 0) or 0)
            ended = {"run_id": run.run_id, "mode": "hils", "status": status, "phase": "ended"}
            self.hub.set_state(ended, {}, [])
        self._forget(run)
        run.done.set()

    def _forget(self, run: ActiveRun) -> None:
        with self._lock:
            self.active.pop(run.run_id, None)
        run.executor.shutdown(wait=False)

    def _scene_machine(self, c: Campaign) -> None:
        if self.scene is not None and hasattr(self.scene, "set_machine"):
            try:
                self.scene.set_machine(c.machine, c.machine_overrides)
            except Exception:
                log.exception("scene set_machine failed")
