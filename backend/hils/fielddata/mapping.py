"""The mapping of a log onto a duty cycle: which channel is which cycle column, in which unit.

A TOML document (a JSON object of the same structure over REST)::

    [source]      time_channel (CSV/Parquet: required; MF4: optional), time_unit (s ms us min),
                  start_s, end_s (optional window on the log's time axis [s]; cycle t = 0 at
                  start_s)
    [resample]    sample_period_s (0.01), gaps ("refuse" | "bridge"), max_gap_s (default 5 x the
                  channel's median interval), max_bridge_s (0.5)
    [machine]     name (excavator-20t): whose ranges apply
    [inputs.<column>]   every cycle column but time: channel | constant, unit, scale (1),
                  offset (0), minus_channel, at ("motor" | "upper_structure", motor speed only)
    [outputs.<signal>]  a trace signal of the model: channel, unit, scale, offset

``value = raw * scale + offset`` in ``unit``, then converted to SI (``hils.physics.units``).
``parse_mapping`` checks the structure and ``check_against_log`` the channels and units; each
problem is an ``Issue(path, message)`` at its path (``("inputs", "boom_pilot_Pa", "unit")``),
all of them collected and raised together as ``MappingError``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hils.physics.model.cycle import VALUE_COLUMNS
from hils.physics.units import UnitError, check_unit, token_of_name

from .log_reader import LogData

DEFAULT_SAMPLE_PERIOD_S = 0.01
DEFAULT_MAX_BRIDGE_S = 0.5
DEFAULT_MACHINE = "excavator-20t"
MIN_SAMPLE_PERIOD_S = 1e-4
MAX_SAMPLE_PERIOD_S = 1.0
GAP_POLICIES = ("refuse", "bridge")
AT_CHOICES = ("motor", "upper_structure")
MOTOR_COLUMN = "motor_speed_target_rad_per_s"
SECTIONS = ("source", "resample", "machine", "inputs", "outputs")
_SOURCE_KEYS = ("time_channel", "time_unit", "start_s", "end_s")
_RESAMPLE_KEYS = ("sample_period_s", "gaps", "max_gap_s", "max_bridge_s")
_INPUT_KEYS = ("channel", "constant", "unit", "scale", "offset", "minus_channel", "at")
_OUTPUT_KEYS = ("channel", "unit", "scale", "offset")

Path_ = tuple[str, ...]


@dataclass(frozen=True)
class Issue:
    path: Path_
    message: str

    @property
    def dotted(self) -> str:
        return ".".join(self.path)

    def __str__(self) -> str:
        return f"{self.dotted}: {self.message}"


class MappingError(ValueError):
    """One or more problems of a mapping (or of the log's data under it), each at its path."""

    def __init__(self, issues: list[Issue]) -> None:
        super().__init__("; ".join(str(i) for i in issues))
        self.issues = issues


@dataclass
class InputSpec:
    """One cycle column: ``channel`` (minus ``minus_channel``) or a ``constant``."""

    column: str
    channel: str | None
    constant: float | None
    unit: str | None
    scale: float = 1.0
    offset: float = 0.0
    minus_channel: str | None = None
    at: str = "motor"


@dataclass
class OutputSpec:
    """One measured output kept in the reference, named as the model's trace signal."""

    signal: str
    channel: str
    unit: str | None
    scale: float = 1.0
    offset: float = 0.0


@dataclass
class ImportMapping:
    time_channel: str | None
    time_unit: str | None
    start_s: float | None
    end_s: float | None
    sample_period_s: float
    gaps: str
    max_gap_s: float | None
    max_bridge_s: float
    machine: str
    inputs: dict[str, InputSpec] = field(default_factory=dict)
    outputs: dict[str, OutputSpec] = field(default_factory=dict)
    document: dict[str, Any] = field(default_factory=dict)


class _Reader:
    """Typed reads from the document that record an issue instead of raising."""

    def __init__(self) -> None:
        self.issues: list[Issue] = []

    def add(self, path: Path_, message: str) -> None:
        self.issues.append(Issue(path, message))

    def table(self, doc: Mapping[str, Any], key: str, known: tuple[str, ...], at: Path_) -> dict:
        value = doc.get(key, {})
        if not isinstance(value, Mapping):
            self.add((*at, key), f"must be a table (got {type(value).__name__})")
            return {}
        for k in value:
            if k not in known:
                self.add((*at, key, str(k)), f"unknown key (known: {', '.join(known)})")
        return dict(value)

    def text(self, doc: Mapping[str, Any], key: str, at: Path_) -> str | None:
        v = doc.get(key)
        if v is None:
            return None
        if not isinstance(v, str) or not v.strip():
            self.add((*at, key), "must be a non-empty string")
            return None
        return v

    def number(
        self,
        doc: Mapping[str, Any],
        key: str,
        at: Path_,
        low: float | None = None,
        high: float | None = None,
    ) -> float | None:
        v = doc.get(key)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            self.add((*at, key), f"must be a finite number (got {v!r})")
            return None
        if (low is not None and v < low) or (high is not None and v > high):
            self.add((*at, key), f"must be between {low:g} and {high:g} (got {v:g})")
            return None
        return float(v)


def parse_mapping(doc: Mapping[str, Any]) -> ImportMapping:
    """The mapping of ``doc`` checked for structure; ``MappingError`` with every issue."""
    r = _Reader()
    if not isinstance(doc, Mapping):
        raise MappingError([Issue((), "the mapping must be a table (JSON object)")])
    for k in doc:
        if k not in SECTIONS:
            r.add((str(k),), f"unknown section (known: {', '.join(SECTIONS)})")
    src = r.table(doc, "source", _SOURCE_KEYS, ())
    res = r.table(doc, "resample", _RESAMPLE_KEYS, ())
    mach = r.table(doc, "machine", ("name",), ())
    m = ImportMapping(
        time_channel=r.text(src, "time_channel", ("source",)),
        time_unit=r.text(src, "time_unit", ("source",)),
        start_s=r.number(src, "start_s", ("source",)),
        end_s=r.number(src, "end_s", ("source",)),
        sample_period_s=r.number(
            res, "sample_period_s", ("resample",), MIN_SAMPLE_PERIOD_S, MAX_SAMPLE_PERIOD_S
        )
        or DEFAULT_SAMPLE_PERIOD_S,
        gaps=str(res.get("gaps", "refuse")),
        max_gap_s=r.number(res, "max_gap_s", ("resample",), 1e-6, 3600.0),
        max_bridge_s=r.number(res, "max_bridge_s", ("resample",), 0.0, 3600.0)
        or DEFAULT_MAX_BRIDGE_S,
        machine=r.text(mach, "name", ("machine",)) or DEFAULT_MACHINE,
        document=dict(doc),
    )
    if m.gaps not in GAP_POLICIES:
        r.add(("resample", "gaps"), f"must be one of {', '.join(GAP_POLICIES)} (got {m.gaps!r})")
    if m.time_unit is not None:
        _check_unit(r, m.time_unit, "s", ("source", "time_unit"), "the time")
    if m.start_s is not None and m.end_s is not None and m.end_s <= m.start_s:
        r.add(("source", "end_s"), f"must be after start_s ({m.start_s:g} s)")
    inputs = r.table(doc, "inputs", VALUE_COLUMNS, ())
    for column in VALUE_COLUMNS:
        spec = inputs.get(column)
        if spec is None:
            r.add(("inputs", column), "missing: give its channel (or a constant)")
        elif not isinstance(spec, Mapping):
            r.add(("inputs", column), "must be a table")
        else:
            m.inputs[column] = _input(r, column, spec)
    outputs = doc.get("outputs", {})
    if not isinstance(outputs, Mapping):
        r.add(("outputs",), "must be a table")
        outputs = {}
    for signal, spec in outputs.items():
        if not isinstance(spec, Mapping):
            r.add(("outputs", str(signal)), "must be a table")
            continue
        out = _output(r, str(signal), spec)
        if out is not None:
            m.outputs[str(signal)] = out
    if r.issues:
        raise MappingError(r.issues)
    return m


def _check_unit(r: _Reader, unit: str, token: str, path: Path_, what: str) -> None:
    try:
        check_unit(unit, token, what)
    except UnitError as exc:
        r.add(path, str(exc))


def _input(r: _Reader, column: str, spec: Mapping[str, Any]) -> InputSpec:
    at: Path_ = ("inputs", column)
    for k in spec:
        if k not in _INPUT_KEYS:
            r.add((*at, str(k)), f"unknown key (known: {', '.join(_INPUT_KEYS)})")
    channel = r.text(spec, "channel", at)
    constant = r.number(spec, "constant", at)
    if (channel is None) == (constant is None) and not any(
        i.path[:3] == (*at, "channel") for i in r.issues
    ):
        r.add((*at, "channel"), "give either channel or constant (exactly one)")
    unit = r.text(spec, "unit", at)
    if unit is not None:
        _check_unit(r, unit, token_of_name(column) or "1", (*at, "unit"), column)
    placement = spec.get("at", "motor")
    if "at" in spec and column != MOTOR_COLUMN:
        r.add((*at, "at"), f"only for {MOTOR_COLUMN}")
    elif placement not in AT_CHOICES:
        r.add((*at, "at"), f"must be one of {', '.join(AT_CHOICES)} (got {placement!r})")
    return InputSpec(
        column=column,
        channel=channel,
        constant=constant,
        unit=unit,
        scale=_or(r.number(spec, "scale", at), 1.0),
        offset=_or(r.number(spec, "offset", at), 0.0),
        minus_channel=r.text(spec, "minus_channel", at),
        at=str(placement),
    )


def _output(r: _Reader, signal: str, spec: Mapping[str, Any]) -> OutputSpec | None:
    at: Path_ = ("outputs", signal)
    for k in spec:
        if k not in _OUTPUT_KEYS:
            r.add((*at, str(k)), f"unknown key (known: {', '.join(_OUTPUT_KEYS)})")
    channel = r.text(spec, "channel", at)
    if channel is None and "channel" not in spec:
        r.add((*at, "channel"), "missing: the log's channel of this output")
    token = token_of_name(signal)
    unit = r.text(spec, "unit", at)
    if token is None:
        r.add(at, f"{signal!r} carries no unit token in its name: not a signal of the model")
    elif unit is not None:
        _check_unit(r, unit, token, (*at, "unit"), signal)
    if channel is None:
        return None
    scale = _or(r.number(spec, "scale", at), 1.0)
    return OutputSpec(signal, channel, unit, scale, _or(r.number(spec, "offset", at), 0.0))


def _or(value: float | None, default: float) -> float:
    return default if value is None else value


def check_against_log(
    m: ImportMapping, log: LogData, signals: Mapping[str, str] | None = None
) -> list[Issue]:
    """Issues of ``m`` against the log's channels and units, and (``signals``: the model's
    trace signals with their unit tokens) the outputs' names."""
    r = _Reader()
    known = ", ".join(log.channels) or "none"
    if log.format != "mf4" and m.time_channel is None:
        r.add(
            ("source", "time_channel"),
            f"required for a {log.format} log (columns: {log.time_channel}, {known})",
        )
    elif log.format != "mf4" and not log.channels and m.time_channel is not None:
        r.add(
            ("source", "time_channel"),
            f"no column {m.time_channel!r} in the log (columns: {', '.join(log.columns)})",
        )
        return r.issues  # without its time column no channel of the table can be checked
    for column, spec in m.inputs.items():
        at: Path_ = ("inputs", column)
        token = token_of_name(column) or "1"
        for key in ("channel", "minus_channel"):
            name = getattr(spec, key)
            if name is None:
                continue
            ch = log.channels.get(name)
            if ch is None:
                r.add((*at, key), f"no channel {name!r} in the log (channels: {known})")
                continue
            if spec.unit is None:
                if not ch.unit:
                    r.add((*at, "unit"), f"channel {name!r} has no unit in the log: give unit")
                else:
                    _check_unit(
                        r,
                        ch.unit,
                        token,
                        (*at, "unit"),
                        f"{column} (channel {name!r}, unit from the log)",
                    )
    for signal, out in m.outputs.items():
        at = ("outputs", signal)
        if signals is not None and signal not in signals:
            r.add(
                at,
                f"{signal!r} is not a trace signal of the model "
                f"(e.g. {', '.join(list(signals)[1:6])})",
            )
            continue
        out_token = token_of_name(signal)
        ch = log.channels.get(out.channel)
        if ch is None:
            r.add((*at, "channel"), f"no channel {out.channel!r} in the log (channels: {known})")
        elif out.unit is None and out_token is not None:
            if not ch.unit:
                r.add((*at, "unit"), f"channel {out.channel!r} has no unit in the log: give unit")
            else:
                _check_unit(
                    r,
                    ch.unit,
                    out_token,
                    (*at, "unit"),
                    f"{signal} (channel {out.channel!r}, unit from the log)",
                )
    return r.issues


def mapping_toml(doc: Mapping[str, Any]) -> str:
    """The mapping document as TOML text (the sidecar's ``provenance.mapping``)."""
    import tomli_w

    return tomli_w.dumps(_plain(doc))


def _plain(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items() if v is not None}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    return x
