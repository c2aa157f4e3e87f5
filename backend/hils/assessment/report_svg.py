"""Inline SVG line plots for the test report (no library, no script: text the page embeds).

``line_plot_svg`` draws one assessment's signal over time: axes with "nice" ticks and units,
the assessment window shaded, each numeric bound as a labelled dashed horizontal line, the
reference trace (when given) in a second colour, and a legend. Non-finite samples break the
line (no segment is drawn across a NaN); a plot without any finite sample says so in its frame.
``format_number`` and ``format_bound`` are the report's one way to print values and bounds.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from html import escape

SIGNAL_COLOUR = "#1f5fa8"
REFERENCE_COLOUR = "#d9730d"
BOUND_COLOUR = "#b3261e"
WINDOW_FILL = "#e8eef7"
AXIS_COLOUR = "#444"
GRID_COLOUR = "#e2e2e2"
MARGIN_PX = {"left": 72, "right": 16, "top": 34, "bottom": 46}
BOUND_WORDS = {"min": "≥", "max": "≤"}


def format_number(value: object, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits; "—" for None, "NaN"/"inf" as such."""
    if value is None:
        return "—"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    v = float(value)
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == 0.0:
        return "0"
    if 1e-3 <= abs(v) < 1e6 and abs(v) >= 10**digits:
        return f"{v:.0f}"  # 12346, not 1.235e+04
    return f"{v:.{digits}g}"


def format_bound(bound: Mapping[str, object] | None, unit: str = "") -> str:
    """A bound dict as people read it: ``{"min": 1, "max": 2}`` -> "1 … 2 N m"."""
    if not bound:
        return "—"
    suffix = f" {unit}" if unit else ""
    lo, hi = bound.get("min"), bound.get("max")
    parts: list[str] = []
    if lo is not None and hi is not None:
        parts.append(f"{format_number(lo)} … {format_number(hi)}{suffix}")
    elif hi is not None:
        parts.append(f"≤ {format_number(hi)}{suffix}")
    elif lo is not None:
        parts.append(f"≥ {format_number(lo)}{suffix}")
    parts += [f"{k} {format_number(v)}" for k, v in bound.items() if k not in ("min", "max")]
    return ", ".join(parts)


