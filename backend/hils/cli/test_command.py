"""``hils test``: a test campaign offline or on a bench, its verdict as the exit code.

Exit 0 when the verdict is pass, 1 when it is fail or error (an assessment failed or could
not be judged), 2 for a bad argument or campaign (``group``). So a model change can be gated in
CI before it reaches the bench: ``hils test models/campaigns/demo-test.toml --junit out.xml``.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import click

from .group import bad, main

MODES = ("simulation", "hils")


@main.command("test")
@click.argument("campaign_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--mode",
    type=click.Choice(MODES),
    default="simulation",
    show_default=True,
    help="simulation: every domain simulated, no bench; hils: against the campaign's bench",
)
@click.option(
    "--junit",
    "junit_file",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="also write the JUnit XML report to this file (for a CI server)",
)
@click.option(
    "--report",
    "report_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="also copy the reports (HTML, JUnit XML, JSON) into this directory",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="run directory (default: data/runs/<run id>)",
)
def test_campaign(
    campaign_file: Path,
    mode: str,
    junit_file: Path | None,
    report_dir: Path | None,
    out_dir: Path | None,
) -> None:
    """Run a test campaign (its steps and assessments) and judge it: exit 0 on pass."""
    from ..assessment.test_runner import campaign_in_mode, run_test
    from ..realtime.campaign import CampaignError, check_campaign, load_campaign
    from ..realtime.session import new_run_id

    try:
        c = load_campaign(campaign_file)
        check_campaign(campaign_in_mode(c, mode))
    except CampaignError as exc:
        raise bad("CAMPAIGN_FILE", f"{campaign_file}: {exc}") from exc
    if not c.is_test:
        raise bad("CAMPAIGN_FILE", f"{campaign_file}: no [[steps]] or [[assessments]]: not a test")
    run_id = new_run_id()
    run_dir = out_dir or Path("data") / "runs" / run_id
    out = run_test(c, mode, run_dir, runs_dir=Path("data") / "runs", echo=click.echo)
    r = out.result
    click.echo(f"run {r['run']['status']}: {r['run']['cause']}")
    for s in r["steps"]:
        click.echo(
            f"  step {s['index'] + 1} {s['name']:<24} {s['kind']:<14} "
            f"{s['start_s']:8.3f} .. {s['end_s']:8.3f} s  {s['status']}"
        )
    for a in r["assessments"]:
        click.echo(f"  {a['result'].upper():5} {a['id']:<18} {a.get('message', '')}")
    sm = r["summary"]
    click.echo(
        f"verdict {r['verdict'].upper()}: {sm['passed']}/{sm['total']} passed, "
        f"{sm['failed']} failed, {sm['errors']} errors, {sm['warnings']} warnings"
    )
    if junit_file is not None:
        junit_file.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out.reports["junit"], junit_file)
    if report_dir is not None:
        report_dir.mkdir(parents=True, exist_ok=True)
        for p in out.reports.values():
            shutil.copyfile(p, report_dir / p.name)
    click.echo(f"report: {out.reports['html']}")
    if not out.passed:
        sys.exit(1)
