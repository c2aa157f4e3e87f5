"""The FastAPI application: ``create_app(settings) -> FastAPI``.

The lifespan applies the Alembic migrations, seeds the first start (admin, demo campaigns),
marks runs left unfinished by a previous server as aborted (and studies and calibrations as
interrupted), then starts the run manager (``hils.app.runs.run_manager.RunManager``), the study
manager (``hils.app.studies.study_manager.StudyManager``) and the calibration manager
(``hils.app.calibrations.calibration_manager.CalibrationManager``), both cancelled first at
shutdown, and the 3D scene
(``hils.app.scene.scene.SceneService``), which follows live runs. At shutdown the runs are
stopped first (a HILS run's torque ramps to zero), then the scene. ``app.state`` holds
``settings``, ``engine``, ``session_factory``, ``run_manager``, ``study_manager``,
``calibration_manager`` and ``scene``. Routers come from
``hils.app.routes.ROUTERS``; the 3D view's client and relay are mounted at /viser
(``hils.app.scene.viser_relay``); the built frontend (``settings.frontend_dir``) is served at /
when it exists.

Web hardening, outermost first: ``SecurityHeaders`` (CSP, frame options, nosniff, referrer and
opener policies on every response, 500s included), ``OriginCheck`` (cookie-authenticated
unsafe requests and WebSockets from another origin: 403 / close 4403), ``BodyLimit``
(``max_body_bytes``: 413). ``app.state.login_throttle`` is the login's ``LoginThrottle``;
``PasswordHashingBusy`` is answered 503 with ``Retry-After``.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy import select
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import Scope

from hils import __version__
from hils.app.core import audit
from hils.app.core.body_limit import BodyLimit
from hils.app.core.db import create_db_engine, make_session_factory, run_migrations
from hils.app.core.deps import user_from_token
from hils.app.core.errors import install_exception_handlers
from hils.app.core.login_throttle import LoginThrottle
from hils.app.core.origin_check import OriginCheck
from hils.app.core.security import PasswordHashingBusy, configure_password_hashing
from hils.app.core.security_headers import (
    SecurityHeaders,
    console_csp_connecting_to,
    viser_csp_for,
)
from hils.app.core.seed import seed
from hils.app.core.settings import Settings, get_settings
from hils.app.core.tables import Run, User, utc_now
from hils.app.live.endpoints import gateway_csp_sources
from hils.app.live.feed_secret import read_feed_token

from .calibrations import calibration_table  # noqa: F401 (its table in Base.metadata)
from .schemas import live as live_schemas

log = logging.getLogger("hils.app")


class SPAStaticFiles(StaticFiles):
    """Static files with the single-page-app fallback: an unknown path without a file suffix
    (a client-side route such as /runs/42) gets index.html."""

    async def get_response(self, path: str, scope: Scope) -> Any:
        try:
            return await super().get_response(path, scope)
        except StarletteHTTPException as exc:
            last = path.rsplit("/", 1)[-1]
            if exc.status_code != 404 or "." in last or path.startswith("api"):
                raise
            return await super().get_response("index.html", scope)


def recover_stale_runs(session_factory: Any, models_dir: Any = None) -> int:
    """Runs whose row is not final (the previous server died): finalize their directories
    (``recover_stale_run``) and mark them as their record says (aborted); a recovered run of a
    test campaign is then judged like any other (``judge_recovered``). Returns how many."""
    from hils.realtime.run_record import FINAL_STATUSES

    with session_factory() as db:
        stale = list(db.scalars(select(Run).where(Run.status.not_in(FINAL_STATUSES))))
        if not stale:
            return 0
        from hils.app.runs.run_store import apply_final_record
        from hils.realtime.run_record import read_record
        from hils.realtime.run_recovery import recover_stale_run

        for run in stale:
            try:
                rec = recover_stale_run(run.run_dir) or read_record(run.run_dir)
            except (OSError, ValueError) as exc:
                log.warning("run %s: cannot read its record: %s", run.id, exc)
                rec = {}
            if rec.get("status") in FINAL_STATUSES:
                # the worker's journal: its events, first trip and statistics are the run's
                apply_final_record(db, run, rec)
            else:
                run.status = "aborted"
                run.cause = rec.get("cause") or ""
            run.cause = run.cause or "server stopped during the run (recovered at restart)"
            run.ended_at = run.ended_at or utc_now()
            audit.record(db, None, "run.recover", f"run:{run.id}", {"status": run.status})
        db.commit()
        tests = [(r.id, r.document, r.run_dir) for r in stale]
    for run_id, document, run_dir in tests:
        judge_recovered(session_factory, run_id, document, run_dir, models_dir)
    return len(stale)


def judge_recovered(
    session_factory: Any, run_id: str, document: Any, run_dir: str, models_dir: Any
) -> None:
    """The verdict of a recovered run of a test campaign (its trace as far as it got: the steps
    it never reached are errors), stored as the run manager stores one; other runs: nothing."""
    from pathlib import Path

    from hils.app.runs import run_results
    from hils.app.runs.run_judging import judge_finished_run
    from hils.realtime.campaign import CampaignError, parse_campaign

    try:
        c = parse_campaign(document)
    except CampaignError:
        return
    if not c.is_test:
        return
    log.info("run %s: judging the recovered test run", run_id)
    md = Path(models_dir) if models_dir else None
    j = judge_finished_run(
        c, Path(run_dir), md, lambda rid: run_results.run_dir_of(session_factory, rid)
    )
    run_results.write_verdict(session_factory, run_id, j.verdict, j.message, j.result)


def recover_stale_studies(session_factory: Any) -> int:
    """Studies a previous server left running or cancelling: ``interrupted`` (audited)."""
    from hils.app.studies import study_store

    with session_factory() as db:
        ids = study_store.mark_interrupted(db)
        for i in ids:
            audit.record(db, None, "study.recover", f"study:{i}", {"state": "interrupted"})
        db.commit()
    return len(ids)


def recover_stale_calibrations(session_factory: Any) -> int:
    """Calibrations a previous server left queued or running: ``interrupted`` (audited)."""
    from hils.app.calibrations import calibration_store

    with session_factory() as db:
        ids = calibration_store.mark_interrupted(db)
        for i in ids:
            audit.record(
                db, None, "calibration.recover", f"calibration:{i}", {"status": "interrupted"}
            )
        db.commit()
    return len(ids)


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    settings: Settings = app.state.settings
    engine = create_db_engine(settings.database_url)
    run_migrations(settings.database_url, engine)
    session_factory = make_session_factory(engine)
    app.state.engine, app.state.session_factory = engine, session_factory
    app.state.run_manager = app.state.scene = app.state.study_manager = None
    app.state.calibration_manager = None
    settings.runs_dir.mkdir(parents=True, exist_ok=True)
    with session_factory() as db:
        seed(db, settings)
    recover_stale_runs(session_factory, settings.models_dir)
    recover_stale_studies(session_factory)
    recover_stale_calibrations(session_factory)
    from hils.app.calibrations.calibration_manager import CalibrationManager, HilsBlockers
    from hils.app.runs.run_manager import RunManager
    from hils.app.scene.scene import SceneService
    from hils.app.studies.study_manager import StudyManager

    try:
        manager = RunManager(settings, session_factory)
        await manager.start()
        app.state.run_manager = manager
        studies = StudyManager(settings, session_factory, manager)
        app.state.study_manager = studies
        calibrations = CalibrationManager(settings, session_factory, manager, studies)
        app.state.calibration_manager = calibrations
        studies.calibrations = calibrations  # one at a time on the study engine's cluster
        # a HILS start is refused while a study or a calibration has the CPUs
        manager.studies = HilsBlockers(studies, calibrations)
        scene = SceneService(settings)
        scene.start()
        app.state.scene = scene
        manager.scene = scene  # the 3D view follows live runs
        yield
    finally:
        if app.state.calibration_manager is not None:
            try:
                await asyncio.to_thread(app.state.calibration_manager.stop)
            except Exception:
                log.exception("calibration manager stop failed")
        if app.state.study_manager is not None:
            try:  # cancelled; its stored points remain (a later run resumes them)
                await asyncio.to_thread(app.state.study_manager.stop)
            except Exception:
                log.exception("study manager stop failed")
        # runs first: a HILS run's torque ramps to zero before anything else goes down
        if app.state.run_manager is not None:
            try:
                await app.state.run_manager.stop()
            except Exception:
                log.exception("run manager stop failed")
        if app.state.scene is not None:
            try:
                app.state.scene.stop()
            except Exception:
                log.exception("scene stop failed")
        engine.dispose()


def _mount_viser(app: FastAPI) -> None:
    """The 3D view's client at /viser/ and its WebSocket relay at /viser, behind the login."""
    from hils.app.scene.viser_relay import mount_viser

    def authenticate(token: str | None) -> User | None:
        with app.state.session_factory() as db:
            return user_from_token(db, token)

    mount_viser(app, None, authenticate)


