"""An engineer makes a campaign a test in the browser: a hold and a wait step, an assessment
under its step; the server's messages appear at the step's and the assessment's own fields
(``steps[1].timeout_s``, ``assessments[0].max``), fixing them saves, and a reload shows the
steps as they were stored. Then a test run live (its rows fed through the real hub): the
console's step progress and the step bands on the plots."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from .support import ROOT, login, shot


def _field(page, path):
    return page.locator(f'[name="{path}"]')


def _error_at(page, path):
    return page.locator(f'[data-field-error="{path}"]')


def test_sequence_editor_steps_assessment_errors_and_reload(page_as, server):
    page = page_as("engineer", {"width": 1400, "height": 1100})
    page.get_by_test_id("new-campaign").click()
    page.get_by_test_id("campaign-form").wait_for()
    editor = page.get_by_test_id("sequence-editor")
    summary = page.get_by_test_id("sequence-summary")
    assert "no steps: the cycle is played" in summary.inner_text()
    _field(page, "campaign.name").fill("e2e-sequence")
    summary.click()  # the collapsed section opens

    page.get_by_test_id("add-step-kind").select_option("hold")
    page.get_by_test_id("add-step").click()
    page.get_by_test_id("add-step-kind").select_option("wait")
    page.get_by_test_id("add-step").click()
    page.get_by_test_id("add-step-kind").select_option("speed_profile")
    page.get_by_test_id("add-step").click()
    assert editor.locator(".step-card").count() == 3
    _field(page, "steps[2].points[1][1]").wait_for()  # the profile's points: a table
    hold_name = _field(page, "steps[0].name").input_value()
    _field(page, "steps[0].duration_s").fill("1.5")
    _field(page, "steps[1].timeout_s").fill("0")  # refused by the server: > 0
    # the limits are the one limit spec: shown for a test also in simulation mode
    page.get_by_test_id("limits").wait_for()

    # an assessment under the hold step, with no bound yet (the server asks for one)
    page.get_by_test_id(f"add-assessment-{hold_name}").click()
    card = page.get_by_test_id("assessment-0")
    card.wait_for()
    assert _field(page, "assessments[0].step").input_value() == hold_name
    page.get_by_test_id(f"assess-group-{hold_name}").locator(
        '[data-testid="assessment-0"]'
    ).wait_for()

    page.get_by_test_id("save-campaign").click()
    err = _error_at(page, "steps[1].timeout_s")
    err.wait_for()
    assert "> 0" in err.inner_text(), err.inner_text()
    assert _field(page, "steps[1].timeout_s").get_attribute("aria-invalid") == "true"
    bound = _error_at(page, "assessments[0].max")
    bound.wait_for()
    assert "bound is required" in bound.inner_text(), bound.inner_text()
    page.get_by_test_id("step-1").scroll_into_view_if_needed()
    shot(page, "sequence-editor-errors")

    # fix: a timeout, and the limit level of the campaign as the bound (resolved beside it)
    _field(page, "steps[1].timeout_s").fill("3")
    assert _error_at(page, "steps[1].timeout_s").count() == 0  # changed: its message goes
    _field(page, "assessments[0].limit").select_option("shaft_torque.warn")
    resolved = page.get_by_test_id("limit-resolved-0")
    assert re.search(r"= 6\d\d(\.\d+)? N m", resolved.inner_text()), resolved.inner_text()
    _field(page, "limits.shaft_torque.warn_Nm").fill("600")
    assert "= 600 N m (campaign)" in resolved.inner_text()
    page.get_by_test_id("save-campaign").click()
    page.wait_for_url(re.compile(r"/campaigns/\d+\?saved=1"))
    page.get_by_test_id("saved").wait_for()

    cid = server.campaign_id("e2e-sequence")
    doc = server.api("GET", f"/api/campaigns/{cid}", token=server.admin())["document"]
    assert [s["kind"] for s in doc["steps"]] == ["hold", "wait", "speed_profile"]
    assert doc["steps"][2]["points"] == [[0.0, 0.0], [1.0, 100.0], [2.0, 0.0]]
    assert doc["steps"][0]["duration_s"] == 1.5
    assert doc["steps"][1]["timeout_s"] == 3.0
    assert doc["assessments"][0]["limit"] == "shaft_torque.warn"
    assert doc["assessments"][0]["step"] == hold_name
    assert doc["limits"]["shaft_torque"]["warn_Nm"] == 600.0

    page.reload()
    page.get_by_test_id("campaign-form").wait_for()
    page.get_by_test_id("step-1").wait_for()
    assert _field(page, "steps[0].name").input_value() == hold_name
    assert _field(page, "steps[1].timeout_s").input_value() == "3"
    assert page.get_by_test_id("step-1").locator(".step-kind").inner_text() == "wait"
    assert "3 steps, 1 assessment" in page.get_by_test_id("sequence-summary").inner_text()

    # reorder: the profile before the wait; saved in that order
    page.get_by_role("button", name="Move step 3 up").click()
    assert page.get_by_test_id("step-1").locator(".step-kind").inner_text() == "speed_profile"
    page.get_by_test_id("save-campaign").click()
    page.get_by_test_id("saved").filter(has_text="Saved e2e-sequence").wait_for()
    doc = server.api("GET", f"/api/campaigns/{cid}", token=server.admin())["document"]
    assert [s["kind"] for s in doc["steps"]] == ["hold", "speed_profile", "wait"]
    editor.scroll_into_view_if_needed()
    page.get_by_test_id("sequence-editor").screenshot(
        path=str(shot(page, "sequence-editor").parent / "sequence-editor.png")
    )


# ---------------------------------------------------------------- a test run, live


@pytest.fixture(scope="module")
def live_console(prerequisites, tmp_path_factory):
    from .live_feed import InProcessConsole

    console = InProcessConsole(tmp_path_factory.mktemp("sequence-live")).start()
    try:
        yield console
    finally:
        console.stop()


def _step_feed(console, run_id):
    """A live feed of the demo test: the rows carry the worker's step_index and step_time_s
    (dig 0-16 s, settle 16-17.2 s, load the bucket, loaded swing 17.2-22.7 s, ...), and the
    run's row holds the demo campaign (its [[steps]]: the names and nominal lengths)."""
    import tomllib

    from hils.app.core.tables import User
    from hils.app.runs.run_store import create_run
    from hils.realtime.campaign import parse_campaign

    from .live_feed import LIVE_COLUMNS, LiveFeed

    starts = np.array([0.0, 16.0, 17.2, 17.2, 22.7])  # the steps' actual starts [s]
    campaign = parse_campaign(tomllib.loads((ROOT / "models/campaigns/demo-test.toml").read_text()))
    with console.app.state.session_factory() as db:
        admin = db.query(User).filter_by(username="admin").one()
        create_run(db, run_id, campaign, None, admin, console.data_dir / run_id)

    class StepFeed(LiveFeed):
        columns = (*LIVE_COLUMNS, "step_index", "step_time_s")

        def start(self):
            self.t_s = 14.0  # near the end of the digging cycle: the next steps come soon
            hub = self.console.hub
            publish = hub.publish_run
            hub.publish_run = lambda rid, mode, _cols, *a, **k: publish(
                rid, mode, self.columns, *a, **k
            )
            try:
                return super().start()
            finally:
                hub.publish_run = publish

        def _rows(self, n):
            rows = super()._rows(n)
            t = rows[:, 0]
            k = np.searchsorted(starts, t, side="right") - 1
            k[t >= 23.2] = -1  # the fault step ended the run
            return np.column_stack([rows, k.astype(float), np.where(k >= 0, t - starts[k], 0.0)])

    return StepFeed(console, run_id=run_id, duration_s=32.0).start()


