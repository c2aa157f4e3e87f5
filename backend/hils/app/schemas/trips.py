"""The trip latch and its acknowledgement (``hils.app.runs.trip_latch``)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator


class LatchPublic(BaseModel):
    """The newest unacknowledged tripped HILS run (what every console shows)."""

    run_id: str
    campaign_name: str
    status: str = Field(description="faulted (a trip or an e-stop) or aborted (a process died)")
    cause: str
    first_trip: dict[str, Any] | None
    trips: list[dict[str, Any]] = Field(description="first trip, then the further ones")
    bench_faults: dict[str, Any] = Field(
        description="bench fault codes seen, with meaning and recovery step"
    )
    ended_at: str | None
    count: int = Field(description="tripped runs waiting for an acknowledgement")
    runs: list[str]


class AcknowledgeCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    note: str = Field("", max_length=1000, description="what was found and done (optional)")

    @field_validator("note")
    @classmethod
    def _no_nul(cls, v: str) -> str:
        if "\x00" in v:
            raise ValueError("must not contain NUL characters")
        return v
