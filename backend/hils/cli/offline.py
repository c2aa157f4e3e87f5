"""Offline commands: ``hils simulate`` (a machine over a duty cycle) and ``hils study
stability`` (the solver's step-size study). Bad arguments: one ``error:`` line, exit code 2
(``group``); an unknown machine or cycle lists the shipped ones."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import click

from ..physics.errors import ModelFileError

if TYPE_CHECKING:
    from ..physics.model.cycle import Cycle
    from ..physics.model.machine import Machine
from .group import Seconds, bad, main

MIN_DT_S, MAX_DT_S = 1e-5, 0.05  # solver steps the CLI accepts [s]
# an upper bound for --duration before the cycle is known; then the cycle's length bounds it
MAX_DURATION_S = 1e6


def load_models(machine: str, cycle: str, mode: str = "hils-plant") -> tuple[Machine, Cycle]:
    """(machine, cycle) or a usage error naming the argument and listing the shipped ones."""
    from ..model_names import list_cycles, list_machines, unknown_name
    from ..physics.model.cycle import load_cycle
    from ..physics.model.machine import load_machine

    try:
        m = load_machine(machine, mode=mode)
    except ModelFileError as exc:
        if exc.key == "file":  # a name or path that is no machine file: list the shipped ones
            raise bad(
                "MACHINE",
                f"{unknown_name('machine', machine, list_machines())}: no file {exc.file}",
            ) from exc
        raise bad("MACHINE", str(exc)) from exc
    try:
        c = load_cycle(cycle)
    except ModelFileError as exc:
        if exc.key == "file":
            raise bad(
                "CYCLE", f"{unknown_name('cycle', cycle, list_cycles())}: no file {exc.file}"
            ) from exc
        raise bad("CYCLE", str(exc)) from exc
    return m, c


def check_duration(duration_s: float | None, cycle_duration_s: float) -> None:
    """--duration must not run past the cycle (the cycle's last values would be held)."""
    if duration_s is not None and duration_s > cycle_duration_s + 1e-9:
        raise bad(
            "--duration",
            f"must be > 0 s and <= the cycle's length {cycle_duration_s:g} s (got {duration_s:g})",
        )


# simulate and study stability: how much of the cycle to run
DURATION_OPTION = click.option(
    "--duration",
    "duration_s",
    type=Seconds(0.0, MAX_DURATION_S),
    default=None,
    help="simulated time [s], > 0 and at most the cycle's length [default: the whole cycle]",
)


@main.command()
@click.argument("machine")
@click.argument("cycle")
@click.option(
    "--dt",
    "dt_s",
    type=Seconds(MIN_DT_S, MAX_DT_S, low_open=False),
    default=0.001,
    show_default=True,
    help=f"solver step [s], {MIN_DT_S:g}..{MAX_DT_S:g}",
)
@DURATION_OPTION
@click.option(
    "--out",
    "out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="trace file (.parquet or .csv)",
)
@click.option(
    "--mode",
    type=click.Choice(["simulation", "hils-plant"]),
    default="simulation",
    show_default=True,
    help="simulation: every domain simulated, the motor follows the cycle's speed target "
    "through its inverter; hils-plant: the motor speed is prescribed (what the real-time worker "
    "runs against the bench) and the load torque on the shaft is the output",
)
@click.option(
    "--scheme",
    type=click.Choice(["monolithic", "cosim"]),
    default="monolithic",
    show_default=True,
    help="monolithic: one equation, one solve per step; cosim: the conventional baseline "
    "(rigid body and hydraulics solved separately, exchanging every step)",
)
def simulate(
    machine: str,
    cycle: str,
    dt_s: float,
    duration_s: float | None,
    out: Path | None,
    mode: str,
    scheme: str,
) -> None:
    """Run MACHINE over duty CYCLE offline (names under models/ or file paths)."""
    from ..physics.simulation import Simulation
    from ..physics.solver.newmark import NewmarkSettings
    from ..physics.summary import summarize
    from ..physics.verification.cosim import CoSimulation
    from ..traces import write_trace
    from ..warm_up import compile_notice

    if out is not None and out.suffix not in (".parquet", ".csv"):
        raise bad("--out", f"must end in .parquet or .csv (got {out.name!r})")
    if scheme == "cosim" and mode != "hils-plant":
        raise bad(
            "--scheme",
            "the co-simulation baseline runs the HILS plant only: use --mode hils-plant",
        )
    m, c = load_models(machine, cycle, mode)
    check_duration(duration_s, c.duration_s)

    def build() -> Simulation | CoSimulation:
        if scheme == "cosim":
            return CoSimulation(m, NewmarkSettings(dt_s=dt_s), cycle=c)
        return Simulation(m, NewmarkSettings(dt_s=dt_s), cycle=c)

    with compile_notice(click.echo):  # a throw-away 5 ms run loads (or compiles) the kernels
        build().run(min(0.005, duration_s or 0.005))
    sim = build()
    t0 = time.perf_counter()
    trace = sim.run(duration_s)
    wall = time.perf_counter() - t0
    sig = trace.as_dict()
    summary = summarize(sig)
    click.echo(
        f"machine {m.name}  cycle {c.name}  mode {mode}  scheme {scheme}  dt {dt_s * 1e3:g} ms"
    )
    click.echo(
        f"simulated {summary['duration_s']:.3f} s in {wall:.3f} s wall "
        f"({summary['duration_s'] / max(wall, 1e-9):.0f}x real time)"
    )
    if not trace.completed:
        click.echo("error: the solver diverged before the end of the cycle", err=True)
    for k, v in summary.items():
        click.echo(f"  {k:40s} {v: .6g}")
    if out is not None:
        write_trace(
            out,
            sig,
            {
                "machine": m.name,
                "cycle": c.name,
                "dt_s": str(dt_s),
                "mode": mode,
                "scheme": scheme,
            },
        )
        click.echo(f"trace written to {out}")
    if not trace.completed:
        sys.exit(1)


@main.group()
def study() -> None:
    """Studies: the solver's step sizes (stability) and a campaign's parameters (run, check)."""


def _dt_list(ctx: click.Context, param: click.Parameter, value: str) -> tuple[float, ...]:
    try:
        dts = tuple(float(x) * 1e-3 for x in value.split(",") if x.strip())
    except ValueError as exc:
        raise click.BadParameter(
            f"comma-separated steps in ms, e.g. 0.1,1,10,15 (got {value!r})"
        ) from exc
    if not dts or any(not MIN_DT_S <= d <= MAX_DT_S for d in dts):  # also NaN
        raise click.BadParameter(
            f"each step must be between {MIN_DT_S * 1e3:g} and {MAX_DT_S * 1e3:g} ms "
            f"(got {value!r})"
        )
    return dts


@study.command("stability")
@click.argument("machine")
@click.argument("cycle")
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("data/stability"),
    show_default=True,
    help="directory for stability.csv, stability.md, stability.png",
)
@click.option(
    "--dt-ms",
    "dts",
    default="0.1,1,10,15",
    show_default=True,
    callback=_dt_list,
    help="steps [ms], comma-separated; each a multiple of the 0.05 ms reference",
)
@DURATION_OPTION
@click.option(
    "--coupling",
    type=click.Choice(["jacobi", "gauss-seidel"]),
    default="jacobi",
    show_default=True,
    help="co-simulation exchange order",
)
def stability(
    machine: str,
    cycle: str,
    out_dir: Path,
    dts: tuple[float, ...],
    duration_s: float | None,
    coupling: str,
) -> None:
    """Monolithic vs co-simulation over step sizes, against a fine reference (paper 2.2)."""
    from ..physics.verification.study import format_markdown, stability_study, write_study

    m, c = load_models(machine, cycle)
    check_duration(duration_s, c.duration_s)
    try:
        st = stability_study(m, c, dts, duration_s=duration_s, coupling=coupling)
    except ValueError as exc:
        raise bad("--dt-ms", str(exc)) from exc
    paths = write_study(st, out_dir)
    click.echo(format_markdown(st))
    for p in paths.values():
        click.echo(f"written {p}")
