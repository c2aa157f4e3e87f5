"""``hils study run`` and ``hils study check``: a study document (``models/studies/*.toml``,
docs in ``hils.studies.study_spec``) over its campaign, on Dask (an embedded ``LocalCluster``
or ``--scheduler`` / ``HILS_DASK_SCHEDULER``).

``run`` stores each batch as it completes in ``--out`` (default ``data/studies/<name>``): a
rerun resumes with the missing points, ``--fresh`` discards what is stored. It writes
``results.csv`` and ``results.parquet`` at the end (one row per point). Exit 0 when every point
ran ok, 1 when some failed (or the cluster did), 2 on bad input (one ``error:`` line naming the
field, ``parameters[1].min: ...``), 130 when cancelled (Ctrl-C: the stored batches stay, a rerun
resumes). It is never silent: a line before the cluster starts, while the workers load the
solver's kernels (a cold numba cache compiles for minutes) and a progress bar on stderr.
"""

from __future__ import annotations

import json
import sys
import threading
import time
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from .group import bad
from .offline import study

if TYPE_CHECKING:
    from ..realtime.campaign import Campaign
    from ..studies.executor import Progress
    from ..studies.study_spec import Study

STILL_EVERY_S = 15.0  # a stage with no progress: "still ..." this often
BAR_WIDTH = 28
LINE_EVERY_S = 5.0  # stderr not a terminal: a progress line at most this often
PREVIEW_POINTS = 5
EXIT_CANCELLED = 130


def _errors_text(exc: Exception) -> str:
    errors = getattr(exc, "errors", None) or [exc]
    return "; ".join(f"{e.field}: {e.reason}" if hasattr(e, "field") else str(e) for e in errors)


