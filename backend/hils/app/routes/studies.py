"""Studies: parameter sweeps, designs of experiments and sensitivity over a campaign
(``hils.studies``; docs/studies.md), stored, run on Dask and read back.

Viewers read; engineers and above write and run. Split by what a route does: this module
the documents (CRUD, versions, TOML), `study_runs.py` the parameters, run and cancel,
`study_results.py` the results, exports, points and sensitivity. The body of POST and PUT is
``{"document": {...}}`` (``schemas.studies``): ``parse_study``, then ``check_study`` against
the named campaign (a live campaign of the console, read with the campaign routes' own
validation) and every invalid field answered in one 422 at ``["body", "document", ...field]``
(an unknown campaign at ``study.campaign``). Every saved document is a version
(``study_versions``); a PUT whose design has other points (its fingerprint) clears the stored
results. ``POST /{id}/run`` runs the missing points (``study_manager``), ``/cancel`` stops it;
the results come from ``study_points`` (the Parquet files under ``<studies_dir>/<id>`` are the
other copy, and hold the traces).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping
from pathlib import Path as FsPath
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Query, Request, Response, status
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from hils.app.core import audit
from hils.app.core.db import SessionDep
from hils.app.core.deps import MAX_ID, EngineerUser, IdPath, SettingsDep, ViewerUser
from hils.app.core.errors import FieldError, FieldErrors, ResponsesDoc
from hils.app.core.settings import Settings
from hils.app.core.tables import Study as StudyRow
from hils.app.studies import study_store
from hils.app.studies.study_manager import StudyManager, remove_results
from hils.realtime.campaign import Campaign, CampaignError, CampaignErrors
from hils.studies.results_store import design_fingerprint
from hils.studies.study_spec import Study, parse_study, point_count

from ..schemas.studies import (
    StudyDocument,
    StudyProgress,
    StudyPublic,
    StudyReplace,
    StudyVersionPublic,
)

router = APIRouter(prefix="/api", tags=["studies"])
log = logging.getLogger("hils.app")
NOT_FOUND: ResponsesDoc = {404: {"description": "no such study (or deleted)"}}
INVALID: ResponsesDoc = {
    422: {"description": "invalid field: detail[].loc and detail[].field name it"}
}
CONFLICT: ResponsesDoc = {409: {"description": "a conflict: detail says which"}}
TEXT: ResponsesDoc = {200: {"content": {"text/plain": {}}}}
CSV: ResponsesDoc = {200: {"content": {"text/csv": {}}}}
PARQUET: ResponsesDoc = {200: {"content": {"application/vnd.apache.parquet": {}}}}
IndexPath = Annotated[int, Path(ge=0, le=MAX_ID, description="a point of the design, from 0")]
_PART = re.compile(r"([^\[\]]*)((?:\[\d+\])*)$")


# ---------------------------------------------------------------------------- validation
def _doc_loc(field: str) -> list[str | int]:
    """``parameters[1].min`` -> ["parameters", 1, "min"]."""
    out: list[str | int] = []
    for part in field.split("."):
        m = _PART.match(part)
        if m is None:
            out.append(part)
            continue
        if m.group(1):
            out.append(m.group(1))
        out += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return out


def document_error(field: str, reason: str, status_code: int = 422) -> FieldError:
    return FieldError(
        f"document.{field}", reason, status_code, loc=["body", "document", *_doc_loc(field)]
    )


def document_errors(exc: CampaignError) -> FieldErrors:
    errors = exc.errors if isinstance(exc, CampaignErrors) else [exc]
    seen: set[str] = set()
    out = []
    for e in errors:
        if e.field not in seen:
            seen.add(e.field)
            out.append(document_error(e.field, e.reason))
    return FieldErrors(out)


def campaign_of(db: Session, name: str, models_dir: FsPath) -> Campaign:
    """The live campaign ``name``, parsed as the campaign routes do (``CampaignError`` at
    ``study.campaign`` when it is missing or no longer valid)."""
    from .campaigns import validate_campaign_document

    row = study_store.live_campaign(db, name)
    if row is None:
        raise CampaignError("study.campaign", f"no campaign named {name!r} on this console")
    try:
        return validate_campaign_document(row.document, models_dir)
    except FieldError as exc:
        raise CampaignError(
            "study.campaign", f"campaign {name!r} is not valid against the model files: {exc}"
        ) from exc


def validate_study(db: Session, doc: Mapping[str, Any], settings: Settings) -> Study:
    """The study of ``doc`` checked against its campaign, else ``FieldErrors``."""
    from hils.studies.study_check import check_study

    try:
        s = parse_study(doc)
        c = campaign_of(db, s.campaign, settings.models_dir)
        check_study(s, c, settings.models_dir)
    except CampaignError as exc:
        raise document_errors(exc) from exc
    except Exception as exc:  # a model-file problem the checks did not foresee: still a 422
        log.warning("study check failed unexpectedly", exc_info=exc)
        why = f"cannot be checked against the model files: {exc}"
        raise document_error("study.campaign", why) from exc
    return s


# ---------------------------------------------------------------------------- helpers
def study_manager_of(request: Request) -> StudyManager:
    manager: StudyManager | None = getattr(request.app.state, "study_manager", None)
    if manager is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the server is starting")
    return manager


def parsed_study(row: StudyRow) -> Study | None:
    try:
        return parse_study(row.document)
    except CampaignError:
        return None


def study_public(row: StudyRow, manager: StudyManager | None = None) -> StudyPublic:
    """The row as the API shows it; a running study's progress from its manager (fresher than
    the row's, which is written at most twice a second)."""
    s = parsed_study(row)
    progress = row.progress
    job = manager.running() if manager is not None else None
    if job is not None and job.study_id == row.id and job.progress:
        progress = job.progress
    return StudyPublic(
        id=row.id,
        name=row.name,
        description=row.description,
        campaign_name=row.campaign_name,
        document=row.document,
        version=row.version,
        points=point_count(s) if s is not None else 0,
        created_by=row.created_by,
        created_at=row.created_at,
        updated_at=row.updated_at,
        state=row.state,
        progress=StudyProgress.model_validate(progress) if progress else None,
        error=row.error,
        started_at=row.started_at,
        ended_at=row.ended_at,
    )


