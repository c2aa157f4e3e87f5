"""Judge a finished test run: each assessment's measured value against its bound, the verdict.

``evaluate_run(run_dir, campaign, references)`` reads the run (``run_data``) and returns the
result document (format ``hils-test-result/1``, docs/test-sequences.md) and the plots the
report draws. Per kind (``realtime/assessment_spec.py`` for the keys):

* statistic: ``statistics.statistic`` of the signal over the step (the whole run when no step is
  named), narrowed to ``window_s`` (relative to the step's start);
* reference: the signal against the same signal of a reference run (the same sequence in
  simulation mode, or a stored run), both on the time since the step's start, the reference
  interpolated onto the run's samples (``statistics.compare``): RMS or max difference in % of
  the reference's range;
* event: ``expect = "trip"``: the first trip whose condition (``limit_name``) or cause text is
  ``cause`` (any trip when no cause is given) at or after the step's start; measured = its
  delay after the step's start [s], bound ``within_s``. ``expect = "no_trip"``: the trips in the
  step (or window), bound 0;
* energy: a figure of ``physics.summary.summarize`` over the step (or window);
  ``swing_energy_recovered_fraction`` = recovered / delivered swing energy at the shaft.

A bound given as ``limit = "<name>.<warn|trip>"`` is the campaign's limit level as the worker
enforced it (``statistics.safety.limits`` of the record): the one limit spec. Beside the
declared assessments the evaluation adds, as kind ``step``: a wait that timed out, and a run
that tripped where no passing trip expectation explains it, both failures of severity error.

Verdict: ``error`` if any assessment could not be judged, else ``fail`` if any of severity error
failed, else ``pass`` (failed warnings are counted in ``summary.warnings``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import hils
from hils.realtime.assessment_spec import Assessment, parse_assessments
from hils.realtime.campaign import Campaign

from .plots import event_plot, signal_plot, unit_of_name
from .run_data import RunData, StepTimes, load_run, sha256_of_document, sha256_of_file
from .statistics import compare, judge, statistic, window

RESULT_FORMAT = "hils-test-result/1"


class NotJudged(Exception):
    """The assessment cannot be judged (the message says why): result "error"."""


def evaluate_run(
    run_dir: Path,
    campaign: Campaign,
    references: Mapping[str, Path] | None = None,
    models_dir: Path | None = None,
) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """(result, plots) of the run in ``run_dir``; ``references``: reference name ("simulation"
    or a run id) -> that run's directory."""
    run = load_run(run_dir, campaign)
    refs = {k: Path(v) for k, v in (references or {}).items()}
    names = [s.name for s in run.steps]
    specs, errors = parse_assessments(list(campaign.assessments), names)
    results: list[dict[str, Any]] = []
    plots: dict[str, dict[str, Any]] = {}
    ref_runs: dict[str, RunData] = {}
    for a in specs:
        results.append(_judge_one(a, run, refs, ref_runs, plots))
    for e in errors:  # a stored campaign that no longer parses: each table an error
        results.append(_synthetic(f"spec:{e.field}", "assessment table", "error", e.reason))
    results += _implicit(run, results)
    return _document(run, results, models_dir), plots


def _judge_one(
    a: Assessment,
    run: RunData,
    refs: dict[str, Path],
    ref_runs: dict[str, RunData],
    plots: dict[str, dict[str, Any]],
) -> dict[str, Any]:
    out: dict[str, Any] = {
        "id": a.id, "title": a.title, "step": a.step, "kind": a.kind, "severity": a.severity,
        "signal": a.signal, "statistic": a.statistic or a.metric or a.expect or a.figure,
        "unit": assessment_unit(a), "measured": None, "bound": {}, "margin": None, "window_s": None,
    }  # fmt: skip
    try:
        st = run.step(a.step)
        if st is None or st.status == "not reached":
            raise NotJudged(f"step {a.step!r} was not reached")
        t0, t1 = _window_of(a, st)
        out["window_s"] = [t0, t1]
        lo, hi = _bound(a, run)
        out["bound"] = {k: v for k, v in (("min", lo), ("max", hi)) if v is not None}
        if a.kind == "statistic":
            t, y = _signal(run, a.signal, t0, t1)
            measured = statistic(
                a.statistic or "", t, y, level=a.level, tolerance=a.tolerance, use_abs=a.use_abs
            )
            plots[a.id] = signal_plot(run, a.signal or "", st, (t0, t1), out["bound"], None)
        elif a.kind == "reference":
            measured, ref_y = _reference(a, run, st, (t0, t1), refs, ref_runs)
            plots[a.id] = signal_plot(run, a.signal or "", st, (t0, t1), {}, ref_y)
        elif a.kind == "event":
            measured, text = _event(a, run, st, (t0, t1))
            out["message"] = text
            plots[a.id] = event_plot(run, st, (t0, t1), a.within_s)
            if math.isinf(measured):  # the expected trip never came: a failure, no value
                out.update(result="fail")
                return out
        else:
            measured = _energy(a, run, t0, t1)
        if not math.isfinite(measured):
            raise NotJudged(f"the measured value is not a number ({measured})")
        result, margin = judge(measured, lo, hi)
        out.update(measured=measured, margin=margin, result=result)
        out.setdefault("message", _message(a, out))
    except NotJudged as exc:
        out.update(result="error", message=str(exc))
    except (ValueError, KeyError) as exc:
        out.update(result="error", message=f"{type(exc).__name__}: {exc}")
    return out


