"""A study's ``[[parameters]]``: what each varied key takes per design (values, a range with
levels and a scale, a distribution), every error at ``parameters[i].<field>``."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hils.realtime.campaign_errors import _Problems

from .document_fields import count_at, number_at, text_at, unknown_keys

RANGE_DESIGNS = ("grid", "random", "lhs", "sobol", "saltelli", "morris")
DISTRIBUTIONS = {
    "uniform": ("min", "max"),
    "normal": ("mean", "std"),
    "lognormal": ("median", "sigma"),
    "triangular": ("min", "mode", "max"),
}
SCALES = ("linear", "log")
MAX_PARAMETERS = 20  # a sensitivity study of more is a screening job: split it
MAX_VALUES = 1000  # values listed for one parameter
MAX_LEVELS = 100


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


def parameter_dict(p: StudyParameter) -> dict[str, Any]:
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


def parse_parameters(
    doc: Mapping[str, Any], design: str, pr: _Problems
) -> tuple[StudyParameter, ...]:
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
    unknown_keys(t, at, PARAMETER_KEYS, pr)
    key = pr.guard(text_at, t, "key", at, fallback="") if "key" in t else ""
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
            nums = [pr.guard(number_at, {"values": x}, "values", at) for x in v]
            values = tuple(x for x in nums if x is not None)
    lo = pr.guard(number_at, t, "min", at) if "min" in t else None
    hi = pr.guard(number_at, t, "max", at) if "max" in t else None
    levels = pr.guard(count_at, t, "levels", at, 2, MAX_LEVELS) if "levels" in t else None
    scale = (
        pr.guard(text_at, t, "scale", at, SCALES, fallback="linear") if "scale" in t else "linear"
    )
    dist = (
        pr.guard(text_at, t, "distribution", at, tuple(DISTRIBUTIONS))
        if "distribution" in t
        else None
    )
    shape = {
        k: pr.guard(number_at, t, k, at, fallback=math.nan)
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
