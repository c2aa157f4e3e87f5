"""The test reports from synthetic results: HTML page, inline SVG plots, JUnit XML, the files.

Results in the ``hils-test-result/1`` shape (docs/test-sequences.md): a passing run; a failing
one with a warning-severity fail, an error-severity fail, an unjudged assessment (step not
reached), NaN in a plot and a measured value, an assessment without a plot. The JUnit XML is
validated against the Jenkins xunit-plugin schema vendored in tests/data/junit-jenkins.xsd.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from hils.assessment.report_html import render_html
from hils.assessment.report_junit import render_junit
from hils.assessment.report_svg import format_bound, line_plot_svg, nice_ticks
from hils.assessment.reports import REPORT_FILES, REPORT_MEDIA_TYPES, write_reports

XSD = Path(__file__).resolve().parents[1] / "data" / "junit-jenkins.xsd"
SVG_NS = "{http://www.w3.org/2000/svg}"


def _assessment(aid: str, step: str | None, result: str, **kw: Any) -> dict[str, Any]:
    a = {
        "id": aid,
        "title": f"title of {aid}",
        "step": step,
        "kind": "statistic",
        "signal": "shaft_torque_Nm",
        "statistic": "max_abs",
        "unit": "N m",
        "measured": 612.3,
        "bound": {"max": 700.0},
        "margin": 87.7,
        "severity": "error",
        "result": result,
        "message": f"message of {aid}",
        "window_s": [0.0, 16.0],
    }
    a.update(kw)
    return a


def _result(assessments: list[dict[str, Any]], verdict: str, steps: list[dict[str, Any]]) -> dict:
    failed = sum(a["result"] == "fail" and a["severity"] == "error" for a in assessments)
    return {
        "format": "hils-test-result/1",
        "verdict": verdict,
        "run": {
            "id": "20261218-031500-demo",
            "campaign": "demo-test",
            "mode": "simulation",
            "status": "stopped",
            "cause": "cycle complete",
            "started_at": "2026-12-18T03:15:00Z",
            "ended_at": "2026-12-18T03:15:17Z",
            "machine": "excavator-20t",
            "machine_sha256": "ab" * 32,
            "campaign_sha256": "cd" * 32,
            "model_version": "0.1.0",
            "bench": "none",
        },
        "settings": {
            "name": "demo-test",
            "sequence": {"settable": ["linkage.bucket.payload"]},
            "steps": [{"name": s["name"], "kind": s["kind"]} for s in steps],
        },
        "timing": {
            "lateness_us": {"p50": 3.1, "p99": 40.0, "max": 180.0},
            "step_time_us": {"p50": 60.0, "p99": 120.0, "max": 400.0},
            "missed_periods": 0,
            "wall_time_s": 17.2,
        },
        "events": [{"t_s": 16.5, "kind": "trip", "text": "feedback timeout <x> & y"}],
        "steps": steps,
        "assessments": assessments,
        "summary": {
            "total": len(assessments),
            "passed": sum(a["result"] == "pass" for a in assessments),
            "failed": failed,
            "errors": sum(a["result"] == "error" for a in assessments),
            "warnings": sum(
                a["result"] == "fail" and a["severity"] == "warning" for a in assessments
            ),
        },
    }


def _plot(a: dict[str, Any], reference: bool = False, nan: bool = False) -> dict[str, Any]:
    t = [i * 0.02 for i in range(801)]
    y = [500.0 * math.sin(0.8 * ti) for ti in t]
    if nan:
        y[100:120] = [math.nan] * 20
    plot = {
        "signal": a["signal"],
        "unit": a["unit"],
        "t_s": t,
        "y": y,
        "bound": a["bound"],
        "window_s": a["window_s"],
    }
    if reference:
        plot["reference_y"] = [480.0 * math.sin(0.8 * ti - 0.05) for ti in t]
    return plot


def _step(index: int, name: str, kind: str, span_s: tuple, status: str) -> dict[str, Any]:
    start_s, end_s = span_s
    return {
        "index": index,
        "name": name,
        "kind": kind,
        "start_s": start_s,
        "end_s": end_s,
        "status": status,
    }


STEPS = [
    _step(0, "dig", "cycle", (0.0, 16.0), "completed"),
    _step(1, "settle", "wait", (16.0, 21.0), "timeout"),
    _step(2, "swing profile", "speed_profile", (None, None), "not reached"),
]


def passing() -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    items = [
        _assessment("REQ-LT-01", "dig", "pass"),
        _assessment(
            "REQ-REF-02",
            "dig",
            "pass",
            kind="reference",
            bound={"max": 25.0},
            measured=11.0,
            margin=14.0,
        ),
        _assessment(
            "REQ-EN-01",
            None,
            "pass",
            kind="energy",
            unit="kJ",
            bound={"min": 10.0, "max": 90.0},
            measured=40.0,
            margin=30.0,
        ),
    ]
    plots = {"REQ-LT-01": _plot(items[0]), "REQ-REF-02": _plot(items[1], reference=True)}
    return _result(items, "pass", STEPS[:1]), plots


def failing() -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    items = [
        _assessment("REQ-LT-01", "dig", "fail", measured=712.0, margin=-12.0),
        _assessment(
            "REQ-SP-03",
            "dig",
            "fail",
            severity="warning",
            measured=705.0,
            margin=-5.0,
            message="max |speed| 705 > 700 (warning)",
        ),
        _assessment("REQ-NAN-04", "settle", "pass", measured=math.nan, margin=math.inf),
        _assessment(
            "REQ-ST-05",
            "swing profile",
            "error",
            kind="step",
            measured=None,
            margin=None,
            bound=None,
            message="step not reached",
        ),
        _assessment(
            "REQ-EV-06", None, "pass", kind="event", unit="", bound={"max": 0}, measured=0, margin=0
        ),
    ]
    plots = {
        "REQ-LT-01": _plot(items[0], reference=True),
        "REQ-SP-03": _plot(items[1]),
        "REQ-NAN-04": _plot(items[2], nan=True),
    }
    return _result(items, "fail", STEPS), plots


CASES = {"passing": passing, "failing": failing}


def _svgs(page: str) -> list[ET.Element]:
    return [ET.fromstring(m) for m in re.findall(r"<svg\b.*?</svg>", page, flags=re.S)]


@pytest.mark.parametrize("case", sorted(CASES))
def test_html_is_self_contained_verdict_first_with_every_assessment(case: str) -> None:
    result, plots = CASES[case]()
    page = render_html(result, plots)
    assert page.startswith("<!DOCTYPE html>")
    banner = page.index('data-testid="verdict"')
    assert banner < page.index("<h2>"), "the verdict comes before every section"
    assert result["verdict"].upper() in page[banner : banner + 200]
    for a in result["assessments"]:
        assert f'id="a-{a["id"]}"' in page
    for bad in ('src="http', 'href="http', "<script", "url(http", "@import", "<link"):
        assert bad not in page.lower()
    assert 'style="' not in page and page.count("<style>") == 1, "one hashable inline style"
    order = [
        page.index(h)
        for h in (
            "<h2>Steps",
            "<h2>Whole-run",
            "<h2>Plots",
            "<h2>Settings",
            "<h2>Run, machine",
            "<h2>Timing",
            "<h2>Events",
        )
    ]
    assert order == sorted(order)
    assert "&lt;x&gt; &amp; y" in page and "<x>" not in page
    assert result["run"]["machine_sha256"] in page
    assert len(_svgs(page)) == len(plots)


def test_html_marks_warning_fail_error_and_not_reached() -> None:
    result, plots = failing()
    page = render_html(result, plots)
    row = page[page.index('id="a-REQ-SP-03"') :].split("</tr>")[0]
    assert "res warning" in row and "fail (warning)" in row
    assert "res fail" in page[page.index('id="a-REQ-LT-01"') :].split("</tr>")[0]
    assert "res error" in page[page.index('id="a-REQ-ST-05"') :].split("</tr>")[0]
    assert 'class="not-reached"' in page
    assert "NaN" in page[page.index('id="a-REQ-NAN-04"') :].split("</tr>")[0]
    assert 'data-assessment="REQ-ST-05"' not in page  # no plot: no figure


def test_svg_plot_parts_and_nan_breaks_the_line() -> None:
    result, plots = failing()
    svg = ET.fromstring(line_plot_svg(**_kwargs(plots["REQ-NAN-04"]), plot_id="x"))
    paths = svg.findall(f"{SVG_NS}path")
    assert len(paths) == 2, "the NaN run splits the signal into two paths"
    assert all("nan" not in p.get("d", "").lower() for p in paths)
    bounds = [el for el in svg.iter(f"{SVG_NS}line") if el.get("class") == "bound"]
    assert len(bounds) == 1 and bounds[0].get("stroke-dasharray")
    assert [el for el in svg.iter(f"{SVG_NS}rect") if el.get("class") == "window"]
    texts = [el.text or "" for el in svg.iter(f"{SVG_NS}text")]
    assert "t [s]" in texts and "shaft_torque_Nm [N m]" in texts and "≤ 700 N m" in texts
    ref = ET.fromstring(line_plot_svg(**_kwargs(plots["REQ-LT-01"])))
    colours = {p.get("stroke") for p in ref.findall(f"{SVG_NS}path")}
    assert len(colours) == 2, "the reference is drawn in a second colour"
    assert "reference" in [el.text for el in ref.iter(f"{SVG_NS}text")]


def _kwargs(plot: dict[str, Any]) -> dict[str, Any]:
    return {
        "t_s": plot["t_s"],
        "y": plot["y"],
        "signal": plot["signal"],
        "unit": plot["unit"],
        "window_s": plot["window_s"],
        "bound": plot["bound"],
        "reference_y": plot.get("reference_y"),
    }


@pytest.mark.parametrize("t_s, y", [([], []), ([0.0, 1.0], [math.nan, math.nan]), ([1.0], [2.0])])
def test_svg_plot_of_empty_nan_or_single_point_data_is_valid(t_s: list, y: list) -> None:
    svg = ET.fromstring(line_plot_svg(t_s, y, signal="s", unit="bar", bound={"max": 1.0}))
    assert svg.tag == f"{SVG_NS}svg"
    if not [v for v in y if math.isfinite(v)]:
        assert "no data" in [el.text for el in svg.iter(f"{SVG_NS}text")]


def test_nice_ticks_and_bounds() -> None:
    assert nice_ticks(0.0, 16.0, 9) == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0]
    assert nice_ticks(0.0, 16.0, 8) == [0.0, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0]
    assert nice_ticks(-0.37, 0.52, 6) == [-0.2, 0.0, 0.2, 0.4]
    assert nice_ticks(5.0, 5.0) and nice_ticks(math.nan, 1.0) == []
    assert format_bound({"min": 1.0, "max": 2.5}, "bar") == "1 … 2.5 bar"
    assert format_bound({"max": 700.0}, "N m") == "≤ 700 N m"
    assert format_bound(None) == "—"


def _junit(result: dict[str, Any]) -> ET.Element:
    """The JUnit XML of ``result``, validated (xmlschema is a dev dependency: CI must have it)."""
    try:
        import xmlschema
    except ImportError:
        if os.environ.get("CI"):
            raise
        pytest.skip("the xmlschema package is missing: pip install -e '.[dev]'")
    text = render_junit(result)
    xmlschema.XMLSchema(str(XSD)).validate(text)
    return ET.fromstring(text)


def test_junit_of_a_passing_run_validates() -> None:
    root = _junit(passing()[0])
    suite = root.find("testsuite")
    assert suite is not None and suite.get("name") == "demo-test"
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("3", "0", "0")
    assert suite.get("skipped") == "0" and suite.get("timestamp") and suite.get("hostname")
    names = [c.get("classname") for c in suite.iter("testcase")]
    assert names == ["demo-test.dig", "demo-test.dig", "demo-test.run"]


def test_junit_failures_errors_and_a_warning_that_passes() -> None:
    result, _ = failing()
    root = _junit(result)
    suite = root.find("testsuite")
    assert suite is not None
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("5", "1", "1")
    cases = {c.get("name", "").split(":")[0]: c for c in suite.iter("testcase")}
    assert cases["REQ-LT-01"].find("failure") is not None
    warn = cases["REQ-SP-03"]
    assert warn.find("failure") is None and warn.find("error") is None
    out = warn.findtext("system-out") or ""
    assert out.startswith("WARNING: max |speed| 705 > 700 (warning)")
    assert cases["REQ-ST-05"].find("error") is not None
    props = {p.get("name"): p.get("value") for p in suite.iter("property")}
    assert props["REQ-SP-03.warning"] == "max |speed| 705 > 700 (warning)"
    assert props["REQ-LT-01.measured"] == "712.0" and props["REQ-LT-01.bound"] == "max=700.0"
    assert props["REQ-LT-01.unit"] == "N m" and props["REQ-ST-05.measured"] == ""
    assert props["REQ-NAN-04.measured"] == "NaN" and props["REQ-NAN-04.margin"] == "inf"
    assert "measured: 712 N m\nbound: ≤ 700 N m\nmargin: -12 N m" in (
        cases["REQ-LT-01"].findtext("failure") or ""
    )
    assert props["verdict"] == "fail" and props["run.machine_sha256"] == "ab" * 32
    assert "feedback timeout <x> & y" in (suite.findtext("system-out") or "")


def test_write_reports_writes_three_files_and_json_without_nan(tmp_path: Path) -> None:
    result, plots = failing()
    before = copy.deepcopy(result)
    paths = write_reports(tmp_path / "run", result, plots)
    assert set(paths) == set(REPORT_FILES) == set(REPORT_MEDIA_TYPES)
    assert {p.name for p in paths.values()} == set(REPORT_FILES.values())
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == sorted(REPORT_FILES.values())
    text = paths["json"].read_text()
    assert "NaN" not in text and "Infinity" not in text
    loaded = json.loads(text)
    nan_item = next(a for a in loaded["assessments"] if a["id"] == "REQ-NAN-04")
    assert nan_item["measured"] is None and nan_item["margin"] is None
    assert loaded["format"] == "hils-test-result/1" and loaded["verdict"] == "fail"
    assert paths["html"].read_text().startswith("<!DOCTYPE html>")
    assert ET.parse(paths["junit"]).getroot().tag == "testsuites"
    assert repr(result) == repr(before), "the caller's result is not changed"
