"""The HTML test report in Chromium, opened as a file (no console server, no network).

A failing synthetic ``hils-test-result/1`` run (an error-severity fail, a warning-severity fail,
an unjudged step, NaN samples, a reference trace) goes through ``write_reports``; the page, read
from ``file://``, shows the FAIL banner first, draws every plot at a non-zero size and requests
nothing but itself. A full-page screenshot goes to tests/e2e/artifacts/test-report.png.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hils.assessment.reports import write_reports

from .support import ARTIFACTS, CHROMIUM, DIST, launch, missing_prerequisite


def _missing() -> str | None:
    """``missing_prerequisite`` less the built frontend: the report is a file, not the console."""
    why = missing_prerequisite()
    if why is None or str(DIST) not in why:
        return why
    if not CHROMIUM.exists():
        return f"no Chromium at {CHROMIUM}: run `make chromium`"
    try:
        import playwright  # noqa: F401
    except ImportError:
        return "the playwright package is missing: pip install -e '.[dev]'"
    return None


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    why = _missing()
    if why:
        if os.environ.get("CI"):
            pytest.fail(f"browser tests cannot run: {why}")
        pytest.skip(why)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = launch(p)
        try:
            yield b
        finally:
            b.close()


def _item(aid: str, step: str | None, result: str, **kw: Any) -> dict[str, Any]:
    item = {
        "id": aid,
        "title": f"{aid} title",
        "step": step,
        "kind": "statistic",
        "signal": "shaft_torque_Nm",
        "unit": "N m",
        "measured": 612.3,
        "bound": {"max": 700.0},
        "margin": 87.7,
        "severity": "error",
        "result": result,
        "message": f"{aid}: max |shaft_torque_Nm| against 700 N m",
        "window_s": [2.0, 14.0],
    }
    return {**item, **kw}


def _failing_run() -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    items = [
        _item("REQ-LT-01", "dig", "fail", measured=712.0, margin=-12.0),
        _item("REQ-SP-03", "dig", "fail", severity="warning", measured=705.0, margin=-5.0),
        _item(
            "REQ-REF-02",
            "dig",
            "pass",
            kind="reference",
            measured=18.0,
            margin=7.0,
            bound={"max": 25.0},
        ),
        _item(
            "REQ-ST-05",
            "swing profile",
            "error",
            kind="step",
            measured=None,
            margin=None,
            bound=None,
            message="step not reached",
        ),
        _item(
            "REQ-EN-01",
            None,
            "pass",
            kind="energy",
            unit="kJ",
            measured=40.0,
            margin=30.0,
            bound={"min": 10.0, "max": 90.0},
        ),
    ]
    t = [i * 0.02 for i in range(801)]
    torque = [650.0 * math.sin(0.9 * ti) + 60.0 * math.sin(7.0 * ti) for ti in t]
    torque[300:320] = [math.nan] * 20
    plots = {
        "REQ-LT-01": {
            "signal": "shaft_torque_Nm",
            "unit": "N m",
            "t_s": t,
            "y": torque,
            "bound": {"max": 700.0, "min": -700.0},
            "window_s": [2.0, 14.0],
            "reference_y": [620.0 * math.sin(0.9 * ti - 0.05) for ti in t],
        },
        "REQ-SP-03": {
            "signal": "motor_speed_rad_per_s",
            "unit": "rad/s",
            "t_s": t,
            "y": [110.0 * (1 - math.exp(-ti / 2.0)) for ti in t],
            "bound": {"max": 100.0},
            "window_s": [0.0, 16.0],
        },
    }
    result = {
        "format": "hils-test-result/1",
        "verdict": "fail",
        "run": {
            "id": "20261218-031500-demo-test",
            "campaign": "demo-test",
            "mode": "simulation",
            "status": "stopped",
            "cause": "cycle complete",
            "started_at": "2026-12-18T03:15:00Z",
            "ended_at": "2026-12-18T03:15:17Z",
            "machine": "excavator-20t",
            "machine_sha256": "3f" * 32,
            "campaign_sha256": "a1" * 32,
            "model_version": "0.1.0",
            "bench": "none",
        },
        "settings": {
            "name": "demo-test",
            "steps": [
                {"name": "dig", "kind": "cycle"},
                {"name": "swing profile", "kind": "speed_profile"},
            ],
        },
        "timing": {
            "lateness_us": {"p50": 3.1, "p99": 40.0, "max": 180.0},
            "step_time_us": {"p50": 60.0, "p99": 120.0, "max": 400.0},
            "missed_periods": 0,
            "wall_time_s": 17.2,
        },
        "events": [{"t_s": 16.5, "kind": "trip", "text": "feedback timeout after 20 ms"}],
        "steps": [
            {
                "index": 0,
                "name": "dig",
                "kind": "cycle",
                "start_s": 0.0,
                "end_s": 16.0,
                "status": "completed",
            },
            {
                "index": 1,
                "name": "swing profile",
                "kind": "speed_profile",
                "start_s": None,
                "end_s": None,
                "status": "not reached",
            },
        ],
        "assessments": items,
        "summary": {"total": 5, "passed": 2, "failed": 1, "errors": 1, "warnings": 1},
    }
    return result, plots


def test_report_page_in_chromium(browser: Any, tmp_path: Path) -> None:
    result, plots = _failing_run()
    paths = write_reports(tmp_path, result, plots)
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    try:
        page = ctx.new_page()
        requested: list[str] = []
        page.on("request", lambda r: requested.append(r.url))
        page.goto(paths["html"].as_uri())
        banner = page.get_by_test_id("verdict")
        assert banner.is_visible()
        assert banner.inner_text().startswith("FAIL")
        box = banner.bounding_box()
        first_h2 = page.locator("h2").first.bounding_box()
        assert box and first_h2 and box["y"] < first_h2["y"], "the verdict is above every section"
        svgs = page.locator("svg.plot")
        assert svgs.count() == len(plots)
        for i in range(svgs.count()):
            size = svgs.nth(i).bounding_box()
            assert size and size["width"] > 100 and size["height"] > 50
        assert page.locator("tr.not-reached").count() == 1
        assert requested == [paths["html"].as_uri()], f"the page loaded more: {requested}"
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "test-report.png"), full_page=True)
    finally:
        ctx.close()
