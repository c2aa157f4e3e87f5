"""Every query of the ``studies``, ``study_versions`` and ``study_points`` tables, as
``campaign_store`` is for campaigns: the REST routes (``routes.studies``), the study manager
(its thread writes the points and the state) and the first-start seed call these.

Soft delete like campaigns (``deleted_at``; "live": not deleted). Writes add to the caller's
session and never commit. A point's row is the plain data of ``hils.studies.point_run``
(figures NaN -> null) with the point's parameter values; ``add_points`` skips an index already
stored (a retried batch, a resumed run), as ``results_store`` keeps the first.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from hils.app.core.tables import Campaign as CampaignRow
from hils.app.core.tables import Study as StudyRow
from hils.app.core.tables import StudyPoint, StudyVersion, utc_now
from hils.studies.results_store import POINT_COLUMNS
from hils.studies.study_spec import Study

ACTIVE_STATES = ("running", "cancelling")


def get_live(db: Session, study_id: int, for_update: bool = False) -> StudyRow | None:
    row = db.get(StudyRow, study_id, with_for_update=for_update or None)
    return row if row is not None and row.deleted_at is None else None


def name_taken(db: Session, name: str, except_id: int | None = None) -> bool:
    q = select(StudyRow.id).where(StudyRow.name == name, StudyRow.deleted_at.is_(None))
    if except_id is not None:
        q = q.where(StudyRow.id != except_id)
    return db.scalar(q) is not None


def list_live(db: Session, limit: int, offset: int) -> list[StudyRow]:
    q = select(StudyRow).where(StudyRow.deleted_at.is_(None)).order_by(StudyRow.name)
    return list(db.scalars(q.limit(limit).offset(offset)))


def any_study(db: Session) -> bool:
    return bool(db.scalar(select(func.count()).select_from(StudyRow)))


def live_campaign(db: Session, name: str) -> CampaignRow | None:
    """The live campaign named ``name`` (a study names its campaign by name)."""
    q = select(CampaignRow).where(CampaignRow.name == name, CampaignRow.deleted_at.is_(None))
    return db.scalar(q)


def stored_document(s: Study) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(json.dumps(s.to_dict()))
    return doc


def _apply(row: StudyRow, s: Study) -> None:
    row.name, row.description, row.campaign_name = s.name, s.description, s.campaign
    row.document = stored_document(s)


def _save_version(db: Session, row: StudyRow, by: str | None) -> None:
    db.add(
        StudyVersion(
            study_id=row.id,
            version=row.version,
            document=row.document,
            changed_by=by,
            changed_at=row.updated_at,
        )
    )


def add(db: Session, s: Study, created_by: str | None, fingerprint: str) -> StudyRow:
    """A new row (state idle) and its version 1, flushed (not committed)."""
    now = utc_now()
    row = StudyRow(
        created_by=created_by,
        version=1,
        created_at=now,
        updated_at=now,
        state="idle",
        error="",
        fingerprint=fingerprint,
    )
    _apply(row, s)
    db.add(row)
    db.flush()
    _save_version(db, row, created_by)
    db.flush()
    return row


def replace(db: Session, row: StudyRow, s: Study, by: str | None) -> bool:
    """``s`` into ``row`` as its next version; False (nothing written) if unchanged."""
    if stored_document(s) == row.document:
        return False
    _apply(row, s)
    row.updated_at = utc_now()
    row.version += 1
    _save_version(db, row, by)
    return True


def versions(db: Session, study_id: int, limit: int, offset: int) -> list[StudyVersion]:
    q = (
        select(StudyVersion)
        .where(StudyVersion.study_id == study_id)
        .order_by(StudyVersion.version.desc())
        .limit(limit)
        .offset(offset)
    )
    return list(db.scalars(q))


def soft_delete(row: StudyRow) -> None:
    row.deleted_at = utc_now()


def clear_results(db: Session, row: StudyRow) -> None:
    """Forget the stored points (the design changed, or a fresh run)."""
    db.execute(delete(StudyPoint).where(StudyPoint.study_id == row.id))
    row.progress = None
    row.error = ""


def mark_interrupted(db: Session) -> list[int]:
    """Studies left running or cancelling by a previous server: ``interrupted`` (their stored
    points remain; a run resumes them). Returns their ids (not committed)."""
    rows = list(db.scalars(select(StudyRow).where(StudyRow.state.in_(ACTIVE_STATES))))
    for r in rows:
        r.state = "interrupted"
        r.ended_at = r.ended_at or utc_now()
        r.error = r.error or "the server stopped during the study (its stored points remain)"
    return [r.id for r in rows]


# ---------------------------------------------------------------------------- points
def _finite(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, Mapping):
        return {str(k): _finite(v) for k, v in x.items()}
    return x


def stored_indices(db: Session, study_id: int, indices: Iterable[int] | None = None) -> set[int]:
    q = select(StudyPoint.index).where(StudyPoint.study_id == study_id)
    if indices is not None:
        q = q.where(StudyPoint.index.in_(list(indices)))
    return set(db.scalars(q))


def add_points(
    db: Session, study_id: int, results: Sequence[Mapping[str, Any]], values: Mapping[int, Any]
) -> int:
    """Point results (``point_run``'s dicts) with their values (by index) as rows; an index
    already stored is skipped. Returns the rows added (not committed)."""
    have = stored_indices(db, study_id, [int(r["index"]) for r in results])
    n = 0
    for r in results:
        i = int(r["index"])
        if i in have:
            continue
        have.add(i)
        wall = r.get("wall_s")
        db.add(
            StudyPoint(
                study_id=study_id,
                index=i,
                status=str(r.get("status", "failed")),
                error=str(r.get("error", "")),
                wall_s=_finite(float(wall)) if isinstance(wall, int | float) else None,
                verdict=r.get("verdict"),
                values=_finite(dict(values.get(i, {}))),
                figures=_finite(dict(r.get("figures") or {})),
                assessments=_finite(dict(r.get("assessments") or {})),
            )
        )
        n += 1
    return n


def results_of_flat_rows(rows: Iterable[Mapping[str, Any]]) -> tuple[list[dict[str, Any]], dict]:
    """``results_store`` rows (flat "p:", "f:", "a:", "r:" columns) back into point results
    and their values by index (to copy the Parquet files into the database)."""
    out: list[dict[str, Any]] = []
    values: dict[int, dict[str, float]] = {}
    for row in rows:
        i = int(row["index"])
        r: dict[str, Any] = {k: row.get(k) for k in POINT_COLUMNS}
        r["figures"], r["assessments"] = {}, {}
        vals: dict[str, float] = {}
        for k, v in row.items():
            kind, _, name = k.partition(":")
            if not name:
                continue
            if kind == "p":
                vals[name] = v
            elif kind == "f":
                r["figures"][name] = v
            elif kind == "a":
                r["assessments"].setdefault(name, {})["measured"] = v
            elif kind == "r":
                r["assessments"].setdefault(name, {})["result"] = v
        out.append(r)
        values[i] = vals
    return out, values


def points(db: Session, study_id: int) -> list[StudyPoint]:
    q = select(StudyPoint).where(StudyPoint.study_id == study_id).order_by(StudyPoint.index)
    return list(db.scalars(q))


def point(db: Session, study_id: int, index: int) -> StudyPoint | None:
    q = select(StudyPoint).where(StudyPoint.study_id == study_id, StudyPoint.index == index)
    return db.scalar(q)


def flat_row(p: StudyPoint, keys: Sequence[str]) -> dict[str, Any]:
    """A point's row as ``results_store`` writes it (columns index, status, error, wall_s,
    verdict, "p:<key>", "f:<figure>", "a:<id>", "r:<id>")."""
    row: dict[str, Any] = {
        "index": p.index,
        "status": p.status,
        "error": p.error,
        "wall_s": p.wall_s,
        "verdict": p.verdict,
    }
    row.update({f"p:{k}": (p.values or {}).get(k) for k in keys})
    row.update({f"f:{k}": v for k, v in (p.figures or {}).items()})
    for aid, a in (p.assessments or {}).items():
        row[f"a:{aid}"] = a.get("measured") if isinstance(a, Mapping) else None
        row[f"r:{aid}"] = a.get("result") if isinstance(a, Mapping) else None
    return row
