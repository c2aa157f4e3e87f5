"""Campaigns: the document (``hils.realtime.campaign``) as the API body, and the stored row.

The body of POST/PUT is the campaign document itself (sections ``campaign``,
``machine_overrides``, ``solver``, ``bench``, ``realtime``, ``limits``; a test also
``sequence``, ``steps``, ``assessments``). Types are checked here
(strictly: no string-to-number coercion); ranges, names and the model files are checked by
``parse_campaign`` + ``check_campaign``, whose defaults apply to fields left out.

Before any of that, ``schemas.text.check_document`` bounds the raw document (no NUL in any
string or key, texts, keys, tables, lists, nesting and value count bounded; ``limits`` at most
``MAX_LIMIT_KEYS`` keys, ``machine_overrides`` at most ``MAX_OVERRIDE_KEYS``), since in
simulation mode ``limits`` and ``bench`` are stored without being interpreted.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal, cast

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from hils.realtime.campaign import NAME_RE, BenchChoice, Campaign, RealtimeChoice

from .text import MAX_TEXT, SafeText, check_document

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)
_BENCH = BenchChoice()
_RT = RealtimeChoice()
_DEFAULT = Campaign(name="-", machine="-", cycle="-")
RunMode = Literal["hils", "simulation"]
SchemeName = Literal["monolithic", "cosim"]
MAX_NAME = 64
MAX_OVERRIDE_KEYS = 1000  # a machine file declares a few hundred parameters
MAX_LIMIT_KEYS = 64  # safety_config knows 9 top-level keys
NAME_RULE = "letters, digits, '.', '-' and '_' only, 1-64 long"


def _campaign_name(value: str) -> str:
    # fullmatch: re's "$" also matches before a trailing newline ("demo\n" would pass .match)
    if not NAME_RE.fullmatch(value):
        raise ValueError(NAME_RULE)
    return value


CampaignName = Annotated[str, AfterValidator(_campaign_name)]
ModelName = Annotated[SafeText, Field(max_length=MAX_NAME)]


class CampaignSection(BaseModel):
    model_config = _STRICT

    name: CampaignName = Field(description="letters, digits, '.', '-', '_'; 1-64 long; unique")
    description: SafeText = Field("", max_length=MAX_TEXT, description="no NUL characters")
    mode: RunMode = cast(RunMode, _DEFAULT.mode)
    machine: ModelName = Field(description="a machine of GET /api/machines")
    cycle: ModelName = Field(description="a cycle of GET /api/cycles")
    repetitions: int = _DEFAULT.repetitions


class SolverSection(BaseModel):
    model_config = _STRICT

    dt_s: float = Field(_DEFAULT.dt_s, description="plant step [s]; hils: the bench period")
    scheme: SchemeName = cast(SchemeName, _DEFAULT.scheme)


class BenchSection(BaseModel):
    model_config = _STRICT

    name: ModelName = _BENCH.name
    start_virtual: bool = _BENCH.start_virtual
    inertia_compensation: bool = _BENCH.inertia_compensation
    delay_compensation_s: float = _BENCH.delay_compensation_s


class RealtimeSection(BaseModel):
    model_config = _STRICT

    cpu: int | None = Field(
        _RT.cpu, description="worker CPU: the bench file's worker_cpu or -1; unset: the bench's"
    )
    fifo_priority: int | None = Field(
        _RT.fifo_priority,
        description="SCHED_FIFO priority, at most the bench file's worker_fifo_priority, 0: none;"
        " unset: the bench's",
    )
    lock_memory: bool = _RT.lock_memory
    require_host_check: bool = Field(
        _RT.require_host_check,
        description="arm only after a passing host check (hils rt check) of the worker's CPU",
    )
    host_check_max_age_s: float = Field(
        _RT.host_check_max_age_s,
        description="reuse a passing host check at most this old [s]; else a 5 s check runs",
    )


class CampaignDocument(BaseModel):
    """A campaign document; used as the body of POST /api/campaigns and PUT /api/campaigns/{id}."""

    model_config = _STRICT

    campaign: CampaignSection
    machine_overrides: dict[str, float] = Field(
        default_factory=dict,
        description="dotted keys of the machine file (GET /api/machines/{name}), numbers only; "
        f"at most {MAX_OVERRIDE_KEYS} keys",
    )
    solver: SolverSection = Field(default_factory=SolverSection)
    bench: BenchSection = Field(default_factory=BenchSection)
    realtime: RealtimeSection = Field(default_factory=RealtimeSection)
    limits: dict[str, Any] = Field(
        default_factory=dict,
        description=f"safety limits (hils.realtime.safety_config); at most {MAX_LIMIT_KEYS} keys",
    )
    # a test (docs/test-sequences.md); hils.realtime.campaign.parse_campaign_all checks each
    # field and names it (steps[i].key, assessments[i].key, sequence.settable)
    sequence: dict[str, Any] | None = Field(
        default=None, description="{settable: [machine keys a set_parameter step may write]}"
    )
    steps: list[dict[str, Any]] | None = Field(
        default=None,
        description="the test sequence: tables with a kind (cycle, hold, speed_profile, wait, "
        "fault, set_parameter) and its keys; none: the cycle is played",
    )
    assessments: list[dict[str, Any]] | None = Field(
        default=None,
        description="requirements judged after the run: tables with an id, a kind (statistic, "
        "reference, event, energy), a step and a bound",
    )

    @model_validator(mode="before")
    @classmethod
    def _bounded(cls, data: Any) -> Any:
        """Bound the raw document first (``FieldError`` names the field; see schemas.text)."""
        check_document(data, {"machine_overrides": MAX_OVERRIDE_KEYS, "limits": MAX_LIMIT_KEYS})
        return data


class CampaignDuplicate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: CampaignName | None = Field(
        None, description="name of the copy; default '<name>-copy[-N]'"
    )


class CampaignPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    name: str
    description: str
    mode: Literal["hils", "simulation"]
    machine: str
    cycle: str
    document: dict[str, Any]
    version: int = Field(
        description="the current version (1 at creation, +1 per PUT that changes the document;"
        " GET /api/campaigns/{id}/versions)"
    )
    created_by: str | None
    created_at: datetime
    updated_at: datetime


class CampaignVersionSummary(BaseModel):
    """What a version changed against the one before it."""

    changed: list[str] = Field(
        description="top-level sections (campaign, solver, steps, ...) that differ from the "
        "previous version, sorted; empty for version 1"
    )
    steps: int = Field(description="number of steps of the test sequence in this version")
    assessments: int = Field(description="number of assessments in this version")
    assessments_added: list[str] = Field(description="assessment ids not in the previous one")
    assessments_removed: list[str] = Field(description="assessment ids no longer present")


class CampaignVersionPublic(BaseModel):
    version: int
    name: str = Field(description="the campaign's name in this version")
    saved_by: str | None = Field(
        description="who saved it; null: seeded, or saved before campaigns were versioned"
    )
    saved_at: datetime
    summary: CampaignVersionSummary


class CampaignVersionDocument(BaseModel):
    """One version of a campaign with its document (the body its PUT or POST stored)."""

    campaign_id: int
    version: int
    name: str
    saved_by: str | None
    saved_at: datetime
    current: bool = Field(description="true if it is the campaign's current version")
    document: dict[str, Any]
