"""Studies: parameter sweeps, designs of experiments and sensitivity over a campaign
(``hils.studies``; docs/studies.md), stored, run on Dask and read back.

Viewers read; engineers and above write and run. The body of POST and PUT is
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

import csv
import io
import logging
import math
import re
from collections.abc import Mapping
from pathlib import Path as FsPath
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, HTTPException, Path, Query, Request, Response, status
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from hils.app.core import audit
from hils.app.core.db import SessionDep
from hils.app.core.deps import MAX_ID, EngineerUser, IdPath, SettingsDep, ViewerUser
from hils.app.core.errors import FieldError, FieldErrors, ResponsesDoc
from hils.app.core.settings import Settings
from hils.app.core.tables import Study as StudyRow
from hils.app.studies import study_store
from hils.app.studies.study_manager import StudyConflict, StudyManager, remove_results, study_dir
from hils.realtime.campaign import Campaign, CampaignError, CampaignErrors
from hils.studies.study_spec import Study, parse_study, point_count

from ..schemas.campaigns import CampaignPublic
from ..schemas.studies import (
    PointCampaignRequest,
    ResultColumn,
    StudyDocument,
    StudyParameterPublic,
    StudyPointPublic,
    StudyProgress,
    StudyPublic,
    StudyReplace,
    StudyResults,
    StudyRunRequest,
    StudySensitivity,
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


def _doc_error(field: str, reason: str, status_code: int = 422) -> FieldError:
    return FieldError(
        f"document.{field}", reason, status_code, loc=["body", "document", *_doc_loc(field)]
    )


def _doc_errors(exc: CampaignError) -> FieldErrors:
    errors = exc.errors if isinstance(exc, CampaignErrors) else [exc]
    seen: set[str] = set()
    out = []
    for e in errors:
        if e.field not in seen:
            seen.add(e.field)
            out.append(_doc_error(e.field, e.reason))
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
        raise _doc_errors(exc) from exc
    except Exception as exc:  # a model-file problem the checks did not foresee: still a 422
        log.warning("study check failed unexpectedly", exc_info=exc)
        why = f"cannot be checked against the model files: {exc}"
        raise _doc_error("study.campaign", why) from exc
    return s


def fingerprint_of(s: Study) -> str:
    from hils.studies.design import design_points
    from hils.studies.results_store import fingerprint

    return fingerprint(design_points(s), [p.key for p in s.parameters])


# ---------------------------------------------------------------------------- helpers
def _manager(request: Request) -> StudyManager:
    manager: StudyManager | None = getattr(request.app.state, "study_manager", None)
    if manager is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the server is starting")
    return manager


def _parsed(row: StudyRow) -> Study | None:
    try:
        return parse_study(row.document)
    except CampaignError:
        return None


def _public(row: StudyRow, manager: StudyManager | None = None) -> StudyPublic:
    """The row as the API shows it; a running study's progress from its manager (fresher than
    the row's, which is written at most twice a second)."""
    s = _parsed(row)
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


def _conflict(name: str) -> FieldError:
    return FieldError(
        "document.study.name",
        f"a study named {name!r} exists",
        409,
        loc=["body", "document", "study", "name"],
    )


def _commit(db: Session, name: str) -> None:
    try:
        db.commit()
    except IntegrityError as exc:
        db.rollback()
        raise _conflict(name) from exc


def _busy(manager: StudyManager, row: StudyRow, what: str) -> None:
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
    return [_public(r, manager) for r in study_store.list_live(db, limit, offset)]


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
        raise _conflict(s.name)
    row = study_store.add(db, s, user.username, fingerprint_of(s))
    audit.record(db, user, "study.create", f"study:{row.id}", {"name": s.name})
    _commit(db, s.name)
    return _public(row)


@router.get("/studies/{study_id}", response_model=StudyPublic, responses=NOT_FOUND)
def get_study(study_id: IdPath, request: Request, db: SessionDep, _user: ViewerUser) -> StudyPublic:
    return _public(live_row(db, study_id), getattr(request.app.state, "study_manager", None))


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
    _busy(_manager(request), row, "cancel it before editing")
    if body.expected_version is not None and body.expected_version != row.version:
        raise FieldError(
            "expected_version",
            f"the study is at version {row.version} (edited meanwhile): reload it",
            409,
        )
    s = validate_study(db, body.document, settings)
    if study_store.name_taken(db, s.name, except_id=row.id):
        raise _conflict(s.name)
    old, old_campaign = row.document, row.campaign_name
    if study_store.replace(db, row, s, user.username):
        fp = fingerprint_of(s)
        cleared = fp != row.fingerprint or s.campaign != old_campaign
        if cleared:
            study_store.clear_results(db, row)
            row.fingerprint, row.state = fp, "idle"
            row.started_at = row.ended_at = None
        new = row.document
        changed = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        detail = {"name": s.name, "version": row.version, "changed": changed, "cleared": cleared}
        audit.record(db, user, "study.update", f"study:{row.id}", detail)
        _commit(db, s.name)
        if cleared:
            remove_results(settings, row.id)
    return _public(row)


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
    _busy(_manager(request), row, "cancel it before deleting")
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

    manager = _manager(request)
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
    return _public(row)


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
        _manager(request).cancel(db, row, user)
    except StudyConflict as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc
    db.refresh(row)
    return _public(row)