async def _hashing_busy(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, PasswordHashingBusy)
    retry = str(exc.retry_after_s)
    return JSONResponse(
        {"detail": f"too many password checks at once: try again in {retry} s"},
        status_code=503,
        headers={"Retry-After": retry},
    )


def _harden(app: FastAPI, settings: Settings) -> None:
    """The middleware of the module doc, and the login's throttle."""
    from hils.app.scene.viser_relay import CLIENT_BUILD

    app.state.login_throttle = LoginThrottle(
        free_attempts=settings.login_free_attempts,
        base_delay_s=settings.login_backoff_base_s,
        max_delay_s=settings.login_backoff_max_s,
        forget_after_s=settings.login_forget_after_s,
    )
    app.add_exception_handler(PasswordHashingBusy, _hashing_busy)
    app.add_middleware(
        BodyLimit,
        max_bytes=settings.max_body_bytes,
        # a measured log's upload, that path only (its /preview and /save are JSON)
        exact_paths={"/api/cycle-imports": settings.max_import_bytes},
    )
    app.add_middleware(OriginCheck, allowed_origins=settings.allowed_origins)
    # outside Starlette's ServerErrorMiddleware (which add_middleware cannot wrap), so that a
    # 500 carries the headers too; Starlette builds the stack on the first request
    viser_policy = viser_csp_for(CLIENT_BUILD / "index.html")
    console_policy = console_csp_connecting_to(gateway_csp_sources(settings))
    build_stack = app.build_middleware_stack

    def build_with_headers() -> Any:
        return SecurityHeaders(
            build_stack(), console_csp=console_policy, viser_csp_value=viser_policy
        )

    app.build_middleware_stack = build_with_headers  # type: ignore[method-assign]


