"""Machines, cycles and benches as the API shows them (read from models/)."""

from __future__ import annotations

from pydantic import BaseModel, Field


class MachineSummary(BaseModel):
    name: str
    description: str


class MachineParameter(BaseModel):
    """One declared parameter of a machine file (``hils.physics.params.Param``)."""

    key: str = Field(description="dotted file key, e.g. motor.rotor_inertia_kg_m2")
    section: str = Field(description="dotted table, e.g. motor or linkage.boom")
    name: str = Field(description="parameter name without unit, e.g. rotor_inertia")
    unit: str = Field(description="unit token of the key ('1': dimensionless)")
    description: str
    default: float | None = Field(description="value when the file omits it; None: required")
    value: float | None = Field(description="value in the machine file (or the default)")
    min: float | None = Field(None, description="inclusive lower bound")
    max: float | None = Field(None, description="inclusive upper bound")
    positive: bool = Field(False, description="must be > 0")
    in_file: bool = Field(description="written in the file: only these can be overridden")


class MachineDetail(MachineSummary):
    parameters: list[MachineParameter]


class CycleColumn(BaseModel):
    name: str
    unit: str
    description: str
    sign: str = ""


class CyclePhase(BaseModel):
    name: str
    start_s: float
    end_s: float
    description: str = ""


class CycleSummary(BaseModel):
    name: str
    title: str
    duration_s: float
    rows: int
    swing_angle_deg: float | None = Field(
        None,
        description="largest swing angle reached [deg]: the motor speed target integrated over "
        "time, divided by the sidecar's reducer_ratio (None: no reducer_ratio in the sidecar)",
    )
    peak_motor_speed_rad_per_s: float = Field(
        description="largest |motor speed target| of the cycle [rad/s]"
    )
    reference_signals: list[str] = Field(
        default_factory=list,
        description="signals of the cycle's measured reference (an imported log's outputs; "
        "empty: a synthetic cycle, nothing to compare a run with or calibrate against)",
    )


class CycleProvenance(BaseModel):
    """Where an imported cycle came from (its sidecar's ``[provenance]``)."""

    source_file: str
    source_sha256: str
    source_format: str
    imported_at: str
    imported_by: str
    mapping: str = Field(description="the mapping document as TOML text")
    reference_signals: list[str]


class CycleDetail(CycleSummary):
    description: str
    source: str
    sample_period_s: float | None
    columns: list[CycleColumn]
    phases: list[CyclePhase]
    provenance: CycleProvenance | None = Field(
        None, description="where a cycle imported from a measured log came from; None: not imported"
    )


class CyclePreview(BaseModel):
    """Decimated series: ``time_s`` and each column's values, all of the same length.

    Method ``minmax``: every bucket of consecutive samples gives two points, at the bucket's
    first and last time, carrying each column's minimum and maximum in the order they occur
    (so peaks survive). ``raw``: the cycle has at most ``max_points`` samples.
    """

    name: str
    method: str
    source_rows: int
    time_s: list[float]
    columns: dict[str, list[float]]


class BenchRatingsPublic(BaseModel):
    torque_Nm: float
    speed_rad_per_s: float


class LimitFieldPublic(BaseModel):
    """One number of a campaign's ``[limits]`` on this bench (``hils.realtime.limit_fields``)."""

    path: str = Field(description="dotted campaign field, e.g. limits.motor_speed.trip_rad_per_s")
    unit: str
    description: str
    default: float = Field(description="the supervisor's value when the campaign leaves it out")
    min: float | None = Field(description="inclusive lower bound (None: only > 0 if positive)")
    max: float | None = Field(description="inclusive upper bound (None: unbounded)")
    positive: bool
    rule: str = Field(description="the range in words, with the cross-field rules")


class BenchPublic(BaseModel):
    name: str
    description: str
    interface: str
    channel: str
    command_period_s: float
    heartbeat_period_s: float
    feedback_timeout_s: float
    ratings: BenchRatingsPublic
    limit_fields: list[LimitFieldPublic] = Field(
        description="defaults and bounds of every [limits] number on this bench"
    )


class FieldBoundPublic(BaseModel):
    """Range of one numeric campaign field (``hils.realtime.campaign_bounds``)."""

    path: str = Field(description="dotted campaign field, e.g. campaign.repetitions")
    unit: str = Field(description="unit ('1': a count or dimensionless)")
    description: str
    min: float
    max: float
    default: float | None = Field(description="value when left out; None: the bench file's")
    reason: str = Field(description="why the range is what it is")
    mode: str | None = Field(description="the campaign mode it applies to; None: both")
    integer: bool