# ---------------------------------------------------------------------------- results
def _units(db: Session, row: StudyRow, settings: Settings) -> dict[str, str]:
    from hils.studies.study_check import declared_parameters

    try:
        c = campaign_of(db, row.campaign_name, settings.models_dir)
        return {k: p.unit for k, p in declared_parameters(c, settings.models_dir).items()}
    except Exception:  # the campaign is gone or broken: no units
        return {}


def _figure_unit(name: str) -> str | None:
    from hils.assessment.plots import unit_of_name

    if name.endswith("_fraction"):
        return "1"
    return unit_of_name(name) or None


def results_of(db: Session, row: StudyRow, settings: Settings) -> StudyResults:
    """Every stored point as ``results_store`` rows, and their columns."""
    s = _parsed(row)
    keys = [p.key for p in s.parameters] if s is not None else []
    rows = [study_store.flat_row(p, keys) for p in study_store.points(db, row.id)]
    units = _units(db, row, settings)
    columns = [
        ResultColumn(name="index", kind="index", unit=None),
        ResultColumn(name="status", kind="status", unit=None),
        ResultColumn(name="error", kind="text", unit=None),
        ResultColumn(name="wall_s", kind="result", unit="s"),
        ResultColumn(name="verdict", kind="status", unit=None),
    ]
    columns += [ResultColumn(name=f"p:{k}", kind="parameter", unit=units.get(k)) for k in keys]
    seen = {c.name for c in columns}
    extra: list[ResultColumn] = []
    for r in rows:
        for k in r:
            if k in seen:
                continue
            seen.add(k)
            kind, _, name = k.partition(":")
            if kind == "f":
                extra.append(ResultColumn(name=k, kind="figure", unit=_figure_unit(name)))
            elif kind == "a":
                extra.append(ResultColumn(name=k, kind="assessment", unit=None))
            elif kind == "r":
                extra.append(ResultColumn(name=k, kind="result", unit=None))
    order = {"figure": 0, "assessment": 1, "result": 2}
    columns += sorted(extra, key=lambda c: (order[c.kind], c.name.partition(":")[2], c.name))
    names = [c.name for c in columns]
    return StudyResults(
        columns=columns, rows=[{n: r.get(n) for n in names} for r in rows], total=len(rows)
    )


def _sort_key(v: Any) -> tuple[int, Any]:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return (1, 0)
    return (0, v)


