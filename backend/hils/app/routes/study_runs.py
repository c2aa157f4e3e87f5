"""Studies, their runs: the parameters a study of a campaign may vary (the form's fields),
``POST /api/studies/{id}/run`` (the missing points, on the embedded cluster or
``HILS_DASK_SCHEDULER``; refused beside a HILS run) and ``/cancel`` (docs/studies.md)."""

import math
from collections.abc import Mapping
from pathlib import Path as FsPath
from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException, Query, Request, status

from hils.app.core.db import SessionDep
from hils.app.core.deps import EngineerUser, IdPath, SettingsDep, ViewerUser
from hils.app.core.errors import FieldError
from hils.app.studies.study_manager import StudyConflict
from hils.realtime.campaign import Campaign, CampaignError
from hils.studies.study_spec import parse_study

from ..schemas.studies import (
    StudyParameterPublic,
    StudyPublic,
    StudyRunRequest,
)
from .studies import (
    CONFLICT,
    NOT_FOUND,
    campaign_of,
    live_row,
    study_manager_of,
    study_public,
)

router = APIRouter(prefix="/api", tags=["studies"])


def _machine_values(c: Campaign, models_dir: FsPath) -> dict[str, float]:
    import tomllib

    from hils.physics.model.declarations import parameter_tables
    from hils.physics.model.machine import resolve_machine

    doc = tomllib.loads(resolve_machine(c.machine, models_dir).read_text())
    out: dict[str, float] = {}
    for section, table, decl in parameter_tables(doc):
        if not isinstance(table, Mapping):
            continue
        for p in decl:
            v = table.get(p.key)
            if isinstance(v, int | float) and not isinstance(v, bool):
                out[f"{section}.{p.key}"] = float(v)
    return out


def _number(x: Any) -> float | None:
    return float(x) if isinstance(x, int | float) and math.isfinite(x) else None


@router.get(
    "/study-parameters",
    response_model=list[StudyParameterPublic],
    responses={404: {"description": "no such campaign"}},
)
def study_parameters(
    db: SessionDep,
    settings: SettingsDep,
    _user: ViewerUser,
    campaign: Annotated[str, Query(min_length=1, max_length=64, description="a campaign's name")],
) -> list[StudyParameterPublic]:
    """Every key a study of ``campaign`` may vary: its unit, range and the campaign's value."""
    from hils.studies.study_check import declared_parameters

    try:
        c = campaign_of(db, campaign, settings.models_dir)
        declared = declared_parameters(c, settings.models_dir)
        machine = _machine_values(c, settings.models_dir)
    except CampaignError as exc:
        raise FieldError("campaign", exc.reason, 404, loc=["query", "campaign"]) from exc
    own = {"solver.dt_s": c.dt_s, "cycle.time_scale": 1.0}
    out = []
    for key, p in declared.items():
        value = c.machine_overrides.get(key, own.get(key, machine.get(key, p.default)))
        out.append(
            StudyParameterPublic(
                key=key,
                unit=p.unit,
                description=p.description,
                minimum=_number(p.minimum),
                maximum=_number(p.maximum),
                default=_number(p.default),
                positive=p.positive,
                value=_number(value),
            )
        )
    return out


# ---------------------------------------------------------------------------- run, cancel
@router.post(
    "/studies/{study_id}/run",
    response_model=StudyPublic,
    status_code=status.HTTP_202_ACCEPTED,
    responses={**NOT_FOUND, **CONFLICT},
)
def run_study(
    study_id: IdPath,
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    user: EngineerUser,
    body: Annotated[StudyRunRequest | None, Body()] = None,
) -> StudyPublic:
    """Run the points not stored yet (``fresh``: all of them) on the Dask cluster."""
    from hils.studies.study_check import check_study

    manager = study_manager_of(request)
    row = live_row(db, study_id)
    try:
        s = parse_study(row.document)
        c = campaign_of(db, s.campaign, settings.models_dir)
        check_study(s, c, settings.models_dir)
    except CampaignError as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, f"the study cannot run: {exc}") from exc
    try:
        manager.start(db, row, s, c, user, fresh=bool(body and body.fresh))
    except StudyConflict as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc
    db.refresh(row)
    return study_public(row)


@router.post(
    "/studies/{study_id}/cancel",
    response_model=StudyPublic,
    status_code=status.HTTP_202_ACCEPTED,
    responses={**NOT_FOUND, **CONFLICT},
)
def cancel_study(
    study_id: IdPath, request: Request, db: SessionDep, user: EngineerUser
) -> StudyPublic:
    """Stop the running study (state cancelling, then cancelled); computed points stay."""
    row = live_row(db, study_id)
    try:
        study_manager_of(request).cancel(db, row, user)
    except StudyConflict as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc
    db.refresh(row)
    return study_public(row)


# ---------------------------------------------------------------------------- results
