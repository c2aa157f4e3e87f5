"""Studies, their results: the table (sorted, paged), CSV and Parquet exports, one point with
its trace, a campaign made from a point, the sensitivity indices (docs/studies.md)."""

import csv
import io
import logging
import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Query, Response, status
from sqlalchemy.orm import Session

from hils.app.core.db import SessionDep
from hils.app.core.deps import EngineerUser, IdPath, SettingsDep, ViewerUser
from hils.app.core.errors import FieldError
from hils.app.core.settings import Settings
from hils.app.core.tables import Study as StudyRow
from hils.app.studies import study_store
from hils.app.studies.study_manager import study_dir

from ..schemas.campaigns import CampaignPublic
from ..schemas.studies import (
    PointCampaignRequest,
    ResultColumn,
    StudyPointPublic,
    StudyResults,
    StudySensitivity,
)
from .studies import (
    CONFLICT,
    CSV,
    INVALID,
    NOT_FOUND,
    PARQUET,
    IndexPath,
    campaign_of,
    live_row,
    parsed_study,
)

router = APIRouter(prefix="/api", tags=["studies"])
log = logging.getLogger("hils.app")


def _units(db: Session, row: StudyRow, settings: Settings) -> dict[str, str]:
    """Units by parameter key and by ``a:<assessment id>`` (the campaign's assessments)."""
    from hils.assessment.evaluate import assessment_unit
    from hils.realtime.assessment_spec import parse_assessments
    from hils.realtime.test_sequence import steps_of
    from hils.studies.study_check import declared_parameters

    try:
        c = campaign_of(db, row.campaign_name, settings.models_dir)
        units = {k: p.unit for k, p in declared_parameters(c, settings.models_dir).items()}
        specs, _errors = parse_assessments(list(c.assessments), [s.name for s in steps_of(c)])
    except Exception:  # the campaign is gone or broken: no units
        return {}
    return units | {f"a:{a.id}": assessment_unit(a) or "1" for a in specs}


def _figure_unit(name: str) -> str | None:
    from hils.assessment.plots import unit_of_name

    if name.endswith("_fraction"):
        return "1"
    return unit_of_name(name) or None


def results_of(db: Session, row: StudyRow, settings: Settings) -> StudyResults:
    """Every stored point as ``results_store`` rows, and their columns."""
    s = parsed_study(row)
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
                extra.append(ResultColumn(name=k, kind="assessment", unit=units.get(k)))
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
    s = parsed_study(row)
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