@router.get(
    "/studies/{study_id}/results",
    response_model=StudyResults,
    responses={**NOT_FOUND, **INVALID},
)
def study_results(
    study_id: IdPath,
    db: SessionDep,
    settings: SettingsDep,
    _user: ViewerUser,
    sort: Annotated[str | None, Query(max_length=300, description="a column's name")] = None,
    order: Annotated[Literal["asc", "desc"], Query()] = "asc",
    limit: Annotated[int, Query(ge=1, le=100_000)] = 1000,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> StudyResults:
    """The stored points, one row each (columns as ``results_store``'s), sorted by a column
    (nulls last either way)."""
    res = results_of(db, live_row(db, study_id), settings)
    rows = res.rows
    if sort is not None:
        if sort not in {c.name for c in res.columns}:
            raise FieldError("sort", f"unknown column {sort!r}", loc=["query", "sort"])
        present = [r for r in rows if _sort_key(r.get(sort))[0] == 0]
        absent = [r for r in rows if _sort_key(r.get(sort))[0] == 1]
        try:
            present.sort(key=lambda r: r[sort], reverse=order == "desc")
        except TypeError:  # mixed types: as text
            present.sort(key=lambda r: str(r[sort]), reverse=order == "desc")
        rows = present + absent
    elif order == "desc":
        rows = rows[::-1]
    res.rows = rows[offset : offset + limit]
    return res


@router.get(
    "/studies/{study_id}/results.csv", response_class=Response, responses={**NOT_FOUND, **CSV}
)
def study_results_csv(
    study_id: IdPath, db: SessionDep, settings: SettingsDep, _user: ViewerUser
) -> Response:
    row = live_row(db, study_id)
    res = results_of(db, row, settings)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([c.name for c in res.columns])
    for r in res.rows:
        w.writerow(["" if r[c.name] is None else r[c.name] for c in res.columns])
    return Response(
        buf.getvalue(),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="{row.name}-results.csv"'},
    )


@router.get(
    "/studies/{study_id}/results.parquet",
    response_class=Response,
    responses={**NOT_FOUND, **PARQUET},
)
def study_results_parquet(
    study_id: IdPath, db: SessionDep, settings: SettingsDep, _user: ViewerUser
) -> Response:
    import pyarrow as pa
    import pyarrow.parquet as pq

    row = live_row(db, study_id)
    res = results_of(db, row, settings)
    names = [c.name for c in res.columns]
    table = (
        pa.Table.from_pylist(res.rows)
        if res.rows
        else pa.table({n: pa.array([], pa.string()) for n in names})
    )
    buf = io.BytesIO()
    pq.write_table(table.select(names), buf)
    return Response(
        buf.getvalue(),
        media_type="application/vnd.apache.parquet",
        headers={"Content-Disposition": f'attachment; filename="{row.name}-results.parquet"'},
    )


def _point(db: Session, row: StudyRow, index: int) -> Any:
    p = study_store.point(db, row.id, index)
    if p is None:
        raise FieldError(
            "index", f"point {index} of study {row.id} is not computed", 404, loc=["path", "index"]
        )
    return p


@router.get(
    "/studies/{study_id}/points/{index}",
    response_model=StudyPointPublic,
    responses={404: {"description": "no such study, or the point is not computed"}},
)
def study_point(
    study_id: IdPath, index: IndexPath, db: SessionDep, settings: SettingsDep, _user: ViewerUser
) -> StudyPointPublic:
    from hils.studies.results_store import point_trace

    row = live_row(db, study_id)
    p = _point(db, row, index)
    trace: dict[str, list[float | None]] | None = None
    d = study_dir(settings, row.id)
    if (d / "traces").is_dir():
        raw = point_trace(d, index)
        if raw is not None:
            trace = {
                k: [x if isinstance(x, int | float) and math.isfinite(x) else None for x in v]
                for k, v in raw.items()
            }
    return StudyPointPublic(
        index=p.index,
        status=p.status,
        error=p.error,
        values=p.values or {},
        figures=p.figures or {},
        assessments=p.assessments or {},
        verdict=p.verdict,
        trace=trace,
    )


@router.post(
    "/studies/{study_id}/points/{index}/campaign",
    response_model=CampaignPublic,
    status_code=status.HTTP_201_CREATED,
    responses={404: {"description": "no such study or point"}, **INVALID, **CONFLICT},
)
def point_campaign(
    study_id: IdPath,
    index: IndexPath,
    body: PointCampaignRequest,
    db: SessionDep,
    settings: SettingsDep,
    user: EngineerUser,
) -> CampaignPublic:
    """A new campaign: the study's campaign with the point's machine keys in its
    ``machine_overrides`` and its ``solver.dt_s``, mode unchanged (to run it on the bench)."""
    from hils.studies.point_run import STUDY_KEYS

    from .campaigns import _insert, validate_campaign_document
    from .campaigns import _public as campaign_public

    row = live_row(db, study_id)
    p = _point(db, row, index)
    values = dict(p.values or {})
    if "cycle.time_scale" in values:
        raise FieldError(
            "cycle.time_scale",
            "the study varies the cycle's time scale, which is not a campaign field: "
            "this point has no campaign",
        )
    base = study_store.live_campaign(db, row.campaign_name)
    if base is None:
        raise HTTPException(status.HTTP_409_CONFLICT, f"campaign {row.campaign_name!r} is gone")
    doc = {k: v for k, v in base.document.items()}
    section = dict(doc.get("campaign") or {})
    section["name"] = body.name
    if body.description is not None:
        section["description"] = body.description
    doc["campaign"] = section
    overrides = dict(doc.get("machine_overrides") or {})
    overrides.update({k: float(v) for k, v in values.items() if k not in STUDY_KEYS})
    doc["machine_overrides"] = overrides
    if "solver.dt_s" in values:
        doc["solver"] = {**(doc.get("solver") or {}), "dt_s": float(values["solver.dt_s"])}
    c = validate_campaign_document(doc, settings.models_dir)
    detail = {"study": row.id, "point": index}
    return campaign_public(_insert(db, c, user, "campaign.create", detail))


# ---------------------------------------------------------------------------- sensitivity
@router.get(
    "/studies/{study_id}/sensitivity",
    response_model=StudySensitivity,
    responses={**NOT_FOUND, **CONFLICT},
)
def study_sensitivity(
    study_id: IdPath, db: SessionDep, settings: SettingsDep, _user: ViewerUser
) -> StudySensitivity:
    """Sensitivity indices of the study's outputs (``hils.studies.sensitivity``)."""
    from hils.studies.sensitivity import sensitivity_indices

    row = live_row(db, study_id)
    s = _parsed(row)
    if s is None:
        raise HTTPException(status.HTTP_409_CONFLICT, "the stored document does not parse")
    rows = results_of(db, row, settings).rows
    try:
        out = sensitivity_indices(s, rows)
    except ValueError as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from exc
    return StudySensitivity.model_validate(_json_safe(out))


def _json_safe(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    return x
