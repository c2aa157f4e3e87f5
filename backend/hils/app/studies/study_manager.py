"""The study manager: one study run at a time per server, on Dask distributed.

``StudyManager(settings, session_factory, run_manager)`` lives with the server (the lifespan
creates it after the run manager, ``stop()`` at shutdown). ``start`` reserves the slot and
marks the row ``running``, then a thread runs::

    with dask_client(settings.dask_scheduler, settings.study_workers) as client:
        StudyRunner(study, campaign, <studies_dir>/<id>, ...).run(client)

Each completed batch becomes ``study_points`` rows (``on_batch``, idempotent per index), the
progress goes into the row and to every console (``LivePublisher.set_studies``) at most
``PROGRESS_PERIOD_S`` apart. At the end the row is ``completed``, ``cancelled`` or ``failed``
with ``ended_at``, audited (``study.end``). ``cancel`` (any thread) marks it ``cancelling``;
the runner stops at its next batch.

HILS runs and studies: a study never starts while a HILS run is active or starting (the
real-time PC's worker CPU), and while a study runs on the embedded ``LocalCluster`` (no
``dask_scheduler``) a HILS start is refused (``hils_blocker``, checked by
``RunManager.start_run``). Both checks happen under the run manager's lock, so neither can slip
in between the other's check and its start.
"""

from __future__ import annotations

import logging
import shutil
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError
from sqlalchemy.orm import Session, sessionmaker

from hils.app.core import audit
from hils.app.core.settings import Settings
from hils.app.core.tables import Study as StudyRow
from hils.app.core.tables import User, utc_now
from hils.app.studies import study_store
from hils.realtime.campaign import Campaign
from hils.studies.study_spec import Study

if TYPE_CHECKING:
    from hils.app.runs.run_manager import RunManager
    from hils.studies.executor import Progress, StudyRunner

log = logging.getLogger("hils.app.studies")

PROGRESS_PERIOD_S = 0.5  # progress into the row and to the consoles at most 2 Hz
STOP_WAIT_S = 10.0  # at shutdown: wait this long for the cancelled study's thread


class StudyConflict(RuntimeError):
    """The study cannot start (or be cancelled) now: answered 409 with the reason."""


@dataclass
class StudyJob:
    study_id: int
    name: str
    study: Study
    campaign: Campaign
    fresh: bool
    embedded: bool
    state: str = "running"
    runner: StudyRunner | None = None
    thread: threading.Thread | None = None
    cancel_requested: bool = False
    progress: dict[str, Any] = field(default_factory=dict)
    last_write_s: float = 0.0
    done: threading.Event = field(default_factory=threading.Event)


def study_dir(settings: Settings, study_id: int) -> Path:
    return Path(settings.studies_dir) / str(study_id)


def remove_results(settings: Settings, study_id: int) -> None:
    """Delete a study's result files (its design changed)."""
    shutil.rmtree(study_dir(settings, study_id), ignore_errors=True)