def create_app(settings: Settings | None = None) -> FastAPI:
    """The console application for ``settings`` (default: from the environment)."""
    from .routes import ROUTERS

    settings = settings or get_settings()
    app = FastAPI(
        title="HILS console",
        version=__version__,
        description="Excavator swing-motor HILS: campaigns, runs, live data, users. "
        "Log in with POST /api/auth/login, then send `Authorization: Bearer <token>`.",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.live_feed_token = read_feed_token(settings.live_feed_secret_file)
    configure_password_hashing(
        settings.password_hash_time_cost,
        settings.password_hash_memory_kib,
        settings.password_hash_concurrency,
        settings.password_hash_wait_s,
    )
    install_exception_handlers(app)
    _harden(app, settings)
    for router in ROUTERS:
        app.include_router(router)
    _mount_viser(app)
    _document_live_messages(app)
    if settings.frontend_dir.is_dir() and (settings.frontend_dir / "index.html").is_file():
        app.mount("/", SPAStaticFiles(directory=settings.frontend_dir, html=True), name="frontend")
    return app


def _document_live_messages(app: FastAPI) -> None:
    """The live WebSocket's messages (``schemas.live``) in the OpenAPI document's
    ``components.schemas``: the socket is no REST path, but its types are generated from the
    same document as the rest of the frontend's."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = build()
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        for name, definition in live_schemas.openapi_components().items():
            if components.get(name, definition) != definition:
                raise RuntimeError(f"OpenAPI component {name} is declared twice, differently")
            components[name] = definition
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
