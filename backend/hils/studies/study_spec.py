"""Study documents: a campaign, a parameter space and the outputs to record (docs/studies.md).

A study is TOML (``models/studies/*.toml``) or the same document as JSON in the console's
database; ``parse_study`` reads either and every error names the field (``CampaignError`` /
``CampaignErrors``, the console's 422)::

    [study]
    name = "reducer-payload"            # identifier: letters, digits, - _ .
    description = "..."
    campaign = "demo-simulation"        # the campaign each point varies (run in simulation mode)

    [space]
    design = "lhs"                      # grid | list | random | lhs | sobol | montecarlo
                                        # | saltelli (Sobol indices) | morris (Morris indices)
    samples = 64                        # random, lhs, sobol, montecarlo: points; saltelli:
                                        # base samples N (N (D + 2) points); morris: trajectories
                                        # (r (D + 1) points)
    seed = 1                            # the sampling's seed (the same study: the same points)

    [[parameters]]
    key = "reducer.torsional_stiffness_N_m_per_rad"   # a machine key (as machine_overrides),
                                        # "solver.dt_s" or "cycle.time_scale"
    min = 2.5e7                         # a range (every design but list / montecarlo) ...
    max = 1.0e8
    levels = 3                          # grid over a range: this many values
    scale = "log"                       # linear (default) or log spacing / sampling
    # values = [2.5e7, 5e7, 1e8]        # ... or explicit values (grid, list)
    # distribution = "normal"           # montecarlo: uniform (min, max), normal (mean, std,
    # mean = 5e7                        # optional min/max truncation), lognormal (median,
    # std = 5e6                         # sigma), triangular (min, mode, max)

    [outputs]
    figures = ["shaft_torque_peak_Nm", "swing_energy_recovered_J"]   # run summary figures
    assessments = true                  # a test campaign: each assessment's measured value
    trace_signals = ["shaft_torque_Nm"] # a decimated trace per point (none: no trace)
    trace_every_s = 0.05

    [execution]
    points_per_task = 0                 # points batched into one Dask task (0: automatic)

Which keys exist, their units and ranges come from the machine's declarations: a study is
checked against its campaign (``check_study``) before any point runs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hils.realtime.campaign_errors import CampaignError, _Problems

DESIGNS = ("grid", "list", "random", "lhs", "sobol", "montecarlo", "saltelli", "morris")
RANGE_DESIGNS = ("grid", "random", "lhs", "sobol", "saltelli", "morris")
SAMPLED_DESIGNS = ("random", "lhs", "sobol", "montecarlo", "saltelli", "morris")
DISTRIBUTIONS = {
    "uniform": ("min", "max"),
    "normal": ("mean", "std"),
    "lognormal": ("median", "sigma"),
    "triangular": ("min", "mode", "max"),
}
SCALES = ("linear", "log")
SECTIONS = ("study", "space", "parameters", "outputs", "execution")
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
SIGNAL_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,79}$")
MAX_PARAMETERS = 20  # a sensitivity study of more is a screening job: split it
MAX_POINTS = 100_000  # ~1.4 h of the 16 s cycle at 10 ms on a 20-worker cluster
MAX_VALUES = 1000  # values listed for one parameter
MAX_LEVELS = 100
MAX_SAMPLES = 100_000
MAX_TRACE_SIGNALS = 16
MIN_TRACE_EVERY_S, MAX_TRACE_EVERY_S = 0.001, 1.0
MAX_POINTS_PER_TASK = 1000
DEFAULT_FIGURES = (
    "shaft_torque_peak_Nm",
    "shaft_torque_rms_Nm",
    "swing_energy_in_J",
    "swing_energy_recovered_J",
    "electrical_energy_drawn_J",
    "electrical_energy_regenerated_J",
)


@dataclass(frozen=True)
class StudyParameter:
    """One varied quantity.

    Attributes:
        key: the dotted key (a machine key with its unit token, ``solver.dt_s`` or
            ``cycle.time_scale``).
        values: explicit values [the key's unit] (grid, list).
        minimum, maximum: the range [unit] (ranged designs; uniform and triangular bounds,
            normal truncation).
        levels: grid over a range: this many values.
        scale: ``linear`` or ``log`` spacing and sampling of the range.
        distribution: montecarlo: uniform, normal, lognormal or triangular.
        shape: the distribution's other numbers (``mean``, ``std``, ``median``, ``sigma``,
            ``mode``) [unit; ``sigma`` of the log: 1].
    """

    key: str
    values: tuple[float, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    levels: int | None = None
    scale: str = "linear"
    distribution: str | None = None
    shape: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class StudyOutputs:
    """What each point records: summary figures, assessments (a test campaign), a trace."""

    figures: tuple[str, ...] = DEFAULT_FIGURES
    assessments: bool = True
    trace_signals: tuple[str, ...] = ()
    trace_every_s: float = 0.05


@dataclass(frozen=True)
class Study:
    """A parsed study document (``parse_study``); ``to_dict`` gives the document back."""

    name: str
    campaign: str
    design: str
    parameters: tuple[StudyParameter, ...]
    description: str = ""
    samples: int | None = None
    seed: int = 0
    outputs: StudyOutputs = field(default_factory=StudyOutputs)
    points_per_task: int = 0

    def to_dict(self) -> dict[str, Any]:
        space: dict[str, Any] = {"design": self.design, "seed": self.seed}
        if self.samples is not None:
            space["samples"] = self.samples
        return {
            "study": {
                "name": self.name,
                "description": self.description,
                "campaign": self.campaign,
            },
            "space": space,
            "parameters": [_parameter_dict(p) for p in self.parameters],
            "outputs": {
                "figures": list(self.outputs.figures),
                "assessments": self.outputs.assessments,
                "trace_signals": list(self.outputs.trace_signals),
                "trace_every_s": self.outputs.trace_every_s,
            },
            "execution": {"points_per_task": self.points_per_task},
        }


def _parameter_dict(p: StudyParameter) -> dict[str, Any]:
    d: dict[str, Any] = {"key": p.key}
    if p.values:
        d["values"] = list(p.values)
    if p.minimum is not None:
        d["min"] = p.minimum
    if p.maximum is not None:
        d["max"] = p.maximum
    if p.levels is not None:
        d["levels"] = p.levels
    if p.scale != "linear":
        d["scale"] = p.scale
    if p.distribution is not None:
        d["distribution"] = p.distribution
    d.update(p.shape)
    return d


# ---------------------------------------------------------------------------- field readers
def _table(doc: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    v = doc.get(name, {})
    if not isinstance(v, Mapping):
        raise CampaignError(name, "must be a table")
    return v


def _number(t: Mapping[str, Any], key: str, at: str) -> float:
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise CampaignError(f"{at}.{key}", f"must be a finite number (got {v!r})")
    return float(v)


def _count(t: Mapping[str, Any], key: str, at: str, low: int, high: int) -> int:
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
        raise CampaignError(
            f"{at}.{key}", f"must be a whole number from {low} to {high} (got {v!r})"
        )
    return int(v)


def _text(t: Mapping[str, Any], key: str, at: str, choices: tuple[str, ...] = ()) -> str:
    v = t[key]
    if not isinstance(v, str):
        raise CampaignError(f"{at}.{key}", f"must be text (got {v!r})")
    if choices and v not in choices:
        raise CampaignError(f"{at}.{key}", f"must be one of {', '.join(choices)} (got {v!r})")
    return v


def _unknown(t: Mapping[str, Any], at: str, known: tuple[str, ...], pr: _Problems) -> None:
    for k in t:
        if k not in known:
            pr.add(f"{at}.{k}" if at else str(k), f"unknown key (known: {', '.join(known)})")


# ---------------------------------------------------------------------------- parse
def parse_study(doc: Mapping[str, Any]) -> Study:
    """Validate a study document (the TOML read, or the console's JSON); every invalid field
    is reported at once (``CampaignErrors``), each naming its dotted path (``parameters[1].min``).
    The names in it (campaign, machine keys, figures) are checked by ``check_study``."""
    pr = _Problems()
    if not isinstance(doc, Mapping):
        raise CampaignError("study", "the document must be a table")
    _unknown(doc, "", SECTIONS, pr)
    head = pr.guard(_table, doc, "study", fallback={})
    _unknown(head, "study", ("name", "description", "campaign"), pr)
    name = pr.guard(_text, head, "name", "study", fallback="") if "name" in head else ""
    if not NAME_RE.match(name):
        pr.add(
            "study.name", "required: 1-64 letters, digits, '-', '_' or '.', first a letter or digit"
        )
    description = str(
        pr.guard(_text, head, "description", "study", fallback="") if "description" in head else ""
    )
    if len(description) > 2000:
        pr.add("study.description", "at most 2000 characters")
    campaign = pr.guard(_text, head, "campaign", "study", fallback="") if "campaign" in head else ""
    if not NAME_RE.match(campaign):
        pr.add("study.campaign", "required: the name of the campaign each point varies")

    space = pr.guard(_table, doc, "space", fallback={})
    _unknown(space, "space", ("design", "samples", "seed"), pr)
    design = (
        pr.guard(_text, space, "design", "space", DESIGNS, fallback="") if "design" in space else ""
    )
    if "design" not in space:
        pr.add("space.design", f"required: one of {', '.join(DESIGNS)}")
    samples = None
    if "samples" in space:
        samples = pr.guard(_count, space, "samples", "space", 1, MAX_SAMPLES)
    elif design in SAMPLED_DESIGNS:
        pr.add("space.samples", f"required for the {design} design")
    if samples is not None and design in ("grid", "list"):
        pr.add(
            "space.samples", f"the {design} design takes its points from the values, not samples"
        )
    if design == "sobol" and samples is not None and samples & (samples - 1):
        pr.add("space.samples", f"a Sobol sequence needs a power of 2 points (got {samples})")
    seed = (
        pr.guard(_count, space, "seed", "space", 0, 2**32 - 1, fallback=0) if "seed" in space else 0
    )

    parameters = _parameters(doc, design, pr)
    outputs = pr.guard(_outputs, doc, fallback=StudyOutputs())
    execution = pr.guard(_table, doc, "execution", fallback={})
    _unknown(execution, "execution", ("points_per_task",), pr)
    per_task = 0
    if "points_per_task" in execution:
        per_task = pr.guard(
            _count, execution, "points_per_task", "execution", 0, MAX_POINTS_PER_TASK, fallback=0
        )
    pr.raise_any()
    study = Study(
        name=name,
        campaign=campaign,
        design=design,
        parameters=parameters,
        description=description,
        samples=samples,
        seed=seed,
        outputs=outputs,
        points_per_task=per_task,
    )
    n = point_count(study)
    if n > MAX_POINTS:
        raise CampaignError("space", f"{n} points: at most {MAX_POINTS} in one study")
    return study


def point_count(study: Study) -> int:
    """How many points the design has (before any is run)."""
    d = len(study.parameters)
    if study.design == "grid":
        return math.prod(len(p.values) or (p.levels or 0) for p in study.parameters)
    if study.design == "list":
        return len(study.parameters[0].values) if study.parameters else 0
    n = study.samples or 0
    if study.design == "saltelli":
        return n * (d + 2)
    if study.design == "morris":
        return n * (d + 1)
    return n


def _parameters(doc: Mapping[str, Any], design: str, pr: _Problems) -> tuple[StudyParameter, ...]:
    raw = doc.get("parameters", [])
    if not isinstance(raw, list) or not raw:
        pr.add("parameters", "required: a list of at least one parameter table ([[parameters]])")
        return ()
    if len(raw) > MAX_PARAMETERS:
        pr.add("parameters", f"at most {MAX_PARAMETERS} parameters (got {len(raw)})")
        return ()
    out: list[StudyParameter] = []
    seen: set[str] = set()
    for i, t in enumerate(raw):
        at = f"parameters[{i}]"
        if not isinstance(t, Mapping):
            pr.add(at, "must be a table with key and a range, values or a distribution")
            continue
        p = pr.guard(_parameter, t, at, design)
        if p is None:
            continue
        if p.key in seen:
            pr.add(f"{at}.key", f"{p.key} is varied twice")
        seen.add(p.key)
        out.append(p)
    if design == "list" and out and len({len(p.values) for p in out}) > 1:
        pr.add("parameters", "the list design pairs the i-th values: every parameter needs as many")
    return tuple(out)


PARAMETER_KEYS = (
    "key",
    "values",
    "min",
    "max",
    "levels",
    "scale",
    "distribution",
    "mean",
    "std",
    "median",
    "sigma",
    "mode",
)


def _parameter(t: Mapping[str, Any], at: str, design: str) -> StudyParameter:
    pr = _Problems()
    _unknown(t, at, PARAMETER_KEYS, pr)
    key = pr.guard(_text, t, "key", at, fallback="") if "key" in t else ""
    if not key:
        pr.add(
            f"{at}.key",
            "required: a machine key (as in machine_overrides), solver.dt_s or cycle.time_scale",
        )
    values: tuple[float, ...] = ()
    if "values" in t:
        v = t["values"]
        if not isinstance(v, list) or not v or len(v) > MAX_VALUES:
            pr.add(f"{at}.values", f"must be a list of 1 to {MAX_VALUES} numbers")
        else:
            nums = [pr.guard(_number, {"values": x}, "values", at) for x in v]
            values = tuple(x for x in nums if x is not None)
    lo = pr.guard(_number, t, "min", at) if "min" in t else None
    hi = pr.guard(_number, t, "max", at) if "max" in t else None
    levels = pr.guard(_count, t, "levels", at, 2, MAX_LEVELS) if "levels" in t else None
    scale = pr.guard(_text, t, "scale", at, SCALES, fallback="linear") if "scale" in t else "linear"
    dist = (
        pr.guard(_text, t, "distribution", at, tuple(DISTRIBUTIONS))
        if "distribution" in t
        else None
    )
    shape = {
        k: pr.guard(_number, t, k, at, fallback=math.nan)
        for k in ("mean", "std", "median", "sigma", "mode")
        if k in t
    }
    if lo is not None and hi is not None and not lo < hi:
        pr.add(f"{at}.max", f"must be above min ({hi:g} <= {lo:g})")
    if scale == "log" and lo is not None and lo <= 0.0:
        pr.add(f"{at}.min", "a log scale needs min > 0")
    ranged = lo is not None and hi is not None
    if design == "montecarlo":
        if dist is None:
            pr.add(
                f"{at}.distribution", f"required for montecarlo: one of {', '.join(DISTRIBUTIONS)}"
            )
        else:
            for k in DISTRIBUTIONS[dist]:
                if k not in t:
                    pr.add(
                        f"{at}.{k}",
                        f"required for a {dist} distribution ({', '.join(DISTRIBUTIONS[dist])})",
                    )
            if dist == "normal" and shape.get("std", 1.0) <= 0.0:
                pr.add(f"{at}.std", "must be > 0")
            if dist == "lognormal":
                if shape.get("median", 1.0) <= 0.0:
                    pr.add(f"{at}.median", "must be > 0")
                if shape.get("sigma", 1.0) <= 0.0:
                    pr.add(f"{at}.sigma", "must be > 0")
            if (
                dist == "triangular"
                and ranged
                and "mode" in shape
                and not lo <= shape["mode"] <= hi
            ):
                pr.add(f"{at}.mode", "must lie between min and max")
    else:
        if dist is not None or shape:
            pr.add(
                f"{at}.distribution",
                f"distributions belong to the montecarlo design (this is {design})",
            )
        if design == "list" and not values:
            pr.add(f"{at}.values", "required for the list design")
        if design == "grid" and not values and not (ranged and levels):
            pr.add(f"{at}.values", "a grid needs values, or min, max and levels")
        if design in RANGE_DESIGNS and design != "grid" and not ranged:
            pr.add(f"{at}.min", f"the {design} design samples a range: min and max are required")
        if values and (ranged or levels):
            pr.add(f"{at}.values", "give either values or a range (min, max), not both")
    pr.raise_any()
    return StudyParameter(
        key=key,
        values=values,
        minimum=lo,
        maximum=hi,
        levels=levels,
        scale=scale,
        distribution=dist,
        shape={k: float(v) for k, v in shape.items()},
    )


def _outputs(doc: Mapping[str, Any]) -> StudyOutputs:
    pr = _Problems()
    t = _table(doc, "outputs")
    _unknown(t, "outputs", ("figures", "assessments", "trace_signals", "trace_every_s"), pr)
    figures = DEFAULT_FIGURES
    if "figures" in t:
        figures = tuple(pr.guard(_names, t, "figures", 64, fallback=()))
    assessments = True
    if "assessments" in t:
        if not isinstance(t["assessments"], bool):
            pr.add("outputs.assessments", "must be true or false")
        else:
            assessments = t["assessments"]
    signals: tuple[str, ...] = ()
    if "trace_signals" in t:
        signals = tuple(pr.guard(_names, t, "trace_signals", MAX_TRACE_SIGNALS, fallback=()))
    every = 0.05
    if "trace_every_s" in t:
        every = pr.guard(_number, t, "trace_every_s", "outputs", fallback=every)
        if not MIN_TRACE_EVERY_S <= every <= MAX_TRACE_EVERY_S:
            pr.add(
                "outputs.trace_every_s",
                f"must be between {MIN_TRACE_EVERY_S:g} and {MAX_TRACE_EVERY_S:g} s",
            )
    pr.raise_any()
    return StudyOutputs(figures, assessments, signals, every)


def _names(t: Mapping[str, Any], key: str, most: int) -> list[str]:
    v = t[key]
    if (
        not isinstance(v, list)
        or len(v) > most
        or not all(isinstance(x, str) and SIGNAL_RE.match(x) for x in v)
    ):
        raise CampaignError(
            f"outputs.{key}", f"must be a list of at most {most} names (letters, digits, _)"
        )
    if len(set(v)) != len(v):
        raise CampaignError(f"outputs.{key}", "a name is listed twice")
    return list(v)
