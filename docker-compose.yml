# The console on a lab server: PostgreSQL, the console, and the virtual bench.
#
#   export HILS_DB_PASSWORD=...            # required (URL-safe characters); never in this file
#   export HILS_ADMIN_PASSWORD=...         # optional; unset: generated, printed in the console log
#   docker compose up -d --build
#   open http://127.0.0.1:8000/            # published on loopback only (HILS_BIND_ADDRESS)
#
# The virtual bench refuses any non-loopback address, so it shares the console's network
# namespace (network_mode: service:console) and listens on 127.0.0.1:29536 inside it; the console
# uses it instead of starting its own (HILS_BENCH_CAN_PORT). A real bench is reached through a
# CAN adapter configured in models/benches/<name>.toml instead.
#
# The live view scales out: the console publishes its live stream to NATS (the nats service, on
# the compose network only) and live-gateway processes serve /api/live to the browsers (2 by
# default; more: HILS_LIVE_GATEWAY_REPLICAS=4 and a wider HILS_LIVE_GATEWAY_PORTS range, or
# docker compose up --scale live-gateway=4). Browsers learn them from /api/live/endpoints
# (HILS_LIVE_GATEWAY_URLS: the published ws:// URLs) and fall back to the console's own.
name: hils

services:
  postgres:
    image: postgres:16
    restart: unless-stopped
    environment:
      POSTGRES_USER: ${HILS_DB_USER:-hils}
      POSTGRES_PASSWORD: ${HILS_DB_PASSWORD:?set HILS_DB_PASSWORD}
      POSTGRES_DB: ${HILS_DB_NAME:-hils}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U \"$${POSTGRES_USER}\" -d \"$${POSTGRES_DB}\""]
      interval: 5s
      timeout: 5s
      retries: 10
    # no published port: only the console reaches the database, on the compose network

  console:
    build: .
    image: hils-console
    restart: unless-stopped
    command: ["hils", "serve"]
    depends_on:
      postgres:
        condition: service_healthy
      nats:
        condition: service_started
    environment:
      HILS_DATABASE_URL: postgresql+psycopg://${HILS_DB_USER:-hils}:${HILS_DB_PASSWORD:?set HILS_DB_PASSWORD}@postgres:5432/${HILS_DB_NAME:-hils}
      HILS_ADMIN_PASSWORD: ${HILS_ADMIN_PASSWORD:-}
      HILS_HOST: 0.0.0.0            # inside the container; published on loopback below
      HILS_PORT: "8000"
      HILS_DATA_DIR: /data
      HILS_BENCH_CAN_PORT: "29536"  # the virtual-bench service below
      HILS_BENCH_CONTROL_PORT: "29537"
      HILS_BENCH_CREDENTIALS_FILE: /benchkeys/bench-credentials.json  # written by the bench at its start
      HILS_COOKIE_SECURE: ${HILS_COOKIE_SECURE:-false}
      HILS_ALLOWED_ORIGINS: ${HILS_ALLOWED_ORIGINS:-}  # e.g. https://hils.lab.example behind a proxy
      HILS_LIVE_BROKER: nats://nats:4222  # the live stream to the live-gateway services below
      HILS_LIVE_GATEWAY_URLS: ${HILS_LIVE_GATEWAY_URLS:-ws://127.0.0.1:8101/api/live,ws://127.0.0.1:8102/api/live}
    ports:
      - "${HILS_BIND_ADDRESS:-127.0.0.1}:${HILS_PUBLISH_PORT:-8000}:8000"
    volumes:
      - rundata:/data
      - benchkeys:/benchkeys:ro
    shm_size: 256m                  # telemetry ring between the worker and the web process
    cap_add:
      - SYS_NICE                    # SCHED_FIFO for the real-time worker
      - IPC_LOCK                    # mlockall
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=3)"
      interval: 10s
      timeout: 5s
      retries: 6
      start_period: 20s

  virtual-bench:
    image: hils-console
    restart: unless-stopped
    command:
      - hils
      - bench
      - virtual
      - --host
      - 127.0.0.1
      - --port
      - "29536"
      - --control-port
      - "29537"
      - --secret-file
      - /benchkeys/bench-credentials.json  # a new file with new tokens at every start (mode 0600)
      - --no-realtime
    network_mode: "service:console"
    volumes:
      - benchkeys:/benchkeys
    depends_on:
      console:
        condition: service_started
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import socket; socket.create_connection(('127.0.0.1', 29536), timeout=3).close()"
      interval: 10s
      timeout: 5s
      retries: 6
      start_period: 10s

  nats:
    image: nats:2
    restart: unless-stopped
    command: ["--name", "hils-live"]
    # no published port: only the console and the gateways reach it, on the compose network;
    # no healthcheck: the image is the static server alone (no shell, no client), and the
    # console and the gateways reconnect until it is up (a live view, never a run, waits)

  live-gateway:
    image: hils-console
    restart: unless-stopped
    command:
      - hils
      - live
      - gateway
      - --broker
      - nats://nats:4222
      - --console
      - http://console:8000
      - --host
      - 0.0.0.0                   # inside the container; published on loopback below
      - --port
      - "8101"
      - --allow-origin
      - ${HILS_PUBLIC_ORIGIN:-http://127.0.0.1:8000}  # the console's page as the browser sees it
    depends_on:
      console:
        condition: service_healthy
      nats:
        condition: service_started
    deploy:
      replicas: ${HILS_LIVE_GATEWAY_REPLICAS:-2}
    ports:
      - "${HILS_BIND_ADDRESS:-127.0.0.1}:${HILS_LIVE_GATEWAY_PORTS:-8101-8102}:8101"
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import socket; socket.create_connection(('127.0.0.1', 8101), timeout=3).close()"
      interval: 10s
      timeout: 5s
      retries: 6
      start_period: 10s

volumes:
  pgdata:
  rundata:
  benchkeys:                     # the bench's per-start tokens, shared with the console only
