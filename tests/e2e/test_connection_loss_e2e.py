"""The server goes away and comes back: the console says so in words (live link lost, server
unreachable) and recovers by itself, without a reload or a new login."""

from __future__ import annotations

from .support import shot


def test_server_lost_and_back(page_as, server):
    page = page_as("engineer")
    page.goto(f"{server.base}/runs")  # the runs list polls the REST API every few seconds
    page.get_by_test_id("live-link").filter(has_text="live link up").wait_for()

    server.stop()
    page.get_by_test_id("live-lost").wait_for(timeout=20_000)
    page.get_by_test_id("server-lost").wait_for(timeout=20_000)
    assert "reconnecting" in page.get_by_test_id("live-link").inner_text()
    shot(page, "server-lost")

    server.start()  # same port, same database: the session cookie is still valid
    page.get_by_test_id("live-link").filter(has_text="live link up").wait_for(timeout=30_000)
    page.get_by_test_id("server-lost").wait_for(state="detached", timeout=30_000)
    assert page.get_by_test_id("live-lost").count() == 0
    assert "/runs" in page.url  # still there, still logged in
    page.get_by_test_id("user").filter(has_text="engineer-user").wait_for()
