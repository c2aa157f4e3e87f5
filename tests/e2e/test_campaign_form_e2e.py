"""An engineer creates a campaign in the browser: the server's validation messages appear at
the field they name, fixing them saves; then edit and duplicate."""

from __future__ import annotations

import re

from .support import shot


def _field(page, path):
    return page.locator(f'[name="{path}"]')


def _error_at(page, path):
    return page.locator(f'[data-field-error="{path}"]')


def test_create_campaign_with_a_validation_error_then_fix_it(page_as, server):
    page = page_as("engineer")
    page.get_by_test_id("new-campaign").click()
    page.get_by_test_id("campaign-form").wait_for()
    page.get_by_test_id("cycle-preview").locator("canvas").first.wait_for()  # the cycle's inputs
    page.get_by_test_id("machine-overrides").locator(
        "summary", has_text="motor"
    ).first.wait_for()  # declarations

    _field(page, "campaign.name").fill("e2e-long-hils")
    _field(page, "campaign.mode").select_option("hils")
    _field(page, "campaign.repetitions").fill("3")
    _field(page, "solver.dt_s").fill("5")  # far above the bench period
    page.get_by_test_id("save-campaign").click()
    err = _error_at(page, "solver.dt_s")
    err.wait_for()
    assert re.search(r"between .* s", err.inner_text()), err.inner_text()
    assert _field(page, "solver.dt_s").get_attribute("aria-invalid") == "true"
    shot(page, "campaign-validation-error")

    # fix it; a limit above the bench's rating is refused at its own field
    _field(page, "solver.dt_s").fill("0.001")
    _field(page, "limits.motor_speed.trip_rad_per_s").fill("300")
    page.get_by_test_id("save-campaign").click()
    lim = _error_at(page, "limits.motor_speed.trip_rad_per_s")
    lim.wait_for()
    assert "bench rating" in lim.inner_text()
    assert _error_at(page, "solver.dt_s").count() == 0

    # an override that breaks the machine's declared range is refused at that parameter
    _field(page, "limits.motor_speed.trip_rad_per_s").fill("")
    page.get_by_label("Find a parameter").fill("rotor_inertia")
    _field(page, "machine_overrides.motor.rotor_inertia_kg_m2").fill("-1")
    page.get_by_test_id("save-campaign").click()
    ov = _error_at(page, "machine_overrides.motor.rotor_inertia_kg_m2")
    ov.wait_for()
    shot(page, "campaign-override-error")

    _field(page, "machine_overrides.motor.rotor_inertia_kg_m2").fill("")
    page.get_by_test_id("save-campaign").click()
    page.wait_for_url(re.compile(r"/campaigns/\d+\?saved=1"))
    page.get_by_test_id("saved").wait_for()
    saved = next(
        c
        for c in server.api("GET", "/api/campaigns", token=server.admin())
        if c["name"] == "e2e-long-hils"
    )
    assert saved["mode"] == "hils"
    assert saved["document"]["campaign"]["repetitions"] == 3
    assert saved["document"]["solver"]["dt_s"] == 0.001
    shot(page, "campaign-saved")

    # edit, then duplicate
    _field(page, "campaign.description").fill("three cycles back to back")
    page.get_by_test_id("save-campaign").click()
    page.get_by_test_id("saved").filter(has_text="Saved e2e-long-hils").wait_for()
    page.get_by_role("button", name="Duplicate").click()
    page.get_by_role("heading", name="Campaign e2e-long-hils-copy").wait_for()
    assert _field(page, "campaign.description").input_value() == "three cycles back to back"
    page.goto(f"{server.base}/campaigns")
    page.locator('[data-campaign="e2e-long-hils-copy"]').wait_for()


def test_a_taken_name_is_refused_at_the_name(page_as, server):
    page = page_as("engineer")
    page.goto(f"{server.base}/campaigns/new")
    _field(page, "campaign.name").fill("demo-hils")
    page.get_by_test_id("save-campaign").click()
    err = _error_at(page, "campaign.name")
    err.wait_for()
    assert "exists" in err.inner_text()
