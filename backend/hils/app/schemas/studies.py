"""Studies: the REST bodies and answers of ``routes.studies``.

The body of POST and PUT is ``{"document": {...}}``: the study document of
``hils.studies.study_spec`` as JSON (sections ``study``, ``space``, ``parameters``,
``outputs``, ``execution``); ``parse_study`` and ``check_study`` check it and every error is
answered at ``["body", "document", ...its field]``.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from .campaigns import CampaignName
from .text import MAX_TEXT, SafeText, check_document

StudyState = Literal[
    "idle", "running", "cancelling", "completed", "cancelled", "failed", "interrupted"
]
ColumnKind = Literal["index", "status", "text", "parameter", "figure", "assessment", "result"]


def _bounded(doc: dict[str, Any]) -> dict[str, Any]:
    check_document({"document": doc})  # FieldError at ["body", "document", ...]
    return doc


class StudyDocument(BaseModel):
    """Body of POST /api/studies."""

    model_config = ConfigDict(extra="forbid")

    document: dict[str, Any] = Field(
        description="the study document (study, space, parameters, outputs, execution)"
    )

    @field_validator("document")
    @classmethod
    def _doc(cls, v: dict[str, Any]) -> dict[str, Any]:
        return _bounded(v)


class StudyReplace(StudyDocument):
    """Body of PUT /api/studies/{id}."""

    expected_version: int | None = Field(
        None, ge=1, description="409 unless the study is at this version (another edit won)"
    )


class StudyRunRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    fresh: bool = Field(False, description="forget the stored points and compute them all")


class StudyProgress(BaseModel):
    total: int
    done: int
    failed: int
    resumed: int = Field(description="points stored before this run started")
    elapsed_s: float
    rate_per_min: float
    eta_s: float | None
    workers: int


class StudyPublic(BaseModel):
    id: int
    name: str
    description: str
    campaign_name: str
    document: dict[str, Any]
    version: int
    points: int = Field(description="points of the design")
    created_by: str | None
    created_at: datetime
    updated_at: datetime
    state: StudyState
    progress: StudyProgress | None
    error: str
    started_at: datetime | None
    ended_at: datetime | None


class StudyVersionPublic(BaseModel):
    version: int
    document: dict[str, Any]
    changed_by: str | None
    changed_at: datetime


class StudyParameterPublic(BaseModel):
    """A key a study of the campaign may vary, with its declaration."""

    key: str
    unit: str
    description: str
    minimum: float | None
    maximum: float | None
    default: float | None
    positive: bool
    value: float | None = Field(
        description="the campaign's value: its override, else the machine file's (null: none)"
    )


class ResultColumn(BaseModel):
    name: str = Field(
        description='"index", "status", "error", "wall_s", "verdict", "p:<key>", '
        '"f:<figure>", "a:<assessment id>" (measured), "r:<assessment id>" (result)'
    )
    kind: ColumnKind
    unit: str | None


class StudyResults(BaseModel):
    columns: list[ResultColumn]
    rows: list[dict[str, Any]]
    total: int = Field(description="points stored (before limit/offset)")


class StudyPointPublic(BaseModel):
    index: int
    status: str
    error: str
    values: dict[str, Any]
    figures: dict[str, Any]
    assessments: dict[str, Any]
    verdict: str | None
    trace: dict[str, list[float | None]] | None


class PointCampaignRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: CampaignName = Field(description="the new campaign's name")
    description: SafeText | None = Field(None, max_length=MAX_TEXT)


class StudySensitivity(BaseModel):
    method: str
    note: str
    outputs: dict[str, list[dict[str, Any]]]
