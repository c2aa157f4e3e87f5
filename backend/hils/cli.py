"""The ``hils`` command (one entry point)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from .physics.errors import ModelFileError


@click.group()
def main() -> None:
    """HILS console for the electric swing motor of a hybrid hydraulic excavator."""


@main.command()
@click.argument("machine")
@click.argument("cycle")
@click.option("--dt", "dt_s", type=float, default=0.001, show_default=True, help="step [s]")
@click.option("--duration", "duration_s", type=float, default=None, help="simulated time [s]")
@click.option(
    "--out",
    "out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="trace file (.parquet or .csv)",
)
@click.option(
    "--mode",
    type=click.Choice(["hils-plant"]),
    default="hils-plant",
    show_default=True,
    help="hils-plant: motor speed prescribed from the cycle target",
)
def simulate(
    machine: str, cycle: str, dt_s: float, duration_s: float | None, out: Path | None, mode: str
) -> None:
    """Run MACHINE over duty CYCLE offline (names under models/ or file paths)."""
    from .physics.cycle import load_cycle
    from .physics.machine import load_machine
    from .physics.newmark import NewmarkSettings
    from .physics.simulation import Simulation
    from .physics.summary import summarize
    from .traces import write_trace

    if out is not None and out.suffix not in (".parquet", ".csv"):
        raise click.BadParameter("must end in .parquet or .csv", param_hint="--out")
    if not 1e-5 <= dt_s <= 0.05:
        raise click.BadParameter("must be between 1e-5 and 0.05 s", param_hint="--dt")
    try:
        m = load_machine(machine)
        c = load_cycle(cycle)
    except ModelFileError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    sim = Simulation(m, NewmarkSettings(dt_s=dt_s), cycle=c)
    t0 = time.perf_counter()
    trace = sim.run(duration_s)
    wall = time.perf_counter() - t0
    sig = trace.as_dict()
    summary = summarize(sig)
    click.echo(f"machine {m.name}  cycle {c.name}  mode {mode}  dt {dt_s * 1e3:g} ms")
    click.echo(
        f"simulated {summary['duration_s']:.3f} s in {wall:.3f} s wall "
        f"({summary['duration_s'] / max(wall, 1e-9):.0f}x real time)"
    )
    if not trace.completed:
        click.echo("error: the solver diverged before the end of the cycle", err=True)
    for k, v in summary.items():
        click.echo(f"  {k:40s} {v: .6g}")
    if out is not None:
        write_trace(out, sig, {"machine": m.name, "cycle": c.name, "dt_s": str(dt_s), "mode": mode})
        click.echo(f"trace written to {out}")
    if not trace.completed:
        sys.exit(1)


if __name__ == "__main__":
    main()
