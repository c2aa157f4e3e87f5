"""A run's recorded data: signals, decimated trace windows, exports, comparisons (viewers).

The trace is read from the run directory: ``trace.parquet`` once the run is done, the
recorder's ``trace.arrow`` while a HILS run goes (so the live run can be reviewed and exported
as far as it got). ``/api/runs/compare`` is declared here, in a router included before the
runs router, so that "compare" is not taken for a run id.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path as FsPath
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import APIRouter, HTTPException, Query, status
from fastapi.responses import FileResponse, StreamingResponse
from sqlalchemy import select
from starlette.background import BackgroundTask

from hils.app.core.db import SessionDep
from hils.app.core.deps import SettingsDep, ViewerUser
from hils.app.core.errors import FieldError
from hils.app.core.tables import RunEvent
from hils.app.live.signals import DEFAULT_SIGNALS as LIVE_DEFAULT_SIGNALS
from hils.app.traces.compare import (
    DEFAULT_SIGNALS,
    CompareError,
    RunTrace,
    columns_needed,
    compare_runs,
)
from hils.app.traces.decimate import MAX_POINTS, MIN_POINTS, decimate_minmax
from hils.app.traces.export import (
    MEDIA_TYPES,
    export_filename,
    iter_csv,
    parquet_file,
    unit_of,
    write_mf4,
)
from hils.app.traces.trace_store import (
    TIME_COLUMN,
    TraceNotFound,
    UnknownSignal,
    read_trace_columns,
    trace_columns,
    trace_file,
)

from ..schemas.runs import ComparePublic, SignalInfo, SignalsPublic, TracePublic
from .runs import RunIdPath, run_row

Responses = dict[int | str, dict[str, Any]]
router = APIRouter(tags=["runs"])
NO_TRACE: Responses = {404: {"description": "no such run, or it has no trace yet"}}
MAX_SIGNALS = 200
MAX_COMPARE_RUNS = 8
LIST_TEXT = Annotated[str | None, Query(max_length=4000, description="comma separated names")]
FINITE = Query(allow_inf_nan=False, ge=-1e12, le=1e12)


def _names(text: str | None, field: str, limit: int) -> list[str] | None:
    if text is None:
        return None
    names = list(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise FieldError(field, "give at least one name (comma separated)", loc=["query", field])
    if len(names) > limit:
        raise FieldError(field, f"at most {limit} names", loc=["query", field])
    return names


def _run_dir(db: SessionDep, run_id: str) -> FsPath:
    d = FsPath(run_row(db, run_id).run_dir)
    try:
        trace_file(d)
    except TraceNotFound as exc:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"run {run_id} has no trace yet") from exc
    return d


def _json_floats(x: np.ndarray) -> list[float | None]:
    if np.isfinite(x).all():
        return x.tolist()
    return [v if math.isfinite(v) else None for v in x.tolist()]


@router.get("/api/runs/compare", response_model=ComparePublic, responses=NO_TRACE)
def compare(
    db: SessionDep,
    _user: ViewerUser,
    ids: Annotated[
        str,
        Query(max_length=2000, description="run ids, comma separated; the first is the reference"),
    ],
    signals: LIST_TEXT = None,
) -> ComparePublic:
    """Two or more runs aligned in time (interpolated onto the first run's grid over the
    interval all cover), RMS/max/mean difference per signal, also in % of the reference's
    range. Default signals: motor speed (a HILS run's measured speed) and shaft torque."""
    run_ids = _names(ids, "ids", MAX_COMPARE_RUNS) or []
    if len(run_ids) < 2:
        raise FieldError("ids", "give at least two run ids", loc=["query", "ids"])
    names = _names(signals, "signals", MAX_SIGNALS) or list(DEFAULT_SIGNALS)
    traces = []
    for rid in run_ids:
        row = run_row(db, rid)
        d = _run_dir(db, rid)
        try:
            cols = read_trace_columns(d, columns_needed(names, row.mode))
        except UnknownSignal as exc:
            raise FieldError(
                "signals", f"run {rid} has no signal {exc.name!r}", loc=["query", "signals"]
            ) from exc
        traces.append(RunTrace(rid, row.mode, cols))
    try:
        result = compare_runs(traces, names)
    except CompareError as exc:
        raise FieldError(exc.field, exc.reason, loc=["query", exc.field]) from exc
    out = result.as_dict()
    for diff in out["differences"]:
        diff["unit"] = unit_of(diff["reference_column"])
        for k, v in diff.items():
            if isinstance(v, float) and not math.isfinite(v):
                diff[k] = None
    return ComparePublic(**out)


@router.get("/api/runs/{run_id}/signals", response_model=SignalsPublic, responses=NO_TRACE)
def signals_of(run_id: RunIdPath, db: SessionDep, _user: ViewerUser) -> SignalsPublic:
    d = _run_dir(db, run_id)
    names = trace_columns(d)
    return SignalsPublic(
        run_id=run_id,
        source=trace_file(d).name,
        signals=[SignalInfo(name=n, unit=unit_of(n)) for n in names],
    )


@router.get("/api/runs/{run_id}/trace", response_model=TracePublic, responses=NO_TRACE)
def trace(
    run_id: RunIdPath,
    db: SessionDep,
    _user: ViewerUser,
    signals: LIST_TEXT = None,
    t0: Annotated[float | None, FINITE] = None,
    t1: Annotated[float | None, FINITE] = None,
    max_points: Annotated[int, Query(ge=MIN_POINTS, le=MAX_POINTS)] = 2000,
) -> TracePublic:
    """A window ``t0 <= time_s <= t1`` of the named signals (comma separated; default: the
    live view's signals present), min/max-decimated to at most ``max_points`` per signal."""
    if t0 is not None and t1 is not None and t1 < t0:
        raise FieldError("t1", "must not be before t0", loc=["query", "t1"])
    d = _run_dir(db, run_id)
    names = _names(signals, "signals", MAX_SIGNALS)
    if names is None:
        present = set(trace_columns(d))
        names = [n for n in LIVE_DEFAULT_SIGNALS if n in present and n != TIME_COLUMN]
    names = [n for n in names if n != TIME_COLUMN]
    try:
        cols = read_trace_columns(d, names, t0, t1)
    except UnknownSignal as exc:
        raise FieldError(
            "signals", f"unknown signal {exc.name!r}", loc=["query", "signals"]
        ) from exc
    dec = decimate_minmax(cols[TIME_COLUMN], {n: cols[n] for n in names}, max_points, t0, t1)
    return TracePublic(
        run_id=run_id,
        source=trace_file(d).name,
        t0=t0,
        t1=t1,
        max_points=max_points,
        samples_in_window=dec.samples_in_window,
        bucket_samples=dec.bucket_samples,
        decimated=dec.decimated,
        time_s=_json_floats(dec.time_s),
        signals={n: _json_floats(v) for n, v in dec.signals.items()},
        units={n: unit_of(n) for n in [TIME_COLUMN, *names]},
    )


@router.get(
    "/api/runs/{run_id}/export",
    responses={**NO_TRACE, 200: {"content": {v: {} for v in MEDIA_TYPES.values()}}},
    response_model=None,
)
def export(
    run_id: RunIdPath,
    db: SessionDep,
    settings: SettingsDep,
    _user: ViewerUser,
    format: Annotated[Literal["csv", "parquet", "mf4"], Query()] = "csv",
) -> StreamingResponse | FileResponse:
    """The whole trace (every signal, every sample) as CSV (streamed), Parquet or MF4 (ASAM
    MDF 4.10 with units, the campaign attached and the notes in the file comment)."""
    row = run_row(db, run_id)
    d = _run_dir(db, run_id)
    name = export_filename(run_id, format)
    if format == "csv":
        return StreamingResponse(
            iter_csv(d),
            media_type=MEDIA_TYPES["csv"],
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )
    scratch = FsPath(settings.data_dir) / "exports"
    scratch.mkdir(parents=True, exist_ok=True)
    if format == "parquet":
        path, temporary = parquet_file(d, scratch)
    else:
        q = select(RunEvent).where(RunEvent.run_id == run_id, RunEvent.kind == "note")
        notes = [(e.t_s, f"{e.user or ''}: {e.text}") for e in db.scalars(q.order_by(RunEvent.id))]
        with tempfile.NamedTemporaryFile(dir=scratch, suffix=".mf4", delete=False) as f:
            path = FsPath(f.name)
        try:
            write_mf4(d, path, run_id, row.document, notes)
        except BaseException:
            path.unlink(missing_ok=True)
            raise
        temporary = True
    cleanup = BackgroundTask(path.unlink, missing_ok=True) if temporary else None
    return FileResponse(path, media_type=MEDIA_TYPES[format], filename=name, background=cleanup)
