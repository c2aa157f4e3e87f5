"""The virtual bench from the console: GET /api/bench/status, POST /api/bench/faults.

The bench's control socket takes only the console (a per-start token); this is the one way a
person injects a fault: operators only, each injection audited and recorded as an event of the
active HILS run with who did it. The bench runs only while a HILS run needs it: 409 otherwise.
"""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, status

from hils.app.core import audit
from hils.app.core.db import SessionDep
from hils.app.core.deps import OperatorUser, ViewerUser
from hils.app.core.errors import ResponsesDoc
from hils.app.runs.bench_manager import NoBench

from ..schemas.bench import BenchStatus, FaultRequest
from .runs import manager_of

router = APIRouter(prefix="/api/bench", tags=["bench"])
NO_BENCH: ResponsesDoc = {409: {"description": "no virtual bench is running (no HILS run)"}}


@router.get("/status", response_model=BenchStatus)
def bench_status(request: Request, _user: ViewerUser) -> BenchStatus:
    """The virtual bench's drives, faults and counters (``running`` false between runs)."""
    manager = manager_of(request)
    try:
        with manager.bench.control() as ctl:
            reply = ctl.status()
    except (NoBench, OSError, ValueError):
        return BenchStatus(running=False)
    return BenchStatus(running=True, faults=reply.get("faults"), bench=reply.get("bench"))


@router.post("/faults", response_model=BenchStatus, responses=NO_BENCH)
def inject_faults(
    body: FaultRequest, request: Request, db: SessionDep, user: OperatorUser
) -> BenchStatus:
    """Inject (or clear) faults of the virtual bench during a HILS run (operator, audited)."""
    manager = manager_of(request)
    changes = body.inject.changes() if body.inject is not None else {}
    try:
        with manager.bench.control() as ctl:
            if body.clear:
                ctl.clear()
            if changes:
                ctl.inject(**changes)
            reply = ctl.status()
    except NoBench as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc
    except (OSError, ValueError) as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, f"the bench refused: {exc}") from exc
    what = ("cleared; " if body.clear else "") + (f"injected {changes}" if changes else "")
    run = manager.hils_run()
    if run is not None and run.session is not None:
        run.session.add_event("fault", f"bench fault {what} by {user.username}")
    detail = {"clear": body.clear, "inject": changes, "run": run.run_id if run else None}
    audit.record(db, user, "bench.fault", "bench:virtual", detail)
    db.commit()
    return BenchStatus(running=True, faults=reply.get("faults"), bench=reply.get("bench"))
