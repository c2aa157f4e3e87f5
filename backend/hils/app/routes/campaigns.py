"""Campaigns: list, read, create, replace, soft delete, duplicate.

Viewers read; engineers and above write. Every saved document is a version
(``campaign_versions``): POST makes version 1, a PUT that changes the document the next one
(an identical PUT keeps it); ``GET /{id}/versions`` lists them newest first with what each
changed, ``GET /{id}/versions/{version}`` (and ``.../campaign.toml``) gives one.

The body of POST and PUT is the campaign document (``schemas.campaigns.CampaignDocument``);
``validate_campaign_document`` checks it with ``parse_campaign_all`` + ``check_campaign`` and
answers one 422 naming every invalid field (``campaign.machine``, ``machine_overrides.<key>``,
``solver.dt_s``, ``limits.<...>``), each message naming the bound it breaks. A deleted campaign
keeps its row (``deleted_at``; its runs still point at it) and its versions but is gone from
the API (404).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from pathlib import Path as FsPath
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, HTTPException, Query, Response, status
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from hils.app.core import audit
from hils.app.core.db import SessionDep
from hils.app.core.deps import EngineerUser, IdPath, SettingsDep, ViewerUser
from hils.app.core.errors import FieldError, FieldErrors, ResponsesDoc
from hils.app.core.tables import Campaign as CampaignRow
from hils.app.core.tables import User
from hils.app.runs import campaign_store
from hils.bench.settings import list_benches
from hils.physics.model.cycle import list_cycles
from hils.realtime.campaign import (
    NAME_RE,
    Campaign,
    CampaignError,
    CampaignErrors,
    check_campaign,
    parse_campaign_all,
)

from ..catalog import campaign_field_bounds, list_machines
from ..schemas.campaigns import (
    CampaignDocument,
    CampaignDuplicate,
    CampaignPublic,
)
from ..schemas.catalog import FieldBoundPublic

router = APIRouter(prefix="/api/campaigns", tags=["campaigns"])
log = logging.getLogger("hils.app")
NOT_FOUND: ResponsesDoc = {404: {"description": "no such campaign (or deleted)"}}
INVALID: ResponsesDoc = {
    422: {"description": "invalid field: detail[].field names it, detail[].msg says why"}
}
CONFLICT: ResponsesDoc = {409: {"description": "a campaign with that name exists"}}
COPY_SUFFIX = "-copy"
MAX_COPIES = 1000


def _check_finite(x: Any, at: str, errors: list[FieldError]) -> None:
    if isinstance(x, float) and not math.isfinite(x):
        errors.append(FieldError(at, f"must be a finite number (got {x})"))
    if isinstance(x, Mapping):
        for k, v in x.items():
            _check_finite(v, f"{at}.{k}" if at else str(k), errors)
    elif isinstance(x, list | tuple):
        for i, v in enumerate(x):
            _check_finite(v, f"{at}.{i}", errors)


def _field_error(exc: CampaignError) -> FieldError:
    """``machine_overrides.<dotted key>``: the key is one JSON member, so one ``loc`` item."""
    section, _, rest = exc.field.partition(".")
    loc = ["body", section, rest] if section == "machine_overrides" and rest else None
    return FieldError(exc.field, exc.reason, loc=loc)


def _known(value: str, names: list[str], field: str, what: str) -> CampaignError | None:
    if value in names:
        return None
    return CampaignError(field, f"unknown {what} {value!r} (known: {', '.join(names) or 'none'})")


def campaign_errors(
    doc: Mapping[str, Any], models_dir: FsPath
) -> tuple[Campaign, list[CampaignError]]:
    """The campaign of ``doc`` and every error in it, at most one per field, in order: its
    structure and ranges, the names (looked up in the lists first, so never used as file paths),
    and the check against the model files of the parts whose name is known."""
    c, errors = parse_campaign_all(doc)
    parts = []
    for part, value, names, field, what in (
        ("machine", c.machine, list_machines(models_dir), "campaign.machine", "machine"),
        ("cycle", c.cycle, list_cycles(models_dir), "campaign.cycle", "cycle"),
        ("bench", c.bench.name, list_benches(models_dir), "bench.name", "bench"),
    ):
        if part == "bench" and c.mode != "hils":
            continue
        if any(e.field == field for e in errors):
            continue
        unknown = _known(value, names, field, what)
        if unknown is None:
            parts.append(part)
        else:
            errors.append(unknown)
    try:
        check_campaign(c, models_dir, tuple(parts))
    except CampaignErrors as exc:
        errors.extend(exc.errors)
    except CampaignError as exc:
        errors.append(exc)
    except Exception as exc:  # a model-file problem the checks did not foresee: still a 422
        log.warning("campaign check failed unexpectedly", exc_info=exc)
        errors.append(
            CampaignError("campaign", f"cannot be checked against the model files: {exc}")
        )
    seen: set[str] = set()
    first = []
    for e in errors:
        if e.field not in seen:
            seen.add(e.field)
            first.append(e)
    return c, first


def validate_campaign_document(doc: Mapping[str, Any], models_dir: FsPath) -> Campaign:
    """The campaign of ``doc`` if it is valid against the model files, else ``FieldErrors``
    naming every invalid field at once."""
    finite: list[FieldError] = []
    _check_finite(doc, "", finite)
    if finite:
        raise FieldErrors(finite)
    c, errors = campaign_errors(doc, models_dir)
    if errors:
        raise FieldErrors([_field_error(e) for e in errors])
    return c


def _public(row: CampaignRow) -> CampaignPublic:
    section = row.document.get("campaign", {})
    return CampaignPublic(
        id=row.id,
        name=row.name,
        description=str(section.get("description", "")),
        mode=row.mode,
        machine=row.machine,
        cycle=row.cycle,
        document=row.document,
        version=row.version,
        created_by=row.created_by,
        created_at=row.created_at,
        updated_at=row.updated_at,
    )


def live_row(db: Session, campaign_id: int, for_update: bool = False) -> CampaignRow:
    """The campaign's row unless it is deleted, else 404 naming it."""
    row = campaign_store.get_live(db, campaign_id, for_update)
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no campaign {campaign_id}")
    return row