def load_study_file(path: Path) -> Study:
    """The study document of ``path`` (TOML, or JSON when it ends in .json), parsed."""
    from ..realtime.campaign_errors import CampaignError
    from ..studies.study_spec import parse_study

    try:
        text = path.read_text()
        doc = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (OSError, tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise bad("STUDY_FILE", f"{path}: {exc}") from exc
    try:
        return parse_study(doc)
    except CampaignError as exc:
        raise bad("STUDY_FILE", f"{path}: {_errors_text(exc)}") from exc


def campaign_file(name: str, models_dir: Path | None) -> Path:
    """``models/campaigns/<name>.toml`` (or ``.json``) of the models directory."""
    from ..physics.model.cycle import default_models_dir

    root = (models_dir or default_models_dir()) / "campaigns"
    for suffix in (".toml", ".json"):
        if (root / f"{name}{suffix}").is_file():
            return root / f"{name}{suffix}"
    raise bad("study.campaign", f"{name}: no {name}.toml or {name}.json in {root}")


def load_checked(
    study_file: Path, campaign_path: Path | None, models_dir: Path | None
) -> tuple[Study, Campaign]:
    """The study and its campaign, both checked (exit 2 naming the field otherwise)."""
    from ..assessment.test_runner import campaign_in_mode
    from ..realtime.campaign import CampaignError, check_campaign, load_campaign
    from ..studies.study_check import check_study

    s = load_study_file(study_file)
    path = campaign_path or campaign_file(s.campaign, models_dir)
    try:
        c = campaign_in_mode(load_campaign(path), "simulation")
        check_campaign(c, models_dir)
    except CampaignError as exc:
        raise bad("--campaign", f"{path}: {_errors_text(exc)}") from exc
    try:
        check_study(s, c, models_dir)
    except CampaignError as exc:
        raise bad("STUDY_FILE", f"{study_file}: {_errors_text(exc)}") from exc
    return s, c


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def progress_line(p: Progress) -> str:
    """``[#####.....]  12/32 points  41.2/min  0:00:30 left  1 failed``."""
    frac = p.done / p.total if p.total else 1.0
    filled = int(round(frac * BAR_WIDTH))
    eta = "--:--:--" if p.eta_s is None else _clock(p.eta_s)
    return (
        f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {p.done:>{len(str(p.total))}}/{p.total} "
        f"points  {p.rate_per_min:.1f}/min  {eta} left  {p.failed} failed  "
        f"({p.workers} workers)"
    )


class Console:
    """stderr lines for the stages, a progress bar (rewritten on a terminal, throttled lines
    otherwise), and a "still ..." line every ``STILL_EVERY_S`` while nothing moves."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self.lock = threading.Lock()
        self.stage = ""
        self.since = time.monotonic()
        self.last_line, self.last_done = 0.0, -1
        self.bar_open = False
        self.stop = threading.Event()
        self.watcher = threading.Thread(target=self._watch, name="study-console", daemon=True)
        self.watcher.start()

    def _echo(self, text: str) -> None:
        if self.bar_open:
            click.echo("", err=True)
            self.bar_open = False
        click.echo(text, err=True)

    def say(self, text: str) -> None:
        with self.lock:
            self._echo(text)
            self.stage, self.since = text, time.monotonic()

    def progress(self, p: Progress) -> None:
        with self.lock:
            self.since = time.monotonic()
            line = progress_line(p)
            if self.tty:
                click.echo("\r" + line, err=True, nl=False)
                self.bar_open = True
            elif p.done != self.last_done and (
                p.done == p.total or self.since - self.last_line >= LINE_EVERY_S
            ):
                click.echo(line, err=True)
                self.last_line, self.last_done = self.since, p.done

    def _watch(self) -> None:
        while not self.stop.wait(1.0):
            with self.lock:
                idle = time.monotonic() - self.since
                if self.stage and idle >= STILL_EVERY_S:
                    self._echo(
                        f"  still {self.stage.rstrip(' .')}: {idle:.0f} s "
                        "(a cold numba cache compiles the kernels: minutes; `hils compile`)"
                    )
                    self.since = time.monotonic() - (idle - STILL_EVERY_S) - 1e-9

    def close(self) -> None:
        self.stop.set()
        self.watcher.join()
        with self.lock:
            if self.bar_open:
                click.echo("", err=True)
                self.bar_open = False


# the Dask cluster a study or a calibration runs on (shared with cli/calibrate_command.py)
scheduler_option = click.option(
    "--scheduler",
    default=None,
    envvar="HILS_DASK_SCHEDULER",
    show_envvar=True,
    help="address of a running Dask scheduler (tls://host:8786); none: a LocalCluster",
)
workers_option = click.option(
    "--workers",
    type=click.IntRange(1, 1024),
    default=None,
    help="LocalCluster worker processes  [default: every CPU this process may use]",
)


def _models_options(fn: Any) -> Any:
    fn = click.option(
        "--campaign",
        "campaign_path",
        type=click.Path(exists=True, dir_okay=False, path_type=Path),
        default=None,
        help="the campaign file (default: models/campaigns/<study.campaign>.toml or .json)",
    )(fn)
    return click.option(
        "--models-path",
        "models_path",
        type=click.Path(exists=True, file_okay=False, path_type=Path),
        default=None,
        help="a models directory every worker reads (a shared path) instead of the model "
        "files sent with the study; also where the campaign and machine are looked up",
    )(fn)


def _preview(s: Study, campaign: Campaign) -> None:
    from ..studies.design import design_points
    from ..studies.study_spec import point_count

    pts = design_points(s)
    keys = [p.key for p in s.parameters]
    click.echo(
        f"study {s.name}: {s.design} design, {point_count(s)} points over "
        f"{len(keys)} parameter(s); campaign {campaign.name} (machine {campaign.machine}, "
        f"cycle {campaign.cycle}, dt {campaign.dt_s * 1e3:g} ms)"
    )
    click.echo("  " + "  ".join(["index", *keys]))
    for i in range(min(PREVIEW_POINTS, len(pts))):
        click.echo("  " + "  ".join([f"{i:5d}", *(f"{v:.6g}" for v in pts[i])]))
    if len(pts) > PREVIEW_POINTS:
        click.echo(f"  ... {len(pts) - PREVIEW_POINTS} more")


@study.command("check")
@click.argument("study_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@_models_options
def check(study_file: Path, campaign_path: Path | None, models_path: Path | None) -> None:
    """Validate STUDY_FILE against its campaign; print its number of points and the first."""
    s, c = load_checked(study_file, campaign_path, models_path)
    _preview(s, c)
    click.echo("ok")


@study.command("run")
@click.argument("study_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@_models_options
@scheduler_option
@workers_option
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="study directory (default: data/studies/<study name>); a rerun resumes it",
)
@click.option("--fresh", is_flag=True, help="discard the results stored in the directory")
def run(
    study_file: Path,
    campaign_path: Path | None,
    models_path: Path | None,
    scheduler: str | None,
    workers: int | None,
    out_dir: Path | None,
    fresh: bool,
) -> None:
    """Run STUDY_FILE's points on Dask; exit 0 when every point ran ok, 1 when some failed."""
    from ..studies import results_store
    from ..studies.cluster import dask_client, default_workers
    from ..studies.executor import StudyRunner

    s, c = load_checked(study_file, campaign_path, models_path)
    out = out_dir or Path("data") / "studies" / s.name
    try:
        runner = StudyRunner(
            s,
            c,
            out,
            models_dir=models_path,
            models_path=str(models_path.resolve()) if models_path else None,
            fresh=fresh,
        )
    except results_store.StudyDirMismatch as exc:
        raise bad("--out", f"{exc} (--fresh discards them)") from exc
    n_todo = len(runner.pending())
    console = Console()
    runner.on_progress = console.progress
    runner.on_stage = console.say
    t0 = time.perf_counter()
    try:
        if n_todo and scheduler:
            console.say(f"connecting to the Dask scheduler {scheduler} ...")
        elif n_todo:
            console.say(
                f"starting a local Dask cluster of {workers or default_workers()} workers ..."
            )
        if n_todo:
            with dask_client(scheduler, workers) as client:
                outcome = runner.run(client)
        else:
            console.say(f"all {len(runner.points)} points are stored in {out}")
            outcome = None
    except KeyboardInterrupt:
        outcome = None
        console.close()
        click.echo(f"cancelled: the stored points stay in {out}; a rerun resumes", err=True)
        sys.exit(EXIT_CANCELLED)
    except OSError as exc:  # the scheduler cannot be reached, no port for a LocalCluster
        console.close()
        raise click.ClickException(f"dask: {exc}") from exc
    finally:
        console.close()
    wall = time.perf_counter() - t0
    _write_results(out)
    rows = results_store.read_rows(out)
    failed = sum(r["status"] != "ok" for r in rows)
    ran = outcome.progress.done - outcome.progress.resumed if outcome else 0
    click.echo(f"study {s.name}: {out}")
    click.echo(f"  {'points':<22} {len(rows)} of {len(runner.points)}")
    click.echo(f"  {'computed in this run':<22} {ran}")
    click.echo(f"  {'failed':<22} {failed}")
    click.echo(f"  {'wall time':<22} {wall:.1f} s")
    click.echo(f"  {'points per minute':<22} {60.0 * ran / wall if ran else 0.0:.1f}")
    click.echo(f"  written {out / 'results.csv'}, {out / 'results.parquet'}")
    if len(rows) == len(runner.points):
        _write_sensitivity(s, rows, out)
    for r in rows:
        if r["status"] != "ok":
            click.echo(f"  failed point {r['index']}: {r['error']}")
    if outcome is not None and outcome.state == "cancelled":
        click.echo("cancelled: a rerun resumes", err=True)
        sys.exit(EXIT_CANCELLED)
    if outcome is not None and outcome.state == "failed":
        click.echo(f"error: the study failed: {outcome.error}", err=True)
        sys.exit(1)
    if failed or len(rows) < len(runner.points):
        sys.exit(1)


def _write_sensitivity(s: Any, rows: list[dict[str, Any]], out: Path) -> None:
    """sensitivity.json (``studies.sensitivity``) and, per figure, its most influential
    parameter (the largest ST, mu* or S1)."""
    import json

    from ..studies.sensitivity import sensitivity_indices

    sens = sensitivity_indices(s, rows)
    (out / "sensitivity.json").write_text(json.dumps(sens, indent=1, allow_nan=False))
    click.echo(f"  written {out / 'sensitivity.json'} ({sens['method']}: {sens['note']})")
    key = {"sobol": "ST", "morris": "mu_star", "rbd_fast": "S1"}.get(sens["method"])
    for col, entries in sens["outputs"].items():
        ranked = sorted(entries, key=lambda e: -(e.get(key) or 0.0)) if key else []
        if col.startswith("f:") and ranked:
            top = ranked[0]
            click.echo(
                f"    {col[2:]:<34} most sensitive to {top['parameter']} ({key} {top[key]:.3g})"
            )


def _write_results(out: Path) -> None:
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    from ..studies.results_store import results_table

    t = results_table(out)
    pq.write_table(t, out / "results.parquet")
    pacsv.write_csv(t, out / "results.csv")
