"""An engineer defines a study in the browser, runs it on the embedded Dask cluster and reads it.

The form is built from the campaign's parameter declarations; a range outside a parameter's
declared range comes back from the server at that parameter's field (``parameters[0].min``);
fixed, the study saves, runs (the progress says "n / n points"), and its results appear: the
sortable table, the scatter and parallel-coordinates plots, the sensitivity panel (a note: six
LHS points are too few for indices), a point's panel with its values and trace, and a campaign
made from that point opens in the campaign editor with the point's values as its overrides. A
viewer sees the study and its results but no control; the server refuses a viewer's run anyway.
"""

from __future__ import annotations

import re
import time

from .support import shot

STIFFNESS = "reducer.torsional_stiffness_N_m_per_rad"
PAYLOAD = "linkage.bucket.payload_mass_kg"


def _wait_until(fn, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = fn()
        if v:
            return v
        time.sleep(0.25)
    raise AssertionError(f"timed out waiting for {what}")


def test_a_study_from_the_form_to_a_campaign(page_as, server):
    page = page_as("engineer", {"width": 1400, "height": 1100})
    page.goto(f"{server.base}/studies")
    page.get_by_test_id("studies-list").wait_for()
    page.get_by_test_id("new-study").click()
    page.get_by_test_id("study-name").fill("e2e-study")
    page.get_by_test_id("study-campaign").select_option("demo-simulation")
    page.get_by_test_id("study-design").select_option("lhs")
    page.get_by_test_id("study-samples").fill("6")

    rows = page.get_by_test_id("param-row")
    page.get_by_test_id("add-param").click()
    rows.nth(0).get_by_test_id("param-key").select_option(STIFFNESS)
    assert "N m/rad" in rows.nth(0).get_by_test_id("param-unit").inner_text()  # N_m_per_rad
    rows.nth(0).get_by_test_id("param-min").fill("-1")  # outside the declared range (> 0)
    rows.nth(0).get_by_test_id("param-max").fill("1e8")
    page.get_by_test_id("add-param").click()
    rows.nth(1).get_by_test_id("param-key").select_option(PAYLOAD)
    rows.nth(1).get_by_test_id("param-min").fill("0")
    rows.nth(1).get_by_test_id("param-max").fill("1440")
    assert "6" in page.get_by_test_id("study-points").inner_text()

    page.get_by_test_id("save-study").click()
    err = page.locator('[data-field-error="parameters[0].min"]')
    err.wait_for(timeout=30_000)
    assert "> 0" in err.inner_text(), err.inner_text()
    shot(page, "study-form-error")

    rows.nth(0).get_by_test_id("param-min").fill("2.5e7")
    page.get_by_test_id("save-study").click()
    page.wait_for_url(re.compile(r"/studies/\d+"))
    study_id = int(re.search(r"/studies/(\d+)", page.url).group(1))

    page.get_by_test_id("run-study").click()
    progress = page.get_by_test_id("study-progress")
    _wait_until(lambda: "6 / 6 points" in progress.inner_text(), 240, "the study's six points")
    _wait_until(
        lambda: (
            server.api("GET", f"/api/studies/{study_id}", token=server.admin())["state"]
            == "completed"
        ),
        60,
        "the study completed",
    )
    study = server.api("GET", f"/api/studies/{study_id}", token=server.admin())
    assert study["progress"]["failed"] == 0, study

    table = page.get_by_test_id("results-table")
    _wait_until(lambda: table.locator("tbody tr").count() == 6, 30, "six result rows")
    page.get_by_test_id("scatter-plot").wait_for()
    page.get_by_test_id("parallel-plot").wait_for()
    page.get_by_test_id("sensitivity-bars").or_(
        page.get_by_test_id("sensitivity-note")
    ).first.wait_for()
    page.locator("#results-title").evaluate("e => e.scrollIntoView()")  # the results
    shot(page, "study-results")

    # brushing: a drag along the first axis (the stiffness) keeps the points inside its range
    axis = page.get_by_test_id("parallel-axis").first
    box = axis.bounding_box()
    cx = box["x"] + box["width"] / 2
    page.mouse.move(cx, box["y"] + 6)
    page.mouse.down()
    page.mouse.move(cx, box["y"] + box["height"] * 0.5, steps=5)
    page.mouse.up()
    kept = page.get_by_test_id("brush-filter")
    kept.wait_for()
    assert "torsional_stiffness_N_m_per_rad" in kept.inner_text(), kept.inner_text()
    assert 0 < int(kept.get_attribute("data-count")) <= 6
    shot(page, "study-brush")
    page.get_by_test_id("clear-brushes").click()
    kept.wait_for(state="detached")

    page.get_by_test_id("open-point-0").click()
    panel = page.get_by_test_id("point-panel")
    panel.wait_for()
    assert STIFFNESS in panel.get_by_test_id("point-values").inner_text()
    point = server.api("GET", f"/api/studies/{study_id}/points/0", token=server.admin())
    assert point["status"] == "ok" and point["figures"]["shaft_torque_peak_Nm"] > 100.0

    page.once("dialog", lambda d: d.accept("e2e-study-point-0"))
    page.get_by_test_id("make-campaign").click()
    page.wait_for_url(re.compile(r"/campaigns/\d+"))
    made = next(
        c
        for c in server.api("GET", "/api/campaigns", token=server.admin())
        if c["name"] == "e2e-study-point-0"
    )
    overrides = made["document"]["machine_overrides"]
    assert overrides[STIFFNESS] == point["values"][STIFFNESS]
    assert overrides[PAYLOAD] == point["values"][PAYLOAD]

    viewer = page_as("viewer")
    viewer.goto(f"{server.base}/studies/{study_id}")
    viewer.get_by_test_id("results-table").wait_for()
    assert viewer.get_by_test_id("run-study").count() == 0
    assert viewer.get_by_test_id("save-study").count() == 0
    origin = {"Origin": server.base}
    r = viewer.request.post(
        f"{server.base}/api/studies/{study_id}/run", headers=origin, data={"fresh": False}
    )
    assert r.status == 403
