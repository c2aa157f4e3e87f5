"""The test report as one self-contained HTML page (``test-report.html`` in the run directory).

``render_html(result, plots)`` takes the ``hils-test-result/1`` dict and the per-assessment plot
dicts (docs/test-sequences.md) and returns the page: the verdict banner with its counts first,
each step with its assessments, the whole-run assessments, a plot per assessment that has one
(inline SVG from ``report_svg``), then the campaign document, the run's identity (machine and
model hashes), the timing statistics and the events. No script, no external resource (inline
CSS and SVG only), every text escaped; prints cleanly (``@media print``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from html import escape
from typing import Any

from .report_svg import format_bound, format_number, line_plot_svg

CSS = """
:root { --pass: #1e7d32; --fail: #b3261e; --warn: #a86400; --error: #6a1b9a; --ink: #1c1c1c;
  --muted: #5f6368; --rule: #d0d4d9; --head: #f1f3f5; }
* { box-sizing: border-box; }
body { font: 14px/1.45 "Segoe UI", "Helvetica Neue", Arial, sans-serif; color: var(--ink);
  margin: 0 auto; max-width: 1100px; padding: 24px 32px 48px; background: #fff; }
h1 { font-size: 22px; margin: 0 0 4px; } h2 { font-size: 17px; margin: 32px 0 8px;
  border-bottom: 2px solid var(--ink); padding-bottom: 3px; }
h3 { font-size: 15px; margin: 20px 0 6px; } .sub { color: var(--muted); margin: 0 0 16px; }
.banner { display: flex; align-items: center; gap: 28px; padding: 16px 24px; color: #fff;
  border-radius: 6px; margin: 12px 0 8px; }
.banner .verdict { font-size: 40px; font-weight: 700; letter-spacing: 2px; }
.banner .counts { font-size: 15px; } .banner .counts b { font-size: 19px; }
.banner.pass { background: var(--pass); } .banner.fail { background: var(--fail); }
.banner.error { background: var(--error); }
table { border-collapse: collapse; width: 100%; margin: 6px 0 10px; font-size: 13px; }
table.fixed { table-layout: fixed; } table.kv th:first-child { width: 28%; }
td { overflow-wrap: anywhere; }
th, td { border: 1px solid var(--rule); padding: 4px 8px; text-align: left;
  vertical-align: top; } th { background: var(--head); font-weight: 600; }
td.num { text-align: right; font-variant-numeric: tabular-nums; overflow-wrap: normal; }
.res { font-weight: 700; text-transform: uppercase; }
.res.pass { color: var(--pass); } .res.fail { color: var(--fail); }
.res.warning { color: var(--warn); } .res.error { color: var(--error); }
tr.not-reached td { color: var(--muted); font-style: italic; }
.msg { color: var(--muted); font-size: 12px; } .none { color: var(--muted); }
figure { margin: 12px 0 18px; break-inside: avoid; } figcaption { font-size: 12px;
  color: var(--muted); } svg.plot { width: 100%; height: auto; display: block; }
svg text { font-family: inherit; } .tick { font-size: 11px; fill: #333; }
.plot-title { font-size: 13px; font-weight: 600; } .axis-label { font-size: 12px; }
.bound-label { font-size: 11px; } .plot-empty { font-size: 14px; fill: var(--muted); }
pre { background: #f7f7f8; border: 1px solid var(--rule); padding: 10px; font-size: 12px;
  overflow-x: auto; white-space: pre-wrap; word-break: break-word; }
code, .hash { font-family: "DejaVu Sans Mono", Consolas, monospace; font-size: 12px; }
@media print { body { max-width: none; padding: 0; font-size: 11px; } table { font-size: 10.5px; }
  .banner { -webkit-print-color-adjust: exact; print-color-adjust: exact; }
  h2 { break-after: avoid; } table, figure { break-inside: avoid; } pre { white-space: pre-wrap; } }
"""

# column -> width [%]: every assessment table of the page lines up with the others
ASSESSMENT_COLUMNS = {
    "id": 11,
    "title": 28,
    "kind": 9,
    "measured": 11,
    "bound": 11,
    "margin": 9,
    "severity": 8,
    "result": 13,
}
STEP_COLUMNS = {"index": 8, "name": 31, "kind": 16, "start [s]": 11, "end [s]": 11, "status": 23}

# the page's one inline style is the <style> element (no style attributes): a CSP can hash it
CSS += "".join(
    f"col.w{w} {{ width: {w}%; }}\n"
    for w in sorted(set(ASSESSMENT_COLUMNS.values()) | set(STEP_COLUMNS.values()))
)


def _head(columns: dict[str, int]) -> str:
    cols = "".join(f'<col class="w{w}">' for w in columns.values())
    return (
        f"<colgroup>{cols}</colgroup><thead><tr>"
        + "".join(f"<th>{escape(c)}</th>" for c in columns)
        + "</tr></thead>"
    )


def _e(value: object) -> str:
    return escape("" if value is None else str(value))


def _with_unit(value: object, unit: str) -> str:
    """``value`` and its unit, kept on one line (no-break spaces)."""
    text = format_number(value)
    if not unit or text in ("—", "NaN", "inf", "-inf"):
        return text
    return f"{text} {unit}".replace(" ", "\u00a0")


def result_class(a: Mapping[str, Any]) -> tuple[str, str]:
    """(css class, word) of an assessment's result: a warning-severity fail reads "warning"."""
    res = str(a.get("result", "error"))
    if res == "fail" and a.get("severity") == "warning":
        return "warning", "fail (warning)"
    return res, res


def _banner(result: Mapping[str, Any]) -> str:
    verdict = str(result.get("verdict", "error"))
    s = result.get("summary") or {}
    run = result.get("run") or {}
    counts = " · ".join(
        f"<b>{_e(s.get(k, 0))}</b> {label}"
        for k, label in (
            ("total", "assessments"),
            ("passed", "passed"),
            ("failed", "failed"),
            ("errors", "errors"),
            ("warnings", "warnings"),
        )
    )
    return (
        f'<div class="banner {_e(verdict)}" data-testid="verdict">'
        f'<div class="verdict">{_e(verdict.upper())}</div><div class="counts">{counts}</div>'
        f'</div><p class="sub">{_e(run.get("status"))}: {_e(run.get("cause"))}</p>'
    )


def _assessment_table(items: Sequence[Mapping[str, Any]]) -> str:
    if not items:
        return '<p class="none">No assessments.</p>'
    rows = []
    for a in items:
        unit = str(a.get("unit") or "")
        css, word = result_class(a)
        rows.append(
            f'<tr id="a-{_e(a.get("id"))}"><td><code>{_e(a.get("id"))}</code></td>'
            f'<td>{_e(a.get("title"))}<div class="msg">{_e(a.get("message"))}</div></td>'
            f"<td>{_e(a.get('kind'))}</td>"
            f'<td class="num">{_e(_with_unit(a.get("measured"), unit))}</td>'
            f'<td class="num">{_e(format_bound(a.get("bound"), unit))}</td>'
            f'<td class="num">{_e(_with_unit(a.get("margin"), unit))}</td>'
            f"<td>{_e(a.get('severity'))}</td>"
            f'<td class="res {_e(css)}">{_e(word)}</td></tr>'
        )
    return f'<table class="fixed">{_head(ASSESSMENT_COLUMNS)}<tbody>{"".join(rows)}</tbody></table>'


def _steps(result: Mapping[str, Any]) -> str:
    steps = list(result.get("steps") or [])
    assessments = list(result.get("assessments") or [])
    out = ["<h2>Steps</h2>"]
    if not steps:
        out.append('<p class="none">The campaign has no steps.</p>')
    for step in steps:
        status = str(step.get("status", ""))
        row_css = ' class="not-reached"' if status == "not reached" else ""
        out.append(
            f"<h3>Step {_e(step.get('index'))}: {_e(step.get('name'))}</h3>"
            f'<table class="fixed">{_head(STEP_COLUMNS)}<tbody>'
            f'<tr{row_css}><td class="num">{_e(step.get("index"))}</td>'
            f"<td>{_e(step.get('name'))}</td><td>{_e(step.get('kind'))}</td>"
            f'<td class="num">{_e(format_number(step.get("start_s")))}</td>'
            f'<td class="num">{_e(format_number(step.get("end_s")))}</td>'
            f"<td>{_e(status)}</td></tr></tbody></table>"
        )
        out.append(_assessment_table([a for a in assessments if a.get("step") == step.get("name")]))
    names = {s.get("name") for s in steps}
    whole = [a for a in assessments if a.get("step") is None or a.get("step") not in names]
    out.append("<h2>Whole-run assessments</h2>")
    out.append(_assessment_table(whole))
    return "".join(out)


def _plots(result: Mapping[str, Any], plots: Mapping[str, Mapping[str, Any]]) -> str:
    figures = []
    for n, a in enumerate(result.get("assessments") or []):
        plot = plots.get(str(a.get("id")))
        if not plot:
            continue
        signal = str(plot.get("signal") or a.get("signal") or "signal")
        svg = line_plot_svg(
            plot.get("t_s") or [],
            plot.get("y") or [],
            signal=signal,
            unit=str(plot.get("unit") or ""),
            title=f"{a.get('id')}: {a.get('title')}",
            window_s=plot.get("window_s"),
            bound=plot.get("bound"),
            reference_y=plot.get("reference_y"),
            plot_id=f"p{n}",
        )
        css, word = result_class(a)
        figures.append(
            f'<figure data-assessment="{_e(a.get("id"))}">{svg}<figcaption>'
            f"{_e(a.get('id'))}: {_e(signal)} over the run, bound "
            f"{_e(format_bound(plot.get('bound'), str(plot.get('unit') or '')))}"
            f'; result <span class="res {_e(css)}">{_e(word)}</span></figcaption></figure>'
        )
    body = "".join(figures) or '<p class="none">No assessment has a plot.</p>'
    return f"<h2>Plots</h2>{body}"


def _label(key: str) -> str:
    for suffix, unit in (("_us", "µs"), ("_ms", "ms"), ("_s", "s"), ("_sha256", "SHA-256")):
        if key.endswith(suffix):
            return f"{key[: -len(suffix)].replace('_', ' ')} [{unit}]"
    return key.replace("_", " ")


def _key_values(d: Mapping[str, Any]) -> str:
    rows = "".join(
        f"<tr><th>{_e(_label(str(k)))}</th>"
        f'<td class="{"hash" if str(k).endswith("sha256") else "value"}">'
        f"{_e(format_number(v))}</td></tr>"
        for k, v in d.items()
        if not isinstance(v, Mapping | list)
    )
    return f'<table class="kv"><tbody>{rows}</tbody></table>' if rows else ""


def _timing(timing: Mapping[str, Any]) -> str:
    dists = {k: v for k, v in timing.items() if isinstance(v, Mapping)}
    cols: list[str] = []
    for v in dists.values():
        cols += [str(c) for c in v if str(c) not in cols]
    out = ["<h2>Timing</h2>"]
    if dists:
        head = "".join(f"<th>{_e(c)}</th>" for c in cols)
        rows = "".join(
            f"<tr><th>{_e(_label(k))}</th>"
            + "".join(f'<td class="num">{_e(format_number(v.get(c)))}</td>' for c in cols)
            + "</tr>"
            for k, v in dists.items()
        )
        out.append(
            f'<table class="kv"><thead><tr><th>quantity</th>{head}</tr></thead>'
            f"<tbody>{rows}</tbody></table>"
        )
    out.append(_key_values(timing) or ("" if dists else '<p class="none">No timing.</p>'))
    return "".join(out)


def _events(events: Sequence[Mapping[str, Any]]) -> str:
    if not events:
        return '<h2>Events</h2><p class="none">No events.</p>'
    rows = "".join(
        f'<tr><td class="num">{_e(format_number(ev.get("t_s")))}</td><td>{_e(ev.get("kind"))}'
        f"</td><td>{_e(ev.get('text'))}</td></tr>"
        for ev in events
    )
    return (
        "<h2>Events</h2><table><thead><tr><th>t [s]</th><th>kind</th><th>text</th></tr>"
        f"</thead><tbody>{rows}</tbody></table>"
    )


def render_html(result: dict[str, Any], plots: dict[str, dict[str, Any]]) -> str:
    """The whole report page for ``result`` (``hils-test-result/1``) and its ``plots``."""
    run = result.get("run") or {}
    settings = json.dumps(
        result.get("settings") or {}, indent=2, sort_keys=False, ensure_ascii=False, default=str
    )
    title = f"Test report: {run.get('campaign', '?')} ({run.get('id', '?')})"
    return "".join(
        [
            '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f"<title>{_e(title)}</title><style>{CSS}</style></head><body>",
            f"<h1>{_e(title)}</h1>",
            f'<p class="sub">mode {_e(run.get("mode"))} · machine {_e(run.get("machine"))} · '
            f"bench {_e(run.get('bench'))} · {_e(run.get('started_at'))} → "
            f"{_e(run.get('ended_at'))} · {_e(result.get('format'))}</p>",
            _banner(result),
            _steps(result),
            _plots(result, plots),
            f"<h2>Settings (campaign document)</h2><pre>{_e(settings)}</pre>",
            "<h2>Run, machine and model</h2>",
            _key_values(run),
            _timing(result.get("timing") or {}),
            _events(result.get("events") or []),
            "</body></html>",
        ]
    )
