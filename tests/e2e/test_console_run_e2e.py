"""The whole operator flow in real Chromium against the real server and the virtual bench:
start a HILS run from the console, see the live plots update and the 3D view connect, a note,
a viewer watching who cannot start or stop, stop; review the run (plots, record, 3D replay),
compare it with a simulation run, export it."""

from __future__ import annotations

import time
import warnings

import pytest

from .support import shot

pytestmark = pytest.mark.usefixtures("realtime_lock")

LONG = "e2e-hils-30x"  # the demo cycle 30 times: 480 s; the flow took 130 s here, loaded
SHARED_HOST_BENCH = "virtual-bench-shared-host"


@pytest.fixture(scope="module")
def long_campaign(server) -> int:
    demo = next(
        c
        for c in server.api("GET", "/api/campaigns", token=server.admin())
        if c["name"] == "demo-hils"
    )
    doc = demo["document"]
    doc["campaign"] = {**doc["campaign"], "name": LONG, "repetitions": 30}
    # the browser shares this 2-vCPU VM with the loop: a bench with 100 ms watchdogs (the file
    # says why); the 20 ms bench's behaviour under load is the integration tests' and the soak's
    doc["bench"]["name"] = SHARED_HOST_BENCH
    return int(server.api("POST", "/api/campaigns", doc, server.admin())["id"])


@pytest.fixture
def no_run_left_running(server):
    """A failed attempt leaves its 480 s run going, or a tripped run latched: stop it and
    acknowledge the trip, so that a rerun (``make test`` reruns a failed real-time test once)
    starts from an idle bench, not a red permissive."""
    yield
    final = {"completed", "stopped", "faulted", "aborted", "failed"}
    for run in server.api("GET", "/api/runs?limit=20", token=server.admin()):
        if run["status"] not in final:
            try:
                server.api("POST", f"/api/runs/{run['id']}/stop", token=server.admin())
            except Exception:  # not stoppable yet (starting): the e-stop ends it
                server.api("POST", "/api/estop", token=server.admin())
            server.wait_run_final(run["id"], 60)
    # a run that tripped (a host stall on a loaded CI machine) latches: the rerun's operator
    # acknowledges it as one would at the console (audited), else its permissives stay red
    latch = server.api("GET", "/api/trips/latched", token=server.admin())
    if latch:
        note = {"note": "e2e: the failed attempt's trip, acknowledged before the rerun"}
        server.api("POST", f"/api/runs/{latch['run_id']}/acknowledge", note, server.admin())


def _redraws(page) -> int:
    return int(page.evaluate("() => (window.__hilsPlotPerf || {redraws: 0}).redraws"))


