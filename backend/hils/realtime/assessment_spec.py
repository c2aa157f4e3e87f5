"""The ``[[assessments]]`` of a campaign: what is judged on a test run once it ends.

Each table is one assessment (docs/test-sequences.md); ``parse_assessments`` validates them
all and names every invalid field ``assessments[<i>].<key>`` (i 0-based)::

    [[assessments]]
    id = "REQ-LT-01"                 # required, unique: letters, digits, _ . : -, 1-64 long
    title = "peak load torque"
    kind = "statistic"               # statistic | reference | event | energy (required)
    step = "dig"                     # a step name; left out: the whole run
    severity = "error"               # error (default): a failure fails the verdict | warning
    window_s = [0.5, 10.0]           # [t0, t1] s after the step's (run's) start, 0 <= t0 < t1
    signal = "shaft_torque_Nm"       # statistic, reference: a trace signal
    statistic = "max_abs"            # statistic: one of statistics.STATISTICS
    level = 100.0                    # time_above only (required there), the signal's unit
    abs = true                       # time_above only: |signal| > level
    tolerance = 0.02                 # settling_time only: band fraction in (0, 1), default 0.02
    max = 700.0                      # bounds, inclusive, in the measured unit ...
    min = 0.0
    limit = "shaft_torque.trip"      # ... or the campaign's limit level <name>.<warn|trip>
                                     # (statistic, energy; excludes min and max)

    kind = "reference"               # signal against a reference run over the common time
    reference = "simulation"         # "simulation" (default: the same test offline) or a run id
    metric = "rms_pct"               # rms_pct (default) | max_pct, % of the reference's range

    kind = "event"                   # a trip happened / did not
    expect = "trip"                  # trip | no_trip (required)
    cause = "feedback_timeout"       # the trip's condition name or its cause text (optional)
    within_s = 0.1                   # trip only (required there): at most this long [s]
                                     # after the step's (run's) start

    kind = "energy"                  # a summary figure of the step (run)
    figure = "swing_energy_recovered_J"   # one of ENERGY_FIGURES

A bound is required for statistic, reference and energy: ``min`` and/or ``max`` (min <= max),
or ``limit`` (resolved to a level later, against the campaign's limits). Numbers must be finite.
Keys of another kind are rejected ("does not apply to kind X"), as are level/abs outside
time_above, tolerance outside settling_time and within_s with expect = no_trip.
"""

from __future__ import annotations

import math
import re
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import Any

from .campaign_errors import CampaignError

# the statistics of kind "statistic" (hils.assessment.statistics computes them)
STATISTICS = (
    "max",
    "min",
    "max_abs",
    "mean",
    "rms",
    "final",
    "time_above",
    "settling_time",
    "overshoot",
)

KINDS = ("statistic", "reference", "event", "energy")
SEVERITIES = ("error", "warning")
METRICS = ("rms_pct", "max_pct")
EXPECTS = ("trip", "no_trip")
ENERGY_FIGURES = (
    "swing_energy_in_J",
    "swing_energy_recovered_J",
    "swing_energy_recovered_fraction",
    "shaft_torque_peak_Nm",
    "shaft_torque_rms_Nm",
)
ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.:-]{0,63}$")
RUN_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")  # app.schemas.runs.RUN_ID_PATTERN
LIMIT_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*\.(warn|trip)$")
DEFAULT_TOLERANCE = 0.02

COMMON_KEYS = ("id", "title", "kind", "step", "severity", "window_s")
KIND_KEYS: dict[str, tuple[str, ...]] = {
    "statistic": ("signal", "statistic", "level", "abs", "tolerance", "min", "max", "limit"),
    "reference": ("signal", "reference", "metric", "min", "max"),
    "event": ("expect", "cause", "within_s"),
    "energy": ("figure", "min", "max", "limit"),
}
KNOWN_KEYS = COMMON_KEYS + tuple(
    dict.fromkeys(k for keys in KIND_KEYS.values() for k in keys if k not in COMMON_KEYS)
)


