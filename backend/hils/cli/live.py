"""``hils live gateway``: a live gateway process (``hils.app.live.gateway``), and the gateways
``hils serve`` starts itself (``start_gateways``: ``HILS_LIVE_GATEWAYS`` children that die with
the server). Bad arguments: one ``error:`` line naming the option, exit code 2 (``group``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import click

from .group import PORT, Seconds, bad, main

PR_SET_PDEATHSIG = 1


@main.group()
def live() -> None:
    """The live stream: gateway processes that serve /api/live for the console."""


def _default_off_cpu() -> int:
    """The worker CPU of the default bench (the gateway keeps off it); -1: none."""
    try:
        from hils.bench.settings import load_bench

        return int(load_bench("virtual-bench").realtime.worker_cpu)
    except Exception:  # no models directory here (a gateway container): no pinning
        return -1


@live.command("gateway")
@click.option(
    "--console",
    "console_url",
    default="http://127.0.0.1:8000",
    show_default=True,
    help="the console's URL (tokens are checked against its /api/auth/me)",
)
@click.option(
    "--broker",
    default="",
    help="nats://[user:pass@]host:port of the live broker; unset: the console's embedded feed",
)
@click.option(
    "--subject-prefix", default="hils.live", show_default=True, help="NATS subject prefix"
)
@click.option(
    "--feed-secret-file",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="the embedded feed's token file (hils serve writes it); needed without --broker",
)
@click.option("--host", default="127.0.0.1", show_default=True, help="address to bind")
@click.option("--port", type=PORT, default=8101, show_default=True, help="TCP port, 0: any")
@click.option("--name", default="gateway-1", show_default=True, help="name in its health")
@click.option(
    "--allow-origin",
    "allow_origins",
    multiple=True,
    help="a browser origin allowed to connect (repeat); default: the console's URL",
)
@click.option(
    "--off-cpu",
    type=int,
    default=None,
    help="a CPU to keep off (the HILS worker's); default: the virtual bench's worker_cpu",
)
@click.option(
    "--recheck-s",
    type=Seconds(0.0, 3600.0),
    default=60.0,
    show_default=True,
    help="a connected viewer's token is checked against the console again this often [s]",
)
def gateway(
    console_url: str,
    broker: str,
    subject_prefix: str,
    feed_secret_file: Path | None,
    host: str,
    port: int,
    name: str,
    allow_origins: tuple[str, ...],
    off_cpu: int | None,
    recheck_s: float,
) -> None:
    """Serve /api/live (the console's protocol and login) from the publisher's ticks."""
    import asyncio
    import logging

    from hils.app.live.feed_secret import read_feed_token
    from hils.app.live.gateway import GatewayConfig, run_gateway
    from hils.timing.clock import keep_off_cpu

    if broker and not broker.startswith(("nats://", "tls://")):
        raise bad("--broker", f"must be a nats://host:port URL (got {broker!r})")
    if not broker and feed_secret_file is None:
        raise bad("--feed-secret-file", "needed without --broker (the embedded feed's token)")
    try:
        token = read_feed_token(feed_secret_file)
    except (OSError, ValueError) as exc:
        raise bad("--feed-secret-file", str(exc)) from None
    keep_off_cpu(_default_off_cpu() if off_cpu is None else off_cpu)  # before any thread
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s: %(message)s")
    config = GatewayConfig(
        console_url=console_url,
        broker_url=broker,
        subject_prefix=subject_prefix,
        feed_token=token,
        host=host,
        port=port,
        name=name,
        allowed_origins=list(allow_origins),
        recheck_s=recheck_s,
    )
    try:
        asyncio.run(run_gateway(config, ready=lambda line: click.echo(line)))
    except PermissionError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(1)
    except OSError as exc:
        raise bad("--port", f"cannot listen on {host}:{port}: {exc}") from None


# ---------------------------------------------------------------------------- hils serve's
def _die_with_parent() -> None:
    """In the gateway child before exec: SIGTERM when the server dies (even by SIGKILL)."""
    import ctypes

    ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def start_gateways(settings: Any, feed_secret: Path) -> list[subprocess.Popen[bytes]]:
    """``settings.live_gateways`` gateway children of ``hils serve`` on loopback ports
    ``live_gateway_port`` + i, fed by the embedded feed (or the broker when one is set)."""
    from hils.app.live.endpoints import gateway_name, gateway_ports

    console = f"http://127.0.0.1:{settings.port}"
    procs = []
    for i, port in enumerate(gateway_ports(settings)):
        args = [
            sys.executable,
            "-m",
            "hils.cli",
            "live",
            "gateway",
            "--console",
            console,
            "--host",
            settings.host,
            "--port",
            str(port),
            "--name",
            gateway_name(i),
            "--allow-origin",
            f"http://{settings.host}:{settings.port}",
            "--allow-origin",
            f"http://localhost:{settings.port}",
        ]
        for origin in (o.strip() for o in settings.allowed_origins.split(",")):
            if origin:
                args += ["--allow-origin", origin]
        if settings.live_broker:
            args += ["--broker", settings.live_broker]
            args += ["--subject-prefix", settings.live_subject_prefix]
        else:
            args += ["--feed-secret-file", str(feed_secret)]
        procs.append(subprocess.Popen(args, preexec_fn=_die_with_parent, env=dict(os.environ)))
    return procs


def stop_gateways(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
