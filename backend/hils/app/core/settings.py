"""The console's settings, read in one place: environment variables with the prefix ``HILS_``.

``HILS_DATABASE_URL``, ``HILS_DATA_DIR``, ``HILS_RUNS_DIR``, ``HILS_TOKEN_LIFETIME_S``,
``HILS_ADMIN_PASSWORD``, ``HILS_HOST``, ``HILS_PORT``, ``HILS_VISER_PORT``, ``HILS_MODELS_DIR``,
``HILS_FRONTEND_DIR``, ``HILS_ALLOWED_ORIGINS``, ``HILS_MAX_BODY_BYTES``, ``HILS_MAX_IMPORT_BYTES``,
``HILS_LOGIN_FREE_ATTEMPTS``, ``HILS_LOGIN_BACKOFF_BASE_S``, ``HILS_LOGIN_BACKOFF_MAX_S``,
``HILS_DASK_SCHEDULER``, ``HILS_STUDY_WORKERS``, ``HILS_STUDIES_MODELS_PATH``, ... (the
fields below). Tests build ``Settings(...)`` with keyword
arguments instead; nothing else in ``hils.app`` reads the environment.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

REPO_ROOT = Path(__file__).resolve().parents[4]
DEFAULT_MODELS_DIR = REPO_ROOT / "models"
DEFAULT_FRONTEND_DIR = REPO_ROOT / "frontend" / "dist"
TWELVE_HOURS_S = 12 * 3600


class Settings(BaseSettings):
    """Every setting of ``hils serve``; the defaults are the embedded, single-machine console."""

    model_config = SettingsConfigDict(env_prefix="HILS_", extra="ignore")

    database_url: str = Field(
        "",
        description="SQLAlchemy URL; unset: SQLite at <data_dir>/hils.db (WAL). PostgreSQL: "
        "postgresql+psycopg://user:password@host:5432/db",
    )
    data_dir: Path = Field(Path("data"), description="database (SQLite) and run data")
    runs_dir: Path = Field(Path("data/runs"), description="run directories; unset: <data_dir>/runs")
    token_lifetime_s: int = Field(TWELVE_HOURS_S, ge=60, le=30 * 24 * 3600)
    admin_password: SecretStr | None = Field(
        None, description="password of the seeded 'admin' account; unset: generated and printed"
    )
    host: str = Field("127.0.0.1", description="address uvicorn binds (loopback by default)")
    port: int = Field(8000, ge=0, le=65535)
    viser_port: int = Field(8081, ge=0, le=65535, description="3D scene, on 127.0.0.1; 0: any")
    models_dir: Path = Field(DEFAULT_MODELS_DIR, description="machines, cycles, benches")
    frontend_dir: Path = Field(DEFAULT_FRONTEND_DIR, description="built frontend, served at /")
    bench_can_port: int | None = Field(
        None,
        ge=1,
        le=65535,
        description="a virtual bench already listening on 127.0.0.1:<port> (docker-compose's "
        "virtual-bench service); unset: the console starts one on demand",
    )
    bench_control_port: int | None = Field(
        None, ge=1, le=65535, description="control port of that bench (with bench_can_port)"
    )
    bench_credentials_file: Path | None = Field(
        None,
        description="that bench's per-start secret file (mode 0600, on a volume both share; "
        "with bench_can_port)",
    )
    seed_demo_campaigns: bool = Field(True, description="seed models/campaigns/*.toml if empty")
    cookie_secure: bool = Field(False, description="mark the session cookie Secure (behind TLS)")
    log_level: str = Field("info")
    password_hash_time_cost: int = Field(3, ge=1, le=20, description="argon2 passes")
    password_hash_memory_kib: int = Field(
        65536,
        ge=32,  # argon2 needs 8 KiB per lane, argon2-cffi hashes with 4 lanes
        le=4 * 1024 * 1024,
        description="argon2 memory per hash, KiB (at least 32: 8 per lane, 4 lanes)",
    )
    # web hardening (hils.app.core.origin_check, body_limit, login_throttle, security)
    allowed_origins: str = Field(
        "",
        description="origins (scheme://host[:port], comma separated) besides the console's own "
        "that may send cookie-authenticated POST/PUT/PATCH/DELETE and WebSockets, e.g. a "
        "reverse proxy's public https://hils.example.org",
    )
    max_body_bytes: int = Field(
        1024 * 1024, ge=1024, le=1024**3, description="largest request body [bytes] (413 above)"
    )
    max_import_bytes: int = Field(
        512 * 1024 * 1024,
        ge=1024,
        le=64 * 1024**3,
        description="largest measured log uploaded for import, POST /api/cycle-imports [bytes]",
    )
    login_free_attempts: int = Field(
        5, ge=1, le=1000, description="login attempts per account and per client before backoff"
    )
    login_backoff_base_s: float = Field(
        1.0, gt=0, le=3600, description="lock after the first attempt past the free ones [s]"
    )
    login_backoff_max_s: float = Field(
        60.0, gt=0, le=24 * 3600, description="cap of the doubling login lock [s]"
    )
    login_forget_after_s: float = Field(
        900.0, gt=0, le=7 * 24 * 3600, description="attempt counts forgotten after this idle [s]"
    )
    login_audit_window_s: float = Field(
        900.0,
        gt=0,
        le=7 * 24 * 3600,
        description="failed logins of one account from one client within this window share "
        "one audit row (count, first/last time) [s]",
    )
    password_hash_concurrency: int = Field(
        2, ge=1, le=64, description="password hashes computed at once (argon2: memory each)"
    )
    password_hash_wait_s: float = Field(
        1.0, ge=0, le=60, description="wait for a hashing slot before answering 503 [s]"
    )

    # studies (hils.app.studies): parameter sweeps run on Dask distributed
    dask_scheduler: str | None = Field(
        None,
        description="address of an existing Dask scheduler (tcp://host:8786) the studies run "
        "on; unset: an embedded LocalCluster per study run (and no HILS run meanwhile)",
    )
    study_workers: int | None = Field(
        None, ge=1, le=1024, description="worker processes of the embedded cluster; unset: all CPUs"
    )
    studies_models_path: Path | None = Field(
        None,
        description="a models directory every Dask worker reads (a shared path); unset: the "
        "model files travel with the study",
    )
    studies_dir: Path = Field(
        Path("data/studies"), description="study results (Parquet); unset: <data_dir>/studies"
    )

    # live stream (hils.app.live): broker, gateway processes, where viewers connect
    live_broker: str = Field(
        "",
        description="'' (embedded: nothing to install) or nats://[user:pass@]host:port: the "
        "live publisher publishes to NATS and gateway processes subscribe",
    )
    live_subject_prefix: str = Field(
        "hils.live",
        pattern=r"^[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*$",
        description="NATS subjects <prefix>.tick (binary frames), .control and .state (JSON)",
    )
    live_gateways: int = Field(
        0, ge=0, le=64, description="live gateway processes hils serve starts itself"
    )
    live_gateway_port: int = Field(
        8101, ge=1, le=65535, description="port of the first of them, then +1 each"
    )
    live_gateway_urls: str = Field(
        "",
        description="public ws:// URLs (comma separated) GET /api/live/endpoints announces; "
        "unset: derived from the request's host and the ports of the gateways hils serve started",
    )
    live_feed_secret_file: Path | None = Field(
        None,
        description="the embedded feed's per-start token (mode 0600; hils serve writes it): "
        "local gateways read /api/live/feed with it; unset: no feed",
    )

    @field_validator("live_broker")
    @classmethod
    def _broker(cls, value: str) -> str:
        if value and not value.startswith(("nats://", "tls://")):
            raise ValueError("live_broker must be empty or a nats://[user:pass@]host:port URL")
        return value

    @field_validator("allowed_origins")
    @classmethod
    def _origins(cls, value: str) -> str:
        from hils.app.core.origin_check import parse_allowed_origins

        parse_allowed_origins(value)  # ValueError names the bad entry
        return value

    @model_validator(mode="after")
    def _derive_paths(self) -> Settings:
        """Unset ``database_url``/``runs_dir`` follow ``data_dir``, so one variable moves both."""
        if not self.database_url:
            self.database_url = f"sqlite:///{self.data_dir / 'hils.db'}"
        if "runs_dir" not in self.model_fields_set:
            self.runs_dir = self.data_dir / "runs"
        if "studies_dir" not in self.model_fields_set:
            self.studies_dir = self.data_dir / "studies"
        if self.login_backoff_max_s < self.login_backoff_base_s:
            raise ValueError("login_backoff_max_s must be at least login_backoff_base_s")
        return self


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The settings from the environment (read once per process)."""
    return Settings()