def _wait_until(fn, timeout_s: float, what: str):
    """Functional waits, not timing: during a run the loop holds one core and the bench runs
    at SCHED_FIFO on the other, so this browser gets what is left (CI saw a page answer
    Playwright's calls tens of seconds late); the live figures are the benchmarks' job."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = fn()
        if v:
            return v
        time.sleep(0.25)
    raise AssertionError(f"timed out waiting for {what}")


def test_hils_run_from_the_console_to_the_comparison(
    page_as, server, long_campaign, no_run_left_running
):
    t_start = time.monotonic()

    def step(what: str) -> None:
        print(f"{time.monotonic() - t_start:7.1f} s  {what}")

    op = page_as("operator")
    viser_log: list[str] = []
    op.on("console", lambda m: viser_log.append(m.text))
    op.goto(f"{server.base}/console")
    op.get_by_test_id("campaign-select").select_option(str(long_campaign))
    checks = op.get_by_test_id("permissives").locator("li")
    _wait_until(
        lambda: (
            checks.count() >= 3
            and all(checks.nth(i).get_attribute("data-ok") == "1" for i in range(checks.count()))
        ),
        30,
        "every start permissive green",
    )

    viewer = page_as("viewer")
    # a remote viewer without the 3D view: one software-rendered WebGL page (the operator's) is
    # what this 2-core machine affords next to the real-time loop
    viewer.add_init_script("localStorage.setItem('hils.3d', 'off')")
    viewer.goto(f"{server.base}/monitor")
    viewer.get_by_test_id("monitor-info").wait_for()

    # the 3D view connects (viser's client in the iframe, through the same login)
    frame = op.frame_locator('[data-testid="viser-frame"]')
    frame.locator("canvas").first.wait_for(timeout=60_000)
    _wait_until(lambda: any("Connected!" in m for m in viser_log), 60, "viser's 'Connected!'")
    shot(op, "console-before-start")
    # Software WebGL (SwiftShader: this machine has no GPU) animating the 3D view at 30 Hz takes
    # the CPU the 1 kHz loop needs on these 2 cores: with it on, runs here tripped on a bench
    # feedback timeout (frontend_bench.py measures it). Off for the live part of the test.
    op.get_by_role("button", name="Hide 3D").click()
    assert op.locator('[data-testid="viser-frame"]').count() == 0

    step("start")
    op.get_by_test_id("start").click()
    op.get_by_test_id("console-info").wait_for()
    run_id = op.get_by_test_id("console-info").get_by_role("link").inner_text().split()[-1]
    op.get_by_test_id("run-state").filter(has_text="running").wait_for(timeout=120_000)

    step("the plots update")
    # the plots update from the live stream (counts of batches and redraws, not frame timing)
    data0, draws0 = op.evaluate("() => window.__hilsLive.dataVersion"), _redraws(op)
    _wait_until(
        lambda: op.evaluate("() => window.__hilsLive.dataVersion") > data0 + 20, 30, "live batches"
    )
    _wait_until(lambda: _redraws(op) >= draws0 + 3, 30, "plot redraws")
    assert op.evaluate("() => window.__hilsPlotPerf.lastPoints") > 100
    assert op.get_by_test_id("step-p99").inner_text().endswith("µs")
    # "live link up" also means fresh data (age and display lag <= 1 s, on the server's clock).
    # On a starved CI host (its loop on one core, the bench at SCHED_FIFO on the other, the
    # server and two Chromium pages in what is left) the page is truly behind and says "live
    # data late"/"stale" with the figures: that is the truthful state, so it is a warning here,
    # not a failure; the freshness figures are measured by frontend_bench.py. What must hold
    # is the link itself: open, never lost, closed or unauthorized during the run.
    link = op.get_by_test_id("live-link")
    seen: list[str] = []

    def fresh() -> bool:
        seen.append(f"{link.get_attribute('data-level')}: {' '.join(link.inner_text().split())}")
        return seen[-1].startswith("ok:") and "live link up" in seen[-1]

    try:
        _wait_until(fresh, 30, "live link up")
    except AssertionError:
        warnings.warn(
            "the live-link cell never said 'live link up' within 30 s on this host: "
            + " | ".join(seen[-6:]),
            stacklevel=1,
        )
    for cell in seen:
        assert not any(w in cell for w in ("lost", "closed", "log in again")), cell

    step("a note during")
    # a note during the run goes on the timeline
    op.get_by_label("Note").fill("e2e: swing to the left looks smooth")
    op.get_by_role("button", name="Add note").click()
    _wait_until(lambda: op.get_by_label("Note").input_value() == "", 30, "the note stored")
    time.sleep(1.0)
    shot(op, "console-live-run")

    step("a viewer watches")
    # a viewer watches: data age, no controls, and the server refuses them anyway
    viewer.get_by_test_id("data-age").filter(has_text=" s").wait_for()
    _wait_until(
        lambda: float(viewer.get_by_test_id("data-age").inner_text().split()[0]) < 2.0,
        30,
        "fresh data",
    )
    _wait_until(
        lambda: viewer.get_by_text("e2e: swing to the left").count() > 0,
        30,
        "the note on the monitor",
    )
    assert (
        viewer.get_by_test_id("start").count() == 0 and viewer.get_by_test_id("stop").count() == 0
    )
    origin = {"Origin": server.base}  # the Origin check passes: the role check answers
    assert (
        viewer.request.post(f"{server.base}/api/runs/{run_id}/stop", headers=origin).status == 403
    )
    assert viewer.request.post(f"{server.base}/api/estop", headers=origin).status == 403
    shot(viewer, "monitor-live-run")

    step("zooming pauses")
    # zooming pauses every plot; back to live resumes
    box = op.locator('[data-plot="speed"] .u-over').bounding_box()
    op.mouse.move(box["x"] + box["width"] * 0.3, box["y"] + box["height"] / 2)
    op.mouse.down()
    op.mouse.move(box["x"] + box["width"] * 0.6, box["y"] + box["height"] / 2, steps=5)
    op.mouse.up()
    op.get_by_test_id("view-mode").filter(has_text="PAUSED").wait_for()
    op.get_by_test_id("live-toggle").click()
    op.get_by_test_id("view-mode").filter(has_text="LIVE").wait_for()

    step("stop: a controlled")
    # stop: a controlled stop
    now = server.api("GET", f"/api/runs/{run_id}", token=server.admin())
    assert now["status"] == "running", f"the HILS run ended early: {now['status']}, {now['cause']}"
    op.get_by_test_id("stop").click()
    run = server.wait_run_final(run_id, 60)
    assert run["status"] == "stopped", run
    op.get_by_test_id("run-state").filter(has_text="last run stopped").wait_for(timeout=30_000)

    step("a simulation run")
    # a simulation run of the same cycle, started from the campaigns page
    op.goto(f"{server.base}/campaigns")
    op.get_by_test_id("start-demo-simulation").click()
    op.wait_for_url("**/runs/*")
    sim_id = op.get_by_test_id("run-id").inner_text()
    sim = server.wait_run_final(sim_id, 300)
    assert sim["status"] == "completed", sim

    step("the HILS run's page")
    # the HILS run's page: record, plots over the whole run, the note, 3D replay, exports
    op.goto(f"{server.base}/runs/{run_id}")
    op.get_by_test_id("run-status").filter(has_text="stopped").wait_for()
    op.locator(".run-plots canvas").first.wait_for()
    op.get_by_test_id("events").get_by_text("e2e: swing to the left looks smooth").wait_for()
    op.get_by_role("button", name="Show 3D").click()  # no run now: the 3D replay is affordable
    op.frame_locator('[data-testid="viser-frame"]').locator("canvas").first.wait_for(timeout=60_000)
    plot = op.locator(".run-plots .u-over").first.bounding_box()
    op.mouse.move(plot["x"] + plot["width"] * 0.4, plot["y"] + plot["height"] / 2)
    op.mouse.move(plot["x"] + plot["width"] * 0.45, plot["y"] + plot["height"] / 2, steps=3)
    op.get_by_test_id("replay-status").filter(has_text="3D shows t =").wait_for(timeout=30_000)
    # zoom refetches the window in detail
    op.mouse.move(plot["x"] + plot["width"] * 0.2, plot["y"] + plot["height"] / 2)
    op.mouse.down()
    op.mouse.move(plot["x"] + plot["width"] * 0.3, plot["y"] + plot["height"] / 2, steps=5)
    op.mouse.up()
    op.get_by_test_id("whole-run").wait_for()
    assert op.get_by_test_id("whole-run").is_enabled()
    shot(op, "run-page")

    with op.expect_download() as dl:
        op.get_by_test_id("export-csv").click()
    download = dl.value
    assert download.suggested_filename.endswith(".csv")
    with open(download.path(), encoding="utf-8") as f:
        head = f.readline()
    assert head.replace('"', "").startswith("time_s,")
    for fmt, magic in (("parquet", b"PAR1"), ("mf4", b"MDF")):
        href = op.get_by_test_id(f"export-{fmt}").get_attribute("href")
        r = op.request.get(f"{server.base}{href}")
        assert r.status == 200, (fmt, r.status)
        assert r.body()[: len(magic)] == magic, fmt

    step("compare with")
    # compare with the simulation run: overlay, differences, the HILS accuracy
    op.goto(f"{server.base}/runs")
    op.get_by_label(f"Compare run {run_id}").check()
    op.get_by_label(f"Compare run {sim_id}").check()
    op.get_by_test_id("compare-selected").click()
    op.get_by_test_id("compare-page").wait_for()
    op.get_by_test_id("differences").locator("tbody tr").first.wait_for()
    op.get_by_test_id("accuracy").filter(has_text="of the reference's range").wait_for()
    op.locator('[data-plot="cmp-motor_speed_rad_per_s"] canvas').wait_for()
    time.sleep(0.5)
    shot(op, "compare")
    op.set_viewport_size({"width": 1920, "height": 1080})
    op.goto(f"{server.base}/console")
    op.get_by_test_id("permissives").wait_for()
    time.sleep(1.0)
    shot(op, "console-wide-idle")
