"""One test, start to verdict: the run (offline or on a bench), its references, its reports.

``run_test(campaign, mode, run_dir)``: ``mode = "simulation"`` plays the sequence in the
offline loop (``realtime/offline_loop.py``: every domain simulated, no bench), ``"hils"``
against the campaign's bench (``RunSession``, as ``hils run``). The reference of a
``reference = "simulation"`` assessment is the same campaign in simulation mode, run first into
``<run_dir>/reference-simulation`` (in simulation mode the run is its own reference: such an
assessment then measures 0 %, which the report states). Stored runs named as references are
looked up in ``runs_dir/<id>``. Then ``evaluate_run`` judges, ``write_reports`` writes
test-result.json, test-report.html and test-report.xml into the run directory.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hils.realtime.campaign import Campaign
from hils.realtime.run_record import read_record

from .evaluate import evaluate_run

REFERENCE_DIR = "reference-simulation"
SIMULATION_REFERENCE = "simulation"


@dataclass
class TestOutcome:
    """A judged test: the result document, the run's record and the report files."""

    result: dict[str, Any]
    record: dict[str, Any]
    run_dir: Path
    reports: dict[str, Path]

    @property
    def passed(self) -> bool:
        return self.result["verdict"] == "pass"


def campaign_in_mode(c: Campaign, mode: str) -> Campaign:
    """The campaign run in ``mode`` ("simulation" or "hils")."""
    return c if c.mode == mode else dataclasses.replace(c, mode=mode)


def reference_names(c: Campaign) -> set[str]:
    """The references the campaign's assessments compare with ("simulation", run ids)."""
    return {
        str(a.get("reference", SIMULATION_REFERENCE))
        for a in c.assessments
        if a.get("kind") == "reference"
    }


def run_session(c: Campaign, run_dir: Path, models_dir: Path | None) -> dict[str, Any]:
    """One run of ``c`` into ``run_dir`` (the headless session ``hils run`` uses)."""
    from hils.realtime.session import RunSession

    session = RunSession(c, run_dir, models_dir=str(models_dir) if models_dir else None)
    session.start()
    return session.wait()


def run_test(
    c: Campaign,
    mode: str,
    run_dir: Path,
    models_dir: Path | None = None,
    runs_dir: Path | None = None,
    echo: Callable[[str], None] = lambda _s: None,
) -> TestOutcome:
    """Run campaign ``c`` as a test in ``mode`` into ``run_dir`` and judge it."""
    run_dir.mkdir(parents=True, exist_ok=True)
    refs: dict[str, Path] = {}
    wanted = reference_names(c)
    if SIMULATION_REFERENCE in wanted:
        if mode == "simulation":
            refs[SIMULATION_REFERENCE] = run_dir
        else:
            ref_dir = run_dir / REFERENCE_DIR
            echo(f"reference: {c.name} in simulation mode -> {ref_dir}")
            rec = run_session(campaign_in_mode(c, "simulation"), ref_dir, models_dir)
            echo(f"reference {rec['status']}: {rec.get('cause', '')}")
            refs[SIMULATION_REFERENCE] = ref_dir
    for name in sorted(wanted - {SIMULATION_REFERENCE}):
        if runs_dir is not None and (runs_dir / name / "run.json").exists():
            refs[name] = runs_dir / name
    echo(f"test {c.name} ({mode}) -> {run_dir}")
    record = run_session(campaign_in_mode(c, mode), run_dir, models_dir)
    return judge(c, run_dir, refs, models_dir, record)


def judge(
    c: Campaign,
    run_dir: Path,
    refs: dict[str, Path],
    models_dir: Path | None = None,
    record: dict[str, Any] | None = None,
) -> TestOutcome:
    """Evaluate a finished run of ``c`` and write its reports next to it."""
    result, plots = evaluate_run(run_dir, c, refs, models_dir)
    if refs.get(SIMULATION_REFERENCE) == run_dir:
        result["run"]["reference_note"] = (
            "simulation mode: the run is its own simulation reference (reference "
            "assessments measure 0 %)"
        )
    from .reports import write_reports

    reports = write_reports(run_dir, result, plots)
    return TestOutcome(result, record or read_record(run_dir), run_dir, reports)
