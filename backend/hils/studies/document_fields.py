"""Readers of one field of a study document: each raises ``CampaignError`` naming the field's
dotted path, so that ``parse_study`` collects every error at once (``_Problems``)."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

from hils.realtime.campaign_errors import CampaignError, _Problems

SIGNAL_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,79}$")  # a signal or figure name


def table_at(doc: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    v = doc.get(name, {})
    if not isinstance(v, Mapping):
        raise CampaignError(name, "must be a table")
    return v


def number_at(t: Mapping[str, Any], key: str, at: str) -> float:
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise CampaignError(f"{at}.{key}", f"must be a finite number (got {v!r})")
    return float(v)


def count_at(t: Mapping[str, Any], key: str, at: str, low: int, high: int) -> int:
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
        raise CampaignError(
            f"{at}.{key}", f"must be a whole number from {low} to {high} (got {v!r})"
        )
    return int(v)


def text_at(t: Mapping[str, Any], key: str, at: str, choices: tuple[str, ...] = ()) -> str:
    v = t[key]
    if not isinstance(v, str):
        raise CampaignError(f"{at}.{key}", f"must be text (got {v!r})")
    if choices and v not in choices:
        raise CampaignError(f"{at}.{key}", f"must be one of {', '.join(choices)} (got {v!r})")
    return v


def unknown_keys(t: Mapping[str, Any], at: str, known: tuple[str, ...], pr: _Problems) -> None:
    for k in t:
        if k not in known:
            pr.add(f"{at}.{k}" if at else str(k), f"unknown key (known: {', '.join(known)})")


def names_at(t: Mapping[str, Any], key: str, most: int) -> list[str]:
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
