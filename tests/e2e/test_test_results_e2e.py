"""Test results in Chromium: a judged run's page, its HTML report, the campaign's history, the
bench queue with its morning summary, and the alarm latch on every page.

A short test campaign (the demo test cut to a 0.5 s hold and a 1.5 s speed profile, simulation
mode, two assessments of which one fails on purpose) is created through ``POST /api/campaigns``
and run for real (a spawned simulation, a few seconds) and judged by the server. Alarms come
from HILS warnings; here three are recorded on that run through ``alarm_latch.record_warning``
in the server's database and pushed by an operator's acknowledgement of one of them.
Screenshots go to tests/e2e/artifacts/test-results-*.png.
"""

from __future__ import annotations

import copy
import time
import tomllib
from pathlib import Path
from typing import Any

from .support import ROOT, ConsoleServer, shot

DEMO_TEST = ROOT / "models" / "campaigns" / "demo-test.toml"
NAME = "short-test-e2e"
ASSESSMENTS = [
    {
        "id": "REQ-SW-02",
        "title": "the speed profile's peak speed",
        "step": "swing",
        "kind": "statistic",
        "signal": "motor_speed_rad_per_s",
        "statistic": "max",
        "min": 50.0,
        "max": 70.0,
    },
    {
        "id": "REQ-FAIL-01",
        "title": "the hold reaches 1000 rad/s (fails on purpose)",
        "step": "hold",
        "kind": "statistic",
        "signal": "motor_speed_rad_per_s",
        "statistic": "max_abs",
        "min": 1000.0,
    },
]


def short_test_document() -> dict[str, Any]:
    doc = copy.deepcopy(tomllib.loads(DEMO_TEST.read_text()))
    doc["campaign"].update(name=NAME, mode="simulation")
    doc["steps"] = [
        {"name": "hold", "kind": "hold", "duration_s": 0.5, "speed_rad_per_s": 0.0},
        {
            "name": "swing",
            "kind": "speed_profile",
            "points": [[0.0, 0.0], [0.7, 60.0], [1.5, 60.0]],
        },
    ]
    doc["assessments"] = copy.deepcopy(ASSESSMENTS)
    doc.pop("sequence", None)
    return doc


def wait_judged(server: ConsoleServer, run_id: str, timeout_s: float = 120.0) -> dict[str, Any]:
    server.wait_run_final(run_id, timeout_s)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        run = server.api("GET", f"/api/runs/{run_id}", token=server.admin())
        if run["verdict"]:
            return dict(run)
        time.sleep(0.5)
    raise TimeoutError(f"run {run_id} not judged after {timeout_s} s")


def record_alarms(server: ConsoleServer, run_id: str) -> None:
    """Three warnings of ``run_id`` in the server's database (as the run manager records a
    HILS run's worker events)."""
    from sqlalchemy import create_engine
    from sqlalchemy.orm import Session

    from hils.app.runs import alarm_latch

    engine = create_engine(f"sqlite:///{server.data_dir / 'data' / 'hils.db'}")
    try:
        with Session(engine) as db:
            for t_s, text in [
                (0.6, "speed_error: 37.6 rad/s above warn 30 rad/s for 200 ms"),
                (1.1, "shaft_torque: 640 N m above warn 620 N m for 20 ms"),
                (1.4, "motor_speed: 216 rad/s above warn 215 rad/s for 20 ms"),
            ]:
                alarm_latch.record_warning(db, run_id, t_s, text)
            db.commit()
    finally:
        engine.dispose()