def assessment_unit(a: Assessment) -> str:
    """The unit of an assessment's measured value (its signal's, %, s, trips, J, N m or
    "" for a fraction)."""
    if a.kind == "reference":
        return "%"
    if a.kind == "event":
        return "s" if a.expect == "trip" else "trips"
    if a.kind == "energy":
        f = a.figure or ""
        return "" if f.endswith("fraction") else ("J" if f.endswith("_J") else "N m")
    if a.statistic in ("time_above", "settling_time"):
        return "s"
    if a.statistic == "overshoot":
        return "%"
    return unit_of_name(a.signal or "")


def _window_of(a: Assessment, st: StepTimes) -> tuple[float, float]:
    if a.window_s is None:
        return st.start_s, st.end_s
    return st.start_s + a.window_s[0], min(st.start_s + a.window_s[1], st.end_s)


def _bound(a: Assessment, run: RunData) -> tuple[float | None, float | None]:
    if a.kind == "event":
        return (None, a.within_s) if a.expect == "trip" else (None, 0.0)
    if a.limit is None:
        return a.minimum, a.maximum
    name, level = a.limit.split(".")
    table = ((run.statistics.get("safety") or {}).get("limits") or {}).get(name)
    if not isinstance(table, Mapping):
        raise NotJudged(f"limit {a.limit!r}: the run's safety config has no limit {name!r}")
    value = next((v for k, v in table.items() if k.startswith(level + "_")), None)
    if value is None:
        raise NotJudged(f"limit {a.limit!r}: no {level} level in the run's safety config")
    return None, float(value)


