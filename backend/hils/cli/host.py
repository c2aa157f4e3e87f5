"""The bench and the real-time host: ``hils bench virtual`` (the virtual bench process) and
``hils rt check`` (the host check before a run). Bad arguments: one ``error:`` line naming the
option, exit code 2 (``group``)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import click

from ..physics.errors import ModelFileError
from .group import PORT, bad, main


@main.group()
def bench() -> None:
    """Bench processes: the virtual bench."""


@bench.command("virtual")
@click.option(
    "--bench",
    "bench_name",
    default="virtual-bench",
    show_default=True,
    help="bench settings: models/benches/<name>.toml (or a path)",
)
@click.option(
    "--machine",
    default="excavator-20t",
    show_default=True,
    help="machine whose [motor] and [inverter] the bench plays",
)
@click.option("--host", default="127.0.0.1", show_default=True, help="loopback address to bind")
@click.option(
    "--port",
    type=PORT,
    default=0,
    show_default=True,
    help="socketcand port of the bench bus, 0..65535 (0: any free port)",
)
@click.option(
    "--control-port",
    type=PORT,
    default=0,
    show_default=True,
    help="fault-injection control port, 0..65535 (0: any free port)",
)
@click.option(
    "--fault",
    "faults",
    multiple=True,
    help="scheduled fault KIND[=VALUE]@T_S, T_S from the first enable (repeatable)",
)
@click.option(
    "--realtime/--no-realtime",
    default=True,
    show_default=True,
    help="SCHED_FIFO at the bench file's bench_fifo_priority while a run needs the bench, and "
    "a frozen GC, where the OS permits",
)
@click.option(
    "--secret-file",
    type=click.Path(dir_okay=False),
    default=None,
    help="per-start secret file (mode 0600) with the hub and control tokens, written with new "
    "tokens when it does not exist; default: a new one in a private temp directory, its path "
    "printed in the announce line",
)
def bench_virtual(
    bench_name: str,
    machine: str,
    host: str,
    port: int,
    control_port: int,
    faults: tuple[str, ...],
    realtime: bool,
    secret_file: str | None,
) -> None:
    """Run the virtual bench (inverter, motor, dynamometer, sensors) until SIGTERM/SIGINT."""
    from ..bench.faults import parse_fault_spec
    from ..bench.serve_virtual import serve_virtual_bench
    from ..bench.settings import load_bench
    from ..bench.socketcand_server import check_loopback
    from ..model_names import list_machines, unknown_name
    from ..physics.model.machine import resolve_machine

    # each option checked here, so that the error names it (before anything is compiled)
    for option, check in (
        ("--host", lambda: check_loopback(host)),
        ("--bench", lambda: load_bench(bench_name)),
        *(("--fault", lambda spec=spec: parse_fault_spec(spec)) for spec in faults),
    ):
        try:
            check()
        except (ValueError, ModelFileError, FileNotFoundError) as exc:
            raise bad(option, str(exc)) from exc
    if not resolve_machine(machine).is_file():
        raise bad("--machine", unknown_name("machine", machine, list_machines()))
    try:
        code = serve_virtual_bench(
            bench_name,
            machine,
            host,
            port,
            control_port,
            faults,
            realtime=realtime,
            secret_file=secret_file,
        )
    except (ValueError, ModelFileError) as exc:  # a bad bench, machine, host or --fault
        raise click.UsageError(str(exc)) from exc
    raise SystemExit(code)


@main.group("rt")
def rt() -> None:
    """The real-time host: check it before a run."""


def _rt_progress(total_s: float) -> tuple[Callable[[float, float], None], bool]:
    """Progress on stderr: one rewritten line on a terminal, a line every 5 s otherwise."""
    tty = sys.stderr.isatty()
    shown = {"s": -1.0}

    def progress(measured_s: float, _total_s: float) -> None:
        if tty:
            click.echo(f"\r  measured {measured_s:4.0f} of {total_s:g} s", err=True, nl=False)
        elif shown["s"] < 0 or measured_s - shown["s"] >= 5.0 or measured_s >= total_s:
            click.echo(f"  measured {measured_s:.0f} of {total_s:g} s", err=True)
            shown["s"] = measured_s

    return progress, tty


@rt.command("check")
@click.option("--cpu", type=int, default=None, help="the worker's CPU [default: 1, or --bench's]")
@click.option(
    "--priority",
    "fifo_priority",
    type=int,
    default=None,
    help="the worker's SCHED_FIFO priority, 1..99 [default: 80, or --bench's]",
)
@click.option(
    "--duration",
    "duration_s",
    type=float,
    default=30.0,
    show_default=True,
    help="latency measurement [s], 1..3600",
)
@click.option(
    "--bench",
    "bench_name",
    default=None,
    help="take --cpu/--priority from this bench file's [realtime] (models/benches/<name>.toml)",
)
@click.option("--json", "as_json", is_flag=True, help="print the report as JSON")
@click.option(
    "--report",
    "report_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="save the report here [default: ~/.cache/hils/host-check.json, what runs reuse]",
)
def rt_check(
    cpu: int | None,
    fifo_priority: int | None,
    duration_s: float,
    bench_name: str | None,
    as_json: bool,
    report_path: Path | None,
) -> None:
    """Check this host for the 1 kHz worker: kernel, isolation, interrupts, permissions, and a
    measured latency histogram of an empty SCHED_FIFO loop on the worker's CPU. Exit code 0
    when it passes, 1 when an item is a problem, 2 for bad arguments."""
    import json
    import os

    from ..timing.host_check import (
        FIFO_PRIORITY_RANGE,
        MAX_LATENCY_S,
        MIN_LATENCY_S,
        check_host,
        default_report_path,
    )
    from ..timing.host_files import HostFiles, format_cpu_list, parse_cpu_list
    from ..timing.host_report import format_report, save_report

    if bench_name is not None:
        from ..bench.settings import load_bench

        try:
            placement = load_bench(bench_name).realtime
        except (ModelFileError, FileNotFoundError, ValueError) as exc:
            raise bad("--bench", str(exc).splitlines()[0]) from exc
        if cpu is None:
            if placement.worker_cpu < 0:
                raise bad(
                    "--cpu", f"bench {bench_name} pins no worker CPU ([realtime] worker_cpu = -1)"
                )
            cpu = placement.worker_cpu
        if fifo_priority is None and placement.worker_fifo_priority > 0:
            fifo_priority = placement.worker_fifo_priority
    cpu = 1 if cpu is None else cpu
    fifo_priority = 80 if fifo_priority is None else fifo_priority
    online = parse_cpu_list(HostFiles().read("/sys/devices/system/cpu/online"))
    if online is None:
        online = set(range(os.cpu_count() or 1))
    if cpu not in online:
        raise bad("--cpu", f"{cpu} is not an online CPU (online: {format_cpu_list(online)})")
    low, high = FIFO_PRIORITY_RANGE
    if not low <= fifo_priority <= high:
        raise bad("--priority", f"{fifo_priority} is not a SCHED_FIFO priority ({low}..{high})")
    if not MIN_LATENCY_S <= duration_s <= MAX_LATENCY_S:
        raise bad(
            "--duration", f"{duration_s:g} s is not in {MIN_LATENCY_S:g}..{MAX_LATENCY_S:g} s"
        )
    progress, tty = _rt_progress(duration_s)
    click.echo(
        f"checking the host for a worker on cpu {cpu} at SCHED_FIFO {fifo_priority}; measuring "
        f"an empty 1 kHz loop there for {duration_s:g} s ...",
        err=True,
    )
    report = check_host(cpu, duration_s, fifo_priority, progress=progress)
    if tty:
        click.echo("", err=True)
    path = report_path or default_report_path()
    try:
        save_report(report, path)
        click.echo(f"report saved to {path}", err=True)
    except OSError as exc:
        click.echo(f"warning: could not save the report to {path}: {exc}", err=True)
    if as_json:
        click.echo(json.dumps(report.to_dict(), indent=1))
    else:
        click.echo(format_report(report))
    raise SystemExit(0 if report.passed else 1)