def test_live_step_progress_and_step_bands(browser, live_console):
    ctx = browser.new_context(viewport={"width": 1400, "height": 900})
    feed = None
    try:
        page = ctx.new_page()
        page.set_default_timeout(30_000)
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.add_init_script("localStorage.setItem('hils.3d', 'off')")
        user, password = live_console.add_user("operator")
        login(page, live_console.base, user, password)
        page.goto(f"{live_console.base}/console")
        page.get_by_test_id("no-live-run").wait_for()
        feed = _step_feed(live_console, f"seq-{time.monotonic_ns() % 10**8}")
        text = page.get_by_test_id("step-progress-text")
        text.filter(has_text="step 1 of 5: dig (cycle)").wait_for()
        assert re.search(r"— 1\d\.\d / 16\.0 s, about \d+\.\d s left", text.inner_text()), (
            text.inner_text()
        )
        # the wait step comes after 16 s of plant time (the feed plays in real time)
        text.filter(has_text="step 2 of 5: settle (wait)").wait_for(timeout=15_000)
        assert "/ 3.0 s" in text.inner_text()
        page.wait_for_timeout(800)  # a few frames with both bands
        shot(page, "sequence-live-progress")
        assert not errors, errors
    finally:
        ctx.close()
        if feed is not None:
            feed.stop()


