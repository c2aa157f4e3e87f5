"""The three report files of a test run, written into its run directory.

``write_reports(run_dir, result, plots)`` writes ``REPORT_FILES``: the result as JSON
(``test-result.json``, non-finite numbers as null), the HTML page (``report_html``) and the
JUnit XML (``report_junit``), each atomically (a ``.tmp`` file renamed over the old one), and
returns their paths by kind. ``REPORT_MEDIA_TYPES`` are the types to serve them with.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ..realtime.run_record import clean_json
from .report_html import render_html
from .report_junit import render_junit

REPORT_FILES = {"json": "test-result.json", "html": "test-report.html", "junit": "test-report.xml"}
REPORT_MEDIA_TYPES = {
    "json": "application/json",
    "html": "text/html; charset=utf-8",
    "junit": "application/xml",
}


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_reports(
    run_dir: Path, result: dict[str, Any], plots: dict[str, dict[str, Any]]
) -> dict[str, Path]:
    """Write the JSON result, the HTML report and the JUnit XML into ``run_dir``."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    clean = clean_json(result)
    texts = {
        "json": json.dumps(clean, indent=2, allow_nan=False, ensure_ascii=False) + "\n",
        "html": render_html(result, clean_json(plots)),
        "junit": render_junit(result),
    }
    paths: dict[str, Path] = {}
    for kind, name in REPORT_FILES.items():
        paths[kind] = run_dir / name
        _write_atomic(paths[kind], texts[kind])
    return paths
