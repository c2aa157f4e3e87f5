"""Resampling a measured channel onto a cycle's grid: time checks, gaps, anti-aliasing.

For one channel (times ``t`` [s, log time], values ``y``) and the cycle's grid ``t_k = start +
k dt``:

1. Samples with a non-finite time are dropped; a time that goes back (or repeats) is refused:
   ``channel 'p_boom_up': time goes back at t = 12.345 s (sample 4711)``.
2. A *gap* is an interval between two finite samples longer than ``max_gap_s`` (default
   ``5 x`` the channel's median interval); a run of NaN samples is a dropout and counts as a gap
   from the last finite sample before it to the first after it. Gaps inside the window are
   refused (``gap of 0.210 s in 'p_boom_up' at t = 30.120 s``) or, with ``bridge``, bridged
   linearly when no longer than ``max_bridge_s`` (recorded on the cycle's time axis). An output
   keeps its unbridged gaps as NaN instead (the reference allows missing samples).
3. When the channel's rate ``f_in = 1 / median interval`` is above the cycle's ``f_out = 1/dt``
   it is first low-pass filtered on a uniform grid at its own interval (``anti_alias_taps``),
   then linearly interpolated onto the cycle's grid; otherwise only interpolated.

**The anti-aliasing filter** (``anti_alias_taps``): a linear-phase FIR, Kaiser window
(``scipy.signal.firwin``), cutoff (-6 dB of one pass) ``0.4 f_out``, transition band
``0.3 f_out`` to ``0.5 f_out`` (the new Nyquist frequency), designed for ``ATTENUATION_DB`` =
60 dB per pass (``scipy.signal.kaiserord`` gives the order: 183 taps from 1 kHz to 100 Hz).
It is applied forward and backward (``filtfilt``); for a symmetric FIR that is one
convolution with ``h * h``, centred (``fftconvolve(..., "same")``): magnitude ``|H(f)|^2``,
phase and group delay **0**, so at least 120 dB attenuation from ``0.5 f_out`` up, pass band
flat within 0.2 % up to ``0.3 f_out``, ``-12 dB`` at ``0.4 f_out``. The ends are padded by odd
reflection (as ``filtfilt`` does) so a step at the window's edge does not ring from zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

ATTENUATION_DB = 60.0  # per pass; forward-backward doubles it
CUTOFF_OF_OUTPUT_RATE = 0.4  # f_c / f_out
STOPBAND_OF_OUTPUT_RATE = 0.5  # the stop band starts at the new Nyquist frequency
DEFAULT_GAP_FACTOR = 5.0  # a gap: an interval above this many median intervals of the channel


@dataclass
class ChannelGrid:
    """A channel on the cycle's grid: ``values`` (NaN where an output has a gap), the gaps
    bridged (cycle time [s]) and the problems found (messages; empty if none)."""

    values: np.ndarray
    bridged: list[tuple[float, float]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    filtered_taps: int = 0


def anti_alias_taps(rate_in_hz: float, rate_out_hz: float) -> np.ndarray:
    """The FIR of the module docstring for a channel at ``rate_in_hz`` onto ``rate_out_hz``."""
    from scipy.signal import firwin, kaiserord

    nyquist_in = rate_in_hz / 2.0
    width = (STOPBAND_OF_OUTPUT_RATE - CUTOFF_OF_OUTPUT_RATE) * 2.0 * rate_out_hz
    numtaps, beta = kaiserord(ATTENUATION_DB, width / nyquist_in)
    numtaps |= 1  # odd: type I, an integer delay that "same" centring removes exactly
    return np.asarray(
        firwin(numtaps, CUTOFF_OF_OUTPUT_RATE * rate_out_hz, window=("kaiser", beta), fs=rate_in_hz)
    )


def zero_phase_lowpass(y: np.ndarray, taps: np.ndarray) -> np.ndarray:
    """``y`` filtered forward and backward by the symmetric FIR ``taps`` (zero phase)."""
    from scipy.signal import fftconvolve

    kernel = np.convolve(taps, taps)  # forward-backward = one pass of h * h
    pad = min(len(kernel), len(y) - 1)
    if pad < 1:
        return y.copy()
    head = 2.0 * y[0] - y[pad:0:-1]
    tail = 2.0 * y[-1] - y[-2 : -pad - 2 : -1]
    padded = np.concatenate([head, y, tail])
    out = fftconvolve(padded, kernel, mode="same")
    return np.ascontiguousarray(out[pad : pad + len(y)])


def time_problem(name: str, t: np.ndarray) -> str | None:
    """The first sample whose time does not advance, as a message; None if all advance."""
    finite = np.flatnonzero(np.isfinite(t))
    d = np.diff(t[finite])
    bad = np.flatnonzero(d <= 0.0)
    if not bad.size:
        return None
    k = int(finite[bad[0] + 1])
    verb = "goes back" if d[bad[0]] < 0 else "does not advance (a repeated time)"
    return f"channel {name!r}: time {verb} at t = {t[k]:.3f} s (sample {k})"


def _gaps(tv: np.ndarray, limit_s: float, t0: float, t1: float) -> list[tuple[float, float]]:
    d = np.diff(tv)
    idx = np.flatnonzero(d > limit_s)
    return [(float(tv[i]), float(tv[i + 1])) for i in idx if tv[i + 1] > t0 and tv[i] < t1]


def resample_channel(
    name: str,
    t: np.ndarray,
    y: np.ndarray,
    grid_s: np.ndarray,
    *,
    gaps: str = "refuse",
    max_gap_s: float | None = None,
    max_bridge_s: float = 0.5,
    keep_gaps_as_nan: bool = False,
) -> ChannelGrid:
    """Channel ``name`` at the log times ``grid_s`` (uniform, ascending): module docstring."""
    keep = np.isfinite(t)
    t, y = t[keep], y[keep]
    t0, t1 = float(grid_s[0]), float(grid_s[-1])
    out = ChannelGrid(np.full(grid_s.shape, np.nan))
    valid = np.isfinite(y)
    tv, yv = t[valid], y[valid]
    if len(tv) < 2:
        out.problems.append(f"channel {name!r} has fewer than two finite samples")
        return out
    h = float(np.median(np.diff(t)))
    limit = max_gap_s if max_gap_s is not None else DEFAULT_GAP_FACTOR * h
    tol = 0.5 * h + 1e-9
    if tv[0] > t0 + tol or tv[-1] < t1 - tol:
        msg = (
            f"channel {name!r} covers t = {tv[0]:.3f} to {tv[-1]:.3f} s, "
            f"not the whole window {t0:.3f} to {t1:.3f} s"
        )
        if not keep_gaps_as_nan:
            out.problems.append(msg)
            return out
    unbridged = []
    for a, b in _gaps(tv, limit, t0, t1):
        nan_count = int(np.count_nonzero((t > a) & (t < b)))
        what = f"gap of {b - a:.3f} s in {name!r} at t = {a:.3f} s"
        if nan_count:
            what += f" ({nan_count} NaN samples: a dropout)"
        if gaps == "bridge" and b - a <= max_bridge_s:
            out.bridged.append((a - t0, b - t0))
        elif keep_gaps_as_nan:
            unbridged.append((a, b))
        elif gaps == "bridge":
            out.problems.append(f"{what} is longer than max_bridge_s ({max_bridge_s:g} s)")
        else:
            out.problems.append(what)
    if out.problems:
        return out
    rate_out = 1.0 / float(grid_s[1] - grid_s[0]) if len(grid_s) > 1 else 1.0 / h
    rate_in = 1.0 / h
    if rate_in > rate_out * (1.0 + 1e-6):
        taps = anti_alias_taps(rate_in, rate_out)
        margin = len(taps) * h * 2.0
        lo, hi = max(t0 - margin, tv[0]), min(t1 + margin, tv[-1])
        n = int(np.floor((hi - lo) / h)) + 1
        u = lo + np.arange(n) * h
        yu = zero_phase_lowpass(np.interp(u, tv, yv), taps)
        out.values = np.interp(grid_s, u, yu)
        out.filtered_taps = len(taps)  # read by the importer (ImportResult.filter_taps)
    else:
        out.values = np.interp(grid_s, tv, yv)
    outside = (grid_s < tv[0] - tol) | (grid_s > tv[-1] + tol)
    for a, b in unbridged:
        outside |= (grid_s > a + 1e-9) & (grid_s < b - 1e-9)
    out.values[outside] = np.nan
    return out
