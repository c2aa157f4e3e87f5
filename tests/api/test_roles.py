"""Every route of the core API, with every role: allowed (not 401/403), refused (403), and
without a token (401). GET /api/health and POST /api/auth/login are the only open routes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pytest

from .conftest import ADMIN_PASSWORD, ROLES, login_as
from .test_campaigns import sim_doc

CORE_PREFIXES = (
    "/api/auth",
    "/api/users",
    "/api/audit",
    "/api/machines",
    "/api/cycles",
    "/api/benches",
    "/api/campaigns",
    "/api/health",
)
OWNED_ELSEWHERE = {("POST", "/api/campaigns/{campaign_id}/runs")}  # the run routes


@dataclass(frozen=True)
class Route:
    method: str
    path: str  # as in the OpenAPI document
    minimum: str  # lowest role allowed
    url: str = ""  # concrete URL (default: path)
    body: Any = None
    params: dict[str, Any] = field(default_factory=dict)


ROUTES = [
    Route("GET", "/api/auth/me", "viewer"),
    Route("GET", "/api/users", "admin"),
    Route("GET", "/api/users/{user_id}", "admin", "/api/users/1"),
    Route("POST", "/api/users", "admin", body={"username": "u1", "password": "password-1"}),
    Route("PATCH", "/api/users/{user_id}", "admin", "/api/users/2", body={"role": "viewer"}),
    Route("DELETE", "/api/users/{user_id}", "admin", "/api/users/999"),
    Route("GET", "/api/audit", "admin"),
    Route("GET", "/api/audit/actions", "admin"),
    Route("GET", "/api/machines", "viewer"),
    Route("GET", "/api/machines/{name}", "viewer", "/api/machines/excavator-20t"),
    Route("GET", "/api/cycles", "viewer"),
    Route("GET", "/api/cycles/{name}", "viewer", "/api/cycles/digging-90deg"),
    Route("GET", "/api/cycles/{name}/preview", "viewer", "/api/cycles/digging-90deg/preview"),
    # 404 for a viewer: the shipped cycle has no measured reference (test_cycle_imports_api)
    Route("GET", "/api/cycles/{name}/reference", "viewer", "/api/cycles/digging-90deg/reference"),
    Route("GET", "/api/benches", "viewer"),
    Route("GET", "/api/campaigns", "viewer"),
    Route("GET", "/api/campaigns/field-bounds", "viewer"),
    Route("POST", "/api/campaigns", "engineer", body=sim_doc("role-test")),
    Route("GET", "/api/campaigns/{campaign_id}", "viewer", "/api/campaigns/1"),
    Route("PUT", "/api/campaigns/{campaign_id}", "engineer", "/api/campaigns/2", body=sim_doc()),
    Route("DELETE", "/api/campaigns/{campaign_id}", "engineer", "/api/campaigns/2"),
    Route(
        "POST", "/api/campaigns/{campaign_id}/duplicate", "engineer", "/api/campaigns/1/duplicate"
    ),
    Route("GET", "/api/campaigns/{campaign_id}/history", "viewer", "/api/campaigns/1/history"),
    Route(
        "GET",
        "/api/campaigns/{campaign_id}/campaign.toml",
        "viewer",
        "/api/campaigns/1/campaign.toml",
    ),
    Route("GET", "/api/campaigns/{campaign_id}/versions", "viewer", "/api/campaigns/1/versions"),
    Route(
        "GET",
        "/api/campaigns/{campaign_id}/versions/{version}",
        "viewer",
        "/api/campaigns/1/versions/1",
    ),
    Route(
        "GET",
        "/api/campaigns/{campaign_id}/versions/{version}/campaign.toml",
        "viewer",
        "/api/campaigns/1/versions/1/campaign.toml",
    ),
]


def _call(client, route: Route, headers: dict[str, str] | None):
    return client.request(
        route.method, route.url or route.path, json=route.body, params=route.params, headers=headers
    )


@pytest.mark.parametrize("route", ROUTES, ids=lambda r: f"{r.method} {r.path}")
def test_route_roles(client, login, route):
    assert _call(client, route, None).status_code == 401
    rank = ROLES.index(route.minimum)
    for role in ROLES[:rank]:
        r = _call(client, route, login(client, role))
        assert r.status_code == 403, (role, r.status_code, r.text)
        assert route.minimum in r.json()["detail"]
    for role in ROLES[rank:]:
        r = _call(client, route, login(client, role))
        assert r.status_code not in (401, 403), (role, r.status_code, r.text)
        assert r.status_code < 500


def test_every_core_route_is_covered(client):
    paths = client.get("/openapi.json").json()["paths"]
    core = {
        (method.upper(), path)
        for path, ops in paths.items()
        if path.startswith(CORE_PREFIXES)
        for method in ops
    }
    # open: health, login; logout (any role) has its own test below
    separate = {("GET", "/api/health"), ("POST", "/api/auth/login"), ("POST", "/api/auth/logout")}
    assert core - OWNED_ELSEWHERE == {(r.method, r.path) for r in ROUTES} | separate


def test_open_routes(client):
    assert client.get("/api/health").status_code == 200
    r = client.post("/api/auth/login", json={"username": "admin", "password": ADMIN_PASSWORD})
    assert r.status_code == 200


@pytest.mark.parametrize("role", ROLES)
def test_every_role_can_log_out(client, login, role):
    login(client, role)  # creates the user
    username = "admin" if role == "admin" else f"{role}-user"
    password = ADMIN_PASSWORD if role == "admin" else "user-test-password"
    headers = login_as(client, username, password)
    assert client.post("/api/auth/logout").status_code == 401
    assert client.post("/api/auth/logout", headers=headers).status_code == 204
