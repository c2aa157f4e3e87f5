"""The real-time host check in the console: ``POST /api/host/check``, ``GET /api/host/check``.

Roles: viewers read the latest report; operators (and admins) start a check. A check runs in a
background thread of the server (``hils.timing.host_check.check_host``, whose latency probe is
a spawned child pinned to the worker's CPU under SCHED_FIFO), for 1..60 s. It is refused (409)
while a HILS run is active (the probe would compete with the worker on its CPU) and while
another check runs. The POST is in the audit log. The latest report is kept in
``<data_dir>/host-check.json`` (the same file format as ``hils rt check --report``), so it
survives a restart and a run can reuse it (``hils.timing.host_check.require_host``).
"""

from __future__ import annotations

import logging
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from fastapi import APIRouter, FastAPI, HTTPException, Request, status

from hils.app.core import audit
from hils.app.core.db import SessionDep
from hils.app.core.deps import OperatorUser, SettingsDep, ViewerUser
from hils.app.core.errors import FieldError
from hils.bench.settings import load_bench
from hils.physics.errors import ModelFileError
from hils.timing.host_check import REPORT_FILE, check_host
from hils.timing.host_files import HostFiles, format_cpu_list, parse_cpu_list
from hils.timing.host_report import HostReport, load_report, save_report
from hils.timing.latency_probe import run_latency_probe

from ..schemas.host import HostCheckCreate, HostCheckPublic, HostCheckRunning, HostReportPublic

log = logging.getLogger("hils.app.host")
router = APIRouter(prefix="/api/host", tags=["host"])
_SERVICE_LOCK = threading.Lock()


class HostCheckBusy(RuntimeError):
    """A check is already running."""


class HostCheckService:
    """One check at a time, in a daemon thread; the latest report in memory and on disk.
    ``probe`` is the latency measurement ``check_host`` uses (replaceable in tests)."""

    def __init__(self, report_path: Path) -> None:
        self.report_path = report_path
        self.probe: Any = run_latency_probe
        self.latest: HostReport | None = load_report(report_path)
        self.running: HostCheckRunning | None = None
        self.thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def busy(self) -> bool:
        """A check is running (its probe holds the worker's CPU: do not start a HILS run)."""
        return self.running is not None

    def start(
        self, cpu: int, fifo_priority: int, duration_s: float, bench: str, user: str
    ) -> HostCheckRunning:
        with self._lock:
            if self.running is not None:
                r = self.running
                raise HostCheckBusy(
                    f"a host check of cpu {r.cpu} is running (started by {r.started_by} at "
                    f"{r.started_at:%H:%M:%S}, {r.measured_s:.0f} of {r.duration_s:g} s measured)"
                )
            self.running = HostCheckRunning(
                cpu=cpu,
                fifo_priority=fifo_priority,
                duration_s=duration_s,
                bench=bench,
                started_at=datetime.now(UTC),
                started_by=user,
                measured_s=0.0,
            )
            self.thread = threading.Thread(
                target=self._run,
                args=(cpu, fifo_priority, duration_s),
                name="host-check",
                daemon=True,
            )
            self.thread.start()
            return self.running

    def _progress(self, measured_s: float, _total_s: float) -> None:
        if self.running is not None:
            self.running.measured_s = measured_s

    def _run(self, cpu: int, fifo_priority: int, duration_s: float) -> None:
        try:
            report = check_host(
                cpu, duration_s, fifo_priority, progress=self._progress, probe=self.probe
            )
            try:
                save_report(report, self.report_path)
            except OSError:
                log.exception("could not save the host report to %s", self.report_path)
            self.latest = report
            log.info("host check of cpu %d: %s", cpu, "passed" if report.passed else "failed")
        except Exception:
            log.exception("the host check of cpu %d failed", cpu)
        finally:
            with self._lock:
                self.running = None