def nice_ticks(lo: float, hi: float, max_ticks: int = 6) -> list[float]:
    """Round tick values (1, 2, 2.5 or 5 times a power of ten) covering [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return []
    if hi < lo:
        lo, hi = hi, lo
    if hi == lo:
        pad = abs(lo) * 0.1 or 1.0
        lo, hi = lo - pad, hi + pad
    raw = (hi - lo) / max(1, max_ticks - 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * power >= raw)
    first = math.floor(lo / step) * step
    ticks: list[float] = []
    k = 0
    while first + k * step <= hi + step * 1e-9:
        tick = first + k * step
        if tick >= lo - step * 1e-9:
            ticks.append(0.0 if abs(tick) < step * 1e-9 else round(tick, 12))
        k += 1
    return ticks


def _finite_pairs(t_s: Sequence[float], y: Sequence[float]) -> list[list[tuple[float, float]]]:
    """Runs of consecutive finite (t, y) samples: a NaN ends a run."""
    runs: list[list[tuple[float, float]]] = [[]]
    for t, v in zip(t_s, y, strict=False):
        if t is not None and v is not None and math.isfinite(t) and math.isfinite(v):
            runs[-1].append((float(t), float(v)))
        elif runs[-1]:
            runs.append([])
    return [r for r in runs if r]


def _range(values: list[float]) -> tuple[float, float]:
    lo, hi = min(values), max(values)
    if hi == lo:
        pad = abs(lo) * 0.1 or 1.0
        return lo - pad, hi + pad
    pad = (hi - lo) * 0.05
    return lo - pad, hi + pad


def _bound_lines(bound: Mapping[str, object] | None) -> list[tuple[str, float]]:
    lines: list[tuple[str, float]] = []
    for key, value in (bound or {}).items():
        if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
            lines.append((key, float(value)))
    return lines


def _path(
    run: list[tuple[float, float]], sx: Callable[[float], float], sy: Callable[[float], float]
) -> str:
    return " ".join(
        f"{'M' if i == 0 else 'L'}{sx(t):.1f},{sy(v):.1f}" for i, (t, v) in enumerate(run)
    )


def line_plot_svg(
    t_s: Sequence[float],
    y: Sequence[float],
    *,
    signal: str,
    unit: str = "",
    title: str = "",
    window_s: Sequence[float] | None = None,
    bound: Mapping[str, object] | None = None,
    reference_y: Sequence[float] | None = None,
    width_px: int = 1000,
    height_px: int = 300,
    plot_id: str = "plot",
) -> str:
    """One ``<svg>`` element: ``y`` [``unit``] over ``t_s`` [s] with window, bounds, reference
    (``plot_id`` makes its clip path's id unique in a page of several plots)."""
    clip_id = "clip-" + re.sub(r"[^A-Za-z0-9_-]", "-", plot_id)
    m = MARGIN_PX
    x0, x1 = m["left"], width_px - m["right"]
    y0, y1 = m["top"], height_px - m["bottom"]
    runs = _finite_pairs(t_s, y)
    ref_runs = _finite_pairs(t_s, reference_y) if reference_y is not None else []
    lines = _bound_lines(bound)
    ts = [t for r in runs + ref_runs for t, _ in r]
    window = [float(w) for w in window_s or [] if w is not None and math.isfinite(float(w))]
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" class="plot" width="{width_px}" '
        f'height="{height_px}" viewBox="0 0 {width_px} {height_px}" role="img" '
        f'aria-label="{escape(title or signal)}">',
        f'<text x="{x0}" y="18" class="plot-title">{escape(title or signal)}</text>',
    ]
    if not ts:
        out += [
            f'<rect x="{x0}" y="{y0}" width="{x1 - x0}" height="{y1 - y0}" fill="none" '
            f'stroke="{AXIS_COLOUR}"/>',
            f'<text x="{(x0 + x1) / 2}" y="{(y0 + y1) / 2}" text-anchor="middle" '
            f'class="plot-empty">no data</text>',
            "</svg>",
        ]
        return "".join(out)
    tlo, thi = min(ts + window), max(ts + window)
    if thi == tlo:
        tlo, thi = _range([tlo])
    vlo, vhi = _range([v for r in runs + ref_runs for _, v in r] + [v for _, v in lines])

    def sx(t: float) -> float:
        return x0 + (t - tlo) / (thi - tlo) * (x1 - x0)

    def sy(v: float) -> float:
        return y1 - (v - vlo) / (vhi - vlo) * (y1 - y0)

    out.append(
        f'<clipPath id="{clip_id}"><rect x="{x0}" y="{y0}" width="{x1 - x0}" '
        f'height="{y1 - y0}"/></clipPath>'
    )
    if len(window) == 2:
        wa, wb = sx(max(tlo, min(window))), sx(min(thi, max(window)))
        out.append(
            f'<rect x="{wa:.1f}" y="{y0}" width="{max(0.0, wb - wa):.1f}" '
            f'height="{y1 - y0}" fill="{WINDOW_FILL}" class="window"/>'
        )
    for tick in nice_ticks(tlo, thi, 8):
        px = sx(tick)
        out.append(
            f'<line x1="{px:.1f}" y1="{y0}" x2="{px:.1f}" y2="{y1}" '
            f'stroke="{GRID_COLOUR}"/><text x="{px:.1f}" y="{y1 + 16}" '
            f'text-anchor="middle" class="tick">{format_number(tick)}</text>'
        )
    for tick in nice_ticks(vlo, vhi, 8):
        py = sy(tick)
        out.append(
            f'<line x1="{x0}" y1="{py:.1f}" x2="{x1}" y2="{py:.1f}" '
            f'stroke="{GRID_COLOUR}"/><text x="{x0 - 6}" y="{py + 4:.1f}" '
            f'text-anchor="end" class="tick">{format_number(tick)}</text>'
        )
    out.append(
        f'<rect x="{x0}" y="{y0}" width="{x1 - x0}" height="{y1 - y0}" fill="none" '
        f'stroke="{AXIS_COLOUR}"/>'
    )
    unit_text = f" [{escape(unit)}]" if unit else ""
    out.append(
        f'<text x="{(x0 + x1) / 2}" y="{height_px - 8}" text-anchor="middle" '
        f'class="axis-label">t [s]</text>'
    )
    out.append(
        f'<text transform="translate(16 {(y0 + y1) / 2}) rotate(-90)" '
        f'text-anchor="middle" class="axis-label">{escape(signal)}{unit_text}</text>'
    )
    clip = f'clip-path="url(#{clip_id})"'
    for key, value in lines:
        py = sy(value)
        label = f"{BOUND_WORDS.get(key, key)} {format_number(value)} {unit}".strip()
        label_y = py - 4 if py - 4 > y0 + 12 else py + 13  # below a line at the top edge
        out.append(
            f'<line x1="{x0}" y1="{py:.1f}" x2="{x1}" y2="{py:.1f}" '
            f'stroke="{BOUND_COLOUR}" stroke-width="1.5" stroke-dasharray="6 4" '
            f'class="bound"/><text x="{x1 - 4}" y="{label_y:.1f}" text-anchor="end" '
            f'class="bound-label" fill="{BOUND_COLOUR}" stroke="white" stroke-width="3" '
            f'paint-order="stroke">{escape(label)}</text>'
        )
    for colour, group in ((REFERENCE_COLOUR, ref_runs), (SIGNAL_COLOUR, runs)):
        for run in group:
            out.append(
                f'<path d="{_path(run, sx, sy)}" fill="none" stroke="{colour}" '
                f'stroke-width="1.6" stroke-linejoin="round" {clip}/>'
            )
    out.append(_legend(x1, 6, signal, bool(ref_runs), bool(lines), len(window) == 2))
    out.append("</svg>")
    return "".join(out)