def _signal(run: RunData, name: str | None, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    if not name or name not in run.trace:
        raise NotJudged(f"the trace has no signal {name!r}")
    t, y = window(run.trace["time_s"], run.trace[name], t0, t1)
    if len(t) == 0:
        raise NotJudged(f"no sample of {name} in [{t0:g}, {t1:g}] s")
    return t, y


def _reference(
    a: Assessment,
    run: RunData,
    st: StepTimes,
    span: tuple[float, float],
    refs: dict[str, Path],
    ref_runs: dict[str, RunData],
) -> tuple[float, np.ndarray]:
    key = a.reference or "simulation"
    if key not in ref_runs:
        if key not in refs:
            raise NotJudged(f"no reference run {key!r} to compare with")
        ref_runs[key] = load_run(refs[key], run.campaign)
    ref = ref_runs[key]
    rst = ref.step(a.step)
    if rst is None or rst.status == "not reached" or a.signal not in ref.trace:
        raise NotJudged(f"the reference {key!r} lacks step {a.step!r} or signal {a.signal!r}")
    t, y = _signal(run, a.signal, *span)
    off = span[0] - st.start_s
    tr, yr = _signal(ref, a.signal, rst.start_s + off, rst.start_s + off + (span[1] - span[0]))
    c = compare(t - st.start_s, y, tr - rst.start_s, yr)
    ref_on_run = np.interp(t - st.start_s, tr - rst.start_s, yr, left=np.nan, right=np.nan)
    value = c[a.metric or "rms_pct"]
    assert isinstance(value, float)
    return value, ref_on_run


def _event(
    a: Assessment, run: RunData, st: StepTimes, span: tuple[float, float]
) -> tuple[float, str]:
    trips = list(run.statistics.get("trips") or [])
    first = run.record.get("first_trip")
    if not trips and first:
        trips = [first]

    def matches(tr: Mapping[str, Any]) -> bool:
        c = a.cause
        return not c or tr.get("limit_name") == c or c.lower() in str(tr.get("cause", "")).lower()

    if a.expect == "trip":
        hits = [tr for tr in trips if matches(tr) and (tr.get("t_s") or -1.0) >= st.start_s]
        if not hits:
            others = ", ".join(str(tr.get("cause")) for tr in trips) or "none"
            return math.inf, f"no {a.cause or 'trip'} after the step's start (trips: {others})"
        tr = hits[0]
        delay = float(tr["t_s"]) - st.start_s
        return delay, f"{tr['cause']} {delay * 1e3:.1f} ms after the step's start"
    inside = [tr for tr in trips if span[0] <= (tr.get("t_s") or -1.0) <= span[1] and matches(tr)]
    text = ", ".join(f"{tr['cause']} at {tr['t_s']:.3f} s" for tr in inside) or "no trip"
    return float(len(inside)), text


def _energy(a: Assessment, run: RunData, t0: float, t1: float) -> float:
    from hils.physics.summary import summarize

    t = run.trace.get("time_s")
    if t is None:
        raise NotJudged("the run has no trace")
    sel = (t >= t0) & (t <= t1)
    if sel.sum() < 2:
        raise NotJudged(f"fewer than 2 samples in [{t0:g}, {t1:g}] s")
    part = {k: v[sel] for k, v in run.trace.items()}
    s = summarize(part)
    if a.figure == "swing_energy_recovered_fraction":
        delivered = s["swing_energy_in_J"]
        if delivered <= 0.0:
            raise NotJudged("no swing energy delivered in the window")
        return s["swing_energy_recovered_J"] / delivered
    return float(s[a.figure or ""])


def _message(a: Assessment, out: dict[str, Any]) -> str:
    b = " and ".join(f"{'>=' if k == 'min' else '<='} {v:.6g}" for k, v in out["bound"].items())
    what = f"{out['statistic']} of {a.signal}" if a.signal else str(out["statistic"])
    verb = "within" if out["result"] == "pass" else "outside"
    return f"{what} = {out['measured']:.6g} {out['unit']}, {verb} {b} {out['unit']}".strip()


def _synthetic(id_: str, title: str, result: str, message: str, step: str | None = None) -> dict:
    return {
        "id": id_, "title": title, "step": step, "kind": "step", "severity": "error",
        "signal": None, "statistic": None, "unit": "", "measured": None, "bound": {},
        "margin": None, "window_s": None, "result": result, "message": message,
    }  # fmt: skip


def _implicit(run: RunData, results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for s in run.steps:
        if s.status == "timeout":
            out.append(_synthetic(f"step:{s.name}", "wait condition held in time", "fail",
                                  f"step {s.name!r} timed out", s.name))  # fmt: skip
    status = run.record.get("status", "")
    trip = run.record.get("first_trip")
    expected = any(r["kind"] == "event" and r["result"] == "pass" and r["statistic"] == "trip"
                   for r in results)  # fmt: skip
    if trip and not expected:
        out.append(_synthetic("run:no-unexpected-trip", "the run ends without a trip nobody "
                              "expected", "fail", f"tripped: {trip.get('cause')} at "
                              f"{trip.get('t_s')} s"))  # fmt: skip
    if status in ("aborted", "failed"):
        out.append(_synthetic("run:completed", "the run reaches its end", "error",
                              f"run {status}: {run.record.get('cause', '')}"))  # fmt: skip
    return out


def _document(run: RunData, results: list[dict[str, Any]], models_dir: Path | None) -> dict:
    from hils.physics.model.machine import resolve_machine

    rec, stats, c = run.record, run.statistics, run.campaign
    n_err = sum(r["result"] == "error" for r in results)
    n_fail = sum(r["result"] == "fail" and r["severity"] == "error" for r in results)
    n_warn = sum(r["result"] == "fail" and r["severity"] == "warning" for r in results)
    verdict = "error" if n_err else ("fail" if n_fail else "pass")
    try:
        machine_sha = sha256_of_file(Path(resolve_machine(c.machine, models_dir)))
    except (OSError, ValueError):
        machine_sha = ""
    bench = rec.get("bench") or {}
    return {
        "format": RESULT_FORMAT,
        "verdict": verdict,
        "run": {
            "id": rec.get("id", run.run_dir.name),
            "hostname": rec.get("host", ""),
            "campaign": c.name,
            "mode": c.mode,
            "status": rec.get("status"),
            "cause": rec.get("cause"),
            "started_at": rec.get("started_at"),
            "ended_at": rec.get("ended_at"),
            "machine": c.machine,
            "machine_sha256": machine_sha,
            "campaign_sha256": sha256_of_document(c.to_dict()),
            "model_version": hils.__version__,
            "bench": bench.get("name") or stats.get("offline_bench") or "",
        },
        "settings": c.to_dict(),
        "timing": _timing(stats),
        "events": [{"t_s": e[0], "kind": e[1], "text": e[2]} for e in rec.get("events") or []],
        "steps": [s.to_dict() for s in run.steps],
        "assessments": results,
        "summary": {
            "total": len(results),
            "passed": sum(r["result"] == "pass" for r in results),
            "failed": n_fail,
            "errors": n_err,
            "warnings": n_warn,
        },
    }


def _timing(stats: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in ("lateness_us", "step_time_us"):
        h = stats.get(key)
        if isinstance(h, Mapping):
            out[key] = {"p50": h.get("p50_us"), "p99": h.get("p99_us"), "max": h.get("max_us")}
    for key in ("missed_periods", "wall_time_s", "real_time_factor", "periods"):
        if key in stats:
            out[key] = stats[key]
    return out
