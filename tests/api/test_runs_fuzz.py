"""Fuzz the run routes from the app's own OpenAPI document (schemathesis + hypothesis), as
``test_fuzz_core_api.py`` does for the core: valid and invalid requests never get a 5xx.
Path parameters are fixed to a seeded run (so the query parameters reach the trace, export and
compare code); HILS starts use the stand-in session."""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given
from hypothesis import settings as hsettings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode

from .runs_support import use_fake_hils
from .test_fuzz_core_api import MAX_EXAMPLES, RANDOM, _send
from .test_runs_roles import RUN_PREFIXES, _seed_runs

# an e-stop has no input; stopping the seeded runs is harmless (they are not active)
SKIPPED = {("POST", "/api/estop")}


def _run_operations(app) -> list:
    schema = schemathesis.openapi.from_dict(app.openapi())
    ops = []
    for result in schema.get_all_operations():
        op = result.ok()
        ours = op.path.startswith(RUN_PREFIXES) or op.path == "/api/campaigns/{campaign_id}/runs"
        if ours and (op.method.upper(), op.path) not in SKIPPED:
            ops.append(op)
    return ops


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_run_api_never_answers_5xx(client, login, monkeypatch, mode):
    use_fake_hils(monkeypatch)
    _seed_runs(client)
    admin = login(client, "admin")
    failures: list[str] = []
    ops = _run_operations(client.app)
    assert len(ops) >= 9
    for op in ops:
        fixed = {}
        if "{run_id}" in op.path:
            fixed["run_id"] = "r-hils"
        strategy = op.as_strategy(generation_mode=mode, path_parameters=fixed or None)

        @hsettings(
            max_examples=MAX_EXAMPLES,
            deadline=None,
            database=None,
            derandomize=not RANDOM,
            phases=(Phase.explicit, Phase.generate, Phase.shrink),
            suppress_health_check=list(HealthCheck),
        )
        @given(case=strategy)
        def check(case) -> None:
            r = _send(client, case, admin)
            assert r.status_code < 500, (
                f"{case.method} {case.formatted_path}: {r.status_code} {r.text}"
            )

        try:
            check()
        except Unsatisfiable:
            assert mode == GenerationMode.NEGATIVE, op.path
        except Exception as exc:
            failures.append(f"{op.method.upper()} {op.path}: {exc}")
    client.post("/api/estop", headers=admin)
    assert not failures, "\n\n".join(failures)