def _legend(right: float, y: float, signal: str, reference: bool, bound: bool, window: bool) -> str:
    """The legend in the top margin, its right edge at ``right``."""
    items: list[tuple[str, str]] = [(f'stroke="{SIGNAL_COLOUR}"', signal)]
    if reference:
        items.append((f'stroke="{REFERENCE_COLOUR}"', "reference"))
    if bound:
        items.append((f'stroke="{BOUND_COLOUR}" stroke-dasharray="6 4"', "bound"))
    width = 8 + sum(34 + 7 * len(label) for _, label in items) + (70 if window else 0)
    x = right - width
    out = [
        f'<g class="legend"><rect x="{x}" y="{y}" width="{width}" height="20" '
        f'fill="white" fill-opacity="0.9" stroke="{GRID_COLOUR}"/>'
    ]
    cx = x + 8
    for stroke, label in items:
        out.append(
            f'<line x1="{cx}" y1="{y + 10}" x2="{cx + 20}" y2="{y + 10}" {stroke} '
            f'stroke-width="2"/><text x="{cx + 25}" y="{y + 14}" class="tick">'
            f"{escape(label)}</text>"
        )
        cx += 34 + 7 * len(label)
    if window:
        out.append(
            f'<rect x="{cx}" y="{y + 5}" width="16" height="10" fill="{WINDOW_FILL}" '
            f'stroke="{AXIS_COLOUR}" stroke-width="0.5"/><text x="{cx + 21}" '
            f'y="{y + 14}" class="tick">window</text>'
        )
    out.append("</g>")
    return "".join(out)
