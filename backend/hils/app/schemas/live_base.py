"""The base of every live message model (``schemas.live``, ``schemas.live_stream``)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict
from pydantic.json_schema import SkipJsonSchema

# a field that may be absent but is never null: ``x: float | Absent = None`` (the schema has
# no null; the model's default None means "not sent", never serialized thanks to exclude_unset)
Absent = SkipJsonSchema[None]


def _no_null_defaults(schema: dict[str, Any]) -> None:
    """An ``Absent`` field's schema says nothing of its default None (it is never sent)."""
    for prop in schema.get("properties", {}).values():
        nullable = prop.get("type") == "null" or any(
            s.get("type") == "null" for s in prop.get("anyOf", ())
        )
        if "default" in prop and prop["default"] is None and not nullable:
            del prop["default"]


class LiveModel(BaseModel):
    """A part of a live message (server to client): no field it does not declare."""

    model_config = ConfigDict(extra="forbid", json_schema_extra=_no_null_defaults)
