"""A tick of the live stream: what the publisher hands to every hub, once per ``batch_hz``.

A ``Tick`` holds every column of the run at the publisher's base stride (``stride``; row
``first_row + i * stride`` of the run is strided row i) and the min/max of every column over
*all* rows that arrived since the last tick. In the console it goes to the in-process hub as
is (float64); to a gateway process it goes as a binary frame (``frames``: "signals" = every
column, time_s first, and ``first_row`` in the header), read back with ``Tick.from_frame``
(the columns then float32, time and min/max exact). Ticks that a hub could not send in time
are merged (``merge``): the strided rows are concatenated, nothing is lost at the stride.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .frames import BatchFrame, decode_frame, encode_frame


@dataclass
class Tick:
    """Rows of one tick (see the module docstring); ``strided`` has shape (n, len(columns))."""

    run_id: str
    seq: int
    server_time_s: float  # wall clock when the tick was built [s since the epoch]
    pushed_time_s: float | None  # wall clock the oldest of its rows reached the server [s]
    newest_push_s: float | None  # ... and the newest [s]
    rows_in_batch: int  # rows that arrived (before striding)
    stride: int  # the publisher's base stride [rows]
    first_row: int  # run row index of strided row 0
    columns: list[str]
    lo: np.ndarray  # [k] min of each column over all rows (NaN: none finite)
    hi: np.ndarray  # [k] max
    strided: np.ndarray  # [n, k]
    _frame: bytes | None = field(default=None, repr=False)

    def header(self) -> dict[str, Any]:
        return {
            "type": "batch",
            "run_id": self.run_id,
            "seq": self.seq,
            "server_time_s": self.server_time_s,
            "pushed_time_s": self.pushed_time_s,
            "newest_push_s": self.newest_push_s,
            "rows_in_batch": self.rows_in_batch,
            "stride": self.stride,
            "rows": len(self.strided),
            "signals": time_first(self.columns),
            "first_row": self.first_row,
        }

    def frame(self) -> bytes:
        """The tick as a binary frame (encoded once, however many remote sinks take it)."""
        if self._frame is None:
            h = self.header()
            order = [self.columns.index(n) for n in h["signals"]]
            cols = self.strided[:, order]
            self._frame = encode_frame(h, self.lo[order], self.hi[order], cols[:, 0], cols[:, 1:].T)
        return self._frame

    @classmethod
    def from_frame(cls, data: bytes | BatchFrame) -> Tick:
        f = decode_frame(data) if not isinstance(data, BatchFrame) else data
        h = f.header
        strided = np.empty((len(f.time_s), len(f.signals)), dtype=np.float64)
        strided[:, 0] = f.time_s
        strided[:, 1:] = f.values.T
        return cls(
            run_id=str(h["run_id"]),
            seq=int(h["seq"]),
            server_time_s=float(h["server_time_s"]),
            pushed_time_s=h["pushed_time_s"],
            newest_push_s=h["newest_push_s"],
            rows_in_batch=int(h["rows_in_batch"]),
            stride=int(h["stride"]),
            first_row=int(h.get("first_row", 0)),
            columns=list(f.signals),
            lo=np.array(f.min),
            hi=np.array(f.max),
            strided=strided,
        )


def time_first(columns: list[str]) -> list[str]:
    """The columns with time_s first (the frame's rule), the others in their order."""
    if "time_s" not in columns or columns[0] == "time_s":
        return list(columns)
    return ["time_s", *(c for c in columns if c != "time_s")]


def merge(ticks: list[Tick]) -> Tick:
    """Consecutive ticks of one run (same columns and stride) as one: rows concatenated, min/max
    over all, the oldest push time of the first and the newest of the last, the last seq."""
    if len(ticks) == 1:
        return ticks[0]
    first, last = ticks[0], ticks[-1]
    pushed = [t.pushed_time_s for t in ticks if t.pushed_time_s is not None]
    newest = [t.newest_push_s for t in ticks if t.newest_push_s is not None]
    return Tick(
        run_id=first.run_id,
        seq=last.seq,
        server_time_s=last.server_time_s,
        pushed_time_s=pushed[0] if pushed else None,
        newest_push_s=newest[-1] if newest else None,
        rows_in_batch=sum(t.rows_in_batch for t in ticks),
        stride=first.stride,
        first_row=first.first_row,
        columns=first.columns,
        lo=np.fmin.reduce([t.lo for t in ticks]),
        hi=np.fmax.reduce([t.hi for t in ticks]),
        strided=np.concatenate([t.strided for t in ticks]),
    )


def mergeable(a: Tick, b: Tick) -> bool:
    """b continues a: same run, columns and stride, its first row the one after a's last."""
    return (
        a.run_id == b.run_id
        and a.stride == b.stride
        and a.columns == b.columns
        and b.first_row == a.first_row + len(a.strided) * a.stride
    )