def _finished_test_run(console, run_id):
    """A finished run of the demo test in the console's database, its trace with the worker's
    step_index (the steps' actual starts as in ``_step_feed``) and torques near the limits."""
    import tomllib
    from datetime import UTC, datetime, timedelta

    from hils.app.core.tables import Run
    from hils.app.runs.run_store import apply_final_record
    from hils.realtime.campaign import parse_campaign
    from hils.traces import write_trace

    starts = np.array([0.0, 16.0, 17.2, 17.2, 22.7])
    t = np.arange(0.0, 23.2, 0.002)
    k = np.searchsorted(starts, t, side="right") - 1
    w = 2 * np.pi / 16.0
    speed = np.where(
        t < 16, 130 * np.sin(w * t), np.where(t < 17.2, 0.0, 120 * np.sin(np.pi * (t - 17.2) / 5.5))
    )
    torque = 560 * np.cos(w * t) * (t < 16) + 300 * (t >= 17.2)
    trace = {
        "time_s": t,
        "speed_request_rad_per_s": speed,
        "speed_measured_rad_per_s": speed * 0.98,
        "torque_command_Nm": torque,
        "torque_measured_Nm": torque * 0.95,
        "boom_stroke_m": 0.8 + 0.3 * np.sin(w * t),
        "step_index": k.astype(float),
        "step_time_s": t - starts[k],
    }
    run_dir = console.data_dir / "data" / "runs" / run_id
    write_trace(run_dir / "trace.parquet", trace)
    campaign = parse_campaign(tomllib.loads((ROOT / "models/campaigns/demo-test.toml").read_text()))
    ended = datetime.now(UTC)
    record = {
        "status": "stopped",
        "cause": "sequence complete",
        "statistics": {"plant_time_s": float(t[-1]), "periods": len(t), "missed_periods": 0},
        "events": [],
        "started_at": (ended - timedelta(seconds=float(t[-1]))).isoformat(),
        "ended_at": ended.isoformat(),
    }
    with console.app.state.session_factory() as db:
        row = Run(
            id=run_id,
            campaign_name=campaign.name,
            document=campaign.to_dict(),
            mode="hils",
            status="created",
            cause="",
            run_dir=str(run_dir),
        )
        db.add(row)
        apply_final_record(db, row, record)
        db.commit()


def test_finished_test_run_plots_show_steps_and_limits(browser, live_console):
    run_id = f"seq-done-{time.monotonic_ns() % 10**8}"
    _finished_test_run(live_console, run_id)
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    try:
        page = ctx.new_page()
        page.set_default_timeout(30_000)
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.add_init_script("localStorage.setItem('hils.3d', 'off')")
        user, password = live_console.add_user("viewer")
        login(page, live_console.base, user, password)
        page.goto(f"{live_console.base}/runs/{run_id}")
        plots = page.locator(".run-plots figure.plot")
        try:
            plots.first.locator("canvas").wait_for()
        finally:
            shot(page, "sequence-run-plots")
        page.wait_for_timeout(800)
        ids = [plots.nth(i).get_attribute("data-plot") for i in range(plots.count())]
        assert ids == ["run-rad/s", "run-N m", "run-m"], ids  # step_index is fetched, not plotted
        shot(page, "sequence-run-plots")
        assert not errors, errors
    finally:
        ctx.close()
