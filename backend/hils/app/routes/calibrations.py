"""Calibrations: a machine's parameters fitted to an imported cycle's measured reference
(``hils.calibration``), run by the ``CalibrationManager`` on the study engine's cluster.

Viewers read; engineers and above start and cancel. ``POST /api/calibrations`` takes
``{"document": {...}}``: ``parse_calibration``, then ``check_calibration`` against the model
files, every invalid field in one 422 at ``["body", "document", ...field]`` (a cycle without a
measured reference at ``calibration.cycle``); 409 (field ``calibration``) while a HILS run, a
study or another calibration runs. The overlay (measured, before, after over the window) is
min/max-decimated by ``app/traces/decimate.py`` once the calibration is done.
"""

from __future__ import annotations

import logging
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, HTTPException, Query, Request, status

from hils.app.calibrations import calibration_store
from hils.app.calibrations.calibration_manager import CalibrationConflict, CalibrationManager
from hils.app.calibrations.calibration_table import CalibrationRow
from hils.app.core.db import SessionDep
from hils.app.core.deps import EngineerUser, IdPath, SettingsDep, ViewerUser
from hils.app.core.errors import FieldError, ResponsesDoc
from hils.app.traces.decimate import MAX_POINTS, MIN_POINTS, decimate_minmax
from hils.calibration.calibration_check import (
    CheckedCalibration,
    check_calibration,
    machine_parameters,
)
from hils.calibration.calibration_spec import parse_calibration
from hils.realtime.campaign_errors import CampaignError

from ..schemas.calibrations import (
    Calibration,
    CalibrationDocument,
    CalibrationOverlay,
    CalibrationParameter,
    CalibrationProgress,
    CalibrationResult,
    CalibrationSummary,
)
from .studies import document_error, document_errors

router = APIRouter(prefix="/api", tags=["calibrations"])
log = logging.getLogger("hils.app")
NOT_FOUND: ResponsesDoc = {404: {"description": "no such calibration"}}
INVALID: ResponsesDoc = {
    422: {"description": "invalid field: detail[].loc and detail[].field name it"}
}
CONFLICT: ResponsesDoc = {409: {"description": "a conflict: detail names the field and why"}}


def calibration_manager_of(request: Request) -> CalibrationManager:
    manager: CalibrationManager | None = getattr(request.app.state, "calibration_manager", None)
    if manager is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the server is starting")
    return manager


def _head(row: CalibrationRow) -> dict[str, Any]:
    head = row.document.get("calibration", {}) if isinstance(row.document, dict) else {}
    return {"machine": str(head.get("machine", "")), "cycle": str(head.get("cycle", ""))}


def calibration_public(row: CalibrationRow, manager: CalibrationManager | None) -> Calibration:
    progress = (manager.progress_of(row.id) if manager is not None else None) or row.progress
    progress = progress or {"max_evaluations": 0}
    defaults = {"evaluations": 0, "iteration": 0, "cost": None, "best_cost": None}
    result = row.result
    return Calibration(
        id=row.id,
        name=row.name,
        status=row.status,
        document=row.document,
        error=row.error,
        created_by=row.created_by,
        created_at=row.created_at,
        started_at=row.started_at,
        ended_at=row.ended_at,
        progress=CalibrationProgress.model_validate({**defaults, "elapsed_s": 0.0, **progress}),
        result=CalibrationResult.model_validate(result) if result else None,
        **_head(row),
    )


def get_row(db: Any, calibration_id: int) -> CalibrationRow:
    row = calibration_store.get(db, calibration_id)
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no calibration {calibration_id}")
    return row


def validate_calibration(doc: dict[str, Any], models_dir: Any) -> CheckedCalibration:
    """The document parsed and checked against the model files, else ``FieldErrors``."""
    try:
        return check_calibration(parse_calibration(doc), models_dir)
    except CampaignError as exc:
        raise document_errors(exc) from exc
    except Exception as exc:  # a model-file problem the checks did not foresee: still a 422
        log.warning("calibration check failed unexpectedly", exc_info=exc)
        raise document_error(
            "calibration.machine", f"cannot be checked against the model files: {exc}"
        ) from exc