def test_judged_run_history_queue_and_alarms(page_as: Any, server: ConsoleServer) -> None:
    eng = server.token(*server.add_user("engineer"))
    op = server.token(*server.add_user("operator"))
    campaign = server.api("POST", "/api/campaigns", short_test_document(), token=eng)
    cid = int(campaign["id"])
    run = server.api("POST", f"/api/campaigns/{cid}/runs", token=eng)
    run_id = run["id"]

    page = page_as("engineer")
    page.goto(f"{server.base}/runs/{run_id}")
    verdict = page.get_by_test_id("run-verdict")
    verdict.wait_for()
    judged = wait_judged(server, run_id)
    assert judged["verdict"] == "fail", judged
    page.locator('[data-testid="run-verdict"][data-verdict="fail"]').wait_for(timeout=30_000)
    assert verdict.inner_text() == "FAIL"
    assert "2 assessments: 1 passed, 1 failed" in page.get_by_test_id("verdict-counts").inner_text()
    page.get_by_test_id("assessment").nth(1).wait_for()
    cards = page.get_by_test_id("assessment")
    assert cards.count() == 2
    assert page.locator('[data-assessment="REQ-SW-02"]').get_attribute("data-result") == "pass"
    assert page.locator('[data-assessment="REQ-FAIL-01"]').get_attribute("data-result") == "fail"
    steps = page.get_by_test_id("steps-table")
    assert steps.locator("tbody tr").count() == 2
    assert "completed" in steps.inner_text()
    # each assessment's plot drawn at a real size
    page.locator('[data-testid="assessment-plot"] canvas').nth(1).wait_for()
    for i in range(2):
        box = page.locator('[data-testid="assessment-plot"] canvas').nth(i).bounding_box()
        assert box and box["width"] > 200 and box["height"] > 80, box
    measured = page.locator('[data-assessment="REQ-SW-02"] [data-testid="measured"]').inner_text()
    assert "rad/s" in measured and 50 <= float(measured.split()[0]) <= 70
    page.get_by_test_id("test-result").scroll_into_view_if_needed()
    page.screenshot(path=str(shot(page, "test-results-run")), full_page=True)
    page.get_by_test_id("theme-toggle").click()  # the lab screen's dark theme
    page.locator('[data-testid="assessment-plot"] canvas').nth(1).wait_for()
    page.get_by_test_id("test-result").screenshot(path=str(shot(page, "test-results-run-dark")))
    page.get_by_test_id("theme-toggle").click()

    # the HTML report in a new tab, the downloads named
    with page.expect_popup() as pop:
        page.get_by_test_id("report-html").click()
    report = pop.value
    report.wait_for_load_state()
    assert "FAIL" in report.content() and "REQ-FAIL-01" in report.content()
    report.close()
    xml_href = page.get_by_test_id("report-xml").get_attribute("href")
    assert xml_href and xml_href.endswith(f"/api/runs/{run_id}/report.xml")
    with page.expect_download() as dl:
        page.get_by_test_id("report-json").click()
    assert dl.value.suggested_filename == f"{run_id}-test-result.json"

    # the runs list has the verdict
    page.goto(f"{server.base}/runs")
    row = page.locator(f'tr[data-run="{run_id}"]')
    row.locator('[data-verdict="fail"]').wait_for()

    # the campaign's history, from its run page link
    page.goto(f"{server.base}/runs/{run_id}")
    page.get_by_test_id("history-link").click()
    page.get_by_test_id("trends").wait_for()
    assert page.get_by_test_id("trend").count() == 2
    assert page.locator(f'[data-testid="history-runs"] tr[data-run="{run_id}"]').is_visible()
    page.locator('[data-testid="trend"] canvas').nth(1).wait_for()
    shot(page, "test-results-history")

    # a new version of the campaign (its description): the queue's runs run version 2
    doc = short_test_document()
    doc["campaign"]["description"] = "the short test, version 2"
    assert server.api("PUT", f"/api/campaigns/{cid}", doc, token=eng)["version"] == 2

    # the bench queue, as an operator: two runs of the short campaign in simulation
    opage = page_as("operator")
    opage.goto(f"{server.base}/queue")
    opage.get_by_test_id("queue-state").wait_for()
    opage.get_by_test_id("queue-campaign").select_option(str(cid))
    opage.get_by_test_id("queue-repetitions").fill("2")
    opage.get_by_test_id("queue-mode").select_option("simulation")
    opage.get_by_test_id("queue-add-button").click()
    opage.locator('[data-testid="queue-items"] tr[data-state="queued"]').wait_for()
    shot(opage, "test-results-queue-queued")
    opage.get_by_test_id("queue-start").click()
    opage.locator('[data-testid="queue-state"][data-state="running"]').wait_for(timeout=30_000)
    opage.get_by_test_id("queue-progress").wait_for()
    shot(opage, "test-results-queue-running")
    opage.locator('[data-testid="queue-items"] tr[data-state="done"]').wait_for(timeout=180_000)
    item = opage.locator('[data-testid="queue-items"] tr[data-state="done"]')
    item.locator('[data-verdict="fail"]').nth(1).wait_for(timeout=60_000)
    opage.locator('[data-testid="queue-state"][data-state="idle"]').wait_for(timeout=60_000)
    shot(opage, "test-results-queue-done")
    # a viewer sees it read-only
    vpage = page_as("viewer")
    vpage.goto(f"{server.base}/queue")
    vpage.locator('[data-testid="queue-items"] tr[data-state="done"]').wait_for()
    assert vpage.get_by_test_id("queue-start").count() == 0
    assert vpage.get_by_test_id("queue-add").count() == 0
    # the morning summary
    opage.get_by_test_id("summary-link").click()
    opage.get_by_test_id("summary-runs").wait_for()
    assert opage.locator('[data-testid="summary-runs"] tbody tr').count() == 2
    counts = opage.get_by_test_id("summary-counts")
    assert counts.locator('[data-verdict="fail"] b').inner_text() == "2"
    shot(opage, "test-results-summary")
    # the history now has the three judged runs, reached from the campaign page
    opage.goto(f"{server.base}/campaigns/{cid}")
    opage.get_by_test_id("campaign-history").click()
    opage.locator('[data-testid="history-runs"] tbody tr').nth(2).wait_for()
    assert opage.get_by_test_id("trend").count() == 2
    versions = opage.locator('[data-testid="history-runs"] tbody tr td:nth-child(3)')
    assert versions.all_inner_texts() == ["v2", "v2", "v1"]
    opage.locator('[data-testid="trend"] .u-over').nth(0).hover()  # the middle run of three
    hover = opage.get_by_test_id("trend-hover").nth(0)
    assert hover.inner_text().startswith("#2 run "), hover.inner_text()
    shot(opage, "test-results-history-3")

    # alarms: three latched, one acknowledged through the API (which pushes the latch)
    record_alarms(server, run_id)
    alarms = server.api("GET", "/api/alarms", token=op)
    assert len(alarms) == 3
    server.api("POST", f"/api/alarms/{alarms[-1]['id']}/acknowledge", {"note": "seen"}, token=op)
    vpage.get_by_test_id("alarm-strip").wait_for()
    assert vpage.get_by_test_id("alarm-count").inner_text() == "2 alarms latched"
    assert vpage.get_by_test_id("ack-alarms").count() == 0
    opage.get_by_test_id("alarm-strip").wait_for()
    shot(opage, "test-results-alarm-strip")
    opage.get_by_label("Acknowledgement note").fill("checked the torque meter")
    opage.get_by_test_id("ack-alarms").click()
    opage.get_by_test_id("alarm-strip").wait_for(state="detached")
    vpage.get_by_test_id("alarm-strip").wait_for(state="detached")
    opage.goto(f"{server.base}/alarms")
    opage.get_by_test_id("alarm-list").wait_for()
    acked = opage.get_by_test_id("acked")
    assert acked.count() == 3
    text = opage.get_by_test_id("alarm-list").inner_text()
    assert "by operator-user" in text and "checked the torque meter" in text and "seen" in text
    shot(opage, "test-results-alarms")


def test_no_history_yet_says_so(page_as: Any, server: ConsoleServer) -> None:
    page = page_as("viewer")
    cid = server.campaign_id("demo-simulation")
    page.goto(f"{server.base}/campaigns/{cid}/history")
    page.get_by_test_id("history-empty").wait_for()
    assert Path(shot(page, "test-results-history-empty")).is_file()
