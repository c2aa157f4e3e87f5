"""Fuzz the run routes from the app's own OpenAPI document (schemathesis + hypothesis), as
``test_fuzz_core_api.py`` does for the core: valid and invalid requests never get a 5xx.
Path parameters are fixed to a seeded run (so the query parameters reach the trace, export and
compare code); HILS starts use the stand-in session."""

from __future__ import annotations

import pytest
from schemathesis import GenerationMode

from .fuzz_support import fuzz, operations
from .runs_support import use_fake_hils
from .test_runs_roles import RUN_PREFIXES, _seed_runs

# an e-stop has no input; stopping the seeded runs is harmless (they are not active)
SKIPPED = {("POST", "/api/estop")}


def _run_operations(app) -> list:
    return operations(
        app,
        lambda op: (
            (op.path.startswith(RUN_PREFIXES) or op.path == "/api/campaigns/{campaign_id}/runs")
            and (op.method.upper(), op.path) not in SKIPPED
        ),
    )


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_run_api_never_answers_5xx(client, login, monkeypatch, mode):
    use_fake_hils(monkeypatch)
    _seed_runs(client)
    admin = login(client, "admin")
    ops = _run_operations(client.app)
    assert len(ops) >= 9
    failures = fuzz(
        client, ops, admin, mode, lambda op: {"run_id": "r-hils"} if "{run_id}" in op.path else None
    )
    client.post("/api/estop", headers=admin)
    assert not failures, "\n\n".join(failures)
