"""Fixtures of the browser tests: the real console server, Chromium, a logged-in page per role.

Prerequisites (``make test`` provides them): the built frontend (``make frontend``), Debian's
Chromium (``make chromium``) and the ``playwright`` package. Missing ones skip these tests on a
developer's machine and fail them in CI (``CI`` set), so a broken set-up is never green.
Screenshots go to tests/e2e/artifacts/ (ignored by git).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from .support import ConsoleServer, launch, login, missing_prerequisite

VIEWPORT = {"width": 1280, "height": 800}


@pytest.fixture(scope="module")
def prerequisites() -> None:
    why = missing_prerequisite()
    if why:
        if os.environ.get("CI"):
            pytest.fail(f"browser tests cannot run: {why}")
        pytest.skip(why)


@pytest.fixture(scope="module")
def server(
    prerequisites: None, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[ConsoleServer]:
    srv = ConsoleServer(tmp_path_factory.mktemp("console")).start()
    try:
        yield srv
    finally:
        srv.stop()


@pytest.fixture(scope="module")
def browser(prerequisites: None) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = launch(p)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page_as(browser: Any, server: ConsoleServer) -> Iterator[Callable[[str], Any]]:
    """``page_as(role)``: a new browser context at 1280x800, logged in as ``<role>-user``."""
    contexts: list[Any] = []
    problems: list[str] = []

    def _open(role: str, viewport: dict[str, int] | None = None) -> Any:
        user, password = server.add_user(role)
        ctx = browser.new_context(viewport=viewport or VIEWPORT, accept_downloads=True)
        contexts.append(ctx)
        page = ctx.new_page()
        page.set_default_timeout(30_000)
        page.on("pageerror", lambda e: problems.append(f"{role}: page error: {e}"))
        login(page, server.base, user, password)
        return page

    yield _open
    for ctx in contexts:
        ctx.close()
    assert not problems, "\n".join(problems)
