"""Run and serve: ``hils run`` (a campaign headless), ``hils compile`` (the numba cache) and
``hils serve`` (the console). Bad arguments: one ``error:`` line, exit code 2 (``group``)."""

from __future__ import annotations

import logging
import signal
import sys
import time
from pathlib import Path
from typing import Any

import click

from .group import Seconds, bad, main

MAX_RUN_WALL_S = 7 * 24 * 3600.0  # --duration of ``hils run``: a week of wall time at most


@main.command("run")
@click.argument("campaign_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="run directory (default: data/runs/<run id>)",
)
@click.option(
    "--duration",
    "duration_s",
    type=Seconds(0.0, MAX_RUN_WALL_S),
    default=None,
    help="stop the run after this wall time [s], > 0 [default: the whole campaign]",
)
def run_campaign(campaign_file: Path, out_dir: Path | None, duration_s: float | None) -> None:
    """Run a campaign headless (HILS or simulation) and write its run directory."""
    import json

    from ..realtime.campaign import CampaignError, check_campaign, load_campaign
    from ..realtime.session import RunSession, new_run_id

    try:
        c = load_campaign(campaign_file)
        check_campaign(c)
    except CampaignError as exc:
        raise bad("CAMPAIGN_FILE", f"{campaign_file}: {exc}") from exc
    run_id = new_run_id()
    run_dir = out_dir or Path("data") / "runs" / run_id
    click.echo(f"run {run_id}: campaign {c.name} ({c.mode}) -> {run_dir}")
    session = RunSession(c, run_dir, run_id=run_id)
    t0 = time.monotonic()
    try:
        session.start()
        rec = session.wait(timeout_s=duration_s)
    except KeyboardInterrupt:
        session.stop()
        rec = session.wait()
    stats = rec.get("statistics", {})
    click.echo(f"status {rec['status']}: {rec['cause']}  ({time.monotonic() - t0:.1f} s wall)")
    for key in ("rows", "plant_time_s", "periods", "missed_periods"):
        if key in stats:
            click.echo(f"  {key:32s} {stats[key]}")
    for key in ("lateness_us", "step_time_us", "can_round_trip_us"):
        h = stats.get(key)
        if h:
            click.echo(
                f"  {key:32s} p50 {h.get('p50_us')}  p99 {h.get('p99_us')}  max {h.get('max_us')}"
            )
    if rec.get("first_trip"):
        click.echo("  first trip: " + json.dumps(rec["first_trip"]))
    click.echo(f"record: {run_dir / 'run.json'}")
    if rec["status"] not in ("completed", "stopped"):
        sys.exit(1)


@main.command("compile")
@click.option(
    "--models-dir",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
    default=None,
    help="models directory [default: the shipped models]",
)
def compile_kernels(models_dir: Path | None) -> None:
    """Compile the solver's kernels into the numba cache (make run and make test do it first:
    a cold cache takes a minute or more, a warm one loads in seconds)."""
    from ..warm_up import warm_up

    warm_up(models_dir, echo=click.echo)


@main.command("serve")
@click.option("--host", default=None, help="address to bind [default: HILS_HOST or 127.0.0.1]")
@click.option(
    "--port",
    type=click.IntRange(1, 65535),
    default=None,
    help="TCP port, 1..65535 [default: HILS_PORT or 8000]",
)
def serve(host: str | None, port: int | None) -> None:
    """The console: REST, live stream and 3D view (one uvicorn worker; settings: HILS_*)."""
    import ipaddress

    import uvicorn

    from hils.app.core.settings import get_settings

    from ..app.main import create_app

    settings = get_settings()
    update = {k: v for k, v in (("host", host), ("port", port)) if v is not None}
    settings = settings.model_copy(update=update)
    try:
        loopback = ipaddress.ip_address(settings.host).is_loopback
    except ValueError:
        loopback = settings.host == "localhost"
    if not loopback:
        click.echo(f"warning: binding {settings.host}, reachable beyond this machine", err=True)
    click.echo(f"hils console: http://{settings.host}:{settings.port}/  (API docs at /docs)")
    from hils.app.live.feed_secret import remove_feed_secret, write_feed_secret

    from .live import start_gateways, stop_gateways

    # the embedded live feed's per-start token, for the gateways this server starts
    feed_secret = write_feed_secret() if settings.live_feed_secret_file is None else None
    if feed_secret is not None:
        settings = settings.model_copy(update={"live_feed_secret_file": feed_secret})
        click.echo(f"live feed token: {feed_secret} (hils live gateway --feed-secret-file)")
    # one worker: the run manager, the bench and the 3D scene live in this one process
    config = uvicorn.Config(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        workers=1,
        log_level=settings.log_level,
        ws_per_message_deflate=False,  # a deflate per viewer and message: not for 30 Hz frames
    )
    for name in ("uvicorn.error", "uvicorn.access"):  # after uvicorn configured its logging
        logging.getLogger(name).addFilter(_redact_tokens)
    assert settings.live_feed_secret_file is not None
    gateways = start_gateways(settings, settings.live_feed_secret_file)

    def clean_up() -> None:
        stop_gateways(gateways)
        if feed_secret is not None:
            remove_feed_secret(feed_secret)

    def clean_up_and_die(signum: int, _frame: Any) -> None:
        # uvicorn re-raises the SIGTERM/SIGINT it caught after its shutdown, to this handler
        clean_up()
        signal.signal(signum, signal.SIG_DFL)
        signal.raise_signal(signum)

    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, clean_up_and_die)
    try:
        uvicorn.Server(config).run()
    finally:
        clean_up()


def _redact_tokens(record: logging.LogRecord) -> bool:
    """Log filter on a ``logging.LogRecord``: a WebSocket URL's ``?token=...`` is logged as
    ``token=***``."""
    import re

    token_in_url = re.compile(r"(token=)[^&\s\"']+")  # re caches the compiled pattern

    def redact(a: object) -> object:
        return token_in_url.sub(r"\1***", a) if isinstance(a, str) else a

    if isinstance(record.args, tuple):
        record.args = tuple(redact(a) for a in record.args)
    elif isinstance(record.args, dict):
        record.args = {k: redact(v) for k, v in record.args.items()}
    if isinstance(record.msg, str):
        record.msg = token_in_url.sub(r"\1***", record.msg)
    return True
