"""Every run route with every role: allowed (not 401/403, never 5xx), refused (403), and
without a token (401). Runs are rows written here with a small trace, except the starts
(simulation: a real run; HILS: the stand-in session of ``runs_support``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from hils.app.core.tables import Run, utc_now
from hils.traces import write_trace

from .conftest import ROLES
from .runs_support import campaign_ids, use_fake_hils

RUN_PREFIXES = ("/api/runs", "/api/estop", "/metrics", "/api/trips", "/api/bench/")


@dataclass(frozen=True)
class Route:
    method: str
    path: str  # as in the OpenAPI document
    minimum: str
    url: str = ""
    body: Any = None


ROUTES = [
    Route("GET", "/api/runs", "viewer"),
    Route("GET", "/api/runs/{run_id}", "viewer", "/api/runs/r-hils"),
    Route("GET", "/api/runs/{run_id}/signals", "viewer", "/api/runs/r-hils/signals"),
    Route("GET", "/api/runs/{run_id}/trace", "viewer", "/api/runs/r-hils/trace"),
    Route("GET", "/api/runs/{run_id}/measured", "viewer", "/api/runs/r-hils/measured"),
    Route("GET", "/api/runs/{run_id}/export", "viewer", "/api/runs/r-hils/export?format=csv"),
    Route("GET", "/api/runs/compare", "viewer", "/api/runs/compare?ids=r-sim,r-hils"),
    Route("GET", "/api/runs/{run_id}/report", "viewer", "/api/runs/r-sim/report"),
    Route("GET", "/api/runs/{run_id}/report.html", "viewer", "/api/runs/r-sim/report.html"),
    Route("GET", "/api/runs/{run_id}/report.xml", "viewer", "/api/runs/r-sim/report.xml"),
    Route("GET", "/metrics", "viewer"),
    Route("POST", "/api/runs/{run_id}/notes", "engineer", "/api/runs/r-hils/notes", {"text": "n"}),
    Route("POST", "/api/runs/{run_id}/stop", "engineer", "/api/runs/r-sim/stop"),
    Route("POST", "/api/runs/{run_id}/stop", "operator", "/api/runs/r-hils/stop"),
    Route("POST", "/api/estop", "operator"),
    Route("POST", "/api/runs/{run_id}/acknowledge", "operator", "/api/runs/r-hils/acknowledge", {}),
    Route("GET", "/api/trips/latched", "viewer"),
    Route("GET", "/api/bench/status", "viewer"),
    Route("POST", "/api/bench/faults", "operator", "/api/bench/faults", {"clear": True}),
    Route("POST", "/api/campaigns/{campaign_id}/runs", "engineer", "demo-simulation"),
    Route("POST", "/api/campaigns/{campaign_id}/runs", "operator", "demo-hils"),
]


def _seed_runs(client) -> None:
    runs_dir = client.app.state.settings.runs_dir
    t = np.arange(1, 2001) * 1e-3
    for run_id, mode in (("r-hils", "hils"), ("r-sim", "simulation")):
        d = runs_dir / run_id
        cols = {"time_s": t, "shaft_torque_Nm": np.sin(t), "motor_speed_rad_per_s": np.cos(t)}
        if mode == "hils":
            cols.update(speed_measured_rad_per_s=np.cos(t), run_state=np.full(len(t), 2.0))
        write_trace(d / "trace.parquet", cols)
        with client.app.state.session_factory() as db:
            db.add(
                Run(
                    id=run_id,
                    campaign_name="seeded",
                    document={},
                    mode=mode,
                    status="completed",
                    cause="end of cycle",
                    created_at=utc_now(),
                    run_dir=str(d),
                )
            )
            db.commit()


@pytest.fixture
def seeded(client, monkeypatch):
    use_fake_hils(monkeypatch)
    _seed_runs(client)
    return client


def _call(client, route: Route, headers):
    url = route.url or route.path
    if route.path == "/api/campaigns/{campaign_id}/runs":
        ids = campaign_ids(client, headers) if headers else {}
        url = f"/api/campaigns/{ids.get(route.url, 1)}/runs"
    return client.request(route.method, url, json=route.body, headers=headers)


@pytest.mark.parametrize("route", ROUTES, ids=lambda r: f"{r.method} {r.url or r.path}")
def test_run_route_roles(seeded, login, route):
    client = seeded
    assert _call(client, route, None).status_code == 401
    rank = ROLES.index(route.minimum)
    for role in ROLES[:rank]:
        r = _call(client, route, login(client, role))
        assert r.status_code == 403, (role, r.status_code, r.text)
        # names the role this route needs (for a run: the one its mode needs)
        assert f"role {route.minimum} or above" in r.json()["detail"], r.json()
    for role in ROLES[rank:]:
        r = _call(client, route, login(client, role))
        assert r.status_code not in (401, 403), (role, r.status_code, r.text)
        assert r.status_code < 500, r.text


def test_every_run_route_is_covered(client):
    paths = client.get("/openapi.json").json()["paths"]
    ours = {
        (method.upper(), path)
        for path, ops in paths.items()
        if path.startswith(RUN_PREFIXES)
        for method in ops
    }
    ours.add(("POST", "/api/campaigns/{campaign_id}/runs"))
    assert ours == {(r.method, r.path) for r in ROUTES}