def host_check_service(app: FastAPI) -> HostCheckService:
    """The app's ``HostCheckService`` (made on first use, kept in ``app.state.host_check``)."""
    with _SERVICE_LOCK:
        service = getattr(app.state, "host_check", None)
        if service is None:
            path = Path(app.state.settings.data_dir) / REPORT_FILE
            service = app.state.host_check = HostCheckService(path)
            manager = getattr(app.state, "run_manager", None)
            if manager is not None:  # a HILS start is refused while the probe runs
                manager.host_check_service = service
        return service


def _placement(body: HostCheckCreate, models_dir: Path) -> tuple[int, int]:
    cpu, prio = body.cpu, body.fifo_priority
    if cpu is None or prio is None:
        try:
            rt = load_bench(body.bench, models_dir).realtime
        except ModelFileError as exc:
            raise FieldError("bench", str(exc)) from exc
        if cpu is None:
            if rt.worker_cpu < 0:
                raise FieldError(
                    "cpu",
                    f"bench {body.bench} pins no worker CPU ([realtime] worker_cpu = -1): give cpu",
                )
            cpu = rt.worker_cpu
        if prio is None:
            if rt.worker_fifo_priority <= 0:
                raise FieldError(
                    "fifo_priority",
                    f"bench {body.bench} gives the worker no "
                    "SCHED_FIFO priority ([realtime] worker_fifo_priority = 0): "
                    "give fifo_priority",
                )
            prio = rt.worker_fifo_priority
    online = parse_cpu_list(HostFiles().read("/sys/devices/system/cpu/online"))
    if online is not None and cpu not in online:
        raise FieldError("cpu", f"cpu {cpu} is not online here (online: {format_cpu_list(online)})")
    return cpu, prio


def _public(service: HostCheckService) -> HostCheckPublic | None:
    if service.latest is None:
        return None
    report = HostReportPublic.model_validate(service.latest.to_dict())
    return HostCheckPublic(report=report, running=service.running)


@router.post(
    "/check",
    response_model=HostCheckRunning,
    status_code=status.HTTP_202_ACCEPTED,
    responses={409: {"description": "a HILS run is active, or a check is running"}, 422: {}},
)
def start_check(
    body: HostCheckCreate,
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    user: OperatorUser,
) -> HostCheckRunning:
    """Start a host check (operator or above): the items and a ``duration_s`` latency
    measurement on the worker's CPU. Answers at once; ``GET /api/host/check`` gives the report
    when it is done (``running`` shows the progress meanwhile)."""
    cpu, prio = _placement(body, settings.models_dir)
    manager = getattr(request.app.state, "run_manager", None)
    hils = manager.hils_run() if manager is not None else None
    if hils is not None:
        raise HTTPException(
            status.HTTP_409_CONFLICT,
            f"HILS run {hils.run_id} is active: the latency probe would compete with its worker "
            "on the worker's CPU; check the host before or after the run",
        )
    service = host_check_service(request.app)
    try:
        running = service.start(cpu, prio, body.duration_s, body.bench, user.username)
    except HostCheckBusy as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc
    audit.record(
        db,
        user,
        "host.check",
        f"cpu:{cpu}",
        {"fifo_priority": prio, "duration_s": body.duration_s, "bench": body.bench},
    )
    db.commit()
    return running


@router.get(
    "/check",
    response_model=HostCheckPublic,
    responses={404: {"description": "no host check has been made yet"}},
)
def latest_check(request: Request, _user: ViewerUser) -> HostCheckPublic:
    """The latest host report (with its time, ``checked_at``) and the check running now, if
    any. 404 when no check has been made yet."""
    service = host_check_service(request.app)
    out = _public(service)
    if out is None:
        r = service.running
        detail = "no host check has been made yet" + (
            f" (one is running: {r.measured_s:.0f} of {r.duration_s:g} s measured)" if r else ""
        )
        raise HTTPException(status.HTTP_404_NOT_FOUND, detail)
    return out
