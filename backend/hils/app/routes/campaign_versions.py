"""Campaign files and versions: the stored campaign as the TOML file ``hils run`` and
``hils test`` read, and the saved versions (every PUT that changed the document is one,
``campaign_store``), each with its document and as TOML. Viewers read; versions are written
only by ``PUT /api/campaigns/{id}`` (``routes.campaigns``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any

from fastapi import APIRouter, Path, Query, Response
from sqlalchemy.orm import Session

from hils.app.core.db import SessionDep
from hils.app.core.deps import MAX_ID, IdPath, ViewerUser
from hils.app.core.errors import FieldError, ResponsesDoc
from hils.app.core.tables import Campaign as CampaignRow
from hils.app.core.tables import CampaignVersion
from hils.app.runs import campaign_store

from ..schemas.campaigns import (
    CampaignVersionDocument,
    CampaignVersionPublic,
    CampaignVersionSummary,
)
from .campaigns import NOT_FOUND, live_row

router = APIRouter(prefix="/api/campaigns", tags=["campaigns"])
NO_VERSION: ResponsesDoc = {404: {"description": "no such campaign (or deleted), or version"}}
TOML: ResponsesDoc = {200: {"content": {"application/toml": {}}}}
VersionPath = Annotated[int, Path(ge=1, le=MAX_ID, description="a version of the campaign")]


def _toml_response(name: str, document: Mapping[str, Any], origin: str, filename: str) -> Response:
    import tomli_w

    doc = {k: v for k, v in document.items() if v not in (None, [], {})}
    text = f"# campaign {name!r} as stored by the console ({origin})\n" + tomli_w.dumps(doc)
    return Response(
        text,
        media_type="application/toml",
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )


@router.get(
    "/{campaign_id}/campaign.toml", response_class=Response, responses={**NOT_FOUND, **TOML}
)
def campaign_toml(campaign_id: IdPath, db: SessionDep, _user: ViewerUser) -> Response:
    """The campaign document as a TOML file (what ``hils run`` and ``hils test`` read): the
    same test runs headless or in CI from what the console stores."""
    row = live_row(db, campaign_id)
    origin = f"id {row.id}, version {row.version}"
    return _toml_response(row.name, row.document, origin, f"{row.name}.toml")


def _assessment_ids(doc: Mapping[str, Any]) -> list[str]:
    return [str(a.get("id")) for a in doc.get("assessments") or [] if isinstance(a, Mapping)]


def summarize(doc: Mapping[str, Any], previous: Mapping[str, Any] | None) -> CampaignVersionSummary:
    """What ``doc`` changed against ``previous`` (None: the first version)."""
    before = previous or {}
    changed = (
        sorted(k for k in set(doc) | set(before) if doc.get(k) != before.get(k))
        if previous is not None
        else []
    )
    ids, old_ids = _assessment_ids(doc), _assessment_ids(before)
    return CampaignVersionSummary(
        changed=changed,
        steps=len(doc.get("steps") or []),
        assessments=len(ids),
        assessments_added=[i for i in ids if i not in old_ids] if previous is not None else [],
        assessments_removed=[i for i in old_ids if i not in ids],
    )


def _version(db: Session, row: CampaignRow, version: int) -> CampaignVersion:
    v = campaign_store.get_version(db, row.id, version)
    if v is None:
        why = f"campaign {row.id} has no version {version} (current: {row.version})"
        raise FieldError("version", why, 404, loc=["path", "version"])
    return v


@router.get(
    "/{campaign_id}/versions", response_model=list[CampaignVersionPublic], responses=NOT_FOUND
)
def list_versions(
    campaign_id: IdPath,
    db: SessionDep,
    _user: ViewerUser,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[CampaignVersionPublic]:
    """The campaign's saved versions, newest first, each with what it changed against the
    version before it (top-level sections, its numbers of steps and assessments)."""
    row = live_row(db, campaign_id)
    rows = campaign_store.versions(db, row.id, limit + 1, offset)  # +1: the last one's previous
    out = []
    for i, v in enumerate(rows[:limit]):
        prev = rows[i + 1].document if i + 1 < len(rows) else None  # None: version 1
        out.append(
            CampaignVersionPublic(
                version=v.version,
                name=v.name,
                saved_by=v.saved_by,
                saved_at=v.saved_at,
                summary=summarize(v.document, prev),
            )
        )
    return out


@router.get(
    "/{campaign_id}/versions/{version}",
    response_model=CampaignVersionDocument,
    responses=NO_VERSION,
)
def get_version(
    campaign_id: IdPath, version: VersionPath, db: SessionDep, _user: ViewerUser
) -> CampaignVersionDocument:
    """One saved version of the campaign with its document."""
    row = live_row(db, campaign_id)
    v = _version(db, row, version)
    return CampaignVersionDocument(
        campaign_id=row.id,
        version=v.version,
        name=v.name,
        saved_by=v.saved_by,
        saved_at=v.saved_at,
        current=v.version == row.version,
        document=v.document,
    )


@router.get(
    "/{campaign_id}/versions/{version}/campaign.toml",
    response_class=Response,
    responses={**NO_VERSION, **TOML},
)
def version_toml(
    campaign_id: IdPath, version: VersionPath, db: SessionDep, _user: ViewerUser
) -> Response:
    """One saved version of the campaign as a TOML file (as ``GET /{id}/campaign.toml``): what
    an earlier run ran, to run it again headless."""
    row = live_row(db, campaign_id)
    v = _version(db, row, version)
    origin = f"id {row.id}, version {v.version}"
    return _toml_response(v.name, v.document, origin, f"{v.name}-v{v.version}.toml")
