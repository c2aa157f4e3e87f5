"""Judging a finished run of a test campaign in the console (docs/test-sequences.md).

``judge_finished_run(campaign, run_dir, models_dir, run_dir_of)`` runs in the run's executor
thread once its final record is in the database: it gathers the references the campaign's
assessments name (``references``), calls ``hils.assessment.test_runner.judge`` (which writes
test-result.json, test-report.html and test-report.xml into the run directory) and returns a
``Judgement``. It never raises: whatever goes wrong is logged and becomes verdict "error" with
the message, so the run itself is never lost to its judging.

References: "simulation" is, for a HILS run, the same campaign run in simulation mode into
``<run_dir>/reference-simulation`` first (an offline loop, seconds); for a simulation run the
run itself. Any other name is a run id, looked up with ``run_dir_of`` (the database row's run
directory); a run that does not exist (or has no record) is left out, and the assessment then
reports that it has no reference.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hils.assessment.test_runner import (
    REFERENCE_DIR,
    SIMULATION_REFERENCE,
    campaign_in_mode,
    judge,
    reference_names,
    run_session,
)
from hils.realtime.campaign import Campaign
from hils.realtime.run_record import clean_json

log = logging.getLogger("hils.app.runs")

RunDirOf = Callable[[str], Path | None]  # run id -> its run directory (None: no such run)
VERDICTS = ("pass", "fail", "error")


@dataclass(frozen=True)
class Judgement:
    """A run's verdict, why judging failed (empty when it did not) and the result document
    (``hils-test-result/1``, non-finite numbers as null; None when judging failed)."""

    verdict: str
    message: str = ""
    result: dict[str, Any] | None = None


def references(
    c: Campaign, run_dir: Path, models_dir: Path | None, run_dir_of: RunDirOf
) -> dict[str, Path]:
    """The run directories of the references ``c``'s assessments compare with."""
    wanted = reference_names(c)
    refs: dict[str, Path] = {}
    if SIMULATION_REFERENCE in wanted:
        if c.mode == "simulation":
            refs[SIMULATION_REFERENCE] = run_dir
        else:
            ref_dir = run_dir / REFERENCE_DIR
            log.info("run %s: simulation reference into %s", run_dir.name, ref_dir)
            run_session(campaign_in_mode(c, "simulation"), ref_dir, models_dir)
            refs[SIMULATION_REFERENCE] = ref_dir
    for name in sorted(wanted - {SIMULATION_REFERENCE}):
        d = run_dir_of(name)
        if d is not None and (d / "run.json").exists():
            refs[name] = d
    return refs


def judge_finished_run(
    c: Campaign, run_dir: Path, models_dir: Path | None, run_dir_of: RunDirOf
) -> Judgement:
    """Judge the finished run of test campaign ``c`` in ``run_dir``; never raises."""
    try:
        refs = references(c, run_dir, models_dir, run_dir_of)
        outcome = judge(c, run_dir, refs, models_dir)
        result = clean_json(outcome.result)
        verdict = str(result.get("verdict"))
        if verdict not in VERDICTS:
            raise ValueError(f"the result's verdict is {verdict!r}")
        return Judgement(verdict, "", result)
    except Exception as exc:
        log.exception("run %s: judging failed", run_dir.name)
        return Judgement("error", f"judging failed: {type(exc).__name__}: {exc}")
