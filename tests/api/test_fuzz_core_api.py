"""Fuzz the core routes from the app's own OpenAPI document (schemathesis + hypothesis):
valid and invalid requests alike never get a 5xx.

The loop and its settings: ``fuzz_support.py`` (about 20 examples per operation and generation
mode, deterministic by default; ``HILS_FUZZ_RANDOM=1``, ``HILS_FUZZ_EXAMPLES=N``).
"""

from __future__ import annotations

from typing import Any

import pytest
from schemathesis import GenerationMode

from .fuzz_support import fuzz, operations
from .test_roles import CORE_PREFIXES, OWNED_ELSEWHERE

# logout would end the fuzzer's own session; it has no input to fuzz
SKIPPED = {("POST", "/api/auth/logout")}


def _core_operations(app) -> list[Any]:
    return operations(
        app,
        lambda op: (
            op.path.startswith(CORE_PREFIXES)
            and (op.method.upper(), op.path) not in OWNED_ELSEWHERE | SKIPPED
        ),
    )


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_core_api_never_answers_5xx(client, login, mode):
    admin = login(client, "admin")
    victim = client.post(
        "/api/users",
        json={"username": "fuzz-target", "password": "fuzz-target-pw", "role": "viewer"},
        headers=admin,
    ).json()["id"]
    ops = _core_operations(client.app)
    assert len(ops) >= 15

    def fixed(op: Any) -> dict[str, Any] | None:
        return (
            {"user_id": victim}
            if op.path == "/api/users/{user_id}" and op.method != "get"
            else None
        )

    failures = fuzz(client, ops, admin, mode, fixed)
    assert not failures, "\n\n".join(failures)
    assert client.get("/api/auth/me", headers=admin).status_code == 200
