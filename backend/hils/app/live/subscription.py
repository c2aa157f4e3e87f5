"""A viewer's subscription, from the URL or a ``subscribe`` message: the same rules on the
console's ``/api/live`` and on a gateway (``LiveSubscribe``)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from pydantic import ValidationError

from hils.app.schemas.live import LiveSubscribe

MAX_CLIENT_MESSAGE = 64 * 1024  # longer client messages are ignored [bytes]
MAX_SIGNALS = 200


def signals_of(value: Any) -> list[str] | None:
    """``"a,b"`` or a list of names (at most ``MAX_SIGNALS``); None: the defaults."""
    if value is None:
        return None
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ValueError("signals must be a list of names")
    return value[:MAX_SIGNALS]


def subscription_of_query(query: Mapping[str, Any]) -> LiveSubscribe:
    """``?signals=a,b&format=binary&max_samples_per_s=120``; a bad query is the defaults."""
    try:
        fields: dict[str, Any] = {"type": "subscribe", "signals": signals_of(query.get("signals"))}
        for name in ("format", "max_samples_per_s"):
            if query.get(name) not in (None, ""):
                fields[name] = query.get(name)
        return LiveSubscribe.model_validate(fields)
    except ValueError:  # ValidationError too
        return LiveSubscribe(type="subscribe")


def subscription_of_message(text: str | bytes) -> LiveSubscribe | None:
    """A client message: its subscribe, or None (not a subscribe, or too long); ``ValueError``
    with the text of the ``LiveError`` to answer when it is not JSON or not a ``LiveSubscribe``."""
    if len(text) > MAX_CLIENT_MESSAGE:
        return None
    try:
        msg = json.loads(text)
    except ValueError as exc:
        raise ValueError(f"not JSON: {exc}") from None
    if not (isinstance(msg, dict) and msg.get("type") == "subscribe"):
        return None
    try:
        sub = LiveSubscribe.model_validate(msg)
    except ValidationError as exc:
        where = ".".join(str(p) for p in exc.errors()[0]["loc"])
        raise ValueError(f"subscribe: {where}: {exc.errors()[0]['msg']}") from None
    signals_of(sub.signals)
    return sub
