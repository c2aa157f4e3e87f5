"""The calibration manager: one calibration at a time per server, in a thread, on the study
engine's cluster settings (``dask_scheduler``, ``study_workers``, ``studies_models_path``)::

    with dask_client(settings.dask_scheduler, settings.study_workers) as client:
        calibrate(checked, DaskEvaluator(client, ...), on_batch)

The row goes ``queued`` (inserted by ``start``) -> ``running`` (the thread started) -> ``done``,
``failed`` (with the error) or ``cancelled``; its progress is written at most
``PROGRESS_PERIOD_S`` apart (the manager's own copy is fresher: ``progress_of``). ``cancel``
(any thread) stops the fit between two evaluation batches. The start and the end are audited
(``calibration.start``, ``calibration.cancel``, ``calibration.end``).

The same slot as a study: under the run manager's lock a calibration is refused while a HILS
run is active or starting, a study runs, or another calibration runs; while one runs a HILS
start is refused (``hils_blocker``, which ``HilsBlockers`` puts beside the study manager's in
``RunManager.studies``). A calibration left queued or running at a server restart becomes
``interrupted`` (``calibration_store.mark_interrupted``, called by the lifespan).
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from sqlalchemy.orm import Session, sessionmaker

from hils.app.core import audit
from hils.app.core.settings import Settings
from hils.app.core.tables import User, utc_now
from hils.calibration.calibration_check import CheckedCalibration

from . import calibration_store
from .calibration_table import CalibrationRow

if TYPE_CHECKING:
    from hils.app.runs.run_manager import RunManager
    from hils.app.studies.study_manager import StudyManager
    from hils.calibration.fit import FitProgress

log = logging.getLogger("hils.app.calibrations")

PROGRESS_PERIOD_S = 0.5  # progress into the row at most 2 Hz
STOP_WAIT_S = 10.0  # at shutdown: wait this long for the cancelled calibration's thread


class CalibrationConflict(RuntimeError):
    """The calibration cannot start (or be cancelled) now: answered 409 with the reason."""


@dataclass
class CalibrationJob:
    calibration_id: int
    name: str
    checked: CheckedCalibration
    progress: dict[str, Any]
    evaluator: Any = None
    cancel_requested: bool = False
    last_write_s: float = 0.0
    thread: threading.Thread | None = None
    done: threading.Event = field(default_factory=threading.Event)


class HilsBlockers:
    """``RunManager.studies``: the first reason any of the managers gives against a HILS start."""

    def __init__(self, *managers: Any) -> None:
        self.managers = managers

    def hils_blocker(self) -> str | None:
        for m in self.managers:
            why = m.hils_blocker()
            if why is not None:
                return str(why)
        return None


class CalibrationManager:
    def __init__(
        self,
        settings: Settings,
        session_factory: sessionmaker[Session],
        run_manager: RunManager | None = None,
        study_manager: StudyManager | None = None,
    ) -> None:
        self.settings = settings
        self.session_factory = session_factory
        self.run_manager = run_manager
        self.study_manager = study_manager
        self._lock = run_manager._lock if run_manager is not None else threading.Lock()
        self.job: CalibrationJob | None = None
        self._stopping = False

    # ------------------------------------------------------------------ queries (any thread)
    def running(self) -> CalibrationJob | None:
        return self.job

    def progress_of(self, calibration_id: int) -> dict[str, Any] | None:
        job = self.job
        return (
            dict(job.progress) if job is not None and job.calibration_id == calibration_id else None
        )

    def hils_blocker(self) -> str | None:
        """Why a HILS run may not start now (a calibration runs), or None."""
        job = self.job
        if job is None:
            return None
        return (
            f"calibration {job.name!r} (id {job.calibration_id}) is running on this server's "
            "CPUs: cancel it or wait until it ends before a HILS run"
        )

    def _refusal(self) -> str | None:
        """Why a calibration may not start now (called under the lock)."""
        if self.job is not None:
            j = self.job
            return f"calibration {j.name!r} (id {j.calibration_id}) is running: one at a time"
        sm = self.study_manager
        study = sm.running() if sm is not None else None
        if study is not None:
            return f"study {study.name!r} (id {study.study_id}) is running: a calibration waits"
        rm = self.run_manager
        if rm is not None:
            hils = rm.hils_run_locked()
            if hils is not None:
                return (
                    f"HILS run {hils.run_id} is active on the bench: calibrations never run on "
                    "the real-time PC's CPUs during a HILS run"
                )
        return None

    # ------------------------------------------------------------------ commands
    def start(self, db: Session, checked: CheckedCalibration, user: User) -> CalibrationRow:
        """Reserve the slot, insert the row (audited, committed), start the thread."""
        if self._stopping:
            raise CalibrationConflict("the server is stopping")
        spec = checked.spec
        progress = {
            "evaluations": 0,
            "max_evaluations": spec.max_evaluations,
            "iteration": 0,
            "cost": None,
            "best_cost": None,
            "elapsed_s": 0.0,
        }
        with self._lock:
            why = self._refusal()
            if why is not None:
                raise CalibrationConflict(why)
            job = CalibrationJob(0, spec.name, checked, progress)
            self.job = job
        try:
            row = calibration_store.add(db, spec.name, spec.to_dict(), user.username)
            row.progress = progress
            job.calibration_id = row.id
            audit.record(
                db,
                user,
                "calibration.start",
                f"calibration:{row.id}",
                {"name": spec.name, "machine": spec.machine, "cycle": spec.cycle},
            )
            db.commit()
        except BaseException:
            db.rollback()
            with self._lock:
                self.job = None
            raise
        job.thread = threading.Thread(
            target=self._run, args=(job,), name=f"calibration-{row.id}", daemon=True
        )
        job.thread.start()
        return row

    def cancel(self, db: Session, row: CalibrationRow, user: User | None) -> CalibrationRow:
        """Ask the running calibration to stop (``cancelled`` once it has)."""
        job = self.job
        if job is None or job.calibration_id != row.id:
            raise CalibrationConflict(f"calibration {row.name!r} (id {row.id}) is not running")
        job.cancel_requested = True
        if job.evaluator is not None:
            job.evaluator.cancel()
        audit.record(db, user, "calibration.cancel", f"calibration:{row.id}", {"name": row.name})
        db.commit()
        return row

    def stop(self) -> None:
        """Shutdown: cancel the running calibration and wait briefly for its thread."""
        self._stopping = True
        job = self.job
        if job is None:
            return
        job.cancel_requested = True
        if job.evaluator is not None:
            job.evaluator.cancel()
        if not job.done.wait(STOP_WAIT_S):
            log.warning("calibration %s did not stop in %g s", job.calibration_id, STOP_WAIT_S)

    # ------------------------------------------------------------------ the thread
    def _run(self, job: CalibrationJob) -> None:
        from hils.calibration.calibrate import calibrate
        from hils.calibration.evaluation import Cancelled, DaskEvaluator
        from hils.studies.cluster import dask_client

        status, error, result = "failed", None, None
        try:
            self._write(job, status="running", started_at=utc_now())
            checked = job.checked
            ref = checked.reference
            a, b = checked.window_s
            times = ref.time_s[(ref.time_s >= a) & (ref.time_s <= b)]
            shared = self.settings.studies_models_path
            with dask_client(self.settings.dask_scheduler, self.settings.study_workers) as client:
                job.evaluator = DaskEvaluator(
                    client,
                    checked.campaign(),
                    times,
                    [s.name for s in checked.spec.signals],
                    checked.models_dir,
                    models_path=str(shared) if shared else None,
                )
                if job.cancel_requested:
                    raise Cancelled("cancelled before the first evaluation")
                outcome = calibrate(checked, job.evaluator, lambda _w, p: self._on_batch(job, p))
            status, result = "done", outcome.result
        except Cancelled:
            status = "cancelled"
        except Exception as exc:
            log.exception("calibration %s failed", job.calibration_id)
            status, error = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            self._end(job, status, error, result)

    def _on_batch(self, job: CalibrationJob, p: FitProgress) -> None:
        job.progress = p.as_dict()
        now = time.monotonic()
        if now - job.last_write_s < PROGRESS_PERIOD_S:
            return
        job.last_write_s = now
        try:
            self._write(job, progress=job.progress)
        except Exception:  # progress not stored must not stop the fit
            log.exception("calibration %s: progress not stored", job.calibration_id)

    def _write(self, job: CalibrationJob, **values: Any) -> None:
        with self.session_factory() as db:
            row = calibration_store.get(db, job.calibration_id)
            if row is not None:
                for k, v in values.items():
                    setattr(row, k, v)
                db.commit()

    def _end(
        self, job: CalibrationJob, status: str, error: str | None, result: dict[str, Any] | None
    ) -> None:
        try:
            with self.session_factory() as db:
                row = calibration_store.get(db, job.calibration_id)
                if row is not None:
                    row.status, row.error, row.ended_at = status, error, utc_now()
                    row.progress, row.result = job.progress, result
                    detail: dict[str, Any] = {"name": job.name, "status": status}
                    if error:
                        detail["error"] = error
                    if result is not None:
                        detail["machine_written"] = result.get("machine_written")
                        detail["evaluations"] = result.get("evaluations")
                    audit.record(
                        db, None, "calibration.end", f"calibration:{job.calibration_id}", detail
                    )
                    db.commit()
        except Exception:
            log.exception("calibration %s: its end was not stored", job.calibration_id)
        finally:
            with self._lock:
                if self.job is job:
                    self.job = None
            job.done.set()
