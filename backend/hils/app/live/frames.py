"""The binary batch frame of the live stream: encode (numpy ``tobytes``, one ``bytes`` join)
and decode (tests, the bench, a gateway reading the publisher's tick frames).

Layout, little-endian::

    offset 0   4 bytes  magic b"HLB1"
    offset 4   uint32   H = length of the header [bytes]
    offset 8   H bytes  header: UTF-8 JSON object (``LiveBatchHeader``: {"type": "batch",
                        "run_id", "seq", "server_time_s", "pushed_time_s", "newest_push_s",
                        "rows_in_batch", "stride", "rows": n, "signals": [k names, "time_s"
                        first], optional "gateway": {...}, "first_row" (tick frames only)})
               zero bytes up to the next offset that is a multiple of 8
    then       float64[k]  min of each signal over all rows of the batch (NaN: null)
               float64[k]  max of each signal
               float64[n]  time_s of the n strided rows
               float32[n]  each other signal's n strided values, column after column, in
                           "signals" order (NaN: not finite)

The numbers are the JSON batch's (``LiveBatch``): time_s and min/max exactly, the other columns
rounded to float32 (a relative error of at most 2^-24, 6e-8). A column that is not finite is
NaN in the frame (the JSON batch's null): +-inf become NaN too, as they become null there.
A frame of k signals and n rows is 8 + H + pad + 16 k + 8 n + 4 n (k - 1) bytes: 14 default
signals at 7 rows (30 Hz, 200 samples/s) about 0.9 kB against about 2.5 kB of JSON.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np

MAGIC = b"HLB1"
ALIGN_BYTES = 8
_HEADER_LENGTH = struct.Struct("<I")


class FrameError(ValueError):
    """Bytes that are not a batch frame (wrong magic, lengths that do not add up)."""


@dataclass(frozen=True)
class BatchFrame:
    """A decoded frame: the header, min/max [k], time_s [n] (float64), the other columns
    [k - 1, n] (float32, in ``header["signals"][1:]`` order)."""

    header: dict[str, Any]
    min: np.ndarray
    max: np.ndarray
    time_s: np.ndarray
    values: np.ndarray

    @property
    def signals(self) -> list[str]:
        return list(self.header["signals"])

    def column(self, name: str) -> np.ndarray:
        """One signal's strided values (time_s: float64, the others float32)."""
        i = self.signals.index(name)
        return self.time_s if i == 0 else self.values[i - 1]


def _finite_or_nan(x: np.ndarray, dtype: type[np.floating[Any]]) -> np.ndarray:
    out = np.asarray(x, dtype=dtype)
    if not np.isfinite(out).all():
        out = np.where(np.isfinite(out), out, np.nan).astype(dtype)
    return out


def encode_frame(
    header: dict[str, Any],
    lo: np.ndarray,
    hi: np.ndarray,
    time_s: np.ndarray,
    values: np.ndarray,
) -> bytes:
    """One frame: ``header`` (its "rows"/"signals" must match the arrays: k = len(lo),
    n = len(time_s), ``values`` of shape (k - 1, n), any float dtype: stored as float32)."""
    k, n = len(lo), len(time_s)
    if len(header["signals"]) != k or header["rows"] != n or np.shape(values) != (k - 1, n):
        raise FrameError(
            f"frame of {k} signals and {n} rows: header says {len(header['signals'])} and "
            f"{header['rows']}, values are {np.shape(values)}"
        )
    text = json.dumps(header, separators=(",", ":"), allow_nan=False).encode()
    pad = -(8 + len(text)) % ALIGN_BYTES
    return b"".join(
        (
            MAGIC,
            _HEADER_LENGTH.pack(len(text)),
            text,
            b"\0" * pad,
            _finite_or_nan(lo, np.float64).astype("<f8", copy=False).tobytes(),
            _finite_or_nan(hi, np.float64).astype("<f8", copy=False).tobytes(),
            _finite_or_nan(time_s, np.float64).astype("<f8", copy=False).tobytes(),
            _finite_or_nan(values, np.float32).astype("<f4", copy=False).tobytes(),
        )
    )


def decode_frame(data: bytes | bytearray | memoryview) -> BatchFrame:
    """The frame's header and arrays (views into ``data`` where aligned; read-only)."""
    buf = memoryview(data).cast("B")
    if len(buf) < 8 or bytes(buf[:4]) != MAGIC:
        raise FrameError("not a batch frame: magic is not HLB1")
    (h,) = _HEADER_LENGTH.unpack(buf[4:8])
    if 8 + h > len(buf):
        raise FrameError(f"header of {h} bytes does not fit in a frame of {len(buf)}")
    header = json.loads(bytes(buf[8 : 8 + h]))
    k, n = len(header["signals"]), int(header["rows"])
    at = 8 + h + (-(8 + h) % ALIGN_BYTES)
    need = at + 8 * (2 * k + n) + 4 * n * max(k - 1, 0)
    if need != len(buf):
        raise FrameError(f"frame of {k} signals and {n} rows is {need} bytes, not {len(buf)}")
    f8 = np.frombuffer(buf, dtype="<f8", count=2 * k + n, offset=at)
    f4 = np.frombuffer(buf, dtype="<f4", count=n * max(k - 1, 0), offset=at + 8 * (2 * k + n))
    return BatchFrame(
        header=header,
        min=f8[:k],
        max=f8[k : 2 * k],
        time_s=f8[2 * k :],
        values=f4.reshape(max(k - 1, 0), n),
    )


def frame_as_json_batch(frame: BatchFrame) -> dict[str, Any]:
    """The frame as the JSON batch's fields (``LiveBatch``; NaN as None): for tests and the
    bench comparing the two formats."""

    def nulls(x: np.ndarray) -> list[float | None]:
        return [float(v) if np.isfinite(v) else None for v in x.tolist()]

    names = frame.signals
    h = {k: v for k, v in frame.header.items() if k not in ("rows", "signals", "first_row")}
    return {
        **h,
        "signals": {n: nulls(frame.column(n)) for n in names},
        "min": dict(zip(names, nulls(frame.min), strict=True)),
        "max": dict(zip(names, nulls(frame.max), strict=True)),
    }
