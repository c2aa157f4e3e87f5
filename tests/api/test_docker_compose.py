"""docker-compose.yml and the Dockerfile, checked by structure (no Docker engine runs here)."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
SERVICES = COMPOSE["services"]
ENV_REF = re.compile(r"\$\{([A-Z0-9_]+)(?:(:?[-?])([^}]*))?\}")


def interpolate(text: str) -> str:
    """Compose's variable substitution with an empty environment: ``${V:-d}`` -> ``d``;
    ``${V}``, ``${V:?msg}`` -> ``<V>`` (a value that only the environment can give)."""

    def sub(m: re.Match[str]) -> str:
        op, default = m.group(2), m.group(3) or ""
        return default if op in (":-", "-") else f"<{m.group(1)}>"

    return ENV_REF.sub(sub, text)


def _env(service: str) -> dict[str, str]:
    env = SERVICES[service].get("environment", {})
    if isinstance(env, list):
        env = dict(item.split("=", 1) for item in env)
    return {k: str(v) for k, v in env.items()}


def test_services_and_volume():
    assert set(SERVICES) == {"postgres", "console", "virtual-bench", "nats", "live-gateway"}
    assert "pgdata" in COMPOSE["volumes"]
    assert any(v.startswith("pgdata:") for v in SERVICES["postgres"]["volumes"])
    assert SERVICES["console"]["depends_on"]["postgres"]["condition"] == "service_healthy"
    assert SERVICES["console"]["command"] == ["hils", "serve"]
    assert SERVICES["virtual-bench"]["command"][:3] == ["hils", "bench", "virtual"]


def test_every_service_has_a_healthcheck():
    for name, svc in SERVICES.items():
        if name == "nats":  # the static server alone in its image: nothing to check it with
            continue
        hc = svc.get("healthcheck")
        assert hc and hc.get("test"), name
        assert hc["test"][0] in ("CMD", "CMD-SHELL"), name
    assert "pg_isready" in " ".join(SERVICES["postgres"]["healthcheck"]["test"])
    assert "/api/health" in " ".join(SERVICES["console"]["healthcheck"]["test"])


def test_ports_are_on_loopback_by_default():
    published = [p for svc in SERVICES.values() for p in svc.get("ports", [])]
    assert published, "the console publishes its port"
    for p in published:
        assert interpolate(str(p)).split(":")[0] == "127.0.0.1", p
    assert "ports" not in SERVICES["postgres"]  # the database is reached on the compose network
    # the bench binds loopback only: it shares the console's network namespace
    assert SERVICES["virtual-bench"]["network_mode"] == "service:console"
    cmd = SERVICES["virtual-bench"]["command"]
    assert cmd[cmd.index("--host") + 1] == "127.0.0.1"
    assert _env("console")["HILS_BENCH_CAN_PORT"] == cmd[cmd.index("--port") + 1]


def test_the_live_stream_goes_through_nats_to_scalable_gateways():
    nats, gw = SERVICES["nats"], SERVICES["live-gateway"]
    assert nats["image"] == "nats:2" and "ports" not in nats  # on the compose network only
    assert _env("console")["HILS_LIVE_BROKER"] == "nats://nats:4222"
    assert SERVICES["console"]["depends_on"]["nats"]["condition"] == "service_started"
    cmd = [interpolate(str(c)) for c in gw["command"]]
    assert cmd[:3] == ["hils", "live", "gateway"]
    assert cmd[cmd.index("--broker") + 1] == "nats://nats:4222"
    assert cmd[cmd.index("--console") + 1] == "http://console:8000"
    assert cmd[cmd.index("--allow-origin") + 1] == "http://127.0.0.1:8000"
    replicas = int(interpolate(str(gw["deploy"]["replicas"])))
    (published,) = gw["ports"]
    host, ports, inside = interpolate(published).split(":")
    lo, hi = (int(p) for p in ports.split("-"))
    assert host == "127.0.0.1" and inside == cmd[cmd.index("--port") + 1]
    assert hi - lo + 1 == replicas == 2  # one published port per replica
    urls = interpolate(_env("console")["HILS_LIVE_GATEWAY_URLS"]).split(",")
    assert urls == [f"ws://127.0.0.1:{p}/api/live" for p in range(lo, hi + 1)]


def test_secrets_come_from_the_environment():
    for name in SERVICES:
        for key, value in _env(name).items():
            if re.search("PASSWORD|SECRET|TOKEN", key):
                assert interpolate(value) in ("", f"<{key}>", "<HILS_DB_PASSWORD>"), (name, key)
    url = interpolate(_env("console")["HILS_DATABASE_URL"])
    assert url == "postgresql+psycopg://hils:<HILS_DB_PASSWORD>@postgres:5432/hils"
    assert "HILS_DB_PASSWORD:?" in _env("console")["HILS_DATABASE_URL"]  # required: no default
    assert interpolate(_env("postgres")["POSTGRES_PASSWORD"]) == "<HILS_DB_PASSWORD>"


def test_no_literal_passwords_anywhere():
    for f in ("docker-compose.yml", "Dockerfile"):
        for line in interpolate((ROOT / f).read_text()).splitlines():
            m = re.search(r"(?i)\w*(password|secret)\w*\s*[:=]\s*(\S*)", line)
            if m:
                assert re.fullmatch(r"|<[A-Z0-9_]+>|\.\.\.", m.group(2).strip("\"'")), line


def test_dockerfile_runs_the_console_unprivileged():
    text = (ROOT / "Dockerfile").read_text()
    assert 'CMD ["hils", "serve"]' in text
    assert re.search(r"^USER (?!root)\w+", text, re.M)
    assert "pip install" in text and "COPY models models" in text
    assert (ROOT / ".dockerignore").read_text().count(".venv") == 1
