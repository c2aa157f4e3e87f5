"""Fixtures shared by every test directory."""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

import pytest

REALTIME_LOCK = Path(tempfile.gettempdir()) / "hils-realtime-tests.lock"


@pytest.fixture(scope="module")
def realtime_lock():
    """One module of real-time HILS runs at a time on this machine (across pytest-xdist workers).

    A HILS run pins its worker to CPU 1 with SCHED_FIFO 80 and the virtual bench to CPU 0 with
    SCHED_FIFO 70: two runs at once would share those priorities and preempt each other, which
    measures the test machine, not the product. Use with
    ``pytestmark = pytest.mark.usefixtures("realtime_lock")``.
    """
    with open(REALTIME_LOCK, "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        f.write(str(os.getpid()))
        f.flush()
        yield
        fcntl.flock(f, fcntl.LOCK_UN)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Every test that takes ``realtime_lock`` is marked ``realtime``: ``make test`` runs those
    alone after the rest (``-m realtime``), so no browser, fuzzer or compile of a parallel test
    worker shares the two cores with a 1 kHz loop whose bench watchdog is 20 ms."""
    for item in items:
        if "realtime_lock" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.realtime)


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """Print why a test's first attempt failed when ``--reruns`` retries it (the real-time
    phase of ``make test``): the rerun plugin keeps only the name, and a flake that passes on
    its second attempt would otherwise leave nothing to diagnose in a CI log."""
    if report.outcome == "rerun":
        import sys

        text = report.longreprtext
        sys.stderr.write(f"\n--- first attempt of {report.nodeid} failed ({report.when}):\n")
        sys.stderr.write(text[-4000:] + "\n")
