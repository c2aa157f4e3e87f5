"""Importing measured logs as duty cycles: upload, look, preview, save, delete (engineers write,
viewers read).

``POST /api/cycle-imports?filename=log.mf4`` takes the raw file bytes as the body
(``application/octet-stream``, streamed to ``<data_dir>/imports/<id>/``, up to
``Settings.max_import_bytes``) and answers the channel listing; ``POST .../{id}/preview``
computes the cycle of a mapping (``hils.fielddata.importer.preview_import``) and answers it
decimated; ``POST .../{id}/save`` writes it into ``<models_dir>/cycles`` and answers the
cycle as ``GET /api/cycles/{name}`` does. A mapping's problems are 422s at
``["body", "mapping", *path]``, all of them in one answer, each naming the channel and the time.
"""

from __future__ import annotations

from pathlib import Path as FsPath
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, HTTPException, Path, Query, Request, Response, status
from starlette.concurrency import run_in_threadpool

from hils.app.core import audit
from hils.app.core.db import SessionDep
from hils.app.core.deps import EngineerUser, SettingsDep, ViewerUser
from hils.app.core.errors import FieldError, FieldErrors, ResponsesDoc
from hils.app.traces.decimate import decimate_minmax
from hils.fielddata.cycle_files import CycleExists, CycleNameError, check_new_name
from hils.fielddata.importer import ImportResult, import_log, preview_import
from hils.fielddata.log_reader import LogReadError
from hils.fielddata.mapping import MappingError, parse_mapping

from ..catalog import cycle_detail
from ..log_uploads import (
    UnknownUpload,
    Upload,
    delete_upload,
    get_upload,
    read_upload_log,
    store_upload,
)
from ..schemas.catalog import CycleDetail
from ..schemas.cycle_imports import (
    BridgedGapPublic,
    ImportPreview,
    LogUpload,
    PreviewRequest,
    PreviewSeries,
    ReferenceSeries,
    SaveRequest,
)

router = APIRouter(prefix="/api/cycle-imports", tags=["cycle imports"])
IdPath = Annotated[str, Path(min_length=32, max_length=32, description="the upload's id")]
UNKNOWN: ResponsesDoc = {404: {"description": "no such upload (deleted, or older than 24 h)"}}
BAD_MAPPING: ResponsesDoc = {
    **UNKNOWN,
    422: {"description": "a mapping problem at loc ['body', 'mapping', ...path]"},
}


def _public(up: Upload) -> LogUpload:
    m = up.meta
    return LogUpload(
        id=up.id,
        filename=m["filename"],
        format=m["format"],
        size_bytes=m["size_bytes"],
        sha256=m["sha256"],
        duration_s=m["duration_s"],
        time_channel=m.get("time_channel"),
        channels=m["channels"],
    )


def _upload_or_404(settings: Any, uid: str) -> Upload:
    try:
        return get_upload(settings.data_dir, uid)
    except UnknownUpload as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(exc)) from exc


def mapping_errors(exc: MappingError) -> FieldErrors:
    """A mapping's issues as one 422 (``loc ["body", "mapping", *path]``)."""
    return FieldErrors(
        [
            FieldError(".".join(("mapping", *i.path)), i.message, loc=["body", "mapping", *i.path])
            for i in exc.issues
        ]
    )


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=LogUpload,
    responses={422: {"description": "field filename (suffix) or body (unreadable log)"}},
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}
            },
        }
    },
)
async def upload(
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    user: EngineerUser,
    filename: Annotated[str, Query(min_length=1, max_length=255, description="e.g. log.mf4")],
) -> LogUpload:
    """Store a measured log (the raw bytes as the body) and list its channels."""
    try:
        up = await store_upload(settings.data_dir, filename, request.stream(), user.username)
    except LogReadError as exc:
        loc = ["query", "filename"] if exc.field == "filename" else ["body"]
        raise FieldError(exc.field, exc.reason, loc=loc) from exc
    detail = {k: up.meta[k] for k in ("filename", "format", "size_bytes", "sha256")}
    audit.record(db, user, "cycle_import.upload", f"cycle_import:{up.id}", detail)
    db.commit()
    return _public(up)