def _conflict(name: str) -> FieldError:
    return FieldError("campaign.name", f"a campaign named {name!r} exists", 409)


def _commit(db: Session, name: str) -> None:
    try:
        db.commit()
    except IntegrityError as exc:  # a concurrent request took the name
        db.rollback()
        raise _conflict(name) from exc


def _insert(
    db: Session, c: Campaign, user: User, action: str, detail: dict[str, Any]
) -> CampaignRow:
    if campaign_store.name_taken(db, c.name):
        raise _conflict(c.name)
    row = campaign_store.add(db, c, user.username)
    audit.record(db, user, action, f"campaign:{row.id}", {"name": c.name, **detail})
    _commit(db, c.name)
    return row


@router.get("/field-bounds", response_model=list[FieldBoundPublic])
def field_bounds(_user: ViewerUser) -> list[FieldBoundPublic]:
    """Range, unit, default and reason of each numeric campaign field (the machine overrides'
    ranges are in GET /api/machines/{name}, the limits' in GET /api/benches)."""
    return campaign_field_bounds()


@router.get("", response_model=list[CampaignPublic])
def list_campaigns(
    db: SessionDep,
    _user: ViewerUser,
    mode: Annotated[Literal["hils", "simulation"] | None, Query()] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[CampaignPublic]:
    return [_public(r) for r in campaign_store.list_live(db, mode, limit, offset)]


@router.post(
    "",
    response_model=CampaignPublic,
    status_code=status.HTTP_201_CREATED,
    responses={**INVALID, **CONFLICT},
)
def create_campaign(
    body: CampaignDocument, db: SessionDep, settings: SettingsDep, user: EngineerUser
) -> CampaignPublic:
    c = validate_campaign_document(body.model_dump(exclude_unset=True), settings.models_dir)
    return _public(_insert(db, c, user, "campaign.create", {}))


@router.get("/{campaign_id}", response_model=CampaignPublic, responses=NOT_FOUND)
def get_campaign(campaign_id: IdPath, db: SessionDep, _user: ViewerUser) -> CampaignPublic:
    return _public(live_row(db, campaign_id))


@router.put(
    "/{campaign_id}",
    response_model=CampaignPublic,
    responses={**NOT_FOUND, **INVALID, **CONFLICT},
)
def replace_campaign(
    campaign_id: IdPath,
    body: CampaignDocument,
    db: SessionDep,
    settings: SettingsDep,
    user: EngineerUser,
) -> CampaignPublic:
    """Replace the document: a new version if it changed (``version`` +1 and its row in
    ``GET /{id}/versions``), the same version if it is identical."""
    row = live_row(db, campaign_id, for_update=True)  # concurrent PUTs number versions in turn
    c = validate_campaign_document(body.model_dump(exclude_unset=True), settings.models_dir)
    if campaign_store.name_taken(db, c.name, except_id=row.id):
        raise _conflict(c.name)
    old = row.document
    new = campaign_store.stored_document(c)
    changed = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    campaign_store.replace(db, row, c, user.username)
    detail = {"name": c.name, "changed": changed, "version": row.version}
    audit.record(db, user, "campaign.update", f"campaign:{row.id}", detail)
    _commit(db, c.name)
    return _public(row)


@router.delete("/{campaign_id}", status_code=status.HTTP_204_NO_CONTENT, responses=NOT_FOUND)
def delete_campaign(campaign_id: IdPath, db: SessionDep, user: EngineerUser) -> Response:
    """Soft delete: the row stays (runs keep their campaign), the API no longer shows it."""
    row = live_row(db, campaign_id)
    campaign_store.soft_delete(row)
    audit.record(db, user, "campaign.delete", f"campaign:{row.id}", {"name": row.name})
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


def _copy_name(db: Session, name: str) -> str:
    for n in range(1, MAX_COPIES + 1):
        suffix = COPY_SUFFIX if n == 1 else f"{COPY_SUFFIX}-{n}"
        candidate = name[: 64 - len(suffix)] + suffix
        if not campaign_store.name_taken(db, candidate):
            return candidate
    raise FieldError("name", "too many copies; give the copy a name", 409)


@router.post(
    "/{campaign_id}/duplicate",
    response_model=CampaignPublic,
    status_code=status.HTTP_201_CREATED,
    responses={**NOT_FOUND, **INVALID, **CONFLICT},
)
def duplicate_campaign(
    campaign_id: IdPath,
    db: SessionDep,
    settings: SettingsDep,
    user: EngineerUser,
    body: Annotated[CampaignDuplicate | None, Body()] = None,
) -> CampaignPublic:
    src = live_row(db, campaign_id)
    name = body.name if body is not None and body.name is not None else _copy_name(db, src.name)
    if not NAME_RE.fullmatch(name):
        raise FieldError("name", "letters, digits, '.', '-' and '_' only, 1-64 long")
    doc = {**src.document, "campaign": {**src.document.get("campaign", {}), "name": name}}
    c = validate_campaign_document(doc, settings.models_dir)
    row = _insert(db, c, user, "campaign.duplicate", {"source": src.id})
    return _public(row)