@dataclass(frozen=True, kw_only=True)
class Assessment:
    """One ``[[assessments]]`` table, validated (the TOML key when it differs: ``use_abs`` is
    ``abs``, ``minimum``/``maximum`` are ``min``/``max``). Times in s, bounds in the measured
    unit (percent for reference metrics)."""

    id: str
    title: str = ""
    kind: str
    step: str | None = None
    severity: str = "error"
    signal: str | None = None
    statistic: str | None = None
    level: float | None = None
    use_abs: bool = False
    window_s: tuple[float, float] | None = None
    tolerance: float = DEFAULT_TOLERANCE
    reference: str | None = None
    metric: str | None = None
    expect: str | None = None
    cause: str | None = None
    within_s: float | None = None
    figure: str | None = None
    minimum: float | None = None
    maximum: float | None = None
    limit: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The TOML table: the keys set (defaults left out); ``parse_assessments`` of it gives
        this assessment back."""
        d: dict[str, Any] = {"id": self.id}
        if self.title:
            d["title"] = self.title
        d["kind"] = self.kind
        if self.severity != "error":
            d["severity"] = self.severity
        if self.use_abs:
            d["abs"] = True
        if self.window_s is not None:
            d["window_s"] = list(self.window_s)
        if self.tolerance != DEFAULT_TOLERANCE:
            d["tolerance"] = self.tolerance
        for key, value in (
            ("step", self.step),
            ("signal", self.signal),
            ("statistic", self.statistic),
            ("level", self.level),
            ("reference", self.reference),
            ("metric", self.metric),
            ("expect", self.expect),
            ("cause", self.cause),
            ("within_s", self.within_s),
            ("figure", self.figure),
            ("min", self.minimum),
            ("max", self.maximum),
            ("limit", self.limit),
        ):
            if value is not None:
                d[key] = value
        return d


class _Item:
    """Reads one table, recording each invalid field as ``assessments[<i>].<key>``."""

    def __init__(self, table: Mapping[str, Any], at: str) -> None:
        self.t = table
        self.at = at
        self.errors: list[CampaignError] = []

    def add(self, key: str, reason: str) -> None:
        self.errors.append(CampaignError(f"{self.at}.{key}", reason))

    def text(self, key: str, default: str | None = None) -> str | None:
        v = self.t.get(key, default)
        if v is None:
            return None
        if not isinstance(v, str) or not v:
            self.add(key, f"must be non-empty text (got {v!r})")
            return None
        return v

    def choice(self, key: str, allowed: tuple[str, ...], default: str | None = None) -> str | None:
        v = self.text(key, default)
        if v is not None and v not in allowed:
            self.add(key, f"must be one of {', '.join(allowed)} (got {v!r})")
            return None
        return v

    def number(self, key: str) -> float | None:
        v = self.t.get(key)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            self.add(key, f"must be a finite number (got {v!r})")
            return None
        return float(v)

    def flag(self, key: str) -> bool:
        v = self.t.get(key, False)
        if not isinstance(v, bool):
            self.add(key, f"must be true or false (got {v!r})")
            return False
        return v

    def require(self, key: str, value: Any, why: str) -> None:
        if value is None and key not in self.t:
            self.add(key, f"required {why}")


def _keys(it: _Item, kind: str | None) -> None:
    """Unknown keys, and keys of another kind."""
    for k in it.t:
        if k not in KNOWN_KEYS:
            it.add(str(k), "unknown key (known: " + ", ".join(KNOWN_KEYS) + ")")
        elif kind is not None and k not in COMMON_KEYS and k not in KIND_KEYS[kind]:
            own = ", ".join(COMMON_KEYS + KIND_KEYS[kind])
            it.add(k, f"does not apply to kind {kind} (its keys: {own})")


def _window(it: _Item) -> tuple[float, float] | None:
    v = it.t.get("window_s")
    if v is None:
        return None
    ok = (
        isinstance(v, list | tuple)
        and len(v) == 2
        and all(not isinstance(x, bool) and isinstance(x, int | float) for x in v)
        and all(math.isfinite(x) for x in v)
    )
    if not ok:
        it.add("window_s", f"must be two finite numbers [t0, t1] in s (got {v!r})")
        return None
    t0, t1 = float(v[0]), float(v[1])
    if not 0.0 <= t0 < t1:
        it.add("window_s", f"must have 0 <= t0 < t1 (got [{t0:g}, {t1:g}])")
        return None
    return t0, t1


def _bounds(it: _Item, kind: str) -> tuple[float | None, float | None, str | None]:
    lo, hi = it.number("min"), it.number("max")
    limit = it.text("limit") if "limit" in KIND_KEYS[kind] else None
    if limit is not None:
        if not LIMIT_RE.fullmatch(limit):
            it.add("limit", f"must be <limit name>.warn or <limit name>.trip (got {limit!r})")
        if "min" in it.t or "max" in it.t:
            it.add("limit", "excludes min and max (the bound is the limit's level)")
    elif not any(k in it.t for k in ("min", "max", "limit")):
        alt = "min and/or max, or limit" if "limit" in KIND_KEYS[kind] else "min and/or max"
        it.add("max", f"a bound is required for kind {kind}: {alt}")
    if lo is not None and hi is not None and lo > hi:
        it.add("min", f"must be <= max (got min {lo:g} > max {hi:g})")
    return lo, hi, limit


def _statistic_fields(it: _Item) -> dict[str, Any]:
    name = it.choice("statistic", STATISTICS)
    it.require("statistic", name, f"for kind statistic (one of {', '.join(STATISTICS)})")
    level = it.number("level")
    use_abs = it.flag("abs")
    if name == "time_above":
        it.require("level", level, "for statistic time_above (the signal's unit)")
    elif name is not None:
        for key in ("level", "abs"):
            if key in it.t:
                it.add(key, f"applies to statistic time_above only (not {name})")
    tolerance = it.number("tolerance")
    if "tolerance" in it.t and name is not None and name != "settling_time":
        it.add("tolerance", f"applies to statistic settling_time only (not {name})")
    if tolerance is not None and not 0.0 < tolerance < 1.0:
        it.add("tolerance", f"must be in (0, 1), a fraction of the final value (got {tolerance:g})")
        tolerance = None
    return {
        "statistic": name,
        "level": level,
        "use_abs": use_abs,
        "tolerance": DEFAULT_TOLERANCE if tolerance is None else tolerance,
    }


def _reference_fields(it: _Item) -> dict[str, Any]:
    ref = it.text("reference", "simulation")
    if ref is not None and ref != "simulation" and not RUN_ID_RE.fullmatch(ref):
        it.add("reference", f'must be "simulation" or a stored run id (got {ref!r})')
    return {"reference": ref, "metric": it.choice("metric", METRICS, "rms_pct")}


def _event_fields(it: _Item) -> dict[str, Any]:
    expect = it.choice("expect", EXPECTS)
    it.require("expect", expect, f"for kind event (one of {', '.join(EXPECTS)})")
    within = it.number("within_s")
    if within is not None and within <= 0.0:
        it.add("within_s", f"must be > 0 s (got {within:g})")
    if expect == "trip":
        it.require("within_s", within, "for expect = trip (s after the step's start)")
    elif expect == "no_trip" and "within_s" in it.t:
        it.add("within_s", "applies to expect = trip only (use window_s to restrict no_trip)")
    return {"expect": expect, "cause": it.text("cause"), "within_s": within}


def _kind_fields(it: _Item, kind: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if kind in ("statistic", "reference"):
        out["signal"] = it.text("signal")
        it.require("signal", out["signal"], f"for kind {kind} (a trace signal name)")
    if kind == "statistic":
        out.update(_statistic_fields(it))
    elif kind == "reference":
        out.update(_reference_fields(it))
    elif kind == "event":
        out.update(_event_fields(it))
    else:
        out["figure"] = it.choice("figure", ENERGY_FIGURES)
        it.require("figure", out["figure"], f"for kind energy (one of {', '.join(ENERGY_FIGURES)})")
    if kind != "event":
        out["minimum"], out["maximum"], out["limit"] = _bounds(it, kind)
    return out


def _parse_one(
    it: _Item, step_names: Collection[str], seen: dict[str, int], i: int
) -> Assessment | None:
    kind = it.choice("kind", KINDS)
    it.require("kind", kind, f"(one of {', '.join(KINDS)})")
    _keys(it, kind)
    ident = it.text("id")
    it.require("id", ident, "(letters, digits, _ . : -, 1-64 long)")
    if ident is not None:
        if not ID_RE.fullmatch(ident):
            it.add("id", f"letters, digits, '_', '.', ':' and '-' only, 1-64 long (got {ident!r})")
        elif ident in seen:
            it.add("id", f"duplicate id {ident!r} (also assessments[{seen[ident]}])")
        else:
            seen[ident] = i
    title = it.t.get("title", "")
    if not isinstance(title, str):
        it.add("title", f"must be text (got {title!r})")
    step = it.text("step")
    if step is not None and step not in step_names:
        names = ", ".join(repr(s) for s in step_names) if step_names else "none: no [[steps]]"
        it.add("step", f"unknown step {step!r} (steps: {names})")
    severity = it.choice("severity", SEVERITIES, "error")
    window_s = _window(it)
    fields = _kind_fields(it, kind) if kind is not None else {}
    if it.errors or ident is None or kind is None or severity is None:
        return None
    return Assessment(
        id=ident, title=title, kind=kind, severity=severity, step=step, window_s=window_s, **fields
    )


def parse_assessments(
    items: Any, step_names: Collection[str]
) -> tuple[list[Assessment], list[CampaignError]]:
    """The valid assessments of ``items`` (the ``assessments`` array) and every error, table
    by table in document order, each naming its field ``assessments[<i>].<key>``. A table
    with an error is left out of the list; ``step_names`` are the campaign's step names."""
    if items is None:
        return [], []
    if not isinstance(items, list | tuple):
        return [], [CampaignError("assessments", "must be an array of tables ([[assessments]])")]
    out: list[Assessment] = []
    errors: list[CampaignError] = []
    seen: dict[str, int] = {}
    for i, table in enumerate(items):
        at = f"assessments[{i}]"
        if not isinstance(table, Mapping):
            errors.append(CampaignError(at, f"must be a table (got {type(table).__name__})"))
            continue
        it = _Item(table, at)
        a = _parse_one(it, step_names, seen, i)
        errors.extend(it.errors)
        if a is not None:
            out.append(a)
    return out, errors