class StudyManager:
    def __init__(
        self,
        settings: Settings,
        session_factory: sessionmaker[Session],
        run_manager: RunManager | None = None,
    ) -> None:
        self.settings = settings
        self.session_factory = session_factory
        self.run_manager = run_manager
        self._lock = run_manager._lock if run_manager is not None else threading.Lock()
        self.job: StudyJob | None = None
        self.last: dict[str, Any] | None = None  # the last ended study, for the consoles
        self._stopping = False
        # the calibration manager (app/calibrations), set by the lifespan: a calibration takes
        # the same Dask slot, so a study waits while one runs
        self.calibrations: Any = None

    # ------------------------------------------------------------------ queries (any thread)
    @property
    def embedded(self) -> bool:
        return not self.settings.dask_scheduler

    def running(self) -> StudyJob | None:
        return self.job

    def hils_blocker(self) -> str | None:
        """Why a HILS run may not start now (a study on the embedded cluster), or None. Called
        by ``RunManager.start_run`` under its lock."""
        job = self.job
        if job is None or not job.embedded:
            return None
        return (
            f"study {job.name!r} (id {job.study_id}) is running on this server's CPUs: "
            "cancel it or wait until it ends before a HILS run"
        )

    # ------------------------------------------------------------------ commands
    def start(
        self,
        db: Session,
        row: StudyRow,
        study: Study,
        campaign: Campaign,
        user: User,
        fresh: bool = False,
    ) -> StudyRow:
        """Reserve the slot, mark the row running (audited, committed), start the thread."""
        if self._stopping:
            raise StudyConflict("the server is stopping")
        job = StudyJob(row.id, row.name, study, campaign, fresh, self.embedded)
        with self._lock:
            if self.job is not None:
                j = self.job
                raise StudyConflict(f"study {j.name!r} (id {j.study_id}) is running: one at a time")
            cal = self.calibrations.running() if self.calibrations is not None else None
            if cal is not None:
                raise StudyConflict(
                    f"calibration {cal.name!r} (id {cal.calibration_id}) is running: a study waits"
                )
            rm = self.run_manager
            if rm is not None:
                hils = rm.hils_run_locked()
                if hils is not None:
                    raise StudyConflict(
                        f"HILS run {hils.run_id} is active on the bench: studies never run on "
                        "the real-time PC's CPUs during a HILS run"
                    )
            self.job = job
        try:
            if fresh:
                study_store.clear_results(db, row)
                remove_results(self.settings, row.id)
            row.state, row.error = "running", ""
            row.started_at, row.ended_at = utc_now(), None
            row.progress = None
            audit.record(
                db, user, "study.run", f"study:{row.id}", {"name": row.name, "fresh": fresh}
            )
            db.commit()
        except BaseException:
            db.rollback()
            with self._lock:
                self.job = None
            raise
        self._publish()
        job.thread = threading.Thread(
            target=self._run, args=(job,), name=f"study-{row.id}", daemon=True
        )
        job.thread.start()
        return row

    def cancel(self, db: Session, row: StudyRow, user: User | None) -> StudyRow:
        """Ask the running study to stop (state ``cancelling``; ``cancelled`` when it has)."""
        job = self.job
        if job is None or job.study_id != row.id:
            raise StudyConflict(f"study {row.name!r} is not running")
        job.cancel_requested = True
        job.state = "cancelling"
        if job.runner is not None:
            job.runner.cancel()
        if row.state == "running":
            row.state = "cancelling"
        audit.record(db, user, "study.cancel", f"study:{row.id}", {"name": row.name})
        db.commit()
        self._publish()
        return row

    def stop(self) -> None:
        """Shutdown: cancel the running study and wait briefly for its thread."""
        self._stopping = True
        job = self.job
        if job is None:
            return
        job.cancel_requested = True
        job.state = "cancelling"
        if job.runner is not None:
            job.runner.cancel()
        if not job.done.wait(STOP_WAIT_S):
            log.warning("study %s did not stop in %g s", job.study_id, STOP_WAIT_S)

    # ------------------------------------------------------------------ the thread
    def _run(self, job: StudyJob) -> None:
        from hils.studies.cluster import dask_client
        from hils.studies.executor import StudyRunner

        state, error = "failed", ""
        progress: dict[str, Any] | None = None
        try:
            out_dir = study_dir(self.settings, job.study_id)
            models = Path(self.settings.models_dir) if self.settings.models_dir else None
            shared = self.settings.studies_models_path
            runner = StudyRunner(
                job.study,
                job.campaign,
                out_dir,
                models,
                models_path=str(shared) if shared else None,
                on_batch=lambda results: self._on_batch(job, results),
                on_progress=lambda p: self._on_progress(job, p),
                fresh=job.fresh,
            )
            job.runner = runner
            try:
                self._backfill(job)
            except Exception:  # the points stay in the Parquet files; the study goes on
                log.exception("study %s: stored points not copied to the database", job.study_id)
            if job.cancel_requested:
                runner.cancel()
                state = "cancelled"
            else:
                with dask_client(self.settings.dask_scheduler, self.settings.study_workers) as cl:
                    outcome = runner.run(cl)
                state, error = outcome.state, outcome.error
                progress = outcome.progress.as_dict()
                if job.cancel_requested and state == "completed":
                    state = "cancelled" if outcome.progress.done < outcome.progress.total else state
        except Exception as exc:
            log.exception("study %s failed", job.study_id)
            state, error = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            self._end(job, state, error, progress)

    def _backfill(self, job: StudyJob) -> None:
        """Points the Parquet files hold but the database does not (a server stopped between
        the two writes): into ``study_points``."""
        from hils.studies import results_store

        assert job.runner is not None
        rows = results_store.read_rows(job.runner.out_dir)
        if not rows:
            return
        with self.session_factory() as db:
            have = study_store.stored_indices(db, job.study_id)
            missing = [r for r in rows if int(r["index"]) not in have]
            if missing:
                results, values = study_store.results_of_flat_rows(missing)
                study_store.add_points(db, job.study_id, results, values)
                db.commit()

    def _on_batch(self, job: StudyJob, results: list[dict[str, Any]]) -> None:
        runner = job.runner
        assert runner is not None
        values = {
            int(r["index"]): dict(
                zip(runner.keys, map(float, runner.points[int(r["index"])]), strict=True)
            )
            for r in results
        }
        try:
            with self.session_factory() as db:
                study_store.add_points(db, job.study_id, results, values)
                db.commit()
        except Exception:  # the Parquet files have the batch: the next run copies it over
            log.exception("study %s: a batch not stored in the database", job.study_id)

    def _on_progress(self, job: StudyJob, p: Progress) -> None:
        job.progress = p.as_dict()
        now = time.monotonic()
        if now - job.last_write_s < PROGRESS_PERIOD_S and p.done < p.total:
            return
        job.last_write_s = now
        try:
            with self.session_factory() as db:
                row = db.get(StudyRow, job.study_id)
                if row is not None:
                    row.progress = job.progress
                    db.commit()
        except Exception:  # progress not stored must not stop the study
            log.exception("study %s: progress not stored", job.study_id)
        self._publish()

    def _end(self, job: StudyJob, state: str, error: str, progress: dict[str, Any] | None) -> None:
        try:
            with self.session_factory() as db:
                row = db.get(StudyRow, job.study_id)
                if row is not None:
                    row.state, row.error, row.ended_at = state, error, utc_now()
                    if progress is not None or job.progress:
                        row.progress = progress or job.progress
                    detail = {"name": job.name, "state": state, **(row.progress or {})}
                    if error:
                        detail["error"] = error
                    audit.record(db, None, "study.end", f"study:{job.study_id}", detail)
                    db.commit()
        except Exception:
            log.exception("study %s: its end was not stored", job.study_id)
        finally:
            job.state = state
            job.progress = progress or job.progress
            self.last = self._live_item(job)
            with self._lock:
                if self.job is job:
                    self.job = None
            self._publish()
            job.done.set()

    # ------------------------------------------------------------------ the consoles
    @staticmethod
    def _live_item(job: StudyJob) -> dict[str, Any]:
        p = job.progress or {}
        return {
            "id": job.study_id,
            "name": job.name,
            "state": job.state,
            "total": int(p.get("total", 0)),
            "done": int(p.get("done", 0)),
            "failed": int(p.get("failed", 0)),
            "rate_per_min": float(p.get("rate_per_min", 0.0)),
            "eta_s": p.get("eta_s"),
            "workers": int(p.get("workers", 0)),
        }

    def live(self) -> list[dict[str, Any]]:
        """The running study (and the last ended one), as the live state's ``studies``."""
        out = []
        job = self.job
        if job is not None:
            out.append(self._live_item(job))
        if self.last is not None and (job is None or self.last["id"] != job.study_id):
            out.append(self.last)
        return out

    def _publish(self) -> None:
        rm = self.run_manager
        if rm is None:
            return
        try:
            rm.hub.set_studies(self.live())
        except ValidationError:
            log.exception("studies: live state not sent")
