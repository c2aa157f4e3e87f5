"""Logging in as each role: the pages and controls each may use, and the server refusing the
rest anyway (no HILS run here)."""

from __future__ import annotations

import pytest

from .support import shot

NAV = {
    "viewer": [
        "Monitor",
        "Campaigns",
        "Studies",
        "Calibrations",
        "Runs",
        "Compare",
        "Queue",
        "Alarms",
    ],
    "engineer": [
        "Monitor",
        "Campaigns",
        "Studies",
        "Import log",
        "Calibrations",
        "Runs",
        "Compare",
        "Queue",
        "Alarms",
    ],
    "operator": [
        "Console",
        "Monitor",
        "Campaigns",
        "Studies",
        "Import log",
        "Calibrations",
        "Runs",
        "Compare",
        "Queue",
        "Alarms",
    ],
    "admin": [
        "Console",
        "Monitor",
        "Campaigns",
        "Studies",
        "Import log",
        "Calibrations",
        "Runs",
        "Compare",
        "Queue",
        "Alarms",
        "Users",
        "Audit",
    ],
}
HOME = {"viewer": "/monitor", "engineer": "/campaigns", "operator": "/console", "admin": "/console"}


@pytest.mark.parametrize("role", ["viewer", "engineer", "operator", "admin"])
def test_each_role_sees_its_pages_and_controls(page_as, server, role):
    page = page_as(role)
    page.wait_for_url(f"**{HOME[role]}")
    nav = page.get_by_role("navigation", name="Pages").get_by_role("link").all_inner_texts()
    assert nav == NAV[role]
    assert page.get_by_test_id("health-strip").is_visible()
    estop = page.get_by_test_id("estop")
    if role in ("operator", "admin"):
        assert estop.is_visible()
        page.goto(f"{server.base}/console")
        page.get_by_test_id("permissives").wait_for()
        assert page.get_by_test_id("start").is_visible()
        # nothing runs: the e-stop answers at once and says so (one click, no confirmation)
        estop.click()
        page.get_by_text("no HILS run is active").wait_for()
    else:
        assert estop.count() == 0
    shot(page, f"home-{role}")


def test_viewer_cannot_start_or_stop(page_as, server):
    page = page_as("viewer")
    page.goto(f"{server.base}/monitor")
    page.get_by_test_id("monitor-info").wait_for()
    assert page.get_by_test_id("start").count() == 0
    assert page.get_by_test_id("stop").count() == 0
    assert page.get_by_test_id("estop").count() == 0
    page.goto(f"{server.base}/console")
    page.get_by_text("needs the operator role").wait_for()
    page.goto(f"{server.base}/campaigns")
    page.get_by_test_id("campaign-list").wait_for()
    assert page.get_by_test_id("new-campaign").count() == 0
    assert page.get_by_role("button", name="Delete").count() == 0
    assert page.locator("[data-testid^=start-]").count() == 0
    # the server refuses anyway, with the viewer's own session cookie
    cid = server.campaign_id("demo-hils")
    for method, path in (
        ("post", f"/api/campaigns/{cid}/runs"),
        ("post", "/api/estop"),
        ("post", "/api/runs/no-such-run/stop"),
    ):
        # with the console's own Origin, so the server's role check (not the CSRF check) answers
        r = page.request.fetch(
            f"{server.base}{path}", method=method, headers={"Origin": server.base}
        )
        assert r.status in (403, 404), (path, r.status)
        if path != "/api/runs/no-such-run/stop":
            assert r.status == 403 and "role" in r.text(), r.text()
    shot(page, "viewer-campaigns")


def test_engineer_sees_console_refused_and_campaign_forms(page_as, server):
    page = page_as("engineer")
    page.goto(f"{server.base}/console")
    page.get_by_text("needs the operator role").wait_for()
    page.goto(f"{server.base}/campaigns")
    page.get_by_test_id("campaign-list").wait_for()
    assert page.get_by_test_id("new-campaign").is_visible()
    # engineers start simulation runs, not HILS runs
    assert page.get_by_test_id("start-demo-simulation").count() == 1
    assert page.get_by_test_id("start-demo-hils").count() == 0


def test_lost_session_goes_to_login_and_back(page_as, server):
    page = page_as("engineer")
    page.goto(f"{server.base}/runs")
    page.get_by_role("heading", name="Runs").wait_for()
    page.context.clear_cookies()  # the session cookie is gone (expired, revoked)
    page.goto(f"{server.base}/runs?mode=hils")
    page.get_by_test_id("login-form").wait_for()
    assert "next=%2Fruns%3Fmode%3Dhils" in page.url
    page.get_by_label("User name").fill("engineer-user")
    page.get_by_label("Password").fill("e2e-user-password")
    page.get_by_role("button", name="Log in").click()
    page.wait_for_url("**/runs?mode=hils")
    page.get_by_test_id("filter-mode").wait_for()
    assert page.get_by_test_id("filter-mode").input_value() == "hils"


def test_wrong_password_says_so(browser, server):
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    page = ctx.new_page()
    page.goto(f"{server.base}/")
    page.get_by_label("User name").fill("admin")
    page.get_by_label("Password").fill("not-the-password")
    page.get_by_role("button", name="Log in").click()
    page.get_by_text("Wrong user name or password").wait_for()
    shot(page, "login-refused")
    ctx.close()