@router.get("/calibration-parameters", response_model=list[CalibrationParameter], responses=INVALID)
def list_calibration_parameters(
    settings: SettingsDep,
    _user: ViewerUser,
    machine: Annotated[str, Query(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9][\w.-]*$")],
) -> list[CalibrationParameter]:
    """The machine's declared keys, with units, declared ranges and its current values."""
    try:
        rows = machine_parameters(machine, settings.models_dir)
    except (OSError, ValueError) as exc:
        why = f"no machine {machine!r}: {exc}"
        raise FieldError("machine", why, loc=["query", "machine"]) from exc
    return [CalibrationParameter.model_validate(r) for r in rows]


@router.post(
    "/calibrations",
    response_model=Calibration,
    status_code=status.HTTP_202_ACCEPTED,
    responses={**INVALID, **CONFLICT},
)
def start_calibration(
    body: CalibrationDocument,
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    user: EngineerUser,
) -> Calibration:
    checked = validate_calibration(body.document, settings.models_dir)
    manager = calibration_manager_of(request)
    try:
        row = manager.start(db, checked, user)
    except CalibrationConflict as exc:
        raise FieldError("calibration", str(exc), 409, loc=["body", "calibration"]) from exc
    return calibration_public(row, manager)


@router.get("/calibrations", response_model=list[CalibrationSummary])
def list_calibrations(
    db: SessionDep,
    _user: ViewerUser,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[CalibrationSummary]:
    """Newest first."""
    return [
        CalibrationSummary(
            id=r.id,
            name=r.name,
            status=r.status,
            created_by=r.created_by,
            created_at=r.created_at,
            ended_at=r.ended_at,
            **_head(r),
        )
        for r in calibration_store.list_newest(db, limit, offset)
    ]


@router.get("/calibrations/{calibration_id}", response_model=Calibration, responses=NOT_FOUND)
def get_calibration(
    calibration_id: IdPath, request: Request, db: SessionDep, _user: ViewerUser
) -> Calibration:
    manager = getattr(request.app.state, "calibration_manager", None)
    return calibration_public(get_row(db, calibration_id), manager)


@router.post(
    "/calibrations/{calibration_id}/cancel",
    response_model=Calibration,
    status_code=status.HTTP_202_ACCEPTED,
    responses={**NOT_FOUND, **CONFLICT},
)
def cancel_calibration(
    calibration_id: IdPath, request: Request, db: SessionDep, user: EngineerUser
) -> Calibration:
    """Stop the running calibration between two evaluation batches (``cancelled`` then)."""
    row = get_row(db, calibration_id)
    manager = calibration_manager_of(request)
    try:
        manager.cancel(db, row, user)
    except CalibrationConflict as exc:
        raise FieldError("id", str(exc), 409, loc=["path", "calibration_id"]) from exc
    return calibration_public(row, manager)


@router.get(
    "/calibrations/{calibration_id}/overlay",
    response_model=CalibrationOverlay,
    responses={**NOT_FOUND, **CONFLICT},
)
def calibration_overlay(
    calibration_id: IdPath,
    db: SessionDep,
    _user: ViewerUser,
    max_points: Annotated[int, Query(ge=MIN_POINTS, le=MAX_POINTS)] = 1000,
) -> CalibrationOverlay:
    """Measured, before and after over the window, on one decimated time axis."""
    row = get_row(db, calibration_id)
    overlay = (row.result or {}).get("overlay") if row.status == "done" else None
    if not overlay:
        raise FieldError(
            "id",
            f"calibration {calibration_id} is {row.status}: the overlay comes when it is done",
            409,
            loc=["path", "calibration_id"],
        )
    parts = ("measured", "before", "after")
    signals = {
        f"{part}\0{s}": np.array([np.nan if v is None else v for v in values], dtype=np.float64)
        for part in parts
        for s, values in overlay[part].items()
    }
    d = decimate_minmax(np.asarray(overlay["time_s"], dtype=np.float64), signals, max_points)
    out: dict[str, dict[str, list[float | None]]] = {p: {} for p in parts}
    for key, y in d.signals.items():
        part, s = key.split("\0", 1)
        out[part][s] = [float(v) if np.isfinite(v) else None for v in y]
    return CalibrationOverlay(time_s=d.time_s.tolist(), units=overlay["units"], **out)
