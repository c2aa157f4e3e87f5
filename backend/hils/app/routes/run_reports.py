"""A judged test run's report (JSON, HTML, JUnit XML) and a campaign's history (viewers).

The run manager judges a run of a test campaign when it ends (``app/runs/run_judging.py``)
and the reports are the files ``judge`` wrote into the run directory
(``hils.assessment.reports.REPORT_FILES``); the verdict and the assessments are also rows
(``runs.verdict``, ``run_assessments``: ``app/runs/run_results.py``), which the history reads.
A run that is not a test, not judged yet, or whose judging failed has no report (404 saying
which). The HTML page is served with a policy of its own: it has one inline ``<style>`` and
inline SVG plots, no script (``REPORT_CSP``).
"""

from __future__ import annotations

from pathlib import Path as FsPath
from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, status
from fastapi.responses import FileResponse

from hils.app.core.db import SessionDep
from hils.app.core.deps import IdPath, ViewerUser
from hils.app.core.errors import ResponsesDoc
from hils.app.core.tables import Run
from hils.app.runs import campaign_store, report_files, run_results
from hils.assessment.reports import REPORT_MEDIA_TYPES

from ..schemas.reports import (
    CampaignHistory,
    HistoryAssessment,
    HistoryAssessmentInfo,
    HistoryRun,
    TestResultDocument,
)
from .runs import RunIdPath, run_row

router = APIRouter(tags=["runs"])
NO_REPORT: ResponsesDoc = {
    404: {"description": "no such run, or no report: not a test, not judged yet, judging failed"}
}
REPORT_CSP = "; ".join(
    [
        "default-src 'none'",
        "style-src 'unsafe-inline'",
        "img-src data:",
        "base-uri 'none'",
        "form-action 'none'",
        "frame-ancestors 'self'",
    ]
)
MAX_HISTORY = 200


def _report(row: Run, kind: str) -> FsPath:
    """The report file of ``kind`` of a judged run, or 404 saying why there is none."""
    path = report_files.report_file(FsPath(row.run_dir), kind) if row.verdict else None
    if path is not None:
        return path
    if not (row.document or {}).get("steps") and not (row.document or {}).get("assessments"):
        why = "it is not a test (its campaign has no steps or assessments)"
    elif row.verdict is None:
        why = "it is not judged yet"
    else:
        why = row.verdict_message or f"its report file {kind} is missing"
    raise HTTPException(status.HTTP_404_NOT_FOUND, f"no report for run {row.id}: {why}")


@router.get(
    "/api/runs/{run_id}/report",
    response_model=TestResultDocument,
    response_model_exclude_unset=True,
    responses=NO_REPORT,
)
def report_json(run_id: RunIdPath, db: SessionDep, _user: ViewerUser) -> TestResultDocument:
    """The result document of a judged test run (``hils-test-result/1``: verdict, run, timing,
    events, steps, assessments, summary; docs/test-sequences.md)."""
    row = run_row(db, run_id)
    path = _report(row, "json")
    doc = report_files.read_result(path.parent)
    if doc is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no report for run {run_id}: unreadable")
    return TestResultDocument.model_validate(doc)


@router.get(
    "/api/runs/{run_id}/report.html",
    response_class=FileResponse,
    responses={**NO_REPORT, 200: {"content": {"text/html": {}}}},
)
def report_html(
    run_id: RunIdPath,
    db: SessionDep,
    _user: ViewerUser,
    download: Annotated[bool, Query(description="as an attachment (else inline)")] = False,
) -> FileResponse:
    """The report page (self-contained HTML: inline style and SVG plots, no script), inline or
    with ``download=1`` as an attachment; served with a strict CSP of its own."""
    path = _report(run_row(db, run_id), "html")
    return FileResponse(
        path,
        media_type=REPORT_MEDIA_TYPES["html"],
        filename=f"{run_id}-report.html",
        content_disposition_type="attachment" if download else "inline",
        headers={"Content-Security-Policy": REPORT_CSP},
    )


@router.get(
    "/api/runs/{run_id}/report.xml",
    response_class=FileResponse,
    responses={**NO_REPORT, 200: {"content": {"application/xml": {}}}},
)
def report_junit(run_id: RunIdPath, db: SessionDep, _user: ViewerUser) -> FileResponse:
    """The JUnit XML of a judged test run (one testcase per assessment), as an attachment."""
    path = _report(run_row(db, run_id), "junit")
    return FileResponse(
        path, media_type=REPORT_MEDIA_TYPES["junit"], filename=f"{run_id}-report.xml"
    )


@router.get(
    "/api/campaigns/{campaign_id}/history",
    response_model=CampaignHistory,
    responses={404: {"description": "no such campaign (or deleted)"}},
)
def campaign_history(
    campaign_id: IdPath,
    db: SessionDep,
    _user: ViewerUser,
    limit: Annotated[int, Query(ge=1, le=MAX_HISTORY)] = MAX_HISTORY,
) -> CampaignHistory:
    """The campaign's judged runs, newest first (at most ``limit``), each with its verdict and
    its assessments' measured values, bounds and results; and every assessment id with its
    latest title, unit and bound: what a trend plot of each assessment needs."""
    if campaign_store.get_live(db, campaign_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no campaign {campaign_id}")
    runs = run_results.judged_runs(db, campaign_id, limit)
    out_runs = []
    latest: dict[str, HistoryAssessmentInfo] = {}
    for r in runs:
        items = [
            HistoryAssessment(
                id=a.assessment_id,
                title=a.title,
                result=a.result,
                measured=a.measured,
                bound_min=a.bound_min,
                bound_max=a.bound_max,
                unit=a.unit,
            )
            for a in r.assessments
        ]
        for a in items:
            latest.setdefault(
                a.id,
                HistoryAssessmentInfo(
                    id=a.id,
                    title=a.title,
                    unit=a.unit,
                    bound_min=a.bound_min,
                    bound_max=a.bound_max,
                ),
            )
        out_runs.append(
            HistoryRun(
                run_id=r.id,
                campaign_version=r.campaign_version,
                created_at=r.created_at,
                mode=r.mode,
                status=r.status,
                verdict=r.verdict,
                assessments=items,
            )
        )
    return CampaignHistory(
        campaign_id=campaign_id, runs=out_runs, assessments=list(latest.values())
    )
