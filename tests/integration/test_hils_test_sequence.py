"""Test campaigns over real processes: the demo test against the virtual bench (its verdict,
the same verdicts in simulation mode, a tightened bound failing exactly that assessment) and a
bench fault injected by the worker through the bench's control channel."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
from hils_support import cleanup_sessions

from hils.assessment.test_runner import REFERENCE_DIR, judge, run_test
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import load_campaign, parse_campaign

pytestmark = pytest.mark.usefixtures("realtime_lock")
DEMO_TEST = default_models_dir() / "campaigns" / "demo-test.toml"


@pytest.fixture(autouse=True)
def _end_sessions():
    yield
    cleanup_sessions()


def results(r: dict[str, Any]) -> dict[str, str]:
    return {a["id"]: a["result"] for a in r["assessments"]}


def explain(r: dict[str, Any]) -> list[tuple[str, str, str]]:
    return [(a["id"], a["result"], a.get("message", "")) for a in r["assessments"]]


def test_the_demo_test_passes_on_the_bench_and_gives_the_same_verdicts_offline(
    tmp_path: Path,
) -> None:
    c = load_campaign(DEMO_TEST)
    out = run_test(c, "hils", tmp_path / "hils")
    r = out.result
    assert r["verdict"] == "pass", (r["run"]["cause"], explain(r))
    by_id = {a["id"]: a for a in r["assessments"]}
    assert by_id["REQ-AG-01"]["measured"] < 2.5  # HILS vs simulation, % RMS of the range
    assert 0.020 < by_id["REQ-FB-01"]["measured"] <= 0.040
    assert r["run"]["mode"] == "hils" and r["timing"]["lateness_us"]["p50"] is not None
    for name in ("test-report.html", "test-report.xml", "test-result.json"):
        assert (tmp_path / "hils" / name).stat().st_size > 0
    # the reference run is the same sequence in simulation mode: judged alone, same verdicts
    ref_dir = tmp_path / "hils" / REFERENCE_DIR
    offline = judge(c, ref_dir, {"simulation": ref_dir}).result
    assert results(offline) == results(r), (explain(offline), explain(r))
    # a bound tightened below what was measured fails exactly that assessment
    d = c.to_dict()
    d2 = copy.deepcopy(d)
    peak = next(a for a in d2["assessments"] if a["id"] == "REQ-SW-02")
    measured = by_id["REQ-SW-02"]["measured"]
    peak["max"] = measured - 1.0
    peak["severity"] = "error"
    tight = judge(parse_campaign(d2), tmp_path / "hils", {"simulation": ref_dir}).result
    changed = {k: v for k, v in results(tight).items() if v != results(r)[k]}
    assert changed == {"REQ-SW-02": "fail"} and tight["verdict"] == "fail"
    failed = next(a for a in tight["assessments"] if a["id"] == "REQ-SW-02")
    assert failed["measured"] == pytest.approx(measured)
    assert failed["margin"] == pytest.approx(-1.0)


def test_a_drive_fault_injected_by_the_worker_trips_with_its_cause(tmp_path: Path) -> None:
    d = load_campaign(DEMO_TEST).to_dict()
    d["campaign"]["name"] = "drive-fault-test"
    d.pop("sequence")
    d["steps"] = [
        {"name": "swing", "kind": "speed_profile", "points": [[0, 0], [1.0, 60.0], [1.5, 60.0]]},
        {"name": "inverter fault", "kind": "fault", "fault": "inverter_fault", "duration_s": 0.5},
    ]
    d["assessments"] = [
        {"id": "R-DRIVE", "kind": "event", "step": "inverter fault", "expect": "trip",
         "cause": "inverter_fault", "within_s": 0.010},
    ]  # fmt: skip
    r = run_test(parse_campaign(d), "hils", tmp_path).result
    assert r["verdict"] == "pass", (r["run"]["cause"], explain(r), r["events"][-8:])
    assert r["run"]["cause"] == "inverter fault"
    assert any(e["kind"] == "fault" and "inverter_fault injected" in e["text"] for e in r["events"])
