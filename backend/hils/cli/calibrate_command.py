"""``hils calibrate CAL.toml``: fit machine parameters to a cycle's measured reference
(``hils.calibration``; the document's format in ``calibration.calibration_spec``).

The simulations run on Dask as a study's points do (an embedded ``LocalCluster`` of
``--workers`` processes, or ``--scheduler`` / ``HILS_DASK_SCHEDULER``); a least-squares
Jacobian's columns run at once. It is never silent: a line per evaluation batch on stderr and a
"still ..." line every 15 s while nothing moves (a cold numba cache compiles the kernels for
minutes). At the end: the table of parameters (unit, initial, fitted, 95 % interval), the
residual per signal before and after (RMS in % of its measured range), the machine version
written (``--no-write``: none), and ``calibration.json`` (the result, the overlay) in
``--out`` (default ``data/calibrations/<name>``).

Exit 0 when the fit ran, 1 when it failed (the initial model fails on the cycle, the cluster
failed), 2 on bad input (one ``error:`` line naming the field, ``parameters[0].min: ...``),
130 on Ctrl-C.
"""

from __future__ import annotations

import json
import sys
import time
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from .group import bad, main
from .study_command import EXIT_CANCELLED, Console, _errors_text, scheduler_option, workers_option

if TYPE_CHECKING:
    from ..calibration.calibration_check import CheckedCalibration
    from ..calibration.fit import FitProgress


def load_checked_calibration(path: Path, models_dir: Path | None) -> CheckedCalibration:
    """The calibration file parsed and checked against the model files (exit 2 otherwise)."""
    from ..calibration.calibration_check import check_calibration
    from ..calibration.calibration_spec import parse_calibration
    from ..realtime.campaign_errors import CampaignError

    try:
        text = path.read_text()
        doc = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (OSError, tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise bad("CAL_FILE", f"{path}: {exc}") from exc
    try:
        return check_calibration(parse_calibration(doc), models_dir)
    except CampaignError as exc:
        raise bad("CAL_FILE", f"{path}: {_errors_text(exc)}") from exc


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.6g}"


def print_result(result: dict[str, Any]) -> None:
    """The parameters' table, the residuals before and after, the machine written."""
    rows = [("parameter", "unit", "initial", "fitted", "95 % CI", "")]
    for p in result["parameters"]:
        ci = f"[{_fmt(p['ci_low'])}, {_fmt(p['ci_high'])}]" if p["ci_low"] is not None else "-"
        rows.append(
            (
                p["key"],
                p["unit"],
                _fmt(p["initial"]),
                _fmt(p["fitted"]),
                ci,
                "at its bound" if p["at_bound"] else "",
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    for r in rows:
        click.echo("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    click.echo(f"  residual (RMS in % of the measured range), delay {result['delay_s']:.4g} s:")
    for s in result["signals"]:
        click.echo(
            f"    {s['signal']:<32} before {_fmt(s['rms_before_pct']):>8} %"
            f"   after {_fmt(s['rms_after_pct']):>8} %"
        )
    click.echo(
        f"  cost {result['cost_before']:.6g} -> {result['cost_after']:.6g} in "
        f"{result['evaluations']} evaluations ({result['stopped']}: {result['message']})"
    )


@main.command("calibrate")
@click.argument("cal_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--models-dir",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
    default=None,
    help="models directory (machines, cycles)  [default: the repository's models/]",
)
@scheduler_option
@workers_option
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="where calibration.json goes (default: data/calibrations/<name>)",
)
@click.option("--no-write", is_flag=True, help="no new machine version")
def calibrate_command(
    cal_file: Path,
    models_dir: Path | None,
    scheduler: str | None,
    workers: int | None,
    out_dir: Path | None,
    no_write: bool,
) -> None:
    """Fit CAL_FILE's machine parameters to its cycle's measured reference."""
    from ..calibration.calibrate import CalibrationFailed, calibrate
    from ..calibration.evaluation import DaskEvaluator
    from ..studies.cluster import dask_client, default_workers

    checked = load_checked_calibration(cal_file, models_dir)
    spec = checked.spec
    out = out_dir or Path("data") / "calibrations" / spec.name
    click.echo(
        f"calibration {spec.name}: {len(checked.parameters)} parameter(s) of {spec.machine} to "
        f"{len(spec.signals)} signal(s) of cycle {spec.cycle}, window "
        f"{checked.window_s[0]:g}-{checked.window_s[1]:g} s, {spec.method}, at most "
        f"{spec.max_evaluations} simulations at dt {spec.dt_s * 1e3:g} ms"
    )
    console = Console()
    last = [0]
    t0 = time.perf_counter()

    def on_batch(what: str, p: FitProgress) -> None:
        n, last[0] = p.evaluations - last[0], p.evaluations
        console.say(
            f"evaluations {p.evaluations:>4}/{p.max_evaluations}  {what:<10} ({n} at once)  "
            f"cost {_fmt(p.cost)}  best {_fmt(p.best_cost)}  {time.perf_counter() - t0:.1f} s"
        )

    try:
        where = scheduler or f"a local Dask cluster of {workers or default_workers()} workers"
        console.say(f"starting {where} and loading the solver's kernels ...")
        with dask_client(scheduler, workers) as client:
            a, b = checked.window_s
            ref = checked.reference
            times = ref.time_s[(ref.time_s >= a) & (ref.time_s <= b)]
            ev = DaskEvaluator(
                client, checked.campaign(), times, [s.name for s in spec.signals], models_dir
            )
            console.say("simulating the initial model ...")
            outcome = calibrate(checked, ev, on_batch, write_machine=False if no_write else None)
    except KeyboardInterrupt:
        console.close()
        click.echo("cancelled: nothing written", err=True)
        sys.exit(EXIT_CANCELLED)
    except (CalibrationFailed, OSError) as exc:
        console.close()
        click.echo(f"error: the calibration failed: {exc}", err=True)
        sys.exit(1)
    finally:
        console.close()
    result = outcome.result
    click.echo(f"calibration {spec.name}: {time.perf_counter() - t0:.1f} s")
    print_result(result)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"document": spec.to_dict(), "result": result}
    (out / "calibration.json").write_text(json.dumps(doc, indent=1, allow_nan=False))
    click.echo(f"  written {out / 'calibration.json'}")
    if result["machine_written"]:
        click.echo(f"  machine written: {result['machine_written']} (models/machines)")
    else:
        click.echo("  no machine written (--no-write / write_machine = false)")
