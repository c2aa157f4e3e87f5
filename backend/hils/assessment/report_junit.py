"""The test result as JUnit XML (``test-report.xml``) for Jenkins, GitLab and GitHub CI.

One ``<testsuites>`` holding one ``<testsuite name=CAMPAIGN>``, one ``<testcase>`` per assessment
(``classname`` "CAMPAIGN.STEP", or "CAMPAIGN.run" for a whole-run assessment; ``name``
"ID: TITLE"; ``time`` the length of its window in the run's time base [s]). A fail of severity
"error" is a ``<failure>``, an assessment that could not be judged an ``<error>``; a fail of
severity "warning" passes, with a "WARNING: ..." line in its ``<system-out>``.

The strict Jenkins schema (xunit-plugin's junit-10.xsd, vendored as tests/data/junit-jenkins.xsd)
allows ``<properties>`` only on the suite, so each testcase's figures (measured, bound, margin,
unit, severity) are lines of its ``<system-out>`` and suite properties named "ID.FIELD"; the
run's identity (id, mode, machine, hashes, verdict) is in the suite properties too, its events
in the suite's ``<system-out>``. Built with ElementTree (every text and attribute escaped).
"""

from __future__ import annotations

import math
import socket
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import Any

from .report_svg import format_bound, format_number

RUN_PROPERTIES = (
    "id",
    "mode",
    "status",
    "cause",
    "machine",
    "machine_sha256",
    "campaign_sha256",
    "model_version",
    "bench",
    "started_at",
    "ended_at",
)
CASE_FIELDS = ("measured", "bound", "margin", "unit", "severity", "result")


def _seconds(value: object) -> str:
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        return f"{max(0.0, float(value)):.3f}"
    return "0.000"


def _window_s(a: Mapping[str, Any]) -> float:
    w = a.get("window_s")
    try:
        return float(w[1]) - float(w[0])  # type: ignore[index]
    except (TypeError, ValueError, IndexError):
        return 0.0


def _field(a: Mapping[str, Any], key: str) -> str:
    """A figure as people read it (a ``<system-out>`` line): value with unit, bound in words."""
    unit = str(a.get("unit") or "")
    if key == "bound":
        return format_bound(a.get("bound"), unit)
    if key in ("measured", "margin"):
        text = format_number(a.get(key), digits=8)
        return f"{text} {unit}" if unit and a.get(key) is not None else text
    return "" if a.get(key) is None else str(a.get(key))


def _property(a: Mapping[str, Any], key: str) -> str:
    """A figure for machines (a suite property): bare number ("" when absent), "min=1;max=2"."""
    value = a.get(key)
    if value is None:
        return ""
    if key == "bound" and isinstance(value, Mapping):
        return ";".join(f"{k}={_property({'v': v}, 'v')}" for k, v in value.items())
    if isinstance(value, float):
        return format_number(value, digits=12) if not math.isfinite(value) else repr(value)
    return str(value)


def _outcome(a: Mapping[str, Any]) -> str:
    """The testcase's outcome: pass, warning (a warning-severity fail: it passes), failure,
    error or skipped."""
    res = a.get("result")
    if res == "fail":
        return "warning" if a.get("severity") == "warning" else "failure"
    if res in ("pass", "skipped"):
        return str(res)
    return "error"


def _testcase(suite: ET.Element, campaign: str, a: Mapping[str, Any]) -> str:
    outcome = _outcome(a)
    case = ET.SubElement(
        suite,
        "testcase",
        classname=f"{campaign}.{a.get('step') or 'run'}",
        name=f"{a.get('id')}: {a.get('title')}",
        time=_seconds(_window_s(a)),
    )
    message = str(a.get("message") or "")
    lines = [f"{key}: {_field(a, key)}" for key in CASE_FIELDS]
    if outcome == "failure":
        node = ET.SubElement(case, "failure", message=message, type=f"assessment.{a.get('kind')}")
        node.text = "\n".join(lines)
    elif outcome == "error":
        node = ET.SubElement(case, "error", message=message or "not judged", type="not judged")
        node.text = "\n".join(lines)
    elif outcome == "skipped":
        ET.SubElement(case, "skipped", message=message)
    if outcome == "warning":
        lines.insert(0, f"WARNING: {message}")
    ET.SubElement(case, "system-out").text = "\n".join(lines) + "\n"
    return outcome


def render_junit(result: dict[str, Any]) -> str:
    """JUnit XML of ``result`` (``hils-test-result/1``), with an XML declaration."""
    run = result.get("run") or {}
    campaign = str(run.get("campaign") or "campaign")
    assessments = list(result.get("assessments") or [])
    timing = result.get("timing") or {}
    root = ET.Element("testsuites", name=campaign)
    suite = ET.SubElement(
        root,
        "testsuite",
        name=campaign,
        timestamp=str(run.get("started_at") or ""),
        hostname=str(run.get("hostname") or socket.gethostname()),
    )
    props = ET.SubElement(suite, "properties")

    def prop(name: str, value: object) -> None:
        ET.SubElement(props, "property", name=name, value="" if value is None else str(value))

    prop("verdict", result.get("verdict"))
    for key in RUN_PROPERTIES:
        if key in run:
            prop(f"run.{key}", run.get(key))
    counts = {"failure": 0, "error": 0, "skipped": 0, "warning": 0}
    for a in assessments:
        outcome = _testcase(suite, campaign, a)
        counts[outcome] = counts.get(outcome, 0) + 1
        for key in CASE_FIELDS:
            prop(f"{a.get('id')}.{key}", _property(a, key))
        if outcome == "warning":
            prop(f"{a.get('id')}.warning", a.get("message"))
    events = result.get("events") or []
    if events:
        ET.SubElement(suite, "system-out").text = "".join(
            f"t = {format_number(ev.get('t_s'))} s  {ev.get('kind')}: {ev.get('text')}\n"
            for ev in events
        )
    attrs = {
        "tests": str(len(assessments)),
        "failures": str(counts["failure"]),
        "errors": str(counts["error"]),
        "time": _seconds(timing.get("wall_time_s")),
    }
    root.attrib.update(attrs)
    suite.attrib.update({**attrs, "skipped": str(counts["skipped"])})
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
