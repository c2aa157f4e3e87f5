"""``hils cycle import`` and ``hils cycle channels``: a measured log as a duty cycle.

``hils cycle channels LOG`` lists the log's channels (unit, samples, rate, time span), what an
engineer needs to write the mapping. ``hils cycle import LOG --map MAPPING.toml --name NAME``
imports it (``hils.fielddata.importer``): it prints the channels used, the rows, the duration,
the gaps bridged and the files written (``--dry-run``: nothing written). Exit 0; 2 on bad
input (one ``error:`` line per problem, naming the mapping's field, the channel and the time);
1 on anything else.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import click

from .group import bad, main


@main.group()
def cycle() -> None:
    """Duty cycles from measured logs (MF4, CSV, Parquet)."""


def _models_dir(value: Path | None) -> Path:
    from ..physics.model.cycle import default_models_dir

    return value if value is not None else default_models_dir()


@cycle.command("channels")
@click.argument("log", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--time-channel", default=None, help="CSV/Parquet: the time column (guessed otherwise)"
)
def channels(log: Path, time_channel: str | None) -> None:
    """List the channels of LOG: name, unit, samples, rate, time span."""
    from ..fielddata.log_reader import LogReadError, read_log
    from ..physics.units import is_known

    try:
        data = read_log(log, time_channel)
    except LogReadError as exc:
        raise bad("LOG", exc.reason) from exc
    if data.time_channel:
        click.echo(f"time: {data.time_channel}")
    rows = [("channel", "unit", "samples", "rate_Hz", "start_s", "end_s")]
    for ch in data.channels.values():
        span = (f"{ch.time_s[0]:.3f}", f"{ch.time_s[-1]:.3f}") if ch.samples else ("-", "-")
        unit = ch.unit if not ch.unit or is_known(ch.unit) else f"{ch.unit}(unknown)"
        rows.append((ch.name, unit or "-", str(ch.samples), f"{ch.rate_hz:.6g}", *span))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        click.echo("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())


def _read_mapping(path: Path) -> dict:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise bad("--map", f"{path}: {exc}") from exc


@cycle.command("import")
@click.argument("log", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--map",
    "mapping_file",
    required=True,
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="the mapping (TOML)",
)
@click.option("--name", required=True, help="the new cycle's name (letters, digits, - and _)")
@click.option(
    "--models-dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="models directory (default: the shipped models/)",
)
@click.option("--title", default=None, help="the cycle's title (default: from the log's name)")
@click.option("--dry-run", is_flag=True, help="check and compute only, write nothing")
def import_command(
    log: Path,
    mapping_file: Path,
    name: str,
    models_dir: Path | None,
    title: str | None,
    dry_run: bool,
) -> None:
    """Import LOG as the duty cycle NAME, with its measured reference."""
    from ..fielddata.cycle_files import CycleExists, CycleNameError, check_new_name
    from ..fielddata.importer import import_log, preview_import
    from ..fielddata.log_reader import LogReadError
    from ..fielddata.mapping import MappingError

    mapping = _read_mapping(mapping_file)
    models = _models_dir(models_dir)
    try:
        if dry_run:
            check_new_name(name, models)
            result = preview_import(log, mapping, models)
        else:
            result = import_log(log, mapping, models, name, title=title)
    except MappingError as exc:
        for issue in exc.issues:
            click.echo(f"error: {issue}", err=True)
        sys.exit(2)
    except (CycleExists, CycleNameError) as exc:
        raise bad("--name", str(exc)) from exc
    except LogReadError as exc:
        raise bad("LOG", exc.reason) from exc
    click.echo(f"channels used: {', '.join(result.channels_used)}")
    click.echo(
        f"rows: {result.rows} every {result.sample_period_s:g} s, "
        f"duration {result.duration_s:.3f} s "
        f"(log time {result.log_start_s:.3f} to {result.log_end_s:.3f} s)"
    )
    click.echo(f"reference signals: {', '.join(result.reference) or 'none'}")
    taps = ", ".join(f"{ch} {n} taps" for ch, n in result.filter_taps.items())
    click.echo(f"anti-aliasing FIR (zero phase, cutoff 0.4 x the cycle's rate): {taps or 'none'}")
    if result.bridged_gaps:
        for g in result.bridged_gaps:
            click.echo(f"bridged gap: {g.channel} {g.start_s:.3f} to {g.end_s:.3f} s (cycle time)")
    else:
        click.echo("bridged gaps: none")
    for w in result.warnings:
        click.echo(f"warning: {w}")
    if dry_run:
        click.echo("dry run: nothing written")
    for p in result.files:
        click.echo(f"wrote {p}")
