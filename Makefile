# One Makefile for the whole project. `make run` and `make test` bootstrap .venv on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench lint venv clean frontend test-frontend chromium nats openapi postgres compile
NPM ?= npm
CHROMIUM ?= /usr/bin/chromium
NATS_SERVER ?= /usr/sbin/nats-server
# what the built console depends on (make run rebuilds it when one changed)
FRONTEND_SOURCES := $(shell find frontend/src frontend/index.html frontend/package.json \
	frontend/package-lock.json frontend/openapi.json frontend/vite.config.ts frontend/tsconfig.json \
	-type f 2>/dev/null)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

venv: $(STAMP)

run: $(STAMP) frontend/dist/index.html compile
	$(BIN)/hils serve

# the solver's kernels into numba's cache (~/.cache/hils/numba, or HILS_NUMBA_CACHE), with a
# line per kernel: minutes on a fresh machine, seconds once cached; `hils simulate` shares it
compile: $(STAMP)
	$(BIN)/hils compile

test: $(STAMP) lint test-frontend postgres compile nats
	@# two phases: everything else on both cores, then the real-time HILS tests alone (a
	@# browser or fuzzer of the other test worker beside a 1 kHz loop measures the machine);
	@# a real-time test that fails is run once more, and the summary names it: on this VM the
	@# host stalls a 20 ms watchdog's run in about 1 of 25 (README, "A browser beside the loop")
	$(BIN)/python -m pytest -n 2 --dist loadfile tests --ignore=tests/benchmarks -m "not realtime"; \
	  rest=$$?; \
	  $(BIN)/python -m pytest tests --ignore=tests/benchmarks -m realtime --reruns 1 -rR; \
	  rt=$$?; \
	  test $$rest -eq 0 -a $$rt -eq 0

# the browser console (frontend/): a clean install from package-lock.json, then the build
# (API types checked against frontend/openapi.json, type check, bundle, gzipped size printed)
frontend:
	@command -v $(NPM) >/dev/null || { echo "make frontend needs Node.js >= 20.19 and npm"; exit 1; }
	cd frontend && $(NPM) ci --no-audit --no-fund && $(NPM) run build

frontend/dist/index.html: $(FRONTEND_SOURCES)
	$(MAKE) frontend

# build the console, then its unit tests (vitest); the browser tests (tests/e2e) run in `make test`
test-frontend: frontend chromium
	cd frontend && $(NPM) test

# the API tests run against PostgreSQL too (127.0.0.1:5432, trust auth, database "test"):
# start the machine's cluster when it is down (a no-op where it runs or is not installed)
postgres:
	@pg_isready -q -h 127.0.0.1 -p 5432 2>/dev/null || { \
	  command -v pg_ctlcluster >/dev/null && ls /etc/postgresql >/dev/null 2>&1 && \
	  pg_ctlcluster --skip-systemctl-redirect $$(ls /etc/postgresql) main start || true; }

# Debian's Chromium for the browser tests (a project install step: never `playwright install`)
chromium:
	@test -x $(CHROMIUM) || { apt-get update && apt-get install -y chromium; }

# the live stream's broker for the tests (tests/integration/test_live_broker.py starts its own
# on a free loopback port): Debian's nats-server
nats:
	@test -x $(NATS_SERVER) || { apt-get update && apt-get install -y nats-server; }

# after a backend API change: dump the OpenAPI schema and regenerate the frontend's types
openapi: $(STAMP)
	$(BIN)/python scripts/dump_openapi.py
	cd frontend && $(NPM) run gen:api

# then the live fan-out (tests/benchmarks/live_fanout_bench.py): 20/100/500 viewers of a live
# HILS run, embedded JSON and binary, and through NATS (/usr/sbin/nats-server) + two gateways
bench: $(STAMP) frontend/dist/index.html chromium nats compile
	$(BIN)/python -m tests.benchmarks.run_all
	$(BIN)/python -m tests.benchmarks.field_import_bench
	@# calibration: one least-squares iteration (base point + a 3-column Jacobian) on 1 and 2 Dask workers
	$(BIN)/python -m tests.benchmarks.calibration_bench
	$(BIN)/python -m tests.benchmarks.live_fanout_bench

lint: $(STAMP)
	$(BIN)/ruff check backend tests
	$(BIN)/ruff format --check backend tests
	$(BIN)/mypy backend/hils
	$(BIN)/vulture  # dead code: [tool.vulture] in pyproject.toml, vulture_whitelist.py
	@# the layering rule over every import statement (docs/architecture.md): parses, runs nothing
	$(BIN)/python -m pytest -q -p no:cacheprovider tests/unit/test_layers.py

clean:
	rm -rf $(VENV) .cache .pytest_cache frontend/node_modules frontend/dist