def live_row(db: Session, study_id: int, for_update: bool = False) -> StudyRow:
    row = study_store.get_live(db, study_id, for_update)
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no study {study_id}")
    return row


def name_taken(name: str) -> FieldError:
    return FieldError(
        "document.study.name",
        f"a study named {name!r} exists",
        409,
        loc=["body", "document", "study", "name"],
    )


def commit_named(db: Session, name: str) -> None:
    try:
        db.commit()
    except IntegrityError as exc:
        db.rollback()
        raise name_taken(name) from exc


def refuse_while_running(manager: StudyManager, row: StudyRow, what: str) -> None:
    job = manager.running()
    if job is not None and job.study_id == row.id:
        raise HTTPException(status.HTTP_409_CONFLICT, f"study {row.name!r} is running: {what}")


# ---------------------------------------------------------------------------- CRUD
@router.get("/studies", response_model=list[StudyPublic])
def list_studies(
    request: Request,
    db: SessionDep,
    _user: ViewerUser,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[StudyPublic]:
    manager = getattr(request.app.state, "study_manager", None)
    return [study_public(r, manager) for r in study_store.list_live(db, limit, offset)]


@router.post(
    "/studies",
    response_model=StudyPublic,
    status_code=status.HTTP_201_CREATED,
    responses={**INVALID, **CONFLICT},
)
def create_study(
    body: StudyDocument, db: SessionDep, settings: SettingsDep, user: EngineerUser
) -> StudyPublic:
    s = validate_study(db, body.document, settings)
    if study_store.name_taken(db, s.name):
        raise name_taken(s.name)
    row = study_store.add(db, s, user.username, design_fingerprint(s))
    audit.record(db, user, "study.create", f"study:{row.id}", {"name": s.name})
    commit_named(db, s.name)
    return study_public(row)


@router.get("/studies/{study_id}", response_model=StudyPublic, responses=NOT_FOUND)
def get_study(study_id: IdPath, request: Request, db: SessionDep, _user: ViewerUser) -> StudyPublic:
    return study_public(live_row(db, study_id), getattr(request.app.state, "study_manager", None))


@router.put(
    "/studies/{study_id}",
    response_model=StudyPublic,
    responses={**NOT_FOUND, **INVALID, **CONFLICT},
)
def replace_study(
    study_id: IdPath,
    body: StudyReplace,
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    user: EngineerUser,
) -> StudyPublic:
    """A new version of the document (an identical one keeps the version); when its design
    has other points than the stored results' (or another campaign), those are cleared."""
    row = live_row(db, study_id, for_update=True)
    refuse_while_running(study_manager_of(request), row, "cancel it before editing")
    if body.expected_version is not None and body.expected_version != row.version:
        raise FieldError(
            "expected_version",
            f"the study is at version {row.version} (edited meanwhile): reload it",
            409,
        )
    s = validate_study(db, body.document, settings)
    if study_store.name_taken(db, s.name, except_id=row.id):
        raise name_taken(s.name)
    old, old_campaign = row.document, row.campaign_name
    if study_store.replace(db, row, s, user.username):
        fp = design_fingerprint(s)
        cleared = fp != row.fingerprint or s.campaign != old_campaign
        if cleared:
            study_store.clear_results(db, row)
            row.fingerprint, row.state = fp, "idle"
            row.started_at = row.ended_at = None
        new = row.document
        changed = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        detail = {"name": s.name, "version": row.version, "changed": changed, "cleared": cleared}
        audit.record(db, user, "study.update", f"study:{row.id}", detail)
        commit_named(db, s.name)
        if cleared:
            remove_results(settings, row.id)
    return study_public(row)


@router.delete(
    "/studies/{study_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    responses={**NOT_FOUND, **CONFLICT},
)
def delete_study(
    study_id: IdPath, request: Request, db: SessionDep, user: EngineerUser
) -> Response:
    """Soft delete (the row, its versions and points stay; the API no longer shows it)."""
    row = live_row(db, study_id)
    refuse_while_running(study_manager_of(request), row, "cancel it before deleting")
    study_store.soft_delete(row)
    audit.record(db, user, "study.delete", f"study:{row.id}", {"name": row.name})
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get(
    "/studies/{study_id}/versions", response_model=list[StudyVersionPublic], responses=NOT_FOUND
)
def list_versions(
    study_id: IdPath,
    db: SessionDep,
    _user: ViewerUser,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[StudyVersionPublic]:
    """The saved versions, newest first."""
    row = live_row(db, study_id)
    return [
        StudyVersionPublic(
            version=v.version, document=v.document, changed_by=v.changed_by, changed_at=v.changed_at
        )
        for v in study_store.versions(db, row.id, limit, offset)
    ]


@router.get(
    "/studies/{study_id}/study.toml", response_class=Response, responses={**NOT_FOUND, **TEXT}
)
def study_toml(study_id: IdPath, db: SessionDep, _user: ViewerUser) -> Response:
    """The study document as a TOML file (``models/studies/*.toml``, ``hils study``)."""
    import tomli_w

    row = live_row(db, study_id)
    text = f"# study {row.name!r} as stored by the console (id {row.id}, version {row.version})\n"
    return Response(
        text + tomli_w.dumps(row.document),
        media_type="text/plain",
        headers={"Content-Disposition": f'attachment; filename="{row.name}.toml"'},
    )


# ---------------------------------------------------------------------------- parameters
