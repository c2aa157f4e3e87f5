"""Errors that name the field, and the app's exception handlers.

Every 422 has FastAPI's shape plus a dotted ``field``::

    {"detail": [{"loc": ["body", "solver", "dt_s"], "field": "solver.dt_s",
                 "msg": "must be between ...", "type": "value_error"}]}

``FieldError(field, reason, status_code=422)`` raised in a route gives that body (``loc`` is
``["body", *field.split(".")]`` unless given); ``FieldErrors([...])`` gives one item per field,
so a form shows every mistake after one request; request validation errors get the same
``field`` key. Any other uncaught exception is logged with its traceback and answered with a
generic 500.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

# the ``responses=`` documentation of a route: status -> OpenAPI response object
ResponsesDoc = dict[int | str, dict[str, Any]]

log = logging.getLogger("hils.app")
LOCATIONS = ("body", "query", "path", "header", "cookie")


class FieldError(Exception):
    """A request field is invalid (or conflicts): answered with ``status_code`` naming it."""

    def __init__(
        self,
        field: str,
        reason: str,
        status_code: int = 422,
        loc: Sequence[str | int] | None = None,
        kind: str = "value_error",
    ) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason
        self.status_code = status_code
        self.loc = list(loc) if loc is not None else ["body", *field.split(".")]
        self.kind = kind

    def detail(self) -> list[dict[str, Any]]:
        return [{"loc": self.loc, "field": self.field, "msg": self.reason, "type": self.kind}]


class FieldErrors(FieldError):
    """Several invalid fields answered together (one ``detail`` item each, in order)."""

    def __init__(self, errors: Sequence[FieldError], status_code: int = 422) -> None:
        first = errors[0]
        super().__init__(first.field, first.reason, status_code, first.loc, first.kind)
        self.errors = list(errors)

    def detail(self) -> list[dict[str, Any]]:
        return [item for e in self.errors for item in e.detail()]


def _plain(x: Any) -> Any:
    """JSON-safe copy (no NaN/inf, no exceptions or bytes in ``ctx``)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, float):
        return x if math.isfinite(x) else str(x)
    if x is None or isinstance(x, bool | int | str):
        return x
    return str(x)


def field_of(loc: Sequence[Any]) -> str:
    """Dotted field of a pydantic ``loc``, without the location prefix (``body``, ``query``...)."""
    parts = list(loc)
    if parts and parts[0] in LOCATIONS:
        parts = parts[1:]
    return ".".join(str(p) for p in parts) or str(loc[0] if loc else "body")


async def _field_error(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, FieldError)
    return JSONResponse({"detail": exc.detail()}, status_code=exc.status_code)


async def _validation_error(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    detail = []
    for e in exc.errors():
        loc = [str(p) if not isinstance(p, int) else p for p in e.get("loc", ())]
        item = {
            "loc": loc,
            "field": field_of(loc),
            "msg": str(e.get("msg", "")),
            "type": e.get("type"),
        }
        if "ctx" in e:
            item["ctx"] = _plain(e["ctx"])
        detail.append(item)
    return JSONResponse({"detail": detail}, status_code=422)


async def _unhandled(request: Request, exc: Exception) -> JSONResponse:
    log.error("unhandled error in %s %s", request.method, request.url.path, exc_info=exc)
    return JSONResponse({"detail": "internal server error (logged)"}, status_code=500)


def install_exception_handlers(app: FastAPI) -> None:
    app.add_exception_handler(FieldError, _field_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(Exception, _unhandled)
