"""Min/max decimation: peaks survive, buckets tile the window, t0/t1 cut exactly, fast."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hils.app.traces.decimate import (
    bucket_positions,
    decimate_minmax,
    minmax_positions,
    window_slice,
)

DT_S = 1e-3


def _trace(n: int, n_signals: int = 3, seed: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT_S
    return t, {f"s{i}": np.cumsum(rng.standard_normal(n)) for i in range(n_signals)}


def test_short_window_is_returned_as_is():
    t, sig = _trace(500)
    d = decimate_minmax(t, sig, 1000)
    assert not d.decimated and d.bucket_samples == 1 and d.samples_in_window == 500
    np.testing.assert_array_equal(d.time_s, t)
    np.testing.assert_array_equal(d.signals["s0"], sig["s0"])


def test_output_size_and_envelope_hold_every_sample():
    t, sig = _trace(100_003)
    d = decimate_minmax(t, sig, 2000)
    assert d.decimated and len(d.time_s) <= 2000 and len(d.time_s) % 2 == 0
    assert all(len(v) == len(d.time_s) for v in d.signals.values())
    for name, x in sig.items():
        y = d.signals[name]
        assert y.max() == x.max() and y.min() == x.min()  # global extremes exactly
        k = d.bucket_samples
        for b in range(len(d.time_s) // 2):  # each bucket's pair is its min and max
            seg = x[b * k : (b + 1) * k]
            assert sorted(y[2 * b : 2 * b + 2]) == [seg.min(), seg.max()]
    assert np.all(np.diff(d.time_s) >= 0)


def test_single_sample_spikes_survive_even_on_bucket_boundaries():
    n, max_points = 60_000, 200
    t = np.arange(n) * DT_S
    x = np.zeros(n)
    k = -(-n // (max_points // 2))  # the bucket size decimate_minmax chooses
    spikes = {0: 5.0, k - 1: -7.0, k: 9.0, 3 * k - 1: 11.0, n - 1: -13.0}
    for i, v in spikes.items():
        x[i] = v
    d = decimate_minmax(t, {"x": x}, max_points)
    assert d.bucket_samples == k
    for i, v in spikes.items():
        hits = np.flatnonzero(d.signals["x"] == v)
        assert len(hits) == 1, (i, v)
        b = i // k  # drawn in its own bucket, at one of the bucket's two times
        assert d.time_s[hits[0]] in (t[b * k], t[min((b + 1) * k, n) - 1])


def test_extremes_keep_their_order_within_a_bucket():
    x = np.array([0.0, 3.0, 1.0, -2.0, 0.0, 0.0, -1.0, 4.0])  # bucket 1: max first; 2: min first
    first, second = minmax_positions(x, 4)
    np.testing.assert_array_equal(x[first], [3.0, -1.0])
    np.testing.assert_array_equal(x[second], [-2.0, 4.0])


def test_window_t0_t1_is_inclusive_and_exact():
    t, sig = _trace(10_000)
    w = window_slice(t, 2.0, 3.0)
    assert t[w][0] == pytest.approx(2.0) and t[w][-1] == pytest.approx(3.0)
    d = decimate_minmax(t, sig, 100, t0=2.0, t1=3.0)
    assert d.samples_in_window == 1001
    assert d.time_s[0] >= 2.0 - 1e-12 and d.time_s[-1] <= 3.0 + 1e-12
    seg = sig["s1"][w]
    assert d.signals["s1"].max() == seg.max() and d.signals["s1"].min() == seg.min()
    empty = decimate_minmax(t, sig, 100, t0=50.0, t1=60.0)  # beyond the trace
    assert empty.samples_in_window == 0 and len(empty.time_s) == 0
    with pytest.raises(ValueError, match="t1"):
        decimate_minmax(t, sig, 100, t0=3.0, t1=2.0)
    with pytest.raises(ValueError, match="max_points"):
        decimate_minmax(t, sig, 2)


def test_nan_samples_are_skipped_and_all_nan_buckets_are_nan():
    n = 4000
    t = np.arange(n) * DT_S
    x = np.sin(t)
    x[10] = np.nan
    x[2000:2400] = np.nan  # whole buckets of 40 samples
    d = decimate_minmax(t, {"x": x}, 200)
    y = d.signals["x"]
    assert np.nanmax(y) == np.nanmax(x)
    assert np.isnan(y[2 * 50]) and np.isnan(y[2 * 50 + 1])  # bucket 50 = samples 2000..2039
    assert not np.isnan(y[0])


def test_ten_minutes_at_1khz_20_signals_to_2000_points_is_fast():
    t, sig = _trace(600_000, 20)
    decimate_minmax(t, sig, 2000)  # warm caches
    t0 = time.perf_counter()
    d = decimate_minmax(t, sig, 2000)
    elapsed = time.perf_counter() - t0
    assert len(d.time_s) == 2000 and d.bucket_samples == 600
    assert elapsed < 0.2, f"{elapsed * 1e3:.0f} ms"  # measured ~11 ms on the 2-core dev box


@pytest.mark.parametrize(("n", "max_points"), [(1601, 100), (1601, 2), (10, 4), (4000, 333)])
def test_exact_count_cuts_max_points_over_2_buckets_of_near_equal_length(n, max_points):
    t, sig = _trace(n, 2)
    sig["s1"][n // 3] = np.nan
    d = decimate_minmax(t, sig, max_points, exact_count=True)
    buckets = max_points // 2
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    assert d.decimated and len(d.time_s) == 2 * buckets
    assert d.bucket_samples == int(np.diff(edges).max())
    for b in range(buckets):
        lo, hi = edges[b], edges[b + 1]
        assert (d.time_s[2 * b], d.time_s[2 * b + 1]) == (t[lo], t[hi - 1])
        for name, x in sig.items():
            seg = x[lo:hi]
            i, j = int(np.nanargmin(seg)), int(np.nanargmax(seg))
            want = [seg[i], seg[j]] if i <= j else [seg[j], seg[i]]
            assert d.signals[name][2 * b : 2 * b + 2].tolist() == want


def test_bucket_positions_agree_with_minmax_positions_on_equal_buckets():
    x = np.random.default_rng(3).standard_normal(1003)
    first, second = bucket_positions(x, np.arange(0, 1003, 17))
    want_first, want_second = minmax_positions(x, 17)
    np.testing.assert_array_equal(first, want_first)
    np.testing.assert_array_equal(second, want_second)
    with pytest.raises(ValueError, match="max_points"):
        decimate_minmax(np.arange(10.0), {"x": np.arange(10.0)}, 1, exact_count=True)
