"""A test run's report files and step table, read from its run directory.

``report_file(run_dir, kind)`` is the path of one of ``REPORT_FILES`` (json, html, junit:
written by ``hils.assessment.reports.write_reports`` when the run was judged) or None when it
is not there; ``read_result`` the result document; ``run_steps`` the steps of the run record's
``sequence.steps`` (index, name, kind, nominal start and length), with where each actually
ran and how it ended (``start_s``, ``end_s``, ``status``) from the result once judged.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from hils.assessment.reports import REPORT_FILES
from hils.realtime.run_record import RECORD_FILE

log = logging.getLogger("hils.app.runs")


def report_file(run_dir: Path, kind: str) -> Path | None:
    """The report file of ``kind`` ("json", "html", "junit") in ``run_dir``, if it exists."""
    path = Path(run_dir) / REPORT_FILES[kind]
    return path if path.is_file() else None


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        log.warning("%s cannot be read as JSON", path)
        return None
    return doc if isinstance(doc, dict) else None


def read_result(run_dir: Path) -> dict[str, Any] | None:
    """The result document (test-result.json) of a judged run; None when there is none."""
    path = report_file(run_dir, "json")
    return _read_json(path) if path is not None else None


def run_steps(run_dir: Path, judged: bool) -> list[dict[str, Any]]:
    """The run's steps (empty when its record has no step table), merged by index with the
    result's steps when ``judged``."""
    record_path = Path(run_dir) / RECORD_FILE
    record = _read_json(record_path) if record_path.is_file() else None
    steps = ((record or {}).get("sequence") or {}).get("steps") or []
    out = [
        {
            "index": int(s.get("index", i)),
            "name": str(s.get("name", "")),
            "kind": str(s.get("kind", "")),
            "nominal_start_s": s.get("nominal_start_s"),
            "nominal_s": s.get("nominal_s"),
        }
        for i, s in enumerate(steps)
        if isinstance(s, dict)
    ]
    result = read_result(run_dir) if judged else None
    actual = {s.get("index"): s for s in (result or {}).get("steps") or [] if isinstance(s, dict)}
    for s in out:
        a = actual.get(s["index"])
        if a is not None:
            s.update(start_s=a.get("start_s"), end_s=a.get("end_s"), status=a.get("status"))
    return out
