"""An engineer makes a campaign a test in the browser: a hold and a wait step, an assessment
under its step; the server's messages appear at the step's and the assessment's own fields
(``steps[1].timeout_s``, ``assessments[0].max``), fixing them saves, and a reload shows the
steps as they were stored."""

from __future__ import annotations

import re

from .support import shot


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
    assert editor.locator(".step-card").count() == 2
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
    page.get_by_test_id(f"assess-group-{hold_name}").locator('[data-testid="assessment-0"]').wait_for()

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
    assert [s["kind"] for s in doc["steps"]] == ["hold", "wait"]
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
    assert "2 steps, 1 assessment" in page.get_by_test_id("sequence-summary").inner_text()
    editor.scroll_into_view_if_needed()
    page.get_by_test_id("sequence-editor").screenshot(
        path=str(shot(page, "sequence-editor").parent / "sequence-editor.png")
    )
