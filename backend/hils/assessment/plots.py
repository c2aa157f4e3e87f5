"""The data of the report's plots: per assessment, its signal around the window it judged.

A plot shows the step the assessment looked at (the whole run for a run-wide one) with the
assessment's window, its bound and, for a reference comparison, the reference interpolated onto
the run's times. Traces are reduced to at most ``MAX_POINTS`` by keeping each bucket's minimum
and maximum (peaks survive the reduction, which a stride would lose).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .run_data import RunData, StepTimes

MAX_POINTS = 2000
EVENT_SIGNAL = "torque_command_Nm"  # what a trip does: the command ramps to 0
EVENT_BEFORE_S = 0.05  # shown before the step's start [s]


def reduce_min_max(t: np.ndarray, *ys: np.ndarray) -> list[np.ndarray]:
    """``t`` and ``ys`` at the samples that are a bucket's min or max of ``ys[0]``."""
    n = len(t)
    if n <= MAX_POINTS:
        return [t, *ys]
    buckets = np.array_split(np.arange(n), MAX_POINTS // 2)
    keep: list[int] = []
    y0 = ys[0]
    for b in buckets:
        seg = y0[b]
        if np.all(np.isnan(seg)):
            keep.append(int(b[0]))
            continue
        i, j = int(b[np.nanargmin(seg)]), int(b[np.nanargmax(seg)])
        keep += sorted({i, j})
    idx = np.array(keep)
    return [t[idx], *(y[idx] for y in ys)]


def unit_of_name(name: str) -> str:
    """The unit a signal's name ends in (``shaft_torque_Nm`` -> "N m"; "" when none)."""
    for suffix, unit in (
        ("_Nm", "N m"), ("_rad_per_s", "rad/s"), ("_Pa", "Pa"), ("_m", "m"), ("_s", "s"),
        ("_W", "W"), ("_J", "J"), ("_ms", "ms"), ("_us", "us"), ("_rad", "rad"),
        ("_m3_per_s", "m3/s"), ("_A", "A"), ("_V", "V"),
    ):  # fmt: skip
        if name.endswith(suffix):
            return unit
    return ""


def _plot(
    run: RunData, signal: str, span: tuple[float, float], window: tuple[float, float],
    bound: dict[str, float], ref: np.ndarray | None,
) -> dict[str, Any]:  # fmt: skip
    t = run.trace.get("time_s", np.zeros(0))
    y = run.trace.get(signal, np.full(len(t), np.nan))
    sel = (t >= span[0]) & (t <= span[1])
    tt, yy = t[sel], y[sel]
    out: dict[str, Any] = {"signal": signal, "unit": unit_of_name(signal), "bound": dict(bound),
                           "window_s": [float(window[0]), float(window[1])]}  # fmt: skip
    if ref is not None and len(ref) == int(np.count_nonzero((t >= window[0]) & (t <= window[1]))):
        wsel = (tt >= window[0]) & (tt <= window[1])
        full = np.full(len(tt), np.nan)
        full[wsel] = ref
        tt, yy, rr = reduce_min_max(tt, yy, full)
        out["reference_y"] = _clean(rr)
    else:
        tt, yy = reduce_min_max(tt, yy)
    out["t_s"], out["y"] = _clean(tt), _clean(yy)
    return out


def _clean(x: np.ndarray) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in x]


def signal_plot(
    run: RunData, signal: str, st: StepTimes, window: tuple[float, float],
    bound: dict[str, float], ref: np.ndarray | None,
) -> dict[str, Any]:  # fmt: skip
    """The signal over the step, the window and bound marked (a reference beside it)."""
    return _plot(run, signal, (st.start_s, st.end_s), window, bound, ref)


def event_plot(
    run: RunData, st: StepTimes, window: tuple[float, float], within_s: float | None
) -> dict[str, Any]:
    """The torque command around a step's start: a trip shows as its ramp to zero; the time
    bound is the window's end (``within_s`` after the start)."""
    end = st.start_s + max(4 * (within_s or 0.05), 0.2)
    span = (st.start_s - EVENT_BEFORE_S, min(max(end, window[0]), st.end_s + 0.2))
    w = (st.start_s, st.start_s + within_s) if within_s else window
    return _plot(run, EVENT_SIGNAL, span, w, {}, None)
