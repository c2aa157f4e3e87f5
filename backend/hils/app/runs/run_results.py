"""The ``run_assessments`` table and a test run's verdict: written when the run is judged
(``run_manager`` -> ``run_judging``), read by the report and history routes
(``routes/run_reports.py``).

``write_verdict`` stores the verdict and one row per assessment of the result document (in its
order, replacing earlier rows), audited as ``run.judge``; ``judged_runs`` gives a campaign's
judged runs, newest first, with their assessments.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload, sessionmaker

from hils.app.core import audit
from hils.app.core.tables import TEXT_LENGTH, Run, RunAssessment

UNIT_LENGTH = 32
KIND_LENGTH = 32
WORD_LENGTH = 16


def _number(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    return float(x) if math.isfinite(x) else None


def assessment_rows(result: dict[str, Any]) -> list[RunAssessment]:
    """The result document's assessments as rows (texts cut to their columns)."""
    rows = []
    for i, a in enumerate(result.get("assessments") or []):
        bound = a.get("bound") or {}
        step = a.get("step")
        rows.append(
            RunAssessment(
                position=i,
                assessment_id=str(a.get("id", f"#{i}"))[:TEXT_LENGTH],
                title=str(a.get("title") or ""),
                step=str(step)[:TEXT_LENGTH] if step is not None else None,
                kind=str(a.get("kind") or "")[:KIND_LENGTH],
                severity=str(a.get("severity") or "error")[:WORD_LENGTH],
                result=str(a.get("result") or "error")[:WORD_LENGTH],
                measured=_number(a.get("measured")),
                bound_min=_number(bound.get("min")),
                bound_max=_number(bound.get("max")),
                margin=_number(a.get("margin")),
                unit=str(a.get("unit") or "")[:UNIT_LENGTH],
                message=str(a.get("message") or ""),
            )
        )
    return rows


def write_verdict(
    factory: sessionmaker[Session],
    run_id: str,
    verdict: str,
    message: str,
    result: dict[str, Any] | None,
) -> None:
    """The verdict (and why judging failed) and the assessments of ``result`` into the run."""
    with factory() as db:
        row = db.get(Run, run_id)
        if row is None:
            return
        row.verdict, row.verdict_message = verdict, message or None
        row.assessments = assessment_rows(result) if result is not None else []
        detail: dict[str, Any] = {"verdict": verdict}
        if message:
            detail["message"] = message
        audit.record(db, None, "run.judge", f"run:{run_id}", detail)
        db.commit()


def run_dir_of(factory: sessionmaker[Session], run_id: str) -> Path | None:
    """The run directory of the run ``run_id`` (a reference by run id); None: no such run."""
    with factory() as db:
        row = db.get(Run, run_id)
        return Path(row.run_dir) if row is not None else None


def assessments_summary(rows: list[RunAssessment]) -> dict[str, int]:
    """Counts of a judged run's assessments, as the result document's ``summary``."""
    return {
        "total": len(rows),
        "passed": sum(a.result == "pass" for a in rows),
        "failed": sum(a.result == "fail" and a.severity != "warning" for a in rows),
        "errors": sum(a.result == "error" for a in rows),
        "warnings": sum(a.result == "fail" and a.severity == "warning" for a in rows),
    }


def judged_runs(db: Session, campaign_id: int, limit: int) -> list[Run]:
    """The campaign's judged runs, newest first, their assessments loaded."""
    q = (
        select(Run)
        .where(Run.campaign_id == campaign_id, Run.verdict.is_not(None))
        .options(selectinload(Run.assessments))
        .order_by(Run.created_at.desc(), Run.id.desc())
        .limit(limit)
    )
    return list(db.scalars(q))