@router.get("/{id}", response_model=LogUpload, responses=UNKNOWN)
def get_one(id: IdPath, settings: SettingsDep, _user: ViewerUser) -> LogUpload:
    return _public(_upload_or_404(settings, id))


@router.delete("/{id}", status_code=status.HTTP_204_NO_CONTENT, responses=UNKNOWN)
def delete(id: IdPath, db: SessionDep, settings: SettingsDep, user: EngineerUser) -> Response:
    _upload_or_404(settings, id)
    up = delete_upload(settings.data_dir, id)
    audit.record(
        db, user, "cycle_import.delete", f"cycle_import:{up.id}", {"filename": up.meta["filename"]}
    )
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


def _compute(
    up: Upload,
    mapping: dict[str, Any],
    models_dir: FsPath,
    name: str | None = None,
    title: str | None = None,
    user: str = "",
) -> ImportResult:
    try:
        m = parse_mapping(mapping)
        log = read_upload_log(up, m.time_channel, m.time_unit)
        if name is None:
            return preview_import(
                up.log_path, mapping, models_dir, log=log, source_name=up.meta["filename"]
            )
        return import_log(
            up.log_path,
            mapping,
            models_dir,
            name,
            imported_by=user,
            title=title,
            log=log,
            source_name=up.meta["filename"],
        )
    except MappingError as exc:
        raise mapping_errors(exc) from exc
    except LogReadError as exc:
        raise FieldError("mapping.source", exc.reason, loc=["body", "mapping", "source"]) from exc


def _floats(x: np.ndarray) -> list[float | None]:
    return [v if np.isfinite(v) else None for v in x.tolist()]


def _preview(result: ImportResult, max_points: int) -> ImportPreview:
    cyc = decimate_minmax(result.time_s, result.cycle, max_points, exact_count=True)
    ref = decimate_minmax(result.time_s, result.reference, max_points, exact_count=True)
    return ImportPreview(
        duration_s=result.duration_s,
        sample_period_s=result.sample_period_s,
        rows=result.rows,
        cycle=PreviewSeries(
            time_s=cyc.time_s.tolist(), columns={k: v.tolist() for k, v in cyc.signals.items()}
        ),
        reference=ReferenceSeries(
            time_s=ref.time_s.tolist() if result.reference else [],
            columns={k: _floats(v) for k, v in ref.signals.items()},
            units=dict(result.units),
        ),
        bridged_gaps=[BridgedGapPublic(**g.as_dict()) for g in result.bridged_gaps],
        warnings=list(result.warnings),
    )


@router.post("/{id}/preview", response_model=ImportPreview, responses=BAD_MAPPING)
async def preview(
    id: IdPath, body: PreviewRequest, settings: SettingsDep, _user: EngineerUser
) -> ImportPreview:
    """The cycle (and measured reference) the mapping makes of the log, decimated."""
    up = _upload_or_404(settings, id)
    result = await run_in_threadpool(_compute, up, body.mapping, settings.models_dir)
    return _preview(result, body.max_points)


@router.post(
    "/{id}/save",
    status_code=status.HTTP_201_CREATED,
    response_model=CycleDetail,
    responses={**BAD_MAPPING, 409: {"description": "field name: that cycle exists"}},
)
async def save(
    id: IdPath, body: SaveRequest, db: SessionDep, settings: SettingsDep, user: EngineerUser
) -> CycleDetail:
    """Write the cycle, its sidecar and its measured reference into the models directory."""
    up = _upload_or_404(settings, id)
    try:
        check_new_name(body.name, settings.models_dir)
    except CycleNameError as exc:
        raise FieldError("name", str(exc)) from exc
    except CycleExists as exc:
        raise FieldError("name", str(exc), status_code=409) from exc
    try:
        result = await run_in_threadpool(
            _compute, up, body.mapping, settings.models_dir, body.name, body.title, user.username
        )
    except CycleExists as exc:
        raise FieldError("name", str(exc), status_code=409) from exc
    detail = {
        "upload": up.id,
        "source_file": result.source_file,
        "sha256": result.source_sha256,
        "rows": result.rows,
        "reference_signals": list(result.reference),
    }
    audit.record(db, user, "cycle_import.save", f"cycle:{body.name}", detail)
    db.commit()
    return cycle_detail(body.name, settings.models_dir)
