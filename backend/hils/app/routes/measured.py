"""Measured references (viewers): a cycle's measured outputs, and a run against them.

``GET /api/cycles/{name}/reference`` answers the reference of an imported cycle, min/max
decimated like the cycle preview; ``GET /api/runs/{run_id}/measured`` compares a run with the
reference of its campaign's cycle (``app/traces/measured.py``: delay by cross-correlation,
differences in % of the measured range), decimated for the plot.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from fastapi import APIRouter, HTTPException, Query, status

from hils.app.core.db import SessionDep
from hils.app.core.deps import SettingsDep, ViewerUser
from hils.app.core.errors import FieldError, ResponsesDoc
from hils.app.traces.compare import RunTrace, column_for, columns_needed
from hils.app.traces.decimate import decimate_minmax
from hils.app.traces.measured import MeasuredError, compare_with_measurement
from hils.app.traces.trace_store import UnknownSignal, read_trace_columns, trace_columns
from hils.fielddata.reference import (
    MeasuredReference,
    NoReference,
    has_reference,
    load_reference,
)
from hils.physics.model.cycle import list_cycles

from ..schemas.cycle_imports import MeasuredComparison, MeasuredReferenceTrace, MeasuredSignal
from .cycles import NamePath
from .run_traces import LIST_TEXT, MAX_SIGNALS, _names, _run_dir
from .runs import RunIdPath, run_row

router = APIRouter(tags=["cycle imports"])
MaxPoints = Annotated[int, Query(ge=2, le=20000)]
NO_REFERENCE: ResponsesDoc = {404: {"description": "unknown cycle, or it has no reference"}}


def _floats(x: np.ndarray) -> list[float | None]:
    return [v if math.isfinite(v) else None for v in x.tolist()]


def _reference(name: str, settings: SettingsDep) -> MeasuredReference:
    if name not in list_cycles(settings.models_dir):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no cycle {name!r}")
    if not has_reference(name, settings.models_dir):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"cycle {name!r} has no measured reference")
    return load_reference(name, settings.models_dir)


@router.get(
    "/api/cycles/{name}/reference", response_model=MeasuredReferenceTrace, responses=NO_REFERENCE
)
def reference(
    name: NamePath, settings: SettingsDep, _user: ViewerUser, max_points: MaxPoints = 1000
) -> MeasuredReferenceTrace:
    ref = _reference(name, settings)
    d = decimate_minmax(ref.time_s, ref.columns, max_points, exact_count=True)
    return MeasuredReferenceTrace(
        cycle=name,
        source_file=ref.source_file,
        time_s=d.time_s.tolist(),
        columns={k: _floats(v) for k, v in d.signals.items()},
        units=ref.units,
    )


@router.get(
    "/api/runs/{run_id}/measured",
    response_model=MeasuredComparison,
    responses={
        404: {"description": "no such run, or it has no trace yet"},
        422: {"description": "field run_id (its cycle has no reference) or signals"},
    },
)
def measured(
    run_id: RunIdPath,
    db: SessionDep,
    settings: SettingsDep,
    _user: ViewerUser,
    signals: LIST_TEXT = None,
    delay_signal: Annotated[str | None, Query(max_length=128)] = None,
    max_points: MaxPoints = 1000,
) -> MeasuredComparison:
    """The run against its cycle's measured reference (default signals: every reference
    signal the run has), the measurement shifted by its estimated delay."""
    row = run_row(db, run_id)
    d = _run_dir(db, run_id)
    cycle = str((row.document or {}).get("campaign", {}).get("cycle", ""))
    try:
        ref = load_reference(cycle, settings.models_dir)
    except NoReference as exc:
        raise FieldError(
            "run_id",
            f"cycle {cycle!r} of this run has no measured reference",
            loc=["path", "run_id"],
        ) from exc
    names = _names(signals, "signals", MAX_SIGNALS)
    if names is None:
        present = set(trace_columns(d))
        names = [s for s in ref.signals if column_for(s, row.mode) in present]
        if not names:
            raise FieldError(
                "signals",
                f"the run has none of the reference's signals ({', '.join(ref.signals)})",
                loc=["query", "signals"],
            )
    for s in names:
        if s not in ref.columns:
            raise FieldError(
                "signals",
                f"{s!r} is not in the measured reference (it has: {', '.join(ref.signals)})",
                loc=["query", "signals"],
            )
    try:
        cols = read_trace_columns(d, columns_needed(names, row.mode))
    except UnknownSignal as exc:
        raise FieldError(
            "signals", f"run {run_id} has no signal {exc.name!r}", loc=["query", "signals"]
        ) from exc
    try:
        result = compare_with_measurement(
            RunTrace(run_id, row.mode, cols), ref, names, delay_signal
        )
    except MeasuredError as exc:
        where = "path" if exc.field == "run_id" else "query"
        raise FieldError(exc.field, exc.reason, loc=[where, exc.field]) from exc
    series = {f"run:{s}": v for s, v in result.run.items()}
    series.update({f"measured:{s}": v for s, v in result.measured.items()})
    dec = decimate_minmax(result.time_s, series, max_points, exact_count=True)
    return MeasuredComparison(
        run_id=run_id,
        cycle=cycle,
        source_file=ref.source_file,
        delay_s=result.delay_s,
        delay_signal=result.delay_signal,
        window_s=result.window_s,
        signals=[MeasuredSignal(**_json(x.__dict__)) for x in result.signals],
        time_s=dec.time_s.tolist(),
        run={s: _floats(dec.signals[f"run:{s}"]) for s in names},
        measured={s: _floats(dec.signals[f"measured:{s}"]) for s in names},
    )


def _json(d: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}
