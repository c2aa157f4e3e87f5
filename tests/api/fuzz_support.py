"""The fuzz loop shared by the API's fuzz tests (schemathesis + hypothesis): each operation of
the app's own OpenAPI document gets about ``MAX_EXAMPLES`` requests per generation mode
(positive: fits the schema; negative: does not), deterministic by default;
``HILS_FUZZ_RANDOM=1`` explores new examples each run and ``HILS_FUZZ_EXAMPLES=N`` changes the
count. No request may get a 5xx."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import httpx
import schemathesis
from hypothesis import HealthCheck, Phase, given, reject
from hypothesis import settings as hsettings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode

MAX_EXAMPLES = int(os.environ.get("HILS_FUZZ_EXAMPLES", "20"))
RANDOM = os.environ.get("HILS_FUZZ_RANDOM") == "1"


def operations(app: Any, wanted: Callable[[Any], bool]) -> list[Any]:
    """The operations of the app's OpenAPI document that ``wanted(op)`` keeps."""
    schema = schemathesis.openapi.from_dict(app.openapi())
    return [op for op in (r.ok() for r in schema.get_all_operations()) if wanted(op)]


def send(client: Any, case: Any, headers: dict[str, str]) -> Any:
    kw = case.as_transport_kwargs(base_url="http://testserver")
    request_headers = {k: v for k, v in (kw.get("headers") or {}).items() if k != "Connection"}
    request_headers.update(headers)
    content = kw.get("data")
    if isinstance(content, str):
        content = content.encode("utf-8", "surrogatepass")
    try:
        return client.request(
            kw["method"],
            kw["url"],
            params=kw.get("params") or None,
            headers=request_headers,
            json=kw.get("json"),
            content=content if content is not None else None,
        )
    except httpx.InvalidURL:
        # the client refuses to send it (a query over httpx's 65,536 characters): the
        # request never reaches the server, so it says nothing about the server
        reject()


def fuzz(
    client: Any,
    ops: list[Any],
    headers: dict[str, str],
    mode: GenerationMode,
    path_parameters: Callable[[Any], dict[str, Any] | None] = lambda _op: None,
) -> list[str]:
    """Fuzz every operation; the failures, one text per operation (every operation is tried,
    not just up to the first failure)."""
    failures: list[str] = []
    for op in ops:
        strategy = op.as_strategy(generation_mode=mode, path_parameters=path_parameters(op))

        @hsettings(
            max_examples=MAX_EXAMPLES,
            deadline=None,
            database=None,
            derandomize=not RANDOM,
            phases=(Phase.explicit, Phase.generate, Phase.shrink),
            suppress_health_check=list(HealthCheck),
        )
        @given(case=strategy)
        def check(case: Any) -> None:
            r = send(client, case, headers)
            assert r.status_code < 500, (
                f"{case.method} {case.formatted_path}: {r.status_code} {r.text}"
            )

        try:
            check()
        except Unsatisfiable:  # negative mode: the operation has no input that can be invalid
            assert mode == GenerationMode.NEGATIVE, op.path
        except Exception as exc:
            failures.append(f"{op.method.upper()} {op.path}: {exc}")
    return failures
